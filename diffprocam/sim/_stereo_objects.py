"""Table-top scenes of coloured objects for the stereo camera pair + projector (Shen et al. 2013, §IV–V).

:func:`table_stereo_procam_rig` is a robot head looking down at a table: two pinhole cameras 25 cm
apart, 55 cm above the table top, looking down in parallel at the table 75 cm ahead (each camera then
has a 25 cm wide strip of table the other does not see), and a projector midway
between them and 8 cm higher, aimed at the same point (the left camera's frame is the world frame, as
in :class:`~diffprocam.sim.StereoProcamRig`). The lenses are undistorted so the rig is exactly the
trifocal model ``P1 = K1[I | 0]``.

:func:`stereo_object_scene` places 3–6 coloured boxes, standing cylinders and balls on a wood-textured
table in front of a wall: some overlap in the images (one occludes another), and, when asked, some lie
where only one camera sees them (outside the other's field of view). :func:`trace_stereo_objects`
casts every camera pixel and every projector pixel into the scene once (first hit, surface normal,
albedo, the projector pixel that lights the point and its irradiance with shadows), so that
:meth:`StereoObjectScene.capture` renders both cameras under any projector image with numpy alone:
room light (a hemispherical sky term ``a + b·max(0, n·up)``) plus the projector's light. The ground
truth is the object id of every pixel of both cameras and of the projector (what each projector pixel
lights first), :attr:`StereoObjectScene.visibility` says which camera sees which object, and
:meth:`StereoObjectScene.gray_stripes` renders the projector's Gray-code stripes in both cameras (the
images the stripe disparity of :mod:`diffprocam.perceive` decodes).
"""

import dataclasses

import cv2
import jax.numpy as jnp
import numpy as np

from ..models import Camera, Projector, RigidTransform, so3_exp
from ._rigs import _aim_projector, _look_at, scale_camera
from ._scene import Box, Cylinder, Plane, Sphere
from ._stereo_rigs import StereoProcamRig

# Saturated albedos, one per object: the colour channel of a saliency model picks them off the table.
OBJECT_COLOURS = {
    "red": (0.85, 0.12, 0.10),
    "green": (0.12, 0.70, 0.18),
    "blue": (0.12, 0.22, 0.85),
    "yellow": (0.88, 0.80, 0.10),
    "magenta": (0.80, 0.12, 0.75),
    "cyan": (0.10, 0.75, 0.80),
    "orange": (0.92, 0.45, 0.08),
}
TABLE_ALBEDO = (0.52, 0.40, 0.28)
WALL_ALBEDO = (0.55, 0.55, 0.52)
# The table top is the plane y = 0 of the room frame (x right, y down, z forward; metres); the wall
# stands at z = WALL_Z behind it.
WALL_Z = 1.8
UP_ROOM = np.array([0.0, -1.0, 0.0])
# The minimum number of pixels of an object that makes it "visible" to a camera in the ground truth.
MIN_VISIBLE_PX = 60


def table_stereo_procam_rig(scale: float = 1.0) -> tuple[StereoProcamRig, RigidTransform]:
    """The table-top rig (module docstring): 640×480 cameras and a 640×400 projector at ``scale = 1``.

    **Returns:** ``(rig, T_left_room)``: the :class:`StereoProcamRig` (world = left camera) and the
    transform from the room frame (table top ``y = 0``) into the left camera's frame.
    """
    left = Camera(600.0, 600.0, 319.5, 239.5, 640, 480)
    right = Camera(604.0, 603.0, 321.0, 238.0, 640, 480)
    projector = Projector.from_throw_ratio(640, 400, 1.2, lens_shift=(0.0, 0.25))
    target = np.array([0.0, 0.0, 0.75])
    poses = []
    for centre in ((-0.125, -0.55, 0.0), (0.125, -0.55, 0.0)):
        R = _look_at(target + (centre[0], 0.0, 0.0) - np.asarray(centre))  # parallel optical axes
        poses.append(RigidTransform(jnp.asarray(R), jnp.asarray(centre, dtype=float)))
    T_room_left, T_room_right = poses
    T_projector_room = _aim_projector(projector, centre=(0.0, -0.63, -0.02), target=target)
    if scale != 1.0:
        left, right, projector = (scale_camera(d, scale) for d in (left, right, projector))
    rig = StereoProcamRig(
        left, right, projector, T_room_right.inverse() @ T_room_left, T_projector_room @ T_room_left
    )
    return rig, T_room_left.inverse()


@dataclasses.dataclass(frozen=True)
class TableObject:
    """One object of a scene: ``kind`` (``"box"``, ``"cylinder"``, ``"ball"``), ``colour`` (a key of
    :data:`OBJECT_COLOURS`), ``centre_room`` (metres, room frame), ``size`` (its half extents along the
    room axes for a box, ``(radius, half height, radius)`` for a cylinder, ``(r, r, r)`` for a ball) and
    ``yaw`` (radians about the vertical)."""

    kind: str
    colour: str
    centre_room: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0

    def primitive(self, T_world_room: RigidTransform):
        """The :mod:`diffprocam.sim` primitive of this object in the world (left-camera) frame."""
        R_room = np.asarray(so3_exp(jnp.array([0.0, self.yaw, 0.0])))
        T_world_object = T_world_room @ RigidTransform(jnp.asarray(R_room), jnp.asarray(self.centre_room))
        albedo = OBJECT_COLOURS[self.colour]
        if self.kind == "box":
            return Box(T_world_object, self.size, albedo)
        if self.kind == "cylinder":
            return Cylinder(T_world_object, self.size[0], self.size[1], albedo)
        if self.kind == "ball":
            return Sphere(T_world_object.t, self.size[0], albedo)
        raise ValueError(f"kind: expected box, cylinder or ball, got {self.kind!r}")


def _table_and_wall(T_world_room: RigidTransform) -> tuple[Plane, Plane]:
    # The table: the room plane y = 0 (its frame's z axis points up, so x stays x and y is room z).
    R_table = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    table = Plane(
        T_world_room @ RigidTransform(jnp.asarray(R_table), jnp.zeros(3)),
        (-1.2, 1.2, 0.1, WALL_Z),
        TABLE_ALBEDO,
    )
    wall = Plane(
        T_world_room @ RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, WALL_Z])), (-2.0, 2.0, -1.5, 0.0),
        WALL_ALBEDO,
    )  # fmt: skip
    return table, wall


def _table_texture(point_room: np.ndarray) -> np.ndarray:
    """A wood grain on the table: albedo factors (…,) about 1, from the room-frame hit points."""
    x, z = point_room[..., 0], point_room[..., 2]
    grain = np.sin(55.0 * x + 4.0 * np.sin(6.0 * z) + 2.0 * np.sin(17.0 * z + 1.3))
    fine = np.sin(210.0 * x + 9.0 * z) * np.sin(37.0 * z - 3.0 * x)
    return 1.0 + 0.10 * grain + 0.04 * fine


_EPS_T = 1e-6


def _local(T_world_local: RigidTransform, origins: np.ndarray, directions: np.ndarray):
    R, t = np.asarray(T_world_local.R, float), np.asarray(T_world_local.t, float)
    return (origins - t) @ R, directions @ R, R


def _first_positive(t_near, t_far):
    return np.where(t_near > _EPS_T, t_near, np.where(t_far > _EPS_T, t_far, np.inf))


def _intersect(primitive, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter ``t`` ``(n,)`` (``inf`` on a miss) and world normal ``(n, 3)`` of the first hit of
    each ray with one :mod:`diffprocam.sim` primitive: the same surfaces as their ``intersect``
    methods, in numpy (a scene traced once per frame does not pay JAX's compilation of every new scene)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if isinstance(primitive, Sphere):
            oc = origins - np.asarray(primitive.centre)
            b = np.einsum("ni,ni->n", oc, directions)
            disc = b * b - (np.einsum("ni,ni->n", oc, oc) - float(primitive.radius) ** 2)
            root = np.sqrt(np.maximum(disc, 0.0))
            t = np.where(disc > 0, _first_positive(-b - root, -b + root), np.inf)
            p = origins + np.where(np.isfinite(t), t, 0.0)[:, None] * directions
            return t, (p - np.asarray(primitive.centre)) / float(primitive.radius)
        if isinstance(primitive, Plane):
            o, d, R = _local(primitive.T_world_plane, origins, directions)
            t = -o[:, 2] / d[:, 2]
            p = o + t[:, None] * d
            x0, x1, y0, y1 = np.asarray(primitive.bounds)
            inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
            t = np.where(inside & (t > _EPS_T), t, np.inf)
            n = np.zeros_like(d)
            n[:, 2] = -np.sign(d[:, 2])
            return t, n @ R.T
        if isinstance(primitive, Box):
            o, d, R = _local(primitive.T_world_box, origins, directions)
            h = np.asarray(primitive.half_extents)
            t1, t2 = (-h - o) / d, (h - o) / d
            t_lo, t_hi = np.minimum(t1, t2), np.maximum(t1, t2)
            t_near, t_far = t_lo.max(axis=1), t_hi.min(axis=1)
            t = np.where(t_far >= t_near, _first_positive(t_near, t_far), np.inf)
            axis = np.argmax(t_lo, axis=1)
            n = np.zeros_like(d)
            n[np.arange(len(d)), axis] = -np.sign(d[np.arange(len(d)), axis])
            return t, n @ R.T
        if isinstance(primitive, Cylinder):
            o, d, R = _local(primitive.T_world_cylinder, origins, directions)
            r, h = float(primitive.radius), float(primitive.half_height)
            a = d[:, 0] ** 2 + d[:, 2] ** 2
            b = o[:, 0] * d[:, 0] + o[:, 2] * d[:, 2]
            disc = b * b - a * (o[:, 0] ** 2 + o[:, 2] ** 2 - r**2)
            ok = (disc > 0) & (a > 1e-12)
            root = np.sqrt(np.maximum(disc, 0.0))

            def side(t):
                return np.where(ok & (t > _EPS_T) & (np.abs(o[:, 1] + t * d[:, 1]) <= h), t, np.inf)

            def cap(y):
                t = (y - o[:, 1]) / d[:, 1]
                p = o + t[:, None] * d
                return np.where((t > _EPS_T) & (p[:, 0] ** 2 + p[:, 2] ** 2 <= r**2), t, np.inf)

            candidates = np.stack([side((-b - root) / a), side((-b + root) / a), cap(-h), cap(h)])
            which = np.argmin(candidates, axis=0)
            t = candidates.min(axis=0)
            p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
            n = np.stack([p[:, 0] / r, np.zeros_like(t), p[:, 2] / r], axis=1)
            n[which >= 2] = 0.0
            n[which == 2, 1], n[which == 3, 1] = -1.0, 1.0
            return t, n @ R.T
    raise TypeError(f"scene: unsupported primitive {type(primitive).__name__}")


def _cast(scene, origins: np.ndarray, directions: np.ndarray):
    """First hits: ``t`` ``(n,)``, object index ``(n,)`` (−1: miss), world normal ``(n, 3)``."""
    hits = [_intersect(p, origins, directions) for p in scene]
    ts = np.stack([t for t, _ in hits])
    best = np.argmin(ts, axis=0)
    t = ts[best, np.arange(len(best))]
    normal = np.stack([n for _, n in hits])[best, np.arange(len(best))]
    normal = normal * np.where(np.einsum("ni,ni->n", normal, directions) > 0, -1.0, 1.0)[:, None]
    return t, np.where(np.isfinite(t), best, -1), normal


def _trace_view(scene, origin, directions, rig: StereoProcamRig, reference_distance: float = 0.75):
    """Per ray: hit point, object index, normal, irradiance from the projector (incidence, fall-off,
    frustum, shadow rays towards its centre) and projector pixel; as ``trace_geometry`` does."""
    origins = np.broadcast_to(origin, directions.shape)
    t, ids, normal = _cast(scene, origins, directions)
    point = origins + np.where(np.isfinite(t), t, 0.0)[:, None] * directions
    T_pw = rig.T_projector_left
    R, tt = np.asarray(T_pw.R, float), np.asarray(T_pw.t, float)
    p_proj = point @ R.T + tt
    centre = -R.T @ tt
    to_projector = centre - point
    distance = np.linalg.norm(to_projector, axis=1)
    cos_incidence = np.einsum("ni,ni->n", normal, to_projector) / distance
    K = np.asarray(rig.projector.K, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p_proj @ K.T)[:, :2] / p_proj[:, 2:]
    w, h = rig.projector.width, rig.projector.height
    inside = (uv[:, 0] > -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] > -0.5) & (uv[:, 1] < h - 0.5)
    lit = (ids >= 0) & (p_proj[:, 2] > 1e-6) & inside & (cos_incidence > 0)
    shadow_dir = to_projector / distance[:, None]
    idx = np.flatnonzero(lit)
    blocker, _, _ = _cast(scene, point[idx] + 1e-5 * shadow_dir[idx], shadow_dir[idx])
    lit[idx] &= ~(blocker < distance[idx] - 2e-5)
    irradiance = np.where(lit, cos_incidence * (reference_distance / distance) ** 2, 0.0)
    return point, ids, normal, irradiance, uv


def _camera_directions(device) -> np.ndarray:
    """Unit rays ``(H, W, 3)`` of every pixel centre of a pinhole device in its own frame."""
    u, v = np.meshgrid(np.arange(device.width, dtype=float), np.arange(device.height, dtype=float))
    K = np.asarray(device.K)
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@dataclasses.dataclass(frozen=True, eq=False)
class CameraView:
    """What one camera sees, per pixel ``(H, W)``: ``object_id`` (−1: table, wall or nothing; else the
    index into :attr:`StereoObjectScene.objects`), ``albedo`` ``(H, W, 3)`` (textured), ``sky`` (room
    light on the surface, the hemispherical term), ``irradiance`` (projector light per unit radiance,
    0 where shadowed or outside the projection), ``projector_uv`` ``(H, W, 2)``, ``depth`` (z, metres)."""

    object_id: np.ndarray
    albedo: np.ndarray
    sky: np.ndarray
    irradiance: np.ndarray
    projector_uv: np.ndarray
    depth: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class StereoObjectScene:
    """A traced table-top scene: the rig, its objects, both cameras' :class:`CameraView` s and the
    projector's ground truth ``projector_ids`` ``(Hp, Wp)`` (the object each projector pixel lights first,
    −1 for the table and the wall).

    Rendering (:meth:`capture`) is numpy over the traced views: any number of projector images at
    almost no cost, which is what spotlight verification needs.
    """

    rig: StereoProcamRig
    T_left_room: RigidTransform
    objects: tuple[TableObject, ...]
    views: tuple[CameraView, CameraView]
    projector_ids: np.ndarray
    room_light: float = 0.55
    projector_gain: float = 0.9
    noise_sigma: float = 1.5

    @property
    def masks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground-truth object ids of the left camera, the right camera and the projector."""
        return self.views[0].object_id, self.views[1].object_id, self.projector_ids

    @property
    def visibility(self) -> np.ndarray:
        """``(n_objects, 2)`` booleans: whether the left / right camera sees at least
        :data:`MIN_VISIBLE_PX` pixels of each object."""
        counts = [np.bincount(v.object_id[v.object_id >= 0], minlength=len(self.objects)) for v in self.views]
        return np.stack(counts, axis=1) >= MIN_VISIBLE_PX

    def object_centres(self) -> np.ndarray:
        """The objects' centres ``(n, 3)`` in the world (left-camera) frame, metres."""
        centres = np.array([o.centre_room for o in self.objects], float).reshape(-1, 3)
        return np.asarray(self.T_left_room.apply(jnp.asarray(centres)))

    def capture(
        self, projector_image: np.ndarray | None = None, seed: int = 0, room_light: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The 8-bit RGB images ``(H, W, 3)`` of both cameras under ``projector_image``.

        **Arguments:** ``projector_image``: ``(Hp, Wp)`` grey or ``(Hp, Wp, 3)`` RGB, uint8 or floats in
        [0, 1] (``None``: the projector shows black); ``seed``: the sensor noise (Gaussian,
        :attr:`noise_sigma` grey levels); ``room_light``: the room light's level (default
        :attr:`room_light`; 0 for a dark room).
        """
        rng = np.random.default_rng(seed)
        light = self.room_light if room_light is None else room_light
        out = []
        for view in self.views:
            radiance = light * view.sky[..., None]
            if projector_image is not None:
                radiance = radiance + self.projector_gain * view.irradiance[..., None] * _sample(
                    projector_image, view.projector_uv, view.irradiance > 0
                )
            value = 255.0 * view.albedo * radiance + self.noise_sigma * rng.standard_normal(view.albedo.shape)
            out.append(np.clip(np.round(value), 0, 255).astype(np.uint8))
        return out[0], out[1]

    def gray_stripes(self, manifest_images: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Both cameras' grey images ``(N, H, W)`` uint8 of the projector images ``manifest_images``
        ``(N, Hp, Wp)`` (e.g. :func:`~diffprocam.structured_light.gray_code_patterns`), in a dim room."""
        frames = [
            self.capture(image, seed=seed + i, room_light=0.1) for i, image in enumerate(manifest_images)
        ]
        grey = [np.stack([f[k].mean(axis=-1) for f in frames]).round().astype(np.uint8) for k in (0, 1)]
        return grey[0], grey[1]


def _sample(image: np.ndarray, uv: np.ndarray, lit: np.ndarray) -> np.ndarray:
    """``image`` at the projector pixels ``uv`` (nearest pixel: a projector pixel is a flat square of
    light), as floats in [0, 1], RGB ``(H, W, 3)``; 0 where not ``lit``."""
    image = np.asarray(image)
    scale = 255.0 if image.dtype == np.uint8 else 1.0
    if image.ndim == 2:
        image = image[..., None]
    h, w = image.shape[:2]
    u = np.clip(np.round(np.nan_to_num(uv[..., 0])), 0, w - 1).astype(int)
    v = np.clip(np.round(np.nan_to_num(uv[..., 1])), 0, h - 1).astype(int)
    values = image[v, u].astype(np.float64) / scale
    values = np.broadcast_to(values, uv.shape[:2] + (3,))
    return np.where(lit[..., None], values, 0.0)


def trace_stereo_objects(
    rig: StereoProcamRig, T_left_room: RigidTransform, objects: tuple[TableObject, ...], **options
) -> StereoObjectScene:
    """Trace ``objects`` on the table in front of the wall for both cameras and the projector.

    **Arguments:** ``rig``, ``T_left_room``: :func:`table_stereo_procam_rig`; ``objects``: the
    :class:`TableObject` s; ``options``: :class:`StereoObjectScene`'s rendering fields.
    """
    table, wall = _table_and_wall(T_left_room)
    scene = (*(o.primitive(T_left_room) for o in objects), table, wall)
    n = len(objects)
    T_room_left = np.asarray(T_left_room.inverse().matrix())
    up_world = np.asarray(T_left_room.R) @ UP_ROOM
    views = []
    for camera, T_camera_world in zip(rig.cameras, rig.T_cameras_world, strict=True):
        T_world_camera = T_camera_world.inverse()
        shape = (camera.height, camera.width)
        directions = _camera_directions(camera).reshape(-1, 3) @ np.asarray(T_world_camera.R).T
        origin = np.asarray(T_world_camera.t, float)
        point, ids, normal, irradiance, uv = _trace_view(scene, origin, directions, rig)
        albedo = np.zeros((len(ids), 3))
        for k, primitive in enumerate(scene):
            albedo[ids == k] = np.asarray(primitive.albedo)
        on_table = ids == n
        point_room = point @ T_room_left[:3, :3].T + T_room_left[:3, 3]
        albedo[on_table] *= _table_texture(point_room[on_table])[:, None]
        depth = (point - origin) @ np.asarray(T_world_camera.R)[:, 2]
        views.append(
            CameraView(
                object_id=np.where(ids < n, ids, -1).astype(np.int32).reshape(shape),
                albedo=albedo.reshape(shape + (3,)),
                sky=(0.55 + 0.45 * np.clip(normal @ up_world, 0.0, 1.0)).reshape(shape),
                irradiance=irradiance.reshape(shape),
                projector_uv=uv.reshape(shape + (2,)),
                depth=np.where(ids >= 0, depth, np.inf).reshape(shape),
            )
        )
    T_world_projector = rig.T_projector_left.inverse()
    directions = _camera_directions(rig.projector).reshape(-1, 3) @ np.asarray(T_world_projector.R).T
    _, projector_ids, _ = _cast(
        scene, np.broadcast_to(np.asarray(T_world_projector.t, float), directions.shape), directions
    )
    projector_ids = projector_ids.reshape(rig.projector.height, rig.projector.width)
    options.setdefault("room_light", 0.55)
    return StereoObjectScene(
        rig,
        T_left_room,
        tuple(objects),
        tuple(views),
        np.where(projector_ids < n, projector_ids, -1),
        **options,
    )


def _random_object(rng: np.random.Generator, colour: str, x: float, z: float) -> TableObject:
    kind = rng.choice(["box", "cylinder", "ball"], p=[0.45, 0.35, 0.2])
    if kind == "box":
        size = (rng.uniform(0.025, 0.05), rng.uniform(0.03, 0.07), rng.uniform(0.025, 0.05))
    elif kind == "cylinder":
        r = rng.uniform(0.022, 0.04)
        size = (r, rng.uniform(0.04, 0.08), r)
    else:
        r = rng.uniform(0.03, 0.045)
        size = (r, r, r)
    return TableObject(str(kind), colour, (x, -size[1], z), size, float(rng.uniform(0, np.pi)))


def stereo_object_scene(
    seed: int = 0, n_objects: int | None = None, one_camera_only: int = 1, occluding: bool = True,
    scale: float = 0.5,
) -> StereoObjectScene:  # fmt: skip
    """A random table-top scene of 3–6 objects (deterministic in ``seed``), traced.

    **Arguments:**

    - ``n_objects``: how many objects (default: 3–6 at random), distinct colours; 0 for an empty table.
    - ``one_camera_only``: how many of them are placed where only one camera sees them (the left
      camera's far left edge or the right camera's far right edge, outside the other camera's view).
    - ``occluding``: put one object right behind another as the cameras see them (it is partly hidden).
    - ``scale``: image scale of :func:`table_stereo_procam_rig` (0.5: 320×240 cameras).

    **Returns:** a :class:`StereoObjectScene`; :attr:`~StereoObjectScene.visibility` is the truth of
    which camera sees which object.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 7)) if n_objects is None else int(n_objects)
    if not 0 <= n <= len(OBJECT_COLOURS):
        raise ValueError(f"n_objects: expected 0 to {len(OBJECT_COLOURS)}, got {n}")
    if not 0 <= one_camera_only <= n:
        raise ValueError(f"one_camera_only: expected 0 to {n}, got {one_camera_only}")
    rig, T_left_room = table_stereo_procam_rig(scale)
    colours = [str(c) for c in rng.permutation(list(OBJECT_COLOURS))[:n]]
    devices = [
        (np.asarray(d.K), d.width, d.height, np.asarray(T.matrix()))
        for d, T in ((rig.left, T_left_room), (rig.right, rig.T_right_left @ T_left_room),
                     (rig.projector, rig.T_projector_left @ T_left_room))
    ]  # fmt: skip

    def seen(obj: TableObject, margin: float) -> list[bool]:
        """Whether each device sees all of the object's bounding box (``margin`` px inside), or none."""
        corners = np.array(obj.centre_room) + np.array(obj.size) * np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
        out = []
        for K, width, height, T in devices:
            p = corners @ T[:3, :3].T + T[:3, 3]
            uv = p[:, :2] / p[:, 2:] @ K[:2, :2].T + K[:2, 2]
            inside = (uv[:, 0] > margin) & (uv[:, 0] < width - 1 - margin) & (uv[:, 1] > margin)
            out.append(bool(np.all(inside & (uv[:, 1] < height - 1 - margin))) if margin >= 0
                       else not np.any(inside & (uv[:, 1] < height - 1)))  # fmt: skip
        return out

    def apart(obj: TableObject, others) -> bool:
        r = np.hypot(obj.size[0], obj.size[2])
        return all(
            np.hypot(obj.centre_room[0] - o.centre_room[0], obj.centre_room[2] - o.centre_room[2])
            > 1.3 * (r + np.hypot(o.size[0], o.size[2])) + 0.01
            for o in others
        )

    objects: list[TableObject] = []
    n_shared = n - one_camera_only
    for _ in range(20000):
        if len(objects) == n:
            break
        i = len(objects)
        colour = colours[i]
        if i < n_shared:
            obj = _random_object(rng, colour, rng.uniform(-0.22, 0.22), rng.uniform(0.45, 0.85))
            if i == 1 and occluding:  # right behind the first one, shifted sideways, and taller
                front = objects[0]
                obj = _random_object(rng, colour, front.centre_room[0] + rng.choice([-1, 1]) * 0.05,
                                     front.centre_room[2] + rng.uniform(0.12, 0.16))  # fmt: skip
                size = (obj.size[0], obj.size[1] * 1.5, obj.size[2]) if obj.kind != "ball" else obj.size
                obj = dataclasses.replace(
                    obj, size=size, centre_room=(obj.centre_room[0], -size[1], obj.centre_room[2])
                )
                ok = all(seen(obj, 4.0)) and apart(obj, objects[1:])
            else:
                ok = all(seen(obj, 4.0)) and apart(obj, objects)
        else:
            # Where only one camera sees it: the left camera's left edge or the right camera's right edge.
            side = -1 if (i - n_shared) % 2 == 0 else 1
            obj = _random_object(rng, colour, side * rng.uniform(0.2, 0.5), rng.uniform(0.4, 0.8))
            left, right, _ = seen(obj, 4.0)
            left_none, right_none, _ = seen(obj, -1.0)
            ok = apart(obj, objects) and ((left and right_none) if side < 0 else (right and left_none))
        if ok:
            objects.append(obj)
    else:
        raise ValueError(f"could not place {n} objects on the table (seed {seed})")
    return trace_stereo_objects(rig, T_left_room, tuple(objects))


def fiducial_background(camera, seed: int = 0) -> np.ndarray:
    """A static grey scene behind the gripper's fiducial ``(H, W)`` float in [0, 1]: soft blotches, a
    few tens of pixels across (nothing corner-like that the fiducial's tracker could lock on to)."""
    rng = np.random.default_rng(seed)
    small = rng.uniform(0.35, 0.55, size=(camera.height // 40 + 2, camera.width // 40 + 2))
    return cv2.resize(small, (camera.width, camera.height), interpolation=cv2.INTER_CUBIC).clip(0.0, 1.0)


def render_fiducial(
    camera,
    T_camera_marker: np.ndarray,
    background: np.ndarray,
    square_m: float = 0.03,
    border_m: float = 0.015,
    supersample: int = 4,
    noise_sigma: float = 1.5,
    seed: int = 0,
    blur_px: float = 0.8,
) -> np.ndarray:
    """A camera's grey image ``(H, W)`` uint8 of a 4×4 checkerboard fiducial (squares of ``square_m``, in
    a white border ``border_m`` wide) at ``T_camera_marker`` (4×4; the marker's plane ``z = 0``, centred)
    in front of ``background`` ``(H, W)``; ``supersample²`` point samples per pixel of the marker's
    plane (over its bounding box only), blurred by the lens (Gaussian ``blur_px``), with sensor noise. Its 3×3 inner corners are
    :func:`diffprocam.control.fiducial_grid`."""
    s, b = float(square_m), float(border_m)
    K = np.asarray(camera.K, float)
    T = np.asarray(T_camera_marker, float)
    half = 2 * s + b
    outer = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])

    def project(points):
        p = points @ T[:3, :3].T + T[:3, 3]
        return p[:, :2] / p[:, 2:] @ K[:2, :2].T + K[:2, 2]

    image = np.asarray(background, np.float32).copy()
    corners = project(outer)
    u0, v0 = np.floor(corners.min(axis=0)).astype(int) - 2
    u1, v1 = np.ceil(corners.max(axis=0)).astype(int) + 2
    u0, v0 = max(u0, 0), max(v0, 0)
    u1, v1 = min(u1, camera.width - 1), min(v1, camera.height - 1)
    if u1 > u0 and v1 > v0 and np.all(np.isfinite(corners)):
        # Point samples of the marker's plane through the inverse of its homography H = K [r1 r2 t]:
        # exact (no rasteriser rounding), k² per pixel at the pixel's sub-sample centres.
        k = supersample
        offsets = (np.arange(k) + 0.5) / k - 0.5
        us = (np.arange(u0, u1 + 1)[:, None] + offsets[None]).ravel()[None, :]
        vs = (np.arange(v0, v1 + 1)[:, None] + offsets[None]).ravel()[:, None]
        H_inv = np.linalg.inv(K @ np.stack([T[:3, 0], T[:3, 1], T[:3, 3]], axis=1))
        w_ = H_inv[2, 0] * us + H_inv[2, 1] * vs + H_inv[2, 2]
        x = (H_inv[0, 0] * us + H_inv[0, 1] * vs + H_inv[0, 2]) / w_
        y = (H_inv[1, 0] * us + H_inv[1, 1] * vs + H_inv[1, 2]) / w_
        inside = (np.abs(x) <= half) & (np.abs(y) <= half) & (w_ > 0)
        cell = (np.floor(x / s) + np.floor(y / s)).astype(np.int32) % 2 == 0
        on_checker = (np.abs(x) < 2 * s) & (np.abs(y) < 2 * s)
        value = np.where(on_checker & cell, np.float32(0.08), np.float32(0.92))
        h, w = v1 - v0 + 1, u1 - u0 + 1
        cover = inside.reshape(h, k, w, k).mean(axis=(1, 3))
        marker = np.where(inside, value, np.float32(0.0)).reshape(h, k, w, k).mean(axis=(1, 3))
        image[v0 : v1 + 1, u0 : u1 + 1] = marker + (1.0 - cover) * image[v0 : v1 + 1, u0 : u1 + 1]
        if blur_px > 0:  # the lens' point spread over the marker's window
            a, c = max(v0 - 4, 0), max(u0 - 4, 0)
            window = image[a : v1 + 5, c : u1 + 5]
            image[a : v1 + 5, c : u1 + 5] = cv2.GaussianBlur(window, (0, 0), blur_px)
    noise = np.random.default_rng(seed).standard_normal(image.shape, dtype=np.float32) * np.float32(
        noise_sigma
    )
    return np.clip(np.rint(np.float32(255.0) * image + noise), 0, 255).astype(np.uint8)
