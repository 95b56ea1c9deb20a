"""Touches on a surface from a depth camera: background model, fingertips, contact with hysteresis.

The detector learns the empty surface from its first frames, as Wilson's depth touch sensor (2010) and
DIRECT (Xiao et al. 2016) do: each pixel's mean depth ``b`` and its noise ``σ`` over ``learn_frames``
frames, and the dominant plane through them (:func:`fit_surface`, or a plane the arm's kinematics gives).
A frame's height image is then ``h = (b − d)·|n·r|``: the depth difference along the pixel's ray
``r = (x, y, 1)`` turned into a distance along the plane's normal ``n``.

Hands are found in it and their fingertips located (:func:`find_fingertips`). A fingertip touches when
its lowest part, the ``tip_quantile`` of the heights in its tip region, is below ``touch_on_m`` for
``onset_frames`` frames in a row, and stops touching as soon as it rises above ``touch_off_m``
(hysteresis: between the two the state is kept, so noise at the threshold does not flicker, and a
finger hovering 1–4 cm above the surface is never a touch). Fingertips are followed from frame to frame
by their contact points, each touch keeping its ``id`` until it is released.

The contact point is where the fingertip touches: the tip's centre projected onto the surface. The
tip pixel lies on the fingertip's outline, so the centre is ``finger_radius`` back from the region's
front along the finger (from its base at the palm to its tip), at the region's median across it.

Bad input never makes a touch: a frame without depth gives ``status = "no depth"``; a background
without a plane of enough support ``"no surface"`` (learning starts over); a surface that moves (many
pixels farther than the background, or most of them nearer) ``"surface moved"``, after which the
background is learnt again (``"learning"``).
"""

import dataclasses

import numpy as np

from ..models import Camera
from ._fingertips import find_fingertips
from ._surface import NoSurfaceError, Surface, fit_surface, pixel_rays

STATUSES = ("learning", "tracking", "no depth", "no surface", "surface moved")


@dataclasses.dataclass(frozen=True)
class TouchSettings:
    """The detector's settings (metres and frames).

    **Fields:** ``learn_frames``: frames of the empty surface to learn; ``core_m``: height that is surely
    a hand; ``rim_sigmas``, ``rim_min_m``: the rim threshold ``max(rim_sigmas·σ, rim_min_m)``;
    ``touch_on_m``, ``touch_off_m``: the hysteresis thresholds on the tip's low height; ``tip_quantile``;
    ``onset_frames``: frames below ``touch_on_m`` before a touch starts; ``finger_radius_m``: the tip's
    radius (centre behind its outline); ``match_m``: how far a fingertip moves between frames;
    ``moved_fraction``: share of surface pixels farther than the background (or ``3×`` that nearer)
    that means the surface moved; ``min_valid_fraction``: less valid depth than this is "no depth".
    """

    learn_frames: int = 30
    core_m: float = 0.012
    rim_sigmas: float = 3.0
    rim_min_m: float = 0.004
    touch_on_m: float = 0.019
    touch_off_m: float = 0.022
    tip_quantile: float = 0.3
    onset_frames: int = 2
    finger_radius_m: float = 0.008
    match_m: float = 0.03
    moved_fraction: float = 0.10
    min_valid_fraction: float = 0.05


@dataclasses.dataclass(frozen=True)
class Touch:
    """One touch. **Fields:** ``id``: kept while the touch lasts; ``point (3,)``: the contact point,
    camera frame, metres; ``surface_xy (2,)``: the same in surface coordinates (metres); ``pixel (2,)``:
    the tip pixel ``(u, v)``; ``tip_height``: the tip region's low height, metres."""

    id: int
    point: np.ndarray
    surface_xy: np.ndarray
    pixel: np.ndarray
    tip_height: float


@dataclasses.dataclass(frozen=True)
class TouchFrame:
    """What one frame gave. **Fields:** ``index``: frames seen before it; ``status`` (one of
    ``STATUSES``); ``touches``: the fingertips in contact; ``hovering``: fingertips seen above the
    surface, not touching (same fields); ``message``: why, for a status other than tracking."""

    index: int
    status: str
    touches: tuple[Touch, ...] = ()
    hovering: tuple[Touch, ...] = ()
    message: str = ""


@dataclasses.dataclass
class _Track:
    id: int
    xy: np.ndarray
    touching: bool = False
    below: int = 0
    missed: int = 0
    last: Touch | None = None


class TouchDetector:
    """Stateful depth touch detector (see the module docstring): :meth:`update` once per frame.

    **Arguments:** ``camera``: the depth camera (its size is the frames' size); ``settings``: a
    :class:`TouchSettings`; ``surface``: the projection surface if the arm's kinematics gives it
    (:meth:`Surface.from_pose`), else it is fitted to the learned background.

    **Attributes:** ``surface``: the surface in use (``None`` while learning); ``sigma``: per-pixel noise
    learned, metres.
    """

    def __init__(
        self, camera: Camera, settings: TouchSettings = TouchSettings(), surface: Surface | None = None
    ):
        self.camera, self.settings, self._given_surface = camera, settings, surface
        self.rays = pixel_rays(camera)
        self.focal_px = float(np.sqrt(float(camera.fx) * float(camera.fy)))
        self._frame = 0
        self._next_id = 0
        self._restart()

    def _restart(self) -> None:
        self.surface = None
        self.sigma = None
        self._n = 0
        self._count = self._sum = self._sumsq = self._reference = None
        self._tracks: list[_Track] = []
        self._moved_frames = 0

    # --- learning -----------------------------------------------------------------------------------

    def _learn(self, depth, valid) -> TouchFrame:
        s = self.settings
        if self._n == 0:
            self._reference = np.where(valid, depth, 0).astype(np.float32)
            self._count = np.zeros(depth.shape, np.float32)
            self._sum = np.zeros(depth.shape, np.float32)
            self._sumsq = np.zeros(depth.shape, np.float32)
        else:  # a surface moving while it is learnt: start over
            both = valid & (self._reference > 0)
            changed = np.abs(depth - self._reference) > 0.02
            if np.count_nonzero(changed & both) > s.moved_fraction * max(np.count_nonzero(both), 1):
                self._restart()
                return self._status("surface moved", "the surface moved while it was being learnt")
        first = valid & (self._reference == 0)  # a pixel's first reading is its reference: small deviations
        self._reference[first] = depth[first]  # keep float32 sums of squares exact enough
        dev = np.where(valid, depth - self._reference, 0).astype(np.float32)
        self._count += valid
        self._sum += dev
        self._sumsq += dev * dev
        self._n += 1
        if self._n < s.learn_frames:
            return self._status("learning", f"learning the surface: {self._n} of {s.learn_frames} frames")
        seen = self._count >= 0.5 * self._n
        count = np.maximum(self._count, 1)
        mean_dev = self._sum / count
        background = np.where(seen, self._reference + mean_dev, 0).astype(np.float32)
        sigma = np.sqrt(np.maximum(self._sumsq / count - mean_dev**2, 0)).astype(np.float32)
        try:
            surface = self._given_surface or fit_surface(background, self.camera)
        except NoSurfaceError as error:
            self._restart()
            return self._status("no surface", str(error))
        self.surface, self.sigma = surface, sigma
        points = self.rays * background[..., None]
        on_plane = seen & (np.abs(surface.height(points)) < 0.015)
        self._along_normal = np.where(on_plane, np.abs(self.rays @ surface.normal), 0).astype(np.float32)
        self._background = np.where(on_plane, background, 0).astype(np.float32)
        self._rim = np.maximum(s.rim_sigmas * sigma, s.rim_min_m).astype(np.float32)
        self._far = np.maximum(5 * sigma, 0.015).astype(np.float32)
        self._n_plane = max(int(np.count_nonzero(on_plane)), 1)
        return self._status("tracking")

    def _status(self, status: str, message: str = "") -> TouchFrame:
        return TouchFrame(self._frame - 1, status, message=message)

    # --- tracking -----------------------------------------------------------------------------------

    def update(self, depth: np.ndarray) -> TouchFrame:
        """Process one depth frame (``(H, W)`` z-depth, metres; 0, NaN, inf: no measurement).

        **Returns:** a :class:`TouchFrame`. **Raises** ``ValueError`` for a frame of another size than
        the camera's.
        """
        depth = np.asarray(depth, np.float32)
        if depth.shape != self.rays.shape[:2]:
            raise ValueError(f"depth: expected {self.rays.shape[0]}x{self.rays.shape[1]} (the camera's size), "
                             f"got {depth.shape[0]}x{depth.shape[1]}")  # fmt: skip
        self._frame += 1
        s = self.settings
        valid = depth > 0  # NaN compares false
        valid &= depth < np.inf
        if np.count_nonzero(valid) < s.min_valid_fraction * valid.size:
            self._tracks = []
            return self._status("no depth", "no depth measurements in this frame")
        if self.surface is None:
            return self._learn(depth, valid)
        diff = np.zeros_like(depth)
        np.subtract(self._background, depth, out=diff, where=valid & (self._background > 0))
        coarse, far = diff[::2, ::2], self._far[::2, ::2]  # a quarter of the pixels tell as well
        farther, nearer = np.count_nonzero(coarse < -far), np.count_nonzero(coarse > far)
        n_plane = self._n_plane / 4
        if farther > s.moved_fraction * n_plane or nearer > 3 * s.moved_fraction * n_plane:
            self._tracks = []
            self._moved_frames += 1
            if self._moved_frames >= 3:
                self._restart()
            return self._status("surface moved", "the surface is no longer where it was learnt")
        self._moved_frames = 0
        height = diff * self._along_normal
        tips = find_fingertips(height, self._rim, depth, self.focal_px, core_m=s.core_m)
        return self._track(self._measure(tips, height, depth))

    def _measure(self, tips, height, depth) -> list[Touch]:
        """Each fingertip's contact point and low height."""
        s, surface = self.settings, self.surface
        R2, origin = surface.R_surface_camera[:2], surface.origin
        found = []
        for tip in tips:
            vv, uu = tip.tip_pixels[:, 0], tip.tip_pixels[:, 1]
            d = depth[vv, uu]
            measured = d > 0  # the closed outline fills single missing pixels
            if not measured.any():
                continue
            vv, uu, d = vv[measured], uu[measured], d[measured]
            h = height[vv, uu]
            rank = int(s.tip_quantile * (h.size - 1))
            low = float(np.partition(h, rank)[rank])
            xy = (self.rays[vv, uu] * d[:, None] - origin) @ R2.T
            ends = surface.ray_hit(self.rays[np.array([tip.base[1], tip.pixel[1]], int),
                                             np.array([tip.base[0], tip.pixel[0]], int)])  # fmt: skip
            axis = (ends[1] - ends[0]) @ R2.T
            axis = axis / max(float(np.hypot(*axis)), 1e-9)
            across = np.array([-axis[1], axis[0]])
            along = xy @ axis
            rank = int(0.9 * (along.size - 1))
            front = float(np.partition(along, rank)[rank])
            centre = (front - s.finger_radius_m) * axis + float(np.median(xy @ across)) * across
            found.append(Touch(-1, surface.to_camera(centre), centre, tip.pixel, low))
        return found

    def _track(self, candidates: list[Touch]) -> TouchFrame:
        s = self.settings
        kept: list[Touch] = []  # one fingertip split into two thin parts is still one: keep the lower
        for c in sorted(candidates, key=lambda c: c.tip_height):
            if all(np.linalg.norm(c.surface_xy - k.surface_xy) > 2.5 * s.finger_radius_m for k in kept):
                kept.append(c)
        candidates = kept
        unmatched = list(range(len(candidates)))
        for track in self._tracks:
            best = min(
                unmatched, key=lambda i: np.linalg.norm(candidates[i].surface_xy - track.xy), default=None
            )
            if best is not None and np.linalg.norm(candidates[best].surface_xy - track.xy) <= s.match_m:
                unmatched.remove(best)
                track.last, track.xy, track.missed = candidates[best], candidates[best].surface_xy, 0
                low = candidates[best].tip_height
                if track.touching:
                    track.touching = low <= s.touch_off_m
                    track.below = s.onset_frames if track.touching else 0
                else:
                    track.below = track.below + 1 if low <= s.touch_on_m else 0
                    track.touching = track.below >= s.onset_frames
            else:
                track.missed += 1
        self._tracks = [t for t in self._tracks if t.missed <= 1]
        for i in unmatched:
            c = candidates[i]
            below = int(c.tip_height <= s.touch_on_m)
            self._tracks.append(_Track(-1, c.surface_xy, below >= s.onset_frames, below, 0, c))
        touches, hovering = [], []
        for track in self._tracks:
            if track.missed:  # a fingertip lost for one frame keeps its touch, at its last place
                if track.touching:
                    touches.append(track.last)
                continue
            if track.touching and track.id < 0:
                track.id, self._next_id = self._next_id, self._next_id + 1
            if not track.touching:
                track.id = -1
            t = dataclasses.replace(track.last, id=track.id)
            track.last = t
            (touches if track.touching else hovering).append(t)
        return TouchFrame(self._frame - 1, "tracking", tuple(touches), tuple(hovering))
