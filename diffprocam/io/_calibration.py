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

import sys

import numpy as np

from ..models import DeviceParameters, InvalidModelError
from ._validate import Field

FORMAT = "diffprocam.calibration/1"
ROTATION_TOLERANCE = 1e-6
"""How far ``RᵀR`` may be from the identity (and ``det R`` from +1) in a stored pose: files hold rotations
to ~16 digits, so anything looser is a wrong matrix (a scale, a reflection, a transposed layout)."""


def _is_model(value, module: str, name: str) -> bool:
    """Whether ``value`` is an instance of ``diffprocam.models.<module>.<name>``, without importing it: no
    instance can exist before its module is imported."""
    loaded = sys.modules.get(f"diffprocam.models.{module}")
    return loaded is not None and isinstance(value, getattr(loaded, name))


class Calibration:
    """A calibrated camera, optionally with a projector and ``T_projector_camera`` (metres).

    **Arguments and attributes:** ``camera``; ``projector`` and ``T_projector_camera`` (both or
    neither): models (:class:`~diffprocam.models.Camera`, :class:`~diffprocam.models.Projector`,
    :class:`~diffprocam.models.RigidTransform`), or as read from a file —
    :class:`~diffprocam.models.DeviceParameters` and a 4×4 matrix — from which the models are built
    on first use; ``rms_px``: reprojection RMS per device, e.g. ``{"camera": 0.12, "projector": 0.15}``;
    ``std``: uncertainty of the parameters (free-form JSON object); ``views``: per-view detail (list of
    JSON objects); ``extra``: top-level keys this build does not know, written back unchanged.

    ``camera_parameters``, ``projector_parameters`` and ``T_projector_camera_matrix`` give the same
    in NumPy float64, the values a file holds, without JAX: what summaries and writers use.
    """

    def __init__(self, camera, projector=None, T_projector_camera=None, rms_px: dict | None = None,
                 std: dict | None = None, views: list | None = None, extra: dict | None = None):  # fmt: skip
        if not (isinstance(camera, DeviceParameters) or _is_model(camera, "_camera", "Camera")):
            raise TypeError(f"camera: expected a Camera, got {type(camera).__name__}")
        if (projector is None) != (T_projector_camera is None):
            raise ValueError("projector and T_projector_camera go together: give both or neither")
        if projector is not None and not (
            projector.projector
            if isinstance(projector, DeviceParameters)
            else _is_model(projector, "_camera", "Projector")
        ):
            raise TypeError(f"projector: expected a Projector, got {type(projector).__name__}")
        self._devices = {"camera": camera, "projector": projector}
        self._pose = T_projector_camera
        self.rms_px, self.std, self.views, self.extra = rms_px, std, views, extra

    def _model(self, name: str):
        device = self._devices[name]
        if isinstance(device, DeviceParameters):
            from ..models import device_model

            self._devices[name] = device_model(device)
            self._devices[name + " parameters"] = device  # the file's float64 values, whatever JAX's dtype
        return self._devices[name]

    def _parameters(self, name: str) -> DeviceParameters | None:
        device = self._devices.get(name + " parameters", self._devices[name])
        return device if device is None or isinstance(device, DeviceParameters) else device.parameters()

    camera = property(lambda self: self._model("camera"), doc="The camera model.")
    projector = property(
        lambda self: None if self._devices["projector"] is None else self._model("projector"),
        doc="The projector model, or ``None``.",
    )
    camera_parameters = property(lambda self: self._parameters("camera"), doc="The camera's parameters.")
    projector_parameters = property(
        lambda self: self._parameters("projector"), doc="The projector's, or ``None``."
    )

    @property
    def T_projector_camera(self):
        """The pose as a :class:`~diffprocam.models.RigidTransform`, or ``None``."""
        if self._pose is not None and not _is_model(self._pose, "_transform", "RigidTransform"):
            from ..models import RigidTransform

            self._pose = RigidTransform(self._pose[:3, :3], self._pose[:3, 3])
        return self._pose

    @property
    def T_projector_camera_matrix(self) -> np.ndarray | None:
        """The pose as a 4×4 float64 matrix, or ``None``."""
        if self._pose is None or isinstance(self._pose, np.ndarray):
            return self._pose
        return np.asarray(self._pose.matrix(), dtype=np.float64)

    @property
    def rig(self):
        """The camera, projector and pose as a :class:`~diffprocam.models.ProcamRig`."""
        if self._devices["projector"] is None:
            raise ValueError("this calibration holds a camera only, not a projector-camera rig")
        from ..models import ProcamRig

        return ProcamRig(self.camera, self.projector, self.T_projector_camera)

    @classmethod
    def from_rig(cls, rig, **fields) -> "Calibration":
        return cls(rig.camera, rig.projector, rig.T_projector_camera, **fields)


# --- devices and poses (shared by every reader of cameras) ------------------------------------------------


def device_to_json(device) -> dict:
    """A device (parameters or a model) as the file's ``{"width", "height", "K", "dist"}``."""
    return {
        "width": device.width,
        "height": device.height,
        "K": np.asarray(device.K, dtype=np.float64).tolist(),
        "dist": np.asarray(device.dist, dtype=np.float64).tolist(),
    }


def device_from_arrays(field: Field, K: np.ndarray, dist, width: int, height: int, projector: bool = False):
    """:meth:`DeviceParameters.from_opencv <diffprocam.models.DeviceParameters.from_opencv>` with its
    errors reported against ``field`` (where ``K`` was read)."""
    try:
        return DeviceParameters.from_opencv(K, dist, width, height, projector)
    except InvalidModelError as error:
        raise field.error(str(error)) from None


def device_from_json(field: Field, projector: bool = False) -> DeviceParameters:
    width, height = field.image_size()
    K_field = field.get("K")
    K = K_field.array(3, 3)
    dist = field.get("dist").array((4, 5, 8)) if field.has("dist") else None
    return device_from_arrays(K_field, K, dist, width, height, projector)


def transform_from_matrix(field: Field, T: np.ndarray) -> np.ndarray:
    """The 4×4 pose matrix of a 4×4 (or 3×4) matrix, checking that its rotation is one."""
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
    matrix = np.eye(4)
    matrix[:3] = np.asarray(T[:3], dtype=np.float64)
    return matrix


def transform_to_json(T) -> list:
    """A :class:`~diffprocam.models.RigidTransform` as the file's 4×4 matrix."""
    return np.asarray(T.matrix(), dtype=np.float64).tolist()


def rms_from_json(field: Field) -> dict:
    return {key: field.get(key).number(minimum=0.0) for key in field.object()}


# --- the file ------------------------------------------------------------------------------------------------

_KNOWN = {"format", "camera", "projector", "T_projector_camera", "rms_px", "std", "views"}


def calibration_from_json(root: Field) -> Calibration:
    camera = device_from_json(root.get("camera"))
    projector = pose = None
    if root.has("projector") or root.has("T_projector_camera"):
        projector = device_from_json(root.get("projector"), projector=True)
        pose_field = root.get("T_projector_camera")
        pose = transform_from_matrix(pose_field, pose_field.array(4, 4))
    rms = rms_from_json(root.get("rms_px")) if root.has("rms_px") else None
    std = root.get("std").object() if root.has("std") else None
    views = [view.value for view in root.get("views").items()] if root.has("views") else None
    return Calibration(camera, projector, pose, rms, std, views, root.extra(_KNOWN) or None)


def calibration_to_json(calibration: Calibration) -> dict:
    out = {"format": FORMAT, "camera": device_to_json(calibration.camera_parameters)}
    if calibration.projector_parameters is not None:
        out["projector"] = device_to_json(calibration.projector_parameters)
        out["T_projector_camera"] = calibration.T_projector_camera_matrix.tolist()
    if calibration.rms_px is not None:
        out["rms_px"] = {key: float(value) for key, value in calibration.rms_px.items()}
    if calibration.std is not None:
        out["std"] = calibration.std
    if calibration.views is not None:
        out["views"] = list(calibration.views)
    for key, value in (calibration.extra or {}).items():
        out.setdefault(key, value)
    return out
