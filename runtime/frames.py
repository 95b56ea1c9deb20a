"""What travels through the live loop: a depth frame with its capture timestamp.

Timestamps are ``time.perf_counter()`` seconds taken where the frame enters the program (for a device:
when the driver hands it over), so that capture-to-output latency is measured on one monotonic clock.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Frame:
    """One RGB-D frame.

    **Fields:** ``index``: the source's sequence number (consecutive for a healthy source: a gap is a
    missing frame, a repeat is a duplicate); ``t_capture``: ``perf_counter()`` seconds at capture;
    ``depth``: z-depth in metres, float32 ``(h, w)`` (0, NaN, inf: no measurement); ``colour``: uint8
    ``(h, w, 3)`` RGB registered to the depth image (or ``(H, W, 3)`` of the same field of view), or
    ``None`` for a depth-only source; ``shown``: the projector image that was on while the colour image
    was exposed, uint8 ``(Hp, Wp, 3)``, where the source knows it (a simulated closed loop), else ``None``
    (the loop then pairs the frame with the last image it wrote before ``t_capture``).
    """

    index: int
    t_capture: float
    depth: np.ndarray
    colour: np.ndarray | None = None
    shown: np.ndarray | None = None


def invalid_depth_fraction(depth: np.ndarray) -> float:
    """Fraction of pixels without a measurement (0, negative, NaN or inf)."""
    valid = np.isfinite(depth) & (depth > 0)
    return 1.0 - float(np.count_nonzero(valid)) / valid.size
