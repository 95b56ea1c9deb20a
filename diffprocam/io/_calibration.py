"""``diffprocam.calibration/1``: a camera alone, or a camera + projector rig with the pose between them.

```json
{"format": "diffprocam.calibration/1",
 "camera":    {"width": 1280, "height": 960, "K": [[fx, s, cx], [0, fy, cy], [0, 0, 1]], "dist": [k1, k2, p1, p2, k3]},
 "projector": {"width": 1280, "height": 800, "K": [...], "dist": [...]},
 "T_projector_camera": [[r, r, r, tx], [r, r, r, ty], [r, r, r, tz], [0, 0, 0, 1]],
 "rms_px": {"camera": 0.12, "projector": 0.15}, "std": {...}, "views": [...]}
```
Pixels, frames and distortion follow OpenCV (DESIGN §1); translations are in metres; ``T_projector_camera``
maps camera-frame points into the projector frame, as ``R, T`` from ``cv2.stereoCalibrate`` with the
camera as the first device.
"""

from dataclasses import dataclass

import numpy as np

from ..models import Camera, InvalidModelError, ProcamRig, Projector, RigidTransform
from ._validate import Field

FORMAT = "diffprocam.calibration/1"
ROTATION_TOLERANCE = 1e-6
"""How far ``RᵀR`` may be from the identity (and ``det R`` from +1) in a stored pose: files hold rotations
to ~16 digits, so anything looser is a wrong matrix (a scale, a reflection, a transposed layout)."""


@dataclass(frozen=True, eq=False)
class Calibration:
    """A calibrated camera, optionally with a projector and ``T_projector_camera`` (metres).

    **Fields:** ``camera``; ``projector`` and ``T_projector_camera`` (both or neither); ``rms_px``:
    reprojection RMS per device, e.g. ``{"camera": 0.12, "projector": 0.15}``; ``std``: uncertainty of the
    parameters (free-form JSON object); ``views``: per-view detail (list of JSON objects); ``extra``:
    top-level keys this build does not know, written back unchanged.
    """

    camera: Camera
    projector: Projector | None = None
    T_projector_camera: RigidTransform | None = None
    rms_px: dict | None = None
    std: dict | None = None
    views: list | None = None
    extra: dict | None = None

    def __post_init__(self):
        if not isinstance(self.camera, Camera):
            raise TypeError(f"camera: expected a Camera, got {type(self.camera).__name__}")
        if (self.projector is None) != (self.T_projector_camera is None):
            raise ValueError("projector and T_projector_camera go together: give both or neither")
        if self.projector is not None and not isinstance(self.projector, Projector):
            raise TypeError(f"projector: expected a Projector, got {type(self.projector).__name__}")

    @property
    def rig(self) -> ProcamRig:
        """The camera, projector and pose as a :class:`ProcamRig`."""
        if self.projector is None:
            raise ValueError("this calibration holds a camera only, not a projector-camera rig")
        return ProcamRig(self.camera, self.projector, self.T_projector_camera)

    @classmethod
    def from_rig(cls, rig: ProcamRig, **fields) -> "Calibration":
        return cls(rig.camera, rig.projector, rig.T_projector_camera, **fields)


# --- devices and poses (shared by every reader of cameras) ------------------------------------------------


def device_to_json(device: Camera) -> dict:
    return {
        "width": device.width,
        "height": device.height,
        "K": np.asarray(device.K, dtype=np.float64).tolist(),
        "dist": np.asarray(device.dist, dtype=np.float64).tolist(),
    }


def device_from_arrays(field: Field, K: np.ndarray, dist, width: int, height: int, cls=Camera) -> Camera:
    """``cls.from_opencv`` with its model errors reported against ``field`` (where ``K`` was read)."""
    try:
        return cls.from_opencv(K, dist, width, height)
    except InvalidModelError as error:
        raise field.error(str(error)) from None


def device_from_json(field: Field, cls=Camera) -> Camera:
    width, height = field.image_size()
    K_field = field.get("K")
    K = K_field.array(3, 3)
    dist = field.get("dist").array((4, 5, 8)) if field.has("dist") else None
    return device_from_arrays(K_field, K, dist, width, height, cls)


def transform_from_matrix(field: Field, T: np.ndarray) -> RigidTransform:
    """A :class:`RigidTransform` from a 4×4 (or 3×4) matrix, checking that its rotation is one."""
    if T.shape == (4, 4) and not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise field.error(f"expected the last row to be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    orthonormality = np.max(np.abs(R.T @ R - np.eye(3)))
    det = np.linalg.det(R)
    if orthonormality > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        raise field.error(
            f"expected a rotation in the top-left 3x3 block (orthonormal, det +1, within {ROTATION_TOLERANCE:g}),"
            f" got |RᵀR - I| = {orthonormality:.3g}, det = {det:.6g}"
        )
    return RigidTransform(R, T[:3, 3])


def transform_to_json(T: RigidTransform) -> list:
    return np.asarray(T.matrix(), dtype=np.float64).tolist()


def rms_from_json(field: Field) -> dict:
    return {key: field.get(key).number(minimum=0.0) for key in field.object()}


# --- the file ------------------------------------------------------------------------------------------------

_KNOWN = {"format", "camera", "projector", "T_projector_camera", "rms_px", "std", "views"}


def calibration_from_json(root: Field) -> Calibration:
    camera = device_from_json(root.get("camera"))
    projector = pose = None
    if root.has("projector") or root.has("T_projector_camera"):
        projector = device_from_json(root.get("projector"), Projector)
        pose_field = root.get("T_projector_camera")
        pose = transform_from_matrix(pose_field, pose_field.array(4, 4))
    rms = rms_from_json(root.get("rms_px")) if root.has("rms_px") else None
    std = root.get("std").object() if root.has("std") else None
    views = [view.value for view in root.get("views").items()] if root.has("views") else None
    return Calibration(camera, projector, pose, rms, std, views, root.extra(_KNOWN) or None)


def calibration_to_json(calibration: Calibration) -> dict:
    out = {"format": FORMAT, "camera": device_to_json(calibration.camera)}
    if calibration.projector is not None:
        out["projector"] = device_to_json(calibration.projector)
        out["T_projector_camera"] = transform_to_json(calibration.T_projector_camera)
    if calibration.rms_px is not None:
        out["rms_px"] = {key: float(value) for key, value in calibration.rms_px.items()}
    if calibration.std is not None:
        out["std"] = calibration.std
    if calibration.views is not None:
        out["views"] = list(calibration.views)
    for key, value in (calibration.extra or {}).items():
        out.setdefault(key, value)
    return out
