"""The robot that follows its user, end to end on the simulated mobile robot.

Run: ``.venv/bin/python -m experiments.follow_walks [--quick] [--out experiments]``. Writes
``follow_walks.md`` and one path plot per walk (``follow_walks_<name>.png``) to the output folder; the
committed ``experiments/follow_walks.md`` records one full run. ``--quick`` runs the walks at half
resolution and the tracker comparison on fewer frames.

1. **Tracking from a turning robot.** The turning-robot sequence (the robot turns ±57° on the spot while
   the person walks 1.2–4 m away past two person-sized cabinets, a pole and a crate, leaves the view at
   the sides and is absent for seconds), 512×424 depth with the Kinect-like noise: the depth tracker
   (:class:`~diffprocam.perceive.PersonTracker`) with and without the robot's odometry, and the
   baseline, ground-plane clustering (:class:`~diffprocam.perceive.ClusterPersonDetector`), scored
   against the simulator's truth.
2. **Closed loop.** The five scripted walks of :func:`~diffprocam.sim.follow_walks`: tracker, follower on
   the 1 m target circle, laser corridor, unicycle base, 10 Hz. Distance error to the circle,
   collisions, the time with a track; the paths of the person and of the robot are plotted.
"""

import argparse
import datetime
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.perceive import ClusterPersonDetector, PersonTracker  # noqa: E402
from diffprocam.pipelines import score_person_tracks, simulate_follow, simulated_person_frames  # noqa: E402


def tracking(frames_n: int):
    camera, frames = simulated_person_frames(frames_n, rate_hz=10.0, seed=5, with_truth=True)
    frames = list(frames)
    truths = [f[5] for f in frames]
    rows = []
    for name, detector, call in (
        (
            "depth tracker, with odometry (default)",
            PersonTracker(camera),
            lambda d, f: d.update(f[2], f[1], f[4]),
        ),
        ("depth tracker, no odometry", PersonTracker(camera), lambda d, f: d.update(f[2], f[1])),
        (
            "ground-plane clustering (baseline)",
            ClusterPersonDetector(camera),
            lambda d, f: d.update(f[2], f[1]),
        ),
    ):
        times, tracks = [], []
        for f in frames:
            start = time.perf_counter()
            tracks.append(call(detector, f))
            times.append((time.perf_counter() - start) * 1e3)
        rows.append((name, score_person_tracks(tracks, truths), float(np.median(times))))
    return camera, rows


def plot(run, path: pathlib.Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 5.6))
    for o in run.obstacles:
        if o.kind == "cylinder":
            ax.add_patch(plt.Circle((o.x, o.y), o.size[0], color="0.35"))
        else:
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            hx, hy = o.size[0] / 2, o.size[1] / 2
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
            colour = "0.75" if o.name == "wall" else ("tab:brown" if o.name == "cabinet" else "0.5")
            ax.add_patch(plt.Polygon(corners + (o.x, o.y), color=colour))
    ax.plot(run.person[:, 0], run.person[:, 1], "-", color="tab:blue", label="person (truth)")
    ax.plot(run.robot[:, 0], run.robot[:, 1], "-", color="tab:red", label="robot")
    for k in range(0, len(run.times), 20):
        ax.plot(
            [run.robot[k, 0], run.person[k, 0]], [run.robot[k, 1], run.person[k, 1]], ":", color="0.6", lw=0.8
        )
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, 10.2)
    ax.set_ylim(-0.2, 8.2)
    s = run.summary()
    ax.set_title(f"{run.name}: distance error {s['mean_distance_error_m']:.3f} m, {s['collisions']} collisions, "
                 f"track {100 * s['track_kept']:.0f} %", fontsize=9)  # fmt: skip
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="half resolution, fewer frames")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    camera, rows = tracking(60 if args.quick else 200)
    scale = 0.5 if args.quick else 1.0
    summary, runs = simulate_follow(walks=5, scale=scale, progress=print)
    for run in runs:
        plot(run, args.out / f"follow_walks_{run.name}.png")
    lines = [
        "# The robot that follows its user, on the simulated mobile robot",
        "",
        f"Run {datetime.date.today()} with `python -m experiments.follow_walks{' --quick' if args.quick else ''}` "
        f"({time.perf_counter() - started:.0f} s on this machine; the method is in the script's docstring).",
        "",
        f"## Tracking from a turning robot ({camera.width}x{camera.height} depth, {rows[0][1]['frames']} frames, "
        f"{rows[0][1]['in_view']} with at least half the person in view)",
        "",
        "| detector | detection (in view) | mean error (m) | p95 error (m) | false reports | ms/frame |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, score, ms in rows:
        lines.append(f"| {name} | {100 * score['detection_rate']:.1f} % | {score['mean_error_m']:.3f} | "
                     f"{score['p95_error_m']:.3f} | {100 * score['false_report_rate']:.1f} % | {ms:.1f} |")  # fmt: skip
    lines += [
        "",
        "Targets: detection ≥ 95 %, mean error ≤ 0.10 m, false reports ≤ 2 %. The clustering baseline takes "
        "the person-sized cabinets for people (its false reports); the depth tracker's head check and its "
        "gated motion model do not. The depth tracker is the default.",
        "",
        f"## Closed loop: five scripted walks ({int(512 * scale)}x{int(424 * scale)} depth, 10 Hz)",
        "",
        "| walk | s | mean distance error (m) | max (m) | collisions | min clearance (m) | track kept |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for w in summary["walks"]:
        lines.append(f"| {w['walk']} | {w['seconds']} | {w['mean_distance_error_m']:.3f} | "
                     f"{w['max_distance_error_m']:.3f} | {w['collisions']} | {w['min_clearance_m']:.3f} | "
                     f"{100 * w['track_kept']:.1f} % |")  # fmt: skip
    lines += [
        f"| **all** | | **{summary['mean_distance_error_m']:.3f}** | | **{summary['collisions']}** | "
        f"{summary['min_clearance_m']:.3f} | **{100 * summary['track_kept']:.1f} %** |",
        "",
        "Targets: zero collisions, mean distance error ≤ 0.15 m, track kept ≥ 98 %.",
        "",
    ]
    lines += [f"![{r.name}](follow_walks_{r.name}.png)" for r in runs]
    (args.out / "follow_walks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
