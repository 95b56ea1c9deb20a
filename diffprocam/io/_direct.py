"""``diffprocam.direct/1``: the direct depth-camera → projector matrix ``M`` (no intrinsics).

```json
{"format": "diffprocam.direct/1", "M": [[m, m, m, m], [m, m, m, m], [m, m, m, m]],
 "projector": {"width": 1280, "height": 800}, "model": "direct",
 "rms_px": 0.4, "inliers": 180, "n": 200}
```
``M`` maps ``[x_c·d_c, y_c·d_c, d_c, 1]`` (camera pixel times z-depth in metres) to a homogeneous projector
pixel; writers store it with ``‖M‖_F = 1`` and the sign that makes projector depth positive. With
``"model": "direct+distortion"`` a projector-side radial term follows,
``{"center": [cx, cy], "scale": s, "k": [k1, k2, ...]}``: ``p_d = c + (p − c)(1 + k1 r² + k2 r⁴ + …)``
with ``r = |p − c| / s``.
"""

from dataclasses import dataclass

import numpy as np

from ._validate import Field, check_fit_counts, fit_counts_from_json, fit_counts_to_json

FORMAT = "diffprocam.direct/1"
MODELS = ("direct", "affine", "direct+distortion")


@dataclass(frozen=True, eq=False)
class DirectCalibration:
    """A fitted direct matrix. **Fields:** ``M`` ``(3, 4)``; projector size; fit quality; ``model``;
    ``distortion`` (only for ``direct+distortion``); ``extra``: unknown top-level keys, kept."""

    M: np.ndarray
    projector_width: int
    projector_height: int
    rms_px: float | None = None
    inliers: int | None = None
    n: int | None = None
    model: str = "direct"
    distortion: dict | None = None
    extra: dict | None = None

    @classmethod
    def from_matrix(cls, matrix, **fields) -> "DirectCalibration":
        """A file's contents for a :class:`~diffprocam.models.DirectMatrix` (``model`` ``direct`` or
        ``direct+distortion`` as it has a radial term); ``fields``: fit quality and ``extra``."""
        model = "direct+distortion" if matrix.has_distortion else "direct"
        return cls(np.asarray(matrix.M, np.float64), matrix.width, matrix.height, model=model,
                   distortion=matrix.distortion_dict(), **fields)  # fmt: skip

    def __post_init__(self):
        M = np.asarray(self.M, dtype=np.float64)
        if M.shape != (3, 4) or not np.all(np.isfinite(M)):
            raise ValueError(f"M: expected a finite 3x4 matrix, got shape {M.shape}")
        object.__setattr__(self, "M", M)
        if self.model not in MODELS:
            raise ValueError(f"model: expected one of {', '.join(MODELS)}, got {self.model!r}")
        if (self.model == "direct+distortion") != (self.distortion is not None):
            raise ValueError("distortion: required for model 'direct+distortion' and only for it")
        if self.distortion is not None and not (
            isinstance(self.distortion, dict) and {"center", "scale", "k"} <= set(self.distortion)
        ):
            raise ValueError(
                f"distortion: expected a dict with 'center', 'scale' and 'k', got {self.distortion!r}"
            )
        check_fit_counts(self.rms_px, self.inliers, self.n)


def _distortion_from_json(field: Field) -> dict:
    return {
        "center": field.get("center").array(2).tolist(),
        "scale": field.get("scale").number(positive=True),
        "k": field.get("k").array(None).tolist(),
    }


_KNOWN = {"format", "M", "projector", "model", "distortion", "rms_px", "inliers", "n"}


def direct_from_json(root: Field) -> DirectCalibration:
    M_field = root.get("M")
    M = M_field.array(3, 4)
    if not np.any(M):
        raise M_field.error("expected a non-zero matrix, got all zeros")
    width, height = root.get("projector").image_size()
    model_field = root.get("model", None)
    model = model_field.string(choices=MODELS) if model_field is not None else "direct"
    distortion = None
    if model == "direct+distortion":
        distortion = _distortion_from_json(root.get("distortion"))
    elif root.has("distortion"):
        raise root.get("distortion").error(
            f"only allowed with model 'direct+distortion', this file says {model!r}"
        )
    return DirectCalibration(
        M, width, height, *fit_counts_from_json(root), model, distortion, root.extra(_KNOWN) or None
    )


def direct_to_json(calibration: DirectCalibration) -> dict:
    out = {
        "format": FORMAT,
        "M": calibration.M.tolist(),
        "projector": {"width": int(calibration.projector_width), "height": int(calibration.projector_height)},
        "model": calibration.model,
    }
    if calibration.distortion is not None:
        out["distortion"] = {
            "center": [float(c) for c in calibration.distortion["center"]],
            "scale": float(calibration.distortion["scale"]),
            "k": [float(k) for k in calibration.distortion["k"]],
        }
    out.update(fit_counts_to_json(calibration.rms_px, calibration.inliers, calibration.n))
    for key, value in (calibration.extra or {}).items():
        out.setdefault(key, value)
    return out
