"""The projected touch interface as a workflow: depth frames in, touches (and section events) out.

:func:`detect_touches` is the one implementation behind ``diffprocam touch`` and ``diffprocam live --app
touch``: it runs a :class:`~diffprocam.perceive.TouchDetector` over any iterable of depth frames and, when
a user interface layout is given, adds each touch's UI coordinates and section. Frames come from a
recorded folder (:func:`read_depth_recording`), from the hand simulator (:func:`simulate_touch`), or
from a live source that the runtime opens. :func:`touch_interface` lays the paper's six-section
interface on the largest projection area of the surface; :func:`evaluate_touches` scores a run against
the simulator's ground truth (the accuracy tests, the benchmark and the experiments use it).
"""

import dataclasses
import pathlib
import re
from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from ..models import Camera, ProcamRig
from ..perceive import SectionEvents, Surface, TouchDetector, TouchFrame, TouchSettings, UiLayout, UiSection
from ..render import ProjectionArea, find_projection_area
from ..sim import (
    HandRenderer,
    KinectNoise,
    SurfacePlane,
    TouchSequence,
    default_rgbd_rig,
    simulate_touch_sequence,
)

_FRAME_NAME = re.compile(r"^(\d{6})\.png$")


class RecordingError(ValueError):
    """A depth recording that cannot be read: the message names the folder or file and what is wrong."""


def read_depth_recording(path, depth_scale: float = 0.001, size=None) -> Iterator[tuple[int, np.ndarray]]:
    """``(frame number, depth in metres)`` of ``PATH/depth/NNNNNN.png`` in frame order.

    **Arguments:** ``depth_scale``: metres per PNG unit (0.001: millimetres; 0 stays "no measurement");
    ``size``: ``(w, h)`` every image must have (the camera's), else the first image's.

    **Raises:** :class:`RecordingError` (before yielding anything) for a missing folder, no frames, or a
    file not named by six digits; (when reached) for a file that is not a single-channel 16-bit PNG or
    has another size.
    """
    folder = pathlib.Path(path) / "depth"
    if not folder.is_dir():
        raise RecordingError(f"{path}: no depth/ folder (expected {path}/depth/000000.png, ...)")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".png")
    if not files:
        raise RecordingError(f"{folder}: no depth PNGs (expected 000000.png, 000001.png, ...)")
    wrong = next((p for p in files if not _FRAME_NAME.match(p.name)), None)
    if wrong is not None:
        raise RecordingError(f"{wrong}: expected a six-digit frame number as the name (e.g. 000042.png)")
    return _frames(files, depth_scale, size)


def _frames(files, depth_scale, size):
    for p in files:
        raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
            got = "unreadable" if raw is None else f"{raw.dtype} with shape {raw.shape}"
            raise RecordingError(f"{p}: expected a single-channel 16-bit depth PNG, got {got}")
        h, w = raw.shape
        if size is not None and (w, h) != tuple(size):
            raise RecordingError(f"{p}: depth image is {w}x{h}, the camera is {size[0]}x{size[1]}")
        size = (w, h)
        yield int(p.stem), raw.astype(np.float32) * np.float32(depth_scale)


@dataclasses.dataclass(frozen=True)
class SimulatedTouch:
    """A simulated touch session. **Fields:** ``camera``; ``surface``: the true
    :class:`~diffprocam.sim.SurfacePlane`; ``sequence``: the :class:`~diffprocam.sim.TouchSequence` with
    ground truth; ``renderer``: the :class:`~diffprocam.sim.HandRenderer`; ``seed``: its noise."""

    camera: Camera
    surface: SurfacePlane
    sequence: TouchSequence
    renderer: HandRenderer
    seed: int = 0

    def frames(self) -> Iterator[np.ndarray]:
        """The measured depth frames, in order (rendered as they are read)."""
        rng = np.random.default_rng(self.seed)
        for hands in self.sequence.poses:
            yield self.renderer.render(hands, rng)


def simulate_touch(
    seed: int = 0,
    hands: int = 1,
    n_points: int = 15,
    distance_m: float = 1.0,
    tilt_deg: float = 25.0,
    azimuth_deg: float = 0.0,
    camera: Camera | None = None,
    noise: KinectNoise | None = None,
    dropout: float = 0.01,
    renderer: HandRenderer | None = None,
    **sequence,
) -> SimulatedTouch:
    """A simulated session: the Kinect-v2-like depth camera (512×424, unless ``camera``) ``distance_m``
    above a table tilted ``tilt_deg`` against its optical axis, ``hands`` hands tapping ``n_points``
    points each (:func:`~diffprocam.sim.simulate_touch_sequence`, further options in ``sequence``), depth
    noise and ``dropout`` missing pixels. ``renderer`` (without ``camera``) reuses one's camera, rays and
    noise for this surface."""
    surface = SurfacePlane.facing_camera(distance_m, tilt_deg, azimuth_deg)
    if renderer is not None and camera is None:
        renderer, camera = renderer.with_surface(surface), renderer.camera
    else:
        camera = camera if camera is not None else default_rgbd_rig().depth_camera
        renderer = HandRenderer(camera, surface, noise or KinectNoise(), dropout)
    sequence = simulate_touch_sequence(surface, n_points, hands, seed=seed, **sequence)
    return SimulatedTouch(camera, surface, sequence, renderer, seed)


def touch_interface(surface: Surface, rig: ProcamRig, columns: int = 3, rows: int = 2,
                    aspect: float = 16 / 10) -> tuple[ProjectionArea, UiLayout]:  # fmt: skip
    """The paper's interface on a surface: the largest projection area (``find_projection_area``, at
    least 10 × 6 cm) divided into ``columns × rows`` sections (six by default, as in its evaluation).

    **Raises** ``ValueError`` when the projector's field holds no such area on the surface.
    """
    area = find_projection_area(rig, surface.origin, surface.normal, aspect=aspect)
    return area, UiLayout.from_corners(area.corners_camera).with_grid(columns, rows)


def touch_record(frame_number: int, frame: TouchFrame, layout: UiLayout | None = None) -> dict:
    """The JSON line of a frame: ``{"frame": i, "touches": [{"x", "y", "z", "id"[, "ui", "section"]}],
    "status"}``, contact points in camera-frame metres (rounded to 0.1 mm), UI coordinates in metres."""
    touches = []
    for t in frame.touches:
        entry = {"x": round(float(t.point[0]), 4), "y": round(float(t.point[1]), 4),
                 "z": round(float(t.point[2]), 4), "id": t.id}  # fmt: skip
        if layout is not None:
            xy = layout.to_ui(t.point)
            entry["ui"] = [round(float(xy[0]), 4), round(float(xy[1]), 4)]
            entry["section"] = layout.section_at(xy)
        touches.append(entry)
    record = {"frame": int(frame_number), "touches": touches, "status": frame.status}
    if frame.message:
        record["message"] = frame.message
    return record


class TouchInterface:
    """The touch interface over a stream of depth frames: the detector and, with a projector, the UI.

    **Arguments:** ``camera``: the depth camera; ``rig``: the camera–projector rig (a
    :class:`~diffprocam.models.ProcamRig` whose camera is ``camera``), or ``None`` for touches alone;
    ``settings``: the detector's; ``surface``: the surface when the arm's kinematics gives it;
    ``columns``, ``rows``: the interface's sections (the paper's six by default); ``sections``: instead,
    ``[(name, (x0, y0, x1, y1)), ...]`` as fractions of the interface's width and height.

    **Attributes:** ``detector``; ``area`` and ``layout``: the projection area and the sectioned UI on it,
    set once the surface is known (``None`` before, or without a rig); ``layout_error``: why there is no
    area when the projector's field holds none; ``events``: the last frame's section events.
    """

    def __init__(self, camera: Camera, rig: ProcamRig | None = None, settings: TouchSettings | None = None,
                 surface: Surface | None = None, columns: int = 3, rows: int = 2, sections=None):  # fmt: skip
        self.detector = TouchDetector(camera, settings or TouchSettings(), surface)
        self.rig, self.columns, self.rows, self.sections = rig, columns, rows, sections
        self.area = self.layout = self._sections = None
        self.layout_error = ""
        self.events: list[dict] = []
        self._surface = None

    def update(self, depth: np.ndarray) -> TouchFrame:
        """One depth frame (metres, the camera's size) → its :class:`~diffprocam.perceive.TouchFrame`."""
        frame = self.detector.update(depth)
        surface = self.detector.surface
        if surface is not self._surface:  # learnt (again): lay the interface out on it
            self._surface = surface
            self.area = self.layout = self._sections = None
            if surface is not None and self.rig is not None:
                try:
                    self.area, self.layout = touch_interface(surface, self.rig, self.columns, self.rows)
                    if self.sections is not None:
                        w, h = self.layout.size
                        self.layout = dataclasses.replace(self.layout, sections=tuple(
                            UiSection(name, (x0 * w, y0 * h, x1 * w, y1 * h)) for name, (x0, y0, x1, y1) in self.sections
                        ))  # fmt: skip
                    self._sections = SectionEvents(self.layout)
                    self.layout_error = ""
                except ValueError as error:
                    self.layout_error = str(error)
        if self._sections is not None:
            self.events = self._sections.update({t.id: self.layout.to_ui(t.point) for t in frame.touches})
        else:
            self.events = []
        return frame

    def record(self, frame_number: int, frame: TouchFrame) -> dict:
        """The frame's JSON line (:func:`touch_record`), with its section events when there is a layout."""
        record = touch_record(frame_number, frame, self.layout)
        if self.layout is not None:
            record["events"] = self.events
        return record


def detect_touches(
    frames: Iterable[np.ndarray],
    camera: Camera,
    settings: TouchSettings | None = None,
    surface: Surface | None = None,
) -> Iterator[TouchFrame]:
    """One :class:`~diffprocam.perceive.TouchFrame` per depth frame (metres, the camera's size), in order.

    **Arguments:** ``settings``: the detector's; ``surface``: the projection surface when the arm's
    kinematics gives it (else fitted to the background learnt from the first ``settings.learn_frames``).
    """
    interface = TouchInterface(camera, None, settings, surface)
    for depth in frames:
        yield interface.update(depth)


@dataclasses.dataclass(frozen=True)
class TouchScore:
    """A run scored against ground truth. **Fields:** ``recall``: share of the true touch frames (each
    touch's first ``onset_latency`` frames excused) with a reported touch within the tolerance;
    ``mean_error_m``: mean 3-D distance of those reported contact points from the true ones;
    ``false_touch_rate``: share of frames with a reported touch that no true touch explains (the frame
    after a release excused); ``touch_frames``, ``frames``, ``touches``: the counts scored."""

    recall: float
    mean_error_m: float
    false_touch_rate: float
    touch_frames: int
    frames: int
    touches: int


def evaluate_touches(
    sequence: TouchSequence,
    frames: list[TouchFrame],
    tolerance_m: float = 0.02,
    onset_latency: int = 2,
    release_latency: int = 1,
    contact_gap_m: float = 0.010,
) -> TouchScore:
    """Score ``frames`` (one per sequence frame) against the simulator's truth (see :class:`TouchScore`).

    A reported touch is *explained* at frame ``k`` by a hand within ``tolerance_m`` whose tip is within
    ``contact_gap_m`` of the surface at ``k`` (OmniTouch's "click": a finger within 1 cm) or that
    touched within the last ``release_latency`` frames. Frames of learning are not scored.
    """
    hits = evaluated = false = scored = episodes = 0
    errors = []
    start = {}  # hand index -> first frame of its current touch
    for k in range(sequence.empty_frames, len(sequence)):
        truth, reported = sequence.truth[k], frames[k].touches
        scored += 1
        for h, hand in enumerate(truth):
            if hand.state != "touch":
                start.pop(h, None)
                continue
            if h not in start:
                start[h] = k
                episodes += 1
            if k - start[h] < onset_latency:
                continue
            evaluated += 1
            d = [np.linalg.norm(t.point - hand.contact) for t in reported]
            if d and min(d) <= tolerance_m:
                hits += 1
                errors.append(min(d))
        for t in reported:
            explained = False
            for h, hand in enumerate(truth):
                recent = any(
                    h < len(sequence.truth[j]) and sequence.truth[j][h].state == "touch"
                    for j in range(max(k - release_latency, 0), k)
                )
                near = np.linalg.norm(t.point - hand.contact) <= tolerance_m
                explained |= near and (hand.gap <= contact_gap_m or recent)
            if not explained:
                false += 1
                break
    return TouchScore(
        hits / max(evaluated, 1),
        float(np.mean(errors)) if errors else float("nan"),
        false / max(scored, 1),
        evaluated,
        scored,
        episodes,
    )
