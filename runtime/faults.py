"""Deterministic fault injection around any source: what a real RGB-D sensor does to a live loop.

:class:`FaultInjector` wraps a source and, per frame, draws at most one fault from a seeded generator:
a patch of depth without measurement (zeros or NaNs, as a Kinect gives on black or shiny surfaces), a
missing frame (the source's frame is discarded, so the next sequence number jumps), a late frame (held
back ``late_s`` with its capture timestamp unchanged), a duplicated frame (delivered twice) — and every
``disconnect_every`` frames an outage during which ``disconnect_reads`` reads raise
:class:`~runtime.errors.SourceDisconnected` before frames flow again. The same seed and source give
the same faults, and :attr:`FaultInjector.injected` counts what was injected so that tests can check
the loop counted every fault.
"""

import dataclasses
import time

import numpy as np

from .errors import SourceDisconnected
from .frames import Frame

KINDS = ("invalid_depth", "missing", "late", "duplicated")


@dataclasses.dataclass(frozen=True)
class FaultPlan:
    """How often each fault happens.

    **Fields:** ``rates``: probability per frame of each of :data:`KINDS` (exclusive: one fault at most
    per frame; they must sum to ≤ 1); ``patch_area``: ``(min, max)`` fraction of the image an invalid
    patch covers (placed where at least ¾ of it had a measurement); ``late_s``: how long a late frame
    is held back; ``disconnect_every``: frames between outages (0: never); ``disconnect_reads``: failed
    reads per outage; ``seed``.
    """

    invalid_depth: float = 0.05
    missing: float = 0.03
    late: float = 0.03
    duplicated: float = 0.03
    patch_area: tuple[float, float] = (0.05, 0.2)
    late_s: float = 0.12
    disconnect_every: int = 100
    disconnect_reads: int = 4  # ≥ 1
    seed: int = 0

    def __post_init__(self):
        rates = [getattr(self, k) for k in KINDS]
        if min(rates) < 0 or sum(rates) > 1:
            raise ValueError(
                f"fault rates must be ≥ 0 and sum to ≤ 1, got {dict(zip(KINDS, rates, strict=True))}"
            )


class FaultInjector:
    """A source that behaves like ``source`` with the faults of ``plan`` (see the module docstring).

    **Attributes:** ``injected``: counts per fault kind (:data:`KINDS` and ``"disconnects"``).
    """

    def __init__(self, source, plan: FaultPlan = FaultPlan()):
        self.source, self.plan = source, plan
        self._rng = np.random.default_rng(plan.seed)
        self._frames = 0
        self._outage = 0
        self._outage_at = 0
        self._repeat: Frame | None = None
        self.injected = dict.fromkeys((*KINDS, "disconnects"), 0)

    @property
    def camera_size(self) -> tuple[int, int]:
        return self.source.camera_size

    def __getattr__(self, name):  # rig, frames, ... of the wrapped source
        return getattr(self.source, name)

    def _pick(self) -> str | None:
        draw = self._rng.uniform()
        edge = 0.0
        for kind in KINDS:
            edge += getattr(self.plan, kind)
            if draw < edge:
                return kind
        return None

    def _invalidate(self, frame: Frame) -> Frame:
        """The frame with a patch of its depth measurements removed: one that takes at least ¾ of its
        area from measured pixels (up to 50 draws), so that the frame really misses more than usual — a
        patch over pixels the sensor already missed (edges, grazing surfaces) would hide the fault."""
        h, w = frame.depth.shape
        depth = np.array(frame.depth, dtype=np.float32)
        measured = np.isfinite(depth) & (depth > 0)
        for _ in range(50):
            area = self._rng.uniform(*self.plan.patch_area)
            aspect = self._rng.uniform(0.5, 2.0)
            ph = int(np.clip(np.sqrt(area * h * w / aspect), 1, h))
            pw = int(np.clip(area * h * w / ph, 1, w))
            v0, u0 = self._rng.integers(0, h - ph + 1), self._rng.integers(0, w - pw + 1)
            if np.count_nonzero(measured[v0 : v0 + ph, u0 : u0 + pw]) >= 0.75 * area * h * w:
                break
        depth[v0 : v0 + ph, u0 : u0 + pw] = np.nan if self._rng.uniform() < 0.5 else 0.0
        return dataclasses.replace(frame, depth=depth)

    def read(self) -> Frame | None:
        if self._outage:
            self._outage -= 1
            raise SourceDisconnected("fault injector: simulated outage")
        if self._repeat is not None:  # counted when delivered: a run may end before the repeat is read
            frame, self._repeat = self._repeat, None
            self.injected["duplicated"] += 1
            return frame
        every = self.plan.disconnect_every
        if every and self._frames and self._frames % every == 0 and self._frames != self._outage_at:
            # The link drops between two frames: none is lost, the next one arrives once it is back.
            self._outage_at = self._frames
            self._outage = self.plan.disconnect_reads - 1
            self.injected["disconnects"] += 1
            raise SourceDisconnected("fault injector: simulated outage")
        frame = self.source.read()
        if frame is None:
            return None
        self._frames += 1
        kind = (
            self._pick() if self._frames > 1 else None
        )  # the first frame is clean: it is the loop's baseline
        if kind == "missing":  # this frame never arrives: the next sequence number jumps
            self.injected["missing"] += 1
            return self.source.read()
        if kind == "invalid_depth":
            self.injected["invalid_depth"] += 1
            return self._invalidate(frame)
        if kind == "late":
            self.injected["late"] += 1
            time.sleep(self.plan.late_s)
        elif kind == "duplicated":
            self._repeat = frame
        return frame

    def close(self) -> None:
        self.source.close()
