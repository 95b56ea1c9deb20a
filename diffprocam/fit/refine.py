"""Geometric refinement of small models (≤ a few dozen parameters) on the block LM engine.

The direct matrix and homography refinements are single-block problems: every observation depends on
all parameters. They run on :func:`diffprocam.fit.lm.solve_block_least_squares` with one block and no
per-block parameters, which gives Marquardt scaling, parameter masks, robust losses and the covariance
for free. The observations are padded to a power of two (with copies of the first one, masked out) so
that inlier sets of similar size share one compiled program.
"""

import jax.numpy as jnp
import numpy as np

from .lm import LeastSquaresResult, make_block_problem, solve_block_least_squares
from .robust import AbstractLoss

_MIN_BUCKET = 64


def padded_size(n: int) -> int:
    """The compiled problem size for ``n`` observations: the next power of two, at least 64."""
    return max(_MIN_BUCKET, 1 << max(int(n) - 1, 0).bit_length())


def solve_single_block(
    residual_fn,
    observations: tuple[np.ndarray, ...],
    constants: np.ndarray,
    y0: np.ndarray,
    *,
    free: np.ndarray | None = None,
    loss: AbstractLoss | None = None,
    max_steps: int = 100,
) -> LeastSquaresResult:
    """Minimise ``Σᵢ ρ(‖rᵢ‖²)`` over the parameters ``y`` of one dense least-squares problem.

    **Arguments:**
    - ``residual_fn(y, block, data) -> (n, d)``: module-level function (the compiled program's identity);
      ``block`` is an empty array; ``data = {"obs": tuple of (n, ...) arrays, "const": (c,)}``.
    - ``observations``: arrays with leading length ``n``; ``constants``: a flat array of problem
      constants (normalisations, …).
    - ``y0`` ``(p,)``: the start; ``free`` ``(p,)``: 1 where estimated, 0 where held (default: all free).
    - ``loss``: robust loss (default plain least squares); ``max_steps``.

    **Returns:** the :class:`~diffprocam.fit.lm.LeastSquaresResult` (``blocks`` empty; ``residuals`` of
    shape ``(1, n_padded, d)``, real ones first).
    """
    n = int(observations[0].shape[0])
    n_pad = padded_size(n)
    obs = tuple(
        jnp.asarray(np.concatenate([o, np.repeat(o[:1], n_pad - n, axis=0)], axis=0)[None]) for o in observations
    )
    mask = np.zeros((1, n_pad))
    mask[0, :n] = 1.0
    data = {"obs": obs, "const": jnp.asarray(np.asarray(constants, dtype=np.float64)[None])}
    y0 = np.asarray(y0, dtype=np.float64)
    problem = make_block_problem(
        residual_fn, data, y0.shape[0], 0, point_mask=mask, shared_free=free, loss=loss
    )
    return solve_block_least_squares(problem, y0, np.zeros((1, 0)), max_steps=max_steps)
