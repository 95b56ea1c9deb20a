"""A camera's or projector's parameters as a calibration file holds them, checked, in plain NumPy.

OpenCV's ``K`` (``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``), ``dist`` (``k1, k2, p1, p2, k3[, k4, k5, k6]``)
and the image size. Every file reader builds these, and a :class:`~diffprocam.models.Camera` or
:class:`~diffprocam.models.Projector` (JAX) only when a computation asks for one: summarising,
checking or converting a file never starts JAX. The checks are the models' own (:func:`check_device`),
so a file that reads builds a valid model.
"""

import dataclasses

import numpy as np

SUPPORTED_COEFFICIENT_COUNTS = (5, 8)
"""Distortion coefficients a model holds: the 5 of the Brown–Conrady ("plumb bob") model or the 8 of the
rational model. Files may also hold 4 (``k3 = 0``) or none, which read as 5."""


class InvalidModelError(ValueError):
    """A camera or projector was built from parameters that do not describe a valid model."""


def normalised_coefficients(dist, xp=np):
    """``dist`` (any shape, or ``None``) as a flat array of 5 or 8 coefficients, in the array module
    ``xp`` (NumPy, or ``jax.numpy`` for a model's possibly traced values)."""
    dist = xp.ravel(xp.asarray(dist if dist is not None else np.zeros(5)))
    n = dist.shape[0]
    if n in (0, 4):  # OpenCV accepts these: no distortion, or (k1, k2, p1, p2) with k3 = 0
        return xp.concatenate([dist, xp.zeros(5 - n, dtype=dist.dtype)])
    if n not in SUPPORTED_COEFFICIENT_COUNTS:
        raise InvalidModelError(
            f"dist: expected 4, 5 or 8 coefficients in OpenCV order (k1, k2, p1, p2, k3[, k4, k5, k6]), got {n}"
        )
    return dist


def check_device(width: int, height: int, **values) -> None:
    """Raise :class:`InvalidModelError` unless the size is positive and each of ``values`` (``fx``,
    ``fy``, ``cx``, ``cy``, ``skew``, ``dist``: those given, maybe batched) finite, the focal lengths
    positive."""
    if width <= 0 or height <= 0:
        raise InvalidModelError(f"image size must be positive, got {width}x{height}")
    for name, value in values.items():
        if not np.all(np.isfinite(np.asarray(value))):
            raise InvalidModelError(f"{name}: must be finite, got {np.asarray(value)}")
    if any(np.any(np.asarray(values[f]) <= 0) for f in ("fx", "fy") if f in values):
        raise InvalidModelError(f"fx, fy: focal lengths must be positive, got {values['fx']}, {values['fy']}")


def check_camera_matrix(K) -> np.ndarray:
    """``K`` as a float64 3×3 array, if it has the pinhole layout; else :class:`InvalidModelError`."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise InvalidModelError(f"K: expected a 3x3 camera matrix, got shape {K.shape}")
    if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
        raise InvalidModelError(f"K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
    return K


def lens_shift_fraction(cx, cy, width: int, height: int):
    """The principal point's offset from the image centre as fractions of the image size, ``(sx, sy)``;
    ``sy = 0.5`` puts it on the bottom edge (see :attr:`~diffprocam.models.Projector.lens_shift`)."""
    return (cx - (width - 1) / 2) / width, (cy - (height - 1) / 2) / height


@dataclasses.dataclass(frozen=True, eq=False)
class DeviceParameters:
    """A device as a file describes it. **Fields:** ``width``, ``height`` (pixels); ``K`` (3×3);
    ``dist`` (5 or 8 coefficients, OpenCV order); ``projector``: whether it is a projector.

    Build with :meth:`from_opencv` (checked); :func:`~diffprocam.models.device_model` gives the JAX
    model, :meth:`Camera.parameters <diffprocam.models.Camera.parameters>` the parameters of one.
    """

    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    projector: bool = False

    @classmethod
    def from_opencv(cls, K, dist, width: int, height: int, projector: bool = False) -> "DeviceParameters":
        """From OpenCV's ``cameraMatrix`` and ``distCoeffs`` (4, 5 or 8 values, any shape, or ``None``)."""
        K = check_camera_matrix(K)
        dist = normalised_coefficients(dist).astype(np.float64)
        width, height = int(width), int(height)
        check_device(width, height, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], skew=K[0, 1], dist=dist)
        return cls(width, height, K, dist, bool(projector))

    fx = property(lambda self: float(self.K[0, 0]))
    fy = property(lambda self: float(self.K[1, 1]))
    cx = property(lambda self: float(self.K[0, 2]))
    cy = property(lambda self: float(self.K[1, 2]))
    skew = property(lambda self: float(self.K[0, 1]))

    @property
    def lens_shift(self) -> np.ndarray:
        """As :attr:`~diffprocam.models.Projector.lens_shift`."""
        return np.array(lens_shift_fraction(self.cx, self.cy, self.width, self.height))

    @property
    def throw_ratio(self) -> float:
        """Throw distance / image width, ``fx / width``."""
        return self.fx / self.width
