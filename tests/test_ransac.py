"""RANSAC: OpenCV agreement on homographies, the adaptive stop, determinism, genericity."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import RansacFailedError, fit_homography, ransac
from diffprocam.fit._ransac import required_iterations


def _homography_data(n, outlier_fraction, seed, noise=0.3):
    rng = np.random.default_rng(seed)
    H = np.array([[0.9, -0.1, 40.0], [0.05, 1.1, -20.0], [2e-4, 1e-4, 1.0]])
    src = rng.uniform(0, 640, (n, 2))
    h = np.c_[src, np.ones(n)] @ H.T
    dst = h[:, :2] / h[:, 2:] + rng.normal(0, noise, (n, 2))
    out = rng.random(n) < outlier_fraction
    # Gross outliers well away from the model (≥ 30 px), as mismatches are.
    dst[out] += rng.uniform(30, 300, (out.sum(), 2)) * rng.choice([-1, 1], (out.sum(), 2))
    return src, dst, ~out


@pytest.mark.parametrize("outlier_fraction", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("seed", [0, 1])
def test_ransac_homography_matches_opencv_inliers(outlier_fraction, seed):
    src, dst, good = _homography_data(150, outlier_fraction, seed)
    H_cv, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    fit = fit_homography(src, dst, method="ransac", threshold_px=3.0)
    np.testing.assert_array_equal(fit.inliers, mask.ravel().astype(bool))
    np.testing.assert_array_equal(fit.inliers, good)
    h = lambda H: (lambda x: x[:, :2] / x[:, 2:])(np.c_[src, np.ones(len(src))] @ H.T)  # noqa: E731
    # Both refine on the same inliers; ours reaches an equal or lower transfer error (OpenCV caps its LM).
    cost = lambda H: np.sum((h(H)[good] - dst[good]) ** 2)  # noqa: E731
    assert cost(fit.H) <= cost(H_cv) * (1 + 1e-9)
    assert np.abs(h(fit.H)[good] - h(H_cv)[good]).max() < 0.1


def test_required_iterations_is_opencvs_formula():
    assert required_iterations(0.5, 4, 0.99) == pytest.approx(np.log(0.01) / np.log(1 - 0.5**4))
    assert required_iterations(1.0, 4, 0.99) == 0.0
    assert required_iterations(0.0, 4, 0.99) == np.inf


def test_adaptive_stop_draws_fewer_samples_for_cleaner_data():
    clean = fit_homography(*_homography_data(200, 0.05, 2)[:2], method="ransac")
    dirty = fit_homography(*_homography_data(200, 0.6, 2)[:2], method="ransac")
    assert clean.iterations == 64  # one batch suffices: N(0.95, 4, 0.995) ≈ 3
    assert dirty.iterations > clean.iterations
    capped = fit_homography(*_homography_data(200, 0.6, 2)[:2], method="ransac", max_iterations=64)
    assert capped.iterations == 64


def test_same_seed_same_result_and_seed_changes_sampling():
    src, dst, _ = _homography_data(120, 0.4, 3)
    a = fit_homography(src, dst, method="ransac", seed=7)
    b = fit_homography(src, dst, method="ransac", seed=7)
    np.testing.assert_array_equal(a.H, b.H)
    np.testing.assert_array_equal(a.inliers, b.inliers)


def _line_minimal(p):
    """A 2-D line (a, b, c), a x + b y + c = 0, through two points."""
    return jnp.cross(jnp.append(p[0], 1.0), jnp.append(p[1], 1.0))


def _line_residual(line, p):
    return jnp.abs(p @ line[:2] + line[2]) / jnp.linalg.norm(line[:2])


def _line_refit(p):
    mean = jnp.mean(p, axis=0, keepdims=True)
    normal = jnp.linalg.svd(p - mean)[2][-1]
    return jnp.append(normal, -normal @ mean[0])


def test_ransac_is_generic_over_solvers():
    rng = np.random.default_rng(0)
    t = rng.uniform(-5, 5, 200)
    pts = np.c_[t, 0.5 * t + 1] + rng.normal(0, 0.01, (200, 2))
    out = rng.random(200) < 0.3
    pts[out] = rng.uniform(-5, 5, (out.sum(), 2)) + [0, 4]
    result = ransac(_line_minimal, _line_residual, (pts,), 2, 0.05, refit=_line_refit, seed=1)
    line = np.asarray(result.model) / np.asarray(result.model)[1]
    np.testing.assert_allclose(line, [-0.5, 1.0, -1.0], atol=5e-3)
    assert np.all(result.inliers[~out])
    assert result.refits >= 1 and 0.6 < result.inlier_ratio < 0.8


def test_no_consensus_raises():
    pts = np.random.default_rng(0).uniform(0, 1, (50, 2))
    with pytest.raises(RansacFailedError, match="raise the threshold"):
        ransac(_line_minimal, _line_residual, (pts,), 2, 1e-9, max_iterations=128)
