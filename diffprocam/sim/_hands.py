"""Hands touching and hovering over a flat surface, seen by the simulated depth camera, with ground truth.

The test bed of the projected touch interface: a table-top plane and one or two hands, each a forearm,
a palm, curled fingers and one extended pointing finger, all capsules (a cylinder of radius ``r`` with
hemispherical ends: the usual articulated-hand primitive). A hand is posed from its fingertip: the tip
sphere's centre ``c`` sits ``gap + r`` above the contact point along the surface normal, the finger
runs back from it at the *approach angle* (its pitch against the surface) towards the knuckle, and the
palm and forearm follow, rising more gently towards the user.

Ray casting is NumPy on the pixels of each capsule's bounding box only (the plane is one division per
pixel), so a 512×424 frame costs a fraction of a full-image ray cast; the measurement is then the depth camera's
own model, :func:`~diffprocam.sim.simulate_depth_measurement` (axial noise σ(z), nothing at grazing
incidence, at depth edges and out of range), with extra missing pixels dropped at random.

Ground truth per frame and hand: its state (``"touch"``: the tip sphere rests on the surface;
``"hover"``: it is held 15–40 mm above it; ``"away"``: higher, moving between points; ``"transition"``:
descending or lifting, where a detector may go either way) and the contact point, the tip centre
projected onto the surface, in camera-frame metres.
"""

import dataclasses
import itertools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..models import Camera
from ._depth import DEFAULT_NOISE, DepthRender, KinectNoise, simulate_depth_measurement

SKIN_RGB = (0.80, 0.55, 0.45)
TABLE_RGB = (0.55, 0.55, 0.57)
HAND_STATES = ("away", "hover", "transition", "touch")
_SKIN, _TABLE = np.float32(SKIN_RGB), np.float32(TABLE_RGB)
_BOX_CORNERS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))


@dataclasses.dataclass(frozen=True)
class SurfacePlane:
    """A flat surface in the camera frame. **Fields:** ``R_camera_surface (3, 3)``: columns are the
    surface's x (right), y (down, as the camera sees it) and z (into the surface, away from the camera)
    axes; ``origin (3,)``: a point of the surface, metres. Its normal towards the camera is ``−z``."""

    R_camera_surface: np.ndarray
    origin: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Unit normal pointing out of the surface, towards the camera."""
        return -self.R_camera_surface[:, 2]

    def to_camera(self, xy_height) -> np.ndarray:
        """Camera-frame points of surface coordinates ``(..., 3)`` = ``(x, y, height above)``."""
        q = np.asarray(xy_height, float)
        R = self.R_camera_surface
        return self.origin + q[..., :1] * R[:, 0] + q[..., 1:2] * R[:, 1] + q[..., 2:3] * self.normal

    @classmethod
    def facing_camera(cls, distance_m: float = 1.0, tilt_deg: float = 25.0, azimuth_deg: float = 0.0):
        """A table ``distance_m`` from the camera along its normal, the optical axis meeting it at
        ``tilt_deg`` from the normal; ``azimuth_deg`` turns the direction of the tilt about the axis.
        The surface origin is where the optical axis meets it."""
        tilt, az = np.deg2rad(tilt_deg), np.deg2rad(azimuth_deg)
        axis = np.array([np.cos(az), np.sin(az), 0.0])  # tilt about this in-image axis
        z = np.array([0.0, 0.0, 1.0])
        into = z * np.cos(tilt) + np.cross(axis, z) * np.sin(tilt)  # surface z: the normal into the table
        x = np.array([1.0, 0.0, 0.0]) - into[0] * into
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(into, x), into], axis=1)
        return cls(R, np.array([0.0, 0.0, distance_m / into[2]]))  # where the optical axis meets it


@dataclasses.dataclass(frozen=True)
class Capsule:
    """Segment ``a``–``b`` (camera frame, metres) swept by a sphere of ``radius``."""

    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclasses.dataclass(frozen=True)
class HandPose:
    """One hand, from its fingertip. **Fields:** ``contact (2,)``: surface ``(x, y)`` below the tip
    centre, metres; ``gap``: the tip's height above the surface (0: touching), metres; ``yaw``: the
    pointing direction in the surface plane, radians from the surface's −y axis (the finger points away
    from a user standing at the image bottom); ``approach``: the finger's pitch against the surface,
    radians; ``finger_radius``, metres."""

    contact: np.ndarray
    gap: float
    yaw: float
    approach: float
    finger_radius: float = 0.008

    def capsules(self, surface: SurfacePlane) -> list[Capsule]:
        """The hand as capsules in the camera frame: finger, curled fingers, palm, forearm."""
        r = self.finger_radius
        d = np.array([np.sin(self.yaw), -np.cos(self.yaw), 0.0])  # pointing direction (surface frame)
        side = np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        tip = np.array([*self.contact, self.gap + r])
        back = -np.cos(self.approach) * d + np.sin(self.approach) * up  # along the finger, to the knuckle
        knuckle = tip + 0.072 * back
        palm_pitch = 0.5 * self.approach + np.deg2rad(8.0)
        palm_back = -np.cos(palm_pitch) * d + np.sin(palm_pitch) * up
        palm_down = np.cross(palm_back, side)  # the palm's normal, towards the surface
        palm_down = palm_down if palm_down[2] < 0 else -palm_down
        wrist = knuckle + 0.085 * palm_back
        arm_pitch = np.deg2rad(18.0) + 0.25 * self.approach
        elbow = wrist + 0.42 * (-np.cos(arm_pitch) * d + np.sin(arm_pitch) * up)
        parts = [(tip, knuckle, r)]
        for s in (-0.022, 0.0, 0.022):  # the palm: three capsules side by side
            parts.append((knuckle + s * side, wrist + 0.6 * s * side, 0.013))
        curl = knuckle + 0.010 * palm_back + 0.010 * palm_down
        parts.append((curl + 0.012 * side, curl + 0.040 * side, 0.011))  # middle to little finger, curled
        parts.append((wrist, elbow, 0.032))
        return [Capsule(surface.to_camera(a), surface.to_camera(b), radius) for a, b, radius in parts]

    def contact_camera(self, surface: SurfacePlane) -> np.ndarray:
        """The contact point (tip centre projected onto the surface) in the camera frame."""
        return surface.to_camera(np.array([*self.contact, 0.0]))


@eqx.filter_jit
def _unit_rays(camera: Camera):
    """Unit rays through every pixel centre (one compiled program, not one per array operation)."""
    return camera.rays(camera.pixel_grid())


def _capsule_hit(origin_a, ba, radius, rays):
    """Ray parameter ``t`` (unit rays from the camera centre; ``inf`` on a miss) and the unit normal."""
    oa = -origin_a
    baba = ba @ ba
    bard = rays @ ba
    baoa = ba @ oa
    rdoa = rays @ oa
    oaoa = oa @ oa
    A = baba - bard * bard
    B = baba * rdoa - baoa * bard
    C = baba * oaoa - baoa * baoa - radius * radius * baba
    disc = B * B - A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-B - np.sqrt(disc)) / A
        y = baoa + t * bard
        body = (disc >= 0) & (y > 0) & (y < baba)
        # the hemispherical caps: the sphere at a (y ≤ 0) or at b (y ≥ baba)
        cap_centre = np.where((y <= 0)[:, None], origin_a, origin_a + ba)
        b_ = np.einsum("ij,ij->i", rays, -cap_centre)
        c_ = np.einsum("ij,ij->i", cap_centre, cap_centre) - radius * radius
        h = b_ * b_ - c_
        t_cap = -b_ - np.sqrt(h)
    t = np.where(body, t, np.where(h > 0, t_cap, np.inf))
    t = np.where(np.isfinite(t) & (t > 0), t, np.inf)
    point = rays * np.where(np.isfinite(t), t, 0.0)[:, None]  # normals matter on hits only
    axis_point = origin_a + np.clip(((point - origin_a) @ ba) / baba, 0.0, 1.0)[:, None] * ba
    normal = (point - axis_point) / radius
    return t, normal


class HandRenderer:
    """Renders depth (and a colour image on the same pixels) of a surface and hands for one camera.

    **Arguments:** ``camera``: the depth camera (rays through every pixel centre, its distortion
    included; ``rays``: those unit rays ``(H, W, 3)`` if already computed); ``surface``: a :class:`SurfacePlane`; ``noise``: the depth camera's
    :class:`~diffprocam.sim.KinectNoise`; ``dropout``: fraction of extra pixels without a measurement.
    """

    def __init__(self, camera: Camera, surface: SurfacePlane, noise: KinectNoise = DEFAULT_NOISE,
                 dropout: float = 0.01, rays: np.ndarray | None = None):  # fmt: skip
        self.camera, self.surface, self.noise, self.dropout = camera, surface, noise, float(dropout)
        if rays is None:
            rays = np.asarray(_unit_rays(camera), np.float64)  # (H, W, 3)
        self.rays = rays
        self.shape = rays.shape[:2]
        xn, yn = rays[..., 0] / rays[..., 2], rays[..., 1] / rays[..., 2]
        self._col_range = (xn.min(axis=0), xn.max(axis=0))  # each column's normalised-x range
        self._row_range = (yn.min(axis=1), yn.max(axis=1))
        n = surface.normal
        denom = rays @ n
        with np.errstate(divide="ignore"):
            t_plane = (surface.origin @ n) / denom
        self._t_plane = np.where(t_plane > 0, t_plane, np.inf).astype(np.float32)
        self._cos_plane = np.abs(denom).astype(np.float32)
        self._z_per_t = rays[..., 2].astype(np.float32)
        self._measure = jax.jit(simulate_depth_measurement)

    def with_surface(self, surface: SurfacePlane) -> "HandRenderer":
        """The same camera, rays and noise over another surface."""
        return HandRenderer(self.camera, surface, self.noise, self.dropout, self.rays)

    def _bbox(self, capsule: Capsule):
        """Rows and columns whose rays may meet the capsule (conservative)."""
        corners = np.concatenate(
            [capsule.a + _BOX_CORNERS * capsule.radius, capsule.b + _BOX_CORNERS * capsule.radius]
        )
        corners = corners[corners[:, 2] > 1e-3]
        if corners.size == 0:
            return None
        x, y = corners[:, 0] / corners[:, 2], corners[:, 1] / corners[:, 2]
        cols = np.nonzero((self._col_range[1] >= x.min()) & (self._col_range[0] <= x.max()))[0]
        rows = np.nonzero((self._row_range[1] >= y.min()) & (self._row_range[0] <= y.max()))[0]
        if cols.size == 0 or rows.size == 0:
            return None
        return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)

    def render_exact(self, hands: list[HandPose]):
        """Noiseless ``(t, cos_incidence, hand_id)``: ray length, metres (``inf``: miss); −1: surface."""
        t = self._t_plane.copy()
        cos = self._cos_plane.copy()
        label = np.full(self.shape, -1, np.int16)
        for k, hand in enumerate(hands):
            for capsule in hand.capsules(self.surface):
                box = self._bbox(capsule)
                if box is None:
                    continue
                rays = self.rays[box].reshape(-1, 3)
                t_cap, normal = _capsule_hit(capsule.a, capsule.b - capsule.a, capsule.radius, rays)
                sub_t = t[box].reshape(-1)
                nearer = t_cap < sub_t
                if not nearer.any():
                    continue
                sub_t[nearer] = t_cap[nearer]
                sub_cos = cos[box].reshape(-1)
                sub_cos[nearer] = np.abs(np.einsum("ij,ij->i", normal[nearer], rays[nearer]))
                sub_label = label[box].reshape(-1)
                sub_label[nearer] = k
                t[box], cos[box], label[box] = (a.reshape(t[box].shape) for a in (sub_t, sub_cos, sub_label))
        return t, cos, label

    def render(self, hands: list[HandPose], rng: np.random.Generator, colour: bool = False, projected=None):
        """A measured frame: depth, float32 metres (0: no measurement); with ``colour``, ``(depth,
        colour)``, colour uint8 RGB on the depth pixels, Lambert-shaded skin and table (``projected``:
        what the projector adds on the surface, ``(H, W, 3)`` floats in [0, 1], e.g. a user interface)."""
        t, cos, label = self.render_exact(hands)
        exact = DepthRender(jnp.asarray(t * self._z_per_t), jnp.asarray(cos), jnp.zeros(()), jnp.zeros(()))
        key = jax.random.PRNGKey(int(rng.integers(2**31)))
        depth = np.array(self._measure(exact, key, self.noise))
        depth[rng.random(self.shape, np.float32) < self.dropout] = 0.0
        if not colour:
            return depth
        albedo = np.where((label >= 0)[..., None], np.float32(255) * _SKIN, np.float32(255) * _TABLE)
        light = np.float32(0.35) + np.float32(0.65) * cos[..., None]
        if projected is not None:
            light = light + np.where((label < 0)[..., None], projected, 0.0).astype(np.float32)
        image = albedo * light + rng.standard_normal((*self.shape, 3), np.float32) * np.float32(2.5)
        return depth, np.clip(image, 0, 255).astype(np.uint8)


@dataclasses.dataclass(frozen=True)
class HandTruth:
    """Ground truth of one hand in one frame. **Fields:** ``state`` (one of ``HAND_STATES``);
    ``contact (3,)``: the tip centre projected onto the surface, camera frame, metres; ``gap``: the
    tip's height above the surface, metres; ``approach``: the finger's pitch, radians."""

    state: str
    contact: np.ndarray
    gap: float
    approach: float


@dataclasses.dataclass(frozen=True)
class TouchSequence:
    """A scripted sequence: frame ``k``'s hand poses and their truth.

    **Fields:** ``poses``: per frame, a list of :class:`HandPose` (empty: no hand in view);
    ``truth``: per frame, a list of :class:`HandTruth` in the same order; ``empty_frames``: the frames
    at the start with no hand (the surface alone, for a detector to learn it).
    """

    poses: list
    truth: list
    empty_frames: int

    def __len__(self) -> int:
        return len(self.poses)


def _hand_script(rng, points, surface, hover_range, approach_range, yaw_range, radius, gap_travel=0.07):
    """Frames of one hand visiting ``points`` ``(n, 2)``: travel, hover, tap, lift, per point."""
    poses, states = [], []
    previous = points[0] + np.array([0.0, 0.12])
    for point in points:
        approach = rng.uniform(*np.deg2rad(approach_range))
        yaw = rng.uniform(*np.deg2rad(yaw_range))
        hover = rng.uniform(*hover_range)
        plan = []  # (contact xy, gap, state)
        for s in np.linspace(0, 1, 5):
            plan.append((previous + s * (point - previous), gap_travel, "away"))
        for g in np.linspace(gap_travel, hover, 4)[1:-1]:
            plan.append((point, g, "transition"))
        plan += [(point, hover, "hover")] * 4
        plan += [(point, hover * 0.5, "transition")]
        plan += [(point, 0.0, "touch")] * int(rng.integers(6, 10))
        plan += [(point, 0.5 * hover, "transition"), (point, gap_travel, "transition")]
        for xy, gap, state in plan:
            jitter = rng.normal(0.0, 0.0004, 2) if state in ("touch", "hover") else 0.0
            poses.append(HandPose(np.asarray(xy) + jitter, gap, yaw, approach, radius))
            states.append(state)
        previous = point
    return poses, states


def simulate_touch_sequence(
    surface: SurfacePlane,
    n_points: int = 15,
    hands: int = 1,
    seed: int = 0,
    empty_frames: int = 30,
    area=(0.36, 0.24),
    hover_range=(0.015, 0.040),
    approach_deg=(20.0, 70.0),
    yaw_deg=(-35.0, 35.0),
    points=None,
) -> TouchSequence:
    """A scripted touch sequence: ``empty_frames`` of the bare surface, then each hand taps ``n_points``
    points drawn in an ``area`` ``(w, h)`` metres centred on the surface origin, hovering 15–40 mm above
    each before touching it, at approach angles ``approach_deg`` and pointing directions ``yaw_deg``.

    Two hands work side by side (left and right halves of the area) at the same time, so their touches
    overlap in time: multi-touch. The hand with fewer frames waits out of view. ``points``: the surface
    ``(x, y)`` points ``(n, 2)`` one hand taps in this order, instead of random ones.
    """
    if hands not in (1, 2):
        raise ValueError(f"hands: expected 1 or 2, got {hands}")
    rng = np.random.default_rng(seed)
    w, h = area
    scripts = []
    for k in range(hands):
        x0, x1 = (-w / 2, w / 2) if hands == 1 else ((-w / 2, -0.04) if k == 0 else (0.04, w / 2))
        if points is not None:
            if hands != 1:
                raise ValueError("points: give the points of one hand (hands=1)")
            chosen = np.asarray(points, float)
        else:
            chosen = np.stack([rng.uniform(x0, x1, n_points), rng.uniform(-h / 2, h / 2, n_points)], axis=1)
        radius = rng.uniform(0.007, 0.009)
        scripts.append(_hand_script(rng, chosen, surface, hover_range, approach_deg, yaw_deg, radius))
    length = max(len(p) for p, _ in scripts)
    poses = [[] for _ in range(empty_frames)]
    truth = [[] for _ in range(empty_frames)]
    for k in range(length):
        frame_poses, frame_truth = [], []
        for script_poses, script_states in scripts:
            if k < len(script_poses):
                pose, state = script_poses[k], script_states[k]
                frame_poses.append(pose)
                frame_truth.append(HandTruth(state, pose.contact_camera(surface), pose.gap, pose.approach))
        poses.append(frame_poses)
        truth.append(frame_truth)
    return TouchSequence(poses, truth, empty_frames)
