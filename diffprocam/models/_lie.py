"""SO(3) and SE(3) exponential and logarithm maps with gradients that stay finite at θ = 0.

Rotations are axis-angle vectors ``ω`` (OpenCV ``rvec``): the rotation by ``θ = ‖ω‖`` about ``ω / θ``.
Rodrigues' formula ``R = I + A [ω]× + B [ω]×²`` with ``A = sin θ / θ`` and ``B = (1 − cos θ) / θ²``
has removable singularities at θ = 0. Evaluating the exact branch on a value that cannot be singular and
selecting the Taylor branch with ``jnp.where`` (the "safe-where" shim) keeps both the value and the
reverse-mode gradient finite: a plain ``where`` would still differentiate ``sin θ / θ`` at θ = 0 and
propagate NaN.

SE(3) tangent vectors are ordered ``ξ = (v, ω)``: translation part first, as in jaxlie.
"""

import jax.numpy as jnp
from jaxtyping import Array, Float

_SMALL_ANGLE_SQ = 1e-6  # θ² below which the Taylor branches are used (error < θ⁸/9! ≈ 3e-30)


def hat(omega: Float[Array, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """The skew-symmetric matrix ``[ω]×`` with ``[ω]× x = ω × x``."""
    x, y, z = omega[..., 0], omega[..., 1], omega[..., 2]
    zero = jnp.zeros_like(x)
    return jnp.stack(
        [
            jnp.stack([zero, -z, y], axis=-1),
            jnp.stack([z, zero, -x], axis=-1),
            jnp.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def _rodrigues_coefficients(theta_sq):
    """``A = sin θ/θ``, ``B = (1 − cos θ)/θ²``, ``C = (θ − sin θ)/θ³`` with safe-where Taylor branches."""
    small = theta_sq < _SMALL_ANGLE_SQ
    safe_sq = jnp.where(small, 1.0, theta_sq)
    theta = jnp.sqrt(safe_sq)
    a = jnp.where(small, 1.0 - theta_sq / 6.0 + theta_sq**2 / 120.0, jnp.sin(theta) / theta)
    b = jnp.where(small, 0.5 - theta_sq / 24.0 + theta_sq**2 / 720.0, (1.0 - jnp.cos(theta)) / safe_sq)
    c = jnp.where(
        small,
        1.0 / 6.0 - theta_sq / 120.0 + theta_sq**2 / 5040.0,
        (theta - jnp.sin(theta)) / (safe_sq * theta),
    )
    return a, b, c


def so3_exp(omega: Float[Array, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """Rotation matrix of an axis-angle vector (equals ``cv2.Rodrigues``).

    **Arguments:** ``omega``: axis-angle vectors, shape ``(*batch, 3)``, radians.

    **Returns:** rotation matrices, shape ``(*batch, 3, 3)``.
    """
    theta_sq = jnp.sum(omega * omega, axis=-1)
    a, b, _ = _rodrigues_coefficients(theta_sq)
    w = hat(omega)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=omega.dtype), w.shape)
    return eye + a[..., None, None] * w + b[..., None, None] * (w @ w)


def _quaternion_from_matrix(R):
    """Unit quaternion ``(w, x, y, z)`` with ``w ≥ 0`` from a rotation matrix (Shepperd's method).

    All four candidate formulas are evaluated on safe denominators and the best-conditioned one is
    selected, so the map is jittable and accurate near θ = π where the trace formula loses precision.
    """
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = jnp.stack(
        [
            jnp.stack(
                [
                    1 + trace,
                    R[..., 2, 1] - R[..., 1, 2],
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 1, 0] - R[..., 0, 1],
                ],
                -1,
            ),
            jnp.stack(
                [
                    R[..., 2, 1] - R[..., 1, 2],
                    1 + m00 - m11 - m22,
                    R[..., 0, 1] + R[..., 1, 0],
                    R[..., 0, 2] + R[..., 2, 0],
                ],
                -1,
            ),
            jnp.stack(
                [
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 0, 1] + R[..., 1, 0],
                    1 - m00 + m11 - m22,
                    R[..., 1, 2] + R[..., 2, 1],
                ],
                -1,
            ),
            jnp.stack(
                [
                    R[..., 1, 0] - R[..., 0, 1],
                    R[..., 0, 2] + R[..., 2, 0],
                    R[..., 1, 2] + R[..., 2, 1],
                    1 - m00 - m11 + m22,
                ],
                -1,
            ),
        ],
        axis=-2,
    )  # (*batch, 4, 4): row k is 4·q·q_k
    diag = jnp.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = jnp.argmax(diag, axis=-1)
    q = jnp.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return q * jnp.where(q[..., :1] < 0, -1.0, 1.0)


def so3_log(R: Float[Array, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """Axis-angle vector of a rotation matrix, ``θ ∈ [0, π]`` (inverse of :func:`so3_exp`).

    Goes through the unit quaternion ``(cos θ/2, sin θ/2 · axis)``: ``ω = 2 atan2(‖v‖, w) · v/‖v‖``,
    well conditioned at every angle; the ratio ``2 atan2(‖v‖, w)/‖v‖`` takes its Taylor branch
    ``2/w (1 − ‖v‖²/(3w²))`` near the identity.
    """
    q = _quaternion_from_matrix(R)
    w, v = q[..., 0], q[..., 1:]
    norm_sq = jnp.sum(v * v, axis=-1)
    small = norm_sq < _SMALL_ANGLE_SQ
    safe_norm = jnp.sqrt(jnp.where(small, 1.0, norm_sq))
    safe_w = jnp.where(small, w, 1.0)
    scale = jnp.where(
        small,
        2.0 / safe_w * (1.0 - norm_sq / (3.0 * safe_w**2)),
        2.0 * jnp.arctan2(safe_norm, w) / safe_norm,
    )
    return scale[..., None] * v


def se3_exp(xi: Float[Array, "*batch 6"]) -> tuple[Float[Array, "*batch 3 3"], Float[Array, "*batch 3"]]:
    """``(R, t)`` of a twist ``ξ = (v, ω)``: ``R = exp([ω]×)``, ``t = V v`` with ``V = I + B[ω]× + C[ω]×²``."""
    v, omega = xi[..., :3], xi[..., 3:]
    theta_sq = jnp.sum(omega * omega, axis=-1)
    a, b, c = _rodrigues_coefficients(theta_sq)
    w = hat(omega)
    w2 = w @ w
    eye = jnp.broadcast_to(jnp.eye(3, dtype=xi.dtype), w.shape)
    R = eye + a[..., None, None] * w + b[..., None, None] * w2
    V = eye + b[..., None, None] * w + c[..., None, None] * w2
    return R, jnp.einsum("...ij,...j->...i", V, v)


def se3_log(R: Float[Array, "*batch 3 3"], t: Float[Array, "*batch 3"]) -> Float[Array, "*batch 6"]:
    """Twist ``ξ = (v, ω)`` with ``se3_exp(ξ) == (R, t)``; ``v = V⁻¹ t``, ``V⁻¹ = I − ½[ω]× + D[ω]×²``."""
    omega = so3_log(R)
    theta_sq = jnp.sum(omega * omega, axis=-1)
    a, b, _ = _rodrigues_coefficients(theta_sq)
    small = theta_sq < _SMALL_ANGLE_SQ
    safe_sq = jnp.where(small, 1.0, theta_sq)
    d = jnp.where(small, 1.0 / 12.0 + theta_sq / 720.0, (1.0 - a / (2.0 * b)) / safe_sq)
    w = hat(omega)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=R.dtype), w.shape)
    V_inv = eye - 0.5 * w + d[..., None, None] * (w @ w)
    return jnp.concatenate([jnp.einsum("...ij,...j->...i", V_inv, t), omega], axis=-1)
