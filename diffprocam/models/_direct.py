"""The direct depth→projector matrix of the Kinect report, with an optional projector-side radial term.

A depth camera pixel ``(x_c, y_c)`` with z-depth ``d_c`` (metres) is the 3-D point ``K_c⁻¹ q`` with
``q = [x_c·d_c, y_c·d_c, d_c, 1]``; a projector maps it to ``K_p [R | t]`` of that point. The product is
one 3×4 matrix ``M`` applied to ``q``, with no intrinsics needed (report §4.3):

    (a, b, c) = M q,        p = (a / c, b / c),

``c`` being the projector's depth (up to scale). A 3×4 matrix cannot bend lines, so a projector lens'
radial distortion is modelled on top, about a centre ``c_d`` with a fixed length scale ``s``:

    p_d = c_d + (p − c_d)(1 + k₁ r² + k₂ r⁴ + …),   r = |p − c_d| / s.

With ``c_d`` the projector's principal point and ``s`` its focal length this is exactly OpenCV's radial
model (``k₁, k₂, k₃``) for square pixels. The depth camera is assumed distortion-free (or its depth
image undistorted) so that ``q`` is linear in the 3-D point.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


class DirectMatrix(eqx.Module):
    """Camera pixel + depth → projector pixel through a 3×4 matrix and an optional radial term.

    **Fields:** ``M`` (3×4, stored with ``‖M‖_F = 1`` and positive projector depth, but any scale
    works); ``center`` (2,) and ``scale`` (scalar) of the radial term, in projector pixels; ``k`` (m,)
    radial coefficients (``m = 0``: none); ``width``, ``height``: projector size in pixels (static).

    Pure, jittable, differentiable in every field and input.
    """

    M: Float[Array, "3 4"]
    center: Float[Array, " 2"]
    scale: Float[Array, ""]
    k: Float[Array, " m"]
    width: int = eqx.field(static=True)
    height: int = eqx.field(static=True)

    def __init__(self, M: ArrayLike, width: int, height: int, center=None, scale=None, k=None, dtype=None):
        dtype = dtype or jnp.result_type(float)
        self.M = jnp.asarray(M, dtype=dtype)
        self.center = jnp.asarray(
            center if center is not None else ((width - 1) / 2, (height - 1) / 2), dtype=dtype
        )
        self.scale = jnp.asarray(
            scale if scale is not None else default_distortion_scale(width, height), dtype=dtype
        )
        self.k = jnp.ravel(jnp.asarray(k if k is not None else np.zeros(0), dtype=dtype))
        self.width = int(width)
        self.height = int(height)

    def __check_init__(self):
        if self.M.shape != (3, 4):
            raise ValueError(f"M: expected a 3x4 matrix, got shape {self.M.shape}")
        if self.center.shape != (2,):
            raise ValueError(f"center: expected 2 values, got shape {self.center.shape}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"projector size must be positive, got {self.width}x{self.height}")

    @property
    def has_distortion(self) -> bool:
        """Whether a radial term is present (``k`` non-empty)."""
        return self.k.shape[0] > 0

    def homogeneous(
        self, uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
    ) -> Float[Array, "*batch 3"]:
        """``M q`` for ``q = [x_c·d_c, y_c·d_c, d_c, 1]``: the homogeneous (undistorted) projector pixel."""
        return direct_homogeneous(self.M, uv, depth)

    def projector_depth(
        self, uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
    ) -> Float[Array, "*batch"]:
        """The third row ``M₃·q``: the projector depth up to the scale of ``M``; ≤ 0 means behind it."""
        return self.homogeneous(uv, depth)[..., 2]

    def undistorted(
        self, uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
    ) -> Float[Array, "*batch 2"]:
        """The projector pixel of the pinhole part alone (before the radial term)."""
        h = self.homogeneous(uv, depth)
        inverse_c = 1.0 / h[..., 2]  # one reciprocal: XLA fuses it into one loop with its users
        return jnp.stack([h[..., 0] * inverse_c, h[..., 1] * inverse_c], axis=-1)

    def distort(self, p: Float[Array, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """Apply the radial term to undistorted projector pixels ``p``."""
        return radial_distort(p, self.center, self.scale, self.k)

    def __call__(
        self, uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
    ) -> Float[Array, "*batch 2"]:
        """Projector pixel ``(x_p, y_p)`` of camera pixel ``uv`` at z-depth ``depth`` (metres)."""
        return self.distort(self.undistorted(uv, depth))

    def distortion_dict(self) -> dict | None:
        """The radial term as ``{"center": [cx, cy], "scale": s, "k": [...]}`` (``diffprocam.direct/1``)."""
        if not self.has_distortion:
            return None
        return {
            "center": [float(v) for v in np.asarray(self.center)],
            "scale": float(self.scale),
            "k": [float(v) for v in np.asarray(self.k)],
        }

    @classmethod
    def from_rig(cls, rig, dtype=None) -> "DirectMatrix":
        """The direct matrix of a calibrated rig (report §4.3): ``M = K_p [R K_c⁻¹ | t]`` with
        ``T_projector_camera = [R | t]``, and the projector's radial distortion ``k₁, k₂, k₃`` as the
        radial term about its principal point, scaled by its focal length (the same mapping, exactly).

        **Raises:** ``ValueError`` for what the direct model cannot represent: a depth camera with lens
        distortion (undistort its depth image first, or fit the matrix to its data with
        :func:`~diffprocam.fit.fit_direct_matrix`), a projector with tangential or rational distortion,
        skew, or non-square pixels.
        """
        camera, projector = rig.camera, rig.projector
        if np.any(np.asarray(camera.dist) != 0):
            raise ValueError(
                "rig: the direct model takes undistorted depth images, but this depth camera has lens "
                f"distortion {np.asarray(camera.dist).tolist()}; undistort the depth first or fit the matrix "
                "to its data (fit_direct_matrix)"
            )
        dist = np.zeros(8)
        dist[: np.asarray(projector.dist).shape[0]] = np.asarray(projector.dist)
        if (
            np.any(dist[[2, 3, 5, 6, 7]] != 0)
            or float(projector.skew) != 0
            or float(projector.fx) != float(projector.fy)
        ):
            raise ValueError(
                "rig: the direct model's radial term has no tangential or rational distortion, skew or "
                f"non-square pixels; this projector has fx={float(projector.fx)}, fy={float(projector.fy)}, "
                f"skew={float(projector.skew)}, dist={np.asarray(projector.dist).tolist()}"
            )
        R, t = np.asarray(rig.T_projector_camera.R), np.asarray(rig.T_projector_camera.t)
        M = np.asarray(projector.K) @ np.hstack([R @ np.linalg.inv(np.asarray(camera.K)), t[:, None]])
        k = np.trim_zeros(dist[[0, 1, 4]], "b")  # k1 r² + k2 r⁴ + k3 r⁶
        return cls(M / np.linalg.norm(M), projector.width, projector.height, (projector.cx, projector.cy),
                   projector.fx, k, dtype=dtype)  # fmt: skip

    @classmethod
    def from_distortion_dict(cls, M: ArrayLike, width: int, height: int, distortion: dict | None, dtype=None):
        """Inverse of :meth:`distortion_dict`: build from a file's ``M``, size and ``distortion`` entry."""
        if not distortion:
            return cls(M, width, height, dtype=dtype)
        return cls(M, width, height, distortion["center"], distortion["scale"], distortion["k"], dtype=dtype)


def default_distortion_scale(width: int, height: int) -> float:
    """Length scale ``s`` of the radial term: half the projector image diagonal, so ``r ≲ 1`` on screen."""
    return 0.5 * float(np.hypot(width, height))


def direct_homogeneous(
    M: Float[Array, "3 4"], uv: Float[Array, "*batch 2"], depth: Float[Array, "*batch"]
) -> Float[Array, "*batch 3"]:
    """``M q`` with ``q = [x_c·d_c, y_c·d_c, d_c, 1]`` for camera pixels ``uv`` and z-depths ``depth``.

    Written out per row, not as a matrix product: on images, XLA on CPU then computes this and what
    follows in one loop (a product of ``(..., 4)`` by ``4×3`` is a separate, slow loop of its own).
    """
    depth = jnp.asarray(depth, dtype=M.dtype)
    x, y = uv[..., 0] * depth, uv[..., 1] * depth
    return jnp.stack([M[i, 0] * x + M[i, 1] * y + M[i, 2] * depth + M[i, 3] for i in range(3)], axis=-1)


def radial_distort(
    p: Float[Array, "*batch 2"], center: Float[Array, " 2"], scale: Float[Array, ""], k: Float[Array, " m"]
) -> Float[Array, "*batch 2"]:
    """``c + (p − c)(1 + k₁ r² + k₂ r⁴ + …)`` with ``r = |p − c| / scale``; the identity for empty ``k``."""
    # Per coordinate, not on (..., 2) arrays: XLA's CPU loops are slow on a short minor axis.
    dx, dy = p[..., 0] - center[0], p[..., 1] - center[1]
    r2 = (dx * dx + dy * dy) / scale**2
    poly = jnp.zeros_like(r2)
    for i in reversed(range(k.shape[0])):  # Horner: k1 r² + k2 r⁴ + …
        poly = (poly + k[i]) * r2
    return jnp.stack([center[0] + dx * (1.0 + poly), center[1] + dy * (1.0 + poly)], axis=-1)
