"""``diffprocam calibrate camera`` end to end: chessboard on OpenCV's samples, ChArUco on rendered views."""

import json
import os

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.io import Calibration, load


def test_chessboard_images_to_calibration_file(shared_data, tmp_path, capsys):
    out, plot = tmp_path / "camera.json", tmp_path / "coverage.png"
    pattern = str(shared_data / "opencv" / "samples" / "data" / "left*.jpg")
    code = main(
        [
            "calibrate",
            "camera",
            "--images",
            pattern,
            "--board",
            "9x6",
            "--square",
            "0.025",
            "--out",
            str(out),
            "--plot",
            str(plot),
            "--json",
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert "[13/13]" in captured.err and "outlier view" in captured.err and "left02.jpg" in captured.err
    assert summary["rms_px"] == pytest.approx(0.4088, abs=0.002)
    assert [os.path.basename(v) for v in summary["outlier_views"]] == ["left02.jpg"]
    calibration = load(out)
    assert isinstance(calibration, Calibration)
    assert float(calibration.camera.fx) == pytest.approx(536.07, abs=0.2)
    assert set(calibration.std) == {"fx", "fy", "cx", "cy", "dist"} and len(calibration.std["dist"]) == 5
    assert len(calibration.views) == 13 and sum(v["outlier"] for v in calibration.views) == 1
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _charuco_views(folder, n_views=6):
    """Perspective renderings of a 5×7 ChArUco board (40 mm squares, 30 mm markers) at 640×480."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
    board = cv2.aruco.CharucoBoard((5, 7), 0.04, 0.03, dictionary)
    ppm = 2500  # board image pixels per metre
    texture = board.generateImage((int(5 * 0.04 * ppm), int(7 * 0.04 * ppm)), marginSize=0)
    K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(1)
    board_centre = np.array([0.1, 0.14, 0.0])
    for i in range(n_views):
        R = cv2.Rodrigues(rng.uniform(-0.35, 0.35, 3))[0]
        t = np.array([0.0, 0.0, 0.75]) - R @ board_centre
        # Texture pixel (x, y) is board point ((x + 0.5)/ppm, (y + 0.5)/ppm, 0) in OpenCV's pixel-centre convention.
        A = np.array([[1 / ppm, 0, 0.5 / ppm], [0, 1 / ppm, 0.5 / ppm], [0, 0, 1]])
        H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
        view = cv2.warpPerspective(texture, H, (640, 480), flags=cv2.INTER_AREA, borderValue=255)
        cv2.imwrite(str(folder / f"view{i:02d}.png"), view)
    return K


def test_charuco_views_calibrate(tmp_path, capsys):
    K = _charuco_views(tmp_path)
    out = tmp_path / "camera.json"
    code = main(
        [
            "calibrate",
            "camera",
            "--images",
            str(tmp_path / "view*.png"),
            "--board",
            "charuco:5x7",
            "--square",
            "0.04",
            "--marker",
            "0.03",
            "--dictionary",
            "DICT_5X5_100",
            "--out",
            str(out),
            "--zero-tangent",
            "--fix-k3",
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["views"] >= 5
    assert summary["rms_px"] < 0.5
    assert summary["K"][0][0] == pytest.approx(K[0, 0], rel=0.02)


def test_user_errors_exit_2(tmp_path, capsys):
    assert (
        main(
            [
                "calibrate",
                "camera",
                "--images",
                str(tmp_path / "none*.jpg"),
                "--board",
                "9x6",
                "--square",
                "0.025",
                "--out",
                str(tmp_path / "c.json"),
            ]
        )
        == 2
    )
    assert "matches no files" in capsys.readouterr().err
    with pytest.raises(SystemExit) as error:
        main(
            [
                "calibrate",
                "camera",
                "--images",
                "x",
                "--board",
                "nine",
                "--square",
                "0.025",
                "--out",
                "c.json",
            ]
        )
    assert error.value.code == 2
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((48, 64), 255, np.uint8))
    assert (
        main(
            [
                "calibrate",
                "camera",
                "--images",
                str(tmp_path / "blank.png"),
                "--board",
                "9x6",
                "--square",
                "0.025",
                "--out",
                str(tmp_path / "c.json"),
            ]
        )
        == 2
    )
    assert "found in 0 of 1 images" in capsys.readouterr().err
