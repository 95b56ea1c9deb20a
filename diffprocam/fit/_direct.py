"""Fit the direct depth→projector matrix: RANSAC on the linear solver, then LM on projector pixels.

The Kinect report fits ``M`` by the algebraic DLT on hand-cleaned correspondences (§4.3.2). Three
things go wrong on real data, and each step here answers one:

1. Gross outliers (a circle detected on the wrong surface, a depth pixel on an edge) ruin a least-squares
   fit: hundreds of pixels off. **RANSAC** on 6-point minimal samples finds the inliers.
2. The algebraic error ``‖A m‖`` weights each correspondence by its projector depth and is not the
   error anyone sees. **Levenberg–Marquardt** minimises the geometric error in projector pixels,
   ``Σ |p(x_c, y_c, d_c) − (x_p, y_p)|²``, from the DLT start, and the inliers are re-selected with the
   refined model until they stop changing.
3. A projector lens bends lines, which no 3×4 matrix can. ``model="direct+distortion"`` adds the radial
   term of :class:`~diffprocam.models.DirectMatrix` (``k₁, k₂`` and its centre, which for a lens-shifted
   projector lies far from the image centre); the linear stage is unchanged.

``model="affine"`` is the report's baseline (Fig. 3): an affine pixel map that ignores depth, fitted by
RANSAC on 3-point samples and least squares on the inliers (which, for a linear model, is already the
geometric optimum).

The LM problem is solved in Hartley/whitened coordinates (``M = T₂⁻¹ M' T₃``) so that the parameters are
of order one; the largest entry of the initial ``M'`` is held fixed to remove the scale ambiguity.
"""

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..models._direct import DirectMatrix, default_distortion_scale, direct_homogeneous, radial_distort
from ._linear import (
    affine_core,
    affine_to_direct,
    apply_homogeneous,
    as_depths,
    as_points,
    check_depth_range,
    check_not_collinear,
    check_not_coplanar,
    direct_points,
    hartley_normalization,
    normalize_projection,
    projection_core,
    require_count,
    require_same_length,
    transfer_residual,
    whitening_normalization,
)
from ._ransac import ransac
from ._refine import refine_least_squares

MODELS = ("direct", "affine", "direct+distortion")
_N_RADIAL = 2


@dataclass(frozen=True, eq=False)
class DirectFit:
    """The outcome of :func:`fit_direct_matrix`.

    **Fields:** ``model``: the fitted :class:`~diffprocam.models.DirectMatrix` (``‖M‖_F = 1``, positive
    projector depth); ``model_name``; ``inliers`` ``(n,)`` bool; ``residuals_px`` ``(n,)``: projector-pixel
    error of every correspondence; ``rms_px``, ``mean_px``: over the inliers; ``threshold_px``;
    ``ransac_iterations`` (0 without RANSAC); ``lm_iterations`` (summed over rounds; 0 for affine);
    ``rounds``: LM / inlier re-selection rounds; ``converged``: the last LM run met its tolerance.
    """

    model: DirectMatrix
    model_name: str
    inliers: np.ndarray
    residuals_px: np.ndarray
    rms_px: float
    mean_px: float
    threshold_px: float
    ransac_iterations: int
    lm_iterations: int
    rounds: int
    converged: bool


# --- JAX kernels (module level: they are part of the compiled programs' identity) -------------------


def _projection_minimal(qn, pn):
    return projection_core(qn, pn)


def _affine_minimal(cn, pn):
    return affine_core(cn, pn)


def _unpack(y, const):
    """Parameters → (M (3×4, original units), centre (2,), scale, k) of the LM problem."""
    T2_inv, T3 = const[:9].reshape(3, 3), const[9:25].reshape(4, 4)
    c0, scale = const[25:27], const[27]
    M = T2_inv @ y[:12].reshape(3, 4) @ T3
    return M, c0 + scale * y[14:16], scale, y[12:14]


def _direct_residual(y, observations, const):
    uv_c, depth, uv_p = observations
    M, center, scale, k = _unpack(y, const)
    h = direct_homogeneous(M, uv_c, depth)
    return radial_distort(h[:, :2] / h[:, 2:3], center, scale, k) - uv_p


# --- the fit -------------------------------------------------------------------------------------


def fit_direct_matrix(
    uv_c: Float[ArrayLike, "n 2"],
    depth: Float[ArrayLike, " n"],
    uv_p: Float[ArrayLike, "n 2"],
    projector_size: tuple[int, int],
    *,
    model: str = "direct",
    threshold_px: float = 4.0,
    robust: bool = True,
    confidence: float = 0.999,
    max_iterations: int = 2000,
    seed: int = 0,
    max_rounds: int = 5,
) -> DirectFit:
    """Fit camera pixel + depth → projector pixel correspondences with a direct matrix.

    **Arguments:**
    - ``uv_c`` ``(n, 2)``: depth-camera pixels; ``depth`` ``(n,)``: z-depth in metres (positive, finite:
      drop "no measurement" rows first); ``uv_p`` ``(n, 2)``: projector pixels.
    - ``projector_size``: ``(width, height)`` in pixels (stored in the model; the radial term's initial
      centre and scale come from it).
    - ``model``: ``"direct"`` (the report's 3×4 matrix), ``"direct+distortion"`` (plus projector radial
      distortion ``k₁, k₂`` about a fitted centre) or ``"affine"`` (the report's depth-free baseline).
    - ``threshold_px``: largest projector-pixel error of an inlier (RANSAC and re-selection).
    - ``robust``: run RANSAC (else all points are inliers and stay so).
    - ``confidence``, ``max_iterations``, ``seed``: RANSAC's adaptive stop and sampler seed.
    - ``max_rounds``: LM / inlier re-selection rounds.

    **Returns:** a :class:`DirectFit`.

    **Raises:** :class:`~diffprocam.fit.FitInputError` subclasses for degenerate input (coplanar
    scene points, constant depth, too few or collinear points, NaN, mismatched shapes);
    :class:`~diffprocam.fit.RansacFailedError` when no consensus exists.
    """
    if model not in MODELS:
        raise ValueError(f"model: expected one of {', '.join(MODELS)}, got {model!r}")
    width, height = (int(v) for v in projector_size)
    uv_c = as_points(uv_c, 2, "uv_c")
    uv_p = as_points(uv_p, 2, "uv_p")
    require_same_length(uv_c, uv_p, "uv_c, uv_p")
    depth = as_depths(depth, uv_c.shape[0])
    n = uv_c.shape[0]
    T2 = hartley_normalization(uv_p)
    pn = apply_homogeneous(T2, uv_p)
    thr_n = threshold_px * T2[0, 0]  # Hartley's map is a similarity: pixel errors scale by T2[0, 0]

    if model == "affine":
        require_count(n, 3, "an affine map")
        check_not_collinear(uv_c, "uv_c")
        T1 = hartley_normalization(uv_c)
        data = (apply_homogeneous(T1, uv_c), pn)
        if robust:
            found = ransac(
                _affine_minimal, transfer_residual, data, 3, thr_n, refit=affine_core,
                confidence=confidence, max_iterations=max_iterations, seed=seed,
            )  # fmt: skip
            An, inliers, iterations = np.asarray(found.model), found.inliers, found.iterations
        else:
            An, inliers, iterations = np.asarray(affine_core(*data)), np.ones(n, bool), 0
        result = DirectMatrix(affine_to_direct(np.linalg.solve(T2, An @ T1)), width, height)
        return _summarise(result, model, uv_c, depth, uv_p, inliers, threshold_px, iterations, 0, 0, True)

    require_count(n, 6, "a direct depth->projector matrix")
    check_depth_range(depth)
    q = direct_points(uv_c, depth)
    check_not_coplanar(q, "camera points (x_c*d_c, y_c*d_c, d_c)")
    T3 = whitening_normalization(q)
    data = (apply_homogeneous(T3, q), pn)
    if robust:
        found = ransac(
            _projection_minimal, transfer_residual, data, 6, thr_n, refit=projection_core,
            confidence=confidence, max_iterations=max_iterations, seed=seed,
        )  # fmt: skip
        Mn, inliers, iterations = np.asarray(found.model), found.inliers, found.iterations
    else:
        Mn, inliers, iterations = np.asarray(projection_core(*data)), np.ones(n, bool), 0

    scale = default_distortion_scale(width, height)
    const = np.concatenate(
        [np.linalg.inv(T2).ravel(), T3.ravel(), [(width - 1) / 2, (height - 1) / 2], [scale]]
    )
    y = np.concatenate([Mn.ravel() / np.linalg.norm(Mn), np.zeros(2 * _N_RADIAL)])
    free = np.ones_like(y)
    free[int(np.argmax(np.abs(y[:12])))] = 0.0  # the scale of M' is arbitrary: hold its largest entry
    if model == "direct":
        free[12:] = 0.0
    lm_iterations, rounds, converged = 0, 0, False
    for rounds in range(1, max_rounds + 1):  # noqa: B007 (rounds is reported)
        solution = refine_least_squares(
            _direct_residual, (uv_c[inliers], depth[inliers], uv_p[inliers]), const, y, free=free
        )
        y = solution.y
        lm_iterations += int(solution.iterations)
        converged = bool(solution.converged)
        M, center, scale_, k = _unpack(jnp.asarray(y), jnp.asarray(const))
        fitted = DirectMatrix(M, width, height, center, scale_, k if model != "direct" else None)
        if not robust:
            break
        residuals = np.linalg.norm(np.asarray(fitted(jnp.asarray(uv_c), jnp.asarray(depth))) - uv_p, axis=1)
        new = residuals <= threshold_px
        if np.array_equal(new, inliers) or new.sum() < 6:
            break
        inliers = new
    k_fit = fitted.k if model != "direct" else None
    M = normalize_projection(np.asarray(fitted.M), q[inliers])
    result = DirectMatrix(M, width, height, fitted.center, fitted.scale, k_fit)
    return _summarise(
        result, model, uv_c, depth, uv_p, inliers, threshold_px, iterations, lm_iterations, rounds, converged
    )


def _summarise(
    result, model, uv_c, depth, uv_p, inliers, threshold_px, iterations, lm_iterations, rounds, converged
):
    residuals = np.linalg.norm(np.asarray(result(jnp.asarray(uv_c), jnp.asarray(depth))) - uv_p, axis=1)
    r_in = residuals[inliers]
    return DirectFit(
        model=result,
        model_name=model,
        inliers=np.asarray(inliers, bool),
        residuals_px=residuals,
        rms_px=float(np.sqrt(np.mean(r_in**2))),
        mean_px=float(np.mean(r_in)),
        threshold_px=float(threshold_px),
        ransac_iterations=int(iterations),
        lm_iterations=int(lm_iterations),
        rounds=int(rounds),
        converged=bool(converged),
    )
