"""Pinhole cameras and projectors with Brown–Conrady distortion, in OpenCV's conventions.

A point ``P = (X, Y, Z)`` in the device frame (x right, y down, z forward, metres) is seen at the pixel

    (x, y) = (X/Z, Y/Z),   (x', y') = distort(x, y),   u = fx x' + s y' + cx,   v = fy y' + cy

where integer pixel coordinates are pixel centres (the top-left pixel covers [-0.5, 0.5]²). With ``s = 0``
this is exactly ``cv2.projectPoints``. :meth:`Camera.unproject` inverts it for a known z-depth.

A projector is the same model run backwards: its pixel ``(u, v)`` emits light along
``Projector.rays(u, v)``. What sets projectors apart is the lens shift: the optics are offset so the
image is thrown upward from a table or downward from a ceiling, and the principal point ``cy`` lies at or
beyond the bottom (or top) edge of the image instead of near its centre.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._device_parameters import (
    DeviceParameters,
    check_camera_matrix,
    check_device,
    lens_shift_fraction,
    normalised_coefficients,
)
from ._distortion import distort_normalized, undistort_normalized


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _require_last_axis(array, size: int, name: str, meaning: str):
    array = jnp.asarray(array)
    if array.ndim == 0 or array.shape[-1] != size:
        raise ValueError(f"{name}: expected shape (..., {size}) of {meaning}, got {array.shape}")
    return array


class Camera(eqx.Module):
    """A pinhole camera with Brown–Conrady distortion (OpenCV's model).

    **Fields:** ``fx, fy, cx, cy, skew``: intrinsics in pixels (scalars);
    ``dist``: distortion coefficients in OpenCV order, 5 or 8; ``width, height``: image size in pixels.

    All methods are pure and jittable; points carry any batch shape. Several cameras (a batch of
    candidate calibrations, say) are handled with ``jax.vmap`` over a stacked Camera; ``width`` and
    ``height`` are static.
    """

    fx: Float[Array, ""]
    fy: Float[Array, ""]
    cx: Float[Array, ""]
    cy: Float[Array, ""]
    skew: Float[Array, ""]
    dist: Float[Array, " n"]
    width: int = eqx.field(static=True)
    height: int = eqx.field(static=True)

    def __init__(self, fx, fy, cx, cy, width: int, height: int, dist=None, skew=0.0, dtype=None):
        dtype = dtype or jnp.result_type(float)
        self.fx = jnp.asarray(fx, dtype=dtype)
        self.fy = jnp.asarray(fy, dtype=dtype)
        self.cx = jnp.asarray(cx, dtype=dtype)
        self.cy = jnp.asarray(cy, dtype=dtype)
        self.skew = jnp.asarray(skew, dtype=dtype)
        self.dist = normalised_coefficients(dist, jnp).astype(dtype)
        self.width = int(width)
        self.height = int(height)

    def __check_init__(self):
        values = {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "skew": self.skew,
            "dist": self.dist,
        }
        concrete = all(_is_concrete(v) for v in values.values())  # traced ones were checked where concrete
        check_device(self.width, self.height, **(values if concrete else {}))

    @classmethod
    def from_opencv(cls, K: ArrayLike, dist: ArrayLike | None, width: int, height: int, dtype=None):
        """From OpenCV's ``cameraMatrix`` (3×3) and ``distCoeffs`` (4, 5 or 8 values, any shape)."""
        K = check_camera_matrix(K)
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height, dist=dist, skew=K[0, 1], dtype=dtype)

    def parameters(self) -> DeviceParameters:
        """The parameters as a file holds them (NumPy float64; concrete values only)."""
        return DeviceParameters(self.width, self.height, np.asarray(self.K, dtype=np.float64),
                                np.asarray(self.dist, dtype=np.float64), isinstance(self, Projector))  # fmt: skip

    @property
    def K(self) -> Float[Array, "3 3"]:
        """The intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``."""
        zero, one = jnp.zeros_like(self.fx), jnp.ones_like(self.fx)
        return jnp.stack(
            [
                jnp.stack([self.fx, self.skew, self.cx], -1),
                jnp.stack([zero, self.fy, self.cy], -1),
                jnp.stack([zero, zero, one], -1),
            ],
            -2,
        )

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return (self.width, self.height)

    def distort(self, xy: Float[Array, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """Undistorted → distorted normalised coordinates."""
        return distort_normalized(xy, self.dist)

    def undistort(self, xy_distorted: Float[Array, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """Distorted → undistorted normalised coordinates (Newton's method to convergence)."""
        return undistort_normalized(xy_distorted, self.dist)

    def pixel_from_normalized(self, xy: Float[Array, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """Undistorted normalised coordinates → pixel ``(u, v)`` (distortion, then ``K``)."""
        xd = self.distort(xy)
        u = self.fx * xd[..., 0] + self.skew * xd[..., 1] + self.cx
        v = self.fy * xd[..., 1] + self.cy
        return jnp.stack([u, v], axis=-1)

    def normalized_from_pixel(self, uv: Float[Array, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """Pixel ``(u, v)`` → undistorted normalised coordinates (``K⁻¹``, then undistortion)."""
        yd = (uv[..., 1] - self.cy) / self.fy
        xd = (uv[..., 0] - self.cx - self.skew * yd) / self.fx
        return self.undistort(jnp.stack([xd, yd], axis=-1))

    def project(self, points: Float[Array, "*batch 3"]) -> Float[Array, "*batch 2"]:
        """Pixel of each 3-D point in this device's frame (equals ``cv2.projectPoints`` with zero pose).

        Points with ``Z ≤ 0`` are behind the device; their pixels are meaningless (callers test ``Z``).
        """
        points = _require_last_axis(points, 3, "points", "(X, Y, Z) in metres")
        return self.pixel_from_normalized(points[..., :2] / points[..., 2:3])

    def unproject(
        self, uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
    ) -> Float[Array, "*batch 3"]:
        """3-D point at pixel ``uv`` and z-depth ``depth`` (metres, not ray length)."""
        uv = _require_last_axis(uv, 2, "uv", "pixel coordinates (u, v)")
        depth = jnp.asarray(depth)
        if depth.shape != uv.shape[:-1]:
            raise ValueError(
                f"depth: expected shape {uv.shape[:-1]} to match uv {uv.shape}, got {depth.shape}"
            )
        xy = self.normalized_from_pixel(uv)
        depth = depth.astype(xy.dtype)
        return jnp.concatenate([xy * depth[..., None], depth[..., None]], axis=-1)

    def rays(self, uv: Float[Array, "*batch 2"]) -> Float[Array, "*batch 3"]:
        """Unit direction of the ray through each pixel, in this device's frame."""
        xy = self.normalized_from_pixel(_require_last_axis(uv, 2, "uv", "pixel coordinates (u, v)"))
        direction = jnp.concatenate([xy, jnp.ones_like(xy[..., :1])], axis=-1)
        return direction / jnp.linalg.norm(direction, axis=-1, keepdims=True)

    def pixel_grid(self, dtype=None) -> Float[Array, "height width 2"]:
        """``(u, v)`` of every pixel centre, indexed ``grid[v, u]``."""
        dtype = dtype or self.fx.dtype
        u, v = jnp.meshgrid(jnp.arange(self.width, dtype=dtype), jnp.arange(self.height, dtype=dtype))
        return jnp.stack([u, v], axis=-1)


class Projector(Camera):
    """A projector: a :class:`Camera` whose pixels emit light instead of sensing it.

    Same parameters and methods; :attr:`lens_shift` and :meth:`from_throw_ratio` describe the optics in
    the terms projector datasheets use.
    """

    @classmethod
    def from_throw_ratio(
        cls,
        width: int,
        height: int,
        throw_ratio: float,
        lens_shift: tuple[float, float] = (0.0, 0.5),
        dist=None,
        dtype=None,
    ) -> "Projector":
        """A projector from datasheet optics.

        **Arguments:**
        - ``throw_ratio``: throw distance / image width, so ``fx = fy = throw_ratio · width``.
        - ``lens_shift``: offset of the optical axis from the image centre as a fraction of the image
          size, ``(sx, sy)``; ``sy = 0.5`` puts the principal point on the bottom edge (a table-top
          projector throwing upward sees its image above the axis), ``sy > 0.5`` beyond it.
        """
        f = throw_ratio * width
        cx = (width - 1) / 2 + lens_shift[0] * width
        cy = (height - 1) / 2 + lens_shift[1] * height
        return cls(f, f, cx, cy, width, height, dist=dist, dtype=dtype)

    @property
    def lens_shift(self) -> Float[Array, " 2"]:
        """Principal-point offset from the image centre as a fraction of the image size, ``(sx, sy)``.

        ``sy = 0.5`` means the principal point lies on the bottom edge; values beyond 0.5 are normal for
        ceiling- or table-mounted projectors.
        """
        return jnp.stack(lens_shift_fraction(self.cx, self.cy, self.width, self.height), axis=-1)

    @property
    def throw_ratio(self) -> Float[Array, ""]:
        """Throw distance / image width, ``fx / width``."""
        return self.fx / self.width


def device_model(parameters: DeviceParameters, dtype=None) -> Camera:
    """The :class:`Camera` (or :class:`Projector`) that ``parameters`` describe."""
    cls = Projector if parameters.projector else Camera
    return cls.from_opencv(parameters.K, parameters.dist, parameters.width, parameters.height, dtype=dtype)
