"""The person a mobile robot follows, tracked in its depth images (Claassen et al. 2014, §3.1).

The paper's tracker, step by step, and where it is made robust:

1. **Floor frame (eq. 5).** Every depth pixel is unprojected to a point ``p`` of the camera frame and
   rotated into a *level* frame, ``p_t = R p`` (x right, y down along gravity, z forward and
   horizontal), so that "up" is an axis and the person stands along it. ``R`` is not taken on trust
   from the mounting: the floor plane is fitted in every frame (RANSAC on the points near the expected
   floor, then least squares on the inliers), so a pitching robot or a mounting a few degrees off still
   gets the right floor. No floor in view, or a floor the mounting says is steep, is a status, never a
   guess. Points less than ``floor_clearance_m`` above the floor (the floor itself) and above
   ``max_height_m`` are removed.
2. **Initialisation (eqs. 6–8).** The histogram ``h(d_k)`` of the remaining points' horizontal depths
   is split at ``t_opt = argmax_k δ_l(d_k) + δ_r(d_k)``, the deepest valley between the nearest peak
   and the rest, ``δ_l(d_k) = max_{i<k} h(d_i) − h(d_k)``, ``δ_r(d_k) = max_{i>k} h(d_i) − h(d_k)``;
   the centroid of the pixels nearer than ``t_opt`` gives the seed. The paper assumes the person is that
   nearest object; here a candidate that fails the shape check below is taken out and the histogram
   of what is left is split again (up to ``max_candidates`` times), so a box, a pole or a cabinet in
   front does not capture the tracker.
3. **Seed (eq. 9) and region growing.** Near the predicted centroid ``c``, the seed is the pixel whose
   depth is closest to the last depth, ``s = argmin_{[i,j] ∈ N} |d(i,j) − d_last|``; from it a region
   grows over 4-connected pixels whose depths differ by less than ``τ(z) = grow_step_m +
   grow_step_quadratic · z²``: the steps between body parts (torso to legs, to neck: a few centimetres)
   plus a margin for the sensor's noise, which grows with the square of the distance. The growing runs
   on ``g(z) = ∫ dz / τ(z) = atan(z √(b/a)) / √(a b)`` (``a``, ``b`` the two coefficients), in which one
   unit is that tolerance at every depth, so one fixed-range ``cv2.floodFill`` does it. Parts that the
   growing cannot reach (a leg behind a depth edge, the head above a thin neck) stand on the same spot
   of the floor: the region takes every point within ``body_radius_m`` of its footprint's median.
4. **Verification by PCA.** The region's points are checked to be a person: upright (the principal
   axis of their covariance within ``max_tilt_deg`` of vertical), tall (``min_extent_m`` of height,
   the top between ``min_top_m`` and ``max_height_m`` unless cut by the image), narrow (the chest band
   ``min_width_m``–``max_width_m`` across the line of sight) and with a head (the top
   ``head_band_m`` no wider than ``max_head_width_m``): a pole is too narrow, a cabinet has no head.
   As in the paper, the extent must also not change drastically from the last accepted frame
   (``max_extent_change``); a region that fails is rejected and the tracker re-initialises.
5. **Motion model.** The paper keeps no motion model; here a constant-velocity Kalman filter on the
   floor position (:class:`~diffprocam.perceive.ConstantVelocityKalman`) predicts where to seed, gates
   measurements (a jump it cannot explain is rejected) and carries the track through ``max_coast_s`` of
   occlusion. Given the robot's odometry the filter runs in the odometry frame, so the robot's own turns
   do not look like the person's motion; without it, in the robot's frame with more process noise.

**Position.** The person's position is where the *body axis* (the torso's vertical axis) meets the
floor. The region's points lie on the visible surface, which is nearer than the axis: for an upright
cylinder of radius ``r`` seen from the side, the centroid of the visible surface lies ``π r / 4``
in front of the axis (0.11 m for a 0.14 m torso), so the centroid of the chest band is pushed back
by ``surface_to_axis_m`` along the horizontal line of sight. A body cut by the image's side shows
only the part on the image's side of its axis: its centroid is off the axis across the line of sight,
so that measurement counts only along the line of sight (across it its standard deviation is
``cut_side_sigma_m``) and the motion model carries the rest; a sliver narrower than ``min_width_m`` is
not measured at all.

Nothing here needs a colour image or a static background; the work per frame is NumPy and OpenCV
(``cv2.floodFill``) on every ``stride``-th pixel.
"""

import dataclasses
import math

import cv2
import numpy as np

from ..models import Camera
from ._person_kalman import GATE_99, ConstantVelocityKalman

# Statuses of a frame (PersonTrack.status).
TRACKING = "tracking"  # the person was measured in this frame
COASTING = "coasting"  # not measured; the track is carried by the motion model
SEARCHING = "searching"  # no track: nobody person-like in view
NO_DEPTH = "no_depth"  # (almost) no valid depth pixel
NO_FLOOR = "no_floor"  # no floor plane where the mounting expects it
FLOOR_NOT_LEVEL = "floor_not_level"  # the floor found is steep in the mounting's frame
FAULTS = (NO_DEPTH, NO_FLOOR, FLOOR_NOT_LEVEL)


@dataclasses.dataclass(frozen=True)
class PersonTrackerConfig:
    """Settings of :class:`PersonTracker` (see the module docstring for each step).

    **Mounting:** ``camera_height_m`` above the floor, ``camera_pitch_deg`` (positive: looking down),
    ``camera_roll_deg`` (about the optical axis): the expected pose; the floor fit corrects it by up to
    ``max_floor_tilt_deg`` and ``max_floor_shift_m``. ``stride``: work on every ``stride``-th pixel
    (``None``: every 3rd of a 512-pixel-wide image, proportionally fewer of a smaller one).
    """

    camera_height_m: float = 0.9
    camera_pitch_deg: float = 0.0
    camera_roll_deg: float = 0.0
    max_floor_tilt_deg: float = 12.0
    max_floor_shift_m: float = 0.25
    floor_inlier_m: float = 0.03
    min_floor_points: int = 150
    floor_clearance_m: float = 0.12
    max_height_m: float = 2.1
    max_range_m: float = 6.0
    stride: int | None = None
    min_valid_fraction: float = 0.02
    histogram_bin_m: float = 0.1
    grow_step_m: float = 0.07
    grow_step_quadratic: float = 0.006  # 1/m
    seed_radius_m: float = 0.25
    body_radius_m: float = 0.35
    max_candidates: int = 5
    min_points: int = 60
    max_tilt_deg: float = 25.0
    min_extent_m: float = 0.6
    min_top_m: float = 1.25
    min_width_m: float = 0.16
    max_width_m: float = 0.8
    head_band_m: float = 0.12
    max_head_width_m: float = 0.28
    max_extent_change: float = 0.5
    surface_to_axis_m: float = 0.11
    q_odometry: float = 1.5
    q_robot_frame: float = 8.0
    max_coast_s: float = 1.0
    max_jump_m: float = 0.9
    cut_side_sigma_m: float = 0.3

    def __post_init__(self):
        tilt = math.degrees(
            math.acos(
                math.cos(math.radians(self.camera_pitch_deg)) * math.cos(math.radians(self.camera_roll_deg))
            )
        )
        if tilt >= 60.0:
            raise ValueError(
                f"camera mounting: pitch {self.camera_pitch_deg:g} deg and roll {self.camera_roll_deg:g} deg tilt "
                f"the camera {tilt:.0f} deg from level, so the floor would be (nearly) vertical in its view: "
                "the tracker needs a camera that looks roughly horizontally"
            )
        if not self.camera_height_m > self.floor_clearance_m:
            raise ValueError(
                f"camera_height_m: expected a height above the floor, got {self.camera_height_m}"
            )
        if self.stride is not None and self.stride < 1:
            raise ValueError(f"stride: expected a positive integer, got {self.stride}")


@dataclasses.dataclass(frozen=True)
class BodyShape:
    """The PCA verification's measurements of a region (metres, in the level frame).

    **Fields:** ``points``: how many; ``tilt_deg``: principal axis from vertical; ``bottom``, ``top``:
    2nd and 98th percentile heights above the floor; ``chest_width``, ``head_width``: extent across the
    line of sight of the chest band (0.9–1.45 m) and of the top ``head_band_m``; ``cut_top``,
    ``cut_side``: the region reaches the image's top / a side edge; ``eigenvalues``: of the covariance,
    descending.
    """

    points: int
    tilt_deg: float
    bottom: float
    top: float
    chest_width: float
    head_width: float
    cut_top: bool
    cut_side: bool
    eigenvalues: tuple[float, float, float]

    @property
    def extent(self) -> float:
        return self.top - self.bottom


@dataclasses.dataclass(frozen=True)
class PersonTrack:
    """One frame's answer of :class:`PersonTracker`.

    **Fields:** ``status``: ``"tracking"`` (measured in this frame), ``"coasting"`` (carried by the
    motion model), ``"searching"`` (no track), or a fault: ``"no_depth"``, ``"no_floor"``,
    ``"floor_not_level"``; ``message``: a sentence for people; ``camera``: where the body axis meets the
    floor in the camera frame ``(x, y, z)`` m (``None`` without a track); ``floor``: the same point on
    the floor under the camera, ``(forward, left)`` m; ``velocity``: the person's velocity over the floor
    ``(forward, left)`` m/s, in the robot's current axes; ``covariance``: of ``floor``, ``(2, 2)``;
    ``shape``: the accepted region's :class:`BodyShape`; ``pixels``: region pixels (at ``stride``);
    ``R_level_camera``, ``floor_height``: this frame's eq.-5 rotation and camera height.
    """

    status: str
    message: str = ""
    camera: np.ndarray | None = None
    floor: np.ndarray | None = None
    velocity: np.ndarray | None = None
    covariance: np.ndarray | None = None
    shape: BodyShape | None = None
    pixels: int = 0
    R_level_camera: np.ndarray | None = None
    floor_height: float | None = None

    @property
    def measured(self) -> bool:
        return self.status == TRACKING

    @property
    def has_track(self) -> bool:
        return self.status in (TRACKING, COASTING)


def level_rotation(up_camera: np.ndarray) -> np.ndarray:
    """``R`` of eq. 5: camera coordinates → the level frame (x right, y down along gravity, z forward).

    **Arguments:** ``up_camera``: the floor's unit normal pointing up, in camera coordinates ``(3,)``.
    The level frame's z is the camera's optical axis made horizontal, so the rotation removes pitch and
    roll and keeps the camera's heading.
    """
    down = -np.asarray(up_camera, float) / np.linalg.norm(up_camera)
    forward = np.array([0.0, 0.0, 1.0]) - down[2] * down
    forward /= np.linalg.norm(forward)
    right = np.cross(down, forward)
    return np.stack([right, down, forward])


def mounting_rotation(pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """The level rotation (eq. 5) of a camera pitched down by ``pitch_deg`` and rolled by ``roll_deg``."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    # the floor's up direction seen from the camera: level up is −y; pitch down tilts it towards −z
    up = np.array([0.0, -math.cos(p), -math.sin(p)])  # level up in a camera pitched down by p
    return level_rotation(np.array([math.sin(r) * up[1], math.cos(r) * up[1], up[2]]))  # rolled by r


def histogram_threshold(histogram: np.ndarray) -> int:
    """``k_opt`` of eqs. 6–8: the bin maximising ``δ_l(d_k) + δ_r(d_k)``, the largest rises from bin ``k``
    to the highest bin on its left and on its right (bins with no left or right neighbour are not
    candidates: a valley needs two sides). ``-1`` if there are fewer than three bins."""
    h = np.asarray(histogram, float)
    if h.size < 3:
        return -1
    left = np.maximum.accumulate(h)[:-2]  # max over i ≤ k−1, for k = 1 … K−2
    right = np.maximum.accumulate(h[::-1])[::-1][2:]  # max over i ≥ k+1
    score = (left - h[1:-1]) + (right - h[1:-1])
    return int(np.argmax(score)) + 1


def seed_point(depth: np.ndarray, allowed: np.ndarray, centre, d_last: float, radius: int):
    """Eq. 9: the pixel ``(i, j)`` within ``radius`` of ``centre = (i_c, j_c)`` whose depth is closest to
    ``d_last``, among the ``allowed`` pixels; ``None`` when none is allowed there."""
    h, w = depth.shape
    i_c, j_c = int(round(centre[0])), int(round(centre[1]))
    i0, i1, j0, j1 = (
        max(i_c - radius, 0),
        min(i_c + radius + 1, h),
        max(j_c - radius, 0),
        min(j_c + radius + 1, w),
    )
    if i0 >= i1 or j0 >= j1:
        return None
    window = np.where(allowed[i0:i1, j0:j1], np.abs(depth[i0:i1, j0:j1] - d_last), np.inf)
    k = int(np.argmin(window))
    if not np.isfinite(window.flat[k]):
        return None
    return i0 + k // window.shape[1], j0 + k % window.shape[1]


def tolerance_depth(depth: np.ndarray, step_m: float, quadratic: float) -> np.ndarray:
    """``g(z) = atan(z √(b/a)) / √(a b)`` with ``a = step_m``, ``b = quadratic``: depth re-scaled so that a
    step of one unit is a step of ``τ(z) = a + b z²`` metres at every depth (float32, 0 stays 0)."""
    a, b = float(step_m), float(quadratic)
    return (np.arctan(depth * math.sqrt(b / a)) / math.sqrt(a * b)).astype(np.float32)


def grow_region(scaled_depth: np.ndarray, allowed: np.ndarray, seed, tolerance: float = 1.0) -> np.ndarray:
    """The 4-connected region of ``allowed`` pixels reachable from ``seed`` ``(i, j)`` through steps whose
    values differ by at most ``tolerance`` (``cv2.floodFill`` with a floating range; on
    :func:`tolerance_depth`'s image one unit is the depth tolerance)."""
    h, w = scaled_depth.shape
    mask = np.ones((h + 2, w + 2), np.uint8)
    mask[1:-1, 1:-1] = ~allowed
    flags = 4 | cv2.FLOODFILL_MASK_ONLY | (2 << 8)
    cv2.floodFill(scaled_depth, mask, (int(seed[1]), int(seed[0])), 0, tolerance, tolerance, flags)
    return mask[1:-1, 1:-1] == 2


def body_shape(points: np.ndarray, heights: np.ndarray, across: np.ndarray, cut_top: bool, cut_side: bool,
               head_band_m: float) -> BodyShape:  # fmt: skip
    """PCA and extents of a region: ``points`` ``(N, 3)`` in the level frame, their ``heights`` above the
    floor and coordinate ``across`` the line of sight (see :class:`BodyShape`)."""
    centred = points - points.mean(axis=0)
    eigenvalues, vectors = np.linalg.eigh(centred.T @ centred / max(len(points) - 1, 1))
    axis = vectors[:, -1]
    tilt = math.degrees(math.acos(min(abs(axis[1]), 1.0)))
    bottom, top = np.percentile(heights, [2.0, 98.0])

    def width(band):
        values = across[band]
        return float(np.subtract(*np.percentile(values, [97.0, 3.0]))) if values.size >= 8 else 0.0

    chest = width((heights > 0.9) & (heights < 1.45))
    head = width(heights > top - head_band_m)
    return BodyShape(len(points), tilt, float(bottom), float(top), chest, head, cut_top, cut_side,
                     tuple(float(e) for e in eigenvalues[::-1]))  # fmt: skip


def shape_failure(shape: BodyShape, config: PersonTrackerConfig, previous: BodyShape | None = None) -> str:
    """Why a region is not a person (``""`` when it is): the PCA verification of the module docstring."""
    c = config
    if shape.points < c.min_points:
        return f"{shape.points} points"
    if shape.tilt_deg > c.max_tilt_deg:
        return f"tilted {shape.tilt_deg:.0f} deg"
    if shape.extent < c.min_extent_m:
        return f"{shape.extent:.2f} m tall"
    if shape.top > c.max_height_m or (not shape.cut_top and shape.top < c.min_top_m):
        return f"top at {shape.top:.2f} m"
    if shape.chest_width > c.max_width_m or shape.chest_width < c.min_width_m:
        return f"{shape.chest_width:.2f} m wide"
    if not shape.cut_top and shape.head_width > c.max_head_width_m:
        return f"no head ({shape.head_width:.2f} m wide at the top)"
    if previous is not None and not (
        shape.cut_side or previous.cut_side or shape.cut_top != previous.cut_top
    ):
        change = abs(shape.extent - previous.extent) / max(previous.extent, 1e-6)
        if change > c.max_extent_change:
            return f"height changed by {100 * change:.0f} %"
    return ""


class PersonTracker:
    """The person tracker of the module docstring, one depth frame at a time.

    **Arguments:** ``camera``: the depth camera (its intrinsics and distortion unproject the pixels);
    ``config``: :class:`PersonTrackerConfig`.

    Call :meth:`update` with each depth image; :meth:`reset` forgets the track.
    """

    def __init__(self, camera: Camera, config: PersonTrackerConfig | None = None):
        self.config = config or PersonTrackerConfig()
        self.camera = camera
        # every 3rd pixel of a 512-wide image, as many of a smaller one (the same sampling of the body)
        s = self.stride = self.config.stride or max(1, round(3 * int(camera.width) / 512))
        self.size = (int(camera.width), int(camera.height))
        u, v = np.meshgrid(
            np.arange(0, camera.width, s, dtype=float), np.arange(0, camera.height, s, dtype=float)
        )
        xy = np.asarray(camera.normalized_from_pixel(np.stack([u, v], axis=-1)), float)
        self._xy = xy.astype(np.float32)  # undistorted (x/z, y/z) of every stride-th pixel
        self._K = np.asarray(camera.K, float)
        self._fx = float(self._K[0, 0]) / s  # focal length in stride pixels
        self._dist = np.asarray(camera.dist, float)
        self._R_nominal = mounting_rotation(self.config.camera_pitch_deg, self.config.camera_roll_deg)
        self._rng = np.random.default_rng(0)
        self.reset()

    def reset(self) -> None:
        """Forget the track (the next frame initialises from the depth histogram)."""
        self._filter: ConstantVelocityKalman | None = None
        self._shape: BodyShape | None = None
        self._last_seen = -math.inf
        self._last_time: float | None = None
        self._odom = None
        self._R = self._R_nominal
        self._h = self.config.camera_height_m

    # -- the floor (eq. 5) ------------------------------------------------------------------------
    def _fit_floor(self, points: np.ndarray) -> tuple[str, str]:
        """Fit the floor plane near where the last frame (or the mounting) had it; ``(status, message)``."""
        c = self.config
        sub = points[::2, ::2].reshape(-1, 3)
        sub = sub[sub[:, 2] > 0]
        level = sub @ self._R.T
        near = np.abs(level[:, 1] - self._h) < max(c.max_floor_shift_m, 0.15)
        candidates = sub[near & (level[:, 2] < 5.0)]
        plane = self._ransac_plane(candidates) if len(candidates) >= c.min_floor_points else None
        if plane is None:
            steep = self._ransac_plane(sub) if len(sub) >= c.min_floor_points else None
            if steep is not None:
                up_nominal = -self._R_nominal[1]
                angle = math.degrees(math.acos(min(abs(float(steep[0] @ up_nominal)), 1.0)))
                if angle > 45.0 and abs(steep[1] - c.camera_height_m) < 0.5:
                    return FLOOR_NOT_LEVEL, (
                        f"the largest plane {steep[1]:.2f} m from the camera is {angle:.0f} deg from level: "
                        "if it is the floor, the camera is not mounted as configured (check its pitch and roll)"
                    )
            return NO_FLOOR, f"no floor found about {c.camera_height_m:g} m below the camera"
        normal, height = plane
        up_nominal = -self._R_nominal[1]
        angle = math.degrees(math.acos(min(float(normal @ up_nominal), 1.0)))
        if angle > c.max_floor_tilt_deg:
            return FLOOR_NOT_LEVEL, (
                f"the floor is {angle:.0f} deg from where the mounting puts it (at most "
                f"{c.max_floor_tilt_deg:g}): check the camera's pitch and roll"
            )
        if abs(height - c.camera_height_m) > c.max_floor_shift_m:
            return (
                NO_FLOOR,
                f"the floor found is {height:.2f} m below the camera, not {c.camera_height_m:g} m",
            )
        self._R, self._h = level_rotation(normal), float(height)
        return "", ""

    def _ransac_plane(self, points: np.ndarray, hypotheses: int = 32):
        """``(up normal, camera height)`` of the plane with the most inliers, refitted to them, or ``None``."""
        c = self.config
        if len(points) > 2000:
            points = points[self._rng.choice(len(points), 2000, replace=False)]
        idx = self._rng.integers(0, len(points), (hypotheses, 3))
        a, b, d = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
        n = np.cross(b - a, d - a)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-9
        if not ok.any():
            return None
        n, a = n[ok] / norm[ok, None], a[ok]
        offset = np.sum(n * a, axis=1)
        counts = np.sum(np.abs(points @ n.T - offset) < c.floor_inlier_m, axis=0)
        best = int(np.argmax(counts))
        if counts[best] < c.min_floor_points:
            return None
        inliers = points[np.abs(points @ n[best] - offset[best]) < c.floor_inlier_m]
        centroid = inliers.mean(axis=0)
        normal = np.linalg.svd(inliers - centroid, full_matrices=False)[2][-1]
        if normal @ -self._R_nominal[1] < 0:
            normal = -normal
        return normal, float(-(normal @ centroid))  # the camera (origin) lies above the plane

    # -- segmentation and verification -----------------------------------------------------------
    def _candidate(self, allowed, depth, scaled, level, seed):
        """Grow, measure and verify the region from ``seed``; ``(region, shape, failure)``."""
        grown = grow_region(scaled, allowed, seed)
        if grown.sum() < self.config.min_points:
            return grown, None, f"{int(grown.sum())} points"
        # body parts the growing did not reach (a leg seen past a depth edge, the head above the neck)
        # stand on the same spot of the floor: gather every point within body_radius_m of it
        footprint = np.median(level[grown][:, [0, 2]], axis=0)
        rows, cols = np.nonzero(grown)
        h, w = grown.shape
        # only the image columns the body can cover: ±body_radius_m at the footprint's distance
        margin = int(self.config.body_radius_m * self._fx / max(np.hypot(*footprint) - 0.4, 0.3)) + 2
        c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, w)
        band = level[:, c0:c1]
        near = (band[..., 0] - footprint[0]) ** 2 + (band[..., 2] - footprint[1]) ** 2
        region = grown.copy()
        region[:, c0:c1] |= allowed[:, c0:c1] & (near < self.config.body_radius_m**2)
        pts = level[region]
        centre = pts[:, [0, 2]].mean(axis=0)
        sight = centre / max(np.linalg.norm(centre), 1e-9)
        across = pts[:, 0] * sight[1] - pts[:, 2] * sight[0]
        rows, cols = np.nonzero(region)
        shape = body_shape(pts, self._h - pts[:, 1], across, bool(rows.min() <= 1),
                           bool(cols.min() <= 1 or cols.max() >= w - 2), self.config.head_band_m)  # fmt: skip
        return region, shape, shape_failure(shape, self.config)

    def _measure(self, region, level, shape):
        """The body axis on the floor, ``(forward, left)``: the chest band's centroid pushed back along
        the line of sight (or the whole region's, when the chest band is out of view)."""
        pts = level[region]
        heights = self._h - pts[:, 1]
        chest = (heights > 0.9) & (heights < 1.45)
        use = pts[chest] if chest.sum() >= 10 else pts
        x, z = float(np.mean(use[:, 0])), float(np.mean(use[:, 2]))
        r = math.hypot(x, z)
        k = (r + self.config.surface_to_axis_m) / max(r, 1e-9)
        return np.array([z * k, -x * k])

    def floor_to_camera(self, floor_point) -> np.ndarray:
        """A floor point ``(forward, left)`` of this frame's level frame → camera coordinates."""
        forward, left = floor_point
        level = np.array([-left, self._h, forward])
        return self._R.T @ level

    def _points(self, depth: np.ndarray):
        """The checked image → ``(stride depth, valid mask, points (h, w, 3))``, or a fault track."""
        c = self.config
        depth = np.asarray(depth)
        if depth.ndim != 2 or (depth.shape[1], depth.shape[0]) != self.size:
            raise ValueError(
                f"depth: expected a {self.size[0]}x{self.size[1]} image (the camera's size), got shape {depth.shape}"
            )
        d = depth[:: self.stride, :: self.stride].astype(np.float32)
        valid = np.isfinite(d) & (d > 0)
        d = np.where(valid, d, 0.0).astype(np.float32)
        if valid.mean() < c.min_valid_fraction:
            return PersonTrack(
                NO_DEPTH, f"only {100 * valid.mean():.1f} % of the depth pixels hold a measurement"
            )
        return d, valid, np.concatenate([self._xy * d[..., None], d[..., None]], axis=-1)

    def update_floor(self, depth: np.ndarray) -> PersonTrack | None:
        """Fit this frame's floor (eq. 5) alone, for detectors that find the person otherwise: ``None``,
        or the fault's :class:`PersonTrack`."""
        checked = self._points(depth)
        if isinstance(checked, PersonTrack):
            return checked
        status, message = self._fit_floor(checked[2])
        return PersonTrack(status, message) if status else None

    def pixel_on_floor(self, u: float, v: float, z: float) -> np.ndarray:
        """The body axis on the floor ``(forward, left)`` behind the surface point at full-resolution
        pixel ``(u, v)`` and z-depth ``z`` (this frame's floor)."""
        xy = cv2.undistortPoints(np.array([[[u, v]]], float), self._K, self._dist).reshape(2)
        level = self._R @ np.array([xy[0] * z, xy[1] * z, z])
        r = math.hypot(level[0], level[2])
        k = (r + self.config.surface_to_axis_m) / max(r, 1e-9)
        return np.array([level[2] * k, -level[0] * k])

    def update(self, depth: np.ndarray, timestamp: float, odometry=None) -> PersonTrack:
        """Track the person in one depth image.

        **Arguments:** ``depth``: z-depth in metres ``(H, W)`` of the camera's size (0, NaN, inf: no
        measurement); ``timestamp``: seconds; ``odometry``: the robot's pose ``(x, y, θ)`` in a fixed
        frame at this frame (m, rad), or ``None``.

        **Returns:** a :class:`PersonTrack`.

        **Raises:** ``ValueError`` when the image does not have the camera's size.
        """
        c = self.config
        checked = self._points(depth)  # raises on a wrong size before the clock moves
        dt = 0.0 if self._last_time is None else max(timestamp - self._last_time, 0.0)
        self._last_time = timestamp
        self._follow_odometry(odometry)
        if self._filter is not None:
            self._filter.predict(dt)
        if isinstance(checked, PersonTrack):
            return self._fault(checked.status, checked.message)
        d, valid, points = checked
        status, message = self._fit_floor(points)
        if status:
            return self._fault(status, message)
        level = points @ self._R.T.astype(np.float32)
        heights = self._h - level[..., 1]
        horizontal = np.hypot(level[..., 0], level[..., 2])
        allowed = valid & (heights > c.floor_clearance_m) & (heights < c.max_height_m + 0.3)
        allowed &= horizontal < c.max_range_m
        scaled = tolerance_depth(d, c.grow_step_m, c.grow_step_quadratic)

        found = self._track(allowed, d, scaled, level, timestamp) if self._filter is not None else None
        if found is None and self._filter is None:  # no track to keep: start one anywhere
            found = self._initialise(allowed, d, scaled, level, timestamp)
        if found is not None:
            region, shape, z = found
            self._shape, self._last_seen = shape, timestamp
            return self._report(TRACKING, "", shape, int(region.sum()))
        if self._filter is not None and timestamp - self._last_seen <= c.max_coast_s:
            return self._report(COASTING, "person not seen: carried by the motion model")
        self._filter, self._shape = None, None
        return PersonTrack(SEARCHING, "no person in view", R_level_camera=self._R, floor_height=self._h)

    def _measurement_covariance(self, z, cut_side: bool = False):
        """Of the floor measurement ``z`` (robot frame), in the filter's frame: 4 cm + 1.5 % of the
        range. A body cut by the image's side shows only the part on the image's side of its axis, so
        its centroid is off the axis across the line of sight, not along it: across, ``σ`` is then
        ``cut_side_sigma_m`` and the motion model carries the position."""
        r = float(np.hypot(*z))
        sigma = 0.04 + 0.015 * r
        if not cut_side:
            return np.eye(2) * sigma**2
        th = self._odom[2] if self._odom is not None else 0.0
        bearing = math.atan2(z[1], z[0]) + th
        along = np.array([math.cos(bearing), math.sin(bearing)])
        across = np.array([-along[1], along[0]])
        return sigma**2 * np.outer(along, along) + self.config.cut_side_sigma_m**2 * np.outer(across, across)

    def _to_filter_frame(self, z):
        if self._odom is None:
            return z
        x, y, th = self._odom
        cth, sth = math.cos(th), math.sin(th)
        return np.array([x + cth * z[0] - sth * z[1], y + sth * z[0] + cth * z[1]])

    def _from_filter_frame(self, p, vector=False):
        if self._odom is None:
            return p
        x, y, th = self._odom
        d = p if vector else p - (x, y)
        cth, sth = math.cos(th), math.sin(th)
        return np.array([cth * d[0] + sth * d[1], -sth * d[0] + cth * d[1]])

    def _follow_odometry(self, odometry):
        if odometry is None:
            if self._odom is not None and self._filter is not None:  # odometry stopped: robot frame now
                R2 = np.array([[math.cos(self._odom[2]), math.sin(self._odom[2])],
                               [-math.sin(self._odom[2]), math.cos(self._odom[2])]])  # fmt: skip
                self._filter.transform(R2, -R2 @ np.array(self._odom[:2]))
            self._odom = None
            return
        odometry = tuple(float(v) for v in odometry)
        if self._odom is None and self._filter is not None:  # odometry starts: into its frame
            cth, sth = math.cos(odometry[2]), math.sin(odometry[2])
            self._filter.transform(np.array([[cth, -sth], [sth, cth]]), np.array(odometry[:2]))
        self._odom = odometry

    def _accept(self, region, shape, level):
        """Measure a verified region: it starts the track, or passes the track's gate (a jump farther
        than ``max_jump_m`` or outside the filter's 99 % gate is not this person); the floor point or
        ``None``."""
        c = self.config
        z = self._measure(region, level, shape)
        R = self._measurement_covariance(z, shape.cut_side)
        zf = self._to_filter_frame(z)
        if self._filter is None:
            self._filter = ConstantVelocityKalman(zf, 0.04 + 0.015 * float(np.hypot(*z)),
                                                  c.q_odometry if self._odom is not None else c.q_robot_frame)  # fmt: skip
            return z
        jump = float(np.linalg.norm(zf - self._filter.position))
        if jump > c.max_jump_m or not self._filter.update(zf, R, GATE_99):
            return None
        return z

    def _predicted_pixel(self):
        """The predicted chest centre's stride pixel ``(i, j)`` and camera depth of its visible surface."""
        p = self._from_filter_frame(self._filter.position)
        r = float(np.hypot(*p))
        surface = p * max(r - self.config.surface_to_axis_m, 0.1) / max(r, 1e-9)
        level = np.array([-surface[1], self._h - 1.15, surface[0]])
        cam = self._R.T @ level
        if cam[2] <= 0.2:
            return None
        uv = cv2.projectPoints(cam[None], np.zeros(3), np.zeros(3), self._K, self._dist)[0].reshape(2)
        s = self.stride
        return (uv[1] / s, uv[0] / s), float(cam[2]), r

    def _track(self, allowed, d, scaled, level, timestamp):
        """Seed at the prediction (eq. 9), grow, verify, gate."""
        predicted = self._predicted_pixel()
        if predicted is not None:
            centre, d_last, r = predicted
            s = self.stride
            radius = max(int(self.config.seed_radius_m * float(self.camera.fx) / (s * max(r, 0.5))), 2)
            seed = seed_point(d, allowed, centre, d_last, radius)
            if seed is not None and abs(d[seed] - d_last) < 0.5:
                region, shape, failure = self._candidate(allowed, d, scaled, level, seed)
                if shape is not None and not failure and not shape_failure(shape, self.config, self._shape):
                    z = self._accept(region, shape, level)
                    if z is not None:
                        return region, shape, z
        return self._initialise(allowed, d, scaled, level, timestamp)

    def _initialise(self, allowed, d, scaled, level, timestamp):
        """Eqs. 6–8 and 9 on what is left, candidate after candidate, until one is a person."""
        c = self.config
        left = allowed.copy()
        horizontal = level[..., 2]
        bins = np.arange(0.3, c.max_range_m + c.histogram_bin_m, c.histogram_bin_m)
        for _ in range(c.max_candidates):
            if left.sum() < c.min_points:
                return None
            histogram, edges = np.histogram(horizontal[left], bins)
            k = histogram_threshold(histogram)
            t_opt = edges[k] if k > 0 else edges[-1]
            near = left & (horizontal < t_opt)
            if near.sum() < c.min_points:
                near = left
            rows, cols = np.nonzero(near)
            centre = (rows.mean(), cols.mean())
            d_last = float(np.median(d[near]))
            seed = seed_point(d, near, centre, d_last, radius=6)
            if seed is None:  # the centroid fell between objects: the nearest pixel of the near set
                nearest = np.argmin((rows - centre[0]) ** 2 + (cols - centre[1]) ** 2)
                seed = (rows[nearest], cols[nearest])
            region, shape, failure = self._candidate(left, d, scaled, level, seed)
            if shape is not None and not failure:
                z = self._accept(region, shape, level)
                if z is not None:
                    return region, shape, z
            left &= ~region
            left[seed] = False
        return None

    def _report(self, status, message, shape=None, pixels=0) -> PersonTrack:
        f = self._filter
        floor = self._from_filter_frame(f.position)
        velocity = self._from_filter_frame(f.velocity, vector=True)
        if self._odom is not None:
            th = self._odom[2]
            R2 = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
            covariance = R2 @ f.P[:2, :2] @ R2.T
        else:
            covariance = f.P[:2, :2].copy()
        return PersonTrack(status, message, self.floor_to_camera(floor), floor, velocity, covariance, shape,
                           pixels, self._R, self._h)  # fmt: skip

    def _fault(self, status, message) -> PersonTrack:
        """A frame the tracker cannot use: the track is carried while it may be, then dropped."""
        if self._filter is not None and self._last_time - self._last_seen > self.config.max_coast_s:
            self._filter, self._shape = None, None
        return PersonTrack(status, message, R_level_camera=None, floor_height=None)
