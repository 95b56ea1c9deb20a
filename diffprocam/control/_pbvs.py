"""Position-based visual servoing of a gripper seen by a calibrated stereo pair (Shen et al. 2013, §IV-D, §V-C).

**Reconstruction.** Two pinhole cameras ``P₁ = K₁[I | 0]`` and ``P₂ = K₂[R | t]`` (the left and right
views of the trifocal calibration, metric) see a point at ``x₁`` and ``x₂``; the linear triangulation
(``cv2.triangulatePoints``, the DLT of Hartley & Zisserman §12.2) gives it in the left camera's frame.
The target's centre is triangulated from its two centroids and its extent from its outline: an ellipse
of semi-axes ``(a, b)`` pixels at depth ``Z`` spans ``(a, b)·Z/f`` metres (similar triangles); the two
views are averaged.

**Tracking.** A fiducial on the gripper — a 4×4 checkerboard whose 3×3 inner corners is known in the
gripper's frame — is followed from frame to frame in both cameras with pyramidal Lucas–Kanade
(``cv2.calcOpticalFlowPyrLK``), each corner then snapped to sub-pixel (``cv2.cornerSubPix``) so that
tracking does not drift. The triangulated corners and their model give the gripper's pose by the
orthogonal Procrustes (Kabsch) solution ``min_{R,t} Σ ‖R m_k + t − X_k‖²``.

**Control law** (PBVS; Chaumette & Hutchinson 2006). With the current pose ``(R, t)`` of the gripper and
the grasp pose ``(R*, t*)``, both in the left camera's frame, the error ``e = (t − t*, θu)`` with ``θu``
the axis-angle of ``R R*ᵀ`` (``cv2.Rodrigues``) is driven to zero exponentially by the velocity screw ``v = −Λ (t − t*)``,
``ω = −λ_ω θu`` (frame of the cameras): the gripper's origin moves on a straight line towards the goal
while it turns about a fixed axis. ``Λ = diag(λ_x, λ_y, λ_z)``: as in the paper, the vertical axis (y,
down in the camera frame) converges slower than the other two, so the gripper gets above and behind the
object before it comes down to it.
"""

import dataclasses

import cv2
import numpy as np


def triangulate(P1: np.ndarray, P2: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Points ``(n, 3)`` (the frame of ``P1``'s world) from pixels ``x1``, ``x2`` ``(n, 2)`` of the
    cameras ``P1``, ``P2`` (3×4, pixels): ``cv2.triangulatePoints``."""
    x1 = np.asarray(x1, np.float64).reshape(-1, 2)
    x2 = np.asarray(x2, np.float64).reshape(-1, 2)
    X = cv2.triangulatePoints(np.asarray(P1, np.float64), np.asarray(P2, np.float64), x1.T, x2.T)
    return (X[:3] / X[3]).T


@dataclasses.dataclass(frozen=True)
class Target:
    """A reconstructed object: ``centre`` ``(3,)`` in the left camera's frame and ``semi_axes`` ``(2,)``:
    its outline's ellipse semi-axes in metres (major first)."""

    centre: np.ndarray
    semi_axes: np.ndarray


def reconstruct_target(
    P1: np.ndarray,
    P2: np.ndarray,
    centroids: tuple[np.ndarray, np.ndarray],
    contours: tuple[np.ndarray, np.ndarray],
) -> Target:
    """The target's centre and extent from its centroid and outline in each camera (module docstring).

    **Arguments:** ``P1``, ``P2``: the metric cameras (``P1 = K₁[I | 0]``); ``centroids``: ``(2,)`` pixels in
    each view; ``contours``: ``(n, 2)`` outlines in each view (≥ 5 points).
    """
    centre = triangulate(P1, P2, centroids[0], centroids[1])[0]
    axes = []
    for P, contour in zip((P1, P2), contours, strict=True):
        K = cv2.decomposeProjectionMatrix(np.asarray(P, np.float64))[0]
        K = K / K[2, 2]
        camera_centre = -np.linalg.inv(P[:, :3]) @ P[:, 3]
        R = np.linalg.inv(K) @ P[:, :3]
        depth = float((R @ (centre - camera_centre))[2])
        (_, _), (w, h), _ = cv2.fitEllipse(np.asarray(contour, np.float32).reshape(-1, 1, 2))
        f = 0.5 * (K[0, 0] + K[1, 1])
        axes.append(np.sort([w / 2, h / 2])[::-1] * depth / f)
    return Target(centre, np.mean(axes, axis=0))


def kabsch(model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` minimising ``Σ ‖R m_k + t − X_k‖²`` over rotations (the SVD solution with the
    reflection removed): ``model``, ``measured`` ``(n, 3)``, ``n ≥ 3`` not collinear."""
    model, measured = np.asarray(model, float), np.asarray(measured, float)
    mc, xc = model.mean(axis=0), measured.mean(axis=0)
    U, _, Vt = np.linalg.svd((measured - xc).T @ (model - mc))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    return R, xc - R @ mc


def fiducial_grid(square_m: float = 0.03) -> np.ndarray:
    """The 3×3 inner corners ``(9, 3)`` of a 4×4 checkerboard fiducial in its own frame (plane ``z = 0``,
    centred, x right, y down), row by row: X-junctions, which corner refinement locks on to."""
    s = float(square_m)
    return np.array([[x, y, 0.0] for y in (-s, 0.0, s) for x in (-s, 0.0, s)])


def rotation_angle_deg(R: np.ndarray) -> float:
    """The angle of a rotation matrix, degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


class FiducialTracker:
    """Lucas–Kanade tracking of the fiducial's corners in two cameras, and the gripper pose from them.

    **Arguments:** ``P1``, ``P2``: the metric cameras; ``model``: the corners ``(n, 3)`` in the gripper's
    frame; ``window``: LK's window (pixels); ``levels``: pyramid levels.
    """

    def __init__(self, P1, P2, model, window: int = 15, levels: int = 3):
        self.P = (np.asarray(P1, np.float64), np.asarray(P2, np.float64))
        self.model = np.asarray(model, np.float64)
        self.window, self.levels = int(window), int(levels)
        self._previous: list[np.ndarray] | None = None
        self._points: list[np.ndarray] | None = None

    @staticmethod
    def _snap(image: np.ndarray, points: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        if not np.all((points >= 6) & (points <= (w - 7, h - 7))):
            raise RuntimeError("the fiducial left the image")
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        refined = cv2.cornerSubPix(
            image, points.astype(np.float32).reshape(-1, 1, 2), (5, 5), (-1, -1), criteria
        )
        return refined.reshape(-1, 2).astype(np.float64)

    def start(self, images: tuple[np.ndarray, np.ndarray], predicted: tuple[np.ndarray, np.ndarray]) -> None:
        """Begin on ``images`` (grey uint8, left and right) from the corners' ``predicted`` pixels
        ``(n, 2)`` per camera (the robot's kinematics at its home pose), refined to the image."""
        self._previous = [np.asarray(im) for im in images]
        self._points = [
            self._snap(im, np.asarray(p)) for im, p in zip(self._previous, predicted, strict=True)
        ]

    def project(self, T_camera_gripper: np.ndarray) -> list[np.ndarray]:
        """The fiducial's corners ``(n, 2)`` in each camera for a gripper pose."""
        X = np.c_[self.model, np.ones(len(self.model))] @ np.asarray(T_camera_gripper, float).T
        return [(x := X @ P.T)[:, :2] / x[:, 2:] for P in self.P]

    def update(
        self, images: tuple[np.ndarray, np.ndarray], predicted_pose: np.ndarray | None = None
    ) -> np.ndarray:
        """Track into the next ``images``; returns the gripper pose ``T_camera_gripper`` ``(4, 4)`` in the
        left camera's frame.

        ``predicted_pose``: where the commanded motion should have taken the gripper; its corners start
        the Lucas–Kanade search (``OPTFLOW_USE_INITIAL_FLOW``), so motions of many pixels per frame are
        followed. **Raises:** ``RuntimeError`` when a corner is lost.
        """
        if self._points is None:
            raise RuntimeError("FiducialTracker.update before start")
        guesses = self.project(predicted_pose) if predicted_pose is not None else self._points
        tracked = []
        for prev, image, points, guess in zip(self._previous, images, self._points, guesses, strict=True):
            new, status, _ = cv2.calcOpticalFlowPyrLK(
                prev, image, points.astype(np.float32).reshape(-1, 1, 2),
                guess.astype(np.float32).reshape(-1, 1, 2).copy(),
                winSize=(self.window, self.window), maxLevel=self.levels, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
            )  # fmt: skip
            if new is None or not np.all(status):
                raise RuntimeError("the fiducial was lost by the Lucas-Kanade tracker")
            tracked.append(self._snap(image, new.reshape(-1, 2)))
        self._previous, self._points = [np.asarray(im) for im in images], tracked
        return self.pose()

    def pose(self) -> np.ndarray:
        """The gripper pose ``(4, 4)`` from the current corners."""
        X = triangulate(self.P[0], self.P[1], self._points[0], self._points[1])
        R, t = kabsch(self.model, X)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        return T


@dataclasses.dataclass(frozen=True)
class PbvsGains:
    """``translation``: ``(λ_x, λ_y, λ_z)`` per second; ``rotation``: ``λ_ω`` per second; ``max_speed``
    (m/s) and ``max_turn`` (rad/s) saturate the command."""

    translation: tuple[float, float, float] = (2.0, 1.2, 2.0)
    rotation: float = 2.0
    max_speed: float = 0.5
    max_turn: float = 1.5


def pbvs_velocity(
    T_current: np.ndarray, T_goal: np.ndarray, gains: PbvsGains = PbvsGains()
) -> tuple[np.ndarray, np.ndarray]:
    """The PBVS screw ``(v, ω)`` (camera frame, m/s and rad/s) that drives ``T_current`` to ``T_goal``
    (module docstring; both ``(4, 4)`` gripper poses in the left camera's frame)."""
    T_current, T_goal = np.asarray(T_current, float), np.asarray(T_goal, float)
    v = -np.asarray(gains.translation) * (T_current[:3, 3] - T_goal[:3, 3])
    theta_u = cv2.Rodrigues(T_current[:3, :3] @ T_goal[:3, :3].T)[0].ravel()
    omega = -gains.rotation * theta_u
    speed, turn = np.linalg.norm(v), np.linalg.norm(omega)
    if speed > gains.max_speed:
        v = v * gains.max_speed / speed
    if turn > gains.max_turn:
        omega = omega * gains.max_turn / turn
    return v, omega


class SimulatedGripper:
    """A 6-DoF gripper that executes velocity screws exactly: ``t ← t + v dt``, ``R ← exp([ω]× dt) R``
    (camera frame; the exponential is Rodrigues' formula, ``cv2.Rodrigues``). ``pose`` is
    ``T_camera_gripper`` ``(4, 4)``."""

    def __init__(self, T_camera_gripper: np.ndarray):
        self.pose = np.array(T_camera_gripper, dtype=float)

    def move(self, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        R = cv2.Rodrigues(np.asarray(omega, float).reshape(3, 1) * dt)[0]
        self.pose[:3, :3] = R @ self.pose[:3, :3]
        self.pose[:3, 3] = self.pose[:3, 3] + np.asarray(v, float) * dt
        return self.pose


def pose_error(T: np.ndarray, T_goal: np.ndarray) -> tuple[float, float]:
    """``(translation error in metres, rotation error in degrees)`` between two poses."""
    T, T_goal = np.asarray(T, float), np.asarray(T_goal, float)
    return float(np.linalg.norm(T[:3, 3] - T_goal[:3, 3])), rotation_angle_deg(T[:3, :3] @ T_goal[:3, :3].T)
