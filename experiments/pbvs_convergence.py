"""Position-based visual servoing of a simulated gripper to its grasp pose from random starts (Shen et al.
2013, §IV-D, §V-C, Figs. 7–8).

Run: ``.venv/bin/python -m experiments.pbvs_convergence [--starts 20] [--quick] [--out experiments]``.
Writes ``pbvs_convergence.md`` and ``pbvs_convergence.png``; ``tests/test_pbvs.py`` asserts the same
20 starts.

The table-top stereo rig (:func:`diffprocam.sim.table_stereo_procam_rig`, 640×480 cameras 25 cm apart)
watches a 4×4 checkerboard fiducial 60 mm from the gripper's centre; each frame both cameras render it at
the gripper's true pose (noise, lens blur), Lucas–Kanade follows its 9 inner corners (seeded by the
commanded motion, snapped to sub-pixel), the corners are triangulated and fitted to their model (Kabsch),
and the PBVS law ``v = −Λ (t − t*)``, ``ω = −λ θu`` moves the gripper for 0.25 s, the vertical gain 0.6 of
the others (the paper's approach from above). Errors are of the gripper's true pose against the grasp
pose.
"""

import argparse
import datetime
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.pipelines import random_servo_starts, simulate_grasp_servoing  # noqa: E402
from diffprocam.sim import table_stereo_procam_rig  # noqa: E402

GOAL_ROOM = np.array([0.0, -0.08, 0.7])  # the grasp point, room frame: 8 cm above the table, 70 cm ahead


def run(n: int):
    rig, T_left_room = table_stereo_procam_rig(1.0)
    goal = np.eye(4)
    goal[:3, 3] = np.asarray(T_left_room.apply(GOAL_ROOM))
    started = time.perf_counter()
    runs = [
        simulate_grasp_servoing(rig, start, goal, seed=k, max_frames=20)
        for k, start in enumerate(random_servo_starts(goal, n, seed=0))
    ]
    return runs, time.perf_counter() - started


def axes_panel(run, width: int = 420, height: int = 380) -> np.ndarray:
    """Fig. 8 of the paper: one start's position error along x, y and z (mm, left camera's axes) against
    frame."""
    canvas = np.full((height, width, 3), 255, np.uint8)
    left, top, plot_w, plot_h = 50, 20, width - 70, height - 60
    offsets = 1000 * np.vstack([run.offsets_m, run.offsets_m[-1:]])
    span = max(float(np.abs(offsets).max()), 1.0)
    frames = len(offsets) - 1

    def xy(frame, mm):
        return int(left + frame / max(frames, 1) * plot_w), int(top + (0.5 - 0.5 * mm / span) * plot_h)

    cv2.rectangle(canvas, (left, top), (left + plot_w, top + plot_h), (0, 0, 0), 1)
    cv2.line(canvas, xy(0, 0.0), xy(frames, 0.0), (160, 160, 160), 1)
    for mm in (-span, 0.0, span):
        cv2.putText(canvas, f"{mm:.0f}", (4, xy(0, mm)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for axis, (name, colour) in enumerate((("x", (0, 0, 220)), ("y", (0, 160, 0)), ("z", (220, 0, 0)))):
        points = [xy(f, mm) for f, mm in enumerate(offsets[:, axis])]
        cv2.polylines(canvas, [np.array(points, np.int32)], False, colour, 2, cv2.LINE_AA)
        cv2.putText(canvas, name, (left + plot_w - 60 + 20 * axis, top + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    colour, 1)  # fmt: skip
    cv2.putText(canvas, "one start: x, y, z error (mm) vs frame", (left, height - 15),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)  # fmt: skip
    return canvas


def figure(runs, width: int = 900, height: int = 380) -> np.ndarray:
    """Translation error (mm, log scale) against frame for every start, the final errors, and one start's
    error along each axis."""
    canvas = np.full((height, width, 3), 255, np.uint8)
    left, top, plot_w, plot_h = 60, 20, 520, height - 60
    lo, hi = -1.0, 3.0  # 0.1 mm … 1 m on a log10 axis
    frames = max(len(r.errors_m) for r in runs)

    def xy(frame, mm):
        y = (np.log10(max(mm, 10**lo)) - lo) / (hi - lo)
        return int(left + frame / frames * plot_w), int(top + (1 - y) * plot_h)

    cv2.rectangle(canvas, (left, top), (left + plot_w, top + plot_h), (0, 0, 0), 1)
    for e in range(int(lo), int(hi) + 1):
        _, y = xy(0, 10.0**e)
        cv2.line(canvas, (left - 4, y), (left, y), (0, 0, 0), 1)
        cv2.putText(canvas, f"1e{e}", (8, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    _, y5 = xy(0, 5.0)
    cv2.line(canvas, (left, y5), (left + plot_w, y5), (0, 0, 200), 1)
    for k, r in enumerate(runs):
        colour = tuple(
            int(c) for c in cv2.applyColorMap(np.uint8([[k * 255 // max(len(runs) - 1, 1)]]), 2)[0, 0]
        )
        points = [xy(f, 1000 * e) for f, e in enumerate(r.errors_m)] + [xy(len(r.errors_m), 1000 * r.final_m)]
        cv2.polylines(canvas, [np.array(points, np.int32)], False, colour, 1, cv2.LINE_AA)
    cv2.putText(canvas, "translation error (mm) vs frame (0.25 s); red: 5 mm", (left, height - 15),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)  # fmt: skip
    # Final errors: mm against degrees.
    x0, y0, s = 640, top, 220
    cv2.rectangle(canvas, (x0, y0), (x0 + s, y0 + s), (0, 0, 0), 1)
    for r in runs:
        u = int(x0 + min(r.final_m * 1000 / 5.0, 1.0) * s)
        v = int(y0 + s - min(r.final_deg / 2.0, 1.0) * s)
        cv2.circle(canvas, (u, v), 3, (200, 0, 0), -1)
    cv2.putText(canvas, "final: mm (0-5) vs deg (0-2)", (x0 - 10, y0 + s + 20), cv2.FONT_HERSHEY_SIMPLEX,
                0.45, (0, 0, 0), 1)  # fmt: skip
    return np.concatenate([canvas, axes_panel(runs[distinct_start(runs)], height=height)], axis=1)


def distinct_start(runs) -> int:
    """The start whose three axis errors begin farthest apart (their curves do not hide each other)."""
    gaps = [
        min(abs(a - b) for a, b in ((o[0], o[1]), (o[1], o[2]), (o[0], o[2])))
        for o in (r.offsets_m[0] for r in runs)
    ]
    return int(np.argmax(gaps))


def report(runs, seconds: float) -> str:
    final_mm = np.array([1000 * r.final_m for r in runs])
    final_deg = np.array([r.final_deg for r in runs])
    start_mm = np.array([1000 * r.errors_m[0] for r in runs])
    start_deg = np.array([r.errors_deg[0] for r in runs])
    frames = np.array([len(r.errors_m) for r in runs])
    lines = [
        "# PBVS of a simulated gripper to its grasp pose",
        "",
        f"Generated by `python -m experiments.pbvs_convergence --starts {len(runs)}` on "
        f"{datetime.date.today().isoformat()} ({seconds:.0f} s on one CPU core). See the module docstring "
        "for the method. Starts: offsets up to 15 cm (9 cm vertically, at least 5 cm) and rotations up to "
        "25° about random axes around the grasp pose.",
        "",
        "| start | initial mm | initial deg | frames | final mm | final deg |",
        "|---|---|---|---|---|---|",
    ]
    for k in range(len(runs)):
        lines.append(
            f"| {k} | {start_mm[k]:.0f} | {start_deg[k]:.1f} | {frames[k]} | {final_mm[k]:.2f} | {final_deg[k]:.2f} |"
        )
    within = int(np.sum((final_mm < 5.0) & (final_deg < 2.0)))
    lines += [
        "",
        f"**{within} of {len(runs)} starts end within 5 mm and 2° of the grasp pose:** final error at most "
        f"{final_mm.max():.2f} mm and {final_deg.max():.2f}° (median {np.median(final_mm):.2f} mm, "
        f"{np.median(final_deg):.2f}°), within {frames.max()} frames of 0.25 s; "
        f"{sum(r.converged for r in runs)} settled (tracked error below 2 mm and 0.5° for three frames) "
        "before the 20-frame limit. Target: within 5 mm and 2°. What remains is the fiducial's pose estimate "
        "(sub-pixel corners of a 6 cm grid at 0.85 m with a 25 cm baseline), not the control law.",
        "",
        "![convergence](pbvs_convergence.png)",
        "",
        "*Left: the true translation error of every start, frame by frame (log scale; red: 5 mm). Middle: "
        "final errors. Right (the paper's Fig. 8): the position error along the left camera's x, y and z "
        f"axes, frame by frame, for start {distinct_start(runs)}; y (vertical) closes at 0.6 of the "
        "others' gain, so the gripper comes down onto the object last.*",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20, help="random starts (default 20)")
    parser.add_argument("--quick", action="store_true", help="five starts")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parent)
    args = parser.parse_args(argv)
    runs, seconds = run(5 if args.quick else args.starts)
    args.out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out / "pbvs_convergence.png"), figure(runs))
    (args.out / "pbvs_convergence.md").write_text(report(runs, seconds))
    print(
        f"max final error {max(1000 * r.final_m for r in runs):.2f} mm, {max(r.final_deg for r in runs):.2f} deg"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
