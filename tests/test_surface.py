"""The projection surface from depth (RANSAC + refinement), its eq. 5 coordinates, the kinematic route and
the largest projection area on it, against the simulator's true plane and OpenCV's projection."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.models import Camera
from diffprocam.perceive import NoSurfaceError, Surface, fit_surface
from diffprocam.pipelines import simulate_touch, touch_interface
from diffprocam.sim import HandPose, default_rgbd_rig


@pytest.fixture(scope="module")
def scene():
    session = simulate_touch(seed=3, hands=1, n_points=1, distance_m=1.05, tilt_deg=30.0, azimuth_deg=60.0)
    rng = np.random.default_rng(0)
    hand = HandPose(np.array([0.02, 0.03]), 0.0, 0.3, np.deg2rad(40.0))
    return session, session.renderer.render([hand], rng)  # a hand on the table: outliers for the fit


def test_plane_fit_recovers_the_true_table(scene):
    session, depth = scene
    surface = fit_surface(depth, session.camera)
    truth = session.surface
    assert np.degrees(np.arccos(surface.normal @ truth.normal)) < 0.15
    assert abs(surface.height(truth.origin)) < 0.001
    assert np.allclose(surface.origin[:2], 0.0) and surface.origin[2] > 0  # on the optical axis
    assert surface.inlier_fraction > 0.9 and surface.rms_m < 0.004  # σ(1.2 m) ≈ 2.7 mm


def test_eq5_rotation_gives_surface_coordinates(scene):
    session, depth = scene
    surface = fit_surface(depth, session.camera)
    R = surface.R_surface_camera
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
    assert R[2] @ surface.origin > 0  # z into the surface, away from the camera
    assert abs(R[0] @ np.cross([1.0, 0.0, 0.0], surface.normal)) < 1e-9  # x: the camera's x laid on it
    grid = session.surface.to_camera(np.array([[x, y, 0.0] for x in (-0.2, 0, 0.2) for y in (-0.1, 0.1)]))
    q = surface.to_surface(grid)
    assert np.abs(q[:, 2]).max() < 0.002  # the true table's points lie at z = 0 of the fitted one
    assert np.allclose(surface.to_camera(q), grid)
    above = grid + 0.03 * session.surface.normal
    assert np.allclose(surface.height(above), 0.03, atol=0.002)
    assert np.allclose(surface.to_surface(above)[:, 2], -0.03, atol=0.002)


def test_kinematic_route_gives_the_same_plane(scene):
    session, _ = scene
    truth = session.surface
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = truth.R_camera_surface, truth.origin
    surface = Surface.from_pose(T)
    assert np.allclose(surface.normal, truth.normal) and abs(surface.height(truth.origin)) < 1e-12
    assert np.allclose(surface.R_surface_camera, truth.R_camera_surface.T)


def test_no_surface_is_a_clear_error(scene):
    session, depth = scene
    with pytest.raises(NoSurfaceError, match="pixels have depth"):
        fit_surface(np.zeros_like(depth), session.camera)
    clutter = np.random.default_rng(1).uniform(0.6, 3.0, depth.shape).astype(np.float32)
    with pytest.raises(NoSurfaceError, match="% of the valid pixels"):
        fit_surface(clutter, session.camera)
    with pytest.raises(ValueError, match="camera's size"):
        fit_surface(depth[:100], session.camera)


def test_largest_projection_area_lies_on_the_surface_inside_the_projector(scene):
    session, depth = scene
    rig = default_rgbd_rig().procam
    surface = fit_surface(depth, rig.camera)
    area, layout = touch_interface(surface, rig)
    assert area.width_m >= 0.10 and area.height_m >= 0.06
    assert np.abs(surface.height(area.corners_camera)).max() < 1e-9
    T = np.asarray(rig.T_projector_camera.matrix(), float)
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    P = rig.projector
    uv = cv2.projectPoints(
        area.corners_camera, rvec, T[:3, 3], np.asarray(P.K, float), np.asarray(P.dist, float)
    )[0]
    uv = uv.reshape(-1, 2)
    assert np.all(uv >= -0.5 - 1e-6) and np.all(uv[:, 0] <= P.width - 0.5 + 1e-6)
    assert np.all(uv[:, 1] <= P.height - 0.5 + 1e-6)
    gaps = [
        uv[:, 0].min() + 0.5,
        uv[:, 1].min() + 0.5,
        P.width - 0.5 - uv[:, 0].max(),
        P.height - 0.5 - uv[:, 1].max(),
    ]
    assert min(gaps) < 1.0  # the largest area: a corner reaches the edge of the projector's image
    assert len(layout.sections) == 6  # the paper's six
    centre = layout.to_camera(np.array(layout.size) / 2)
    assert np.allclose(layout.to_ui(centre), np.array(layout.size) / 2)
    assert np.linalg.norm(centre - area.corners_camera.mean(axis=0)) < 1e-9


def test_pinhole_plane_fit_is_exact_without_noise():
    camera = Camera(365.0, 365.0, 255.5, 211.5, 512, 424, dist=[0.0] * 5)  # the Kinect's size: compiled once
    n = np.array([0.2, -0.4, -1.0])
    n /= np.linalg.norm(n)
    u, v = np.meshgrid(np.arange(512), np.arange(424))
    rays = np.stack([(u - 255.5) / 365, (v - 211.5) / 365, np.ones_like(u, float)], -1)
    d0 = 0.9  # the plane n·p = −0.9 (n points at the camera)
    depth = (-d0 / (rays @ n)).astype(np.float32)
    surface = fit_surface(depth, camera)
    assert np.allclose(surface.normal, n, atol=1e-5)
    assert np.isclose(surface.origin[2], -d0 / n[2], rtol=1e-5)
    assert jnp.asarray(surface.T_camera_surface.t).shape == (3,)
