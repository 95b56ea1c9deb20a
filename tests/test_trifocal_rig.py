"""Stereo pair + projector calibration through the trifocal tensor, and spotlighting (paper §III, §IV-C)."""

import numpy as np
import pytest

from diffprocam.fit._trifocal_rig import Ellipse, calibrate_trifocal_rig, fit_ellipse, spotlight_ellipse
from diffprocam.models._trifocal import transfer_point
from experiments.trifocal_scene import RIG_SIZES, board_points, procam_rig, project  # noqa: E402


def _relative(Rt_a, Rt_b):
    """``T_a_b`` from world→a and world→b ``[R | t]``."""
    R = Rt_a[:, :3] @ Rt_b[:, :3].T
    return R, Rt_a[:, 3] - R @ Rt_b[:, 3]


def _angle_deg(R):
    return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def rig():
    """Projected checkerboard corners on four boards (20 points, σ = 0.1 px), calibrated."""
    K, Rt = procam_rig()
    rng = np.random.default_rng(0)
    X = board_points(20, rng, K, Rt, RIG_SIZES)
    P = np.einsum("vab,vbc->vac", K, Rt)
    x = project(P, X) + 0.1 * rng.standard_normal((3, 20, 2))
    baseline = np.linalg.norm(Rt[0, :, :3].T @ Rt[0, :, 3] - Rt[1, :, :3].T @ Rt[1, :, 3])
    return K, Rt, P, calibrate_trifocal_rig(*x, K, baseline_m=baseline)


def test_calibration_recovers_the_metric_rig(rig):
    K, Rt, _, calibrated = rig
    for view, estimate in ((1, calibrated.T_view2_view1), (2, calibrated.T_view3_view1)):
        R_true, t_true = _relative(Rt[view], Rt[0])
        assert _angle_deg(np.asarray(estimate.R) @ R_true.T) < 0.2
        assert np.linalg.norm(np.asarray(estimate.t) - t_true) < 0.005  # metres (t ≈ 6 and 9 cm)
    assert calibrated.rms_px < 0.15
    assert calibrated.rms_px >= calibrated.projective.rms_px - 1e-9  # metric model: fewer parameters


def test_spotlight_point_and_ellipse_land_on_the_object(rig):
    K, Rt, P, calibrated = rig
    # a disc of radius 5 cm, 1.1 m in front of the projector, tilted 20° about the vertical
    centre = np.array([0.05, -0.2, 1.1])
    a = np.radians(20)
    e1, e2 = np.array([np.cos(a), 0.0, np.sin(a)]), np.array([0.0, 1.0, 0.0])
    phi = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    rim = centre + 0.05 * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    contours = project(P, rim)
    # the centre: matched points in the two cameras -> projector pixel
    c = project(P, centre[None])[:, 0]
    c3, valid = transfer_point(calibrated.T, c[0], c[1])
    assert bool(valid) and np.linalg.norm(np.asarray(c3) - c[2]) < 1.0
    spot = spotlight_ellipse(calibrated.T, contours[0], contours[1])
    truth = fit_ellipse(contours[2])
    assert np.linalg.norm(np.asarray(spot.centre - truth.centre)) < 1.5  # px, of an ~80 px ellipse
    assert np.allclose(np.asarray(spot.semi_axes), np.asarray(truth.semi_axes), rtol=0.01)
    assert abs(float(spot.angle - truth.angle)) < np.radians(1.0)
    polygon = np.asarray(spot.polygon(32))
    assert polygon.shape == (32, 2)
    # the spotlight covers the object's projector image: most of the true rim lies inside it
    d = (contours[2] - np.asarray(spot.centre)) @ np.array(
        [[np.cos(spot.angle), -np.sin(spot.angle)], [np.sin(spot.angle), np.cos(spot.angle)]]
    )
    inside = (d[:, 0] / spot.semi_axes[0]) ** 2 + (d[:, 1] / spot.semi_axes[1]) ** 2 <= 1.05
    assert inside.mean() > 0.9


def test_ellipse_features_and_errors():
    e = Ellipse(np.array([10.0, 20.0]), np.array([4.0, 2.0]), np.asarray(np.pi / 2))
    assert np.allclose(e.features(), [[10, 20], [10, 24], [10, 16], [8, 20], [12, 20]])
    fitted = fit_ellipse(np.asarray(e.polygon(50)))
    assert np.allclose(fitted.centre, e.centre, atol=1e-3) and np.allclose(
        fitted.semi_axes, [4, 2], atol=1e-3
    )
    with pytest.raises(ValueError, match="at least 5"):
        fit_ellipse(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="K: expected"):
        calibrate_trifocal_rig(np.zeros((7, 2)), np.zeros((7, 2)), np.zeros((7, 2)), np.eye(3))
