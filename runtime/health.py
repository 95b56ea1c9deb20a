"""Counters and timings of a running live loop, shared by its threads.

Counts say what went wrong and how often (the loop itself never stops for a fault); timings are kept as
the most recent samples per stage so that percentiles describe the current state of a loop that runs for
hours in bounded memory.
"""

import collections
import threading

import numpy as np

COUNTERS = (
    "captured",  # frames read from the source
    "processed",  # frames warped into projector images
    "written",  # projector images the sink accepted
    "dropped_capture",  # replaced in the capture mailbox before processing took them (processing too slow)
    "dropped_output",  # replaced in the output mailbox before the sink took them (sink too slow)
    "dropped_policy",  # refused by the drop policy (duplicate, mostly invalid depth, stale)
    "invalid_depth",  # frames with more missing depth than the policy's threshold
    "missing",  # gaps in the source's sequence numbers
    "late",  # frames that reached the loop later than the policy's lateness bound
    "duplicated",  # frames whose sequence number was already seen
    "source_timeouts",  # reads that returned no frame in time
    "source_errors",  # reads that raised something other than a disconnect
    "disconnects",  # outages of the source (one per outage, however many retries)
    "reconnects",  # outages that ended with a frame
    "process_errors",  # content or warp raised
    "sink_errors",  # the sink raised
    "sink_timeouts",  # a write took longer than the policy's sink timeout (or was still blocked at shutdown)
)

STAGES = ("capture", "content", "warp", "sink", "latency")


class Health:
    """Thread-safe counters (:data:`COUNTERS`) and per-stage timings (:data:`STAGES`, seconds).

    **Arguments:** ``window``: how many recent samples per stage the percentiles use.
    """

    def __init__(self, window: int = 8192):
        self._lock = threading.Lock()
        self._counts = dict.fromkeys(COUNTERS, 0)
        self._samples = {stage: collections.deque(maxlen=window) for stage in STAGES}
        self._totals = dict.fromkeys(STAGES, 0.0)
        self.state = "starting"

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self._counts[name] += n  # KeyError on a misspelt counter, on purpose

    def time(self, stage: str, seconds: float) -> None:
        with self._lock:
            self._samples[stage].append(seconds)
            self._totals[stage] += seconds

    def __getitem__(self, name: str) -> int:
        with self._lock:
            return self._counts[name]

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def percentiles_ms(self, stage: str, q=(50, 95)) -> dict[str, float | None]:
        """``{"p50": ms, "p95": ms}`` over the recent samples of ``stage`` (``None`` without samples)."""
        with self._lock:
            samples = np.asarray(self._samples[stage], float)
        if samples.size == 0:
            return {f"p{p}": None for p in q}
        return {f"p{p}": round(float(np.percentile(samples, p)) * 1e3, 3) for p in q}

    def snapshot(self) -> dict:
        """Counters, the loop's state and p50/p95 of every stage, as plain JSON-ready values."""
        return {
            "state": self.state,
            **self.counts(),
            "stages_ms": {s: self.percentiles_ms(s) for s in STAGES},
        }
