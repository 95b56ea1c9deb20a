"""Coloured-circle detection (Kinect report §4.3.1) on a synthetic colour camera viewing a plane."""

import numpy as np

from diffprocam.structured_light import circle_correspondences, circle_patterns, detect_circles

PROJECTOR = (320, 240)
CAMERA = (300, 220)
H_CP = np.array([[1.02, 0.03, 8.0], [-0.02, 1.05, 6.0], [2e-5, 1e-5, 1.0]])  # camera px → projector px


def _camera_view(pattern, rng, hole=None):
    """Colour camera image of the plane lit by ``pattern`` (nearest projector pixel), with a static
    textured background, ambient light, noise; ``hole``: a camera region where nothing reflects."""
    v, u = np.mgrid[0 : CAMERA[1], 0 : CAMERA[0]].astype(np.float64)
    p = np.stack([u, v, np.ones_like(u)], -1) @ H_CP.T
    pu, pv = np.round(p[..., 0] / p[..., 2]).astype(int), np.round(p[..., 1] / p[..., 2]).astype(int)
    inside = (pu >= 0) & (pu < PROJECTOR[0]) & (pv >= 0) & (pv < PROJECTOR[1])
    light = np.where(
        inside[..., None], pattern[np.clip(pv, 0, PROJECTOR[1] - 1), np.clip(pu, 0, PROJECTOR[0] - 1)], 0
    )
    albedo = 0.6 + 0.2 * np.sin(u / 7.0)[..., None] * np.array([1.0, 0.8, 0.6])
    if hole is not None:
        albedo = np.where(hole(u, v)[..., None], 0.0, albedo)
    image = 30 * (0.5 + 0.5 * np.cos(v / 5.0))[..., None] + albedo * 0.8 * light
    return image + rng.normal(0, 1.0, image.shape)


def _truth(centre):
    q = np.linalg.solve(H_CP, np.array([centre[0], centre[1], 1.0]))
    return q[:2] / q[2]


def test_circles_are_found_with_depth_and_bad_ones_rejected():
    rng = np.random.default_rng(0)
    images, manifest = circle_patterns(*PROJECTOR, frames=4, radius=10, seed=1)
    assert images.shape == (5, PROJECTOR[1], PROJECTOR[0], 3) and manifest.images[0].role == "black"
    depth = np.full((CAMERA[1], CAMERA[0]), 1.25)
    before = _camera_view(images[0], rng)
    errors = []
    for k, entry in enumerate(manifest.images[1:], start=1):
        found = detect_circles(before, _camera_view(images[k], rng), depth)
        assert found.ok.all()
        assert np.allclose(found.depth, 1.25)
        errors += [np.hypot(*(found.camera_uv[c] - _truth(entry.extra["centres"][c]))) for c in range(3)]
    # The blurred peak is pulled by albedo texture under the circle: about a pixel, as in the report.
    assert max(errors) < 1.5, errors

    # A circle falling where nothing reflects (a hole in the scene) is dropped, the others are kept.
    red = manifest.images[1].extra["centres"][0]
    red_cam = _truth(red)
    hole = lambda u, v: np.hypot(u - red_cam[0], v - red_cam[1]) < 40  # noqa: E731
    found = detect_circles(_camera_view(images[0], rng, hole), _camera_view(images[1], rng, hole), depth)
    assert not found.ok[0] and found.ok[1:].all()
    # No depth measured at a circle: dropped too.
    no_depth = depth.copy()
    g = _truth(manifest.images[1].extra["centres"][1])
    no_depth[int(g[1]) - 3 : int(g[1]) + 4, int(g[0]) - 3 : int(g[0]) + 4] = 0.0
    found = detect_circles(before, _camera_view(images[1], rng), no_depth)
    assert found.ok[0] and not found.ok[1]


def test_circle_correspondences_rows():
    rng = np.random.default_rng(1)
    images, manifest = circle_patterns(*PROJECTOR, frames=3, radius=10, seed=2)
    before = _camera_view(images[0], rng)
    frames = [_camera_view(im, rng) for im in images[1:]]
    rows = circle_correspondences(frames, before, manifest, np.full((CAMERA[1], CAMERA[0]), 2.0))
    assert rows.shape == (9, 5)
    for x_c, y_c, d_c, x_p, y_p in rows:
        assert d_c == 2.0 and np.hypot(*(np.array([x_c, y_c]) - _truth((x_p, y_p)))) < 1.5
