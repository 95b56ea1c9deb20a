"""Cameras in OpenCV ``FileStorage`` YAML/XML, the files ``cv2.FileStorage`` reads and writes.

Reading accepts the key spellings in circulation:

- OpenCV's calibration sample (``samples/cpp/calibration.cpp``): ``camera_matrix``,
  ``distortion_coefficients``, ``image_width``, ``image_height``, ``avg_reprojection_error``,
  ``per_view_reprojection_errors``; ``cameraMatrix``/``distCoeffs`` (the tutorial), ``M1``/``D1``,
  ``K``/``D``; image size as ``image_width``/``image_height``, ``width``/``height`` or ``imageSize``
  (OpenCV writes a ``cv::Size`` as ``[width, height]``).
- procam-calibration (github.com/kamino410/procam-calibration) results: ``img_shape`` (numpy's
  ``(height, width)``), ``cam_int``, ``cam_dist``, ``proj_int``, ``proj_dist``, ``rotation`` (spelt
  ``roration`` in older versions) and ``translation``. Its ``calibrate.py`` obtains them from
  ``cv2.stereoCalibrate(objpoints, camera_corners, projector_corners, ...)``, so ``R, T`` map camera-frame
  points into the projector frame: they are ``T_projector_camera``, in the unit of the chessboard square
  size given on its command line (millimetres in its sample). Neither that unit nor the projector's
  resolution is in the file, so the caller passes ``translation_unit`` and ``projector_size``.

Writing produces the keys of OpenCV's calibration sample for one device (a rig is exported one device
at a time). The text is produced by ``cv2.FileStorage`` itself (in memory) and written atomically.
"""

import cv2
import numpy as np

from ._atomic import atomic_write_text
from ._calibration import Calibration, device_from_arrays, transform_from_matrix
from ._errors import FileFormatError
from ._textfile import read_text
from ._validate import MAX_LIST_LENGTH, Field

_CAMERA_MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "K", "M1", "cam_int", "intrinsic_matrix")
_DISTORTION_KEYS = ("distortion_coefficients", "distCoeffs", "dist_coeffs", "D", "D1", "cam_dist")
_RMS_KEYS = ("avg_reprojection_error", "rms", "RMS", "reprojection_error")
_ROTATION_KEYS = ("rotation", "roration")
TRANSLATION_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class _Unreadable(str):
    """A value that could not be read as a number or matrix: an error only if a reader needs it."""


def _value(node):
    """A FileStorage node as a float64 array, a float, an int, a str, ``None`` when empty, or
    :class:`_Unreadable` (keys this reader does not need may hold anything)."""
    if node.empty() or node.isNone():
        return None
    if node.isString():
        return node.string()
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return float(node.real())
    try:
        if node.isSeq():
            if node.size() > MAX_LIST_LENGTH:
                return _Unreadable(f"expected at most {MAX_LIST_LENGTH} numbers, got {node.size()}")
            items = [node.at(i) for i in range(node.size())]
            if not all(item.isReal() or item.isInt() for item in items):
                return _Unreadable("expected a list of numbers")
            return np.array([item.real() for item in items], dtype=np.float64)
        matrix = node.mat()
    except cv2.error as error:  # reported only if this key is one we need
        return _Unreadable(f"malformed matrix ({error.err})")
    if matrix is None:
        return _Unreadable("expected a number or an opencv-matrix")
    return np.asarray(matrix, dtype=np.float64)


def _parse(path, text: str) -> dict:
    try:
        storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as error:  # OpenCV's Python binding wraps parse errors in SystemError
        cause = error.__cause__ if isinstance(error, SystemError) and error.__cause__ else error
        message = getattr(cause, "err", None) or str(cause).strip().splitlines()[-1]
        raise FileFormatError(path, "", f"not a valid OpenCV FileStorage file: {message}") from None
    root = storage.root()
    if not root.isMap():
        raise FileFormatError(path, "", "expected a map of named values at the top level")
    return {key: _value(root.getNode(key)) for key in root.keys()}


def _first(values: dict, keys):
    for key in keys:
        if values.get(key) is not None:
            return key, values[key]
    return None, None


def _matrix_field(path, key, value, shape) -> np.ndarray:
    field = Field(str(path), key, None)
    if isinstance(value, _Unreadable):
        raise field.error(value)
    array = np.asarray(value, dtype=np.float64) if isinstance(value, np.ndarray) else None
    if array is None or array.size != np.prod(shape):
        got = "x".join(map(str, array.shape)) if array is not None else repr(value)
        raise field.error(f"expected a {'x'.join(map(str, shape))} matrix, got {got}")
    if not np.all(np.isfinite(array)):
        raise field.error("expected finite numbers, got NaN or inf")
    return array.reshape(shape)


def _distortion(path, key, value) -> np.ndarray | None:
    if value is None:
        return None
    if isinstance(value, _Unreadable):
        raise FileFormatError(path, key, value)
    dist = np.asarray(value, dtype=np.float64).ravel() if isinstance(value, np.ndarray) else None
    if dist is None or dist.size not in (0, 4, 5, 8):
        got = f"{dist.size} coefficients" if dist is not None else repr(value)
        raise FileFormatError(
            path, key, f"expected 4, 5 or 8 distortion coefficients (OpenCV order), got {got}"
        )
    if not np.all(np.isfinite(dist)):
        raise FileFormatError(path, key, "expected finite numbers, got NaN or inf")
    return dist


def _image_size(path, values: dict) -> tuple[int, int]:
    def check(key, w, h):
        if not all(isinstance(n, int | float) and float(n).is_integer() and 1 <= n <= 65536 for n in (w, h)):
            raise FileFormatError(path, key, f"expected a positive integer image size, got {w}, {h}")
        return int(w), int(h)

    for w_key, h_key in (("image_width", "image_height"), ("width", "height")):
        if values.get(w_key) is not None and values.get(h_key) is not None:
            return check(w_key, values[w_key], values[h_key])
    for key, order in (("imageSize", 1), ("image_size", 1), ("img_size", 1), ("img_shape", -1)):
        if isinstance(values.get(key), np.ndarray) and values[key].size == 2:
            w, h = values[key].ravel()[::order]
            return check(key, float(w), float(h))
    raise FileFormatError(
        path, "image_width", "missing: the image size is needed (image_width and image_height)"
    )


def read_opencv(path, *, projector_size=None, translation_unit: str | None = None) -> Calibration:
    """A :class:`Calibration` from an OpenCV FileStorage file (YAML or XML).

    **Arguments:** ``projector_size``: ``(width, height)``, needed for procam-calibration results, which
    do not store it; ``translation_unit``: ``"m"``, ``"cm"`` or ``"mm"``, the unit of their
    ``translation`` (the chessboard unit used when calibrating).

    **Raises:** :class:`FileFormatError` naming the key that is missing or malformed.
    """
    values = _parse(path, read_text(path))
    k_key, K = _first(values, _CAMERA_MATRIX_KEYS)
    if k_key is None:
        raise FileFormatError(
            path, "camera_matrix", "missing: expected one of " + ", ".join(_CAMERA_MATRIX_KEYS)
        )
    K = _matrix_field(path, k_key, K, (3, 3))
    d_key, dist = _first(values, _DISTORTION_KEYS)
    dist = _distortion(path, d_key, dist)
    width, height = _image_size(path, values)
    camera = device_from_arrays(
        Field(str(path), k_key, None),
        K,
        dist,
        width,
        height,
    )
    rms_key, rms = _first(values, _RMS_KEYS)
    # procam-calibration's "rms" is cv2.stereoCalibrate's, over camera and projector points together
    rms_name = "stereo" if values.get("proj_int") is not None else "camera"
    rms_px = {rms_name: float(rms)} if isinstance(rms, float | int) and np.isfinite(rms) else None
    per_view = values.get("per_view_reprojection_errors")
    views = [{"rms_px": float(e)} for e in per_view.ravel()] if isinstance(per_view, np.ndarray) else None
    used = {k_key, d_key, rms_key, "per_view_reprojection_errors", "image_width", "image_height", "img_shape"}
    projector = pose = None
    if values.get("proj_int") is not None:
        projector, pose = _procam_projector(path, values, projector_size, translation_unit)
        used |= {"proj_int", "proj_dist", "translation", *_ROTATION_KEYS}
    scalars = {
        k: v
        for k, v in values.items()
        if k not in used and isinstance(v, int | float | str) and not isinstance(v, _Unreadable)
    }
    scalars = {k: v for k, v in scalars.items() if not isinstance(v, float) or np.isfinite(v)}
    return Calibration(camera, projector, pose, rms_px, None, views, {"opencv": scalars} if scalars else None)


def _procam_projector(path, values, projector_size, translation_unit):
    if projector_size is None:
        raise FileFormatError(
            path,
            "proj_int",
            "this file does not store the projector's resolution: pass projector_size=(W, H)"
            " (command line: --projector WxH)",
        )
    if translation_unit not in TRANSLATION_UNITS:
        raise FileFormatError(
            path,
            "translation",
            "this file does not store the unit of its translation (that of the chessboard"
            " square size used when calibrating): pass translation_unit='mm', 'cm' or 'm' (command line: --unit)",
        )
    width, height = (int(n) for n in projector_size)
    K = _matrix_field(path, "proj_int", values["proj_int"], (3, 3))
    projector = device_from_arrays(
        Field(str(path), "proj_int", None),
        K,
        _distortion(path, "proj_dist", values.get("proj_dist")),
        width,
        height,
        projector=True,
    )
    r_key, R = _first(values, _ROTATION_KEYS)
    if r_key is None:
        raise FileFormatError(path, "rotation", "missing: a projector needs rotation and translation")
    T = np.eye(4)
    T[:3, :3] = _matrix_field(path, r_key, R, (3, 3))
    T[:3, 3] = (
        _matrix_field(path, "translation", values.get("translation"), (3,))
        * TRANSLATION_UNITS[translation_unit]
    )
    return projector, transform_from_matrix(Field(str(path), r_key, None), T)


def opencv_text(camera, *, xml: bool = False, rms_px: float | None = None) -> str:
    """The FileStorage text for one device, with the keys of OpenCV's calibration sample."""
    flags = cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY
    flags |= cv2.FILE_STORAGE_FORMAT_XML if xml else cv2.FILE_STORAGE_FORMAT_YAML
    storage = cv2.FileStorage("camera.xml" if xml else "camera.yml", flags)
    storage.write("image_width", int(camera.width))
    storage.write("image_height", int(camera.height))
    storage.write("camera_matrix", np.asarray(camera.K, dtype=np.float64))
    storage.write("distortion_coefficients", np.asarray(camera.dist, dtype=np.float64).reshape(-1, 1))
    if rms_px is not None:
        storage.write("avg_reprojection_error", float(rms_px))
    return storage.releaseAndGetString()


def write_opencv(camera, path, *, xml: bool = False, rms_px: float | None = None) -> None:
    """Write one device as OpenCV FileStorage YAML (or XML), atomically."""
    atomic_write_text(path, opencv_text(camera, xml=xml, rms_px=rms_px))
