"""A mobile robot in a room with a walking person: the world a person follower is tested in.

The world is a floor plan (``x``, ``y`` on the floor, ``z`` up, metres, headings counter-clockwise
from ``x``) with walls, boxes, a pole and a person-sized cabinet, all standing on the floor, and one
person who walks a scripted path (:class:`Walk`) with swinging legs and arms. The robot is a unicycle
(:func:`unicycle_step`) carrying a depth camera ``camera_height`` metres above the floor, pitched down
by ``camera_pitch_deg`` (the robot's ``base`` frame: x forward, y left, z up, as ROS REP 103 has it),
and a planar laser scanner ``laser_height`` metres above the floor.

The depth camera is the simulator's Kinect-v2-like lens (:func:`~diffprocam.sim.default_rgbd_rig`),
rendered by ray casting the same primitives as every other scene of the simulator
(:func:`~diffprocam.sim.cast_rays`: the rays start at the camera centre in the room's frame) and its
measurement model (:func:`~diffprocam.sim.simulate_depth_measurement`: axial noise growing with
distance, no return at edges, grazing incidence and out of range). The laser casts its beams into the
same scene, so the camera and the laser always agree about where things are.

The body model: a torso cylinder of radius 0.14 m from the hips (0.85 m) to the shoulders (1.50 m),
a neck (0.07 m) and a head (a 0.10 m ball, 1.67 m tall), two legs (0.065 m cylinders hinged 0.09 m either side of the body axis at
0.88 m) and two arms (0.045 m, hinged at the shoulders 0.20 m out), legs and arms swinging in
opposition by up to 25° with the stride (1.3 m a cycle). The *body axis* is the torso's vertical axis;
where it meets the floor is the person's position (:attr:`FrameTruth.person_camera`).
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..models import Camera, RigidTransform
from ._depth import DepthRender, KinectNoise, simulate_depth_measurement
from ._imaging import camera_rays, cast_floats
from ._rigs import default_rgbd_rig
from ._scene import Box, Cylinder, Plane, Sphere, cast_rays

TORSO_RADIUS = 0.14
STATURE = 1.67
_HIP, _SHOULDER, _LEG_R, _ARM_R, _ARM_LENGTH = 0.88, 1.40, 0.065, 0.045, 0.60
_STRIDE = 1.3  # metres walked per full leg cycle
_SWING = math.radians(25.0)
PERSON_RADIUS = 0.25  # the person's footprint (arms out) for collisions
_PERSON_PARTS = 7  # torso, neck, head, two legs, two arms: the first object ids of every scene


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """Something standing on the floor: a box (``kind="box"``: ``size = (length, width, height)``
    along its own axes, turned by ``yaw`` radians) or an upright cylinder (``kind="cylinder"``:
    ``size = (radius, radius, height)``), centred on ``(x, y)``. ``name`` says what it stands for
    (``"wall"``, ``"box"``, ``"pole"``, ``"cabinet"``)."""

    name: str
    kind: str
    x: float
    y: float
    size: tuple[float, float, float]
    yaw: float = 0.0
    albedo: tuple[float, float, float] = (0.6, 0.6, 0.6)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from floor points ``(N, 2)`` to this footprint (0 inside)."""
        d = np.asarray(points, float) - (self.x, self.y)
        if self.kind == "cylinder":
            return np.maximum(np.hypot(d[:, 0], d[:, 1]) - self.size[0], 0.0)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
        outside = np.maximum(np.abs(local) - np.array(self.size[:2]) / 2, 0.0)
        return np.hypot(outside[:, 0], outside[:, 1])

    def primitive(self):
        """The obstacle as a scene primitive in the room's frame (z up)."""
        height = self.size[2]
        if self.kind == "cylinder":
            return Cylinder(_upright(self.x, self.y, height / 2), self.size[0], height / 2, self.albedo)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        half = (self.size[0] / 2, self.size[1] / 2, height / 2)
        return Box(RigidTransform(R, np.array([self.x, self.y, height / 2])), half, self.albedo)


def _upright(x, y, z) -> RigidTransform:
    """A frame at ``(x, y, z)`` whose y axis points straight down (a standing cylinder's axis)."""
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return RigidTransform(R, np.array([x, y, z], float))


@dataclasses.dataclass(frozen=True)
class Walk:
    """A scripted walk: the person starts at ``waypoints[0]`` and walks to each next waypoint in a
    straight line at ``speed`` m/s, standing still ``pauses[k]`` seconds on arriving at waypoint ``k``
    (``pauses`` may be shorter than the waypoints: missing ones are 0), then stays at the last one.
    ``start_s`` seconds of standing come first. Headings follow the path, turning on the spot."""

    waypoints: tuple[tuple[float, float], ...]
    speed: float = 0.7
    pauses: tuple[float, ...] = ()
    start_s: float = 0.0
    name: str = "walk"

    def _legs(self):
        """``(start time, duration, start point, end point, pause after)`` per leg of the walk."""
        t, legs = self.start_s, []
        for k in range(len(self.waypoints) - 1):
            a, b = np.asarray(self.waypoints[k], float), np.asarray(self.waypoints[k + 1], float)
            duration = float(np.linalg.norm(b - a)) / self.speed
            pause = self.pauses[k + 1] if k + 1 < len(self.pauses) else 0.0
            legs.append((t, duration, a, b, pause))
            t += duration + pause
        return legs

    @property
    def duration_s(self) -> float:
        """When the person reaches the last waypoint (and has paused there)."""
        legs = self._legs()
        return legs[-1][0] + legs[-1][1] + legs[-1][4] if legs else self.start_s

    def state(self, t: float) -> tuple[float, float, float, float, float]:
        """``(x, y, heading, stride phase, walking speed)`` of the person at time ``t`` seconds."""
        legs = self._legs()
        if not legs:
            x, y = self.waypoints[0]
            return float(x), float(y), 0.0, 0.0, 0.0
        walked = 0.0
        for start, duration, a, b, _ in legs:
            heading = math.atan2(b[1] - a[1], b[0] - a[0])
            if t < start:  # standing before this leg (the start, or a pause)
                x, y = a
                break
            if t < start + duration:
                f = (t - start) / duration
                x, y = a + f * (b - a)
                walked += f * duration * self.speed
                return float(x), float(y), heading, 2 * math.pi * walked / _STRIDE, self.speed
            x, y = b
            walked += duration * self.speed
        return float(x), float(y), heading, 2 * math.pi * walked / _STRIDE, 0.0


def unicycle_step(pose, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """The pose ``(x, y, θ)`` after driving ``v`` m/s forward and turning ``omega`` rad/s for ``dt``
    seconds (exact on the arc)."""
    x, y, theta = pose
    if abs(omega) < 1e-9:
        return x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta
    r = v / omega
    theta_new = theta + omega * dt
    return (
        x + r * (math.sin(theta_new) - math.sin(theta)),
        y - r * (math.cos(theta_new) - math.cos(theta)),
        math.atan2(math.sin(theta_new), math.cos(theta_new)),
    )


class FrameTruth(eqx.Module):
    """What the simulator knows about one frame. **Fields:** ``person_camera``: where the body axis meets
    the floor, in the depth camera's frame (x right, y down, z forward, metres); ``person_base``: the
    same point on the floor in the robot's base frame ``(x forward, y left)``; ``visible_fraction``:
    the share of points sampled over the person's front that the camera sees (in the image, not hidden);
    ``person_pixels``: depth pixels that show the person."""

    person_camera: np.ndarray
    person_base: np.ndarray
    visible_fraction: float
    person_pixels: int


class RobotFrame(eqx.Module):
    """One simulated sensor frame. **Fields:** ``depth``: metres, 0 = no measurement, ``(H, W)``
    float32; ``colour``: RGB uint8 on the depth pixels (albedo under a light at the camera);
    ``scan``: laser ranges in metres (``inf``: nothing within range); ``truth``: :class:`FrameTruth`."""

    depth: np.ndarray
    colour: np.ndarray
    scan: np.ndarray
    truth: FrameTruth


def _person_parts(x, y, heading, phase, walking):
    """The person's primitives in the room frame, traced: torso, neck, head, legs, arms (ids 0–6)."""
    dtype = jnp.float32
    f = jnp.stack([jnp.cos(heading), jnp.sin(heading), jnp.zeros((), dtype)])
    lateral = jnp.stack([-jnp.sin(heading), jnp.cos(heading), jnp.zeros((), dtype)])
    up = jnp.array([0.0, 0.0, 1.0], dtype)
    base = jnp.stack([x, y, jnp.zeros((), dtype)])
    swing = _SWING * jnp.sin(phase) * walking

    def limb(anchor, angle, half_length, radius, albedo):
        down = -jnp.cos(angle) * up + jnp.sin(angle) * f  # the limb's axis, from its hinge
        R = jnp.stack([lateral, -down, jnp.cross(lateral, -down)], axis=1)
        return Cylinder(RigidTransform(R, anchor + half_length * down), radius, half_length, albedo)

    torso_R = jnp.stack([lateral, -up, jnp.cross(lateral, -up)], axis=1)
    shirt, trousers = (0.25, 0.35, 0.7), (0.15, 0.15, 0.2)
    torso = Cylinder(RigidTransform(torso_R, base + 1.175 * up), TORSO_RADIUS, 0.325, shirt)
    skin = (0.8, 0.62, 0.5)
    neck = Cylinder(RigidTransform(torso_R, base + 1.50 * up), 0.07, 0.06, skin)
    head = Sphere(base + 1.57 * up, 0.10, skin)
    legs = [
        limb(base + _HIP * up + s * 0.09 * lateral, s * swing, _HIP / 2, _LEG_R, trousers) for s in (1, -1)
    ]
    arms = [
        limb(base + _SHOULDER * up + s * 0.20 * lateral, -s * swing, _ARM_LENGTH / 2, _ARM_R, shirt)
        for s in (1, -1)
    ]
    return (torso, neck, head, *legs, *arms)


def _body_samples(x: float, y: float, toward_camera: np.ndarray) -> np.ndarray:
    """Points on the person's front, 8 heights × 3 offsets across the line of sight, ``(24, 3)``."""
    across = np.array([-toward_camera[1], toward_camera[0], 0.0])
    front = np.array([toward_camera[0], toward_camera[1], 0.0]) * TORSO_RADIUS
    axis = np.stack([np.full(8, x), np.full(8, y), np.linspace(0.15, 1.6, 8)], axis=1)
    offsets = np.array([-0.12, 0.0, 0.12])
    return (axis[:, None, :] + offsets[None, :, None] * across + front).reshape(-1, 3)


def _ray_footprint_distances(origin, directions, obstacles, circles) -> np.ndarray:
    """Distance along each floor ray ``origin + s·direction`` (``(N, 2)`` unit directions) to the first
    footprint it meets: the :class:`Obstacle` s and extra ``circles`` ``(x, y, r)``; ``inf`` on a miss."""
    best = np.full(len(directions), np.inf)

    def circle(cx, cy, r):
        o = np.asarray(origin) - (cx, cy)
        b = directions @ o
        disc = b * b - (o @ o - r * r)
        root = np.sqrt(np.maximum(disc, 0.0))
        near, far = -b - root, -b + root
        s = np.where(near > 0, near, np.where(far > 0, 0.0, np.inf))
        return np.where(disc > 0, s, np.inf)

    for o in obstacles:
        if o.kind == "cylinder":
            best = np.minimum(best, circle(o.x, o.y, o.size[0]))
            continue
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        R = np.array([[c, s], [-s, c]])  # room → box axes
        p, d = R @ (np.asarray(origin) - (o.x, o.y)), directions @ R.T
        half = np.array(o.size[:2]) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - p) / d, (half - p) / d
        lo, hi = np.nanmax(np.minimum(t1, t2), axis=1), np.nanmin(np.maximum(t1, t2), axis=1)
        hit = hi >= np.maximum(lo, 0.0)
        best = np.minimum(best, np.where(hit, np.maximum(lo, 0.0), np.inf))
    for cx, cy, r in circles:
        best = np.minimum(best, circle(cx, cy, r))
    return best


def _cos_incidence(rays, distance):
    """``|cos|`` of the angle between each ray and the surface it hits, the surface normal taken from the
    cross product of the point cloud's differences to the next pixel right and down."""
    points = rays * distance[..., None]
    du = jnp.concatenate([points[:, 1:] - points[:, :-1], points[:, -1:] - points[:, -2:-1]], axis=1)
    dv = jnp.concatenate([points[1:] - points[:-1], points[-1:] - points[-2:-1]], axis=0)
    normal = jnp.cross(du, dv)
    length = jnp.sqrt(jnp.sum(normal * normal, axis=-1))
    return jnp.abs(jnp.sum(normal * rays, axis=-1)) / jnp.maximum(length, 1e-12)


@eqx.filter_jit
def _cast(static_scene, person, T_world_camera, rays):
    """The first hit of every camera ray: its distance and object id (and every object's albedo).

    Only these two per pixel: selecting every primitive's normal and albedo per pixel costs three times
    the casting itself, and both follow from them cheaply (:func:`_measure`).
    """
    scene = (*cast_floats(_person_parts(*person), jnp.float32), *static_scene)
    hit = cast_rays(scene, T_world_camera.t, jnp.einsum("ij,hwj->hwi", T_world_camera.R, rays))
    return hit.distance, hit.object_id, jnp.stack([p.albedo for p in scene])


@eqx.filter_jit
def _measure(distance, object_id, albedo, rays, key, noise):
    """The depth camera's measurement and a shaded colour image from the hits of :func:`_cast`.

    A separate compiled program from the casting on purpose: XLA would otherwise fuse the whole casting
    into each of the many consumers of its result (the edge test's four shifted copies, the normals'
    differences) and repeat it for each, five times slower.
    """
    hit = object_id >= 0
    depth = jnp.where(hit, distance * rays[..., 2], jnp.inf)
    cos = _cos_incidence(rays, jnp.where(hit, distance, 0.0))
    measured = simulate_depth_measurement(
        DepthRender(depth, cos, object_id, rays * distance[..., None]), key, noise
    )
    shade = jnp.where(hit, 0.35 + 0.65 * cos, 0.0)[..., None]
    colour = jnp.round(jnp.clip(255.0 * albedo[jnp.maximum(object_id, 0)] * shade, 0, 255)).astype(jnp.uint8)
    person_pixels = jnp.sum(hit & (object_id < _PERSON_PARTS) & (measured > 0))
    return measured.astype(jnp.float32), colour, person_pixels


@dataclasses.dataclass(frozen=True)
class MobileWorld:
    """A room, a robot and a walking person.

    **Fields:** ``obstacles``: :class:`Obstacle` s (walls included); ``walk``: the person's
    :class:`Walk`; ``camera``: the depth camera (default: the Kinect-v2-like 512×424 lens);
    ``camera_height`` (m), ``camera_pitch_deg`` (down is positive), ``camera_roll_deg`` (about the optical
    axis) and ``camera_forward`` (m ahead of the base's centre): the camera's mounting;
    ``laser_height`` (m), ``laser_beams`` over ``laser_fov_deg`` centred ahead, ``laser_range`` (m);
    ``robot_radius`` (m): the base's footprint; ``noise``: the depth camera's noise model.
    """

    obstacles: tuple[Obstacle, ...]
    walk: Walk
    camera: Camera | None = None
    camera_height: float = 0.9
    camera_pitch_deg: float = 0.0
    camera_roll_deg: float = 0.0
    camera_forward: float = 0.0
    laser_height: float = 0.25
    laser_beams: int = 271
    laser_fov_deg: float = 270.0
    laser_range: float = 8.0
    robot_radius: float = 0.22
    noise: KinectNoise = KinectNoise()
    scale: float = 1.0

    def __post_init__(self):
        if self.camera is None:
            object.__setattr__(self, "camera", _scaled_kinect(self.scale))
        camera = self.camera
        object.__setattr__(self, "_rays", camera_rays(camera, 1)[..., 0, :].astype(jnp.float32))
        floor = Plane(RigidTransform(np.eye(3), np.zeros(3)), albedo=(0.45, 0.42, 0.38))
        static = (*(o.primitive() for o in self.obstacles), floor)
        object.__setattr__(self, "_static", cast_floats(static, jnp.float32))

    @property
    def laser_angles(self) -> np.ndarray:
        """Beam bearings in the base frame, radians (0 ahead, counter-clockwise positive)."""
        half = math.radians(self.laser_fov_deg) / 2
        return np.linspace(-half, half, self.laser_beams)

    def T_base_camera(self) -> np.ndarray:
        """The camera's mounting, ``4×4``: camera frame (x right, y down, z forward) → base frame."""
        p, r = math.radians(self.camera_pitch_deg), math.radians(self.camera_roll_deg)
        forward = np.array([math.cos(p), 0.0, -math.sin(p)])
        right = np.array([0.0, -1.0, 0.0])
        down = np.cross(forward, right)
        # roll about the optical axis
        right, down = math.cos(r) * right + math.sin(r) * down, -math.sin(r) * right + math.cos(r) * down
        T = np.eye(4)
        T[:3, :3] = np.stack([right, down, forward], axis=1)
        T[:3, 3] = (self.camera_forward, 0.0, self.camera_height)
        return T

    def T_world_base(self, pose) -> np.ndarray:
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[:2, 3] = (x, y)
        return T

    def frame(self, t: float, pose, key) -> RobotFrame:
        """The depth camera's and the laser's view from robot pose ``(x, y, θ)`` at time ``t`` seconds,
        with depth noise drawn from ``key`` (a ``jax.random`` key)."""
        T_world_camera = self.T_world_base(pose) @ self.T_base_camera()
        T_wc = RigidTransform(jnp.asarray(T_world_camera[:3, :3], jnp.float32),
                              jnp.asarray(T_world_camera[:3, 3], jnp.float32))  # fmt: skip
        x, y, heading, phase, speed = self.walk.state(t)
        person = tuple(jnp.asarray(v, jnp.float32) for v in (x, y, heading, phase, float(speed > 0)))
        distance, object_id, albedo = _cast(self._static, person, T_wc, self._rays)
        depth, colour, pixels = _measure(distance, object_id, albedo, self._rays, key, self.noise)
        exact = np.asarray(distance) * np.asarray(self._rays[..., 2])
        T_camera_world = np.linalg.inv(T_world_camera)
        truth = FrameTruth(
            T_camera_world[:3, :3] @ np.array([x, y, 0.0]) + T_camera_world[:3, 3],
            (np.linalg.inv(self.T_world_base(pose)) @ np.array([x, y, 0.0, 1.0]))[:2],
            self._visible_fraction(x, y, T_world_camera, exact),
            int(pixels),
        )
        return RobotFrame(np.asarray(depth), np.asarray(colour), self.scan(t, pose), truth)

    def _visible_fraction(self, x, y, T_world_camera, exact_depth) -> float:
        """The share of :func:`_body_samples` inside the image and not hidden by something nearer."""
        toward = T_world_camera[:2, 3] - (x, y)
        samples = _body_samples(x, y, toward / np.linalg.norm(toward))
        T_camera_world = np.linalg.inv(T_world_camera)
        points = samples @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
        ahead = points[:, 2] > 0.3
        camera = self.camera
        uv = np.asarray(camera.project(jnp.asarray(np.where(ahead[:, None], points, 1.0))))
        u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
        inside = ahead & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
        seen = exact_depth[np.clip(v, 0, camera.height - 1), np.clip(u, 0, camera.width - 1)]
        return float(np.mean(inside & (seen > points[:, 2] - 0.08)))

    def scan(self, t: float, pose) -> np.ndarray:
        """The laser's ranges from pose ``(x, y, θ)`` at time ``t`` (``inf``: nothing within range).

        Every solid here stands upright on the floor, so the laser's plane cuts each in its footprint:
        the obstacles' rectangles and circles, and the person's legs (circles where they cross the
        laser's height)."""
        x, y, heading, phase, speed = self.walk.state(t)
        swing = _SWING * math.sin(phase) * (speed > 0)
        f, lateral = (
            np.array([math.cos(heading), math.sin(heading)]),
            np.array([-math.sin(heading), math.cos(heading)]),
        )
        legs = []
        for side in (1, -1):
            along = math.tan(side * swing) * (_HIP - self.laser_height)
            cx, cy = np.array([x, y]) + side * 0.09 * lateral + along * f
            legs.append((cx, cy, _LEG_R))
        angles = self.laser_angles + pose[2]
        directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        ranges = _ray_footprint_distances(np.array(pose[:2], float), directions, self.obstacles, legs)
        ranges[ranges > self.laser_range] = np.inf
        return ranges

    def clearance(self, pose, t: float) -> float:
        """The gap between the robot's footprint and the nearest obstacle or the person (m; negative:
        they overlap, a collision)."""
        point = np.array([[pose[0], pose[1]]])
        gaps = [o.distance(point)[0] for o in self.obstacles]
        x, y, *_ = self.walk.state(t)
        gaps.append(math.hypot(pose[0] - x, pose[1] - y) - PERSON_RADIUS)
        return float(min(gaps)) - self.robot_radius


def _scaled_kinect(scale: float) -> Camera:
    from ._rigs import scale_camera

    camera = default_rgbd_rig().depth_camera
    return camera if scale == 1.0 else scale_camera(camera, scale)


def room(width: float = 10.0, depth: float = 8.0, height: float = 2.6) -> tuple[Obstacle, ...]:
    """Four walls around ``[0, width] × [0, depth]``, 0.1 m thick."""
    wall = (0.82, 0.8, 0.74)
    return (
        Obstacle("wall", "box", width / 2, -0.05, (width + 0.2, 0.1, height), albedo=wall),
        Obstacle("wall", "box", width / 2, depth + 0.05, (width + 0.2, 0.1, height), albedo=wall),
        Obstacle("wall", "box", -0.05, depth / 2, (0.1, depth, height), albedo=wall),
        Obstacle("wall", "box", width + 0.05, depth / 2, (0.1, depth, height), albedo=wall),
    )


def cabinet(x: float, y: float, yaw: float = 0.0) -> Obstacle:
    """A person-sized cabinet: 0.55 m wide, 0.45 m deep, 1.8 m tall."""
    return Obstacle("cabinet", "box", x, y, (0.55, 0.45, 1.8), yaw, (0.55, 0.4, 0.25))


def pole(x: float, y: float) -> Obstacle:
    """A floor-to-ceiling pole, 0.05 m in radius."""
    return Obstacle("pole", "cylinder", x, y, (0.05, 0.05, 2.6), 0.0, (0.7, 0.7, 0.72))


def crate(x: float, y: float, yaw: float = 0.0, size=(0.6, 0.6, 0.7)) -> Obstacle:
    """A box on the floor (an obstacle the camera may not see but the laser does)."""
    return Obstacle("box", "box", x, y, tuple(size), yaw, (0.5, 0.55, 0.45))


def frame_key(seed: int, k: int):
    """The depth-noise key of frame ``k`` of a run with ``seed``."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), k)


def turning_robot_sequence() -> tuple[MobileWorld, "callable"]:
    """The tracker's test: a robot turning on the spot (and creeping forward) in a room with a cabinet,
    a pole and a crate while the person walks 1.2–4 m away, turns, pauses, leaves the view at the sides
    and is absent for a while. **Returns** ``(world, pose_at)``, ``pose_at(t)`` the robot's pose."""
    obstacles = room() + (cabinet(5.2, 6.2, 0.3), pole(3.4, 6.0), crate(6.5, 1.6), cabinet(4.4, 1.0))
    walk = Walk(
        ((3.0, 4.0), (5.3, 4.6), (4.6, 2.6), (2.7, 2.2), (2.4, 4.9), (4.8, 5.0)),
        speed=0.8,
        pauses=(0.0, 1.0, 0.0, 1.0, 0.0),
        start_s=0.5,
        name="turning-robot",
    )

    def pose_at(t: float):
        return (1.1 + 0.03 * t, 3.7, 0.15 + 1.0 * math.sin(2 * math.pi * t / 11.0))

    return MobileWorld(obstacles, walk), pose_at


def follow_walks(scale: float = 1.0) -> tuple[tuple[MobileWorld, tuple[float, float, float]], ...]:
    """Five scripted walks for the closed loop, each ``(world, robot start pose)``: straight past crates,
    a right-angle turn by a pole, a zigzag between boxes, stop-and-go by a cabinet, and a walk round a
    crate that the robot must steer round. The person starts 1.1 m ahead of the robot."""
    start = (1.4, 4.0, 0.0)
    first = (2.5, 4.0)
    walls = room()
    scenes = (
        (walls + (crate(4.6, 3.0), crate(6.4, 5.1), pole(7.5, 3.1)),
         Walk((first, (8.3, 4.0)), 0.7, start_s=1.0, name="straight")),
        (walls + (pole(6.9, 4.6), crate(4.0, 5.6), cabinet(3.0, 6.9)),
         Walk((first, (6.2, 4.0), (6.2, 6.6), (3.8, 6.8)), 0.7, pauses=(0, 1.0), start_s=1.0, name="turn")),
        (walls + (crate(4.3, 3.0), crate(5.6, 5.3), pole(7.4, 4.0)),
         Walk((first, (4.2, 5.2), (6.0, 3.2), (8.0, 4.8)), 0.6, start_s=1.0, name="zigzag")),
        (walls + (cabinet(6.0, 3.0), crate(3.6, 1.6), pole(7.8, 1.2)),
         Walk((first, (5.0, 4.0), (5.0, 2.2), (8.2, 2.2)), 0.7, pauses=(0, 3.0, 0, 2.0), start_s=1.0, name="stop-and-go")),
        (walls + (crate(5.0, 4.3, size=(0.6, 0.9, 0.6)), pole(2.8, 6.2), cabinet(8.6, 6.5)),
         Walk((first, (4.0, 4.0), (5.0, 5.6), (6.6, 5.4), (7.6, 4.2)), 0.6, start_s=1.0, name="round-a-crate")),
    )  # fmt: skip
    return tuple((MobileWorld(obstacles, walk, scale=scale), start) for obstacles, walk in scenes)
