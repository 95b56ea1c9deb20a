"""``diffprocam info`` and ``diffprocam convert`` through ``diffprocam.cli.main``."""

import json
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.io import Calibration, DirectCalibration, TrifocalCalibration, load, save
from diffprocam.models import Camera, Projector, RigidTransform
from diffprocam.structured_light import CaptureManifest, PatternImage, PatternManifest

RVEC = np.array([0.05, -0.25, 0.02])
T = np.array([0.2, -0.03, 0.01])


@pytest.fixture
def rig_file(tmp_path):
    camera = Camera(1400.0, 1401.0, 640.0, 480.0, 1280, 960, dist=[-0.3, 0.1, 0.0, 0.0, 0.0])
    projector = Projector.from_throw_ratio(1280, 800, 1.25, lens_shift=(0.0, 0.6))
    pose = RigidTransform(cv2.Rodrigues(RVEC)[0], T)
    path = tmp_path / "rig.json"
    save(
        Calibration(camera, projector, pose, rms_px={"camera": 0.11, "projector": 0.17}, views=[{}] * 9), path
    )
    return path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info_summarises_a_rig(capsys, rig_file):
    code, out, err = run(capsys, "info", rig_file)
    assert code == 0 and err == ""
    assert "camera + projector rig" in out
    assert "1280x960  fx 1400.00  fy 1401.00  cx 640.00  cy 480.00" in out
    assert "lens shift (+0.000, +0.600) of the image size, throw ratio 1.250" in out
    assert (
        f"baseline {1000 * np.linalg.norm(T):.1f} mm, rotation {math.degrees(np.linalg.norm(RVEC)):.2f} deg"
        in out
    )
    assert "camera 0.11 px, projector 0.17 px" in out and "views: 9" in out


def test_info_json_is_machine_readable(capsys, rig_file):
    code, out, _ = run(capsys, "info", rig_file, "--json")
    summary = json.loads(out)
    assert code == 0 and summary["kind"] == "calibration"
    assert summary["T_projector_camera"]["baseline_mm"] == pytest.approx(1000 * np.linalg.norm(T), rel=1e-14)
    assert summary["T_projector_camera"]["rotation_deg"] == pytest.approx(
        math.degrees(np.linalg.norm(RVEC)), rel=1e-12
    )
    assert summary["projector"]["lens_shift"] == pytest.approx([0.0, 0.6], abs=1e-15)
    assert summary["views"] == 9 and summary["camera"]["dist"][0] == -0.3


def test_info_of_the_other_formats(capsys, tmp_path):
    save(DirectCalibration(np.eye(3, 4) / np.sqrt(3), 1280, 800, 0.4, 180, 200), tmp_path / "direct.json")
    code, out, _ = run(capsys, "info", tmp_path / "direct.json")
    assert code == 0 and "model direct, projector 1280x800" in out and "inliers: 180 of 200" in out
    save(TrifocalCalibration(np.ones((3, 3, 3)), np.ones((3, 3, 4)), 0.07, 20, 20), tmp_path / "tri.json")
    code, out, _ = run(capsys, "info", tmp_path / "tri.json")
    assert code == 0 and "trifocal" in out and "0.07 px" in out
    images = [
        PatternImage("white.png", "white"),
        PatternImage("x0.png", "gray", "x", 0),
        PatternImage("y1.png", "gray", "y", 1),
    ]
    patterns = PatternManifest("graycode", 4, 4, images)
    capture = CaptureManifest(4, 4, {"kind": "chessboard", "inner_corners": [9, 6]}, patterns, ["v0", "v1"])
    save(capture, tmp_path)
    (tmp_path / "v0").mkdir()
    for image in images:
        (tmp_path / "v0" / image.file).write_bytes(b"")
    code, out, _ = run(capsys, "info", tmp_path, "--json")
    summary = json.loads(out)
    assert (
        code == 0
        and summary["views"] == 2
        and summary["images_expected"] == 6
        and summary["images_missing"] == 3
    )
    assert summary["patterns"]["roles"] == {"white": 1, "gray": 2} and summary["patterns"]["bits"] == {
        "x": [0],
        "y": [1],
    }


def test_convert_json_opencv_ros_and_back(capsys, tmp_path, rig_file):
    code, _, err = run(capsys, "convert", rig_file, tmp_path / "camera.yml")
    assert code == 2 and "--device" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "camera.yml").exists()
    rig = load(rig_file)
    for name, extra in (("camera.yml", []), ("camera.xml", []), ("camera.yaml", ["--to", "ros"])):
        code, out, _ = run(capsys, "convert", rig_file, tmp_path / name, "--device", "camera", *extra)
        assert code == 0 and out.startswith("wrote")
        code, _, _ = run(capsys, "convert", tmp_path / name, tmp_path / f"{name}.json")
        back = load(tmp_path / f"{name}.json").camera
        np.testing.assert_array_equal(np.asarray(back.K), np.asarray(rig.camera.K))
        np.testing.assert_array_equal(np.asarray(back.dist), np.asarray(rig.camera.dist))
    code, _, _ = run(capsys, "convert", rig_file, tmp_path / "projector.xml", "--device", "projector")
    assert code == 0 and load(tmp_path / "projector.xml").camera.height == 800


def test_convert_procam_calibration_result(capsys, tmp_path, shared_data):
    source = shared_data / "procam-calibration/sample_data/calibration_result.xml"
    code, _, err = run(capsys, "convert", source, tmp_path / "rig.json")
    assert code == 2 and "--projector WxH" in err
    code, _, _ = run(
        capsys, "convert", source, tmp_path / "rig.json", "--projector", "1024x768", "--unit", "mm"
    )
    assert code == 0
    code, out, _ = run(capsys, "info", tmp_path / "rig.json")
    assert "baseline 644.2 mm" in out and "projector  1024x768" in out


def test_errors_are_one_line_with_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"format": "diffprocam.calibration/1", "camera": {"width": 64, "height": 48, "K": [[1, 0]]}}'
    )
    code, out, err = run(capsys, "info", bad)
    assert code == 2 and out == ""
    assert (
        err.strip()
        == f"diffprocam info: error: {bad}: camera.K: expected a 3x3 array of finite numbers, got 1x2"
    )
    code, _, err = run(capsys, "convert", bad, tmp_path / "out.txt")
    assert code == 2 and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "info", bad.with_name("missing.json"))
    assert code == 2 and "no such file" in err


@pytest.mark.parametrize("command", ["info", "convert"])
def test_help_has_an_example(capsys, command):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    assert f"diffprocam {command} " in capsys.readouterr().out.split("examples:")[1]


def test_bad_projector_size_is_a_usage_error(capsys, rig_file):
    with pytest.raises(SystemExit) as info:
        main(["info", str(rig_file), "--projector", "big"])
    assert info.value.code == 2 and "WIDTHxHEIGHT" in capsys.readouterr().err


def test_roomalive_options_and_misplaced_options(capsys, tmp_path, shared_data, rig_file):
    source = shared_data / "RoomAliveToolkit/calibration3x3/ensemble.xml"
    code, out, _ = run(capsys, "info", source, "--kinect", "center", "--projector-name", "right", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["camera"]["width"] == 512 and summary["projector"]["height"] == 720
    code, _, err = run(capsys, "info", rig_file, "--kinect", "center")
    assert code == 2 and "--kinect do not apply" in err


def test_info_and_convert_never_import_jax(tmp_path, rig_file):
    """Reading, summarising and converting a file is NumPy work: a fresh process runs ``info`` on every
    kind of file and ``convert`` between them without JAX (or equinox) in ``sys.modules``; what it prints
    matches the numbers the files hold."""
    save(DirectCalibration(np.eye(3, 4) / np.sqrt(3), 1280, 800, 0.4, 180, 200), tmp_path / "direct.json")
    save(TrifocalCalibration(np.ones((3, 3, 3)), np.ones((3, 3, 4)), 0.07, 20, 20), tmp_path / "tri.json")
    patterns = PatternManifest("graycode", 4, 4, [PatternImage("white.png", "white")])
    save(CaptureManifest(4, 4, {"kind": "chessboard", "inner_corners": [9, 6]}, patterns, ["v0"]), tmp_path)
    commands = [
        ["convert", rig_file, tmp_path / "camera.yml", "--device", "camera"],
        ["convert", rig_file, tmp_path / "projector.yaml", "--device", "projector", "--to", "ros"],
        ["convert", tmp_path / "projector.yaml", tmp_path / "projector.json"],
        ["info", "--json", rig_file],
        *[["info", tmp_path / name] for name in ("camera.yml", "projector.json", "direct.json", "tri.json")],
        ["info", tmp_path],
    ]
    code = (
        "import json, sys\nfrom diffprocam.cli import main\n"
        f"codes = [main(argv) for argv in {[[str(a) for a in c] for c in commands]!r}]\n"
        "heavy = [m for m in ('jax', 'equinox', 'jaxlib') if m in sys.modules]\n"
        "print(json.dumps({'codes': codes, 'heavy': heavy}))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    *printed, result = done.stdout.strip().splitlines()
    result = json.loads(result)
    assert result == {"codes": [0] * len(commands), "heavy": []}, done.stderr
    summary = json.loads("\n".join(printed[3 : printed.index("}", 3) + 1]))
    assert summary["camera"]["fx"] == 1400.0 and summary["projector"]["lens_shift"] == pytest.approx(
        [0.0, 0.6]
    )
    assert summary["T_projector_camera"]["rotation_deg"] == pytest.approx(math.degrees(np.linalg.norm(RVEC)))
    projector = load(tmp_path / "projector.json").camera_parameters
    original = load(rig_file).projector_parameters
    np.testing.assert_array_equal(projector.K, original.K)
    np.testing.assert_array_equal(projector.dist, original.dist)
