"""The live loop: depth in, projector frames out, at the rate the slowest stage allows, for hours.

Three stages run concurrently and hand over through single-slot :class:`~runtime.mailbox.Mailbox` es:

    capture thread ──▶ [mailbox] ──▶ processing (content → warp) ──▶ [mailbox] ──▶ output thread ──▶ sink

Each stage takes the *newest* frame its mailbox holds; a frame that is replaced before it is taken is
dropped and counted. So a slow stage lowers the frame rate but never builds a backlog: memory stays
bounded and the capture-to-output latency is at most about one period of each stage. The processing
stage never waits for the sink, so a sink that stalls only drops output frames.

Faults are counted, never fatal: the capture thread checks every frame's sequence number (a gap is a
missing frame, a repeat a duplicate), its age on arrival (late) and its depth coverage (invalid), retries
a disconnected source with exponential backoff, and the output thread counts sink errors and writes that
overrun the sink timeout. :class:`DropPolicy` says which faulty frames are not projected. One fault
ends the run: a sink that cannot open at all (no such display) could never show a frame, so the loop
stops and :meth:`LiveLoop.run` raises :class:`~runtime.SinkUnavailable` instead of counting errors.
"""

import collections
import dataclasses
import threading
import time
from collections.abc import Callable

import numpy as np

from .errors import SinkUnavailable, SourceDisconnected, SourceExhausted
from .frames import Frame, invalid_depth_fraction
from .health import Health
from .mailbox import Mailbox, MailboxClosed
from .protocols import Sink, Source, ThreadBoundSink

_POLL_S = 0.05  # how often blocked stages look at the stop flag


@dataclasses.dataclass(frozen=True)
class DropPolicy:
    """Which frames the loop counts as faulty and which of those it does not project.

    **Fields:** ``late_after_s``: a frame older than this when it reaches the loop is *late* (counted);
    ``max_age_s``: a frame older than this when processing starts is stale and dropped (``None``: never;
    projecting a stale frame onto a moving scene misaligns it, but on a machine slower than the source
    every frame is older than one processing period); ``invalid_threshold``: a frame whose fraction of pixels
    without depth exceeds the source's usual fraction (the median of its last 31 frames) by more than this
    counts as *invalid depth*; ``max_invalid_fraction``: a frame missing more than this fraction is
    dropped (the projector keeps showing the previous frame); ``drop_duplicates``: a repeated sequence
    number is not processed again; ``sink_timeout_s``: a write that takes longer counts as a sink timeout;
    ``retry_initial_s`` / ``retry_max_s``: backoff between reads of a disconnected source (doubling).
    """

    late_after_s: float = 0.05
    max_age_s: float | None = None
    invalid_threshold: float = 0.02
    max_invalid_fraction: float = 0.5
    drop_duplicates: bool = True
    sink_timeout_s: float = 0.1
    retry_initial_s: float = 0.01
    retry_max_s: float = 0.5


@dataclasses.dataclass(frozen=True)
class LoopResult:
    """What a finished run measured.

    **Fields:** ``frames``: frames processed; ``fps``: processed frames per second after the first
    (the first one carries start-up effects); ``latency_ms``: ``{"p50", "p95"}`` capture-to-output
    latency of written frames; ``dropped``: frames dropped anywhere; ``errors``: source, processing and
    sink errors; ``health``: :meth:`Health.snapshot`; ``wall_s``: duration of the run.
    """

    frames: int
    fps: float
    latency_ms: dict
    dropped: int
    errors: int
    health: dict
    wall_s: float

    def summary(self) -> dict:
        """The one-line JSON summary of ``diffprocam live --json``."""
        return {
            "frames": self.frames,
            "fps": round(self.fps, 2),
            "latency_ms": self.latency_ms,
            "dropped": self.dropped,
            "errors": self.errors,
            "health": self.health,
        }


class LiveLoop:
    """Capture → content → warp → sink, with latest-frame hand-over, fault counting and clean shutdown.

    **Arguments:** ``source``: a :class:`~runtime.Source` (``read() -> Frame | None``, ``None``: no
    frame in time, raising :class:`SourceDisconnected` while the device is gone and
    :class:`SourceExhausted` at the end of a finite recording); ``content``: ``frame -> uint8 (h, w, 3)``
    camera-space image to project; ``warper``: ``(depth_m, image) -> uint8 (Hp, Wp, 3)`` (a
    :class:`diffprocam.render.Warper`); ``sink``: a :class:`~runtime.Sink` (``write(image)``), whose
    ``open()`` the output thread calls before its first write when it is a
    :class:`~runtime.ThreadBoundSink`; ``policy``: a :class:`DropPolicy`; ``log``: called with a
    progress line every ``log_every_s`` seconds (``None``: quiet); ``warmup``: process one frame before
    timing starts (JIT compilation is not a frame time); ``observer``: called as ``observer(frame, shown)``
    after each processed frame, with the projector image that was on while the frame's colour was
    exposed (``frame.shown``, else the last image written before ``frame.t_capture``; ``None`` before the
    first write) — a background refiner's input (:class:`runtime.refine.LiveRefiner`); it must return at
    once, its errors are counted and never stop the loop.

    The processing stage runs in the thread that calls :meth:`run`; a loop runs once.
    """

    def __init__(
        self,
        source: Source,
        content: Callable[[Frame], np.ndarray],
        warper: Callable[[np.ndarray, np.ndarray], np.ndarray],
        sink: Sink,
        policy: DropPolicy = DropPolicy(),
        log: Callable[[str], None] | None = None,
        log_every_s: float = 2.0,
        warmup: bool = True,
        observer: Callable[[Frame, np.ndarray | None], None] | None = None,
    ):
        self.source, self.content, self.warper, self.sink = source, content, warper, sink
        self.observer = observer
        self._written = collections.deque(maxlen=8)  # (perf_counter() at the end of a write, image)
        self.policy = policy
        self.log, self.log_every_s, self.warmup = log, log_every_s, warmup
        self.health = Health()
        self._stop = threading.Event()
        self._capture_box = Mailbox()
        self._output_box = Mailbox()
        self._last_index: int | None = None
        self._invalid_history = collections.deque(maxlen=31)
        self._first_done: float | None = None  # perf_counter() at the end of the first processed frame
        self._last_done: float | None = None
        self._n_done = 0
        self._sink_failure: SinkUnavailable | None = None  # set by the output thread when open() fails

    def stop(self) -> None:
        """Ask a running loop to finish (thread-safe; returns at once, :meth:`run` returns soon after)."""
        self._stop.set()

    # --- capture ---------------------------------------------------------------------------------------

    def _read_with_retry(self) -> Frame | None:
        """One frame from the source, riding out disconnects with exponential backoff."""
        delay, outage = self.policy.retry_initial_s, False
        while not self._stop.is_set():
            start = time.perf_counter()
            try:
                frame = self.source.read()
            except SourceDisconnected:
                if not outage:
                    outage = True
                    self.health.count("disconnects")
                    self.health.state = "source disconnected"
                self._stop.wait(delay)
                delay = min(2 * delay, self.policy.retry_max_s)
                continue
            except SourceExhausted:
                raise
            except Exception:  # a driver hiccup: count it, keep reading
                self.health.count("source_errors")
                self._stop.wait(delay)
                continue
            if outage:
                self.health.count("reconnects")
                self.health.state = "running"
            if frame is None:
                self.health.count("source_timeouts")
                continue
            self.health.time("capture", time.perf_counter() - start)
            return frame
        return None

    def _admit(self, frame: Frame) -> bool:
        """Count the frame's faults; whether the drop policy lets it through."""
        h, p = self.health, self.policy
        h.count("captured")
        if self._last_index is not None and frame.index <= self._last_index:
            h.count("duplicated")
            if p.drop_duplicates:
                h.count("dropped_policy")
                return False
        else:
            if self._last_index is not None and frame.index > self._last_index + 1:
                h.count("missing", frame.index - self._last_index - 1)
            self._last_index = frame.index
        if time.perf_counter() - frame.t_capture > p.late_after_s:
            h.count("late")
        invalid = invalid_depth_fraction(frame.depth)
        # A sensor always misses some pixels (edges, black or shiny surfaces): a frame is faulty when it
        # misses clearly more than the source usually does (the median of its recent frames).
        # The first frame only sets that baseline.
        typical = float(np.median(self._invalid_history)) if self._invalid_history else invalid
        self._invalid_history.append(invalid)
        if invalid > typical + p.invalid_threshold:
            h.count("invalid_depth")
        if invalid > p.max_invalid_fraction:
            h.count("dropped_policy")
            return False
        return True

    def _capture(self) -> None:
        try:
            while not self._stop.is_set():
                frame = self._read_with_retry()
                if frame is not None and self._admit(frame) and self._capture_box.put(frame):
                    self.health.count("dropped_capture")
        except SourceExhausted:
            pass
        finally:
            self._capture_box.close()

    # --- output ----------------------------------------------------------------------------------------

    def _output(self) -> None:
        if isinstance(self.sink, ThreadBoundSink):
            try:
                self.sink.open()
            except Exception as error:
                self.health.count("sink_errors")
                failure = SinkUnavailable(f"the sink cannot open: {str(error) or type(error).__name__}")
                failure.__cause__ = error
                self._sink_failure = failure
                self._stop.set()
                return
        while True:
            try:
                item = self._output_box.take(_POLL_S)
            except MailboxClosed:
                return
            if item is None:
                continue
            frame, image = item
            start = time.perf_counter()
            try:
                self.sink.write(image)
            except Exception:
                self.health.count("sink_errors")
                continue
            end = time.perf_counter()
            self.health.time("sink", end - start)
            if end - start > self.policy.sink_timeout_s:
                self.health.count("sink_timeouts")
            self.health.time("latency", end - frame.t_capture)
            self.health.count("written")
            if self.observer is not None:
                self._written.append((end, image))

    # --- processing ------------------------------------------------------------------------------------

    def _process(self, frame: Frame) -> np.ndarray | None:
        try:
            start = time.perf_counter()
            image = self.content(frame)
            mid = time.perf_counter()
            projected = self.warper(frame.depth, image)
            end = time.perf_counter()
        except Exception as error:
            self.health.count("process_errors")
            if self.log:
                self.log(f"live: processing frame {frame.index} failed: {type(error).__name__}: {error}")
            return None
        self.health.time("content", mid - start)
        self.health.time("warp", end - mid)
        return projected

    def _observe(self, frame: Frame) -> None:
        shown = frame.shown
        if shown is None:
            before = [image for t, image in list(self._written) if t <= frame.t_capture]
            shown = before[-1] if before else None
        try:
            self.observer(frame, shown)
        except Exception:
            self.health.count("process_errors")  # the observer is part of processing a frame

    def _warm_up(self) -> None:
        """Process frames untimed until one succeeds (its faults are counted, it is not output)."""
        while not self._stop.is_set():
            frame = self._read_with_retry()
            if frame is None or (self._admit(frame) and self._process(frame) is not None):
                return

    def _progress(self) -> str:
        c = self.health.counts()
        lat = self.health.percentiles_ms("latency")
        faults = ", ".join(f"{k} {c[k]}" for k in ("invalid_depth", "missing", "late", "duplicated", "disconnects",
                                                    "sink_errors", "sink_timeouts") if c[k])  # fmt: skip
        return (
            f"live: {c['processed']} frames, {self.fps():.1f} fps, latency p50 {lat['p50']} ms p95 {lat['p95']} ms, "
            f"dropped {self.dropped()}" + (f", {faults}" if faults else "")
        )

    def fps(self) -> float:
        """Processed frames per second, from the end of the first processed frame to the last."""
        if self._n_done < 2 or self._last_done <= self._first_done:
            return 0.0
        return (self._n_done - 1) / (self._last_done - self._first_done)

    def dropped(self) -> int:
        c = self.health.counts()
        return c["dropped_capture"] + c["dropped_output"] + c["dropped_policy"]

    def run(self, frames: int | None = None, shutdown_timeout_s: float = 2.0) -> LoopResult:
        """Run until ``frames`` frames are processed, :meth:`stop` is called or a finite source ends.

        **Returns:** a :class:`LoopResult`. Closes neither source nor sink (whoever opened them does).

        **Raises:** :class:`~runtime.SinkUnavailable` when a :class:`~runtime.ThreadBoundSink` cannot open
        (after the loop has shut down).
        """
        started = time.perf_counter()
        try:
            if self.warmup:
                self._warm_up()
        except SourceExhausted:
            self._stop.set()
        self.health.state = "running"
        capture = threading.Thread(target=self._capture, name="live-capture", daemon=True)
        output = threading.Thread(target=self._output, name="live-output", daemon=True)
        capture.start()
        output.start()
        last_log = time.perf_counter()
        processed = 0
        try:
            while not self._stop.is_set() and (frames is None or processed < frames):
                try:
                    frame = self._capture_box.take(_POLL_S)
                except MailboxClosed:
                    break
                if frame is None:
                    continue
                if (
                    self.policy.max_age_s is not None
                    and time.perf_counter() - frame.t_capture > self.policy.max_age_s
                ):
                    self.health.count("dropped_policy")
                    continue
                projected = self._process(frame)
                if projected is None:
                    continue
                processed += 1
                self.health.count("processed")
                self._last_done = time.perf_counter()
                self._first_done = self._first_done or self._last_done
                self._n_done += 1
                if self._output_box.put((frame, projected)):
                    self.health.count("dropped_output")
                if self.observer is not None:
                    self._observe(frame)
                if self.log and time.perf_counter() - last_log >= self.log_every_s:
                    last_log = time.perf_counter()
                    self.log(self._progress())
        except KeyboardInterrupt:  # Ctrl-C ends a live run like stop(): shut down cleanly and report
            pass
        finally:
            self._stop.set()
            self._output_box.close()  # the output thread writes what is left, then ends
            capture.join(shutdown_timeout_s)
            output.join(shutdown_timeout_s)
            if output.is_alive():  # a sink blocked in write(): leave its daemon thread, count it
                self.health.count("sink_timeouts")
        self.health.state = "stopped"
        if self._sink_failure is not None:
            raise self._sink_failure
        if self.log:
            self.log(self._progress())
        c = self.health.counts()
        return LoopResult(
            frames=processed,
            fps=self.fps(),
            latency_ms=self.health.percentiles_ms("latency"),
            dropped=self.dropped(),
            errors=c["source_errors"] + c["process_errors"] + c["sink_errors"],
            health=self.health.snapshot(),
            wall_s=time.perf_counter() - started,
        )
