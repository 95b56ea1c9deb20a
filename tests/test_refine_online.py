"""Online refinement: the live loop on a simulated closed loop (the camera films what the loop projects)
whose projector is knocked at the loop's frame 100; the background refiner must notice and swap in a
calibration within 0.5 px of the true one within 10 s of frames, without slowing the loop: 30 fps where
the machine runs the loop alone at 30 fps."""

import numpy as np
import pytest

from diffprocam.render import Warper, projector_mapping_error, projector_visibility
from runtime.loop import LiveLoop
from runtime.refine import CyclingContent, FeedbackSink, LiveRefiner
from runtime.sinks import NullSink
from runtime.sources import PhotometricSimSource


@pytest.fixture(scope="module")
def run():
    alone = 90  # frames of the loop without a refiner first: the frame rate this machine allows
    source = PhotometricSimSource(scale=0.5, fps=30.0, bump_at=alone + 100, seed=0)
    warper = Warper(source.rig, camera_size=source.camera_size)
    sink = FeedbackSink(NullSink(), source)
    baseline = LiveLoop(source, CyclingContent(source.camera_size), warper, sink).run(frames=alone)
    lines = []
    refiner = LiveRefiner(source.rig, warper, log=lines.append)
    refiner.warm_up()
    loop = LiveLoop(source, CyclingContent(source.camera_size), warper, sink, observer=refiner.observe)
    refiner.start()
    try:
        result = loop.run(frames=100 + 330)
    finally:
        refiner.stop()
    return {"source": source, "refiner": refiner, "result": result, "lines": lines, "alone": baseline}


def _error(calibration, source):
    truth = source.bumped
    lit = projector_visibility(truth, source.true_depth)
    return projector_mapping_error(calibration, truth, source.true_depth, lit)


def test_the_refiner_recovers_the_knocked_projector_within_ten_seconds(run):
    source, refiner = run["source"], run["refiner"]
    print("\n".join(run["lines"]))
    kinds = [e.kind for e in refiner.events]
    assert kinds[0] == "baseline" and "drift" in kinds and "swap" in kinds
    drift = next(e for e in refiner.events if e.kind == "drift")
    assert drift.frame >= source.bump_at  # no false alarm before the knock
    assert np.nanmean(_error(source.rig, source)) > 3.0  # the knock is worth pixels (of a 640x400 projector)
    swaps = [e for e in refiner.events if e.kind == "swap"]
    error = np.nanmean(_error(refiner.calibration, source))
    frames_after = swaps[-1].loop_frame + 1 - source.bump_at  # frames the loop had shown since the knock
    print(
        f"mapping error after {len(swaps)} swap(s): {error:.3f} px, {frames_after} frames "
        f"({frames_after / 30:.1f} s at 30 fps; {swaps[-1].t - source.bump_time:.1f} s of wall time) after the knock"
    )
    assert error < 0.5
    assert frames_after <= 300  # 10 s of frames at 30 fps


def test_the_loop_keeps_its_frame_rate_while_refining(run):
    result, alone = run["result"], run["alone"]
    print(f"loop alone {alone.fps:.1f} fps, with the refiner {result.fps:.1f} fps")
    assert result.frames == 430 and result.errors == 0
    assert result.fps >= 0.85 * alone.fps  # the refiner costs the loop at most 15 %
    if alone.fps < 30.0 * 0.97:
        pytest.skip(f"this machine runs the loop alone at {alone.fps:.1f} fps: 30 fps cannot be shown here")
    assert result.fps >= 30.0 * 0.97  # the source's own pacing: 30 fps less a few ms of clock slack
