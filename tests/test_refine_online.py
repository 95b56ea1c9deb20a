"""Online refinement: the live loop on a simulated closed loop (the camera films what the loop projects)
whose projector is knocked at the loop's frame 100; the background refiner must notice and swap in a
calibration within 0.5 px of the true one within 10 s of frames (300 frames at 30 fps), without slowing
the loop: 30 fps over the run, and no second below 27 fps where the machine runs the loop alone at
30 fps in every second."""

import socket
import time

import numpy as np
import pytest

from diffprocam.render import Warper, projector_mapping_error, projector_visibility
from runtime.loop import LiveLoop
from runtime.refine import CyclingContent, FeedbackSink, LiveRefiner
from runtime.sinks import NullSink
from runtime.sources import PhotometricSimSource

_FPS = 30.0
_SLACK = 0.97  # the source's own pacing: 30 fps less a few ms of clock slack


def _timed(times, observer=None):
    """An observer that notes when each processed frame ended (and hands it on to ``observer``)."""

    def observe(frame, shown):
        times.append(time.perf_counter())
        if observer is not None:
            observer(frame, shown)

    return observe


def _slowest_second(times) -> float:
    """The lowest frame rate over any run of 30 consecutive processed frames (about a second)."""
    t = np.asarray(times)
    n = int(_FPS)
    return float(np.min((n - 1) / (t[n - 1 :] - t[: -(n - 1)])))


@pytest.fixture(scope="module")
def run():
    alone = 90  # frames of the loop without a refiner first: the frame rate this machine allows
    source = PhotometricSimSource(scale=0.5, fps=_FPS, bump_at=None, seed=0)
    warper = Warper(source.rig, camera_size=source.camera_size)
    sink = FeedbackSink(NullSink(), source)
    alone_times, times = [], []
    baseline = LiveLoop(source, CyclingContent(source.camera_size), warper, sink,
                        observer=_timed(alone_times)).run(frames=alone)  # fmt: skip
    source.bump_at = source._index + 100  # the knock: the 101st frame the source renders for the loop below
    lines = []
    refiner = LiveRefiner(source.rig, warper, log=lines.append)
    refiner.warm_up()
    loop = LiveLoop(
        source, CyclingContent(source.camera_size), warper, sink, observer=_timed(times, refiner.observe)
    )
    refiner.start()
    try:
        result = loop.run(frames=100 + 330)
    finally:
        refiner.stop()
    return {"source": source, "refiner": refiner, "result": result, "lines": lines, "alone": baseline,
            "alone_times": alone_times, "times": times}  # fmt: skip


def _error(calibration, source):
    truth = source.bumped
    lit = projector_visibility(truth, source.true_depth)
    return projector_mapping_error(calibration, truth, source.true_depth, lit)


@pytest.mark.slow  # 2-6 min on a loaded 2-core machine: the simulated source and the compilation
def test_the_refiner_recovers_the_knocked_projector_within_ten_seconds(run):
    source, refiner = run["source"], run["refiner"]
    print("\n".join(run["lines"]))
    kinds = [e.kind for e in refiner.events]
    assert kinds[0] == "baseline" and "drift" in kinds and "swap" in kinds
    drift = next(e for e in refiner.events if e.kind == "drift")
    assert drift.frame >= source.bump_at  # no false alarm before the knock
    assert np.nanmean(_error(source.rig, source)) > 3.0  # the knock is worth pixels (of a 640x400 projector)
    swaps = [e for e in refiner.events if e.kind == "swap"]
    error = _error(refiner.calibration, source)
    frames_after = swaps[-1].loop_frame + 1 - source.bump_at  # frames of the sequence since the knock
    wall = swaps[-1].t - source.bump_time
    print(
        f"mapping error after {len(swaps)} swap(s): {np.nanmean(error):.3f} px mean, "
        f"{np.nanpercentile(error, 95):.3f} px p95, {frames_after} frames ({frames_after / _FPS:.1f} s at 30 fps; "
        f"{wall:.1f} s of wall time at this machine's frame rate) after the knock at frame {source.bump_at}; "
        f"drift detected {drift.loop_frame + 1 - source.bump_at} frames after it"
    )
    assert np.nanmean(error) < 0.5
    assert frames_after <= 10 * _FPS  # 10 s of frames at 30 fps
    if run["alone"].fps >= _FPS * _SLACK:
        assert wall <= 10.0  # where the loop runs at 30 fps, frames are seconds


@pytest.mark.slow
def test_the_loop_keeps_its_frame_rate_while_refining(run):
    result, alone = run["result"], run["alone"]
    slowest, slowest_alone = _slowest_second(run["times"]), _slowest_second(run["alone_times"])
    print(
        f"loop alone {alone.fps:.1f} fps (slowest second {slowest_alone:.1f}), with the refiner {result.fps:.1f} "
        f"fps (slowest second {slowest:.1f})"
    )
    assert result.frames == 430 and result.errors == 0
    assert len(run["times"]) == 430
    assert result.fps >= 0.85 * alone.fps  # the refiner costs the loop at most 15 %
    if alone.fps < _FPS * _SLACK:
        pytest.skip(f"this machine runs the loop alone at {alone.fps:.1f} fps: 30 fps cannot be shown here")
    assert result.fps >= _FPS * _SLACK
    # No second of the run stalls: a refinement that held the loop up (a compilation in the loop, the
    # refinement at the loop's priority) drops the slowest second to 10-20 fps. With the refinement in
    # its low-priority process the slowest second was 29.4-29.6 fps with nothing else running; other
    # jobs on the cores cost the loop frames whatever the refiner does (docs/refine.md).
    if slowest_alone >= _FPS * _SLACK:
        assert slowest >= 0.9 * _FPS
    assert slowest >= 0.8 * _FPS


def test_the_worker_answers_whatever_the_default_socket_timeout():
    """A default socket timeout (rospy sets one) would make the socket pair to the worker non-blocking,
    and the first answer a BlockingIOError."""
    previous = socket.getdefaulttimeout()
    socket.setdefaulttimeout(0.5)
    try:
        source = PhotometricSimSource(scale=0.5, fps=_FPS, bump_at=None, seed=0)
        refiner = LiveRefiner(source.rig, Warper(source.rig, camera_size=source.camera_size))
        refiner.warm_up()
        refiner.stop()
    finally:
        socket.setdefaulttimeout(previous)
