"""RoomAlive ensemble import: our rig reproduces RoomAlive's own projection chain, and real files make sense."""

import json

import cv2
import numpy as np
import pytest

from diffprocam.io import FileFormatError, load

NS = 'xmlns="http://schemas.datacontract.org/2004/07/RoomAliveToolkit"'
ARRAYS = 'xmlns:d="http://schemas.microsoft.com/2003/10/Serialization/Arrays"'


def by_column(name, matrix):
    columns = "".join(
        "<d:ArrayOfdouble>"
        + "".join(f"<d:double>{float(v)!r}</d:double>" for v in column)
        + "</d:ArrayOfdouble>"
        for column in np.asarray(matrix, dtype=float).T
    )
    return f"<{name}><ValuesByColumn {ARRAYS}>{columns}</ValuesByColumn></{name}>"


def pose(rvec, t):
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=float))[0]
    T[:3, 3] = t
    return T


# RoomAlive-convention parameters (x left, y up frames; its own pixel conventions)
K_DEPTH = np.array([[366.58, 0, 255.3], [0, 366.6, 222.2], [0, 0, 1]])
K_DEPTH_DIST = np.array([[0.0587], [-0.1662]])
K_PROJ = np.array([[961.1, 0, 650.7], [0, 955.4, 773.4], [0, 0, 1]])
K_PROJ_DIST = np.array([[0.01], [-0.02]])
CAMERA_POSE = pose([0.1, -0.2, 0.05], [0.3, -0.1, 0.2])
PROJECTOR_POSE = pose([0.4, 0.1, -0.03], [0.1, 0.05, 0.25])


def ensemble_xml(camera_pose=CAMERA_POSE, k_depth=K_DEPTH):
    camera = (
        "<ProjectorCameraEnsemble.Camera><calibration>"
        + by_column("colorCameraMatrix", np.eye(3))
        + by_column("depthCameraMatrix", k_depth)
        + by_column("depthLensDistortion", K_DEPTH_DIST)
        + "</calibration><name>kinect0</name>"
        + by_column("pose", camera_pose)
        + "</ProjectorCameraEnsemble.Camera>"
    )
    projector = (
        "<ProjectorCameraEnsemble.Projector>"
        + by_column("cameraMatrix", K_PROJ)
        + "<height>720</height>"
        + by_column("lensDistortion", K_PROJ_DIST)
        + "<name>p0</name>"
        + by_column("pose", PROJECTOR_POSE)
        + "<width>1280</width></ProjectorCameraEnsemble.Projector>"
    )
    return (
        f'<?xml version="1.0" encoding="utf-8"?><ProjectorCameraEnsemble {NS}>'
        f"<cameras>{camera}</cameras><name>test</name><projectors>{projector}</projectors></ProjectorCameraEnsemble>"
    )


def roomalive_project(K, k, points):
    """RoomAlive's CameraMath.Project: pinhole with two radial terms."""
    xp, yp = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    r2 = xp * xp + yp * yp
    d = 1 + k[0] * r2 + k[1] * r2 * r2
    return np.stack([K[0, 0] * xp * d + K[0, 2], K[1, 1] * yp * d + K[1, 2]], axis=-1)


def test_import_reproduces_roomalive_projection(tmp_path):
    path = tmp_path / "ensemble.xml"
    path.write_text(ensemble_xml())
    rig = load(path)
    rng = np.random.default_rng(0)
    p_ra = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-0.8, 0.8, 200), rng.uniform(1.0, 4.0, 200)])

    # RoomAlive: depth camera point -> world -> projector; projector pixel (W - u, H - v) (CalibrateProjectorGroups)
    p_world = p_ra @ CAMERA_POSE[:3, :3].T + CAMERA_POSE[:3, 3]
    T_proj_world = np.linalg.inv(PROJECTOR_POSE)
    p_proj = p_world @ T_proj_world[:3, :3].T + T_proj_world[:3, 3]
    keep = p_proj[:, 2] > 0.5
    uv = roomalive_project(K_PROJ, K_PROJ_DIST.ravel(), p_proj[keep])
    expected_projector = np.column_stack([1280 - uv[:, 0], 720 - uv[:, 1]])
    # RoomAlive: depth frame pixel (X, H - Y) = Project(depth model) (Kinect2Calibration); flipped frame: W - 1 - X
    uv = roomalive_project(K_DEPTH, K_DEPTH_DIST.ravel(), p_ra)
    expected_depth = np.column_stack([512 - 1 - uv[:, 0], 424 - uv[:, 1]])

    p_ours = p_ra * np.array([-1.0, -1.0, 1.0])  # x left, y up -> x right, y down
    ours_projector = np.asarray(rig.rig.projector_pixel_of_camera_point(p_ours[keep]))
    np.testing.assert_allclose(ours_projector, expected_projector, atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.asarray(rig.camera.project(p_ours)), expected_depth, atol=1e-9, rtol=0)
    assert (rig.camera.width, rig.camera.height, rig.projector.width, rig.projector.height) == (
        512,
        424,
        1280,
        720,
    )
    assert rig.extra["roomalive"]["kinect"] == "kinect0"


def test_real_ensembles_put_left_and_right_where_they_belong(shared_data):
    """calibration3x3: the projector named 'left' lies left of (x < 0) the centre Kinect, 'right' to the right."""
    path = shared_data / "RoomAliveToolkit/calibration3x3/ensemble.xml"
    for projector, sign in (("left", -1), ("right", +1)):
        rig = load(path, kinect="center", projector=projector)
        centre_in_camera = np.asarray(rig.T_projector_camera.inverse().t)
        assert np.sign(centre_in_camera[0]) == sign and abs(centre_in_camera[0]) > 0.3
        axis_in_camera = np.asarray(rig.T_projector_camera.R)[2]  # projector z axis seen from the camera
        assert np.sign(axis_in_camera[0]) == sign
        assert (
            0.5 < float(rig.projector.lens_shift[1]) < 0.7
        )  # principal point below the image: throws upward
    office = load(shared_data / "RoomAliveToolkit/calibration1x1/officeTest.xml")
    assert float(office.projector.cy) == pytest.approx(720 - 773.42061856274393, abs=1e-12)
    assert float(office.camera.fx) == 366.58111130396549
    baseline = np.linalg.norm(np.asarray(office.T_projector_camera.t))
    assert 0.05 < baseline < 0.2  # Kinect sitting on the projector


def test_bad_ensembles(tmp_path):
    path = tmp_path / "ensemble.xml"
    path.write_text(ensemble_xml())
    with pytest.raises(FileFormatError, match="no projector named 'p9'"):
        load(path, projector="p9")
    path.write_text(ensemble_xml(k_depth=np.eye(2)))
    with pytest.raises(FileFormatError, match=r"depthCameraMatrix: expected a finite 3x3 matrix, got 2x2"):
        load(path)
    bad_pose = CAMERA_POSE.copy()
    bad_pose[:3, :3] *= 2
    path.write_text(ensemble_xml(camera_pose=bad_pose))
    with pytest.raises(FileFormatError, match="rotation"):
        load(path)
    path.write_text(ensemble_xml()[:-60])
    with pytest.raises(FileFormatError, match="not valid XML"):
        load(path)
    path.write_text(ensemble_xml().replace("<width>1280</width>", ""))
    with pytest.raises(FileFormatError, match=r"projectors\[p0\]\.width: missing"):
        load(path)


def test_info_says_which_pair_and_that_the_camera_is_the_mirrored_depth_camera(shared_data, capsys):
    from diffprocam.cli import main

    path = shared_data / "RoomAliveToolkit/calibration3x3/ensemble.xml"
    rig = load(path, kinect="center", projector="right")
    assert rig.extra["roomalive"]["kinect"] == "center" and rig.extra["roomalive"]["projector"] == "right"
    assert "mirrored left-right" in rig.extra["roomalive"]["camera_note"]
    assert main(["info", str(path), "--kinect", "center", "--projector-name", "right"]) == 0
    text = capsys.readouterr().out
    assert ("RoomAlive pair: Kinect 'center' + projector 'right'; the camera is the Kinect depth camera mirrored "
            "left-right (use depth[:, ::-1])") in text  # fmt: skip
    assert main(["info", str(path), "--json"]) == 0  # default: the first of each
    summary = json.loads(capsys.readouterr().out)
    assert summary["roomalive"]["kinect"] == "center" and summary["roomalive"]["projector"] == "left"
