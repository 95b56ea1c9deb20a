"""The simulator against OpenCV and against closed-form truth."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.models import RigidTransform
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    Plane,
    Sphere,
    board_scene,
    camera_rays,
    default_procam_rig,
    render_procam,
    sample_board_poses,
    trace_procam_geometry,
)

SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)


def _white(projector):
    return jnp.full((projector.height, projector.width), 255.0, jnp.float32)


def test_opencv_corners_match_projected_truth():
    """Full-resolution default rig, 4×4 supersampling, no sensor noise: cornerSubPix on the 8-bit image
    agrees with the true corners projected through the true (distorted) camera."""
    rig = default_procam_rig()
    board0 = Chessboard(RigidTransform.identity())
    model = ImagingModel(supersample=4, noise_sigma=0.0)
    errors = []
    for pose in sample_board_poses(rig, board0, 2, seed=0):
        board = Chessboard(pose)
        truth = np.asarray(rig.camera.project(pose.apply(board.corners())))
        sheet = np.asarray(rig.camera.project(pose.apply(board.sheet_corners())))
        u0, v0 = np.floor(sheet.min(axis=0)).astype(int) - 4
        u1, v1 = np.ceil(sheet.max(axis=0)).astype(int) + 4
        rays = camera_rays(rig.camera, 4, region=(u0, v0, u1 - u0, v1 - v0))
        image = np.asarray(
            render_procam(board_scene(board), rig, _white(rig.projector), model, rays, jax.random.key(0))
        )
        found, corners = cv2.findChessboardCorners(image, board.inner_corners)
        assert found
        corners = cv2.cornerSubPix(image, corners, (9, 9), (-1, -1), SUBPIX).reshape(-1, 2) + [u0, v0]
        errors.append(np.linalg.norm(corners - truth, axis=1))
    errors = np.concatenate(errors)
    # OpenCV returns the corners in our board order: (k % nx, k // nx) * square.
    print(
        f"cornerSubPix vs truth: rms {np.sqrt(np.mean(errors**2)):.3f} px, p95 {np.percentile(errors, 95):.3f}, "
        f"max {errors.max():.3f} px over {errors.size} corners"
    )
    assert np.sqrt(np.mean(errors**2)) < 0.06, errors
    assert np.percentile(errors, 95) < 0.1, errors


def test_shadow_of_an_occluder():
    rig = default_procam_rig(scale=0.1)
    wall = Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, 1.0])), albedo=0.8)
    ball = Sphere(jnp.array([0.0, 0.0, 0.6]), 0.05, albedo=0.8)
    model = ImagingModel(supersample=1, camera_blur_px=0.0)
    rays = camera_rays(rig.camera, 1)
    lit = trace_procam_geometry((wall,), rig, rays, model)
    shadowed = trace_procam_geometry((wall, ball), rig, rays, model)
    # Where the camera sees the wall in both, some pixels lose the projector's light: the ball's shadow.
    ambient_only = np.asarray(shadowed.lit_albedo[..., 0]) == 0
    assert np.any(
        ambient_only & (np.asarray(lit.lit_albedo[..., 0]) > 0) & (np.asarray(shadowed.albedo[..., 0]) > 0)
    )
