"""Trifocal estimation (diffprocam.fit._trifocal): exact recovery and the maximum-likelihood residual."""

import numpy as np
import pytest

from diffprocam.fit import _trifocal as tri
from diffprocam.models._trifocal import transfer_point, trifocal_from_cameras
from experiments.trifocal_scene import cube_scene  # noqa: E402


def _same_up_to_scale(T, T_true):
    T, T_true = np.ravel(T), np.ravel(T_true)
    T_true = T_true / np.linalg.norm(T_true)
    return min(np.abs(T - T_true).max(), np.abs(T + T_true).max())


@pytest.mark.parametrize("method", tri.TRIFOCAL_METHODS)
def test_exact_recovery_from_seven_points(method):
    P_true, _, x, _ = cube_scene(n=7, sigma=0.0, seed=3)
    fit = tri.fit_trifocal(*x, method=method, robust=False)
    assert _same_up_to_scale(fit.T, trifocal_from_cameras(*P_true)) < 1e-9
    assert fit.rms_px < 1e-6
    # a new point, not used in the fit, transfers exactly to view 3
    _, _, x_new, _ = cube_scene(n=7, sigma=0.0, seed=4)
    x3, valid = transfer_point(fit.T, x_new[0], x_new[1])
    assert bool(np.all(valid)) and np.abs(x3 - x_new[2]).max() < 1e-6


def test_public_estimators_agree_with_fit_trifocal():
    _, _, _, x = cube_scene(n=7, sigma=0.5, seed=5)
    T_lin = tri.fit_trifocal_linear(*x)
    T_alg, P_alg = tri.fit_trifocal_algebraic(*x)
    T_gold, P_gold, X_gold = tri.fit_trifocal_gold_standard(*x)
    assert np.allclose(T_lin, tri.fit_trifocal(*x, method="linear", robust=False).T)
    assert np.allclose(T_alg, tri.fit_trifocal(*x, method="algebraic", robust=False).T)
    assert np.allclose(P_gold, tri.fit_trifocal(*x, method="gold", robust=False).P)
    assert X_gold.shape == (7, 4) and P_alg.shape == (3, 3, 4)
    assert np.array_equal(P_gold[0], np.hstack([np.eye(3), np.zeros((3, 1))]))


def test_gold_standard_reaches_the_maximum_likelihood_residual():
    """f = 2500 px, 1800×1200, cameras 1.4 m from a 40 cm cube, 20 points, σ = 1 px.

    Expected ML residual, per-point 2-D RMS: 6n measurements, 18 + 3n parameters, so
    E[Σ‖r‖²] = σ²(6n − 18 − 3n) over 3n image points: σ·sqrt(2(1 − (18 + 3n)/(6n))) = 0.837 px.
    """
    n, sigma, trials = 20, 1.0, 30
    ml = sigma * np.sqrt(2.0 * (1.0 - (18 + 3 * n) / (6 * n)))
    rms = {m: [] for m in tri.TRIFOCAL_METHODS}
    truth = []
    for seed in range(trials):
        P_true, _, _, x = cube_scene(n=n, sigma=sigma, seed=seed)
        for method in rms:
            rms[method].append(tri.fit_trifocal(*x, method=method, robust=False).rms_px)
        residuals, _ = tri.trifocal_reprojection_residuals(P_true, *x)
        truth.append(np.sqrt(np.mean(np.asarray(residuals) ** 2)))
    gold, algebraic, linear = (np.mean(rms[m]) for m in ("gold", "algebraic", "linear"))
    assert abs(gold / ml - 1.0) < 0.05
    assert gold <= algebraic < 1.3 * ml
    assert algebraic < linear
    # the ML fit never does worse than the true cameras (which fit 18 fewer parameters)
    assert np.all(np.asarray(rms["gold"]) <= np.asarray(truth) + 1e-9)
    assert abs(np.mean(truth) / (sigma * np.sqrt(2 * (1 - 3 * n / (6 * n)))) - 1.0) < 0.05


def test_input_errors():
    _, _, _, x = cube_scene(n=7, sigma=0.5, seed=0)
    with pytest.raises(ValueError, match="at least 7"):
        tri.fit_trifocal(*(xi[:6] for xi in x))
    with pytest.raises(ValueError, match="method"):
        tri.fit_trifocal(*x, method="bundle")
    with pytest.raises(ValueError, match="same number"):
        tri.fit_trifocal(x[0], x[1], x[2][:-1])
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        tri.fit_trifocal(x[0], x[1], np.zeros((7, 3)))
