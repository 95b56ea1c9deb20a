"""Camera and projector models against OpenCV and kornia, round trips, derivatives, bad input."""

import cv2
import hypothesis.extra.numpy as hnp
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from diffprocam import Camera, Projector
from diffprocam.models import InvalidModelError

K = np.array([[800.0, 0.0, 652.3], [0.0, 805.0, 471.8], [0.0, 0.0, 1.0]])
# Strong barrel distortion (k1 ≈ −0.3) that stays invertible over the whole 1280×960 image.
DIST5 = np.array([-0.3, 0.1, 0.0012, -0.0008, -0.015])
DIST8 = np.array([-0.28, 0.09, 0.0012, -0.0008, -0.012, -0.02, 0.004, 0.0005])


def _whole_image_pixels(width, height, n=4000, seed=0):
    rng = np.random.default_rng(seed)
    uv = rng.uniform([-0.5, -0.5], [width - 0.5, height - 0.5], (n, 2))
    corners = np.array([[-0.5, -0.5], [width - 0.5, -0.5], [-0.5, height - 0.5], [width - 0.5, height - 0.5]])
    return np.concatenate([uv, corners])


@pytest.mark.parametrize("dist", [DIST5, DIST8], ids=["plumb_bob", "rational"])
def test_project_equals_opencv_and_unproject_inverts_it(dist):
    camera = Camera.from_opencv(K, dist, 1280, 960)
    uv = _whole_image_pixels(1280, 960)
    depth = np.random.default_rng(1).uniform(0.3, 5.0, len(uv))
    points = np.asarray(camera.unproject(uv, depth))
    assert np.all(np.isfinite(points)), "unproject must converge everywhere inside the image"
    np.testing.assert_allclose(points[:, 2], depth, rtol=0, atol=0)
    reprojected = np.asarray(camera.project(points))
    assert np.max(np.abs(reprojected - uv)) < 1e-9 * np.max(np.abs(uv))

    rng = np.random.default_rng(2)
    rvec, tvec = rng.normal(0, 0.3, 3), rng.normal(0, 0.1, 3)
    opencv, _ = cv2.projectPoints(points, rvec, tvec, K, dist)
    R, _ = cv2.Rodrigues(rvec)
    ours = np.asarray(camera.project(points @ R.T + tvec))
    assert np.max(np.abs(ours - opencv[:, 0])) < 1e-9


def test_project_matches_kornia():
    torch = pytest.importorskip("torch")
    kornia = pytest.importorskip("kornia")
    camera = Camera.from_opencv(K, DIST8, 1280, 960)
    points = np.asarray(camera.unproject(_whole_image_pixels(1280, 960, 500), np.full(504, 2.0)))
    # kornia's distort_points takes ideal pinhole pixels K·(X/Z, Y/Z, 1) and returns distorted pixels.
    ideal = (points / points[:, 2:]) @ K.T
    theirs = kornia.geometry.calibration.distort_points(
        torch.from_numpy(ideal[:, :2]), torch.from_numpy(K), torch.from_numpy(DIST8)
    )
    np.testing.assert_allclose(np.asarray(camera.project(points)), theirs.numpy(), atol=1e-9)


def test_undistort_is_more_accurate_than_opencv_default():
    """OpenCV's 5 default iterations leave tenths of a pixel at the corners; we converge."""
    camera = Camera.from_opencv(K, DIST5, 1280, 960)
    uv = np.array([[-0.5, -0.5], [1279.5, 959.5]])
    ours = np.asarray(camera.normalized_from_pixel(uv))
    opencv_default = cv2.undistortPoints(uv[:, None], K, DIST5)[:, 0]
    opencv_converged = cv2.undistortPoints(
        uv[:, None], K, DIST5, None, None, None, (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    )[:, 0]
    np.testing.assert_allclose(ours, opencv_converged, atol=1e-9)
    assert np.max(np.abs(opencv_default - ours)) * K[0, 0] > 0.05


@jax.jit
def _reproject(camera, uv, depth):
    """Pixel → 3-D point → pixel, compiled once for every camera of the same image size."""
    return camera.project(camera.unproject(uv, depth))


@jax.jit
def _unproject_project(camera, points):
    return camera.unproject(camera.project(points), points[:, 2])


@settings(max_examples=60, deadline=None)
@given(
    uv=hnp.arrays(np.float64, (7, 2), elements=st.floats(0.0, 1.0)),
    depth=st.floats(0.05, 50.0),
    fx=st.floats(200.0, 3000.0),
    aspect=st.floats(0.8, 1.25),
    k1=st.floats(-0.3, 0.3),
    k2=st.floats(-0.05, 0.05),
    p=st.tuples(st.floats(-0.002, 0.002), st.floats(-0.002, 0.002)),
)
# Found by hypothesis: the corner pixel lies beyond the fold of k1 = −0.28 (no preimage → NaN).
@example(uv=np.zeros((7, 2)), depth=1.0, fx=1029.0, aspect=1.0, k1=-0.28125, k2=0.0, p=(0.0, 0.0))
def test_unproject_project_round_trip(uv, depth, fx, aspect, k1, k2, p):
    camera = Camera(fx, fx * aspect, 640.0, 400.0, 1280, 800, dist=[k1, k2, p[0], p[1], 0.0])
    pixels = uv * np.array([1279.0, 799.0])
    back = np.asarray(_reproject(camera, pixels, jnp.full(7, depth)))
    finite = np.all(np.isfinite(back), axis=-1)
    # Pixels beyond the fold of the radial polynomial (strong barrel distortion, wide field) have no
    # preimage: they must come back as NaN (reported), never as a wrong point ...
    np.testing.assert_allclose(back[finite], pixels[finite], atol=1e-8)
    # ... and every pixel safely inside the invertible disc must come back.
    r = np.linspace(0.0, 4.0, 40001)
    r_distorted = r * (1 + k1 * r**2 + k2 * r**4)
    rising = np.diff(r_distorted) > 0
    fold = r_distorted[: np.argmin(rising) + 1].max() if not rising.all() else np.inf
    xy = (pixels - [640.0, 400.0]) / [fx, fx * aspect]
    assert finite[np.linalg.norm(xy, axis=-1) < 0.97 * fold].all()


@settings(max_examples=40, deadline=None)
@given(points=hnp.arrays(np.float64, (5, 3), elements=st.floats(-1.0, 1.0)))
def test_project_unproject_round_trip(points):
    points = points + np.array([0.0, 0.0, 2.5])
    camera = Camera.from_opencv(K, DIST5, 1280, 960)
    np.testing.assert_allclose(np.asarray(_unproject_project(camera, points)), points, atol=1e-10)


def _camera_from_vector(p):
    return Camera(p[0], p[1], p[2], p[3], 1280, 960, dist=p[4:9])


PARAMS = jnp.concatenate([jnp.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]), jnp.asarray(DIST5)])


def _central_difference(fn, x, step):
    columns = []
    for i in range(x.shape[0]):
        e = jnp.zeros_like(x).at[i].set(step[i])
        columns.append((fn(x + e) - fn(x - e)) / (2 * step[i]))
    return jnp.stack(columns, axis=-1)


@pytest.mark.parametrize("where", ["principal_point", "corner"])
def test_unproject_derivatives_agree(where):
    uv = jnp.array([K[0, 2], K[1, 2]]) if where == "principal_point" else jnp.array([1279.5, 959.5])

    def point(params):
        return _camera_from_vector(params).unproject(uv, jnp.asarray(1.7))

    forward = jax.jit(jax.jacfwd(point))(PARAMS)
    reverse = jax.jit(jax.jacrev(point))(PARAMS)
    numeric = _central_difference(jax.jit(point), PARAMS, step=jnp.maximum(jnp.abs(PARAMS), 1.0) * 1e-6)
    assert np.all(np.isfinite(forward))
    np.testing.assert_allclose(forward, reverse, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(forward, numeric, rtol=1e-5, atol=1e-7)

    # With respect to the pixel itself as well.
    d_uv = jax.jacrev(lambda q: _camera_from_vector(PARAMS).unproject(q, jnp.asarray(1.7)))(uv)
    numeric_uv = _central_difference(
        lambda q: _camera_from_vector(PARAMS).unproject(q, 1.7), uv, jnp.full(2, 1e-4)
    )
    np.testing.assert_allclose(d_uv, numeric_uv, rtol=1e-6, atol=1e-10)


def test_project_derivatives_agree():
    points = jnp.array([[0.1, -0.2, 1.5], [0.0, 0.0, 2.0]])
    forward = jax.jacfwd(lambda p: _camera_from_vector(p).project(points))(PARAMS)
    reverse = jax.jacrev(lambda p: _camera_from_vector(p).project(points))(PARAMS)
    numeric = _central_difference(
        lambda p: _camera_from_vector(p).project(points), PARAMS, jnp.maximum(jnp.abs(PARAMS), 1.0) * 1e-6
    )
    np.testing.assert_allclose(forward, reverse, rtol=1e-12)
    np.testing.assert_allclose(forward, numeric, rtol=1e-6, atol=1e-6)


def test_methods_jit_and_vmap_over_cameras():
    cameras = jax.vmap(lambda f: Camera(f, f, 640.0, 480.0, 1280, 960, dist=DIST5))(jnp.array([700.0, 800.0]))
    uv = jnp.array([[10.0, 20.0], [1000.0, 900.0]])
    points = jax.jit(jax.vmap(lambda c: c.unproject(uv, jnp.ones(2))))(cameras)
    assert points.shape == (2, 2, 3)
    back = jax.vmap(lambda c, p: c.project(p))(cameras, points)
    np.testing.assert_allclose(back, jnp.broadcast_to(uv, (2, 2, 2)), atol=1e-9)


def test_rays_are_unit_and_point_through_pixels():
    camera = Camera.from_opencv(K, DIST5, 1280, 960)
    grid = camera.pixel_grid()[::97, ::113]
    rays = camera.rays(grid)
    np.testing.assert_allclose(jnp.linalg.norm(rays, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(camera.project(rays * 3.0), grid, atol=1e-9)


def test_projector_lens_shift_helpers():
    projector = Projector.from_throw_ratio(1280, 800, throw_ratio=1.3, lens_shift=(0.0, 0.55))
    assert float(projector.cy) > 800  # principal point beyond the bottom edge
    np.testing.assert_allclose(projector.lens_shift, [0.0, 0.55], atol=1e-12)
    np.testing.assert_allclose(projector.throw_ratio, 1.3)
    # Light from the top row leaves upward (negative y) relative to the optical axis: an image thrown
    # above the axis, as a table-top projector does.
    assert float(projector.rays(jnp.array([640.0, 0.0]))[1]) < 0
    assert float(projector.rays(jnp.array([640.0, 799.0]))[1]) < 0


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Camera.from_opencv(np.eye(2), None, 640, 480), "3x3"),
        (lambda: Camera.from_opencv([[500, 0, 320], [0, 500, 240], [0, 1, 1]], None, 640, 480), "K"),
        (lambda: Camera(500.0, np.nan, 320.0, 240.0, 640, 480), "fy"),
        (lambda: Camera(-500.0, 500.0, 320.0, 240.0, 640, 480), "positive"),
        (lambda: Camera(500.0, 500.0, 320.0, 240.0, 640, 480, dist=[0.1, 0.2, 0.3]), "coefficients"),
        (lambda: Camera(500.0, 500.0, 320.0, 240.0, 0, 480), "size"),
        (lambda: Camera(500.0, 500.0, 320.0, 240.0, 640, 480, dist=[np.inf, 0, 0, 0, 0]), "dist"),
    ],
)
def test_invalid_parameters_are_rejected(make, message):
    with pytest.raises(InvalidModelError, match=message):
        make()


def test_wrong_shapes_are_rejected():
    camera = Camera(500.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(ValueError, match=r"points: expected shape \(\.\.\., 3\)"):
        camera.project(jnp.ones((4, 2)))
    with pytest.raises(ValueError, match="uv"):
        camera.unproject(jnp.ones((4, 3)), jnp.ones(4))
    with pytest.raises(ValueError, match="depth"):
        camera.unproject(jnp.ones((4, 2)), jnp.ones(5))


@pytest.mark.parametrize("dist", [DIST5, DIST8], ids=["plumb_bob", "rational"])
def test_closed_form_distortion_jacobian_equals_autodiff(dist):
    from diffprocam.models._distortion import _distortion_jacobian, distort_normalized

    xy = jnp.asarray(np.random.default_rng(6).uniform(-0.8, 0.8, (20, 2)))
    auto = jax.vmap(jax.jacfwd(lambda p: distort_normalized(p, jnp.asarray(dist))))(xy)
    a, b, c, d = _distortion_jacobian(xy, jnp.asarray(dist))
    np.testing.assert_allclose(
        jnp.stack([jnp.stack([a, b], -1), jnp.stack([c, d], -1)], -2), auto, atol=1e-12
    )
