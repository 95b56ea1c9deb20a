"""Station poses from ArUco markers (the paper's §2.4 and eq. 4) on rendered views of a known pose.

The marker (``cv2.aruco.generateImageMarker``) is printed on a plane at a known ``T_camera_marker`` and
rendered by a 1280×960 pinhole camera: the plane's homography ``K [r1 r2 t]`` on a 4× supersampled
image, averaged down (anti-aliased edges, as a real sensor integrates). The pose must come back within
2 mm and 0.5°.
"""

import cv2
import numpy as np
import pytest

from diffprocam.models import Camera, RigidTransform
from diffprocam.perceive import UiLayout, station_in_robot, station_pose

CAMERA = Camera(1050.0, 1048.0, 639.5, 479.5, 1280, 960)
SIDE = 0.08  # metres: the black square of the printed marker


def _render(T_camera_marker: np.ndarray, marker_id: int = 7, supersample: int = 4) -> np.ndarray:
    cells = 6  # 4x4 bits + the black border; the printed white margin around it is one cell
    px = 60 * cells
    marker = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), marker_id, px
    )
    margin = px // cells
    sheet = cv2.copyMakeBorder(marker, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)
    metres_per_px = SIDE / px
    # sheet pixel (i, j) centre → marker-frame point (x right, y down, origin at the marker's centre)
    S = np.array([[metres_per_px, 0, (0.5 - margin - px / 2) * metres_per_px],
                  [0, metres_per_px, (0.5 - margin - px / 2) * metres_per_px], [0, 0, 1]])  # fmt: skip
    s = supersample
    K = np.asarray(CAMERA.K, float)
    K_hi = np.diag([s, s, 1.0]) @ K
    K_hi[:2, 2] = (K[:2, 2] + 0.5) * s - 0.5
    R, t = T_camera_marker[:3, :3], T_camera_marker[:3, 3]
    H = K_hi @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
    hi = cv2.warpPerspective(sheet, H, (CAMERA.width * s, CAMERA.height * s), flags=cv2.INTER_LINEAR,
                             borderValue=200)  # fmt: skip
    return cv2.resize(hi, (CAMERA.width, CAMERA.height), interpolation=cv2.INTER_AREA)


def _pose(rvec, t) -> np.ndarray:
    return np.asarray(RigidTransform.from_rvec_tvec(np.asarray(rvec, float), np.asarray(t, float)).matrix())


@pytest.mark.parametrize(
    "rvec, t",
    [
        ([0.0, 0.0, 0.1], [0.02, -0.01, 0.55]),
        ([0.45, -0.2, 0.3], [-0.06, 0.04, 0.7]),
        ([-0.6, 0.35, -1.2], [0.08, 0.05, 0.8]),
    ],  # fmt: skip
)
def test_station_pose_from_a_rendered_marker(rvec, t):
    truth = _pose(rvec, t)
    found = station_pose(_render(truth), CAMERA, SIDE)
    assert [s.marker_id for s in found] == [7]
    T = found[0].T_camera_marker
    assert np.linalg.norm(T[:3, 3] - truth[:3, 3]) < 0.002
    angle = np.degrees(np.linalg.norm(cv2.Rodrigues(T[:3, :3] @ truth[:3, :3].T)[0]))
    print(f"station pose error: {1e3 * np.linalg.norm(T[:3, 3] - truth[:3, 3]):.2f} mm, {angle:.3f} deg")
    assert angle < 0.5
    assert found[0].reprojection_px < 0.5
    # the marker frame is the surface convention: z into the surface, away from the camera
    assert T[:3, 2] @ T[:3, 3] > 0


def test_eq4_station_in_the_robot_frame():
    truth = _pose([0.3, -0.1, 0.2], [0.03, 0.02, 0.6])
    T_robot_camera = _pose([0.0, 1.2, -0.4], [0.4, -0.1, 1.1])
    T_camera_marker = station_pose(_render(truth), CAMERA, SIDE)[0].T_camera_marker
    T_robot_marker = station_in_robot(T_camera_marker, T_robot_camera)
    expected = T_robot_camera @ truth
    assert np.linalg.norm(T_robot_marker[:3, 3] - expected[:3, 3]) < 0.002
    corner_marker = np.array([SIDE / 2, SIDE / 2, 0.0, 1.0])  # a point on the station, two ways
    assert np.allclose(T_robot_marker @ corner_marker, T_robot_camera @ (T_camera_marker @ corner_marker))


def test_ui_laid_out_in_station_coordinates_lands_on_the_image():
    truth = _pose([0.2, 0.1, 0.0], [0.0, 0.0, 0.6])
    T = station_pose(_render(truth), CAMERA, SIDE)[0].T_camera_marker
    offset = np.eye(4)
    offset[:3, 3] = [SIDE / 2 + 0.01, -SIDE / 2, 0.0]  # the interface to the right of the marker
    layout = UiLayout.from_pose(T @ offset, (0.16, 0.10)).with_grid(3, 2)
    outlines = layout.outlines_image(CAMERA)
    expected = truth @ offset
    rvec = cv2.Rodrigues(expected[:3, :3])[0]
    K = np.asarray(CAMERA.K, float)
    for section in layout.sections:
        x0, y0, x1, y1 = section.rect
        corners = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
        uv = cv2.projectPoints(corners, rvec, expected[:3, 3], K, None)[0].reshape(4, 2)
        assert np.abs(outlines[section.name] - uv).max() < 2.0


def test_no_marker_and_bad_arguments():
    assert station_pose(np.full((960, 1280), 128, np.uint8), CAMERA, SIDE) == []
    with pytest.raises(ValueError, match="DICT_4X4_50"):
        station_pose(np.zeros((10, 10), np.uint8), CAMERA, SIDE, dictionary="DICT_NOPE")
    with pytest.raises(ValueError, match="metres"):
        station_pose(np.zeros((10, 10), np.uint8), CAMERA, 0.0)
