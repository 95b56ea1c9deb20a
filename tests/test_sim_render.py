"""The simulator against OpenCV and against closed-form truth (issue 3, "Must show")."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.models import Camera, ProcamRig, RigidTransform
from diffprocam.render import (
    Chessboard,
    ImagingModel,
    KinectNoise,
    MovingScene,
    Plane,
    Sphere,
    board_scene,
    camera_rays,
    capture,
    decode_gray,
    default_procam_rig,
    default_rgbd_rig,
    depth_to_millimetres,
    gray_code_patterns,
    kinect_depth_sigma,
    render_depth,
    render_procam,
    render_rgbd_frame,
    sample_board_poses,
    shade,
    simulate_depth_measurement,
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
        image = np.asarray(render_procam(board_scene(board), rig, _white(rig.projector), model, rays, jax.random.key(0)))
        found, corners = cv2.findChessboardCorners(image, board.inner_corners)
        assert found
        corners = cv2.cornerSubPix(image, corners, (9, 9), (-1, -1), SUBPIX).reshape(-1, 2) + [u0, v0]
        errors.append(np.linalg.norm(corners - truth, axis=1))
    errors = np.concatenate(errors)
    # OpenCV returns the corners in our board order: (k % nx, k // nx) * square.
    assert np.sqrt(np.mean(errors**2)) < 0.06, errors
    assert np.percentile(errors, 95) < 0.1, errors


@pytest.fixture(scope="module")
def half_rig_view():
    rig = default_procam_rig(scale=0.5)
    pose = sample_board_poses(rig, Chessboard(RigidTransform.identity()), 1, seed=3)[0]
    model = ImagingModel(supersample=2)
    geometry = trace_procam_geometry(board_scene(Chessboard(pose)), rig, camera_rays(rig.camera, 2), model)
    patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
    images = np.stack([np.asarray(capture(geometry, jnp.asarray(p, jnp.float32), jax.random.key(i), model))
                       for i, p in enumerate(patterns)])
    return rig, pose, geometry, images, manifest


def test_gray_decode_recovers_true_projector_pixel(half_rig_view):
    rig, pose, geometry, images, manifest = half_rig_view
    decoded = decode_gray(images, manifest)
    truth = np.asarray(geometry.projector_uv)
    # Every decoded pixel, board and wall: the black squares and the board's shadow stay undecoded.
    valid = np.asarray(decoded.valid)
    assert valid.mean() > 0.1
    du = np.asarray(decoded.u)[valid] - truth[valid, 0]
    dv = np.asarray(decoded.v)[valid] - truth[valid, 1]
    # A Gray code names the projector pixel whose square contains the point: uniform error in ±½ px,
    # RMS 1/√12 ≈ 0.29 px; a few pixels on stripe edges blurred by defocus are one column off.
    assert np.sqrt(np.mean(du**2)) < 0.4 and np.sqrt(np.mean(dv**2)) < 0.4
    assert np.mean((np.abs(du) > 1.5) | (np.abs(dv) > 1.5)) < 0.01


def test_gray_decode_variants_of_the_manifest():
    images, manifest = gray_code_patterns(100, 37)
    u, v = np.meshgrid(np.arange(100), np.arange(37))
    exact = decode_gray(images, manifest)
    assert np.array_equal(np.asarray(exact.u), u) and np.array_equal(np.asarray(exact.v), v)
    # Positives only, against the white/black mid-level.
    keep = [i for i, e in enumerate(manifest.images) if not e.inverted]
    positives = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    assert np.array_equal(np.asarray(decode_gray(images[keep], positives).u), u)
    # Lowest two bits missing: the centre of the 4-pixel stripe.
    keep = [i for i, e in enumerate(manifest.images) if e.bit is None or e.bit >= 2]
    coarse = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    result = decode_gray(images[keep], coarse)
    assert np.all(np.abs(np.asarray(result.u) - u) <= 1.5)
    # A hole in the middle cannot be decoded.
    keep = [i for i, e in enumerate(manifest.images) if e.bit != 3]
    holey = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    with pytest.raises(ValueError, match="every bit"):
        decode_gray(images[keep], holey)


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
    assert np.any(ambient_only & (np.asarray(lit.lit_albedo[..., 0]) > 0) & (np.asarray(shadowed.albedo[..., 0]) > 0))


def test_plane_depth_is_analytic():
    camera = default_rgbd_rig().depth_camera
    n = np.array([0.2, -0.1, -1.0]) / np.linalg.norm([0.2, -0.1, -1.0])
    R = np.asarray(cv2.Rodrigues(np.array([0.2, -0.1, 0.0]))[0])
    plane = Plane(RigidTransform(jnp.asarray(R), jnp.array([0.1, 0.0, 1.7])))
    rendered = render_depth((plane,), camera)
    uv = np.asarray(camera.pixel_grid())
    rays = np.asarray(camera.rays(jnp.asarray(uv)))
    n = R[:, 2]
    z = (n @ np.array([0.1, 0.0, 1.7])) / (rays @ n) * rays[..., 2]
    assert np.max(np.abs(np.asarray(rendered.depth) - z)) < 2e-6 * 2.5  # float32 rendering


def test_kinect_noise_statistics_and_validity():
    camera = Camera(365.0, 365.0, 255.5, 211.5, 512, 424)
    noise = KinectNoise(edge_jump=0.04)
    for z in (0.8, 2.0, 3.5):
        plane = Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, z])))
        render = render_depth((plane,), camera)
        depth = np.asarray(simulate_depth_measurement(render, jax.random.key(1), noise))
        assert np.all(depth > 0)
        sigma = float(kinect_depth_sigma(z, noise))
        error = depth - z
        assert abs(np.std(error) / sigma - 1) < 0.03 and abs(np.mean(error)) < 5 * sigma / np.sqrt(error.size)
    # Grazing incidence (a plane seen at 80°) and depth edges (a ball in front of a wall) read 0.
    R = np.asarray(cv2.Rodrigues(np.array([0.0, np.deg2rad(80), 0.0]))[0])
    grazing = render_depth((Plane(RigidTransform(jnp.asarray(R), jnp.array([0.0, 0.0, 2.0]))),), camera)
    assert np.all(np.asarray(simulate_depth_measurement(grazing, jax.random.key(2), noise))[200:220, 250:260] == 0)
    scene = (Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, 3.0]))), Sphere(jnp.array([0.0, 0.0, 1.5]), 0.3))
    render = render_depth(scene, camera)
    depth = np.asarray(simulate_depth_measurement(render, jax.random.key(3), noise))
    ids = np.asarray(render.object_id)
    boundary = (ids != np.roll(ids, 1, axis=1))
    assert np.all(depth[boundary] == 0) and np.mean(depth > 0) > 0.95
    mm = np.asarray(depth_to_millimetres(jnp.asarray(depth)))
    assert mm.dtype == np.uint16 and np.all((mm == 0) == (depth == 0))
    assert np.max(np.abs(mm[depth > 0] - depth[depth > 0] * 1000)) <= 0.5


def test_image_gradients_match_finite_differences():
    """Noiseless float64 renders with a soft-edged board: d(image)/d(rig and pose) vs central differences."""
    rig = default_procam_rig(scale=0.08)
    pose = sample_board_poses(default_procam_rig(), Chessboard(RigidTransform.identity()), 1, seed=0)[0]
    model = ImagingModel(supersample=1, camera_blur_px=0.0)
    v, u = np.mgrid[0 : rig.projector.height, 0 : rig.projector.width]
    pattern = jnp.asarray(127 + 100 * np.sin(u / 3.0) * np.cos(v / 4.0))
    weights = jax.random.normal(jax.random.key(0), (rig.camera.height, rig.camera.width), jnp.float64)

    def loss(params):
        fx, t_pc, t_cb = params
        camera = Camera(fx, rig.camera.fy, rig.camera.cx, rig.camera.cy, rig.camera.width, rig.camera.height,
                        dist=rig.camera.dist)
        r = ProcamRig(camera, rig.projector, RigidTransform(rig.T_projector_camera.R, t_pc))
        board = Chessboard(RigidTransform(pose.R, t_cb), edge_width=0.004)
        rays = camera_rays(camera, 1, dtype=jnp.float64)
        image = shade(trace_procam_geometry((board,), r, rays, model), pattern, model)
        return jnp.sum(weights * image)

    params = (rig.camera.fx, rig.T_projector_camera.t, pose.t)
    grads = jax.grad(loss)(params)
    flat, unravel = jax.flatten_util.ravel_pytree(params)
    g = jax.flatten_util.ravel_pytree(grads)[0]
    steps = np.array([1e-3, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    for i, h in enumerate(steps):
        e = jnp.zeros_like(flat).at[i].set(h)
        fd = (loss(unravel(flat + e)) - loss(unravel(flat - e))) / (2 * h)
        assert np.isfinite(g[i]) and abs(g[i] - fd) <= 1e-3 * abs(fd) + 1e-6 * np.max(np.abs(g)), (i, g[i], fd)


def test_depth_gradient_matches_finite_differences():
    camera = Camera(60.0, 60.0, 31.5, 23.5, 64, 48, dist=[0.05, 0.0, 0.0, 0.0, 0.0])

    def mean_depth(t):
        R = jnp.asarray(cv2.Rodrigues(np.array([0.3, 0.1, 0.0]))[0])
        rays = camera_rays(camera, 1, dtype=jnp.float64)[..., 0, :]
        return jnp.mean(render_depth((Plane(RigidTransform(R, t)),), camera, rays).depth)

    t = jnp.array([0.05, -0.02, 1.3])
    g = jax.grad(mean_depth)(t)
    for i in range(3):
        e = jnp.zeros(3).at[i].set(1e-6)
        fd = (mean_depth(t + e) - mean_depth(t - e)) / 2e-6
        assert abs(g[i] - fd) < 1e-6 + 1e-5 * abs(fd)


def test_rgbd_frame_and_moving_scene_are_deterministic():
    rig = default_rgbd_rig(scale=0.15)
    motion = MovingScene.from_seed(4)
    assert np.array_equal(np.asarray(motion.positions(1.0)), np.asarray(MovingScene.from_seed(4).positions(1.0)))
    assert not np.allclose(np.asarray(motion.positions(0.0)), np.asarray(motion.positions(1.0)))
    frame = render_rgbd_frame(motion.at(0.5), rig, jax.random.key(0))
    again = render_rgbd_frame(motion.at(0.5), rig, jax.random.key(0))
    assert frame.depth.shape == (rig.depth_camera.height, rig.depth_camera.width)
    assert frame.colour.shape == (rig.colour_camera.height, rig.colour_camera.width, 3)
    assert frame.registered_colour.shape == frame.depth.shape + (3,)
    assert np.array_equal(np.asarray(frame.depth), np.asarray(again.depth))
    depth = np.asarray(frame.depth)
    assert 0.8 < np.mean(depth > 0) < 1.0 and np.all((depth == 0) | ((depth > 0.5) & (depth < 4.5)))
    assert np.all(np.asarray(frame.registered_colour)[depth == 0] == 0)
