"""The calibrations fit the models themselves: parameter names from the pytree paths, residuals built on
``Camera.project`` against OpenCV, and the one view-padding helper."""

import cv2
import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import INTRINSIC_NAMES, PARAMETER_NAMES
from diffprocam.fit._camera_calibration import _corner_residuals, _fitted_camera
from diffprocam.fit._parameters import PoseParameters, parameter_names, split_skew
from diffprocam.fit._procam import _procam_residuals, _rig_parameters
from diffprocam.fit._view_padding import VIEW_BUCKETS, pad_blocks, pad_views, view_bucket
from diffprocam.models import Camera, Projector

# The calibration file format (diffprocam.calibration/1 "parameter_names", and the order of its
# covariance) as written before the fits took models: these names must not change.
HISTORICAL_PROCAM_NAMES = (
    "camera.fx", "camera.fy", "camera.cx", "camera.cy", "camera.k1", "camera.k2", "camera.p1", "camera.p2",
    "camera.k3", "projector.fx", "projector.fy", "projector.cx", "projector.cy", "projector.k1",
    "projector.k2", "projector.p1", "projector.p2", "projector.k3", "T.rx", "T.ry", "T.rz", "T.tx", "T.ty",
    "T.tz",
)  # fmt: skip
HISTORICAL_INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")

K_CAM = np.array([[520.0, 0.0, 322.0], [0.0, 518.0, 243.0], [0.0, 0.0, 1.0]])
DIST_CAM = np.array([-0.28, 0.11, 0.0012, -0.0007, -0.03])
K_PROJ = np.array([[1400.0, 0.0, 640.0], [0.0, 1390.0, 790.0], [0.0, 0.0, 1.0]])
DIST_PROJ = np.array([0.05, -0.02, 0.001, 0.0005, 0.0])


def _board():
    k = np.arange(54)
    return np.stack([(k % 9) * 0.025, (k // 9) * 0.025, np.zeros(54)], axis=1)


def test_procam_parameter_names_from_the_pytree_paths_are_the_file_format():
    rig, _ = _rig_parameters(Camera.from_opencv(K_CAM, DIST_CAM, 640, 480),
                             Projector.from_opencv(K_PROJ, DIST_PROJ, 1280, 800),
                             PoseParameters(np.zeros(3), np.zeros(3)))  # fmt: skip
    assert parameter_names(rig) == HISTORICAL_PROCAM_NAMES
    assert PARAMETER_NAMES == HISTORICAL_PROCAM_NAMES
    assert jax.flatten_util.ravel_pytree(rig)[0].shape == (24,)  # the file's covariance is 24 × 24


def test_camera_parameter_names_from_the_pytree_paths():
    camera, constants = _fitted_camera(500.0, 500.0, 320.0, 240.0, 640, 480)
    assert parameter_names(camera) == INTRINSIC_NAMES == HISTORICAL_INTRINSIC_NAMES
    assert camera.skew is None and float(constants.skew) == 0.0


def test_split_skew_splits_every_camera_and_combine_restores_it():
    models = (Camera.from_opencv(K_CAM, DIST_CAM, 640, 480), PoseParameters(np.ones(3), np.zeros(3)))
    parameters, constants = split_skew(models)
    assert parameters[0].skew is None and constants[0].fx is None and constants[1].rvec is None
    restored = eqx.combine(parameters, constants)
    assert jax.tree_util.tree_structure(restored) == jax.tree_util.tree_structure(models)


@pytest.mark.parametrize("seed", [0, 1])
def test_corner_residuals_on_camera_project_equal_opencv(seed):
    """The camera calibration's residual, built on ``Camera.project`` and ``RigidTransform.apply``, is the
    board projected by ``cv2.projectPoints`` minus the corners (8 coefficients, the rational model too)."""
    rng = np.random.default_rng(seed)
    rvec, tvec = rng.uniform(-0.5, 0.5, 3), np.array([-0.1, -0.07, 0.5]) + rng.uniform(-0.02, 0.02, 3)
    dist = np.r_[DIST_CAM, 0.01, -0.002, 0.003] if seed else np.r_[DIST_CAM, 0.0, 0.0, 0.0]
    board = _board()
    opencv = cv2.projectPoints(board, rvec, tvec, K_CAM, dist)[0].reshape(-1, 2)
    camera, constants = _fitted_camera(K_CAM[0, 0], K_CAM[1, 1], K_CAM[0, 2], K_CAM[1, 2], 640, 480)
    camera = eqx.tree_at(lambda c: c.dist, camera, dist)
    detected = opencv + rng.normal(0.0, 0.3, opencv.shape)
    residuals = jax.jit(_corner_residuals)(eqx.combine(camera, constants), PoseParameters(rvec, tvec),
                                           (board, detected, np.float64(0.0)))  # fmt: skip
    np.testing.assert_allclose(residuals, opencv - detected, atol=1e-9)


def test_procam_residuals_on_the_models_equal_opencv():
    """Camera rows: the board through the camera; projector rows: through ``T_projector_camera`` and the
    projector, i.e. ``cv2.projectPoints`` with the composed pose; each scaled by its weight."""
    rvec, tvec = np.array([0.2, -0.3, 0.1]), np.array([-0.1, -0.05, 0.6])
    r_pc, t_pc = np.array([0.02, 0.15, -0.01]), np.array([0.12, -0.02, 0.01])
    board = _board()
    R_cb, R_pc = cv2.Rodrigues(rvec)[0], cv2.Rodrigues(r_pc)[0]
    r_pb = cv2.Rodrigues(R_pc @ R_cb)[0].ravel()
    t_pb = R_pc @ tvec + t_pc
    cam_uv = cv2.projectPoints(board, rvec, tvec, K_CAM, DIST_CAM)[0].reshape(-1, 2)
    proj_uv = cv2.projectPoints(board, r_pb, t_pb, K_PROJ, DIST_PROJ)[0].reshape(-1, 2)
    camera = Camera.from_opencv(K_CAM, DIST_CAM, 640, 480)
    projector = Projector.from_opencv(K_PROJ, DIST_PROJ, 1280, 800)
    rig, constants = _rig_parameters(camera, projector, PoseParameters(r_pc, t_pc))
    weight = np.array([2.0, 0.5, 1.0])
    zeros = np.zeros_like(cam_uv)
    residuals = jax.jit(_procam_residuals)(eqx.combine(rig, constants), PoseParameters(rvec, tvec),
                                           (board, zeros, zeros, weight))  # fmt: skip
    np.testing.assert_allclose(residuals[:54], 2.0 * cam_uv, atol=1e-8)
    np.testing.assert_allclose(residuals[54:], 0.5 * proj_uv, atol=1e-8)


def test_pose_parameters_are_opencv_rvec_and_tvec():
    pose = PoseParameters.from_vector(np.array([0.3, -0.2, 0.1, 0.5, 0.6, 0.7]))
    T = pose.transform()
    np.testing.assert_allclose(T.R, cv2.Rodrigues(np.array([0.3, -0.2, 0.1]))[0], atol=1e-12)
    np.testing.assert_allclose(pose.vector(), [0.3, -0.2, 0.1, 0.5, 0.6, 0.7])


def test_pad_views_fills_with_real_observations_and_masks_them():
    views = [(np.arange(3.0)[:, None] + 10 * i, np.ones((3, 2)) * i) for i in range(2)]
    views.append((np.array([[7.0], [8.0]]), np.zeros((2, 2))))
    padded = pad_views(views)
    assert view_bucket(3) == 4 == len(padded.block_mask) and padded.m == 3
    first, second = padded.arrays
    assert first.shape == (4, 3, 1) and second.shape == (4, 3, 2)
    np.testing.assert_array_equal(first[2, :, 0], [7.0, 8.0, 7.0])  # cyclic fill of the short view
    np.testing.assert_array_equal(first[3], first[0])  # a padding view copies view 0
    np.testing.assert_array_equal(padded.point_mask, [[1, 1, 1], [1, 1, 1], [1, 1, 0], [0, 0, 0]])
    np.testing.assert_array_equal(padded.block_mask, [1, 1, 1, 0])
    assert pad_views(views, n=5).point_mask.shape == (4, 5)
    assert view_bucket(VIEW_BUCKETS[-1] + 1) == VIEW_BUCKETS[-1] + 1


def test_pad_blocks_pads_every_leaf_with_view_zero():
    poses = PoseParameters(np.arange(6.0).reshape(2, 3), -np.arange(6.0).reshape(2, 3))
    padded = pad_blocks(poses, 4)
    np.testing.assert_array_equal(padded.rvec, [[0, 1, 2], [3, 4, 5], [0, 1, 2], [0, 1, 2]])
    np.testing.assert_array_equal(padded.t[2:], -np.array([[0, 1, 2], [0, 1, 2]]))


def test_free_masks_are_pytrees_of_the_parameters():
    from diffprocam.fit import CameraModelOptions, ProcamOptions

    camera, _ = _fitted_camera(500.0, 500.0, 320.0, 240.0, 640, 480)
    free = CameraModelOptions(fix_aspect=True, zero_tangent=True).free_mask(camera)
    assert jax.tree_util.tree_structure(free) == jax.tree_util.tree_structure(camera)
    assert free.fx and not free.fy and free.cx
    np.testing.assert_array_equal(free.dist, [1, 1, 0, 0, 1, 0, 0, 0])
    rig, _ = _rig_parameters(Camera(1.0, 1.0, 0.0, 0.0, 2, 2), Projector(1.0, 1.0, 0.0, 0.0, 2, 2),
                             PoseParameters(jnp.zeros(3), jnp.zeros(3)))  # fmt: skip
    mask = ProcamOptions(fix_camera=True).free_mask(rig)
    flat = jax.flatten_util.ravel_pytree(
        jax.tree_util.tree_map(lambda m, x: np.broadcast_to(m, np.shape(x)), mask, rig)
    )[0]
    expected = np.r_[np.zeros(9), np.ones(8), 0.0, np.ones(6)]  # fix_k3 by default
    np.testing.assert_array_equal(flat, expected)
