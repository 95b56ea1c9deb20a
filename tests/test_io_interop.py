"""OpenCV FileStorage and ROS camera_info: cross-checked against cv2.FileStorage and real files."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam.io import Calibration, FileFormatError, load, save
from diffprocam.models import Camera, Projector, RigidTransform

CAMERA = Camera(
    535.9157339616320,
    536.25,
    342.28315473308373,
    235.57082909788173,
    640,
    480,
    dist=[-0.26637260909660682, -0.038588898922304653, 0.0017831947042852964, -2.8122e-4, 0.2384],
)
RATIONAL = Camera(
    1200.5, 1199.75, 955.1, 541.3, 1920, 1080, dist=[0.1, -0.02, 1e-4, 2e-4, 0.003, 0.05, -0.01, 0.002]
)


def assert_same(a: Camera, b: Camera):
    assert (a.width, a.height) == (b.width, b.height)
    np.testing.assert_array_equal(np.asarray(a.K), np.asarray(b.K))
    np.testing.assert_array_equal(np.asarray(a.dist), np.asarray(b.dist))


@pytest.mark.parametrize("camera", [CAMERA, RATIONAL])
@pytest.mark.parametrize("name, to", [("camera.yml", "opencv-yaml"), ("camera.xml", "opencv-xml")])
def test_our_opencv_export_reads_back_in_cv2_filestorage(tmp_path, camera, name, to):
    path = tmp_path / name
    save(Calibration(camera, rms_px={"camera": 0.25}), path)
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(storage.getNode("camera_matrix").mat(), np.asarray(camera.K))
    np.testing.assert_array_equal(
        storage.getNode("distortion_coefficients").mat().ravel(), np.asarray(camera.dist)
    )
    assert storage.getNode("distortion_coefficients").mat().shape == (
        camera.dist.shape[0],
        1,
    )  # as the sample
    assert storage.getNode("image_width").real() == camera.width
    assert storage.getNode("image_height").real() == camera.height
    assert storage.getNode("avg_reprojection_error").real() == 0.25
    storage.release()
    loaded = load(path)
    assert_same(loaded.camera, camera)
    assert loaded.rms_px == {"camera": 0.25}


@st.composite
def cameras(draw):
    number = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False, allow_subnormal=False)
    n = draw(st.sampled_from([5, 8]))
    return Camera(
        draw(st.floats(1e-3, 1e6)),
        draw(st.floats(1e-3, 1e6)),
        draw(number),
        draw(number),
        draw(st.integers(1, 65536)),
        draw(st.integers(1, 65536)),
        dist=draw(st.lists(st.floats(-1, 1, allow_subnormal=False), min_size=n, max_size=n)),
        skew=draw(st.sampled_from([0.0, 0.5])),
    )


@settings(max_examples=30, deadline=None)
@given(camera=cameras(), to=st.sampled_from(["opencv-yaml", "opencv-xml", "ros"]))
def test_every_camera_survives_opencv_and_ros_exactly(tmp_path_factory, camera, to):
    path = tmp_path_factory.mktemp("interop") / ("camera.xml" if to == "opencv-xml" else "camera.yaml")
    save(camera, path, to=to)
    assert_same(load(path).camera, camera)


@pytest.mark.parametrize("ext", ["yml", "xml", "yaml"])
@pytest.mark.parametrize(
    "k_key, d_key, size",
    [
        ("camera_matrix", "distortion_coefficients", "width_height"),
        ("cameraMatrix", "distCoeffs", "imageSize"),
        ("M1", "D1", "imageSize"),
        ("K", "D", "width_height"),
    ],
)
def test_files_opencv_writes_are_read(tmp_path, ext, k_key, d_key, size):
    path = tmp_path / f"calib.{ext}"
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    storage.write("calibration_time", "Mon Dec 14 2026")
    if size == "width_height":
        storage.write("image_width", 640)
        storage.write("image_height", 480)
    else:
        storage.write("imageSize", (640, 480))  # cv::Size is written as [width, height]
    storage.write(k_key, np.asarray(CAMERA.K))
    storage.write(d_key, np.asarray(CAMERA.dist).reshape(1, 5))
    storage.write("rms", 0.3)
    storage.release()
    loaded = load(path)
    assert_same(loaded.camera, CAMERA)
    assert loaded.rms_px == {"camera": 0.3}
    assert loaded.extra == {"opencv": {"calibration_time": "Mon Dec 14 2026"}}


def test_opencv_sample_result(shared_data):
    """OpenCV's own calibration sample output (samples/data/left_intrinsics.yml)."""
    loaded = load(shared_data / "opencv/samples/data/left_intrinsics.yml")
    camera = loaded.camera
    assert (camera.width, camera.height) == (640, 480)
    assert float(camera.fx) == 5.3591573396163199e02 and float(camera.cy) == 2.3557082909788173e02
    assert float(camera.dist[0]) == -2.6637260909660682e-01 and camera.dist.shape == (5,)
    assert loaded.rms_px == {"camera": 3.9259098975581364e-01}
    assert len(loaded.views) == 13 and loaded.views[1]["rms_px"] == pytest.approx(1.18204820)
    assert loaded.extra["opencv"]["board_width"] == 9 and loaded.extra["opencv"]["nframes"] == 13


def test_procam_calibration_result(shared_data):
    """procam-calibration's result: camera, projector and cv2.stereoCalibrate's R, T (mm) as T_projector_camera."""
    path = shared_data / "procam-calibration/sample_data/calibration_result.xml"
    with pytest.raises(FileFormatError, match="proj_int: .*projector_size"):
        load(path)
    with pytest.raises(FileFormatError, match="translation: .*translation_unit"):
        load(path, projector_size=(1024, 768))
    rig = load(path, projector_size=(1024, 768), translation_unit="mm")
    assert (rig.camera.width, rig.camera.height) == (1280, 1024)  # img_shape is numpy's (rows, cols)
    assert float(rig.camera.fx) == 3.4523929068729908e03 and float(rig.projector.cy) == 1.3578282322407788e03
    assert isinstance(rig.projector, Projector) and (rig.projector.width, rig.projector.height) == (1024, 768)
    np.testing.assert_allclose(
        np.asarray(rig.T_projector_camera.t),
        [0.085737214348908466, -0.63045718819563251, -0.10084398390544085],
        rtol=1e-15,
    )
    assert float(rig.T_projector_camera.R[1, 2]) == 7.8740920161649047e-02  # 'roration' row-major, as written
    assert rig.rms_px == {"stereo": 8.5657309970713724e-01}


def test_opencv_files_with_bad_content(tmp_path):
    cases = {
        "no_k.yml": ("%YAML:1.0\nimage_width: 640\nimage_height: 480\n", "camera_matrix: missing"),
        "bad_k.yml": (
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
            "   rows: 2\n   cols: 2\n   dt: d\n   data: [1., 0., 0., 1.]\n",
            "camera_matrix: expected a 3x3 matrix, got 2x2",
        ),
        "nan.yml": (
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
            "   rows: 3\n   cols: 3\n   dt: d\n   data: [.nan, 0., 1., 0., 1., 1., 0., 0., 1.]\n",
            "camera_matrix: expected finite numbers",
        ),
        "short.yml": (
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [1., 0.]\n",
            "camera_matrix: malformed matrix",
        ),
        "no_size.yml": (
            "%YAML:1.0\ncameraMatrix: [1., 0., 1., 0., 1., 1., 0., 0., 1.]\n",
            "image_width: missing",
        ),
        "truncated.xml": (
            '<?xml version="1.0"?>\n<opencv_storage><camera_matrix type_id="opencv-matrix"><rows>',
            "not a valid OpenCV",
        ),
    }
    for name, (text, message) in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(FileFormatError, match=message):
            load(tmp_path / name)
    (tmp_path / "dist14.yml").write_text(
        "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: [500., 0., 320., 0., 500., 240., 0., 0., 1.]\n"
        "distCoeffs: [" + ", ".join(["0."] * 14) + "]\n"
    )
    with pytest.raises(FileFormatError, match="distCoeffs: expected 4, 5 or 8 .* got 14"):
        load(tmp_path / "dist14.yml")


# --- ROS camera_info ---------------------------------------------------------------------------------------

HAND_WRITTEN = """\
# written by hand in the style of camera_calibration_parsers, with the variants in the wild
image_width: 1280
image_height: 1024
camera_name: 'basler ace #2'   # a quoted name with a hash in it
camera_matrix:
  rows: 3
  cols: 3
  data: [1402.52081, 0, 639.38214,
         0, 1401.95203, 510.17334,
         0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.3312
  - 0.1451
  - 0.00041
  - -0.00082
  - 0.0
rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
projection_matrix:
  rows: 3
  cols: 4
  data: [1320.4, 0, 640.1, 0, 0, 1350.2, 512.3, 0, 0, 0, 1, 0]
"""


def test_hand_written_ros_camera_info(tmp_path):
    path = tmp_path / "basler.yaml"
    path.write_text(HAND_WRITTEN)
    loaded = load(path)
    camera = loaded.camera
    assert (camera.width, camera.height) == (1280, 1024)
    np.testing.assert_array_equal(
        np.asarray(camera.K), [[1402.52081, 0, 639.38214], [0, 1401.95203, 510.17334], [0, 0, 1]]
    )
    np.testing.assert_array_equal(np.asarray(camera.dist), [-0.3312, 0.1451, 0.00041, -0.00082, 0.0])
    assert loaded.extra["ros"]["camera_name"] == "basler ace #2"
    assert loaded.extra["ros"]["projection_matrix"][1] == [0, 1350.2, 512.3, 0]


@pytest.mark.parametrize("camera", [CAMERA, RATIONAL])
def test_ros_camera_info_round_trip(tmp_path, camera):
    path = tmp_path / "camera.yaml"
    save(camera, path, to="ros")
    text = path.read_text()
    assert ("rational_polynomial" if camera.dist.shape[0] == 8 else "plumb_bob") in text
    loaded = load(path)
    assert_same(loaded.camera, camera)
    P = np.array(loaded.extra["ros"]["projection_matrix"])
    np.testing.assert_array_equal(P[:, :3], np.asarray(camera.K))


def test_ros_export_of_a_rig_needs_a_device(tmp_path):
    projector = Projector.from_throw_ratio(1280, 800, 1.1)
    rig = Calibration(CAMERA, projector, RigidTransform.identity())
    with pytest.raises(ValueError, match="device"):
        save(rig, tmp_path / "x.yaml", to="ros")
    save(rig, tmp_path / "projector.yaml", to="ros", device="projector")
    assert_same(load(tmp_path / "projector.yaml").camera, projector)
    assert "camera_name: projector" in (tmp_path / "projector.yaml").read_text()
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.parametrize(
    "change, message",
    [
        (
            ("distortion_model: plumb_bob", "distortion_model: equidistant"),
            "distortion_model: expected one of",
        ),
        (("  cols: 5", "  cols: 8"), "distortion_coefficients: expected rows: 1, cols: 0|4|5"),
        (("image_width: 1280", "image_width: wide"), "image_width: expected an integer"),
        (("image_height: 1024\n", ""), "image_height: missing"),
        (("0, 0, 1]\n", "0, 0\n"), "unterminated"),
        (("  - 0.0\n", "  - .nan\n"), "distortion_coefficients.data: expected a list of 5 finite numbers"),
        (("  rows: 1\n", "\trows: 1\n"), "tabs"),
        (("camera_matrix:\n", "camera_matrix:\n      oops: 1\n"), "unexpected indentation"),
    ],
)
def test_bad_ros_files(tmp_path, change, message):
    path = tmp_path / "bad.yaml"
    assert change[0] in HAND_WRITTEN
    path.write_text(HAND_WRITTEN.replace(change[0], change[1], 1))
    with pytest.raises(FileFormatError, match=message):
        load(path)


def test_procam_calibration_camera_config(shared_data):
    loaded = load(shared_data / "procam-calibration/camera_config.json")
    assert (loaded.camera.width, loaded.camera.height) == (1280, 960)
    assert (
        float(loaded.camera.fx) == 7.4428131657550921e02 and float(loaded.camera.cy) == 4.7302271766788994e02
    )
    assert float(loaded.camera.dist[4]) == 4.5958660060315654e-02


def test_unrelated_keys_of_any_shape_do_not_break_reading(tmp_path):
    path = tmp_path / "camera.yml"
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    storage.write("image_width", 640)
    storage.write("image_height", 480)
    storage.write("camera_matrix", np.asarray(CAMERA.K))
    storage.startWriteStruct("image_names", cv2.FILE_NODE_SEQ)
    storage.write("", "left01.jpg")
    storage.endWriteStruct()
    storage.startWriteStruct("board", cv2.FILE_NODE_MAP)
    storage.write("kind", "chessboard")
    storage.endWriteStruct()
    storage.release()
    loaded = load(path)
    np.testing.assert_array_equal(np.asarray(loaded.camera.K), np.asarray(CAMERA.K))
    np.testing.assert_array_equal(np.asarray(loaded.camera.dist), np.zeros(5))
