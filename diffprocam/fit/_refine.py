"""Geometric refinement of small dense models (a homography, a direct matrix: ≤ 16 parameters).

Every observation depends on every parameter, so there is no block structure to exploit: this runs
``optx.least_squares`` with ``optx.LevenbergMarquardt`` on the whole Jacobian. Held parameters (the
entry fixing a homogeneous matrix' scale, or the radial terms of a model without them) keep their
start value through a ``where``, which zeroes their Jacobian columns; LM's damping keeps the step
well-defined. The observations are padded to a power of two (copies of the first one, weighted 0) so
that inlier sets of similar size share one compiled program.
"""

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optimistix as optx

_MIN_BUCKET = 64


class RefineResult(NamedTuple):
    """**Fields:** ``y`` ``(p,)``: the estimate; ``converged``: LM met its tolerance; ``iterations``."""

    y: np.ndarray
    converged: bool
    iterations: int


def padded_size(n: int) -> int:
    """The compiled problem size for ``n`` observations: the next power of two, at least 64."""
    return max(_MIN_BUCKET, 1 << max(int(n) - 1, 0).bit_length())


@eqx.filter_jit
def _solve(residual_fn, y0, free, obs, const, weight, max_steps):
    def residuals(z, args):
        del args
        y = jnp.where(free, z, y0)
        return residual_fn(y, obs, const) * weight[:, None]

    solver = optx.LevenbergMarquardt(rtol=1e-10, atol=1e-12)
    sol = optx.least_squares(residuals, solver, y0, max_steps=max_steps, throw=False)
    return jnp.where(free, sol.value, y0), sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


def refine_least_squares(
    residual_fn,
    observations: tuple[np.ndarray, ...],
    constants: np.ndarray,
    y0: np.ndarray,
    *,
    free: np.ndarray | None = None,
    max_steps: int = 200,
) -> RefineResult:
    """Minimise ``Σᵢ ‖rᵢ(y)‖²`` from ``y0`` by Levenberg–Marquardt.

    **Arguments:**
    - ``residual_fn(y, observations, constants) -> (n, d)``: a module-level JAX function (it is part of
      the compiled program's identity).
    - ``observations``: arrays with leading length ``n``; ``constants``: a flat array of problem
      constants (normalisations, …).
    - ``y0`` ``(p,)``: the start; ``free`` ``(p,)``: True where estimated (default: all).
    - ``max_steps``: LM steps before giving up (``converged`` is then False).
    """
    n = int(observations[0].shape[0])
    n_pad = padded_size(n)
    obs = tuple(
        jnp.asarray(np.concatenate([o, np.repeat(o[:1], n_pad - n, axis=0)], axis=0)) for o in observations
    )
    weight = jnp.asarray(np.arange(n_pad) < n, dtype=jnp.float64)
    y0 = jnp.asarray(y0, dtype=jnp.float64)
    free = jnp.ones(y0.shape, bool) if free is None else jnp.asarray(free, bool)
    y, converged, steps = _solve(
        residual_fn, y0, free, obs, jnp.asarray(constants, jnp.float64), weight, max_steps
    )
    return RefineResult(np.asarray(y), bool(converged), int(steps))
