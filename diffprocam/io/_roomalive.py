"""Import of RoomAlive Toolkit ensemble calibrations (``ProjectorCameraEnsemble`` XML, Kinect v2 + projectors).

RoomAlive (github.com/microsoft/RoomAliveToolkit) writes its calibration with .NET's
``DataContractSerializer``: matrices are ``ValuesByColumn`` (a list of columns), lengths in metres. Its
conventions differ from ours (DESIGN §1) in three ways, all read off its source code
(``ProjectorCameraEnsemble.cs``: ``CalibrateProjectorGroups``, ``UnifyPose``, ``OptimizePose``;
``Kinect2Calibration.cs``; ``CameraMath.Project``):

1. **Frames.** Device frames are x *left*, y *up*, z forward (the Kinect SDK's camera space), i.e. ours
   turned 180° about z: ``p_ours = F p_roomalive`` with ``F = diag(-1, -1, 1)``.
2. **Poses.** ``camera.pose`` maps Kinect depth-camera coordinates to world coordinates and
   ``projector.pose`` projector coordinates to world (``T_WPk`` is its inverse in ``OptimizePose``), so
   ``T_projector_camera = F · projector.pose⁻¹ · camera.pose · F``.
3. **Pixels.** Projector correspondences are fitted as ``(W − column, H − row)``, so in our pixels
   ``cx = W − cx_ra``, ``cy = H − cy_ra``. The depth camera is fitted to the SDK's depth-frame pixel
   ``(X, H − Y)``; rows therefore give ``cy = H − cy_ra``, while columns run to the sensor's *left*
   (Kinect frames are mirrored), which no right-handed camera can model: the imported camera describes the
   depth frame flipped left to right (``depth[:, ::-1]``), pixel ``u = W − 1 − X``, ``cx = W − 1 − cx_ra``.

The distortion is RoomAlive's two radial terms ``(k1, k2)``, unchanged by the 180° turn. The depth camera
is 512×424 (Kinect v2). Projector distortion is not estimated by RoomAlive (zeros in its files).
"""

import xml.etree.ElementTree as ElementTree

import numpy as np

from ._calibration import Calibration, device_from_arrays, transform_from_matrix
from ._errors import FileFormatError
from ._textfile import read_text
from ._validate import Field

KINECT_DEPTH_SIZE = (512, 424)
_FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])
_MAX_ELEMENTS = 100_000


def is_roomalive_ensemble(text: str) -> bool:
    return "<ProjectorCameraEnsemble" in text[:4096]


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(path, element, name: str, where: str):
    for child in element:
        if _local(child.tag) == name:
            return child
    raise FileFormatError(path, f"{where}.{name}", "missing")


def _text(path, element, name: str, where: str) -> str:
    return (_child(path, element, name, where).text or "").strip()


def _matrix(path, element, name: str, where: str, shape) -> np.ndarray:
    field = f"{where}.{name}"
    columns = _child(path, _child(path, element, name, where), "ValuesByColumn", field)
    try:
        values = [[float(value.text) for value in column] for column in columns]
        matrix = np.array(values, dtype=np.float64).T  # stored column by column
    except (TypeError, ValueError):
        raise FileFormatError(path, field, "expected columns of numbers") from None
    if matrix.shape != shape or not np.all(np.isfinite(matrix)):
        got = "x".join(map(str, matrix.shape))
        raise FileFormatError(path, field, f"expected a finite {'x'.join(map(str, shape))} matrix, got {got}")
    return matrix


def _radial(path, element, name: str, where: str) -> np.ndarray:
    k = _matrix(path, element, name, where, (2, 1)).ravel()
    return np.array([k[0], k[1], 0.0, 0.0, 0.0])


def _by_name(path, elements, wanted: str | None, what: str):
    names = [(_text(path, e, "name", what), e) for e in elements]
    if not names:
        raise FileFormatError(path, what, "the ensemble has none")
    if wanted is None:
        return names[0]
    for name, element in names:
        if name == str(wanted):
            return name, element
    raise FileFormatError(
        path, what, f"no {what[:-1]} named {wanted!r}; this file has {[n for n, _ in names]}"
    )


def read_roomalive_ensemble(path, *, kinect: str | None = None, projector: str | None = None) -> Calibration:
    """A rig (Kinect v2 depth camera + one projector) from a RoomAlive ``ProjectorCameraEnsemble`` file.

    **Arguments:** ``kinect``, ``projector``: names of the devices to pair (default: the first of each).

    **Returns:** a :class:`Calibration` in our conventions (see the module docstring): the camera models
    the Kinect depth frame flipped left to right; ``extra["roomalive"]`` names the pair.
    """
    text = read_text(path)
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise FileFormatError(path, "", f"not valid XML: {error}") from None
    if _local(root.tag) != "ProjectorCameraEnsemble":
        raise FileFormatError(path, "", f"expected a ProjectorCameraEnsemble, got <{_local(root.tag)}>")
    if sum(1 for _ in root.iter()) > _MAX_ELEMENTS:
        raise FileFormatError(path, "", f"more than {_MAX_ELEMENTS} XML elements; not a calibration file")
    kinect_name, kinect_element = _by_name(path, list(_child(path, root, "cameras", "")), kinect, "cameras")
    projector_name, projector_element = _by_name(
        path, list(_child(path, root, "projectors", "")), projector, "projectors"
    )
    cam_where, proj_where = f"cameras[{kinect_name}]", f"projectors[{projector_name}]"

    calibration = _child(path, kinect_element, "calibration", cam_where)
    cam_where += ".calibration"
    K_ra = _matrix(path, calibration, "depthCameraMatrix", cam_where, (3, 3))
    width, height = KINECT_DEPTH_SIZE
    K = K_ra.copy()
    K[0, 2], K[1, 2] = width - 1 - K_ra[0, 2], height - K_ra[1, 2]
    camera = device_from_arrays(
        Field(str(path), f"{cam_where}.depthCameraMatrix", None),
        K,
        _radial(path, calibration, "depthLensDistortion", cam_where),
        width,
        height,
    )

    size_text = [_text(path, projector_element, key, proj_where) for key in ("width", "height")]
    if not all(text.isdigit() and 0 < int(text) <= 65536 for text in size_text):
        raise FileFormatError(
            path, f"{proj_where}.width", f"expected a positive integer size, got {size_text}"
        )
    p_width, p_height = (int(text) for text in size_text)
    K_ra = _matrix(path, projector_element, "cameraMatrix", proj_where, (3, 3))
    K = K_ra.copy()
    K[0, 2], K[1, 2] = p_width - K_ra[0, 2], p_height - K_ra[1, 2]
    projector_model = device_from_arrays(
        Field(str(path), f"{proj_where}.cameraMatrix", None),
        K,
        _radial(path, projector_element, "lensDistortion", proj_where),
        p_width,
        p_height,
        projector=True,
    )

    T_world_camera = _matrix(path, kinect_element, "pose", f"cameras[{kinect_name}]", (4, 4))
    T_world_projector = _matrix(path, projector_element, "pose", proj_where, (4, 4))
    T = _FLIP @ np.linalg.solve(T_world_projector, T_world_camera) @ _FLIP
    T[3] = [0.0, 0.0, 0.0, 1.0]  # exact, where the solve leaves rounding noise
    pose = transform_from_matrix(Field(str(path), f"{proj_where}.pose", None), T)
    extra = {
        "roomalive": {
            "kinect": kinect_name,
            "projector": projector_name,
            "camera": "depth, flipped left-right",
            "camera_note": f"the Kinect v2 depth camera of {kinect_name!r} mirrored left-right: use depth[:, ::-1], "
            f"pixel u = {width - 1} - X of the SDK's depth frame",
        }
    }
    return Calibration(camera, projector_model, pose, extra=extra)
