"""The stereo + projector rig in the simulator, calibrated through the trifocal tensor from its images.

End to end at half size (640×480 cameras, 640×400 projector): projected checkerboard on three plane
poses → OpenCV corners in both cameras → triplets → ``calibrate_trifocal_rig`` against the simulator's
poses; then a ball spotlighted through the tensor (``experiments/trifocal_rig_sim.py``, whose
full-size run is recorded in ``experiments/trifocal_rig_sim.md``). Bounds are the half-size run's
measurements with a margin (measured in brackets).
"""

import json

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.fit import _trifocal as tri
from diffprocam.io import load
from diffprocam.sim import default_stereo_procam_rig, projector_points_on_plane
from diffprocam.structured_light import checker_pattern
from experiments import trifocal_rig_sim as sim  # noqa: E402


def test_checker_corners_sit_on_pixel_corners():
    image, corners, manifest = checker_pattern(200, 150, (5, 4), square_px=20)
    assert image.shape == (150, 200) and image.dtype == np.uint8 and corners.shape == (20, 2)
    assert np.all(corners % 1 == 0.5)  # pixel centres are integers: corners fall between pixels
    for u, v in (corners + 0.5).astype(int):  # the four pixels around each corner alternate
        q = image[v - 1 : v + 1, u - 1 : u + 1].astype(int)
        assert q[0, 0] == q[1, 1] and q[0, 1] == q[1, 0] and q[0, 0] != q[0, 1]
    u0, v0 = (int(c - 0.5) for c in corners[0])
    assert image[v0, u0] == 0 and image[v0 + 1, u0 + 1] == 0 and image[v0, u0 + 1] == 255  # black outside
    assert np.allclose(corners[1] - corners[0], [20, 0]) and np.allclose(corners[5] - corners[0], [0, 20])
    entry = manifest.images[0]
    assert manifest.kind == "checker" and entry.role == "checker"
    assert np.allclose(entry.extra["corners"], corners) and entry.extra["square_px"] == 20
    # OpenCV agrees with the convention on the (slightly blurred) image itself, squares of 40 px; on
    # squares under ~25 px findChessboardCornersSB misplaces a corner or two by 0.2-0.4 px.
    image, corners, _ = checker_pattern(640, 400)
    found = sim.detect_projected_corners(cv2.GaussianBlur(image, (0, 0), 1.0))
    assert np.max(np.abs(found - corners)) < 0.05  # [0.024]
    with pytest.raises(ValueError, match="does not fit"):
        checker_pattern(200, 150, (9, 6), square_px=30)


def test_patterns_checker_command(tmp_path, capsys):
    out = tmp_path / "checker"
    assert main(["patterns", "checker", "--projector", "320x200", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["corners"] == 54 and summary["inner_corners"] == [9, 6]
    manifest = load(out / "patterns.json")
    image = cv2.imread(str(out / "checker.png"), cv2.IMREAD_GRAYSCALE)
    expected, corners, _ = checker_pattern(320, 200)
    assert np.array_equal(image, expected)
    assert np.allclose(manifest.images[0].extra["corners"], corners)
    code = main(["patterns", "checker", "--projector", "320x200", "--square", "90", "--out", str(out)])
    assert code == 2
    assert "does not fit" in capsys.readouterr().err


def test_default_rig_geometry():
    rig = default_stereo_procam_rig()
    assert float(rig.baseline_m) == pytest.approx(0.30, abs=1e-3)
    c_right = np.asarray(rig.T_right_left.inverse().t)
    c_projector = np.asarray(rig.T_projector_left.inverse().t)
    assert 0.1 < c_projector[0] < 0.2 and c_projector[1] < -0.1  # midway, above (y points down)
    assert abs(c_right[1]) < 0.01
    _, corners, _ = checker_pattern(rig.projector.width, rig.projector.height)
    T_plane = sim.sample_plane_poses(rig, corners, 1, seed=3)[0]
    X = projector_points_on_plane(rig, T_plane, jnp.asarray(corners))
    assert np.max(np.abs(np.asarray(T_plane.inverse().apply(X))[:, 2])) < 1e-9  # on the plane
    back = rig.projector.project(rig.T_projector_left.apply(X))
    assert np.max(np.abs(np.asarray(back) - corners)) < 1e-6


@pytest.fixture(scope="module")
def calibrated():
    rig = default_stereo_procam_rig(0.5)
    captures = sim.calibration_captures(rig, n_planes=3, seed=0, supersample=2)
    return rig, captures, sim.calibrate(rig, captures)


def test_calibration_from_images_recovers_the_rig(calibrated):
    rig, captures, cal = calibrated
    assert cal["planes_used"] == 3 and cal["triplets"] == 162 and cal["inliers"] == 162
    for cap in captures:  # OpenCV's corners in both simulated cameras, against the truth
        for detected, truth in zip(cap["detected"], cap["truth"], strict=True):
            error = np.linalg.norm(detected - truth, axis=1)
            assert np.sqrt(np.mean(error**2)) < 0.2 and error.max() < 0.5  # [0.11, 0.32]
    assert cal["tensor_rms_px"] < 0.1  # [0.053]
    assert cal["tensor_rms_px"] <= cal["metric_rms_px"] < 0.1  # [0.054]
    assert cal["right_rotation_deg"] < 0.06  # [0.020]
    assert cal["right_translation_mm"] < 1.5  # [0.50]
    assert cal["projector_rotation_deg"] < 0.04  # [0.009]
    assert cal["projector_translation_mm"] < 4.0  # [1.25]
    assert cal["baseline_ratio"] == pytest.approx(cal["baseline_ratio_true"], rel=0.003)  # [5e-4]


def test_fit_trifocal_command_on_the_simulated_triplets(calibrated, tmp_path):
    _, _, cal = calibrated
    csv = tmp_path / "corr.csv"
    rows = np.concatenate(list(cal["x"]), axis=1)  # x1,y1,x2,y2,x3,y3 per corner
    np.savetxt(csv, rows, delimiter=",", header="x1,y1,x2,y2,x3,y3", comments="", fmt="%.6f")
    assert main(["fit", "trifocal", str(csv), "--method", "gold", "--out", str(tmp_path / "tri.json")]) == 0
    fit = load(tmp_path / "tri.json")
    assert fit.n == 162 and fit.inliers == 162
    assert fit.rms_px == pytest.approx(cal["tensor_rms_px"], abs=2e-3)


def test_spotlight_tracks_the_ball(calibrated):
    rig, _, cal = calibrated
    frames = sim.spotlight_frames(rig, cal["rig"].T, n_frames=2, supersample=1)
    for f in frames:
        assert f["valid"]
        assert f["centroid_error_px"] < 2.0  # [0.81]
        assert f["ellipse_centre_error_px"] < 2.0  # [0.88]
        assert f["semi_axes_error"] < 0.05  # [0.024]
        assert f["iou"] > 0.92  # [0.96]
        assert f["ball_lit"] > 0.85 and f["light_on_ball"] > 0.95  # [0.95, 1.0]


def test_mismatched_corners_from_the_images_are_found_and_left_out(calibrated):
    """Triplets from the rendered images, 4 % of them mismatched (a corner paired with another corner's
    projector pixel, the kind of error a real matcher makes): the default fit sees the outliers, goes
    robust, keeps exactly the true triplets and reaches the clean fit's residual."""
    _, _, cal = calibrated
    x1, x2, x3 = (np.asarray(v, np.float64) for v in cal["x"])
    rng = np.random.default_rng(3)
    bad = rng.choice(len(x1), 7, replace=False)
    x3 = x3.copy()
    x3[bad] = x3[np.roll(bad, 1)]  # each bad triplet takes the projector pixel of another corner
    fit = tri.fit_trifocal(x1, x2, x3)
    truth = np.ones(len(x1), bool)
    truth[bad] = False
    assert fit.robust and np.array_equal(np.asarray(fit.inliers), truth)
    assert fit.rms_px == pytest.approx(cal["tensor_rms_px"], abs=5e-3)
