"""The depth touch detector per 512×424 frame, against the paper's MOG2 + colour route on the same frames.

Method: the hand simulator renders a two-hand session (the Kinect-v2-like camera 0.95 m from a table
tilted 35°, two hands tapping 8 points each, hovering between taps; depth and the registered colour
image) before timing. Each detector first learns the empty surface (30 frames, untimed); then every
frame of the session is timed as one ``update`` call, and the row gives the median over those frames
(frames with and without hands, one and two touches). Baseline, in the same run: the paper's colour
route, :class:`~diffprocam.perceive.ColourTouchDetector` (MOG2 background subtraction + skin filter +
six sections), on the colour frames of the same session. Goal: ≤ 5 ms per frame. The note adds the
detector's median CPU time per frame (``time.process_time``, every thread of the process): on shared cores
the wall time includes the time the process waits for one, which the CPU time does not.
"""

import statistics
import time

import numpy as np


def _per_frame_ms(update, frames) -> tuple[list[float], list[float]]:
    """Wall and CPU milliseconds of each ``update(frame)``."""
    wall, cpu = [], []
    for frame in frames:
        start, start_cpu = time.perf_counter(), time.process_time()
        update(frame)
        wall.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - start_cpu) * 1e3)
    return wall, cpu


def run() -> list[dict]:
    from diffprocam.perceive import ColourTouchDetector, TouchDetector, UiLayout
    from diffprocam.pipelines import simulate_touch

    session = simulate_touch(seed=2, hands=2, n_points=8, distance_m=0.95, tilt_deg=35.0)
    rng = np.random.default_rng(0)
    rendered = [session.renderer.render(hands, rng, colour=True) for hands in session.sequence.poses]
    depth = [d for d, _ in rendered]
    colour = [c for _, c in rendered]
    learn = session.sequence.empty_frames
    camera = session.camera
    detector = TouchDetector(camera)
    for d in depth[:learn]:
        detector.update(d)
    w, h = 0.30, 0.18
    corners = session.surface.to_camera(
        np.array([[-w / 2, -h / 2, 0], [w / 2, -h / 2, 0], [w / 2, h / 2, 0], [-w / 2, h / 2, 0]])
    )
    colour_detector = ColourTouchDetector(
        UiLayout.from_corners(corners).with_grid(3, 2).outlines_image(camera), camera.size[::-1]
    )
    for c in colour[:learn]:
        colour_detector.update(c)
    ours, ours_cpu = _per_frame_ms(detector.update, depth[learn:])
    touches = sum(len(detector.update(d).touches) > 0 for d in depth[learn:])
    baseline, _ = _per_frame_ms(colour_detector.update, colour[learn:])
    p95 = float(np.percentile(ours, 95))
    return [
        {
            "case": f"touch detector {camera.width}x{camera.height} depth, two hands (per frame)",
            "median_ms": statistics.median(ours),
            "baseline": "MOG2 + colour filter, six sections (the paper's route)",
            "baseline_ms": statistics.median(baseline),
            "note": f"{len(ours)} frames, {touches} with touches; p95 {p95:.2f} ms; CPU time median "
            f"{statistics.median(ours_cpu):.2f} ms (all of the process's threads); goal <= 5 ms",
        }
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
