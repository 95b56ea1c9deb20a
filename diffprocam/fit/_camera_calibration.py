"""Camera calibration from views of a planar target: Zhang initialisation, then bundle adjustment.

Given, per view, the detected corners ``(n, 2)`` in pixels and their board coordinates ``(n, 3)`` in metres
(``Z = 0``), :func:`calibrate_camera`

1. fits each view's board-to-image homography (normalised DLT),
2. gets the intrinsics in closed form from the homographies (Zhang) and each board pose ``T_camera_board``
   from its homography (planar PnP),
3. refines intrinsics, distortion and all poses jointly with block Levenberg–Marquardt
   (:mod:`diffprocam.fit._lm`: the poses are the blocks, eliminated by a Schur complement),

minimising the reprojection error, the same objective as ``cv2.calibrateCamera``. Uncertainty is
``σ² (JᵀJ)⁻¹`` with ``σ²`` the residual variance, as in ``cv2.calibrateCameraExtended``.

The shared parameters are the :class:`~diffprocam.models.Camera` itself, always with 8 distortion
coefficients (``fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6``: :data:`INTRINSIC_NAMES`; the skew is a
constant), the blocks the board poses as :class:`~diffprocam.fit.PoseParameters`. Model
options only mask entries (fixed at zero, or at their initial value), so every option and every view
count within a size bucket (:mod:`diffprocam.fit._view_padding`) runs the same compiled solver.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from ..models import Camera, RigidTransform, so3_log
from ._linear import apply_homogeneous, hartley_normalization, homography_design
from ._lm import LeastSquaresResult, make_block_problem, solve_block_least_squares
from ._parameters import PoseParameters, parameter_names, split_skew
from ._robust import AbstractLoss
from ._view_padding import pad_blocks, pad_views
from ._zhang import intrinsics_from_homographies, pose_from_homography


@functools.cache
def _camera_structure(width: int, height: int):
    """The tree structures of the fit's camera parameters and constants (:func:`split_skew`) at this
    image size, found once per size: a Camera's constructor validates its values on the host, which
    takes longer than the rest of a small calibration's set-up."""
    parameters, constants = split_skew(Camera(1.0, 1.0, 0.0, 0.0, width, height, dist=np.zeros(8)))
    return jax.tree_util.tree_structure(parameters), jax.tree_util.tree_structure(constants)


def _fitted_camera(fx, fy, cx, cy, width: int, height: int) -> tuple[Camera, Camera]:
    """The fit's camera parameters (leaves in field order), distortion zero, and its constant skew 0."""
    parameters, constants = _camera_structure(width, height)
    return (
        jax.tree_util.tree_unflatten(parameters, [fx, fy, cx, cy, np.zeros(8)]),
        jax.tree_util.tree_unflatten(constants, [np.zeros(())]),
    )


INTRINSIC_NAMES = parameter_names(_fitted_camera(1.0, 1.0, 0.0, 0.0, 1, 1)[0])


@dataclasses.dataclass(frozen=True)
class CameraModelOptions:
    """Which camera parameters the calibration estimates (OpenCV's ``CALIB_*`` flags, as fields).

    **Fields:**
    - ``fix_k3``: keep ``k3 = 0`` (``CALIB_FIX_K3``); useful for lenses with little distortion.
    - ``rational``: estimate ``k4, k5, k6`` too, 8 coefficients (``CALIB_RATIONAL_MODEL``).
    - ``zero_tangent``: keep ``p1 = p2 = 0`` (``CALIB_ZERO_TANGENT_DIST``).
    - ``fix_aspect``: keep ``fx / fy = aspect_ratio`` (``CALIB_FIX_ASPECT_RATIO``).
    - ``aspect_ratio``: the ratio ``fx / fy`` used with ``fix_aspect`` (1 for square pixels).
    - ``fix_principal_point``: keep ``(cx, cy)`` at the image centre (``CALIB_FIX_PRINCIPAL_POINT``).
    """

    fix_k3: bool = False
    rational: bool = False
    zero_tangent: bool = False
    fix_aspect: bool = False
    aspect_ratio: float = 1.0
    fix_principal_point: bool = False

    def free_mask(self, camera: Camera) -> Camera:
        """Which of the fit's ``camera`` parameters (8 coefficients, the skew split off) are estimated:
        a pytree shaped as ``camera``, a boolean per intrinsic and per ``dist`` element."""
        dist = np.ones(8, bool)
        dist[2:4] = not self.zero_tangent
        dist[4] = not self.fix_k3
        dist[5:] = self.rational
        centre = not self.fix_principal_point
        leaves = [True, not self.fix_aspect, centre, centre, dist]  # in field order, as _fitted_camera's
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(camera), leaves)

    @property
    def n_dist(self) -> int:
        return 8 if self.rational else 5


_rvecs = jax.jit(so3_log)
_transforms = jax.jit(PoseParameters.transform)


def _corner_residuals(camera: Camera, pose: PoseParameters, data):
    """Pixel error of one view's corners: ``camera.project(T_camera_board · X)`` minus the detection.
    With a fixed aspect ratio (``inv_aspect > 0``) the camera's ``fy`` is ``fx · inv_aspect``."""
    board, image, inv_aspect = data
    camera = eqx.tree_at(lambda c: c.fy, camera, jnp.where(inv_aspect > 0, camera.fx * inv_aspect, camera.fy))
    return camera.project(pose.transform().apply(board)) - image


@dataclasses.dataclass(frozen=True)
class CameraCalibration:
    """The result of :func:`calibrate_camera`.

    **Fields:**
    - ``camera``: the calibrated :class:`~diffprocam.models.Camera`.
    - ``T_camera_board``: one pose per view (batched :class:`~diffprocam.models.RigidTransform`).
    - ``rms``: reprojection RMS over all corners, pixels (``sqrt(Σ‖e‖²/N)``, OpenCV's definition).
    - ``view_rms``: ``(m,)`` the same per view.
    - ``std``: standard deviations ``{"fx", "fy", "cx", "cy", "dist": [...]}`` (0 for fixed parameters).
    - ``pose_std``: ``(m, 6)`` standard deviations of ``(rvec, tvec)`` per view.
    - ``outlier_views``: indices of views whose RMS exceeds ``3×`` the median view RMS.
    - ``residuals``: ``(m, n, 2)`` reprojection errors, pixels (``n`` = most corners in a view; padding 0).
    - ``solver``: the :class:`~diffprocam.fit.LeastSquaresResult` (convergence, covariance, iterations).
    - ``options``: the :class:`CameraModelOptions` used.
    """

    camera: Camera
    T_camera_board: RigidTransform
    rms: float
    view_rms: np.ndarray
    std: dict
    pose_std: np.ndarray
    outlier_views: list
    residuals: np.ndarray
    solver: LeastSquaresResult
    options: CameraModelOptions


def _check_views(image_points, object_points):
    if len(image_points) != len(object_points):
        raise ValueError(
            f"got {len(image_points)} image point sets but {len(object_points)} object point sets"
        )
    if len(image_points) < 2:
        raise ValueError(f"need at least 2 views of the board to calibrate, got {len(image_points)}")
    images, boards = [], []
    for i, (uv, xyz) in enumerate(zip(image_points, object_points, strict=True)):
        uv = np.asarray(uv, np.float64).reshape(-1, 2)  # accepts OpenCV's (n, 1, 2)
        xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
        if len(uv) != len(xyz):
            raise ValueError(f"view {i}: {len(uv)} image points but {len(xyz)} board points")
        if len(uv) < 4:
            raise ValueError(f"view {i}: need at least 4 corners, got {len(uv)}")
        if not (np.all(np.isfinite(uv)) and np.all(np.isfinite(xyz))):
            raise ValueError(f"view {i}: corner coordinates must be finite")
        if np.any(np.abs(xyz[:, 2]) > 1e-9 * max(1.0, np.abs(xyz).max())):
            raise ValueError(f"view {i}: board points must lie in the plane Z = 0 (a planar target)")
        if np.linalg.matrix_rank(xyz[:, :2] - xyz[:, :2].mean(0), tol=1e-9 * np.abs(xyz).max()) < 2:
            raise ValueError(f"view {i}: board points are collinear; a plane needs points off one line")
        images.append(uv)
        boards.append(xyz)
    return images, boards


_batched_homography_design = jax.jit(jax.vmap(homography_design))


def board_homographies(images, boards) -> np.ndarray:
    """Board-to-image homographies ``(m, 3, 3)`` by the normalised DLT, views of equal size batched.

    Same algorithm as :func:`diffprocam.fit.homography_dlt` (Hartley normalisation, the null
    vector of the DLT design matrix), run as one batched call per corner count instead of one call
    per view; for many small matrices NumPy's batched SVD (LAPACK) is much faster than XLA's on CPU.
    """
    Hs = np.zeros((len(images), 3, 3))
    for n in sorted({len(uv) for uv in images}):
        idx = [i for i, uv in enumerate(images) if len(uv) == n]
        T_src = np.stack([hartley_normalization(boards[i][:, :2]) for i in idx])
        T_dst = np.stack([hartley_normalization(images[i]) for i in idx])
        src = np.stack([apply_homogeneous(T, boards[i][:, :2]) for T, i in zip(T_src, idx, strict=True)])
        dst = np.stack([apply_homogeneous(T, images[i]) for T, i in zip(T_dst, idx, strict=True)])
        design = np.asarray(_batched_homography_design(src, dst))
        Hn = np.linalg.svd(design, full_matrices=False)[2][:, -1].reshape(-1, 3, 3)
        H = np.linalg.solve(T_dst, Hn @ T_src)
        Hs[idx] = H / H[:, 2:3, 2:3]
    return Hs


def initial_estimate(images, boards, width, height, options: CameraModelOptions):
    """Zhang intrinsics and planar-PnP poses: ``(K (3, 3), poses (m, 6) as (rvec, tvec))``."""
    Hs = board_homographies(images, boards)
    centre = ((width - 1) / 2, (height - 1) / 2) if options.fix_principal_point else None
    K = intrinsics_from_homographies(Hs, width, height, principal_point=centre)
    if options.fix_aspect:
        f = np.sqrt(K[0, 0] * K[1, 1] * options.aspect_ratio)
        K[0, 0], K[1, 1] = f, f / options.aspect_ratio
    Rs, ts = pose_from_homography(K, Hs)
    return K, np.concatenate([np.asarray(_rvecs(Rs)), ts], axis=1)


def calibrate_camera(
    image_points: list[Float[np.ndarray, "n 2"]],
    object_points: list[Float[np.ndarray, "n 3"]],
    image_size: tuple[int, int],
    options: CameraModelOptions = CameraModelOptions(),
    *,
    loss: AbstractLoss | None = None,
    max_steps: int = 100,
) -> CameraCalibration:
    """Calibrate a camera from corner detections of a planar board in several views.

    **Arguments:**
    - ``image_points``: per view, detected corners ``(n, 2)`` or OpenCV's ``(n, 1, 2)``, pixels.
    - ``object_points``: per view, the matching board points ``(n, 3)`` in metres with ``Z = 0``.
    - ``image_size``: ``(width, height)`` in pixels.
    - ``options``: the distortion model and fixed parameters (:class:`CameraModelOptions`).
    - ``loss``: optional robust loss on each corner's error (pixels); plain least squares by default,
      which is what OpenCV minimises.
    - ``max_steps``: Levenberg–Marquardt step limit.

    **Returns:** a :class:`CameraCalibration`.

    **Raises:** ``ValueError`` for fewer than 2 views, fewer than 4 corners in a view, non-planar or
    collinear board points, non-finite input; :class:`~diffprocam.fit.DegenerateViewsError` when the views
    do not determine the focal length.
    """
    images, boards = _check_views(image_points, object_points)
    width, height = int(image_size[0]), int(image_size[1])
    K, poses = initial_estimate(images, boards, width, height, options)

    views = pad_views(list(zip(boards, images, strict=True)))
    m_pad = len(views.block_mask)
    inv_aspect = np.full(m_pad, 1.0 / options.aspect_ratio if options.fix_aspect else 0.0)
    camera, constants = _fitted_camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height)
    poses = pad_blocks(PoseParameters.from_vector(poses), m_pad)
    problem = make_block_problem(
        _corner_residuals,
        (*views.arrays, inv_aspect),
        camera,
        poses,
        point_mask=views.point_mask,
        block_mask=views.block_mask,
        shared_free=options.free_mask(camera),
        loss=loss,
        constants=constants,
    )
    result = solve_block_least_squares(problem, camera, poses, max_steps=max_steps)
    return _package(result, views.m, width, height, options)


def _package(result: LeastSquaresResult, m: int, width: int, height: int, options: CameraModelOptions):
    host = jax.device_get(
        (
            result.shared,
            result.shared_std,
            result.blocks,
            result.block_rms,
            result.block_std,
            result.residuals,
            result.rms,
        )
    )
    fit, std, poses, block_rms, pose_std, residuals, rms = host
    fy, fy_std = fit.fy, std.fy
    if options.fix_aspect:
        fy, fy_std = fit.fx / options.aspect_ratio, std.fx / options.aspect_ratio
    nd = options.n_dist
    camera = Camera(fit.fx, fy, fit.cx, fit.cy, width, height, dist=fit.dist[:nd])
    view_rms = block_rms[:m]
    outliers = [int(i) for i in np.flatnonzero(view_rms > 3.0 * np.median(view_rms))]
    return CameraCalibration(
        camera=camera,
        T_camera_board=_transforms(jax.tree_util.tree_map(lambda x: x[:m], poses)),
        rms=float(rms),
        view_rms=view_rms,
        std={
            "fx": float(std.fx),
            "fy": float(fy_std),
            "cx": float(std.cx),
            "cy": float(std.cy),
            "dist": [float(s) for s in std.dist[:nd]],
        },
        pose_std=pose_std.vector()[:m],
        outlier_views=outliers,
        residuals=residuals[:m],
        solver=result,
        options=options,
    )
