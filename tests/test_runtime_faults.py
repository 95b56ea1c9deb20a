"""Fault injection: each fault kind is injected deterministically and the live loop counts every one."""

import numpy as np
import pytest
from runtime_fakes import CountingSource, colour_content, passthrough_warper

from runtime import DropPolicy, FaultInjector, FaultPlan, LiveLoop, SourceDisconnected
from runtime.sinks import NullSink

NONE = dict(invalid_depth=0.0, missing=0.0, late=0.0, duplicated=0.0, disconnect_every=0)


def only(**kw):
    return FaultPlan(**{**NONE, **kw})


def read_all(source, n):
    """``n`` reads, disconnects recorded as the string ``"disconnected"``."""
    out = []
    for _ in range(n):
        try:
            out.append(source.read())
        except SourceDisconnected:
            out.append("disconnected")
    return out


def run_loop(plan, frames=80, fps=200.0):
    source = FaultInjector(CountingSource(fps=fps), plan)
    loop = LiveLoop(
        source, colour_content, passthrough_warper(), NullSink(), policy=DropPolicy(late_after_s=0.1)
    )
    result = loop.run(frames=frames)
    return source.injected, result.health, result


class HalfBlindSource(CountingSource):
    """Frames whose left 60 % has no measurement (a sensor that misses a whole region)."""

    def read(self):
        frame = super().read()
        frame.depth[:, : int(0.6 * self.shape[1])] = 0.0
        return frame


def test_invalid_patches_land_on_measured_pixels():
    """A patch over pixels the sensor already missed would hide the fault: each one takes at least ¾ of
    its area from pixels that had a measurement, so the frame misses clearly more than usual."""
    source = FaultInjector(
        HalfBlindSource(shape=(40, 50), fps=None), only(invalid_depth=1.0, patch_area=(0.05, 0.1), seed=5)
    )
    for frame in read_all(source, 40)[1:]:  # the first frame is clean
        newly = ~(np.isfinite(frame.depth) & (frame.depth > 0))[:, 30:]
        assert newly.mean() * 0.4 >= 0.75 * 0.05  # of the image: ≥ ¾ of the smallest patch


def test_invalid_depth_patches():
    source = FaultInjector(CountingSource(shape=(40, 50), fps=None), only(invalid_depth=0.5, seed=3))
    frames = read_all(source, 60)
    hit = [f for f in frames if not np.all(f.depth == 2.0)]
    assert len(hit) == source.injected["invalid_depth"] > 15
    kinds = set()
    for f in hit:
        bad = ~(np.isfinite(f.depth) & (f.depth > 0))
        assert 0.04 <= bad.mean() <= 0.21  # one rectangle of 5–20 % of the image
        kinds.add("nan" if np.isnan(f.depth).any() else "zero")
    assert kinds == {"nan", "zero"}
    injected, health, _ = run_loop(only(invalid_depth=0.2, seed=1))
    assert health["invalid_depth"] == injected["invalid_depth"] > 0
    assert health["dropped_policy"] == 0  # a patch is counted but still projected (the warp leaves it dark)


def test_missing_frames_leave_gaps():
    source = FaultInjector(CountingSource(fps=None), only(missing=0.2, seed=4))
    indices = [f.index for f in read_all(source, 80)]
    gaps = int(np.sum(np.diff(indices) - 1))
    assert gaps == source.injected["missing"] > 5 and np.all(np.diff(indices) >= 1)
    injected, health, _ = run_loop(only(missing=0.2, seed=2))
    assert health["missing"] == injected["missing"] > 0


def test_late_frames_keep_their_capture_time():
    source = FaultInjector(CountingSource(fps=None), only(late=1.0, late_s=0.03))
    source.read()  # the first frame is always clean (the loop's baseline)
    frame = source.read()
    import time

    assert time.perf_counter() - frame.t_capture >= 0.03
    injected, health, _ = run_loop(only(late=0.1, late_s=0.15, seed=5))
    assert health["late"] == injected["late"] > 0


def test_duplicated_frames_are_delivered_twice_and_dropped():
    source = FaultInjector(CountingSource(fps=None), only(duplicated=0.2, seed=6))
    frames = read_all(source, 60)
    repeats = sum(a.index == b.index and a is b for a, b in zip(frames, frames[1:], strict=False))
    assert repeats == source.injected["duplicated"] > 5
    injected, health, _ = run_loop(only(duplicated=0.2, seed=7))
    assert health["duplicated"] == injected["duplicated"] > 0
    assert health["dropped_policy"] == injected["duplicated"]


def test_a_disconnected_source_comes_back():
    source = FaultInjector(CountingSource(fps=None), only(disconnect_every=10, disconnect_reads=3))
    frames = read_all(source, 40)
    assert frames[10:13] == ["disconnected"] * 3 and frames[13].index == 10  # no frame lost
    assert source.injected["disconnects"] == 3
    injected, health, result = run_loop(only(disconnect_every=15, disconnect_reads=4), frames=60)
    assert health["disconnects"] == health["reconnects"] == injected["disconnects"] >= 3
    assert health["missing"] == 0 and result.frames == 60


def test_faults_are_deterministic_in_the_seed():
    def trace(seed):
        source = FaultInjector(
            CountingSource(fps=None), FaultPlan(late_s=0.0, disconnect_every=25, seed=seed)
        )
        out = read_all(source, 120)
        return [
            f if isinstance(f, str) else (f.index, float(np.nansum(f.depth))) for f in out
        ], source.injected

    assert trace(11) == trace(11)
    assert trace(11) != trace(12)


def test_rates_are_validated():
    with pytest.raises(ValueError, match="sum to"):
        FaultPlan(invalid_depth=0.6, missing=0.6)


def test_every_fault_at_once_300_frames():
    injected, health, result = run_loop(
        FaultPlan(late_s=0.15, disconnect_every=60, seed=0), frames=300, fps=300.0
    )
    assert result.frames == 300
    for kind in ("invalid_depth", "missing", "late", "duplicated", "disconnects"):
        assert health[kind] == injected[kind] > 0, kind
    assert health["reconnects"] == health["disconnects"] and result.errors == 0


def test_drop_policy_refuses_mostly_invalid_and_stale_frames():
    plan = only(invalid_depth=0.3, patch_area=(0.6, 0.7), seed=8)
    source = FaultInjector(CountingSource(fps=200.0), plan)
    policy = DropPolicy(max_invalid_fraction=0.3)
    result = LiveLoop(source, colour_content, passthrough_warper(), NullSink(), policy=policy).run(frames=40)
    assert (
        result.health["dropped_policy"]
        == result.health["invalid_depth"]
        == source.injected["invalid_depth"]
        > 0
    )

    source = FaultInjector(CountingSource(fps=200.0), only(late=0.3, late_s=0.06, seed=9))
    policy = DropPolicy(max_age_s=0.04)
    result = LiveLoop(source, colour_content, passthrough_warper(), NullSink(), policy=policy).run(frames=40)
    h = result.health
    # A held-back frame is refused as stale (or replaced by the fresh one right behind it).
    assert h["dropped_policy"] > 0 and source.injected["late"] > 0 and result.frames == 40
    assert result.latency_ms["p95"] < 40 + 20  # nothing older than max_age_s was projected
