"""ofxKinectProjectorToolkit calibrations import as diffprocam.direct/1: our DirectMatrix reproduces the
toolkit's own chain (depth pixel → its depth source's world point → ``getProjectedPoint`` → the
calibration app's ``ofMap`` to the projector framebuffer) on the two shipped real files."""

import json

import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.io import (
    Calibration,
    DirectCalibration,
    FileFormatError,
    load,
    read_ofx_kinect_projector,
    save,
)
from diffprocam.models import Camera, DirectMatrix

PROJECTOR = (1280, 800)  # PROJECTOR_RESOLUTION_X/Y of the toolkit's README example
INTRINSICS = (580.0, 581.5, 320.0, 240.0)  # libfreenect's cx, cy; a Kinect v1's focal length


def toolkit_projection(coefficients, uv, depth_m, world):
    """The toolkit's chain in its own terms: world point (mm) as ofxKinect (libfreenect's
    camera_to_world) or OpenNI (projectiveToWorld, y up) makes it, getProjectedPoint's 11-coefficient
    DLT, then ofMap(p, 0, 1, 0, W) to framebuffer positions (pixel edges; −½ to our pixel centres)."""
    fx, fy, cx, cy = INTRINSICS
    x = np.asarray(coefficients)
    Z = 1000.0 * depth_m
    X = (uv[:, 0] - cx) * Z / fx
    Y = (uv[:, 1] - cy) * Z / fy * (-1.0 if world == "openni" else 1.0)
    a = x[0] * X + x[1] * Y + x[2] * Z + x[3]
    b = x[4] * X + x[5] * Y + x[6] * Z + x[7]
    c = x[8] * X + x[9] * Y + x[10] * Z + 1
    return np.stack([a / c * PROJECTOR[0] - 0.5, b / c * PROJECTOR[1] - 0.5], axis=-1)


@pytest.fixture(params=[("calibration_ofxkinect.xml", "ofxkinect"), ("calibration_openni.xml", "openni")],
                ids=["ofxkinect", "openni"])  # fmt: skip
def toolkit_file(request, shared_data):
    name, world = request.param
    return shared_data / "ofxKinectProjectorToolkit" / name, world


def test_direct_matrix_reproduces_the_toolkit_to_1e_9_px(toolkit_file):
    path, world = toolkit_file
    record = load(path, projector_size=PROJECTOR, depth_camera=INTRINSICS, depth_world=world)
    assert (
        isinstance(record, DirectCalibration)
        and (record.projector_width, record.projector_height) == PROJECTOR
    )
    coefficients = record.extra["ofxKinectProjectorToolkit"]["coefficients"]
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [639, 479], size=(500, 2))
    depth = rng.uniform(0.5, 4.0, size=500)  # a Kinect v1's range
    ours = np.asarray(DirectMatrix(record.M, *PROJECTOR)(uv, depth))
    np.testing.assert_allclose(ours, toolkit_projection(coefficients, uv, depth, world), rtol=0, atol=1e-9)
    assert np.all(np.asarray(DirectMatrix(record.M, *PROJECTOR).projector_depth(uv, depth)) > 0)
    assert abs(np.linalg.norm(record.M) - 1) < 1e-12
    # the centre of the depth image at 2 m lands inside the projector (the shipped rigs face the same way)
    centre = np.asarray(DirectMatrix(record.M, *PROJECTOR)(np.array([[320.0, 240.0]]), np.array([2.0])))[0]
    assert 0 < centre[0] < PROJECTOR[0] and 0 < centre[1] < PROJECTOR[1]


def test_convert_with_a_depth_camera_file_writes_direct_json(shared_data, tmp_path, capsys):
    source = shared_data / "ofxKinectProjectorToolkit" / "calibration_ofxkinect.xml"
    save(Calibration(Camera(*INTRINSICS, 640, 480)), tmp_path / "kinect.json")
    out = tmp_path / "direct.json"
    assert main(["convert", str(source), str(out), "--projector", "1280x800", "--depth-camera",
                 str(tmp_path / "kinect.json")]) == 0  # fmt: skip
    assert json.loads(out.read_text())["format"] == "diffprocam.direct/1"
    direct = load(out)
    numbers = read_ofx_kinect_projector(source, projector_size=PROJECTOR, depth_camera=INTRINSICS)
    np.testing.assert_allclose(direct.M, numbers.M, rtol=0, atol=1e-15)
    capsys.readouterr()
    assert main(["info", str(source), "--projector", "1280x800", "--depth-camera", "580,581.5,320,240"]) == 0
    assert "direct depth->projector matrix" in capsys.readouterr().out


def test_missing_options_and_bad_files_say_what_to_do(shared_data, tmp_path, capsys):
    source = shared_data / "ofxKinectProjectorToolkit" / "calibration_ofxkinect.xml"
    assert main(["info", str(source), "--projector", "1280x800"]) == 2
    assert "--depth-camera FILE|fx,fy,cx,cy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["info", str(source), "--depth-camera", "580,580,320"])
    bad = tmp_path / "calibration.xml"
    bad.write_text(source.read_text().replace("<COEFF7>0.508587</COEFF7>", "<COEFF7>n/a</COEFF7>"))
    with pytest.raises(FileFormatError, match="COEFF7"):
        load(bad, projector_size=PROJECTOR, depth_camera=INTRINSICS)
    bad.write_text(source.read_text().replace("<COEFF10>-0.00595299</COEFF10>", ""))
    with pytest.raises(FileFormatError, match="COEFF10.*missing"):
        load(bad, projector_size=PROJECTOR, depth_camera=INTRINSICS)
    with pytest.raises(ValueError, match="world"):
        load(source, projector_size=PROJECTOR, depth_camera=INTRINSICS, depth_world="kinect2")
