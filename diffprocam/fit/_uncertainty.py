"""What a procam calibration's covariance means for its users, and how to check that it is honest.

**Mapping uncertainty per depth.** Users of a rig map a camera pixel ``u`` with its depth ``z`` to a
projector pixel ``p = π_p(T · z·ray_c(u))``. To first order its error is ``J Σ Jᵀ`` with ``Σ`` the
covariance of the 24 rig parameters and ``J = ∂p/∂θ`` at fixed ``(u, z)``: the board poses are
nuisance parameters, already marginalised out of ``Σ`` by the Schur complement. As mrcal shows a
camera's projection uncertainty at a distance, :func:`mapping_uncertainty_maps` gives the 1σ
(``sqrt`` of the trace of the 2×2 covariance) on a grid of projector pixels at several projector
depths spanning the boards' range, a map per depth: small where the boards were, growing towards the
corners and depths they never covered.

**Honesty, two-sided** (:func:`monte_carlo_procam`). The covariance ``σ² (JᵀJ)⁻¹`` is only as right as
the noise model and the lens model. Over repeated calibrations of one simulated rig with fresh noise,
the normalised squared error of each parameter, ``mean_r (θ̂_r − θ)² / σ̂_r²``, must average 1 (an
inflated σ gives less, a deflated one more), and the stated 95 % regions must contain the truth about
95 % of the time. The repeats are one ``jax.vmap`` of the calibration's bundle adjustment (unit
weights, then each device's residuals weighted by ``1/σ`` estimated from its own residuals until the
estimate settles) over noise draws, started from the nominal calibration with its chosen lens models.
"""

import dataclasses

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from ._lm import make_block_problem, solve_block_least_squares
from ._parameters import PoseParameters
from ._procam import (
    MAX_WEIGHTED_PASSES,
    ProcamCalibration,
    ProcamOptions,
    _as_views,
    _calibrated_rig,
    _dof_fraction,
    _map_point,
    _mapping_std,
    _noise_settled,
    _Observations,
    _procam_residuals,
    _refit_setup,
    _solve,
    projector_grid,
    projector_uncertainty_map,
)
from ._view_padding import pad_blocks


@dataclasses.dataclass(frozen=True)
class UncertaintyMaps:
    """1σ projector-pixel error of the camera pixel + depth → projector pixel mapping, per depth.

    **Fields:** ``depths_m`` ``(d,)``: projector z-depths; ``u``, ``v``: ``(w,)``, ``(h,)`` projector
    pixel centres of the grid; ``sigma_px`` ``(d, h, w)``: the 1σ map per depth (NaN outside the camera
    image).
    """

    depths_m: np.ndarray
    u: np.ndarray
    v: np.ndarray
    sigma_px: np.ndarray

    def to_json(self) -> dict:
        """The maps as JSON lists (``null`` outside the camera image), for calibration files."""
        rounded = np.round(self.sigma_px, 5)
        return {"depths_m": self.depths_m.tolist(), "u_px": self.u.tolist(), "v_px": self.v.tolist(),
                "sigma_px": [[[None if not np.isfinite(x) else float(x) for x in row] for row in depth]
                             for depth in rounded]}  # fmt: skip


def board_depths(calibration: ProcamCalibration) -> np.ndarray:
    """``(m,)`` projector z-depth of each board centre of ``calibration``, metres."""
    T = calibration.T_projector_camera
    centres = calibration.T_camera_board[:, 3:] @ np.asarray(T.R).T + np.asarray(T.t)
    return centres[:, 2]


def mapping_uncertainty_maps(
    calibration: ProcamCalibration, depths_m=None, step_px: int = 16
) -> UncertaintyMaps:
    """:func:`~diffprocam.fit.projector_uncertainty_map` at several projector depths (default: the
    nearest board's depth ×0.8, the median board's, the farthest's ×1.2: inside and just outside the
    calibrated volume)."""
    if depths_m is None:
        depths = board_depths(calibration)
        depths_m = (0.8 * depths.min(), float(np.median(depths)), 1.2 * depths.max())
    depths = np.asarray(depths_m, float)
    maps = np.stack([projector_uncertainty_map(calibration, float(d), step_px) for d in depths])
    projector = calibration.projector
    u = np.arange(step_px / 2, projector.width, step_px)
    v = np.arange(step_px / 2, projector.height, step_px)
    return UncertaintyMaps(depths, u, v, maps)


@eqx.filter_jit
def _monte_carlo(board, cam, proj, point_mask, block_mask, shared, constants, poses, free, dof, counts,
                 reweight: bool, max_steps: int):  # fmt: skip
    """The bundle adjustment of :func:`monte_carlo_procam`, vmapped over the noise draws: the unit-weight
    pass, then the noise-weighted passes of :func:`~diffprocam.fit.calibrate_procam`."""
    n = board.shape[1]

    def fit(weights, cam_i, proj_i, start_shared, start_poses):
        w = jnp.broadcast_to(jnp.concatenate([weights, jnp.ones(1)]), (board.shape[0], 3))
        problem = make_block_problem(_procam_residuals, (board, cam_i, proj_i, w), shared, poses,
                                     point_mask=point_mask, block_mask=block_mask, shared_free=free,
                                     constants=constants)  # fmt: skip
        return solve_block_least_squares(problem, start_shared, start_poses, max_steps=max_steps)

    def noise(result, weights):  # as _corner_noise: each device's 2-D RMS over the dof fraction
        sq = jnp.sum(result.residuals**2, axis=-1)
        return jnp.sqrt(jnp.stack([jnp.sum(sq[:, :n]), jnp.sum(sq[:, n:])]) / counts) / weights / dof

    def one(cam_i, proj_i):
        first = fit(jnp.ones(2), cam_i, proj_i, shared, poses)
        if not reweight:
            return jax.flatten_util.ravel_pytree(first.shared)[0], first.shared_cov

        def weighted_pass(carry, _):
            # A settled repeat keeps its weights: its pass restarts at its own solution and stays there.
            sigma, settled, start = carry
            weights = jnp.sqrt(2.0) / jnp.maximum(sigma, 1e-6)
            result = fit(weights, cam_i, proj_i, start.shared, start.blocks)
            again = noise(result, weights)
            now_settled = settled | _noise_settled(sigma, again)
            return (jnp.where(now_settled, sigma, again), now_settled, result), None

        start = (noise(first, jnp.ones(2)), jnp.asarray(False), first)
        (_, _, last), _ = jax.lax.scan(weighted_pass, start, None, length=MAX_WEIGHTED_PASSES)
        return jax.flatten_util.ravel_pytree(last.shared)[0], last.shared_cov

    return jax.vmap(one)(cam, proj)


def monte_carlo_procam(
    calibration: ProcamCalibration,
    boards: list[Float[np.ndarray, "n 3"]],
    camera_corners: Float[np.ndarray, "r m n 2"],
    projector_corners: Float[np.ndarray, "r m n 2"],
    options: ProcamOptions | None = None,
    max_steps: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-run the bundle adjustment of ``calibration`` on ``r`` noise draws of its corners at once.

    **Arguments:** ``calibration``: the nominal fit (start point and lens models); ``boards``: per view
    ``(n, 3)`` (all views the same corner count); ``camera_corners``, ``projector_corners``:
    ``(r, m, n, 2)`` noisy observations, every corner seen (no NaN); ``options``: as the nominal fit's
    (priors are not supported here).

    **Returns:** ``(params (r, 24), cov (r, 24, 24))``, each repeat's estimate and stated covariance.
    """
    options = options or ProcamOptions()
    cam = np.asarray(camera_corners, np.float64)
    proj = np.asarray(projector_corners, np.float64)
    if cam.shape != proj.shape or cam.ndim != 4 or not (np.isfinite(cam).all() and np.isfinite(proj).all()):
        raise ValueError(
            f"corners: expected two finite (r, m, n, 2) arrays, got {cam.shape} and {proj.shape}"
        )
    boards = [np.asarray(b, np.float64).reshape(-1, 3) for b in boards]
    ok = [np.ones(len(b), bool) for b in boards]
    obs = _Observations(boards, list(cam[0]), list(proj[0]), ok)
    shared, constants = _calibrated_rig(calibration)
    free = options.free_mask(shared, calibration.distortion_models or None)
    poses = pad_blocks(PoseParameters.from_vector(calibration.T_camera_board), obs.m_pad)
    pad = ((0, 0), (0, obs.m_pad - obs.m), (0, 0), (0, 0))
    cam = np.pad(cam, pad, mode="edge") if obs.m_pad > obs.m else cam
    proj = np.pad(proj, pad, mode="edge") if obs.m_pad > obs.m else proj
    point_mask = np.concatenate([obs.cam_mask, obs.proj_mask], axis=1)
    counts = np.array([obs.cam_mask.sum(), obs.proj_mask.sum()])
    params, cov = _monte_carlo(obs.board, jnp.asarray(cam), jnp.asarray(proj), point_mask, obs.block_mask, shared,
                               constants, poses, free, _dof_fraction(obs, free), counts, options.reweight,
                               max_steps)  # fmt: skip
    return np.asarray(params), np.asarray(cov)


@dataclasses.dataclass(frozen=True)
class CrossValidationDifference:
    """Two calibrations from disjoint view sets, compared where it matters: their mappings.

    **Fields:** ``views``: ``(views_a, views_b)`` view indices of the two halves; ``depths_m``, ``u``,
    ``v``: the grid as in :class:`UncertaintyMaps`; ``difference_px`` ``(d, h, w)``: ``|p_a − p_b|``,
    the two calibrations' projector pixels of the same camera pixel + depth; ``sigma_px`` ``(d, h, w)``:
    the 1σ that difference should have if both calibrations are right, ``sqrt(tr(Σ_a) + tr(Σ_b))`` of
    their mapping covariances; ``ratio``: the median over the grid of ``difference / sigma``.

    If the lens models and the noise model are right, ``difference / sigma`` behaves as the norm of a
    2-D unit Gaussian over ``√2`` (the σ here is the trace's root, the 2-D RMS), whose median is
    ``sqrt(ln 4 / 2) ≈ 0.83``; a ratio well above 1 means model error that no covariance shows (mrcal's
    test for a too-simple lens model).
    """

    views: tuple
    depths_m: np.ndarray
    u: np.ndarray
    v: np.ndarray
    difference_px: np.ndarray
    sigma_px: np.ndarray

    @property
    def ratio(self) -> float:
        r = self.difference_px / self.sigma_px
        return float(np.nanmedian(r))

    def to_json(self) -> dict:
        return {"views": [list(map(int, half)) for half in self.views], "depths_m": self.depths_m.tolist(),
                "median_difference_px": [float(np.nanmedian(d)) for d in self.difference_px],
                "median_sigma_px": [float(np.nanmedian(s)) for s in self.sigma_px],
                "median_ratio": self.ratio}  # fmt: skip


@jax.jit
def _mapping_and_std(shared, constants, cov, uv_c, depth):
    rig = eqx.combine(shared, constants)
    p = jax.vmap(lambda uv, d: _map_point(rig, uv, d))(uv_c, depth)
    return p, _mapping_std(shared, constants, cov, uv_c, depth)


def cross_validation_difference(
    boards,
    camera_corners,
    projector_corners,
    calibration: ProcamCalibration,
    options: ProcamOptions | None = None,
    *,
    dense: list | None = None,
    depths_m=None,
    step_px: int = 16,
    max_steps: int = 100,
) -> CrossValidationDifference:
    """Calibrate the rig twice, on the even and on the odd views, and compare the two mappings.

    Both halves are fitted from ``calibration`` (warm start) with its lens models and noise weights;
    the grid points (camera pixel + depth) are those of :func:`mapping_uncertainty_maps` for
    ``calibration``, and each half maps them with its own parameters and covariance. Needs at least
    4 views (2 per half).
    """
    options = options or ProcamOptions()
    boards, cam_corners, proj_corners, proj_ok = _as_views(boards, camera_corners, projector_corners)
    obs = _Observations(boards, cam_corners, proj_corners, proj_ok, dense)
    if obs.m < 4:
        raise ValueError(f"the cross-validation difference needs at least 4 views (2 per half), got {obs.m}")
    weights, poses, shared, constants, dense_mask, free = _refit_setup(obs, calibration, options, dense)
    if depths_m is None:
        depths = board_depths(calibration)
        depths_m = (0.8 * depths.min(), float(np.median(depths)), 1.2 * depths.max())
    depths_m = np.asarray(depths_m, float)
    halves = (np.arange(0, obs.m, 2), np.arange(1, obs.m, 2))
    fits = []
    for half in halves:
        keep = np.zeros(obs.m_pad)
        keep[half] = 1.0
        fit = _solve(obs, shared, constants, poses, free, weights, options.priors, block_mask=keep,
                     dense_mask=dense_mask, huber=options.dense_huber, max_steps=max_steps)  # fmt: skip
        fits.append((fit.shared, jnp.asarray(fit.shared_cov)))
    difference, sigma = [], []
    for depth in depths_m:
        (h, w), uv_c, z_c, inside = projector_grid(calibration, float(depth), step_px)
        (p_a, s_a), (p_b, s_b) = (_mapping_and_std(s, constants, c, jnp.asarray(uv_c), jnp.asarray(z_c))
                                  for s, c in fits)  # fmt: skip
        d = np.linalg.norm(np.asarray(p_a) - np.asarray(p_b), axis=-1)
        s = np.hypot(np.asarray(s_a), np.asarray(s_b))
        difference.append(np.where(inside, d, np.nan).reshape(h, w))
        sigma.append(np.where(inside, s, np.nan).reshape(h, w))
    projector = calibration.projector
    u = np.arange(step_px / 2, projector.width, step_px)
    v = np.arange(step_px / 2, projector.height, step_px)
    return CrossValidationDifference(tuple(halves), depths_m, u, v, np.stack(difference), np.stack(sigma))
