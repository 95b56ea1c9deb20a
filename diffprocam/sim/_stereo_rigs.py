"""A stereo camera pair + projector rig (Shen et al. 2013): geometry, plane poses and rendering.

:func:`default_stereo_procam_rig` is a robot-head rig of the kind the trifocal paper uses, at a scale
that gives it useful depth resolution: two 1280×960 machine-vision cameras 30 cm apart with mildly
distorted lenses, toed in towards a point on a wall 1.8 m ahead, and a 1280×800 pinhole projector
midway between them and 12 cm above, aimed at the same point. The left camera's frame is the world
frame (x right, y down, z forward, metres).

The paper calibrates such a rig by projecting a checkerboard onto a plane moved to several poses
(§III); :func:`sample_plane_poses` draws those poses and :func:`projector_points_on_plane` says where
the projector's corners land on each. :func:`trace_stereo_geometry` is the pattern-independent
geometry pass of both cameras (each ray cast from its camera's centre into the shared world frame, lit
by the one projector, with shadows); :func:`capture_stereo` shades one projector image into both
cameras' 8-bit images with the simulator's blur and noise (:mod:`diffprocam.sim`), by
default with :data:`STEREO_ROOM_MODEL`.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, UInt8

from ..models import Camera, Projector, RigidTransform, so3_exp
from ._imaging import ImagingModel, ProcamGeometry, camera_rays, capture, cast_floats, trace_geometry
from ._rigs import _aim_projector, _look_at, _visible, scale_camera
from ._scene import Scene

STEREO_ROOM_MODEL = ImagingModel(reference_distance=1.8, ambient=0.05)
"""Image formation at room scale: the cameras' exposure is set for projector white on the wall 1.8 m
away (the default model's reference distance is a desktop rig's 0.75 m, which would leave a wall at
1.8 m lit at 17 % of full scale)."""


class StereoProcamRig(eqx.Module):
    """Two cameras and a projector; the left camera's frame is the world frame.

    **Fields:** ``left``, ``right``: the cameras; ``projector``; ``T_right_left``, ``T_projector_left``:
    left-camera (world) points → right-camera / projector frames.
    """

    left: Camera
    right: Camera
    projector: Projector
    T_right_left: RigidTransform
    T_projector_left: RigidTransform

    @property
    def cameras(self) -> tuple[Camera, Camera]:
        """``(left, right)``: the views 1 and 2 of the trifocal model (the projector is view 3)."""
        return (self.left, self.right)

    @property
    def T_cameras_world(self) -> tuple[RigidTransform, RigidTransform]:
        """World (left-camera) points → each camera's frame, ``(identity, T_right_left)``."""
        identity = RigidTransform(
            jnp.eye(3, dtype=self.T_right_left.R.dtype), jnp.zeros_like(self.T_right_left.t)
        )
        return (identity, self.T_right_left)

    @property
    def baseline_m(self) -> Float[Array, ""]:
        """Distance between the two cameras' centres, metres (the scale a metric upgrade needs)."""
        return jnp.linalg.norm(self.T_right_left.inverse().t)


def default_stereo_procam_rig(scale: float = 1.0) -> StereoProcamRig:
    """The default stereo + projector rig (see the module docstring); ``scale`` shrinks every image
    (0.5: 640×480 cameras and a 640×400 projector) without changing the geometry."""
    left = Camera(1210.0, 1208.0, 641.2, 481.5, 1280, 960, dist=[-0.05, 0.07, 2e-4, -1e-4, 0.0])
    right = Camera(1204.0, 1203.0, 637.8, 477.9, 1280, 960, dist=[-0.045, 0.06, -1e-4, 2e-4, 0.0])
    projector = Projector.from_throw_ratio(1280, 800, 1.3, lens_shift=(0.0, 0.3))
    target = np.array([0.15, 0.0, 1.8])
    # Place the devices in a room frame (cameras toed in, slightly rolled as real mounts are), then
    # express everything in the left camera's frame.
    rooms = []
    for centre, roll in (((0.0, 0.0, 0.0), 0.004), ((0.30, 0.002, 0.0), -0.003)):
        R = _look_at(target - np.asarray(centre)) @ np.asarray(so3_exp(jnp.array([0.0, 0.0, roll])))
        rooms.append(RigidTransform(jnp.asarray(R), jnp.asarray(centre, dtype=float)))
    T_room_left, T_room_right = rooms
    T_projector_room = _aim_projector(projector, centre=(0.15, -0.12, 0.01), target=target)
    if scale != 1.0:
        left, right, projector = (scale_camera(d, scale) for d in (left, right, projector))
    return StereoProcamRig(
        left, right, projector, T_room_right.inverse() @ T_room_left, T_projector_room @ T_room_left
    )


def projector_points_on_plane(
    rig: StereoProcamRig, T_world_plane: RigidTransform, uv: Float[Array, "n 2"]
) -> Float[Array, "n 3"]:
    """Where the projector's pixels ``uv`` land on the plane ``z = 0`` of ``T_world_plane`` (world frame).

    Through the projector's lens: each pixel's ray (:meth:`Projector.rays`) meets the plane.
    """
    T_world_projector = rig.T_projector_left.inverse()
    directions = jnp.einsum("ij,nj->ni", T_world_projector.R, rig.projector.rays(jnp.asarray(uv)))
    normal, origin = T_world_plane.R[:, 2], T_world_projector.t
    distance = jnp.dot(normal, T_world_plane.t - origin) / (directions @ normal)
    return origin[None] + distance[:, None] * directions


def sample_plane_poses(
    rig: StereoProcamRig,
    projector_uv: Float[np.ndarray, "n 2"],
    n: int,
    seed: int = 0,
    distance: tuple[float, float] = (1.4, 2.0),
    max_tilt_deg: float = 25.0,
    margin_px: float = 20.0,
) -> list[RigidTransform]:
    """``n`` poses ``T_world_plane`` of a plane that catches the projector pixels ``projector_uv`` where
    both cameras see them (``margin_px`` inside their images); deterministic in ``seed``.

    The plane crosses the projector's image-centre ray ``distance`` metres from the left camera and is
    tilted up to ``max_tilt_deg`` from facing the rig (the paper moves a board by hand; the tilts make
    the points of several poses span depth, which the trifocal tensor needs). Rejection sampling.
    """
    rng = np.random.default_rng(seed)
    T_world_projector = rig.T_projector_left.inverse()
    w, h = rig.projector.width, rig.projector.height
    centre_ray = np.asarray(T_world_projector.R) @ np.asarray(
        rig.projector.rays(jnp.array([(w - 1) / 2, (h - 1) / 2]))
    )
    origin = np.asarray(T_world_projector.t)
    poses = []
    for _ in range(10000):
        if len(poses) == n:
            return poses
        d = rng.uniform(*distance)
        point = origin + (d - origin[2]) / centre_ray[2] * centre_ray
        axis_angle = rng.uniform(0, 2 * np.pi)
        tilt = np.deg2rad(max_tilt_deg) * np.sqrt(rng.uniform())
        R_tilt = np.asarray(so3_exp(jnp.array([np.cos(axis_angle), np.sin(axis_angle), 0.0]) * tilt))
        T = RigidTransform(jnp.asarray(_look_at(point) @ R_tilt), jnp.asarray(point))
        X = np.asarray(projector_points_on_plane(rig, T, jnp.asarray(projector_uv)))
        if all(
            _visible(camera, np.asarray(T_cw.apply(jnp.asarray(X))), margin_px)
            for camera, T_cw in zip(rig.cameras, rig.T_cameras_world, strict=True)
        ):
            poses.append(T)
    raise ValueError(f"could not place {n} planes inside both cameras at {distance} m; widen the range")


def stereo_camera_rays(
    rig: StereoProcamRig, supersample: int = 1, dtype=jnp.float32
) -> tuple[Float[Array, "H W S 3"], Float[Array, "H W S 3"]]:
    """:func:`~diffprocam.sim.camera_rays` of both cameras (each in its own frame)."""
    return tuple(camera_rays(camera, supersample, dtype) for camera in rig.cameras)


@eqx.filter_jit
def trace_stereo_geometry(
    scene: Scene,
    rig: StereoProcamRig,
    rays: tuple[Float[Array, "H W S 3"], Float[Array, "H W S 3"]],
    model: ImagingModel = STEREO_ROOM_MODEL,
    shadows: bool = True,
) -> tuple[ProcamGeometry, ProcamGeometry]:
    """Geometry pass of both cameras: the scene (world = left-camera frame) lit by the rig's projector.

    **Arguments:** ``rays``: :func:`stereo_camera_rays`; the others as
    :func:`~diffprocam.sim.trace_procam_geometry`, which this is for a camera that is not at
    the world origin: its rays are turned into the world frame and cast from its centre.

    **Returns:** ``(left, right)`` :class:`~diffprocam.sim.ProcamGeometry` s.
    """
    out = []
    for camera_rays_, T_camera_world in zip(rays, rig.T_cameras_world, strict=True):
        scene_, rig_, T_world_camera = cast_floats((scene, rig, T_camera_world.inverse()), camera_rays_.dtype)

        def rows(block, scene_=scene_, rig_=rig_, T_world_camera=T_world_camera):
            directions = jnp.einsum("ij,...j->...i", T_world_camera.R, block)
            surface = trace_geometry(
                scene_,
                T_world_camera.t,
                directions,
                rig_.projector,
                rig_.T_projector_left,
                model.reference_distance,
                shadows,
            )
            return ProcamGeometry.from_samples(surface)

        out.append(jax.lax.map(rows, camera_rays_, batch_size=16))
    return tuple(out)


def capture_stereo(
    geometry: tuple[ProcamGeometry, ProcamGeometry],
    projector_image: Float[Array, "Hp Wp"],
    key: Array,
    model: ImagingModel = STEREO_ROOM_MODEL,
) -> tuple[UInt8[Array, "H W"], UInt8[Array, "H W"]]:
    """The 8-bit grey images both cameras record under one projector image (independent noise)."""
    keys = jax.random.split(key, 2)
    return tuple(capture(g, projector_image, k, model) for g, k in zip(geometry, keys, strict=True))
