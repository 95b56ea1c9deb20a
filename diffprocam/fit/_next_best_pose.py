"""Where to hold the board next: the pose that shrinks the mapping uncertainty most.

As AprilCal and Calibration Wizard do for a camera, here for the projector–camera pair: given the
views so far (a :class:`~diffprocam.fit.ProcamCalibration`), each candidate board pose is scored by
the mapping uncertainty the calibration would have with that view added, in expectation, before any
image is taken.

**The expected information of a view.** With the board at pose ``T`` the new view's corners add the
residual rows ``J = [J_s  J_T]`` (shared parameters, the view's own pose), each device's rows divided by
its noise σ, evaluated at the current estimate. Eliminating the new pose (its Schur complement) adds
``ΔH = J_sᵀJ_s − J_sᵀJ_T (J_TᵀJ_T)⁻¹ J_TᵀJ_s`` to the information ``H = Σ⁻¹`` of the free shared
parameters, so the covariance becomes ``(H + ΔH)⁻¹`` — no fit needed, the corners' values do not
enter (Gauss–Newton information depends on where they are, not on what they read).

**The score.** The mean over the grid of :func:`~diffprocam.fit.mapping_uncertainty_maps` (at the
boards' median depth) of the mapping variance ``tr(J_m Σ J_mᵀ)``, i.e. ``tr(Σ M)`` with
``M = mean J_mᵀJ_m``: the squared 1σ mapping error that a user of the rig would see, averaged over
the projector image.

**The candidates.** Board poses at three distances (the nearest, median and farthest board so far),
centred on nine directions over the camera image, facing the camera or tilted 30° about either board
axis; those whose corners all fall inside both images, facing both devices, are scored.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from ..models import RigidTransform, so3_exp, so3_log
from ._parameters import PoseParameters
from ._procam import (
    ProcamCalibration,
    ProcamOptions,
    _calibrated_rig,
    _map_point,
    _procam_residuals,
    projector_grid,
)
from ._uncertainty import board_depths

_TILT_DEG = 30.0


@dataclasses.dataclass(frozen=True)
class NextBestPose:
    """The advice of :func:`next_best_pose`.

    **Fields:** ``T_camera_board``: the suggested pose (a :class:`~diffprocam.models.RigidTransform`);
    ``board``: ``(n, 3)`` the board's corners in its frame; ``corners_camera``, ``corners_projector``:
    ``(n, 2)`` where its corners would appear in each image;
    ``rms_sigma_px``: ``(now, after)``, the RMS over the projector image of the 1σ mapping error now
    and expected with the view added; ``advice``: one line in words; ``candidates``: how many
    poses were scored.
    """

    T_camera_board: RigidTransform
    board: np.ndarray
    corners_camera: np.ndarray
    corners_projector: np.ndarray
    rms_sigma_px: tuple[float, float]
    advice: str
    candidates: int


def _candidate_poses(calibration: ProcamCalibration, board: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """``(T (k, 4, 4), words)``: the module docstring's grid of poses, all of them."""
    middle = 0.5 * (board.min(axis=0) + board.max(axis=0))
    poses = PoseParameters.from_vector(calibration.T_camera_board).transform()
    distances = np.linalg.norm(np.asarray(poses.apply(jnp.asarray(middle))), axis=-1)
    cam = calibration.camera
    image = np.array(
        [[fx * (cam.width - 1), fy * (cam.height - 1)] for fy in (0.2, 0.5, 0.8) for fx in (0.2, 0.5, 0.8)]
    )
    rays = np.asarray(cam.rays(jnp.asarray(image)), float)
    places = (
        "top left",
        "top",
        "top right",
        "left",
        "centre",
        "right",
        "bottom left",
        "bottom",
        "bottom right",
    )
    tilts = ((None, "facing the camera"),
             ((1.0, 0.0, 0.0), f"its top tilted {_TILT_DEG:.0f}° away"),
             ((-1.0, 0.0, 0.0), f"its top tilted {_TILT_DEG:.0f}° towards the camera"),
             ((0.0, 1.0, 0.0), f"turned {_TILT_DEG:.0f}° about its vertical axis, right side away"),
             ((0.0, -1.0, 0.0), f"turned {_TILT_DEG:.0f}° about its vertical axis, left side away"))  # fmt: skip
    Ts, words = [], []
    for d in (distances.min(), np.median(distances), distances.max()):
        for ray, place in zip(rays, places, strict=True):
            centre = d * ray / np.linalg.norm(ray)
            z = centre / np.linalg.norm(centre)
            x = np.cross([0.0, 1.0, 0.0], z)
            x /= np.linalg.norm(x)
            R_look = np.stack([x, np.cross(z, x), z], axis=1)
            for axis, tilt in tilts:
                R = R_look
                if axis is not None:
                    R = R_look @ np.asarray(so3_exp(jnp.asarray(np.radians(_TILT_DEG) * np.asarray(axis))))
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = R, centre - R @ middle
                Ts.append(T)
                words.append(f"{d:.2f} m from the camera, {place} of the camera image, {tilt}")
    return np.stack(Ts), words


def _inside(device, uv) -> bool:
    return bool(np.all(np.isfinite(uv)) and np.all(uv >= 0) and np.all(uv[:, 0] <= device.width - 1)
                and np.all(uv[:, 1] <= device.height - 1))  # fmt: skip


@jax.jit
@functools.partial(jax.vmap, in_axes=(None, None, 0, None, None))
def _view_information(shared, constants, pose: PoseParameters, board, weights):
    """``ΔH`` ``(k, p, p)`` of a board view at each of ``k`` poses (the module docstring), all shared
    parameters."""
    flat, unravel = jax.flatten_util.ravel_pytree(shared)
    pose_flat, unravel_pose = jax.flatten_util.ravel_pytree(pose)

    def residuals(theta, q):
        data = (board, jnp.zeros((board.shape[0], 2)), jnp.zeros((board.shape[0], 2)), weights)
        return jnp.ravel(_procam_residuals(eqx.combine(unravel(theta), constants), unravel_pose(q), data))

    J_s, J_T = jax.jacfwd(residuals, argnums=(0, 1))(flat, pose_flat)
    C = J_T.T @ J_T
    return J_s.T @ J_s - J_s.T @ J_T @ jnp.linalg.solve(C, J_T.T @ J_s)


@jax.jit
def _mapping_metric(shared, constants, uv_c, depth):
    """``M = mean_i J_iᵀ J_i`` of the mapping's Jacobians over the grid points."""
    flat, unravel = jax.flatten_util.ravel_pytree(shared)
    J = jax.vmap(jax.jacfwd(lambda t, uv, d: _map_point(eqx.combine(unravel(t), constants), uv, d)),
                 in_axes=(None, 0, 0))(flat, uv_c, depth)  # fmt: skip
    return jnp.einsum("nip,niq->pq", J, J) / J.shape[0]


def next_best_pose(
    calibration: ProcamCalibration,
    board: Float[np.ndarray, "n 3"],
    options: ProcamOptions | None = None,
    step_px: int = 32,
) -> NextBestPose:
    """The candidate board pose (module docstring) that would shrink the mapping uncertainty most.

    **Arguments:** ``calibration``: the calibration so far; ``board``: ``(n, 3)`` the board's corners in
    its frame (metres, ``Z = 0``); ``options``: the calibration's options (for fixed devices);
    ``step_px``: grid spacing of the score's projector pixels.
    """
    options = options or ProcamOptions()
    board = np.asarray(board, np.float64).reshape(-1, 3)
    shared, constants = _calibrated_rig(calibration)
    free = np.diag(calibration.cov) > 0
    cov = calibration.cov[np.ix_(free, free)]
    H = np.linalg.inv(cov)
    depth = float(np.median(board_depths(calibration)))
    _, uv_c, z_c, inside = projector_grid(calibration, depth, step_px)
    M = np.asarray(_mapping_metric(shared, constants, jnp.asarray(uv_c[inside]), jnp.asarray(z_c[inside])))
    M = M[np.ix_(free, free)]
    s = calibration.sigma_px
    weights = jnp.asarray([np.sqrt(2.0) / s["camera"], np.sqrt(2.0) / s["projector"], 1.0])
    now = float(np.trace(cov @ M))
    Ts, words = _candidate_poses(calibration, board)
    p_cam = np.einsum("kij,nj->kni", Ts[:, :3, :3], board) + Ts[:, None, :3, 3]
    p_proj = np.asarray(calibration.T_projector_camera.apply(jnp.asarray(p_cam)))
    uv = np.asarray(calibration.camera.project(jnp.asarray(p_cam)))
    uv_p = np.asarray(calibration.projector.project(jnp.asarray(p_proj)))
    ok = np.array([p_cam[k, :, 2].min() > 0 and p_proj[k, :, 2].min() > 0 and _inside(calibration.camera, uv[k])
                   and _inside(calibration.projector, uv_p[k]) for k in range(len(Ts))])  # fmt: skip
    if not ok.any():
        raise ValueError("no candidate board pose lies inside both images: the views so far do not say where the "
                         "shared field of view is")  # fmt: skip
    candidates = np.flatnonzero(ok)
    rvecs = np.asarray(so3_log(jnp.asarray(Ts[candidates, :3, :3])))
    dH = np.asarray(_view_information(shared, constants, PoseParameters(rvecs, Ts[candidates, :3, 3]),
                                      jnp.asarray(board), weights))[:, free][:, :, free]  # fmt: skip
    after = np.array([np.trace(np.linalg.solve(H + d, M)) for d in dH])
    k = candidates[int(np.argmin(after))]
    best = (float(after.min()), Ts[k], words[k], uv[k], uv_p[k])
    scored = len(candidates)
    after, T, words, uv, uv_p = best
    rms_now, rms_after = float(np.sqrt(now)), float(np.sqrt(after))
    advice = (f"next board pose: {words}; the RMS mapping uncertainty would drop from {rms_now:.3f} to "
              f"{rms_after:.3f} px")  # fmt: skip
    return NextBestPose(RigidTransform(jnp.asarray(T[:3, :3]), jnp.asarray(T[:3, 3])), board, uv, uv_p,
                        (rms_now, rms_after), advice, scored)  # fmt: skip
