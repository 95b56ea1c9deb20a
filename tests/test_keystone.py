"""Projection-area search and keystone pre-warp on a known plane (projected-touch paper §2.2–2.3)."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform
from diffprocam.render import find_projection_area, keystone_homography, keystone_warp


def _rig(dist=None) -> ProcamRig:
    camera = Camera(500.0, 500.0, 319.5, 239.5, 640, 480)
    projector = Projector.from_throw_ratio(320, 200, throw_ratio=1.2, lens_shift=(0.0, 0.5), dist=dist)
    T_camera_projector = RigidTransform.from_rvec_tvec(
        jnp.array([-0.25, 0.05, 0.02]), jnp.array([0.1, 0.2, 0.0])
    )
    return ProcamRig(camera, projector, T_camera_projector.inverse())


# A table-like plane, tilted away from the camera: strong keystone for the tilted projector.
PLANE_POINT, PLANE_NORMAL = np.array([0.0, 0.0, 1.5]), np.array([0.0, -0.6, -1.0])


def _on_plane(rig, uv):
    """Camera-frame points where projector pixels ``uv`` meet the plane."""
    T = rig.T_projector_camera.inverse()
    rays = np.asarray(rig.projector.rays(jnp.asarray(uv)), np.float64) @ np.asarray(T.R).T
    origin = np.asarray(T.t)
    n = PLANE_NORMAL / np.linalg.norm(PLANE_NORMAL)
    s = ((PLANE_POINT - origin) @ n) / (rays @ n)
    return origin + s[:, None] * rays


def test_area_is_the_largest_rectangle_of_the_aspect_in_the_field():
    rig = _rig()
    area = find_projection_area(rig, PLANE_POINT, PLANE_NORMAL, aspect=16 / 10)
    assert area.width_m / area.height_m == pytest.approx(1.6, rel=1e-9)
    assert area.width_m >= 0.10 and area.height_m >= 0.06
    c = area.corners_camera
    assert np.linalg.norm(c[1] - c[0]) == pytest.approx(area.width_m, rel=1e-9)
    assert np.linalg.norm(c[3] - c[0]) == pytest.approx(area.height_m, rel=1e-9)
    assert np.dot(c[1] - c[0], c[3] - c[0]) == pytest.approx(0.0, abs=1e-12)  # a rectangle
    assert np.allclose((c - PLANE_POINT) @ PLANE_NORMAL, 0.0, atol=1e-12)  # on the plane
    assert np.allclose(c.mean(axis=0), area.centre_camera)
    uv = area.corners_projector
    W, H = rig.projector.size
    margin = np.minimum.reduce([uv[:, 0] + 0.5, W - 0.5 - uv[:, 0], uv[:, 1] + 0.5, H - 0.5 - uv[:, 1]])
    assert np.all(margin >= -1e-9)  # inside the field …
    assert margin.min() < 0.05  # … and touching its edge: 0.1 mm more would not fit


def test_homography_shows_content_without_perspective_distortion():
    rig = _rig()
    area = find_projection_area(rig, PLANE_POINT, PLANE_NORMAL, aspect=4 / 3)
    w, h = 400, 300
    H = keystone_homography(area, (w, h))
    edges = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    mapped = cv2.perspectiveTransform(edges[None], H)[0]
    np.testing.assert_allclose(mapped, area.corners_projector, atol=1e-3)
    # On the plane, content pixels land on a uniform metric grid: (u, v) ↦ tl + (u+½)/w·ex + (v+½)/h·ey.
    content = np.random.default_rng(1).uniform([0, 0], [w - 1, h - 1], (50, 2))
    points = _on_plane(rig, cv2.perspectiveTransform(content[None], H)[0])
    tl, tr, _, bl = area.corners_camera
    expected = tl + ((content[:, :1] + 0.5) / w) * (tr - tl) + ((content[:, 1:] + 0.5) / h) * (bl - tl)
    np.testing.assert_allclose(points, expected, atol=2e-5)


def test_warp_equals_warp_perspective_for_a_pinhole_and_inverts_distortion():
    content = np.zeros((120, 160, 3), np.uint8)
    content[::10] = 255
    content[:, ::10] = 200
    rig = _rig()
    area = find_projection_area(rig, PLANE_POINT, PLANE_NORMAL, aspect=4 / 3)
    H = keystone_homography(area, (160, 120))
    ours = keystone_warp(content, rig, area)
    reference = cv2.warpPerspective(content, H, rig.projector.size, flags=cv2.INTER_LINEAR)
    lit = keystone_warp(np.full_like(content, 255), rig, area).max(-1) > 0
    inside = cv2.erode(lit.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert inside.mean() > 0.2
    assert np.abs(ours.astype(int) - reference)[inside].mean() < 2.0
    # With a distorting lens every content point still lands where it should on the plane.
    distorted = _rig(dist=[0.08, -0.02, 0.0, 0.0, 0.0])
    area = find_projection_area(distorted, PLANE_POINT, PLANE_NORMAL, aspect=4 / 3)
    image = keystone_warp(np.full_like(content, 255), distorted, area)
    lit = np.argwhere(image.max(-1) > 0)[:, ::-1].astype(float)
    points = _on_plane(distorted, lit)
    tl, tr, _, bl = area.corners_camera
    a = (points - tl) @ (tr - tl) / np.sum((tr - tl) ** 2)
    b = (points - tl) @ (bl - tl) / np.sum((bl - tl) ** 2)
    assert a.min() > -0.01 and a.max() < 1.01 and b.min() > -0.01 and b.max() < 1.01


def test_too_small_or_missed_plane_is_an_error():
    rig = _rig()
    with pytest.raises(ValueError, match="less than the 1000 x 600 cm required"):
        find_projection_area(rig, PLANE_POINT, PLANE_NORMAL, min_size=(10.0, 6.0))
    with pytest.raises(ValueError, match="central ray does not meet it"):
        find_projection_area(rig, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]))
