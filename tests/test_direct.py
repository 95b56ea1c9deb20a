"""The direct depth→projector matrix on a simulated Kinect-like rig; the DirectMatrix model."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from direct_rig import PROJECTOR, sample, truth

from diffprocam.fit import direct_matrix_dlt, direct_matrix_two_subset, fit_direct_matrix
from diffprocam.models import DirectMatrix

SIZE = (1280, 800)


@pytest.fixture(scope="module")
def rig():
    return sample(400, seed=0), truth(2000, seed=1)


def _held_out_error(model, held_out):
    uv, d, p = held_out
    m = model if isinstance(model, DirectMatrix) else DirectMatrix(model, *SIZE)
    return float(np.mean(np.linalg.norm(np.asarray(m(jnp.asarray(uv), jnp.asarray(d))) - p, axis=1)))


def test_kinect_like_rig_accuracy(rig, capsys):
    """Mean projector error on 2000 held-out noise-free points (400 noisy correspondences, 10 % outliers).

    The paper's algebraic DLT (raw coordinates) without outlier handling is hundreds of pixels off;
    given only the true inliers it is limited by the projector distortion no 3×4 matrix can express;
    RANSAC + LM reaches the same level from the contaminated data; the radial term removes the rest.
    """
    c, held_out = rig
    good = c.inlier
    numbers = {
        "paper DLT (raw), all points": _held_out_error(
            direct_matrix_dlt(c.uv_c, c.depth, c.uv_p, normalize=False), held_out
        ),
        "normalised DLT, all points": _held_out_error(direct_matrix_dlt(c.uv_c, c.depth, c.uv_p), held_out),
        "paper DLT (raw), true inliers": _held_out_error(
            direct_matrix_dlt(c.uv_c[good], c.depth[good], c.uv_p[good], normalize=False), held_out
        ),
        "two-subset (Leung), true inliers": _held_out_error(
            direct_matrix_two_subset(c.uv_c[good], c.depth[good], c.uv_p[good]), held_out
        ),
        "affine, true inliers": _held_out_error(
            fit_direct_matrix(
                c.uv_c[good], c.depth[good], c.uv_p[good], SIZE, model="affine", robust=False
            ).model,
            held_out,
        ),
    }
    fits = {
        model: fit_direct_matrix(c.uv_c, c.depth, c.uv_p, SIZE, model=model, threshold_px=thr)
        for model, thr in (("direct", 4.0), ("direct+distortion", 4.0), ("affine", 60.0))
    }
    for model, fit in fits.items():
        numbers[f"fit_direct_matrix {model} (RANSAC + LM)"] = _held_out_error(fit.model, held_out)
    with capsys.disabled():
        print("\nmean projector error on held-out true points [px]:")
        for name, value in numbers.items():
            print(f"  {name:45s} {value:8.3f}")
        for model, fit in fits.items():
            agree = np.mean(fit.inliers == good)
            print(
                f"  {model}: {fit.inliers.sum()} inliers ({agree:.1%} agree with truth), rms {fit.rms_px:.3f} px"
            )
    assert numbers["paper DLT (raw), all points"] > 100.0
    assert numbers["fit_direct_matrix direct (RANSAC + LM)"] <= 2.0
    assert numbers["fit_direct_matrix direct (RANSAC + LM)"] < numbers["paper DLT (raw), true inliers"]
    assert numbers["fit_direct_matrix direct+distortion (RANSAC + LM)"] <= 1.0
    assert numbers["affine, true inliers"] > 10 * numbers["fit_direct_matrix direct (RANSAC + LM)"]
    # The radial term lands near the true lens: centre near the principal point (on the bottom edge).
    center = np.asarray(fits["direct+distortion"].model.center)
    assert np.linalg.norm(center - [float(PROJECTOR.cx), float(PROJECTOR.cy)]) < 60.0
    # RANSAC caught the gross outliers (its inliers may also drop a few true points at the corners).
    outliers = ~good
    assert not np.any(
        fits["direct+distortion"].inliers & outliers & (np.linalg.norm(c.uv_p - truth_of(c), axis=1) > 8)
    )


def truth_of(c):
    """Noise-free projector pixels of the correspondences' true camera points."""
    from direct_rig import CAMERA, T_PROJECTOR_CAMERA

    X = np.c_[
        (c.uv_c_true - [float(CAMERA.cx), float(CAMERA.cy)]) / float(CAMERA.fx), np.ones(len(c.depth_true))
    ]
    X = X * c.depth_true[:, None]
    return np.asarray(PROJECTOR.project(T_PROJECTOR_CAMERA.apply(jnp.asarray(X))))


def test_fit_is_deterministic(rig):
    c, _ = rig
    a = fit_direct_matrix(c.uv_c, c.depth, c.uv_p, SIZE, seed=5)
    b = fit_direct_matrix(c.uv_c, c.depth, c.uv_p, SIZE, seed=5)
    np.testing.assert_array_equal(np.asarray(a.model.M), np.asarray(b.model.M))
    np.testing.assert_array_equal(a.inliers, b.inliers)


def _model(k=(0.03, -0.01)):
    """The rig's direct matrix ``K_p [R | t] diag(K_c⁻¹, 1)`` with a radial term."""
    from direct_rig import CAMERA, T_PROJECTOR_CAMERA

    Kc_inv = np.eye(4)
    Kc_inv[:3, :3] = np.linalg.inv(np.asarray(CAMERA.K))
    M = np.asarray(PROJECTOR.K) @ np.asarray(T_PROJECTOR_CAMERA.matrix())[:3] @ Kc_inv
    return DirectMatrix(M / np.linalg.norm(M), 1280, 800, center=(640.0, 790.0), scale=700.0, k=k)


def _central_difference(f, x, h):
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x).ravel()
        e[i] = h
        e = e.reshape(x.shape)
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))).ravel() / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("wrt", ["M", "center", "k", "uv", "depth"])
def test_model_jacobians_match_finite_differences(wrt):
    model = _model()
    uv = jnp.array([[10.0, 20.0], [300.0, 200.0], [500.0, 400.0]])
    depth = jnp.array([1.0, 1.7, 2.4])

    def f(x):
        if wrt == "uv":
            return model(x, depth)
        if wrt == "depth":
            return model(uv, x)
        return eqx.tree_at(lambda m: getattr(m, wrt), model, x)(uv, depth)

    x0 = {"M": model.M, "center": model.center, "k": model.k, "uv": uv, "depth": depth}[wrt]
    J = np.asarray(jax.jacfwd(f)(x0)).reshape(6, -1)
    h = {"M": 1e-10, "center": 1e-4, "k": 1e-7, "uv": 1e-4, "depth": 1e-6}[wrt]
    J_fd = _central_difference(jax.jit(f), np.asarray(x0), h)
    np.testing.assert_allclose(J, J_fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())


def test_lm_residual_jacobian_matches_finite_differences(rig):
    """The Jacobian LM uses (normalised matrix, radial terms, centre) against central differences."""
    from diffprocam.fit._direct import _direct_residual
    from diffprocam.fit._linear import direct_points, hartley_normalization, whitening_normalization

    c, _ = rig
    uv, d, p = c.uv_c[:20], c.depth[:20], c.uv_p[:20]
    T2, T3 = hartley_normalization(p), whitening_normalization(direct_points(uv, d))
    const = jnp.asarray(np.concatenate([np.linalg.inv(T2).ravel(), T3.ravel(), [639.5, 399.5], [754.7]]))
    y0 = np.concatenate([np.random.default_rng(0).normal(size=12), [0.02, -0.01, 0.05, 0.3]])
    obs = tuple(jnp.asarray(a) for a in (uv, d, p))
    f = jax.jit(lambda y: _direct_residual(y, obs, const))
    J = np.asarray(jax.jacfwd(f)(jnp.asarray(y0))).reshape(40, 16)
    np.testing.assert_allclose(J, _central_difference(f, y0, 1e-6), rtol=1e-5, atol=1e-7 * np.abs(J).max())


def test_model_is_jittable_vmappable_and_batched():
    model = _model()
    uv = jnp.array(np.random.default_rng(0).uniform(0, 500, (4, 5, 2)))
    d = jnp.full((4, 5), 1.5)
    direct = model(uv, d)
    assert direct.shape == (4, 5, 2)
    np.testing.assert_allclose(jax.jit(lambda m, a, b: m(a, b))(model, uv, d), direct, rtol=1e-12)
    np.testing.assert_allclose(jax.vmap(model)(uv, d), direct, rtol=1e-12)
    no_distortion = DirectMatrix(model.M, 1280, 800)
    assert not no_distortion.has_distortion and no_distortion.distortion_dict() is None
    np.testing.assert_allclose(no_distortion(uv, d), model.undistorted(uv, d), rtol=1e-12)
    assert np.all(np.asarray(model.projector_depth(uv, d)) > 0)
    again = DirectMatrix.from_distortion_dict(model.M, 1280, 800, model.distortion_dict())
    np.testing.assert_allclose(again(uv, d), direct, rtol=1e-12)


def test_radial_term_equals_opencv_radial_model_about_the_principal_point():
    """With centre = principal point and scale = focal length the term is OpenCV's k1, k2."""
    P = PROJECTOR
    M = np.asarray(P.K) @ np.eye(3, 4)  # camera frame = projector frame, camera K = identity-ish
    model = DirectMatrix(
        M, 1280, 800, center=(float(P.cx), float(P.cy)), scale=float(P.fx), k=np.asarray(P.dist[:2])
    )
    X = np.random.default_rng(0).uniform([-0.5, -1.0, 1.0], [0.5, 0.0, 2.0], (50, 3))
    uv_c, d = X[:, :2] / X[:, 2:], X[:, 2]
    np.testing.assert_allclose(model(jnp.asarray(uv_c), jnp.asarray(d)), P.project(jnp.asarray(X)), atol=1e-9)


def test_from_rig_is_the_rig_and_refuses_what_it_cannot_represent(tmp_path):
    """``DirectMatrix.from_rig``: camera pixel + depth → the pixel the rig projects (radial k1, k2, k3), and
    through a ``direct/1`` file; a distorted depth camera or a tangential projector term is an error."""
    from diffprocam.io import DirectCalibration, load, save
    from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform

    camera = Camera(365.0, 364.0, 258.0, 205.0, 512, 424, skew=0.3)
    projector = Projector.from_throw_ratio(
        1280, 800, 1.2, lens_shift=(0.03, 0.45), dist=[0.04, -0.02, 0, 0, 0.01]
    )
    T = RigidTransform.from_rvec_tvec([0.05, -0.12, 0.02], [-0.25, 0.1, 0.03])
    rig = ProcamRig(camera, projector, T)
    X = np.random.default_rng(1).uniform([-0.6, -0.5, 1.0], [0.6, 0.5, 3.0], (200, 3))
    uv_c = np.asarray(camera.project(jnp.asarray(X)))
    expected = np.asarray(projector.project(T.apply(jnp.asarray(X))))
    model = DirectMatrix.from_rig(rig)
    np.testing.assert_allclose(model(jnp.asarray(uv_c), jnp.asarray(X[:, 2])), expected, atol=1e-8)
    save(DirectCalibration.from_matrix(model, rms_px=0.0), tmp_path / "direct.json")
    loaded = load(tmp_path / "direct.json")
    assert loaded.model == "direct+distortion" and loaded.distortion["k"] == pytest.approx(
        [0.04, -0.02, 0.01]
    )
    reloaded = DirectMatrix.from_distortion_dict(loaded.M, 1280, 800, loaded.distortion)
    np.testing.assert_allclose(reloaded(jnp.asarray(uv_c), jnp.asarray(X[:, 2])), expected, atol=1e-8)
    with pytest.raises(ValueError, match="undistort the depth"):
        DirectMatrix.from_rig(ProcamRig(Camera(365.0, 365.0, 258.0, 205.0, 512, 424, dist=[0.1, 0, 0, 0, 0]),
                                        projector, T))  # fmt: skip
    with pytest.raises(ValueError, match="tangential"):
        DirectMatrix.from_rig(
            ProcamRig(camera, Projector.from_throw_ratio(1280, 800, 1.2, dist=[0, 0, 1e-3, 0, 0]), T)
        )
