"""``diffprocam.trifocal/1``: a trifocal tensor with the three camera matrices it came with.

```json
{"format": "diffprocam.trifocal/1", "T": [3][3][3], "P": [P1, P2, P3], "rms_px": 0.07, "inliers": 20, "n": 20}
```
``T[i, j, k] = T_i^{jk}`` with ``i`` indexing view 1 (Hartley & Zisserman ch. 15); ``P`` are 3×4 camera
matrices consistent with ``T`` (``P1 = [I | 0]`` for tensors built the textbook way).
"""

from dataclasses import dataclass

import numpy as np

from ._validate import Field, check_fit_counts, fit_counts_from_json, fit_counts_to_json

FORMAT = "diffprocam.trifocal/1"


@dataclass(frozen=True, eq=False)
class TrifocalCalibration:
    """**Fields:** ``T`` ``(3, 3, 3)``; ``P`` ``(3, 3, 4)``; fit quality; ``extra``: unknown keys, kept."""

    T: np.ndarray
    P: np.ndarray
    rms_px: float | None
    inliers: int | None
    n: int | None
    extra: dict | None = None

    def __post_init__(self):
        for name, shape in (("T", (3, 3, 3)), ("P", (3, 3, 4))):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"{name}: expected a finite {'x'.join(map(str, shape))} array, got {value.shape}"
                )
            object.__setattr__(self, name, value)
        check_fit_counts(self.rms_px, self.inliers, self.n)


def trifocal_from_json(root: Field) -> TrifocalCalibration:
    T_field = root.get("T")
    T = T_field.array(3, 3, 3)
    if not np.any(T):
        raise T_field.error("expected a non-zero tensor, got all zeros")
    P = root.get("P").array(3, 3, 4)
    extra = root.extra({"format", "T", "P", "rms_px", "inliers", "n"})
    return TrifocalCalibration(T, P, *fit_counts_from_json(root), extra or None)


def trifocal_to_json(calibration: TrifocalCalibration) -> dict:
    out = {"format": FORMAT, "T": calibration.T.tolist(), "P": calibration.P.tolist()}
    out.update(fit_counts_to_json(calibration.rms_px, calibration.inliers, calibration.n))
    for key, value in (calibration.extra or {}).items():
        out.setdefault(key, value)
    return out
