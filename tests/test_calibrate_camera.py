"""Camera calibration against OpenCV on its own sample images, and against the truth on synthetic views."""

import json

import cv2
import numpy as np
import pytest

from bench.bench_calibrate import IMAGE_SIZE, TRUE_DIST, TRUE_K, board_points, synthetic_views
from diffprocam.fit import (
    CameraModelOptions,
    DegenerateViewsError,
    HuberLoss,
    calibrate_camera,
)
from diffprocam.fit._camera_calibration import board_homographies
from diffprocam.fit._zhang import intrinsics_from_homographies, pose_from_homography

SQUARE = 0.025


@pytest.fixture(scope="module")
def opencv_corners(shared_data):
    """OpenCV's left*.jpg corners (9×6) and OpenCV's results from exactly those corners."""
    fixture = json.loads((shared_data / "opencv" / "derived_corners_9x6.json").read_text())
    assert fixture["pattern_inner_corners"] == [9, 6]
    images = [np.asarray(v, dtype=np.float64) for v in fixture["left"].values()]
    objects = [board_points(9, 6, SQUARE)] * len(images)
    reference = fixture["reference_results_from_these_corners"]["left_calibrateCamera_default"]
    return images, objects, tuple(fixture["image_size_wh"]), reference, list(fixture["left"])


@pytest.fixture(scope="module")
def opencv_fit(opencv_corners):
    images, objects, size, _, _ = opencv_corners
    return calibrate_camera(images, objects, size)


def test_rms_and_focal_length_equal_opencv_optimum(opencv_corners, opencv_fit):
    *_, reference, _ = opencv_corners
    assert opencv_fit.solver.converged
    assert opencv_fit.rms == pytest.approx(0.4088, abs=0.002)
    assert opencv_fit.rms == pytest.approx(reference["rms"], abs=1e-5)
    K_ref = np.asarray(reference["K"])
    assert abs(float(opencv_fit.camera.fx) - K_ref[0, 0]) < 0.2
    assert abs(float(opencv_fit.camera.fy) - K_ref[1, 1]) < 0.2
    np.testing.assert_allclose(np.asarray(opencv_fit.camera.K), K_ref, atol=0.01)
    np.testing.assert_allclose(np.asarray(opencv_fit.camera.dist), reference["dist_k1k2p1p2k3"], atol=1e-4)


def test_standard_deviations_and_view_errors_match_calibrate_camera_extended(opencv_corners, opencv_fit):
    images, objects, size, _, _ = opencv_corners
    rms, K, dist, rvecs, tvecs, std_intr, std_extr, view_errors = cv2.calibrateCameraExtended(
        [o.astype(np.float32) for o in objects], [i.astype(np.float32) for i in images], size, None, None
    )
    ours = np.array([opencv_fit.std[k] for k in ("fx", "fy", "cx", "cy")] + opencv_fit.std["dist"])
    np.testing.assert_allclose(ours, std_intr.ravel()[:9], rtol=0.01)
    np.testing.assert_allclose(opencv_fit.pose_std, std_extr.reshape(-1, 6), rtol=0.01)
    np.testing.assert_allclose(opencv_fit.view_rms, view_errors.ravel(), rtol=1e-3)
    np.testing.assert_allclose(
        opencv_fit.T_camera_board.rvec(), np.stack([r.ravel() for r in rvecs]), atol=1e-4
    )


def test_outlier_view_is_named(opencv_corners, opencv_fit):
    *_, names = opencv_corners
    median = np.median(opencv_fit.view_rms)
    assert [names[i] for i in opencv_fit.outlier_views] == ["left02.jpg"]
    assert opencv_fit.view_rms[opencv_fit.outlier_views[0]] > 3 * median


def test_zhang_and_planar_pnp_on_exact_views():
    """Closed form on noise-free, distortion-free views recovers K and the poses exactly."""
    images, objects = synthetic_views(6, noise_px=0.0, seed=3, dist=np.zeros(5))
    Hs = board_homographies(images, objects)
    K = intrinsics_from_homographies(Hs, *IMAGE_SIZE)
    np.testing.assert_allclose(K, TRUE_K, atol=1e-6)
    R, t = pose_from_homography(K, Hs)
    for i in range(len(images)):
        ok, rvec, tvec = cv2.solvePnP(objects[i], images[i], TRUE_K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        np.testing.assert_allclose(R[i], cv2.Rodrigues(rvec)[0], atol=1e-7)
        np.testing.assert_allclose(t[i], tvec.ravel(), atol=1e-8)
    K_centre = intrinsics_from_homographies(Hs[:2], *IMAGE_SIZE)
    assert K_centre[0, 2] == pytest.approx((IMAGE_SIZE[0] - 1) / 2)
    assert K_centre[0, 0] == pytest.approx(TRUE_K[0, 0], rel=0.02)


OPTION_CASES = {
    "default": (CameraModelOptions(), 0),
    "rational": (CameraModelOptions(rational=True), cv2.CALIB_RATIONAL_MODEL),
    "fix_k3_zero_tangent": (
        CameraModelOptions(fix_k3=True, zero_tangent=True),
        cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    ),
    "fix_aspect": (CameraModelOptions(fix_aspect=True, aspect_ratio=1.0), cv2.CALIB_FIX_ASPECT_RATIO),
    "fix_principal_point": (CameraModelOptions(fix_principal_point=True), cv2.CALIB_FIX_PRINCIPAL_POINT),
}


@pytest.mark.parametrize("case", OPTION_CASES)
def test_model_options_match_opencv_flags(case):
    options, flags = OPTION_CASES[case]
    images, objects = synthetic_views(14, seed=11)
    fit = calibrate_camera(images, objects, IMAGE_SIZE, options)
    assert fit.solver.converged, fit.solver.reason
    rms, K, dist, *_ = cv2.calibrateCamera(
        [o.astype(np.float32) for o in objects],
        [i.astype(np.float32) for i in images],
        IMAGE_SIZE,
        np.eye(3) if flags & cv2.CALIB_FIX_ASPECT_RATIO else None,  # OpenCV reads fx/fy = 1 from it
        None,
        flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15),
    )
    assert fit.rms <= rms + 1e-6
    assert fit.rms == pytest.approx(rms, abs=1e-4)
    np.testing.assert_allclose(np.asarray(fit.camera.K), K, atol=0.05)
    assert abs(float(fit.camera.fx) - TRUE_K[0, 0]) < 3.0
    n = options.n_dist
    assert fit.camera.dist.shape == (n,)
    if options.zero_tangent:
        assert np.all(np.asarray(fit.camera.dist)[[2, 3, 4]] == 0.0)
        assert fit.std["dist"][2] == 0.0
    if options.fix_aspect:
        assert float(fit.camera.fx) == pytest.approx(float(fit.camera.fy), abs=1e-12)
    if options.fix_principal_point:
        assert float(fit.camera.cx) == (IMAGE_SIZE[0] - 1) / 2 and fit.std["cx"] == 0.0
    if case == "default":
        np.testing.assert_allclose(np.asarray(fit.camera.dist), TRUE_DIST, atol=0.05)


def test_opencv_corner_shape_and_bad_input():
    images, objects = synthetic_views(3, seed=5)
    fit = calibrate_camera([i.reshape(-1, 1, 2) for i in images], objects, IMAGE_SIZE)
    assert fit.residuals.shape == (3, 54, 2)
    with pytest.raises(ValueError, match="at least 2 views"):
        calibrate_camera(images[:1], objects[:1], IMAGE_SIZE)
    with pytest.raises(ValueError, match="Z = 0"):
        calibrate_camera(images, [o + [0, 0, 0.01 * k] for k, o in enumerate(objects)], IMAGE_SIZE)
    with pytest.raises(ValueError, match="collinear"):
        line = objects[0].copy()
        line[:, 1] = 0.0
        calibrate_camera(images, [line] * 3, IMAGE_SIZE)
    with pytest.raises(ValueError, match="finite"):
        bad = [i.copy() for i in images]
        bad[1][3, 0] = np.nan
        calibrate_camera(bad, objects, IMAGE_SIZE)
    with pytest.raises(DegenerateViewsError, match="tilt"):
        flat = [board_points() * 1000 + [100, 100, 0]] * 2
        calibrate_camera([f[:, :2] for f in flat], [board_points()] * 2, IMAGE_SIZE)


def test_robust_loss_and_outlier_view_on_corrupted_corners():
    """Five gross corner errors in one view: flagged as the outlier view; Huber keeps fx near the truth."""
    images, objects = synthetic_views(14, seed=11)
    images[4] = images[4].copy()
    images[4][[3, 10, 20, 33, 47]] += [
        [25.0, -18.0],
        [-30.0, 12.0],
        [22.0, 25.0],
        [-15.0, -28.0],
        [27.0, 9.0],
    ]
    plain = calibrate_camera(images, objects, IMAGE_SIZE)
    robust = calibrate_camera(images, objects, IMAGE_SIZE, loss=HuberLoss(1.0))
    assert plain.outlier_views == [4]
    assert robust.solver.converged
    assert abs(float(robust.camera.fx) - TRUE_K[0, 0]) < 0.5 * abs(float(plain.camera.fx) - TRUE_K[0, 0])
    assert abs(float(robust.camera.fx) - TRUE_K[0, 0]) < 3.0
