"""Import of ofxKinectProjectorToolkit calibrations (``calibration.xml``, github.com/genekogan/ofxKinectProjectorToolkit).

The toolkit fits 11 coefficients ``x0 … x10`` (``<CALIBRATION><COEFF0>…``) of a DLT from the depth
source's *world* point ``(X, Y, Z)`` in millimetres to a *normalised* projector point in ``[0, 1]²``
(``ofxKinectProjectorToolkit::getProjectedPoint``):

    u_n = (x0 X + x1 Y + x2 Z + x3) / c,   v_n = (x4 X + x5 Y + x6 Z + x7) / c,   c = x8 X + x9 Y + x10 Z + 1,

i.e. a 3×4 matrix ``P`` with ``P[2, 3] = 1``. Two things outside the file are needed to turn it into our
direct matrix (``diffprocam.direct/1``: depth pixel × depth in metres → projector pixel):

1. **The depth camera's intrinsics** ``fx, fy, cx, cy``: the world point is the depth source's
   back-projection of a depth pixel ``(x, y)`` at z-depth ``Z``. ofxKinect (libfreenect's
   ``freenect_camera_to_world``) gives ``X = (x − cx) Z / fx``, ``Y = (y − cy) Z / fy`` (y down, our
   camera frame; libfreenect's own constants are ``cx = 320``, ``cy = 240``,
   ``fx = fy = reference_distance / (2 · reference_pixel_size)`` of the device); OpenNI's
   ``projectiveToWorld`` gives ``Y = (cy − y) Z / fy`` (y *up*): ``world="openni"``.
2. **The projector's size** ``W × H``: the calibration app maps a corner drawn at framebuffer
   position ``x`` to ``x / W``; framebuffer positions count pixel *edges*, so our pixel-centre
   coordinate is ``u = W u_n − ½`` (and ``v = H v_n − ½``).

Then ``M = S · P · A`` with ``A`` taking ``q = [x d, y d, d, 1]`` (``d`` in metres) to the world point
in millimetres and ``S = [[W, 0, −½], [0, H, −½], [0, 0, 1]]``, scaled to ``‖M‖_F = 1`` with the sign
that makes projector depth positive far along the depth camera's optical axis (the toolkit's ``c = 1``
at the depth camera's centre fixes a scale, not a side: in both shipped files ``c < 0`` from 0.2 m on).
"""

import math
import xml.etree.ElementTree as ElementTree

import numpy as np

from ._direct import DirectCalibration
from ._errors import FileFormatError
from ._textfile import read_text

WORLDS = ("ofxkinect", "openni")
"""World conventions of the toolkit's depth sources: ofxKinect (y down) and OpenNI (y up)."""

_COEFFICIENTS = 11


def is_ofx_kinect_projector(text: str) -> bool:
    head = text[:4096]
    return "<CALIBRATION>" in head and "<COEFF0>" in head


def _intrinsics(depth_camera) -> tuple[float, float, float, float]:
    camera = getattr(depth_camera, "camera_parameters", depth_camera)  # a Calibration: its camera
    if all(hasattr(camera, name) for name in ("fx", "fy", "cx", "cy")):
        values = [float(getattr(camera, name)) for name in ("fx", "fy", "cx", "cy")]
    else:
        try:
            values = [float(v) for v in depth_camera]
        except (TypeError, ValueError):
            values = []
        if len(values) != 4:
            raise ValueError(f"depth_camera: expected a camera or (fx, fy, cx, cy), got {depth_camera!r}")
    if not all(math.isfinite(v) for v in values) or min(values[:2]) <= 0:
        raise ValueError(f"depth_camera: expected finite intrinsics with fx, fy > 0, got {values}")
    return tuple(values)


def ofx_kinect_direct_matrix(
    coefficients, projector_size, depth_camera, world: str = "ofxkinect"
) -> np.ndarray:
    """The direct matrix ``M`` (3×4, ``‖M‖_F = 1``) of the toolkit's 11 ``coefficients`` (module docstring).

    **Arguments:** ``projector_size``: ``(W, H)``; ``depth_camera``: a camera (or calibration) whose
    ``fx, fy, cx, cy`` are used, or the four numbers; ``world``: one of :data:`WORLDS`.
    """
    x = np.asarray(coefficients, np.float64).ravel()
    if x.shape != (_COEFFICIENTS,) or not np.all(np.isfinite(x)):
        raise ValueError(f"coefficients: expected 11 finite numbers, got {x.shape[0]}")
    if world not in WORLDS:
        raise ValueError(f"world: expected one of {', '.join(WORLDS)}, got {world!r}")
    width, height = (int(n) for n in projector_size)
    fx, fy, cx, cy = _intrinsics(depth_camera)
    y_sign = -1.0 if world == "openni" else 1.0
    P = np.array([x[0:4], x[4:8], [x[8], x[9], x[10], 1.0]])
    A = np.array([[1000.0 / fx, 0.0, -1000.0 * cx / fx, 0.0],
                  [0.0, y_sign * 1000.0 / fy, -y_sign * 1000.0 * cy / fy, 0.0],
                  [0.0, 0.0, 1000.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0]])  # fmt: skip
    S = np.array([[width, 0.0, -0.5], [0.0, height, -0.5], [0.0, 0.0, 1.0]])
    M = S @ P @ A
    # The DLT's scale (c = 1 at the world origin) has no sign meaning; ours has: projector depth is
    # positive where the projector sees, taken as far along the depth camera's axis (both face the scene).
    far = M[2, :3] @ np.array([cx, cy, 1.0])
    return M * (np.sign(far) or 1.0) / np.linalg.norm(M)


def read_ofx_kinect_coefficients(path) -> np.ndarray:
    """The 11 coefficients ``COEFF0 … COEFF10`` of a toolkit ``calibration.xml``."""
    text = read_text(path)
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise FileFormatError(path, "", f"not valid XML: {error}") from None
    if root.tag != "CALIBRATION":
        raise FileFormatError(path, "", f"expected <CALIBRATION>, got <{root.tag}>")
    values = []
    for i in range(_COEFFICIENTS):
        element = root.find(f"COEFF{i}")
        if element is None:
            raise FileFormatError(
                path, f"CALIBRATION.COEFF{i}", "missing (the toolkit writes COEFF0 to COEFF10)"
            )
        try:
            value = float((element.text or "").strip())
        except ValueError:
            raise FileFormatError(
                path, f"CALIBRATION.COEFF{i}", f"expected a number, got {element.text!r}"
            ) from None
        if not math.isfinite(value):
            raise FileFormatError(path, f"CALIBRATION.COEFF{i}", f"expected a finite number, got {value}")
        values.append(value)
    return np.array(values)


def read_ofx_kinect_projector(
    path, *, projector_size=None, depth_camera=None, depth_world: str = "ofxkinect"
) -> DirectCalibration:
    """A ``diffprocam.direct/1`` record from an ofxKinectProjectorToolkit ``calibration.xml``.

    **Arguments** (the file stores neither): ``projector_size``: ``(W, H)`` of the projector the
    toolkit was run with (``PROJECTOR_RESOLUTION_X/Y``); ``depth_camera``: the depth camera's
    intrinsics, a camera, a calibration or ``(fx, fy, cx, cy)``; ``depth_world``: ``"ofxkinect"`` or
    ``"openni"`` (which app made the file; module docstring).

    **Returns:** a :class:`DirectCalibration` (model ``direct``) whose ``extra["ofxKinectProjectorToolkit"]``
    keeps the coefficients and what was assumed.

    **Raises:** :class:`FileFormatError` for a malformed file; ``ValueError`` when a needed option is missing.
    """
    coefficients = read_ofx_kinect_coefficients(path)
    if projector_size is None or depth_camera is None:
        raise ValueError(
            f"{path}: an ofxKinectProjectorToolkit calibration maps the depth camera's world points to "
            "projector coordinates normalised to [0, 1]; give the projector size and the depth camera's "
            "intrinsics (command line: --projector WxH --depth-camera FILE|fx,fy,cx,cy; Python: "
            "projector_size=, depth_camera=)"
        )
    M = ofx_kinect_direct_matrix(coefficients, projector_size, depth_camera, depth_world)
    fx, fy, cx, cy = _intrinsics(depth_camera)
    extra = {"ofxKinectProjectorToolkit": {"coefficients": coefficients.tolist(), "world": depth_world,
                                           "depth_camera": {"fx": fx, "fy": fy, "cx": cx, "cy": cy}}}  # fmt: skip
    return DirectCalibration(M, int(projector_size[0]), int(projector_size[1]), extra=extra)
