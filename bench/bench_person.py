"""The depth person tracker per 512×424 frame, against ground-plane clustering on the same frames.

Method: the turning-robot sequence (:func:`diffprocam.sim.turning_robot_sequence`: the robot turning
±57° while the person walks 1.2–4 m away past two cabinets, a pole and a crate, leaves the view and
comes back) is rendered at 512×424, 80 frames at 10 Hz, before timing. Every frame is timed as one
``update`` call (with the robot's odometry), and the row gives the median over all frames: frames
tracking the person, and frames searching the whole image for one (the dearest case). Baseline, in the
same run, timed in turns with it frame by frame: :class:`~diffprocam.perceive.ClusterPersonDetector`, the depth stage of PCL's ground-based
people detector (floor removal, clustering on a floor grid, size limits), on the same frames. The
note gives both detectors' detection and false-report rates against the simulator's truth.
Goal: ≤ 10 ms per frame.
"""

import statistics
import time

import numpy as np


def _per_frame(updates, frames):
    """Each of ``updates`` on every frame, in turns frame by frame (both see the same machine load):
    per update, the times (ms) and the tracks."""
    times, tracks = [[] for _ in updates], [[] for _ in updates]
    for frame in frames:
        for update, t, out in zip(updates, times, tracks, strict=True):
            start = time.perf_counter()
            out.append(update(frame))
            t.append((time.perf_counter() - start) * 1e3)
    return times, tracks


def run() -> list[dict]:
    from diffprocam.perceive import ClusterPersonDetector, PersonTracker
    from diffprocam.pipelines import score_person_tracks, simulated_person_frames

    camera, frames = simulated_person_frames(80, rate_hz=10.0, seed=1, with_truth=True)
    frames = list(frames)
    truths = [f[5] for f in frames]
    tracker, baseline = PersonTracker(camera), ClusterPersonDetector(camera)
    warm = PersonTracker(camera), ClusterPersonDetector(camera)
    _per_frame([lambda f: warm[0].update(f[2], f[1], f[4]), lambda f: warm[1].update(f[2], f[1])], frames[:3])
    (ours_ms, base_ms), (ours, base) = _per_frame(
        [lambda f: tracker.update(f[2], f[1], f[4]), lambda f: baseline.update(f[2], f[1])], frames
    )
    a, b = score_person_tracks(ours, truths), score_person_tracks(base, truths)
    return [
        {
            "case": f"person tracker {camera.width}x{camera.height} depth, turning robot (per frame)",
            "median_ms": statistics.median(ours_ms),
            "baseline": "ground-plane clustering (PCL people, depth stage)",
            "baseline_ms": statistics.median(base_ms),
            "note": f"{len(frames)} frames; p95 {np.percentile(ours_ms, 95):.1f} ms; detection "
            f"{100 * a['detection_rate']:.0f} % vs {100 * b['detection_rate']:.0f} %, false reports "
            f"{100 * a['false_report_rate']:.1f} % vs {100 * b['false_report_rate']:.1f} %, mean error "
            f"{a['mean_error_m']:.3f} vs {b['mean_error_m']:.3f} m; goal <= 10 ms",
        }
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
