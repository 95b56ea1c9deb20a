"""Depth camera, RGB-D frames and moving scenes of the simulator."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.models import Camera, RigidTransform
from diffprocam.sim import (
    KinectNoise,
    MovingScene,
    Plane,
    Sphere,
    camera_rays,
    default_rgbd_rig,
    depth_to_millimetres,
    kinect_depth_sigma,
    render_depth,
    render_rgbd_frame,
    scale_camera,
    simulate_depth_measurement,
)


def test_plane_depth_is_analytic():
    camera = scale_camera(default_rgbd_rig().depth_camera, 0.25)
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
    camera = Camera(182.5, 182.5, 127.5, 105.5, 256, 212)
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
    assert np.all(
        np.asarray(simulate_depth_measurement(grazing, jax.random.key(2), noise))[100:110, 120:130] == 0
    )
    scene = (
        Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, 3.0]))),
        Sphere(jnp.array([0.0, 0.0, 1.5]), 0.3),
    )
    render = render_depth(scene, camera)
    depth = np.asarray(simulate_depth_measurement(render, jax.random.key(3), noise))
    ids = np.asarray(render.object_id)
    boundary = ids != np.roll(ids, 1, axis=1)
    assert np.all(depth[boundary] == 0) and np.mean(depth > 0) > 0.95
    mm = np.asarray(depth_to_millimetres(jnp.asarray(depth)))
    assert mm.dtype == np.uint16 and np.all((mm == 0) == (depth == 0))
    assert np.max(np.abs(mm[depth > 0] - depth[depth > 0] * 1000)) <= 0.5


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
    assert np.array_equal(
        np.asarray(motion.positions(1.0)), np.asarray(MovingScene.from_seed(4).positions(1.0))
    )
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
