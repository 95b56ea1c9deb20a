"""Camera-space content: what a client draws on the camera image so that it lands there in the world.

The report's interface (§4.5) is an image *in camera space*: the client draws on what the camera sees
and the warp moves it into projector pixels through the live depth. Every content here is a callable
``frame -> uint8 (H, W, 3)`` RGB on black (black = no light) in the frame's colour-image pixels (its
depth-image pixels when it has no colour); they are the report's demos (§5.2):

- :class:`Strokes` — drawing: polylines added by a user interface thread while the loop runs.
- :class:`Spotlight` — a disc (and an optional label) that follows a tracked object: by default the
  nearest depth blob (connected foreground in front of the background), or an OpenCV tracker
  (``cv2.TrackerMIL``) on the colour image, initialised on a box.
- :class:`SegmentationOverlay` — colours the masks of any ``image -> masks`` callable (Mask R-CNN or
  anything else): ``(N, H, W)`` booleans or an ``(H, W)`` label image with 0 as background.
- :class:`Grid` (lines every ``spacing`` camera pixels: locked to the surfaces, bent across depth edges in
  projector space as in the report's figure 4), :class:`CameraImage` (the camera's own view), and
  :class:`Layers` to combine several.
"""

import threading
from collections.abc import Callable

import cv2
import numpy as np

from .frames import Frame

PALETTE = np.array(
    [(230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
     (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 190)], np.uint8,
)  # fmt: skip


def canvas_shape(frame: Frame) -> tuple[int, int]:
    """``(H, W)`` of the image content is drawn on: the colour image's, else the depth image's."""
    return (frame.colour if frame.colour is not None else frame.depth).shape[:2]


def _blank(frame: Frame) -> np.ndarray:
    return np.zeros((*canvas_shape(frame), 3), np.uint8)


def _depth_on_canvas(frame: Frame) -> np.ndarray:
    h, w = canvas_shape(frame)
    depth = frame.depth
    return depth if depth.shape == (h, w) else cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)


class Strokes:
    """Polylines in camera pixels, drawn on every frame; :meth:`add` and :meth:`clear` are thread-safe."""

    def __init__(self):
        self._lock = threading.Lock()
        self._strokes: list[tuple[np.ndarray, tuple[int, int, int], int]] = []

    def add(self, points, colour=(255, 255, 255), thickness: int = 3) -> None:
        """Add a stroke through ``points`` ``(N, 2)`` ``(u, v)`` camera pixels."""
        pts = np.round(np.asarray(points, float)).astype(np.int32).reshape(-1, 1, 2)
        with self._lock:
            self._strokes.append((pts, tuple(int(c) for c in colour), int(thickness)))

    def clear(self) -> None:
        with self._lock:
            self._strokes.clear()

    def __call__(self, frame: Frame) -> np.ndarray:
        image = _blank(frame)
        with self._lock:
            strokes = list(self._strokes)
        for pts, colour, thickness in strokes:
            cv2.polylines(image, [pts], False, colour, thickness, cv2.LINE_AA)
        return image


def nearest_blob(depth: np.ndarray, previous=None, margin_m: float = 0.15, min_area: int = 50, step: int = 2):
    """Centre ``(u, v)`` and box ``(x, y, w, h)`` of the foreground blob to follow, or ``None``.

    Foreground: valid depth nearer than the background (the 90th percentile of valid depth) by more
    than ``margin_m``. Of its connected components of at least ``min_area`` pixels, the one nearest to
    ``previous`` ``(u, v)`` (a track keeps its object), else the largest. The components are found on
    every ``step``-th pixel each way, each standing for a ``step × step`` block (``step²`` times cheaper:
    labelling every pixel of a frame takes a noticeable share of the live loop's frame budget); the
    centre is then exact to within ``(step − 1) / 2`` pixels, and areas and boxes are in whole blocks.
    """
    if step < 1:
        raise ValueError(f"step: expected a positive pixel step, got {step}")
    depth = depth[::step, ::step]
    valid = (depth > 0) & (depth < np.inf)  # NaN compares false
    if not valid.any():
        return None
    # Every other sampled pixel each way estimates the percentile as well as all of them. The order
    # statistic by partial sorting: one np.partition, without np.percentile's interpolation machinery.
    sample = depth[::2, ::2][valid[::2, ::2]]
    sample = sample if sample.size else depth[valid]
    rank = int(0.9 * (sample.size - 1))
    background = np.partition(sample, rank)[rank]
    foreground = (valid & (depth < background - margin_m)).view(np.uint8)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(foreground, connectivity=8)
    blobs = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] * step * step >= min_area]
    if not blobs:
        return None
    centres = centroids * step + (step - 1) / 2  # a sample stands for the centre of its block
    if previous is not None:
        best = min(blobs, key=lambda k: np.hypot(*(centres[k] - np.asarray(previous))))
    else:
        best = max(blobs, key=lambda k: stats[k, cv2.CC_STAT_AREA])
    x, y, w, h = (int(s) * step for s in stats[best, :4])
    return (float(centres[best][0]), float(centres[best][1])), (x, y, w, h)


class Spotlight:
    """A disc of ``colour`` (and ``label`` beside it) on the tracked object; black elsewhere.

    **Arguments:** ``tracker``: ``"depth"`` (:func:`nearest_blob` on the live depth) or ``"mil"``
    (``cv2.TrackerMIL`` on the colour image, initialised on ``box`` or on the first depth blob; slower:
    ~130 ms per 512×424 frame on one core); ``radius``: disc radius in canvas pixels (default: from the
    tracked box); ``box``: ``(x, y, w, h)`` to start the MIL tracker on.

    **Attributes:** ``position``: the last tracked ``(u, v)``, ``None`` before the first; ``lost``: frames
    in which the object was not found (the spotlight then goes dark rather than lighting a wrong place).
    """

    def __init__(self, tracker: str = "depth", radius: float | None = None, colour=(255, 255, 255),
                 label: str | None = None, box=None):  # fmt: skip
        if tracker not in ("depth", "mil"):
            raise ValueError(f"tracker: expected 'depth' or 'mil', got {tracker!r}")
        self.tracker, self.radius, self.colour, self.label, self.box = tracker, radius, colour, label, box
        self._mil = None
        self.position = None
        self.lost = 0

    def _track(self, frame: Frame):
        depth = _depth_on_canvas(frame)
        if self.tracker == "depth":
            found = nearest_blob(depth, self.position)
            return (None, None) if found is None else found
        if frame.colour is None:
            raise ValueError("spotlight: the MIL tracker needs a colour image; use tracker='depth'")
        if self._mil is None:
            box = self.box or (nearest_blob(depth) or (None, None))[1]
            if box is None:
                return None, None
            self._mil = cv2.TrackerMIL.create()
            self._mil.init(frame.colour, tuple(int(b) for b in box))
            x, y, w, h = box
            return (x + w / 2, y + h / 2), tuple(box)
        ok, (x, y, w, h) = self._mil.update(frame.colour)
        return ((x + w / 2, y + h / 2), (x, y, w, h)) if ok else (None, None)

    def __call__(self, frame: Frame) -> np.ndarray:
        image = _blank(frame)
        centre, box = self._track(frame)
        if centre is None:
            self.lost += 1
            return image
        self.position = centre
        radius = self.radius or 0.6 * max(box[2], box[3])
        c = (int(round(centre[0])), int(round(centre[1])))
        cv2.circle(image, c, max(1, int(round(radius))), self.colour, -1, cv2.LINE_AA)
        if self.label:
            scale = max(0.4, radius / 40)
            org = (c[0] + int(radius) + 4, c[1])
            cv2.putText(
                image, self.label, org, cv2.FONT_HERSHEY_SIMPLEX, scale, self.colour, max(1, int(scale * 2))
            )
        return image


class SegmentationOverlay:
    """Each mask of ``segment(image)`` filled with a palette colour (``alpha`` × full brightness).

    **Arguments:** ``segment``: ``uint8 (H, W, 3) RGB -> masks``, masks either bool ``(N, H, W)`` or an
    integer label image ``(H, W)`` with 0 as background (masks of another size are resized); ``alpha``:
    brightness of the fill in [0, 1]; ``outline``: also draw each mask's contour at full brightness.
    """

    def __init__(self, segment: Callable[[np.ndarray], np.ndarray], alpha: float = 0.6, outline: bool = True):
        self.segment, self.alpha, self.outline = segment, float(alpha), outline

    def __call__(self, frame: Frame) -> np.ndarray:
        image = _blank(frame)
        h, w = image.shape[:2]
        source = (
            frame.colour if frame.colour is not None else np.repeat(_depth_grey(frame)[..., None], 3, axis=2)
        )
        masks = np.asarray(self.segment(source))
        if masks.ndim == 2:
            labels = [k for k in np.unique(masks) if k != 0]
            masks = np.stack([masks == k for k in labels]) if labels else np.zeros((0, *masks.shape), bool)
        for k, mask in enumerate(masks.astype(np.uint8)):
            if mask.shape != (h, w):
                mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_NEAREST)
            colour = PALETTE[k % len(PALETTE)]
            image[mask > 0] = np.round(colour * self.alpha).astype(np.uint8)
            if self.outline:
                contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
                cv2.drawContours(image, contours, -1, tuple(int(c) for c in colour), 2)
        return image


def _depth_grey(frame: Frame) -> np.ndarray:
    """The depth image as uint8 grey (near bright), for callbacks that need an image but get no colour."""
    depth = _depth_on_canvas(frame)
    valid = np.isfinite(depth) & (depth > 0)
    if not valid.any():
        return np.zeros(depth.shape, np.uint8)
    lo, hi = np.percentile(depth[valid], (1, 99))
    grey = np.clip((hi - np.where(valid, depth, hi)) / max(hi - lo, 1e-6), 0, 1)
    return np.round(255 * grey).astype(np.uint8)


class Grid:
    """Lines every ``spacing`` canvas pixels: a camera-space grid that stays locked to the surfaces."""

    def __init__(self, spacing: int = 32, thickness: int = 2, colour=(0, 255, 0)):
        self.spacing, self.thickness, self.colour = int(spacing), int(thickness), np.asarray(colour, np.uint8)
        self._image = None  # the grid of the last canvas size, read-only: it is the same every frame

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._image is not None and self._image.shape[:2] == canvas_shape(frame):
            return self._image
        image = _blank(frame)
        h, w = image.shape[:2]
        on = np.zeros((h, w), bool)
        offset = self.spacing // 2
        for t in range(self.thickness):
            on[(offset + t) % self.spacing :: self.spacing] = True
            on[:, (offset + t) % self.spacing :: self.spacing] = True
        image[on] = self.colour
        image.flags.writeable = False
        self._image = image
        return image


class CameraImage:
    """The camera's own view (colour, or depth as grey), projected back onto the scene."""

    def __call__(self, frame: Frame) -> np.ndarray:
        if frame.colour is not None:
            return frame.colour
        return np.repeat(_depth_grey(frame)[..., None], 3, axis=2)


class Layers:
    """Several contents combined by the per-pixel maximum (light adds up, black is transparent)."""

    def __init__(self, *contents):
        if not contents:
            raise ValueError("Layers: expected at least one content")
        self.contents = contents

    def __call__(self, frame: Frame) -> np.ndarray:
        out = self.contents[0](frame)
        for content in self.contents[1:]:
            out = np.maximum(out, content(frame))
        return out
