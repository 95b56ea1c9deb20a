"""RANSAC over any minimal solver and residual function, deterministic and with an adaptive stop.

RANSAC (Fischler & Bolles, 1981) draws minimal samples, fits a model to each and keeps the one with the
most inliers (residual ≤ threshold, as OpenCV counts them). After each batch of hypotheses the number
of samples still needed is re-estimated from the best inlier ratio ``w`` so far: a sample of ``k``
points is all-inlier with probability ``wᵏ``, so ``N = log(1 − confidence) / log(1 − wᵏ)`` samples find
one with the requested confidence (OpenCV's ``RANSACUpdateNumIters``). The best model is then refitted
to all its inliers, and the inliers re-selected, until the set stops changing.

The hypotheses of a batch are solved and scored together: the minimal solver and the residual
function are ``jax.vmap``-ed over the batch and compiled once per problem. Samples come from NumPy's
generator seeded by ``seed``, so a given input and seed always give the same result.
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._linear import FitInputError, TooFewPointsError


class RansacFailedError(FitInputError):
    """No hypothesis had enough inliers: the correspondences are mostly wrong or the threshold too tight."""


class RansacResult(NamedTuple):
    """**Fields:** ``model`` (what the solver returns); ``inliers`` ``(n,)`` bool; ``iterations``: hypotheses
    drawn; ``inlier_ratio``; ``refits``: refit rounds run."""

    model: Any
    inliers: np.ndarray
    iterations: int
    inlier_ratio: float
    refits: int


def required_iterations(inlier_ratio: float, sample_size: int, confidence: float) -> float:
    """Samples needed to draw one all-inlier minimal sample with probability ``confidence``."""
    p_good = inlier_ratio**sample_size
    if p_good >= 1.0:
        return 0.0
    if p_good <= 0.0:
        return np.inf
    return float(np.log1p(-confidence) / np.log1p(-p_good))


@eqx.filter_jit
def _score_batch(minimal_solver, residual_fn, indices, data, threshold):
    samples = tuple(d[indices] for d in data)  # each (B, k, ...)
    models = jax.vmap(minimal_solver)(*samples)
    residuals = jax.vmap(lambda m: residual_fn(m, *data))(models)  # (B, n)
    inlier = residuals <= threshold  # NaN (a degenerate sample) is never an inlier
    return models, jnp.sum(inlier, axis=1)


@eqx.filter_jit
def _residuals(residual_fn, model, data):
    return residual_fn(model, *data)


def ransac(
    minimal_solver: Callable[..., Any],
    residual_fn: Callable[..., jax.Array],
    data: tuple[np.ndarray, ...],
    sample_size: int,
    threshold: float,
    *,
    refit: Callable[..., Any] | None = None,
    confidence: float = 0.999,
    max_iterations: int = 2000,
    seed: int = 0,
    batch_size: int = 64,
    max_refits: int = 5,
) -> RansacResult:
    """Robustly fit a model to ``data`` with RANSAC.

    **Arguments:**
    - ``minimal_solver(*samples) -> model``: JAX function fitting one model to ``sample_size`` rows of
      each data array (vmapped over hypotheses; may return NaN for a degenerate sample).
    - ``residual_fn(model, *data) -> (n,)``: JAX function, one non-negative residual per row.
    - ``data``: arrays with the same leading length ``n`` (e.g. ``(src, dst)``).
    - ``threshold``: the largest residual of an inlier (same units as ``residual_fn``).
    - ``refit(*inlier_data) -> model``: fit to all inliers (e.g. the least-squares DLT); ``None``: keep
      the best minimal model.
    - ``confidence``, ``max_iterations``: the adaptive stop; ``seed``: the sampler's seed;
      ``batch_size``: hypotheses scored per compiled call.

    **Returns:** a :class:`RansacResult`.

    **Raises:** :class:`TooFewPointsError` if ``n < sample_size``; :class:`RansacFailedError` if no
    hypothesis has more than ``sample_size`` inliers.
    """
    data = tuple(jnp.asarray(d) for d in data)
    n = int(data[0].shape[0])
    if any(int(d.shape[0]) != n for d in data):
        raise ValueError(f"data: arrays must share their leading length, got {[d.shape[0] for d in data]}")
    if n < sample_size:
        raise TooFewPointsError(f"RANSAC needs at least {sample_size} correspondences, got {n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: expected a value in (0, 1), got {confidence}")
    rng = np.random.default_rng(seed)
    thr = jnp.asarray(threshold, dtype=data[0].dtype)
    best_model, best_count, iterations, needed = None, -1, 0, float(max_iterations)
    while iterations < min(needed, max_iterations):
        indices = np.argsort(rng.random((batch_size, n)), axis=1)[:, :sample_size]
        models, counts = _score_batch(minimal_solver, residual_fn, jnp.asarray(indices), data, thr)
        counts = np.asarray(counts)
        b = int(np.argmax(counts))
        iterations += batch_size
        if counts[b] > best_count:
            best_count = int(counts[b])
            best_model = jax.tree_util.tree_map(lambda x, b=b: x[b], models)
            needed = required_iterations(best_count / n, sample_size, confidence)
    if best_count <= sample_size:
        raise RansacFailedError(
            f"RANSAC found no model with more than {sample_size} of {n} correspondences within {threshold} "
            "(residual units): check the correspondences, or raise the threshold"
        )
    inliers = np.asarray(_residuals(residual_fn, best_model, data) <= thr)
    refits = 0
    while refit is not None and refits < max_refits:
        model = refit(*(d[inliers] for d in data))
        new = np.asarray(_residuals(residual_fn, model, data) <= thr)
        refits += 1
        if new.sum() < inliers.sum():
            break
        best_model, changed, inliers = model, bool(np.any(new != inliers)), new
        if not changed:
            break
    return RansacResult(best_model, inliers, iterations, float(inliers.mean()), refits)
