"""Projector–camera calibration: one joint bundle adjustment of both devices and every board pose.

Per view ``i`` the board (corners ``X_j`` in metres, ``Z = 0``) is seen by the camera at its detected
corners ``c_ij`` and "seen" by the projector at ``p_ij`` (from decoded structured light,
:mod:`diffprocam.fit._procam_corners`). With ``T_i = T_camera_board`` the model is

    c_ij ≈ π_c(T_i X_j),        p_ij ≈ π_p(T_projector_camera · T_i X_j),

``π`` each device's pinhole + Brown–Conrady projection (:meth:`~diffprocam.models.Camera.project`).
Shared parameters (the LM's shared block): the :class:`~diffprocam.models.Camera` ``(fx, fy, cx, cy, k1,
k2, p1, p2, k3)``, the :class:`~diffprocam.models.Projector` the same, ``T_projector_camera`` as
:class:`~diffprocam.fit.PoseParameters` ``(rvec, t)`` (:data:`PARAMETER_NAMES`, from the
pytree paths); per-view blocks: the board poses, eliminated by the Schur complement of
:mod:`diffprocam.fit._lm`. OpenCV's usual pipeline instead calibrates each device alone and then runs
``stereoCalibrate`` with the intrinsics fixed: the projector's intrinsics are then fitted to its own
noisy corners without the constraint that every board pose is *the same* for both devices, which is
where its focal length goes wrong. The joint fit uses that constraint.

The two devices' residuals have different noise (camera corners: detector noise; projector corners:
decoding + local fits), so the fit is run once with unit weights, then with each device's residuals
scaled by ``1/σ`` (maximum likelihood under Gaussian noise, and the covariance ``(JᵀJ)⁻¹`` is then in
honest units). The unit-weight pass's residuals share the noisier device's error out to both through
the board poses they have in common: with projector corners eleven times noisier than the camera's,
its camera σ is 1.4× the camera's true noise. So σ is estimated again from each weighted pass, and the fit
repeated with the new weights until they agree with its residuals to :data:`NOISE_TOLERANCE` (at most
:data:`MAX_WEIGHTED_PASSES` passes); with comparable noise the first weighted pass already agrees.

Initialisation: each device alone by Zhang's method with the principal point *free* (a projector's
principal point lies at or beyond its bottom edge; the image centre is a bad guess), planar-PnP board
poses (:func:`diffprocam.fit._camera_calibration.initial_estimate`), then ``T_projector_camera`` as the
rotation average of ``T_projector_board,i · T_camera_board,i⁻¹``.

Dense board points (``dense=``, :mod:`diffprocam.fit._procam_dense`): decoded camera pixels ``u`` on the
board with their projector pixels ``p``. Each adds the residual

    p ≈ π_p(T_projector_camera · X_i(u)),      X_i(u) = the board plane of view i ∩ the camera ray of u,

to view ``i``'s block (the ray through the undistorted pixel, so the exact pixel centre carries no
error and the decoded ``p`` all of it). They enter after the corners-only pass: points whose residual
there exceeds a gate (gross decoding errors) are dropped, the rest are weighted by their own noise
estimate and fitted with a Huber loss, together with both devices' corners.
"""

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..models import Camera, Projector, RigidTransform, so3_exp, so3_log
from ._camera_calibration import CameraModelOptions, initial_estimate
from ._lm import LeastSquaresResult, make_block_problem, solve_block_least_squares
from ._model_selection import (
    CRITERIA,
    DISTORTION_MODELS,
    FULL_MODEL,
    ModelSelection,
    check_distortion_model,
    select_distortion,
)
from ._parameters import PoseParameters, parameter_names, split_skew
from ._robust import HuberLoss
from ._view_padding import pad_blocks, pad_views

_DENSE_BUCKET = 256
START_MODEL = "k1k2p1p2"
"""The first pass's distortion model on a device whose model is chosen from the data."""


class _RigParameters(eqx.Module):
    """The shared parameters of the fit: both devices (5 distortion coefficients each) and ``T``, the
    pose ``T_projector_camera``; its field names are the prefixes of :data:`PARAMETER_NAMES`.
    ``camera_rational``: a fixed camera's rational terms ``(k4, k5, k6)``, a constant (``None`` for
    the five-coefficient model); :func:`_camera_model` is the camera they describe together."""

    camera: Camera
    projector: Projector
    T: PoseParameters
    camera_rational: Float[Array, "3"] | None = None


def _rig_parameters(camera: Camera, projector: Projector, T: PoseParameters):
    """The fit's shared parameters and its constants: the devices' skews (:func:`split_skew`) and an
    8-coefficient camera's ``k4, k5, k6``, which the fit holds (:func:`check_procam_camera`)."""
    dist = camera.dist
    if dist.shape[-1] == 5:
        return split_skew(_RigParameters(camera, projector, T))
    head = Camera(camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height, dist=dist[:5],
                  skew=camera.skew)  # fmt: skip
    shared, constants = split_skew(_RigParameters(head, projector, T))
    return shared, eqx.tree_at(lambda r: r.camera_rational, constants, dist[5:], is_leaf=lambda x: x is None)


def _camera_model(rig: _RigParameters) -> Camera:
    """The fit's camera with its rational terms, if it has any."""
    if rig.camera_rational is None:
        return rig.camera
    c = rig.camera
    return Camera(c.fx, c.fy, c.cx, c.cy, c.width, c.height, dist=jnp.concatenate([c.dist, rig.camera_rational]),
                  skew=c.skew)  # fmt: skip


PARAMETER_NAMES = parameter_names(
    jax.eval_shape(
        lambda: _rig_parameters(
            Camera(1.0, 1.0, 0.0, 0.0, 1, 1),
            Projector(1.0, 1.0, 0.0, 0.0, 1, 1),
            PoseParameters(jnp.zeros(3), jnp.zeros(3)),
        )[0]
    )
)


class WeakGeometryWarning(UserWarning):
    """The board views do not pin the intrinsics down: too few views, too little tilt, or large std."""


@dataclasses.dataclass(frozen=True)
class ProcamOptions:
    """What the procam bundle adjustment estimates.

    **Fields:**
    - ``distortion``: which of each device's ``(k1, k2, p1, p2, k3)`` are estimated: ``"auto"`` (default:
      chosen per device from the data, :mod:`diffprocam.fit._model_selection`), a model name of
      :data:`~diffprocam.fit.DISTORTION_MODELS` for both devices (``"k1k2p1p2"``: ``k3`` held at 0), or
      ``{"camera": ..., "projector": ...}`` per device (a device left out is ``"auto"``).
    - ``criterion``: the information criterion of the selection, ``"aic"`` (default) or ``"bic"``.
    - ``fix_camera``: keep the camera's intrinsics and distortion at the given camera (``--camera``).
    - ``fix_projector``: keep the projector's intrinsics and distortion at their initial value.
    - ``priors``: ``{name: (mean, std)}`` Gaussian priors on parameters named as in
      :data:`PARAMETER_NAMES` (``"projector.cy": (1240.0, 20.0)``), for weak geometry.
    - ``min_tilt_spread_deg``, ``min_views``: below these the geometry is called weak (warning).
    - ``reweight``: the noise-weighted passes (see the module docstring).
    - ``dense_gate_px``: dense points whose error after the corners-only pass exceeds
      ``max(dense_gate_px, 4 σ)`` are dropped as decoding errors (σ: their RMS error there).
    - ``dense_huber``: Huber threshold of the dense points' residuals, in units of their σ.
    """

    distortion: str | dict = "auto"
    criterion: str = "aic"
    fix_camera: bool = False
    fix_projector: bool = False
    priors: dict = dataclasses.field(default_factory=dict)
    min_tilt_spread_deg: float = 15.0
    min_views: int = 4
    reweight: bool = True
    dense_gate_px: float = 2.0
    dense_huber: float = 3.0

    def __post_init__(self):
        for device, model in self.forced_models().items():
            if model != "auto":
                check_distortion_model(model, f"{device} distortion model")
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion: expected one of {', '.join(CRITERIA)}, got {self.criterion!r}")

    def forced_models(self) -> dict:
        """``{"camera": name or "auto", "projector": name or "auto"}`` as the options ask."""
        if isinstance(self.distortion, str):
            return {"camera": self.distortion, "projector": self.distortion}
        unknown = set(self.distortion) - {"camera", "projector"}
        if unknown:
            raise ValueError(f"distortion: expected the devices camera and projector, got {sorted(unknown)}")
        return {device: self.distortion.get(device, "auto") for device in ("camera", "projector")}

    def selected_devices(self) -> tuple[str, ...]:
        """The devices whose distortion model is chosen from the data (not forced, not fixed)."""
        fixed = {"camera": self.fix_camera, "projector": self.fix_projector}
        return tuple(d for d, m in self.forced_models().items() if m == "auto" and not fixed[d])

    def free_mask(self, rig: _RigParameters, models: dict | None = None) -> _RigParameters:
        """Which of the fit's parameters ``rig`` are estimated: a pytree shaped as ``rig``, a boolean per
        intrinsic and per ``dist`` element. ``models``: ``{device: model name}`` (default: the forced
        models, and for a device left to the selection the conventional start ``k1k2p1p2``, which the
        first pass fits)."""
        models = {d: (START_MODEL if m == "auto" else m) for d, m in self.forced_models().items()} | (
            models or {}
        )

        def device(model, fixed, name):
            free = jax.tree_util.tree_map(lambda _: not fixed, model)
            return eqx.tree_at(lambda c: c.dist, free, np.asarray(DISTORTION_MODELS[name]) & (not fixed))

        T = jax.tree_util.tree_map(lambda _: True, rig.T)
        return _RigParameters(device(rig.camera, self.fix_camera, models["camera"]),
                              device(rig.projector, self.fix_projector, models["projector"]), T)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class ProcamCalibration:
    """The result of :func:`calibrate_procam`.

    **Fields:**
    - ``camera``, ``projector``, ``T_projector_camera``: the estimate.
    - ``T_camera_board``: ``(m, 6)`` board poses as ``(rvec, tvec)``.
    - ``params`` ``(24,)``, ``cov`` ``(24, 24)``: the shared vector (:data:`PARAMETER_NAMES`) and its
      covariance (0 for fixed parameters); ``std``: ``{name: σ}``.
    - ``rms_px``: ``{"camera": …, "projector": …}`` reprojection RMS over all corners (unweighted).
    - ``view_rms``: ``(m, 2)`` per view, camera and projector.
    - ``residuals_camera``, ``residuals_projector``: ``(m, n, 2)`` errors (NaN where not observed).
    - ``sigma_px``: noise estimates the final pass was weighted with (RMS of the 2-D error, corrected
      for the degrees of freedom the fit takes, ``RMS / sqrt(1 − P/N)``): ``"camera"``, ``"projector"``
      (corners) and, with dense points, ``"dense"``.
    - ``warnings``: plain-language warnings (weak geometry, outlier views, non-convergence).
    - ``converged``, ``iterations``.
    - ``dense_used``: ``(m,)`` dense points per view that entered the fit (after the gate; zeros
      without dense points); ``rms_dense_px``: their RMS error (NaN without).
    - ``distortion_models``: ``{"camera": name, "projector": name}`` of
      :data:`~diffprocam.fit.DISTORTION_MODELS`, the terms the fit estimated;
      ``model_selection``: the evidence for them (:class:`~diffprocam.fit.ModelSelection`; ``None``
      when both were forced or fixed).
    """

    camera: Camera
    projector: Projector
    T_projector_camera: RigidTransform
    T_camera_board: np.ndarray
    params: np.ndarray
    cov: np.ndarray
    std: dict
    rms_px: dict
    view_rms: np.ndarray
    residuals_camera: np.ndarray
    residuals_projector: np.ndarray
    sigma_px: dict
    warnings: list
    converged: bool
    iterations: int
    dense_used: np.ndarray | None = None
    rms_dense_px: float = float("nan")
    distortion_models: dict = dataclasses.field(default_factory=dict)
    model_selection: ModelSelection | None = None


def _procam_residuals(rig: _RigParameters, pose: PoseParameters, data):
    """Both devices' corner errors of one view, ``(2n, 2)``: camera rows, then projector rows, each
    scaled by its device weight."""
    board, cam_uv, proj_uv, weight = data
    points = pose.transform().apply(board)
    r_cam = (_camera_model(rig).project(points) - cam_uv) * weight[0]
    r_proj = (rig.projector.project(rig.T.transform().apply(points)) - proj_uv) * weight[1]
    return jnp.concatenate([r_cam, r_proj], axis=0)


def _dense_errors(rig: _RigParameters, pose: PoseParameters, cam_uv, proj_uv):
    """Projector errors ``(k, 2)`` of dense points: camera pixel ray ∩ board plane, into the projector."""
    xy = _camera_model(rig).normalized_from_pixel(cam_uv)
    rays = jnp.concatenate([jnp.where(jnp.isfinite(xy), xy, 0.0), jnp.ones_like(xy[:, :1])], axis=1)
    T_camera_board = pose.transform()
    normal = T_camera_board.R[:, 2]
    points = rays * (jnp.dot(normal, T_camera_board.t) / (rays @ normal))[:, None]
    return rig.projector.project(rig.T.transform().apply(points)) - proj_uv


def _procam_dense_residuals(rig: _RigParameters, pose: PoseParameters, data):
    """:func:`_procam_residuals` followed by the view's dense points' rows, ``(2n + k, 2)``."""
    board, cam_uv, proj_uv, weight, dense_cam, dense_proj = data
    corners = _procam_residuals(rig, pose, (board, cam_uv, proj_uv, weight))
    return jnp.concatenate([corners, _dense_errors(rig, pose, dense_cam, dense_proj) * weight[2]], axis=0)


_all_dense_errors = jax.jit(jax.vmap(_dense_errors, in_axes=(None, 0, 0, 0)))


def _as_views(boards, camera_corners, projector_corners):
    """The views as float64 ``(n, 3)``, ``(n, 2)``, ``(n, 2)`` arrays, and where each projector corner
    decoded."""
    boards = [np.asarray(b, np.float64).reshape(-1, 3) for b in boards]
    cam_corners = [np.asarray(c, np.float64).reshape(-1, 2) for c in camera_corners]
    proj_corners = [np.asarray(p, np.float64).reshape(-1, 2) for p in projector_corners]
    return boards, cam_corners, proj_corners, [np.all(np.isfinite(p), axis=1) for p in proj_corners]


def _average_pose(Rs: np.ndarray, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chordal mean of rotations (SVD projection of their sum) and mean translation."""
    U, _, Vt = np.linalg.svd(Rs.sum(axis=0))
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt, ts.mean(axis=0)


def check_procam_camera(camera: Camera, fixed: bool) -> None:
    """Raise ``ValueError`` unless the procam fit can start from ``camera`` (``fixed``: hold it fixed).
    The fit estimates five distortion coefficients and no skew. A camera with the rational model's
    ``k4, k5, k6`` (calibrated alone, where its boards reach the image corners) is used whole when held
    fixed; as a start for a free fit its terms could be neither kept nor estimated. A skew would be
    lost either way."""
    dist = np.asarray(camera.dist, float)
    if not fixed and np.any(dist[5:] != 0):
        raise ValueError(
            f"camera: the procam fit estimates 5 distortion coefficients (k1, k2, p1, p2, k3), so a camera with "
            f"the rational model's k4, k5, k6 = {', '.join(f'{k:.6g}' for k in dist[5:])} can only be held "
            "fixed (fix_camera)"
        )
    if float(camera.skew) != 0:
        raise ValueError(
            f"camera: the procam fit's camera has no skew, and this camera's skew {float(camera.skew):.6g} "
            "would be dropped: calibrate it with zero skew to use it here"
        )


def _camera_start(camera: Camera, size: tuple[int, int]) -> Camera:
    """A calibrated camera (:func:`check_procam_camera`) as the fit's start, without its skew (zero)."""
    dist = np.asarray(camera.dist)
    return Camera(
        camera.fx, camera.fy, camera.cx, camera.cy, *size, dist=dist[:5] if np.all(dist[5:] == 0) else dist
    )


def _calibrated_rig(calibration: "ProcamCalibration") -> tuple[_RigParameters, _RigParameters]:
    """The fit's shared parameters at ``calibration.params``, and its constants."""
    pose = PoseParameters(np.zeros(3), np.zeros(3))
    template, constants = _rig_parameters(calibration.camera, calibration.projector, pose)
    unravel = jax.flatten_util.ravel_pytree(template)[1]
    return unravel(jnp.asarray(calibration.params)), constants


class _Observations:
    """Views packed for the solver (:func:`~diffprocam.fit._view_padding.pad_views`): ``(m_pad, n, ...)``
    arrays with masks; a projector corner that did not decode is masked out (its camera corner fills
    in, so that the residual stays finite)."""

    def __init__(self, boards, cam_corners, proj_corners, proj_ok, dense=None):
        views = pad_views([(b, c, np.where(ok[:, None], p, c), ok)
                           for b, c, p, ok in zip(boards, cam_corners, proj_corners, proj_ok, strict=True)])  # fmt: skip
        self.m, self.m_pad, self.n = views.m, len(views.block_mask), views.point_mask.shape[1]
        self.board, self.cam, self.proj, ok = views.arrays
        self.cam_mask = views.point_mask
        self.proj_mask = views.point_mask * ok
        self.block_mask = views.block_mask
        self.dense_cam = self.dense_proj = self.dense_mask = None
        if dense is not None:
            pairs = [tuple(np.asarray(a, np.float64).reshape(-1, 2) for a in d[:2]) for d in dense]
            k = max(-(-max(len(c) for c, _ in pairs) // _DENSE_BUCKET) * _DENSE_BUCKET, _DENSE_BUCKET)
            # A view without dense points repeats one of its corners: finite, and masked out.
            packed = pad_views([(c, p, np.ones(len(c))) if len(c) else (corners[:1], corners[:1], np.zeros(1))
                                for (c, p), corners in zip(pairs, cam_corners, strict=True)], n=k)  # fmt: skip
            self.dense_cam, self.dense_proj, real = packed.arrays
            self.dense_mask = packed.point_mask * real


def _solve(
    obs: _Observations,
    shared0: _RigParameters,
    constants: _RigParameters,
    poses0: PoseParameters,
    free: _RigParameters,
    weights,
    priors,
    *,
    block_mask=None,
    cam_mask=None,
    proj_mask=None,
    dense_mask=None,
    huber=3.0,
    max_steps=100,
) -> LeastSquaresResult:
    """One bundle adjustment from ``(shared0, poses0)``, estimating what ``free`` marks
    (:meth:`ProcamOptions.free_mask`). ``weights``: ``(2,)`` or ``(3,)`` per-axis inverse noise of camera corners, projector corners and
    dense points; the dense points enter when ``obs`` has them and ``weights`` has three entries,
    ``dense_mask`` (default: all of them) selecting them, with a Huber loss at ``huber`` σ."""
    cam_mask = obs.cam_mask if cam_mask is None else cam_mask
    proj_mask = obs.proj_mask if proj_mask is None else proj_mask
    prior_mean = np.zeros(len(PARAMETER_NAMES))
    prior_std = np.full(len(PARAMETER_NAMES), np.inf)
    for name, (mean, std) in priors.items():
        if name not in PARAMETER_NAMES:
            raise ValueError(f"prior on {name!r}: expected one of {', '.join(PARAMETER_NAMES)}")
        k = PARAMETER_NAMES.index(name)
        prior_mean[k], prior_std[k] = float(mean), float(std)
    weights = np.asarray(weights, float)
    w = np.broadcast_to(np.concatenate([weights, np.ones(3 - len(weights))]), (obs.m_pad, 3))
    data = (jnp.asarray(obs.board), jnp.asarray(obs.cam), jnp.asarray(obs.proj), jnp.asarray(w))
    masks = [cam_mask, proj_mask]
    residual_fn, loss = _procam_residuals, None
    if obs.dense_cam is not None and len(weights) == 3:
        residual_fn, loss = _procam_dense_residuals, HuberLoss(huber)
        data = data + (jnp.asarray(obs.dense_cam), jnp.asarray(obs.dense_proj))
        masks.append(obs.dense_mask if dense_mask is None else dense_mask)
    problem = make_block_problem(
        residual_fn,
        data,
        shared0,
        poses0,
        point_mask=np.concatenate(masks, axis=1),
        block_mask=obs.block_mask if block_mask is None else block_mask,
        shared_free=free,
        prior_mean=prior_mean,
        prior_std=prior_std,
        loss=loss,
        constants=constants,
    )
    return solve_block_least_squares(problem, shared0, poses0, max_steps=max_steps)


def _split_residuals(result: LeastSquaresResult, obs: _Observations, weights):
    r = np.asarray(result.residuals[: obs.m])
    n = obs.n
    r_cam = r[:, :n] / weights[0]
    r_proj = r[:, n : 2 * n] / weights[1]
    r_cam = np.where(obs.cam_mask[: obs.m, :, None] > 0, r_cam, np.nan)
    r_proj = np.where(obs.proj_mask[: obs.m, :, None] > 0, r_proj, np.nan)
    return r_cam, r_proj


def _rms(r, axis=None):
    sq = np.nansum(r**2, axis=-1)
    cnt = np.sum(np.isfinite(r[..., 0]), axis=axis)
    return np.sqrt(np.nansum(sq, axis=axis) / np.maximum(cnt, 1))


def _geometry_warnings(poses: np.ndarray, options: ProcamOptions) -> list[str]:
    out = []
    m = len(poses)
    if m < options.min_views:
        out.append(
            f"only {m} board views: the intrinsics are weakly determined; add views (8–15 is typical) or "
            "fix the camera with --camera"
        )
    normals = np.asarray(so3_exp(jnp.asarray(poses[:, :3])))[:, :, 2]
    cosines = np.clip(normals @ normals.T, -1.0, 1.0)
    spread = float(np.degrees(np.arccos(cosines.min())))
    if spread < options.min_tilt_spread_deg:
        out.append(
            f"the board normals differ by at most {spread:.1f}° between views (need ≳ {options.min_tilt_spread_deg:.0f}°): "
            "focal lengths and principal points are nearly unobservable; tilt the board 20–45° in "
            "different directions, or lock/prior the intrinsics"
        )
    return out


def _initial(boards, cam_corners, proj_corners, proj_ok, camera_size, projector_size, camera):
    """Zhang's closed form (principal point free) for each device, planar-PnP poses, and
    ``T_projector_camera`` from the rotation average over views. Distortion starts at zero (or at the
    given camera's): the joint bundle adjustment estimates it; a separate per-device adjustment first
    would only cost compile time."""
    options = CameraModelOptions()
    K_c, poses_c = initial_estimate(cam_corners, boards, *camera_size, options)
    if camera is None:
        camera = Camera(K_c[0, 0], K_c[1, 1], K_c[0, 2], K_c[1, 2], *camera_size)
    else:  # the poses from Zhang's K are close enough to start from
        camera = _camera_start(camera, camera_size)
    usable = [i for i in range(len(boards)) if proj_ok[i].sum() >= 6]
    if len(usable) < 2:
        raise ValueError(
            f"only {len(usable)} views have at least 6 decoded projector corners: check that the patterns "
            "light the board and decode (decode coverage)"
        )
    K_p, poses_p = initial_estimate([proj_corners[i][proj_ok[i]] for i in usable],
                                    [boards[i][proj_ok[i]] for i in usable], *projector_size, options)  # fmt: skip
    R_c = np.asarray(so3_exp(jnp.asarray(poses_c[usable, :3])))
    R_p = np.asarray(so3_exp(jnp.asarray(poses_p[:, :3])))
    t_c, t_p = poses_c[usable, 3:], poses_p[:, 3:]
    R_pc = np.einsum("mij,mkj->mik", R_p, R_c)  # R_p R_cᵀ
    t_pc = t_p - np.einsum("mij,mj->mi", R_pc, t_c)
    R, t = _average_pose(R_pc, t_pc)
    projector = Projector(K_p[0, 0], K_p[1, 1], K_p[0, 2], K_p[1, 2], *projector_size)
    shared, constants = _rig_parameters(
        camera, projector, PoseParameters(np.asarray(so3_log(jnp.asarray(R))), t)
    )
    return shared, constants, PoseParameters.from_vector(poses_c)


def calibrate_procam(
    boards: list[Float[np.ndarray, "n 3"]],
    camera_corners: list[Float[np.ndarray, "n 2"]],
    projector_corners: list[Float[np.ndarray, "n 2"]],
    camera_size: tuple[int, int],
    projector_size: tuple[int, int],
    options: ProcamOptions = ProcamOptions(),
    *,
    camera: Camera | None = None,
    dense: list | None = None,
    max_steps: int = 100,
) -> ProcamCalibration:
    """Calibrate a camera, a projector and the pose between them from board views.

    **Arguments:**
    - ``boards``: per view, board corners ``(n, 3)`` in metres (``Z = 0``).
    - ``camera_corners``: per view, detected camera corners ``(n, 2)`` (all ``n`` found).
    - ``projector_corners``: per view, projector pixels ``(n, 2)`` of the same corners, NaN where
      decoding failed (:func:`diffprocam.fit.projector_corners`).
    - ``camera_size``, ``projector_size``: ``(width, height)``.
    - ``options``: :class:`ProcamOptions`; ``camera``: a calibrated camera, used as the camera's start
      (and kept fixed with ``options.fix_camera``).
    - ``dense``: optional, per view, dense board points ``(camera_uv (k, 2), projector_uv (k, 2))``
      (:func:`diffprocam.fit.dense_board_points`; any pair of arrays works), fitted with
      the corners (see the module docstring).

    **Returns:** a :class:`ProcamCalibration`. Warnings also go to :mod:`warnings` as
    :class:`WeakGeometryWarning`.
    """
    if camera is None and options.fix_camera:
        raise ValueError("fix_camera needs a calibrated camera (pass camera=, or --camera camera.json)")
    if camera is not None:
        check_procam_camera(camera, options.fix_camera)
    boards, cam_corners, proj_corners, proj_ok = _as_views(boards, camera_corners, projector_corners)
    shared0, constants, poses0 = _initial(
        boards, cam_corners, proj_corners, proj_ok, camera_size, projector_size, camera
    )
    obs = _Observations(boards, cam_corners, proj_corners, proj_ok)
    poses0 = pad_blocks(poses0, obs.m_pad)
    free = options.free_mask(shared0)
    weights = np.ones(2)
    result = _solve(obs, shared0, constants, poses0, free, weights, options.priors, max_steps=max_steps)
    r_cam, r_proj = _split_residuals(result, obs, weights)
    dof = _dof_fraction(obs, free)
    sigma = _corner_noise(r_cam, r_proj, dof)
    dense_used, rms_dense, dense_mask = None, float("nan"), None
    if dense is not None:
        if len(dense) != obs.m:
            raise ValueError(f"dense: expected one entry per view ({obs.m}), got {len(dense)}")
        obs = _Observations(boards, cam_corners, proj_corners, proj_ok, dense)
        dense_mask, sigma["dense"] = _dense_gate(
            obs, eqx.combine(result.shared, constants), result.blocks, options
        )
    selecting = options.selected_devices()
    models = {d: (START_MODEL if m == "auto" else m) for d, m in options.forced_models().items()}
    if selecting:
        models |= {device: FULL_MODEL for device in selecting}
        free = options.free_mask(shared0, models)
    if options.reweight or dense is not None or selecting:
        keys = ("camera", "projector", "dense") if dense is not None else ("camera", "projector")
        for weighted_pass in range(1, MAX_WEIGHTED_PASSES + 1):
            weights = _noise_weights(sigma, keys) if options.reweight else np.ones(len(keys))
            result = _solve(obs, result.shared, constants, result.blocks, free, weights, options.priors,
                            dense_mask=dense_mask, huber=options.dense_huber, max_steps=max_steps)  # fmt: skip
            if not options.reweight or weighted_pass == MAX_WEIGHTED_PASSES:
                break
            again = _corner_noise(*_split_residuals(result, obs, weights), dof)
            if _noise_settled(np.array([sigma[k] for k in again]), np.array(list(again.values()))):
                break
            sigma |= again
    selection = None
    if selecting:
        n_residuals = int(2 * (obs.cam_mask.sum() + obs.proj_mask.sum()))
        if dense_mask is not None:
            n_residuals += int(2 * dense_mask.sum())
        theta = np.asarray(jax.flatten_util.ravel_pytree(result.shared)[0])
        selection = select_distortion(theta, np.asarray(result.shared_cov), PARAMETER_NAMES, selecting,
                                      n_residuals, options.criterion)  # fmt: skip
        chosen = models | selection.chosen
        delta = 0.0
        if chosen != models:
            full_cost, full_sigma2 = float(result.cost), float(result.sigma2)
            free = options.free_mask(shared0, chosen)
            start = _restrict_distortion(result.shared, selection.chosen)
            result = _solve(obs, start, constants, result.blocks, free, weights, options.priors,
                            dense_mask=dense_mask, huber=options.dense_huber, max_steps=max_steps)  # fmt: skip
            delta = 2.0 * (float(result.cost) - full_cost) / full_sigma2
        selection = dataclasses.replace(selection, delta_chi2_refit=delta)
        models = chosen
    r_cam, r_proj = _split_residuals(result, obs, weights)
    if dense is not None:
        rig = eqx.combine(result.shared, constants)
        errors = np.asarray(_all_dense_errors(rig, result.blocks, obs.dense_cam, obs.dense_proj))
        used = dense_mask[: obs.m] > 0
        dense_used = used.sum(axis=1).astype(int)
        rms_dense = (
            float(np.sqrt(np.mean(np.sum(errors[: obs.m][used] ** 2, axis=-1)))) if used.any() else np.nan
        )
    calibration = _package(result, constants, obs, r_cam, r_proj, sigma, options)
    calibration = dataclasses.replace(calibration, distortion_models=models, model_selection=selection)
    if dense is None:
        return calibration
    return dataclasses.replace(calibration, dense_used=dense_used, rms_dense_px=rms_dense)


NOISE_TOLERANCE = 0.05
"""Relative change of a device's noise estimate below which the weighted passes stop."""
MAX_WEIGHTED_PASSES = 3
"""At most this many noise-weighted passes follow the unit-weight one."""


def _corner_noise(r_cam, r_proj, dof: float) -> dict:
    """Each device's noise estimate from its corner residuals: their 2-D RMS over ``dof``."""
    return {"camera": float(_rms(r_cam)) / dof, "projector": float(_rms(r_proj)) / dof}


def _noise_weights(sigma: dict, keys) -> np.ndarray:
    """Residual weights ``1/σ`` per axis (``σ`` the 2-D RMS over ``√2``) of the residual groups ``keys``."""
    return 1.0 / np.maximum(np.array([sigma[k] for k in keys]) / np.sqrt(2.0), 1e-6)


def _noise_settled(used, estimated):
    """Whether (numpy or JAX arrays) noise estimates ``estimated`` from a pass weighted with ``used`` agree with them (to
    :data:`NOISE_TOLERANCE`, or to 1e-4 px for noise-free data)."""
    return (abs(estimated - used) <= NOISE_TOLERANCE * used + 1e-4).all()


def _dof_fraction(obs: _Observations, free: _RigParameters) -> float:
    """``sqrt(1 − P/N)``: the RMS residual of a fit of ``P`` parameters to ``N`` scalar residuals is that
    fraction of the noise (to first order, the residuals live in ``N − P`` dimensions), shared out
    between the devices in proportion to their residual counts."""
    n = 2.0 * (obs.cam_mask.sum() + obs.proj_mask.sum())
    p = sum(float(np.sum(leaf)) for leaf in jax.tree_util.tree_leaves(free)) + 6.0 * obs.m
    return float(np.sqrt(max(1.0 - p / n, 0.1)))


def _restrict_distortion(shared: _RigParameters, models: dict) -> _RigParameters:
    """``shared`` with the distortion terms that ``models`` (``{device: model}``, the devices whose model
    was chosen) do not estimate set to zero; a device not in ``models``, fixed or forced, keeps its own."""
    keep = {d: jnp.asarray(DISTORTION_MODELS[models[d]], float) if d in models else 1.0
            for d in ("camera", "projector")}  # fmt: skip
    return eqx.tree_at(lambda r: (r.camera.dist, r.projector.dist), shared,
                       (shared.camera.dist * keep["camera"], shared.projector.dist * keep["projector"]))  # fmt: skip


def _dense_gate(obs: _Observations, rig: _RigParameters, poses: PoseParameters, options: ProcamOptions):
    """Dense points that agree with the corners-only fit: ``(mask (m_pad, k), σ)``, σ the RMS error
    of the kept points. Decoding errors are hundreds of pixels off, the fit's own error a tenth of a
    pixel, so one gate at ``max(dense_gate_px, 4 σ)`` (σ from the points inside the fixed gate first)
    separates them."""
    errors = np.asarray(_all_dense_errors(rig, poses, obs.dense_cam, obs.dense_proj))
    norm = np.linalg.norm(errors, axis=-1)
    norm = np.where(np.isfinite(norm), norm, np.inf)
    live = obs.dense_mask > 0
    inside = live & (norm <= options.dense_gate_px)
    sigma = float(np.sqrt(np.mean(norm[inside] ** 2))) if inside.any() else options.dense_gate_px
    keep = live & (norm <= max(options.dense_gate_px, 4.0 * sigma))
    sigma = float(np.sqrt(np.mean(norm[keep] ** 2))) if keep.any() else sigma
    return keep.astype(float), sigma


def _package(result, constants, obs, r_cam, r_proj, sigma, options) -> ProcamCalibration:
    theta = np.asarray(jax.flatten_util.ravel_pytree(result.shared)[0])
    cov = np.asarray(result.shared_cov)
    std = {
        name: float(s)
        for name, s in zip(PARAMETER_NAMES, np.sqrt(np.maximum(np.diag(cov), 0.0)), strict=True)
    }
    rig = eqx.combine(result.shared, constants)
    poses = jax.device_get(result.blocks).vector()[: obs.m]
    view_rms = np.stack([_rms(r_cam, axis=1), _rms(r_proj, axis=1)], axis=1)
    notes = _geometry_warnings(poses, options)
    for device in ("camera", "projector"):
        rel = max(std[f"{device}.fx"] / float(getattr(rig, device).fx), 0.0)
        if rel > 0.01:
            notes.append(
                f"the {device} focal length is uncertain by {100 * rel:.1f}% (1σ): the views do not constrain it; "
                "add tilted views or fix/prior it"
            )
    median = np.median(view_rms, axis=0)
    for i, (rc, rp) in enumerate(view_rms):
        if rc > 3 * median[0] or rp > 3 * median[1]:
            notes.append(f"view {i} fits badly (camera {rc:.2f} px, projector {rp:.2f} px RMS, > 3× the median): "
                         "check its detection and decoding")  # fmt: skip
    if not bool(result.converged):
        notes.append(f"the bundle adjustment did not converge ({result.reason}); the result may be off")
    for note in notes:
        warnings.warn(note, WeakGeometryWarning, stacklevel=3)
    return ProcamCalibration(
        camera=_camera_model(rig), projector=rig.projector, T_projector_camera=rig.T.transform(),
        T_camera_board=poses,
        params=theta, cov=cov, std=std,
        rms_px={"camera": float(_rms(r_cam)), "projector": float(_rms(r_proj))}, view_rms=view_rms,
        residuals_camera=r_cam, residuals_projector=r_proj, sigma_px=sigma, warnings=notes,
        converged=bool(result.converged), iterations=int(result.iterations),
    )  # fmt: skip


def cross_validate(
    boards,
    camera_corners,
    projector_corners,
    calibration: ProcamCalibration,
    options: ProcamOptions = ProcamOptions(),
    *,
    dense: list | None = None,
    max_steps: int = 100,
) -> np.ndarray:
    """Leave-one-view-out prediction error of the projector corners, ``(m,)`` RMS pixels.

    For each view ``i``: fit every parameter on the other views (from the full fit, with the same noise
    weights, and the other views' dense points when ``dense`` is given as to :func:`calibrate_procam`),
    then place view ``i``'s board from its *camera* corners alone (the calibrated camera fixed) and
    predict its projector corners. Unlike the reprojection RMS, which the fit minimised, this error
    measures how well the calibration maps camera observations to projector pixels on data it has not
    seen: the number to trust.
    """
    boards, cam_corners, proj_corners, proj_ok = _as_views(boards, camera_corners, projector_corners)
    obs = _Observations(boards, cam_corners, proj_corners, proj_ok, dense)
    if obs.m < 3:
        raise ValueError(f"cross-validation needs at least 3 views, got {obs.m}")
    weights, poses, shared, constants, dense_mask, free = _refit_setup(obs, calibration, options, dense)
    fixed = jax.tree_util.tree_map(lambda _: False, free)
    errors = np.full(obs.m, np.nan)
    for i in range(obs.m):
        if not proj_ok[i].any():
            continue
        keep = obs.block_mask.copy()
        keep[i] = 0.0
        fit = _solve(obs, shared, constants, poses, free, weights, options.priors, block_mask=keep,
                     dense_mask=dense_mask, huber=options.dense_huber, max_steps=max_steps)  # fmt: skip
        only = np.zeros(obs.m_pad)
        only[i] = 1.0
        held = _solve(obs, fit.shared, constants, poses, fixed, weights[:2], {}, block_mask=only,
                      proj_mask=np.zeros_like(obs.proj_mask), max_steps=max_steps)  # fmt: skip
        pose = PoseParameters(held.blocks.rvec[i], held.blocks.t[i])
        pred = np.asarray(_projector_pixels(eqx.combine(fit.shared, constants), pose, obs.board[i]))
        e = (pred - obs.proj[i])[obs.proj_mask[i] > 0]
        errors[i] = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    return errors


def _refit_setup(obs: _Observations, calibration: ProcamCalibration, options: ProcamOptions, dense):
    """What a refit of ``calibration`` on a subset of its views starts from: the noise weights of the
    final pass, the board poses (padded), the shared parameters and constants, the dense points' gate
    and the free mask of the calibration's lens models."""
    keys = ("camera", "projector", "dense") if dense is not None else ("camera", "projector")
    weights = _noise_weights(calibration.sigma_px, keys) if options.reweight else np.ones(len(keys))
    poses = pad_blocks(PoseParameters.from_vector(calibration.T_camera_board), obs.m_pad)
    shared, constants = _calibrated_rig(calibration)
    rig = eqx.combine(shared, constants)
    dense_mask = _dense_gate(obs, rig, poses, options)[0] if dense is not None else None
    free = options.free_mask(shared, calibration.distortion_models or None)
    return weights, poses, shared, constants, dense_mask, free


@jax.jit
def _projector_pixels(rig: _RigParameters, pose: PoseParameters, board):
    """Where the projector sees board points ``(n, 3)`` of a board at ``pose`` in the camera frame."""
    return rig.projector.project(rig.T.transform().apply(pose.transform().apply(board)))


def _map_point(rig: _RigParameters, uv_c, depth):
    """Camera pixel + z-depth → projector pixel."""
    return rig.projector.project(rig.T.transform().apply(_camera_model(rig).unproject(uv_c, depth)))


@jax.jit
def _mapping_std(shared: _RigParameters, constants: _RigParameters, cov, uv_c, depth):
    flat, unravel = jax.flatten_util.ravel_pytree(shared)

    def mapping(theta, uv, d):
        return _map_point(eqx.combine(unravel(theta), constants), uv, d)

    J = jax.vmap(jax.jacfwd(mapping), in_axes=(None, 0, 0))(flat, uv_c, depth)  # (n, 2, 24)
    var = jnp.einsum("nip,pq,niq->n", J, cov, J)
    return jnp.sqrt(jnp.maximum(var, 0.0))


def projector_uncertainty_map(
    calibration: ProcamCalibration, depth_m: float | None = None, step_px: int = 16
) -> Float[np.ndarray, "h w"]:
    """1σ error (projector pixels, ``sqrt`` of the trace of the 2×2 covariance) of the mapping camera
    pixel + depth → projector pixel, on a grid of projector pixels every ``step_px``.

    Each grid pixel's ray is cut at projector z-depth ``depth_m`` (default: the median board distance
    in the projector frame); that point's camera pixel and depth are held fixed and the mapping's
    Jacobian with respect to all shared parameters is pushed through their covariance. NaN where the
    point falls outside the camera image. Small in the middle of the calibrated volume, growing towards
    the corners the boards never covered: where to expect the warp to drift.
    """
    if depth_m is None:
        T = calibration.T_projector_camera
        board_centres = calibration.T_camera_board[:, 3:] @ np.asarray(T.R).T + np.asarray(T.t)
        depth_m = float(np.median(board_centres[:, 2]))
    (h, w), uv_c, z_c, inside = projector_grid(calibration, depth_m, step_px)
    shared, constants = _calibrated_rig(calibration)
    sigma = np.asarray(_mapping_std(shared, constants, jnp.asarray(calibration.cov), jnp.asarray(uv_c),
                                    jnp.asarray(z_c)))  # fmt: skip
    return np.where(inside, sigma, np.nan).reshape(h, w)


def projector_grid(calibration: ProcamCalibration, depth_m: float, step_px: int):
    """The camera pixels and depths of the points that a grid of projector pixels (every ``step_px``)
    lights at projector z-depth ``depth_m``, by ``calibration``: ``((h, w), uv_c (h·w, 2), z_c (h·w,),
    inside (h·w,))``, ``inside`` where the point falls inside the camera image."""
    proj, cam, T = calibration.projector, calibration.camera, calibration.T_projector_camera
    us = np.arange(step_px / 2, proj.width, step_px)
    vs = np.arange(step_px / 2, proj.height, step_px)
    grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
    q = np.asarray(proj.unproject(jnp.asarray(grid), jnp.full(len(grid), depth_m)))
    p = (q - np.asarray(T.t)) @ np.asarray(T.R)
    uv_c = np.asarray(cam.project(jnp.asarray(p)))
    inside = (
        (uv_c[:, 0] >= 0) & (uv_c[:, 0] <= cam.width - 1) & (uv_c[:, 1] >= 0) & (uv_c[:, 1] <= cam.height - 1)
    )
    return (len(vs), len(us)), uv_c, p[:, 2], inside
