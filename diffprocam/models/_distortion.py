"""Brown–Conrady lens distortion in OpenCV's parameterisation, and its inverse.

On normalised image coordinates ``(x, y) = (X/Z, Y/Z)`` with ``r² = x² + y²`` the distorted point is

    x' = x·(1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶) + 2 p1 x y + p2 (r² + 2x²)
    y' = y·(1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶) + p1 (r² + 2y²) + 2 p2 x y

with coefficients in OpenCV order ``(k1, k2, p1, p2, k3[, k4, k5, k6])`` — 5 (the "plumb bob" model) or
8 (the rational model). There is no closed-form inverse; :func:`undistort_normalized` runs Newton's
method on the 2×2 system to convergence (OpenCV's ``undistortPoints`` stops after 5 fixed-point steps
by default, which is off by tenths of a pixel at the corners of a strongly distorted lens).
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

_NEWTON_MAX_STEPS = 50


def _padded(dist: Float[Array, " n"]) -> Float[Array, " 8"]:
    return jnp.concatenate([dist, jnp.zeros(8 - dist.shape[-1], dtype=dist.dtype)])


def distort_normalized(xy: Float[Array, "*batch 2"], dist: Float[Array, " n"]) -> Float[Array, "*batch 2"]:
    """Apply distortion to undistorted normalised coordinates.

    **Arguments:** ``xy``: ``(*batch, 2)`` normalised coordinates; ``dist``: 5 or 8 coefficients.

    **Returns:** distorted normalised coordinates, ``(*batch, 2)``.
    """
    k1, k2, p1, p2, k3, k4, k5, k6 = _padded(dist)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    if dist.shape[-1] > 5:  # the rational model's denominator; with 5 coefficients it is 1, exactly
        radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return jnp.stack([xd, yd], axis=-1)


def _distortion_jacobian(xy, dist):
    """Entries ``(∂x'/∂x, ∂x'/∂y, ∂y'/∂x, ∂y'/∂y)`` of the distortion's 2×2 Jacobian, in closed form.

    With ``ρ(r²) = num/den`` the radial factor and ``ρ' = dρ/d(r²)``:
    ``∂x'/∂x = ρ + 2x²ρ' + 2p1 y + 6p2 x``, ``∂x'/∂y = ∂y'/∂x = 2xyρ' + 2p1 x + 2p2 y``,
    ``∂y'/∂y = ρ + 2y²ρ' + 6p1 y + 2p2 x``.
    """
    k1, k2, p1, p2, k3, k4, k5, k6 = _padded(dist)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    num = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    d_num = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    d_den = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    radial = num / den
    d_radial = (d_num * den - num * d_den) / (den * den)
    cross = 2 * x * y * d_radial + 2 * p1 * x + 2 * p2 * y
    return (
        radial + 2 * x * x * d_radial + 2 * p1 * y + 6 * p2 * x,
        cross,
        cross,
        radial + 2 * y * y * d_radial + 6 * p1 * y + 2 * p2 * x,
    )


def _newton_step(xy, target, dist):
    a, b, c, d = _distortion_jacobian(xy, dist)
    r = target - distort_normalized(xy, dist)
    det = a * d - b * c
    dx = (d * r[..., 0] - b * r[..., 1]) / det
    dy = (a * r[..., 1] - c * r[..., 0]) / det
    return xy + jnp.stack([dx, dy], axis=-1)


def undistort_normalized(
    xy_distorted: Float[Array, "*batch 2"], dist: Float[Array, " n"], tolerance: float | None = None
) -> Float[Array, "*batch 2"]:
    """Invert :func:`distort_normalized` by Newton's method, iterated to convergence.

    The iteration runs under ``stop_gradient`` until every point moves less than ``tolerance``
    (default: 4 ulp of the dtype, relative) or 50 steps; one final differentiable Newton step then
    gives exact first derivatives with respect to ``xy_distorted`` and ``dist`` (implicit function
    theorem: at the fixed point the step's derivative is ``−J⁻¹ ∂f/∂θ``).

    **Arguments:** ``xy_distorted``: ``(*batch, 2)``; ``dist``: 5 or 8 coefficients.

    **Returns:** undistorted normalised coordinates, ``(*batch, 2)``. Points outside the region where
    the model is invertible (beyond the fold of a strongly negative k1) come back as NaN.
    """
    eps = jnp.finfo(xy_distorted.dtype).eps
    tol = 4 * eps if tolerance is None else tolerance
    target = jax.lax.stop_gradient(xy_distorted)
    dist_fixed = jax.lax.stop_gradient(dist)

    def not_done(state):
        step, _, delta = state
        return (step < _NEWTON_MAX_STEPS) & (delta > tol)

    def iterate(state):
        step, xy, _ = state
        new = _newton_step(xy, target, dist_fixed)
        delta = jnp.max(jnp.abs(new - xy) / (1.0 + jnp.abs(xy)), initial=0.0)
        return step + 1, new, jnp.where(jnp.isfinite(delta), delta, 0.0)

    _, xy, _ = jax.lax.while_loop(not_done, iterate, (0, target, jnp.asarray(jnp.inf, target.dtype)))
    xy = jax.lax.stop_gradient(xy)
    xy = _newton_step(xy, xy_distorted, dist)
    # Reject points where Newton converged onto the wrong branch or not at all.
    error = jnp.linalg.norm(distort_normalized(xy, dist) - xy_distorted, axis=-1)
    ok = error <= 1e3 * eps * (1.0 + jnp.linalg.norm(xy_distorted, axis=-1))
    return jnp.where(ok[..., None], xy, jnp.nan)
