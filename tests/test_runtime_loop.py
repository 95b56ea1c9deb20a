"""The live loop: latest-frame hand-over, slow / blocking / failing sinks, stop and end of stream."""

import threading
import time

import numpy as np
import pytest
from runtime_fakes import (
    BlockingSink,
    CountingSource,
    FlakySink,
    SlowSink,
    colour_content,
    passthrough_warper,
)

from runtime import DropPolicy, LiveLoop, Mailbox
from runtime.mailbox import MailboxClosed
from runtime.sinks import NullSink


def test_mailbox_keeps_only_the_newest_item():
    box = Mailbox()
    replaced = [box.put(k) for k in range(100)]
    assert len(box) == 1 and box.dropped == 99 and replaced == [False] + [True] * 99
    assert box.take(0) == 99
    assert box.take(0.01) is None
    box.put("last")
    box.close()
    assert box.take(0) == "last"  # a closed mailbox is drained before it reports closed
    with pytest.raises(MailboxClosed):
        box.take(0)


def test_slow_processing_drops_frames_instead_of_queueing_them():
    """A 200 Hz source into a 40 ms stage: frames are dropped, the mailbox never holds more than one,
    and the latency stays about one processing period instead of growing with a backlog."""
    source = CountingSource(fps=200.0)
    loop = LiveLoop(source, colour_content, passthrough_warper(0.04), NullSink())
    sizes = []
    watcher = threading.Thread(
        target=lambda: [sizes.append(len(loop._capture_box)) or time.sleep(0.002) for _ in range(300)]
    )
    watcher.start()
    result = loop.run(frames=15)
    watcher.join()
    h = result.health
    assert result.frames == 15
    assert max(sizes) <= 1
    assert h["dropped_capture"] > 15  # ~7 source frames per processing period
    warm_up = 1
    assert h["captured"] == warm_up + h["processed"] + h["dropped_capture"] + h["dropped_policy"] + len(
        loop._capture_box
    )
    assert result.latency_ms["p95"] < 3 * 40 + 60  # no backlog: ≈ one period of waiting plus one of work


def test_a_slow_sink_never_blocks_processing():
    """A sink taking 0.3 s per frame: 40 frames are processed in far less than 40 × 0.3 s; the sink
    writes only a few and the rest are dropped at the output stage and its overruns counted."""
    sink = SlowSink(0.3)
    loop = LiveLoop(CountingSource(fps=100.0), colour_content, passthrough_warper(), sink,
                    policy=DropPolicy(sink_timeout_s=0.1))  # fmt: skip
    start = time.perf_counter()
    result = loop.run(frames=40)
    elapsed = time.perf_counter() - start
    h = result.health
    assert result.frames == 40
    assert elapsed < 3.0 < 40 * 0.3
    assert h["written"] <= 8 and h["dropped_output"] >= 30
    assert h["sink_timeouts"] >= 1 and h["sink_timeouts"] == h["written"]
    assert result.fps > 30  # processing kept the source's pace (100 Hz), not the sink's (3 Hz)


def test_a_hung_sink_does_not_hang_shutdown():
    sink = BlockingSink()
    loop = LiveLoop(CountingSource(fps=100.0), colour_content, passthrough_warper(), sink)
    start = time.perf_counter()
    result = loop.run(frames=20, shutdown_timeout_s=0.3)
    assert time.perf_counter() - start < 3.0
    assert sink.entered.is_set() and result.frames == 20
    assert result.health["sink_timeouts"] == 1 and result.health["written"] == 0
    sink.release.set()


def test_a_failing_sink_is_counted_and_the_loop_goes_on():
    sink = FlakySink(every=3)
    loop = LiveLoop(CountingSource(fps=50.0), colour_content, passthrough_warper(), sink)
    result = loop.run(frames=30)
    h = result.health
    assert result.frames == 30
    assert h["sink_errors"] >= 5 and h["sink_errors"] == sink.calls // 3
    assert h["written"] == sink.frames and h["written"] + h["sink_errors"] + h["dropped_output"] == 30
    assert result.errors == h["sink_errors"]


def test_processing_errors_are_counted_and_skipped():
    calls = {"n": 0}

    def content(frame):
        calls["n"] += 1
        if calls["n"] % 4 == 0:
            raise ValueError("segmentation model crashed")
        return frame.colour

    lines = []
    loop = LiveLoop(CountingSource(fps=100.0), content, passthrough_warper(), NullSink(), log=lines.append)
    result = loop.run(frames=12)
    assert result.frames == 12 and result.health["process_errors"] >= 3
    assert any("segmentation model crashed" in line for line in lines)


def test_stop_from_another_thread_and_progress_lines():
    lines = []
    sink = NullSink()
    loop = LiveLoop(CountingSource(fps=100.0), colour_content, passthrough_warper(), sink, log=lines.append,
                    log_every_s=0.1)  # fmt: skip
    threading.Timer(0.6, loop.stop).start()
    result = loop.run()
    assert 20 < result.frames < 100 and result.health["state"] == "stopped"
    assert sink.frames == result.health["written"] == result.frames
    assert len(lines) >= 3 and all(line.startswith("live: ") and "fps" in line for line in lines)


def test_a_finite_source_ends_the_run_and_latency_is_measured():
    sink = NullSink()
    loop = LiveLoop(CountingSource(fps=None, limit=25), colour_content, passthrough_warper(), sink)
    result = loop.run(frames=1000)
    assert 0 < result.frames <= 24  # the first frame warmed the stages up
    assert np.array_equal(sink.last, np.full((12, 16, 3), sink.last[0, 0, 0], np.uint8))
    assert (
        result.latency_ms["p50"] is not None
        and 0 < result.latency_ms["p50"] <= result.latency_ms["p95"] < 100
    )
    assert set(result.summary()) == {"frames", "fps", "latency_ms", "dropped", "errors", "health"}
