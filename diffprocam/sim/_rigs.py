"""Default simulated rigs and calibration-board poses.

:func:`default_procam_rig` is a structured-light rig of the kind calibration papers use: a 1280×960
machine-vision camera and a 1280×800 projector about 20 cm to its right, the projector's principal
point beyond the bottom edge of its image (lens shift: it throws upward), both lenses mildly distorted,
both aimed at a point ~75 cm in front of the camera. :func:`default_rgbd_rig` is a Kinect-v2-like depth
camera (512×424) with its registered 1920×1080 colour camera and a projector above it.
:func:`sample_board_poses` draws board poses that a person would hold for calibration.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..models import Camera, ProcamRig, Projector, RigidTransform, so3_exp
from ._scene import Chessboard, Plane


class RgbdRig(eqx.Module):
    """A depth camera, its colour camera and a projector; the depth camera's frame is the world frame.

    **Fields:** ``depth_camera``; ``colour_camera``; ``projector``; ``T_colour_depth``,
    ``T_projector_depth``: depth-frame points → colour / projector frames.
    """

    depth_camera: Camera
    colour_camera: Camera
    projector: Projector
    T_colour_depth: RigidTransform
    T_projector_depth: RigidTransform

    @property
    def procam(self) -> ProcamRig:
        """The depth camera and the projector as a :class:`ProcamRig` (what the depth-driven warp needs)."""
        return ProcamRig(self.depth_camera, self.projector, self.T_projector_depth)


def _look_at(forward, down_hint=(0.0, 1.0, 0.0)) -> np.ndarray:
    """``R_world_device`` whose z axis is ``forward`` and whose y axis is as close to ``down_hint`` as
    possible (the device is not rolled)."""
    z = np.asarray(forward, float) / np.linalg.norm(forward)
    x = np.cross(np.asarray(down_hint, float), z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _aim_projector(projector: Projector, centre, target) -> RigidTransform:
    """``T_projector_world`` for a projector at ``centre`` whose image centre lands on ``target``."""
    w, h = projector.width, projector.height
    centre_ray = np.asarray(projector.rays(jnp.array([(w - 1) / 2, (h - 1) / 2])), float)
    # Rotate the device so its image-centre ray (tilted by the lens shift) points along +z ...
    axis = np.cross(centre_ray, [0.0, 0.0, 1.0])
    angle = np.arcsin(np.linalg.norm(axis))
    R_tilt = np.asarray(so3_exp(jnp.asarray(axis / np.linalg.norm(axis) * angle)))
    # ... and then point +z at the target.
    R_world_projector = _look_at(np.asarray(target, float) - np.asarray(centre, float)) @ R_tilt
    T_world_projector = RigidTransform(jnp.asarray(R_world_projector), jnp.asarray(centre, dtype=float))
    return T_world_projector.inverse()


def scale_camera(camera: Camera, scale: float) -> Camera:
    """The same lens on a sensor with ``scale`` × the pixels (pixel centres map as ``(u + ½)·s − ½``)."""
    cls = type(camera)
    return cls(
        camera.fx * scale,
        camera.fy * scale,
        (camera.cx + 0.5) * scale - 0.5,
        (camera.cy + 0.5) * scale - 0.5,
        round(camera.width * scale),
        round(camera.height * scale),
        dist=camera.dist,
        skew=camera.skew * scale,
        dtype=camera.fx.dtype,
    )


def default_procam_rig(scale: float = 1.0) -> ProcamRig:
    """The default camera + projector rig (see the module docstring); ``scale`` shrinks both images
    (0.5: 640×480 and 640×400) for quick tests without changing the geometry."""
    camera = Camera(1050.0, 1048.0, 642.3, 478.6, 1280, 960, dist=[-0.12, 0.09, 4e-4, -3e-4, 0.0])
    projector = Projector.from_throw_ratio(
        1280, 800, 0.85, lens_shift=(0.01, 0.55), dist=[0.03, -0.02, 0.0, 0.0, 0.0]
    )
    T = _aim_projector(projector, centre=(0.20, 0.03, 0.01), target=(0.0, 0.0, 0.75))
    if scale != 1.0:
        camera, projector = scale_camera(camera, scale), scale_camera(projector, scale)
    return ProcamRig(camera, projector, T)


def default_rgbd_rig(scale: float = 1.0) -> RgbdRig:
    """A Kinect-v2-like RGB-D camera (depth 512×424, colour 1920×1080, 5.2 cm apart) with a 1280×800
    projector 25 cm above it aimed at a point 2 m away; ``scale`` shrinks every image."""
    depth = Camera(365.5, 365.5, 256.2, 206.1, 512, 424, dist=[0.09, -0.27, 0.0, 0.0, 0.09])
    colour = Camera(1060.0, 1060.0, 959.5, 539.5, 1920, 1080, dist=[0.02, -0.03, 0.0, 0.0, 0.0])
    T_colour_depth = RigidTransform(
        jnp.asarray(np.asarray(so3_exp(jnp.array([0.0, 0.004, 0.0])))), jnp.array([0.052, 0.0, 0.0])
    )
    projector = Projector.from_throw_ratio(
        1280, 800, 0.9, lens_shift=(0.0, 0.55), dist=[0.02, 0.0, 0.0, 0.0, 0.0]
    )
    T_projector_depth = _aim_projector(projector, centre=(0.05, -0.25, 0.0), target=(0.0, 0.0, 2.0))
    if scale != 1.0:
        depth, colour, projector = (scale_camera(c, scale) for c in (depth, colour, projector))
    return RgbdRig(depth, colour, projector, T_colour_depth, T_projector_depth)


def _visible(camera: Camera, points_device: np.ndarray, margin_px: float) -> bool:
    if np.any(points_device[:, 2] <= 0.05):
        return False
    uv = np.asarray(camera.project(jnp.asarray(points_device)))
    return bool(
        np.all(np.isfinite(uv))
        and np.all(uv >= margin_px)
        and np.all(uv[:, 0] <= camera.width - 1 - margin_px)
        and np.all(uv[:, 1] <= camera.height - 1 - margin_px)
    )


def sample_board_poses(
    rig: ProcamRig,
    board: Chessboard,
    n: int,
    seed: int = 0,
    distance: tuple[float, float] = (0.5, 1.0),
    max_tilt_deg: float = 35.0,
    max_roll_deg: float = 20.0,
    margin_px: float = 8.0,
) -> list[RigidTransform]:
    """``n`` poses ``T_camera_board`` with the whole sheet inside both the camera's and the projector's
    image (``margin_px`` to spare), the sheet centre ``distance`` metres from the camera, tilted up to
    ``max_tilt_deg`` from facing the camera and rolled up to ``max_roll_deg``; deterministic in ``seed``.

    Rejection sampling: a pose is drawn (distance, direction of the sheet centre, tilt axis and angle,
    roll) and kept if the sheet's corners project inside both devices and it faces both of them.
    """
    rng = np.random.default_rng(seed)
    sheet = np.asarray(board.sheet_corners(), float)
    middle = sheet.mean(axis=0)
    R_pc, t_pc = np.asarray(rig.T_projector_camera.R, float), np.asarray(rig.T_projector_camera.t, float)
    projector_centre = -R_pc.T @ t_pc
    poses = []
    for _ in range(100000):
        if len(poses) == n:
            return poses
        d = rng.uniform(*distance)
        direction = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.2, 0.2), 1.0])
        centre = d * direction / np.linalg.norm(direction)
        tilt_axis_angle = rng.uniform(0, 2 * np.pi)
        tilt = np.deg2rad(max_tilt_deg) * np.sqrt(rng.uniform())
        roll = np.deg2rad(rng.uniform(-max_roll_deg, max_roll_deg))
        R_tilt = np.asarray(
            so3_exp(jnp.array([np.cos(tilt_axis_angle), np.sin(tilt_axis_angle), 0.0]) * tilt)
        )
        R_roll = np.asarray(so3_exp(jnp.array([0.0, 0.0, roll])))
        R = _look_at(centre) @ R_tilt @ R_roll
        t = centre - R @ middle
        corners = sheet @ R.T + t
        normal_towards_viewer = -R[:, 2]
        if np.dot(normal_towards_viewer, -centre) / np.linalg.norm(centre) < np.cos(np.deg2rad(60)):
            continue
        if (
            np.dot(normal_towards_viewer, projector_centre - centre)
            / np.linalg.norm(projector_centre - centre)
            < 0.3
        ):
            continue
        if _visible(rig.camera, corners, margin_px) and _visible(
            rig.projector, corners @ R_pc.T + t_pc, margin_px
        ):
            poses.append(RigidTransform(jnp.asarray(R), jnp.asarray(t)))
    raise ValueError(
        f"could not place {n} boards inside both fields of view at {distance} m; widen the range"
    )


def board_scene(board: Chessboard, wall_distance: float = 1.8) -> tuple:
    """A calibration view: the board in front of a grey wall ``wall_distance`` metres from the camera
    (the board's shadow falls on it)."""
    wall = Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, wall_distance])), albedo=0.35)
    return (board, wall)
