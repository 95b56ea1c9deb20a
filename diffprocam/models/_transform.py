"""Rigid transforms ``T_a_b`` that map points of frame b into frame a (``p_a = T_a_b @ p_b``).

A :class:`RigidTransform` holds a rotation matrix and a translation; composition follows the frame names
(``T_a_c = T_a_b @ T_b_c``). Optimisers parameterise it by ``(rvec, tvec)`` as OpenCV does
(:meth:`RigidTransform.from_rvec_tvec`) or by a twist (:meth:`RigidTransform.exp`).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._lie import se3_exp, se3_log, so3_exp, so3_log


class RigidTransform(eqx.Module):
    """A rigid motion ``p ↦ R p + t``, batched along leading axes of ``R`` and ``t``.

    **Fields:** ``R``: rotation, shape ``(*batch, 3, 3)``; ``t``: translation in metres, ``(*batch, 3)``.
    """

    R: Float[Array, "*batch 3 3"]
    t: Float[Array, "*batch 3"]

    def __init__(self, R: ArrayLike, t: ArrayLike):
        self.R = jnp.asarray(R)
        self.t = jnp.asarray(t, dtype=self.R.dtype)

    @classmethod
    def identity(cls, dtype=jnp.float64) -> "RigidTransform":
        return cls(jnp.eye(3, dtype=dtype), jnp.zeros(3, dtype=dtype))

    @classmethod
    def from_matrix(cls, T: ArrayLike) -> "RigidTransform":
        """From a homogeneous matrix, shape ``(*batch, 4, 4)`` (or the top ``3×4`` block)."""
        T = jnp.asarray(T)
        return cls(T[..., :3, :3], T[..., :3, 3])

    @classmethod
    def from_rvec_tvec(cls, rvec: ArrayLike, tvec: ArrayLike) -> "RigidTransform":
        """From OpenCV's axis-angle ``rvec`` and ``tvec`` (as returned by ``cv2.solvePnP``)."""
        rvec = jnp.asarray(rvec)
        return cls(so3_exp(rvec), jnp.asarray(tvec, dtype=rvec.dtype))

    @classmethod
    def exp(cls, xi: Float[Array, "*batch 6"]) -> "RigidTransform":
        """From a twist ``ξ = (v, ω)``."""
        R, t = se3_exp(jnp.asarray(xi))
        return cls(R, t)

    def log(self) -> Float[Array, "*batch 6"]:
        """The twist ``ξ = (v, ω)`` of this transform."""
        return se3_log(self.R, self.t)

    def rvec(self) -> Float[Array, "*batch 3"]:
        """Axis-angle rotation vector (OpenCV ``rvec``)."""
        return so3_log(self.R)

    def matrix(self) -> Float[Array, "*batch 4 4"]:
        """The homogeneous ``4×4`` matrix."""
        batch = self.R.shape[:-2]
        top = jnp.concatenate([self.R, self.t[..., None]], axis=-1)
        bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], dtype=self.R.dtype), (*batch, 1, 4))
        return jnp.concatenate([top, bottom], axis=-2)

    def inverse(self) -> "RigidTransform":
        """``T_b_a`` from ``T_a_b``."""
        R_inv = jnp.swapaxes(self.R, -1, -2)
        return RigidTransform(R_inv, -jnp.einsum("...ij,...j->...i", R_inv, self.t))

    def __matmul__(self, other: "RigidTransform") -> "RigidTransform":
        """Composition: ``T_a_b @ T_b_c = T_a_c``."""
        if not isinstance(other, RigidTransform):
            return NotImplemented
        return RigidTransform(self.R @ other.R, jnp.einsum("...ij,...j->...i", self.R, other.t) + self.t)

    def apply(self, points: Float[Array, "*batch 3"]) -> Float[Array, "*batch 3"]:
        """Map points of frame b into frame a; the transform's batch broadcasts against the points'."""
        rotated = jnp.einsum("...ij,...j->...i", self.R, points)
        return rotated + jnp.broadcast_to(self.t, rotated.shape)
