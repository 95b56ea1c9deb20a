"""Projection stations: a station's pose from its AR marker, and the robot's alignment to it.

The paper (Claassen et al. 2014, §2.4) equips each projection station with a label carrying an AR
marker: "by detecting the AR code a coordinate system can be determined inside the camera frame for
every marker", and with the hand-eye calibration's camera–robot transform the marker's pose relative to
the robot follows (its eq. 4, ``ᴬᴿT_R = ᴬᴿT_C · ᶜT_R``). In this library's ``T_a_b`` convention (``T_a_b``
maps frame-b points into frame a) that chain reads ``T_robot_marker = T_robot_camera @ T_camera_marker``
(:func:`station_in_robot`).

Markers are ArUco markers (``cv2.aruco``): detected, their corners refined as the intersections of
sub-pixel edge lines (:func:`refine_marker_corners`), their pose solved
by ``cv2.solvePnP`` with the square-marker IPPE solver (Collins & Bartoli 2014), which returns the exact
pose of a square from its four corners. The marker frame is this library's surface convention: origin
at the marker's centre, ``x`` right and ``y`` down as the marker is printed, ``z`` into the surface, so a
user interface laid out in station coordinates (:meth:`UiLayout.from_pose`) reads the right way round.
"""

import dataclasses

import cv2
import numpy as np

from ..models import Camera

_FLIP_YZ = np.diag([1.0, -1.0, -1.0])  # OpenCV's marker frame (y up, z out) → ours (y down, z in)


@dataclasses.dataclass(frozen=True)
class StationPose:
    """A marker seen by the camera. **Fields:** ``marker_id``; ``T_camera_marker (4, 4)``; ``corners
    (4, 2)``: its image corners (top-left, top-right, bottom-right, bottom-left as printed);
    ``reprojection_px``: RMS reprojection error of the corners."""

    marker_id: int
    T_camera_marker: np.ndarray
    corners: np.ndarray
    reprojection_px: float


def aruco_dictionary(name: str = "DICT_4X4_50"):
    """The ``cv2.aruco`` predefined dictionary called ``name`` (e.g. ``DICT_4X4_50``, ``DICT_6X6_250``)."""
    code = getattr(cv2.aruco, name, None)
    if not isinstance(code, int):
        raise ValueError(f"dictionary: {name!r} is not a cv2.aruco predefined dictionary (e.g. DICT_4X4_50)")
    return cv2.aruco.getPredefinedDictionary(code)


def station_pose(image: np.ndarray, camera: Camera, marker_length_m: float, dictionary: str = "DICT_4X4_50"
                 ) -> list[StationPose]:  # fmt: skip
    """Every marker of ``dictionary`` in ``image`` (grey or RGB uint8, ``camera``'s pixels) with its pose.

    **Arguments:** ``marker_length_m``: the printed marker's side (its black square), metres.
    **Returns:** a list of :class:`StationPose`, by marker id (empty when none is seen).
    """
    if not marker_length_m > 0:
        raise ValueError(f"marker_length_m: expected the marker's side in metres, got {marker_length_m}")
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    parameters.cornerRefinementWinSize = 3
    parameters.cornerRefinementMinAccuracy = 0.001
    detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), parameters)
    corners, ids, _ = detector.detectMarkers(grey)
    if ids is None:
        return []
    K = np.asarray(camera.K, np.float64)
    dist = np.asarray(camera.dist, np.float64)
    half = marker_length_m / 2
    object_points = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
    found = []
    grey_f = grey.astype(np.float32)
    for marker_corners, marker_id in sorted(zip(corners, ids.ravel(), strict=True), key=lambda c: c[1]):
        c = refine_marker_corners(grey_f, marker_corners.reshape(4, 2).astype(np.float64))
        ok, rvec, tvec = cv2.solvePnP(object_points, c, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok:
            continue
        projected = cv2.projectPoints(object_points, rvec, tvec, K, dist)[0].reshape(4, 2)
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rvec)[0] @ _FLIP_YZ
        T[:3, 3] = tvec.ravel()
        rms = float(np.sqrt(np.mean(np.sum((projected - c) ** 2, axis=1))))
        found.append(StationPose(int(marker_id), T, c, rms))
    return found


def refine_marker_corners(grey: np.ndarray, corners: np.ndarray, samples: int = 24, reach_px: float = 3.0
                          ) -> np.ndarray:  # fmt: skip
    """A marker's corners as the intersections of its four edges, each fitted to sub-pixel edge points.

    A corner detector's window straddles an L-shaped corner of a dark square on a light margin and is
    pulled into the square (by about 0.2 px in 8-bit images); the straight edges are measured better.
    Along each side (its middle 70 %), the grey-level profile across the edge is sampled bilinearly
    ``±reach_px`` pixels, and the edge point is where it crosses half-way between its dark and light
    ends (linear interpolation); a line is fitted to the points (``cv2.fitLine``) and adjacent lines
    intersected. Corners whose edges cannot be measured (too short, no contrast) are kept as given.
    """
    lines = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if length < 8:
            return corners
        along = (b - a) / length
        normal = np.array([-along[1], along[0]])
        offsets = np.linspace(-reach_px, reach_px, int(8 * reach_px) + 1)
        centres = a + np.linspace(0.15, 0.85, samples)[:, None] * (b - a)
        grid = centres[:, None, :] + offsets[None, :, None] * normal  # (samples, steps, 2)
        profile = cv2.remap(grey, grid[..., 0].astype(np.float32), grid[..., 1].astype(np.float32),
                            cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        points = []
        for centre, p in zip(centres, profile, strict=True):
            lo, hi = float(p.min()), float(p.max())
            if hi - lo < 20:
                continue
            above = (p > 0.5 * (lo + hi)).astype(np.int8)
            crossing = np.nonzero(np.diff(above))[0]
            if crossing.size != 1:
                continue
            i = int(crossing[0])
            f = (0.5 * (lo + hi) - p[i]) / (p[i + 1] - p[i])
            points.append(centre + (offsets[i] + f * (offsets[1] - offsets[0])) * normal)
        if len(points) < samples // 2:
            return corners
        vx, vy, x0, y0 = cv2.fitLine(np.asarray(points, np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0], float), np.array([vx, vy], float)))
    refined = corners.copy()
    for k in range(4):  # corner k joins the side ending at it (k − 1) and the side starting at it (k)
        (p1, d1), (p2, d2) = lines[k - 1], lines[k]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-6:
            return corners
        s = np.linalg.solve(A, p2 - p1)
        refined[k] = p1 + s[0] * d1
    if np.abs(refined - corners).max() > 2.0:  # an edge fitted to something else: keep the detector's
        return corners
    return refined


def station_in_robot(T_camera_marker, T_robot_camera) -> np.ndarray:
    """The paper's eq. 4: the station marker's pose in the robot frame, ``T_robot_camera @ T_camera_marker``
    (4×4 each; ``T_robot_camera`` from the hand-eye calibration and the arm's forward kinematics)."""
    return np.asarray(T_robot_camera, float) @ np.asarray(T_camera_marker, float)
