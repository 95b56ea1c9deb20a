"""The live loop on the simulated Kinect v2 rig: 512×424 depth → 1280×800 projector, null sink.

Method: the sim source pre-renders 30 frames of the moving scene and plays them at 120 Hz (faster than
the goal, so that the loop's own rate is measured); the demo content (spotlight + grid) is warped by
``diffprocam.render.Warper`` and handed to the null sink. After one untimed warm-up frame (JIT
compilation), ``FRAMES`` frames (200; ``BENCH_LIVE_FRAMES``) are processed; the row's time is the mean
period 1000 / fps and the note gives capture-to-output latency p50/p95. Baseline, measured in the same run: the warp alone on one
frame, single-threaded (``bench.timing.median_ms``). Goal: ≥ 60 fps, latency p95 ≤ 25 ms.
A second row runs the same loop with a warp that costs nothing: the runtime's own capacity and overhead,
against the 120 Hz source period.
"""

import os

import numpy as np

from bench.timing import median_ms

FRAMES = int(os.environ.get("BENCH_LIVE_FRAMES", "200"))  # a sustained rate, not a burst


def run() -> list[dict]:
    from diffprocam.cli.live import _content
    from diffprocam.render import Warper
    from runtime import LiveLoop
    from runtime.sinks import NullSink
    from runtime.sources import SimSource

    source = SimSource(fps=120.0, cycle=30)
    warper = Warper(source.rig.procam, camera_size=source.camera_size)
    content = _content("demo")
    frame = source.read()
    image = content(frame)
    warp_ms = median_ms(lambda: warper(frame.depth, image), repeats=5)
    result = LiveLoop(source, content, warper, NullSink()).run(frames=FRAMES)
    w, h = source.camera_size
    pw, ph = warper.projector_size
    lat = result.latency_ms
    # The runtime alone: the same source, content and sink with a warp that costs nothing (a fixed
    # 1280x800 image): what the loop machinery sustains when the warp keeps up.
    fixed = np.zeros((warper.projector_size[1], warper.projector_size[0], 3), np.uint8)
    machinery = LiveLoop(source, content, lambda depth, image: fixed, NullSink()).run(frames=4 * FRAMES)
    return [
        {
            "case": f"live loop machinery {w}x{h} -> {pw}x{ph}, zero-cost warp, 120 Hz source",
            "median_ms": 1e3 / machinery.fps if machinery.fps else float("inf"),
            "baseline": "120 Hz source period",
            "baseline_ms": 1e3 / 120.0,
            "note": f"{machinery.fps:.1f} fps, latency p50 {machinery.latency_ms['p50']:.1f} ms "
            f"p95 {machinery.latency_ms['p95']:.1f} ms, {machinery.frames} frames, dropped {machinery.dropped}",
        },
        {
            "case": f"live loop sim {w}x{h} -> {pw}x{ph}, null sink (period = 1/fps)",
            "median_ms": 1e3 / result.fps if result.fps else float("inf"),
            "baseline": "warp alone, single-threaded",
            "baseline_ms": warp_ms,
            "note": f"{result.fps:.1f} fps, latency p50 {lat['p50']:.1f} ms p95 {lat['p95']:.1f} ms, "
            f"{result.frames} frames, dropped {result.dropped}; goal >= 60 fps, p95 <= 25 ms",
        },
    ]
