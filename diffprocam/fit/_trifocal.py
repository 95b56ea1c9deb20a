"""Estimating the trifocal tensor from point triplets ``x ↔ x′ ↔ x″`` (Hartley & Zisserman, ch. 16).

Three estimators, each seeding the next:

- **Linear** (H&Z alg. 16.1): every triplet gives nine equations ``xⁱ x′ʲ x″ᵏ ε_jqs ε_krt T_i^{qr} = 0_st``
  (four independent), linear in the 27 entries of ``T``; seven or more triplets fix ``T`` up to scale as
  the smallest right singular vector, after Hartley's normalisation of each image (centroid at the
  origin, mean distance √2) without which the pixel-sized coordinates make the system hopelessly
  ill-conditioned. The result need not be a valid tensor (it has 26 dof, a valid one 18).
- **Algebraic** (H&Z alg. 16.2): a valid tensor is ``T_i^{jk} = a_i^j e″ᵏ − e′ʲ b_i^k``, linear in the
  cameras' first three columns once the epipoles ``e′``, ``e″`` are fixed: ``t = E(e′, e″) a``. Minimising
  ``‖A t‖`` over ``‖t‖ = 1`` is then a linear problem on the column space of ``E``, and Levenberg–Marquardt
  over the six epipole coordinates (cost invariant to their scale) minimises the algebraic error over
  all valid tensors. Cheap, and close to the Gold Standard.
- **Gold Standard** (H&Z alg. 16.3): maximum likelihood under Gaussian pixel noise — Levenberg–Marquardt
  over ``P′``, ``P″`` (with ``P = [I | 0]``) and one 3-D point per triplet, minimising the reprojection
  error in all three views, on the block-structured engine of :mod:`diffprocam.fit._lm` (cameras shared,
  points as blocks, so each step is a 24×24 Schur solve). A point is parameterised by its view-1 image
  and inverse depth, ``X = (u, v, 1, ρ)``, which keeps points near the projective frame's plane at
  infinity well conditioned.

:func:`ransac_trifocal` finds the inliers of real matches from 7-point linear hypotheses, and
:func:`fit_trifocal` chains it all: the returned ``rms_px`` is the per-point 2-D RMS reprojection error
over all three views, ``sqrt(Σ ‖x̂ − x‖² / 3n)``, the points re-estimated optimally for the fitted cameras.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Bool, Float

from ..models._trifocal import LEVI_CIVITA, epipoles_from_trifocal, trifocal_from_canonical_cameras
from ..models._trifocal import cameras_from_trifocal as _cameras_from_tensor
from ._lm import BlockProblem, solve_block_least_squares
from ._ransac import ransac

__all__ = [
    "TRIFOCAL_METHODS",
    "TrifocalFit",
    "fit_trifocal",
    "fit_trifocal_algebraic",
    "fit_trifocal_gold_standard",
    "fit_trifocal_linear",
    "ransac_trifocal",
    "trifocal_reprojection_residuals",
]

TRIFOCAL_METHODS = ("linear", "algebraic", "gold")
MIN_POINTS = 7


class TrifocalFit(eqx.Module):
    """The outcome of :func:`fit_trifocal`.

    **Fields:**

    - ``T`` ``(3, 3, 3)``: the tensor in pixel coordinates, ``T[i, j, k] = T_i^{jk}``, ``‖T‖_F = 1``.
    - ``P`` ``(3, 3, 4)``: cameras consistent with it, ``P[0] = [I | 0]`` (a projective frame).
    - ``points`` ``(n, 4)``: homogeneous 3-D points in that frame, re-estimated for ``P``.
    - ``residuals`` ``(n,)``: each triplet's 2-D RMS reprojection error over the three views, in pixels.
    - ``inliers`` ``(n,)``: the triplets the fit used.
    - ``rms_px``: per-point 2-D RMS over the three views and the inliers.
    - ``method``: ``"linear"``, ``"algebraic"`` or ``"gold"``; ``robust``: whether RANSAC chose the inliers.
    """

    T: Float[Array, "3 3 3"]
    P: Float[Array, "3 3 4"]
    points: Float[Array, "n 4"]
    residuals: Float[Array, " n"]
    inliers: Bool[Array, " n"]
    rms_px: float
    method: str = eqx.field(static=True)
    robust: bool = eqx.field(static=True)


# ----------------------------------------------------------------------------------------------------------
# normalisation


def _normalising_similarity(x: Float[Array, "n 2"], w: Float[Array, " n"]):
    """Hartley's similarity: weighted centroid to the origin, mean distance √2. Returns ``(H, x̂, s)``."""
    total = jnp.sum(w)
    centre = jnp.sum(w[:, None] * x, axis=0) / total
    mean_distance = jnp.sum(w * jnp.linalg.norm(x - centre[None], axis=1)) / total
    s = jnp.sqrt(2.0) / mean_distance
    H = jnp.array([[s, 0.0, -s * centre[0]], [0.0, s, -s * centre[1]], [0.0, 0.0, 1.0]])
    return H, (x - centre[None]) * s, s


def _homogeneous(x):
    return jnp.concatenate([x, jnp.ones_like(x[..., :1])], axis=-1)


def _canonical_frame_change(H1):
    """``G = diag(H1, 1)``: takes ``[H1⁻¹ | 0]`` (the first camera in pixels) to ``[I | 0]``."""
    G = jnp.eye(4, dtype=H1.dtype)
    return G.at[:3, :3].set(H1)


def _cameras_to_pixels(P_hat, Hs):
    """Cameras fitted to normalised points → cameras on pixels with the first kept at ``[I | 0]``."""
    G = _canonical_frame_change(Hs[0])
    P1 = jnp.concatenate([jnp.eye(3, dtype=P_hat.dtype), jnp.zeros((3, 1), P_hat.dtype)], axis=1)
    P2 = jnp.linalg.solve(Hs[1], P_hat[1]) @ G
    P3 = jnp.linalg.solve(Hs[2], P_hat[2]) @ G
    return jnp.stack([P1, P2 / jnp.linalg.norm(P2), P3 / jnp.linalg.norm(P3)]), G


def _unit_tensor(T):
    """Scale to ``‖T‖_F = 1`` with the largest-magnitude entry positive (a deterministic sign)."""
    flat = T.reshape(-1)
    sign = jnp.sign(flat[jnp.argmax(jnp.abs(flat))])
    return T * (sign / jnp.linalg.norm(flat))


def _denormalise_tensor(T_hat, Hs):
    """``T_a^{bc} = H1_ia (H2⁻¹)_bj (H3⁻¹)_ck T̂_i^{jk}`` (points map as ``x̂ = H x``, lines as ``Hᵀ l̂``)."""
    return _unit_tensor(
        jnp.einsum("ia,bj,ck,ijk->abc", Hs[0], jnp.linalg.inv(Hs[1]), jnp.linalg.inv(Hs[2]), T_hat)
    )


# ----------------------------------------------------------------------------------------------------------
# linear


def _design_matrix(x1, x2, x3, w):
    """The ``(9n, 27)`` point–point–point system, rows of triplet ``n`` scaled by ``w[n]``."""
    A = jnp.einsum(
        "ni,nj,nk,jqs,krt->nstiqr",
        _homogeneous(x1),
        _homogeneous(x2),
        _homogeneous(x3),
        LEVI_CIVITA,
        LEVI_CIVITA,
    )
    return (A * w[:, None, None, None, None, None]).reshape(-1, 27)


def _linear_normalised(x1, x2, x3, w):
    _, _, vt = jnp.linalg.svd(_design_matrix(x1, x2, x3, w), full_matrices=False)
    return vt[-1].reshape(3, 3, 3)


def _normalise_all(x1, x2, x3, w):
    n1, n2, n3 = (_normalising_similarity(x, w) for x in (x1, x2, x3))
    Hs = jnp.stack([n1[0], n2[0], n3[0]])
    return Hs, (n1[1], n2[1], n3[1]), jnp.stack([n1[2], n2[2], n3[2]])


def _weights(n: int, weights) -> Array:
    return jnp.ones(n) if weights is None else jnp.asarray(weights, dtype=jnp.float64)


def _check_points(x1, x2, x3) -> tuple[Array, Array, Array]:
    xs = tuple(jnp.asarray(x, dtype=jnp.float64) for x in (x1, x2, x3))
    for name, x in zip(("x1", "x2", "x3"), xs, strict=True):
        if x.ndim != 2 or x.shape[1] != 2:
            raise ValueError(f"{name}: expected pixel coordinates of shape (n, 2), got {x.shape}")
    if not xs[0].shape == xs[1].shape == xs[2].shape:
        raise ValueError(f"x1, x2, x3: expected the same number of points, got {[x.shape[0] for x in xs]}")
    if xs[0].shape[0] < MIN_POINTS:
        raise ValueError(f"the trifocal tensor needs at least {MIN_POINTS} triplets, got {xs[0].shape[0]}")
    return xs


# ----------------------------------------------------------------------------------------------------------
# algebraic

# Gauge of the algebraic parameterisation: a_i may be shifted by λ_i e′ (and b_i by λ_i e″) without
# changing T, so the row m of A where |e′_m| is largest is set to zero; these are the kept entries of
# A.ravel() (row-major, A[j, i] = a_i^j) for m = 0, 1, 2. The column space of E does not depend on m.
_KEPT_A_ENTRIES = np.array([[3, 4, 5, 6, 7, 8], [0, 1, 2, 6, 7, 8], [0, 1, 2, 3, 4, 5]])


def _epipole_basis(e2, e3):
    """``E`` ``(27, 15)`` with ``vec T = E (vec A without row m, vec B)``, ``T_i^{jk} = a_i^j e″ᵏ − e′ʲ b_i^k``."""
    eye = jnp.eye(3, dtype=e2.dtype)
    EA = jnp.einsum("jJ,iI,k->ijkJI", eye, eye, e3).reshape(27, 9)
    EB = -jnp.einsum("j,kK,iI->ijkKI", e2, eye, eye).reshape(27, 9)
    keep = jnp.asarray(_KEPT_A_ENTRIES)[jnp.argmax(jnp.abs(e2))]
    return jnp.concatenate([EA[:, keep], EB], axis=1), keep


def _algebraic_solution(epipoles, R):
    """Best valid tensor for fixed epipoles: min ‖R E a‖ over ‖E a‖ = 1. Returns ``(residual, Q, x, E_R, keep)``."""
    e2, e3 = epipoles[:3], epipoles[3:]
    E, keep = _epipole_basis(e2, e3)
    Q, E_R = jnp.linalg.qr(E)
    M = R @ Q
    _, _, vt = jnp.linalg.svd(M, full_matrices=False)
    x = vt[-1]
    return M @ x, Q, x, E_R, keep


def _algebraic_residual(epipoles, R):
    # The sign of the singular vector is arbitrary, but the cost and the step computed at one point are
    # consistent with each other, which is all Levenberg–Marquardt needs.
    return _algebraic_solution(epipoles, R)[0]


_EPIPOLE_SOLVER = optx.LevenbergMarquardt(rtol=1e-12, atol=1e-14, linear_solver=lx.Normal(lx.Cholesky()))


def _algebraic_normalised(x1, x2, x3, w, T0_hat):
    R = jnp.linalg.qr(_design_matrix(x1, x2, x3, w), mode="r")
    e2, e3 = epipoles_from_trifocal(T0_hat)
    sol = optx.least_squares(
        _algebraic_residual, _EPIPOLE_SOLVER, jnp.concatenate([e2, e3]), R, max_steps=100, throw=False
    )
    epipoles = sol.value
    _, Q, x, E_R, keep = _algebraic_solution(epipoles, R)
    a = jax.scipy.linalg.solve_triangular(E_R, x)
    A = jnp.zeros(9, a.dtype).at[keep].set(a[:6]).reshape(3, 3)
    B = a[6:].reshape(3, 3)
    e2, e3 = epipoles[:3], epipoles[3:]
    P1 = jnp.concatenate([jnp.eye(3, dtype=A.dtype), jnp.zeros((3, 1), A.dtype)], axis=1)
    P_hat = jnp.stack([P1, jnp.concatenate([A, e2[:, None]], 1), jnp.concatenate([B, e3[:, None]], 1)])
    return (Q @ x).reshape(3, 3, 3), P_hat


# ----------------------------------------------------------------------------------------------------------
# reprojection (Gold Standard and the residuals of every method)


def _reprojection_residual(shared, block, data):
    """Pixel residuals ``(3, 2)`` of one point ``X = (u, v, 1, ρ)`` under ``P = [I | 0]``, ``P′``, ``P″``."""
    observed, inv_scale = data
    P = jnp.concatenate(
        [
            jnp.concatenate([jnp.eye(3, dtype=shared.dtype), jnp.zeros((3, 1), shared.dtype)], 1)[None],
            shared.reshape(2, 3, 4),
        ]
    )
    X = jnp.stack([block[0], block[1], jnp.ones_like(block[0]), block[2]])
    x = P @ X
    return (x[:, :2] / x[:, 2:] - observed) * inv_scale[:, None]


def _triangulate_dlt(P, observed):
    """Linear triangulation of one point from its images ``(3, 2)``: homogeneous ``(4,)``."""
    rows = observed[:, :, None] * P[:, 2:3, :] - P[:, :2, :]
    rows = rows / jnp.linalg.norm(rows, axis=-1, keepdims=True)
    _, _, vt = jnp.linalg.svd(rows.reshape(6, 4))
    return vt[-1]


def _inverse_depth_points(P, observed):
    X = jax.vmap(_triangulate_dlt, in_axes=(None, 0))(P, observed)
    safe = jnp.where(jnp.abs(X[:, 2]) > 1e-12, X[:, 2], 1e-12)
    return jnp.stack([X[:, 0] / safe, X[:, 1] / safe, X[:, 3] / safe], axis=1)


def _solve_reprojection(P_hat, xn, scales, w, cameras_free):
    """LM over the points (and the cameras where ``cameras_free`` is 1) in normalised coordinates.

    Residuals are scaled back to pixels, so the cost is the pixel reprojection error; triplets with
    ``w = 0`` do not enter it. Returns ``(P_hat, points (n, 3), residuals (n, 3, 2))``.
    """
    observed = jnp.stack(xn, axis=1)  # (n, 3, 2)
    n = observed.shape[0]
    inv_scale = jnp.broadcast_to(1.0 / scales, (n, 3))
    # Built directly rather than by make_block_problem, whose masks are NumPy arrays: here the inlier
    # weights and the cameras' freedom are traced (one compiled program for every method and inlier set).
    problem = BlockProblem(
        residual_fn=_reprojection_residual,
        data=(observed, inv_scale),
        point_mask=jnp.ones((n, 3)),
        block_mask=jnp.asarray(w, jnp.float64),
        shared_free=jnp.broadcast_to(jnp.asarray(cameras_free, jnp.float64), (24,)),
        block_free=jnp.ones(3),
        prior_mean=jnp.zeros(24),
        prior_inv_std=jnp.zeros(24),
    )
    P_unit = P_hat / jnp.linalg.norm(P_hat, axis=(1, 2), keepdims=True)
    result = solve_block_least_squares(
        problem, P_unit[1:].reshape(24), _inverse_depth_points(P_unit, observed), max_steps=200
    )
    P_out = jnp.concatenate([P_unit[:1], result.shared.reshape(2, 3, 4)])
    return P_out, result.blocks, problem.observation_residuals((result.shared, result.blocks))


def _cameras_to_normalised(P, Hs):
    """Pixel cameras with ``P[0] = [I | 0]`` → the same cameras on normalised points (inverse of above)."""
    G = _canonical_frame_change(Hs[0])
    return jnp.einsum("vab,vbc,cd->vad", Hs, P, jnp.linalg.inv(G))


@jax.jit
def _fit_normalised(x1, x2, x3, w, method_index, P_given):
    """One compiled program for every estimator: ``method_index`` 0/1/2 = linear/algebraic/gold, 3 = the
    given pixel cameras ``P_given`` (``P[0] = [I | 0]``) as they are.

    Two passes of the same LM: the Gold Standard (cameras free, inliers only; for the other methods the
    cameras stay fixed), then every triplet's optimal points for the final cameras, which gives the
    residuals of outliers too. Returns pixel ``(T, P, X (n, 4), per-point residuals (n,))``.
    """
    n = x1.shape[0]
    Hs, xn, scales = _normalise_all(x1, x2, x3, w)
    T_lin_hat = _linear_normalised(*xn, w)

    def algebraic(_):
        return _algebraic_normalised(*xn, w, T_lin_hat)[1]

    P0_hat = jax.lax.switch(
        method_index,
        (
            lambda _: _cameras_from_tensor(T_lin_hat),
            algebraic,
            algebraic,
            lambda _: _cameras_to_normalised(P_given, Hs),
        ),
        None,
    )

    def one_pass(P_hat, pass_args):
        free, mask = pass_args
        P_hat, points, residuals = _solve_reprojection(P_hat, xn, scales, mask, free)
        return P_hat, (points, residuals)

    frees = jnp.stack([jnp.where(method_index == 2, 1.0, 0.0), 0.0])
    masks = jnp.stack([w, jnp.ones(n)])
    P_hat, (points, residuals) = jax.lax.scan(one_pass, P0_hat, (frees, masks))
    points, residuals = points[-1], residuals[-1]
    P, G = _cameras_to_pixels(P_hat, Hs)
    X_hat = jnp.stack([points[:, 0], points[:, 1], jnp.ones(n), points[:, 2]], axis=1)
    X = jnp.linalg.solve(G, X_hat.T).T
    X = X / jnp.linalg.norm(X, axis=1, keepdims=True)
    per_point = jnp.sqrt(jnp.mean(jnp.sum(residuals**2, axis=-1), axis=1))
    T = jnp.where(
        method_index == 0,
        _denormalise_tensor(T_lin_hat, Hs),
        _unit_tensor(trifocal_from_canonical_cameras(P[1], P[2])),
    )
    return T, P, X, per_point


_NO_CAMERAS = np.zeros((3, 3, 4))


def _run(x1, x2, x3, weights, method: str, P_given=_NO_CAMERAS):
    x1, x2, x3 = _check_points(x1, x2, x3)
    w = _weights(x1.shape[0], weights)
    index = TRIFOCAL_METHODS.index(method) if method in TRIFOCAL_METHODS else 3
    return _fit_normalised(x1, x2, x3, w, index, jnp.asarray(P_given, jnp.float64))


def fit_trifocal_linear(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    weights: Float[ArrayLike, " n"] | None = None,
) -> Float[Array, "3 3 3"]:
    """The normalised linear estimate (H&Z alg. 16.1) from ``n ≥ 7`` triplets of pixels.

    **Arguments:** ``x1``, ``x2``, ``x3``: pixels ``(n, 2)`` in views 1–3; ``weights`` ``(n,)``: 0/1 to
    leave triplets out without changing shapes (one compiled program serves every inlier set).

    **Returns:** ``T`` ``(3, 3, 3)``, ``‖T‖_F = 1``. Not constrained to be geometrically valid.
    """
    return _run(x1, x2, x3, weights, "linear")[0]


def fit_trifocal_algebraic(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    weights: Float[ArrayLike, " n"] | None = None,
) -> tuple[Float[Array, "3 3 3"], Float[Array, "3 3 4"]]:
    """The algebraic-minimisation estimate (H&Z alg. 16.2), started from the linear one.

    **Returns:** ``(T, P)``: a geometrically valid tensor (``‖T‖_F = 1``) and its cameras
    (``P[0] = [I | 0]``), both in pixel coordinates.
    """
    T, P, _, _ = _run(x1, x2, x3, weights, "algebraic")
    return T, P


def fit_trifocal_gold_standard(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    weights: Float[ArrayLike, " n"] | None = None,
) -> tuple[Float[Array, "3 3 3"], Float[Array, "3 3 4"], Float[Array, "n 4"]]:
    """The Gold Standard (maximum-likelihood) estimate (H&Z alg. 16.3), started from the algebraic one.

    **Returns:** ``(T, P, X)``: the tensor (``‖T‖_F = 1``), cameras with ``P[0] = [I | 0]`` and the
    homogeneous 3-D points ``(n, 4)``, all in the pixel frame.
    """
    T, P, X, _ = _run(x1, x2, x3, weights, "gold")
    return T, P, X


def trifocal_reprojection_residuals(
    P: Float[ArrayLike, "3 3 4"],
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
) -> tuple[Float[Array, " n"], Float[Array, "n 4"]]:
    """Each triplet's 2-D RMS reprojection error over the three views for fixed cameras ``P``.

    The points are estimated optimally (LM per point) for the given cameras, which may be the true
    cameras of a simulation (``P[0]`` any finite camera, taken to ``[I | 0]`` by a change of frame) or
    the cameras of an estimate.

    **Returns:** ``(residuals (n,), X (n, 4))``, ``X`` in the frame where the first camera is ``[I | 0]``.
    """
    P = jnp.asarray(P, dtype=jnp.float64)
    # Take P[0] = [M | m] to [I | 0]: the frame change W = [[M⁻¹, −M⁻¹ m], [0, 1]].
    M_inv = jnp.linalg.inv(P[0, :, :3])
    W = jnp.eye(4).at[:3, :3].set(M_inv).at[:3, 3].set(-M_inv @ P[0, :, 3])
    P = jnp.einsum("vab,bc->vac", P, W)
    _, _, X, residuals = _run(x1, x2, x3, None, "given", P / jnp.linalg.norm(P, axis=(1, 2), keepdims=True))
    return residuals, X


# ----------------------------------------------------------------------------------------------------------
# RANSAC


def _seven_point_cameras(x1, x2, x3):
    """RANSAC's minimal solver: the linear tensor of 7 triplets → pixel cameras (H&Z §15.1.3)."""
    w = jnp.ones(x1.shape[0])
    Hs, xn, _ = _normalise_all(x1, x2, x3, w)
    P, _ = _cameras_to_pixels(_cameras_from_tensor(_linear_normalised(*xn, w)), Hs)
    return P


def _dlt_reprojection_error(P, x1, x2, x3):
    """Each triplet's 2-D RMS reprojection error over the views after DLT triangulation (``inf`` if
    undefined): RANSAC's residual, cheap enough to score every hypothesis on every triplet."""
    observed = jnp.stack([x1, x2, x3], axis=1)
    P = P / jnp.linalg.norm(P, axis=(1, 2), keepdims=True)
    X = jax.vmap(_triangulate_dlt, in_axes=(None, 0))(P, observed)
    x = jnp.einsum("vab,nb->nva", P, X)
    err = jnp.sqrt(jnp.mean(jnp.sum((x[..., :2] / x[..., 2:] - observed) ** 2, axis=-1), axis=1))
    return jnp.where(jnp.isfinite(err), err, jnp.inf)


def ransac_trifocal(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    threshold_px: float = 3.0,
    confidence: float = 0.999,
    max_iterations: int = 4096,
    seed: int = 0,
) -> Bool[Array, " n"]:
    """The inliers of a set of triplets with gross outliers, by :func:`diffprocam.fit.ransac`.

    Each hypothesis is the normalised linear tensor of 7 random triplets (the minimal set of the linear
    method: 28 equations for 26 unknowns), its cameras by H&Z §15.1.3, and every triplet's DLT
    reprojection error (2-D RMS over the three views) against ``threshold_px``. The iteration count
    adapts to the best inlier ratio ``w`` (``log(1 − confidence) / log(1 − w⁷)``); deterministic for a
    given ``seed``.

    **Returns:** the inlier mask ``(n,)`` of the best hypothesis.

    **Raises:** :class:`diffprocam.fit.RansacFailedError` when no hypothesis has more than 7 inliers.
    """
    x1, x2, x3 = _check_points(x1, x2, x3)
    result = ransac(
        _seven_point_cameras,
        _dlt_reprojection_error,
        (x1, x2, x3),
        MIN_POINTS,
        threshold_px,
        confidence=confidence,
        max_iterations=max_iterations,
        seed=seed,
    )
    return jnp.asarray(result.inliers)


def _has_gross_outliers(residuals: np.ndarray, threshold_px: float) -> bool:
    """Whether a non-robust fit's residuals show gross outliers.

    A few outliers stand out: some residual exceeds the threshold and 4 robust standard deviations
    (1.4826 × median). Many outliers drag the whole fit, so the median itself exceeds half the threshold
    (with Gaussian noise it is about 0.8 σ, so this stays quiet up to σ ≈ threshold / 1.6).
    """
    median = float(np.median(residuals))
    return bool(np.any(residuals > max(threshold_px, 4.0 * 1.4826 * median)) or median > threshold_px / 2)


def fit_trifocal(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    method: str = "gold",
    robust: bool | None = None,
    threshold_px: float = 3.0,
    seed: int = 0,
) -> TrifocalFit:
    """Fit the trifocal tensor of three views to pixel triplets, robustly where needed.

    **Arguments:**

    - ``x1``, ``x2``, ``x3``: matched pixels ``(n, 2)``, ``n ≥ 7`` (view 3 is typically the projector).
    - ``method``: ``"linear"`` (H&Z 16.1), ``"algebraic"`` (16.2) or ``"gold"`` (16.3, maximum likelihood).
    - ``robust``: ``True`` runs :func:`ransac_trifocal` first; ``False`` uses every triplet; ``None``
      (default) makes a non-robust Gold Standard fit and switches to RANSAC when it shows gross outliers
      (a residual above ``threshold_px`` and above 4 robust standard deviations, 1.4826 × median, or a
      median residual above ``threshold_px / 2``).
    - ``threshold_px``: inlier threshold on a triplet's 2-D RMS reprojection error, pixels.
    - ``seed``: RANSAC's random seed.

    **Returns:** a :class:`TrifocalFit`. With RANSAC the inlier set is re-estimated from the refined fit
    (triplets within the threshold) and the fit repeated until it is stable (at most three rounds).
    """
    if method not in TRIFOCAL_METHODS:
        raise ValueError(f"method: expected one of {', '.join(TRIFOCAL_METHODS)}, got {method!r}")
    x1, x2, x3 = _check_points(x1, x2, x3)
    n = x1.shape[0]
    if robust is None:
        # The probe is the Gold Standard whatever the method: the linear fit spreads a few outliers' error
        # over every triplet (a few outliers raise the median residual far above the noise), the ML fit
        # much less.
        residuals = _run(x1, x2, x3, None, "gold")[3]
        robust = _has_gross_outliers(np.asarray(residuals), threshold_px)
    inliers = np.asarray(ransac_trifocal(x1, x2, x3, threshold_px, seed=seed)) if robust else np.ones(n, bool)
    for _ in range(3):
        T, P, X, residuals = _run(x1, x2, x3, inliers, method)
        if not robust:
            break
        refined = np.asarray(residuals) < threshold_px
        if refined.sum() < MIN_POINTS or np.array_equal(refined, inliers):
            break
        inliers = refined
    residuals = np.asarray(residuals)
    rms = float(np.sqrt(np.mean(residuals[inliers] ** 2)))
    return TrifocalFit(T, P, X, jnp.asarray(residuals), jnp.asarray(inliers), rms, method, bool(robust))
