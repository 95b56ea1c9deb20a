"""``diffprocam simulate`` and ``diffprocam patterns`` end to end, checked by OpenCV's own pipeline.

The capture set is calibrated exactly as an OpenCV user would: ``findChessboardCorners`` +
``cornerSubPix`` on the white image for the camera; Gray decoding and a local homography around each
corner (Moreno & Taubin 2012) for the projector's corners; ``calibrateCamera`` for each device and
``stereoCalibrate`` with fixed intrinsics for the pose. If our conventions (pixel centres, board frame,
``T_projector_camera``, distortion order, Gray bit order) differed from OpenCV's, this would not land
on ``truth.json``.
"""

import json

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.io import load
from diffprocam.structured_light import decode_gray
from experiments.error_models_images import moreno_taubin_projector_corners

SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)


@pytest.fixture(scope="module")
def capture_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture")
    assert (
        main(["simulate", "procam", "--out", str(out), "--views", "6", "--seed", "0", "--scale", "0.5"]) == 0
    )
    return out


def test_simulated_capture_calibrates_to_truth_with_opencv(capture_dir):
    capture, truth = load(capture_dir), load(capture_dir / "truth.json")
    assert len(capture.views) == 6 and len(truth.views) == 6
    nx, ny = capture.board["inner_corners"]
    objp = np.zeros((nx * ny, 3), np.float32)
    objp[:, :2] = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2) * capture.board["square_m"]
    white = next(e.file for e in capture.patterns.images if e.role == "white")
    objects, camera_points, projector_points = [], [], []
    for view in capture.views:
        images = np.stack(
            [
                cv2.imread(str(capture.image_path(capture_dir, view, e)), cv2.IMREAD_GRAYSCALE)
                for e in capture.patterns.images
            ]
        )
        image = cv2.imread(str(capture_dir / view / white), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(image, (nx, ny))
        assert found, view
        corners = cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), SUBPIX).reshape(-1, 2)
        decoded = decode_gray(images, capture.patterns)
        projector_map = np.stack([np.asarray(decoded.u), np.asarray(decoded.v)], -1)
        found, kept = moreno_taubin_projector_corners(corners, projector_map, np.asarray(decoded.valid), 12)
        objects.append(objp[kept])
        camera_points.append(corners[kept].astype(np.float32))
        projector_points.append(found.astype(np.float32))
    cam, proj = truth.camera, truth.projector
    rms_c, Kc, dc, _, _ = cv2.calibrateCamera(
        objects, camera_points, cam.size, None, None, flags=cv2.CALIB_FIX_K3
    )
    rms_p, Kp, dp, _, _ = cv2.calibrateCamera(
        objects, projector_points, proj.size, None, None, flags=cv2.CALIB_FIX_K3
    )
    rms_s, *_, R, t, _, _ = cv2.stereoCalibrate(
        objects, camera_points, projector_points, Kc, dc, Kp, dp, cam.size, flags=cv2.CALIB_FIX_INTRINSIC
    )
    K_c, K_p = np.asarray(cam.K), np.asarray(proj.K)
    R_true, t_true = np.asarray(truth.T_projector_camera.R), np.asarray(truth.T_projector_camera.t)
    print(
        f"rms camera {rms_c:.3f} projector {rms_p:.3f} stereo {rms_s:.3f} px; "
        f"fx error camera {100 * (Kc[0, 0] / K_c[0, 0] - 1):+.2f}% projector {100 * (Kp[0, 0] / K_p[0, 0] - 1):+.2f}%; "
        f"t error {1000 * np.linalg.norm(t.ravel() - t_true):.2f} mm; "
        f"R error {np.degrees(np.linalg.norm(cv2.Rodrigues(R @ R_true.T)[0])):.3f} deg"
    )
    assert rms_c < 0.2 and rms_p < 0.3
    np.testing.assert_allclose(np.diag(Kc)[:2], np.diag(K_c)[:2], rtol=0.01)
    np.testing.assert_allclose(np.diag(Kp)[:2], np.diag(K_p)[:2], rtol=0.01)
    np.testing.assert_allclose(Kc[:2, 2], K_c[:2, 2], atol=6.0)
    np.testing.assert_allclose(Kp[:2, 2], K_p[:2, 2], atol=8.0)
    assert np.linalg.norm(t.ravel() - t_true) < 0.006
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(R @ R_true.T)[0])) < 0.5


def test_capture_layout_and_truth(capture_dir):
    manifest = json.loads((capture_dir / "capture.json").read_text())
    assert manifest["format"] == "diffprocam.capture/1"
    assert manifest["projector"] == {"width": 640, "height": 400}
    for view in manifest["views"]:
        for entry in manifest["patterns"]["images"]:
            assert (capture_dir / view / entry["file"]).is_file()
    truth = load(capture_dir / "truth.json")
    T = np.asarray(truth.views[0]["T_camera_board"])
    assert T.shape == (4, 4) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_patterns_cli_and_rendering_a_user_manifest(tmp_path, capsys):
    patterns = tmp_path / "patterns"
    assert (
        main(["patterns", "graycode", "--projector", "64x40", "--out", str(patterns), "--no-complements"])
        == 0
    )
    manifest = load(patterns / "patterns.json")
    assert len(manifest.images) == 2 + 6 + 6
    images = np.stack([cv2.imread(str(patterns / e.file), cv2.IMREAD_GRAYSCALE) for e in manifest.images])
    decoded = decode_gray(images, manifest)
    assert np.array_equal(np.asarray(decoded.u), np.tile(np.arange(64), (40, 1)))
    # A manifest drawn for another projector size is refused with one clear line.
    code = main(
        ["simulate", "procam", "--out", str(tmp_path / "c"), "--views", "1", "--patterns", str(patterns)]
    )
    assert code == 2 and "64x40" in capsys.readouterr().err


def test_simulate_rgbd_writes_a_depth_sequence(tmp_path):
    out = tmp_path / "seq"
    assert (
        main(["simulate", "rgbd", "--out", str(out), "--frames", "2", "--scale", "0.2", "--seed", "1"]) == 0
    )
    depth = cv2.imread(str(out / "depth" / "000001.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (85, 102) and 500 < np.median(depth[depth > 0]) < 4500
    colour = cv2.imread(str(out / "colour" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert colour.shape == (216, 384, 3)
    assert cv2.imread(str(out / "registered" / "000000.png")).shape == (85, 102, 3)
    truth = load(out / "truth.json")
    assert truth.camera.width == 102 and truth.projector is not None
