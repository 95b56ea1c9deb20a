"""A user interface laid out on the surface: rectangular sections (buttons) and their touch events.

The paper (Claassen et al. 2014, §2.5 and §4) divides the projected interface into sections "that relate
to different areas of the projected user interface", six in its evaluation. Here a layout lives in **UI
coordinates**: metres on the surface from the interface's top-left corner, ``x`` along its top edge,
``y`` down its left edge. The layout's frame in the camera frame comes from the projection area
(:func:`diffprocam.render.find_projection_area`'s corners) or from a station's marker
(:func:`~diffprocam.perceive.station_pose`), so a touch's camera-frame contact point gives its UI
coordinates and its section, and a section's outline maps into the camera image (for the colour route)
and, through the keystone, into the projector.

:class:`SectionEvents` turns each frame's touches into events: ``press`` when a touch starts in a section
(or slides into it), ``hold`` for every further frame it stays there, ``release`` when it lifts or leaves.
"""

import dataclasses

import numpy as np

from ..models import Camera


@dataclasses.dataclass(frozen=True)
class UiSection:
    """A button: ``name`` and its rectangle ``(x0, y0, x1, y1)`` in UI coordinates, metres."""

    name: str
    rect: tuple[float, float, float, float]

    def contains(self, xy) -> bool:
        x0, y0, x1, y1 = self.rect
        return bool(x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1)


@dataclasses.dataclass(frozen=True)
class UiLayout:
    """Sections on a rectangle of the surface.

    **Fields:** ``origin (3,)``: the interface's top-left corner, camera frame, metres; ``x_axis``,
    ``y_axis`` ``(3,)``: unit vectors along its top and left edges; ``size``: ``(width, height)``, metres;
    ``sections``: the :class:`UiSection` s.
    """

    origin: np.ndarray
    x_axis: np.ndarray
    y_axis: np.ndarray
    size: tuple[float, float]
    sections: tuple[UiSection, ...] = ()

    @classmethod
    def from_corners(cls, corners_camera, sections=()) -> "UiLayout":
        """The layout on a rectangle given by its corners (top-left, top-right, bottom-right, bottom-left;
        camera frame), e.g. a :class:`~diffprocam.render.ProjectionArea`'s ``corners_camera``."""
        c = np.asarray(corners_camera, float)
        ex, ey = c[1] - c[0], c[3] - c[0]
        w, h = float(np.linalg.norm(ex)), float(np.linalg.norm(ey))
        return cls(c[0], ex / w, ey / h, (w, h), tuple(sections))

    @classmethod
    def from_pose(cls, T_camera_ui, size, sections=()) -> "UiLayout":
        """The layout whose top-left corner and axes are the frame ``T_camera_ui`` (4×4: its x and y
        axes along the interface's edges), e.g. a station's marker pose composed with the layout's
        offset on the station."""
        T = np.asarray(T_camera_ui, float)
        return cls(T[:3, 3], T[:3, 0], T[:3, 1], (float(size[0]), float(size[1])), tuple(sections))

    def with_grid(self, columns: int, rows: int, names=None, margin: float = 0.1) -> "UiLayout":
        """The same rectangle divided into ``columns × rows`` buttons (the paper's six: ``3, 2``), each
        inset by ``margin`` of its cell; named ``names`` or ``"1"``, ``"2"``, … row by row."""
        w, h = self.size[0] / columns, self.size[1] / rows
        names = list(names) if names is not None else [str(i + 1) for i in range(columns * rows)]
        if len(names) != columns * rows:
            raise ValueError(f"names: expected {columns * rows} section names, got {len(names)}")
        sections = []
        for i in range(rows):
            for j in range(columns):
                x0, y0 = j * w + margin * w, i * h + margin * h
                sections.append(UiSection(names[i * columns + j], (x0, y0, x0 + (1 - 2 * margin) * w,
                                                                   y0 + (1 - 2 * margin) * h)))  # fmt: skip
        return dataclasses.replace(self, sections=tuple(sections))

    def to_ui(self, points_camera) -> np.ndarray:
        """UI coordinates ``(..., 2)`` of camera-frame points (on or above the surface: projected onto it)."""
        q = np.asarray(points_camera, float) - self.origin
        return np.stack([q @ self.x_axis, q @ self.y_axis], axis=-1)

    def to_camera(self, xy) -> np.ndarray:
        """Camera-frame points ``(..., 3)`` of UI coordinates ``(..., 2)``."""
        xy = np.asarray(xy, float)
        return self.origin + xy[..., :1] * self.x_axis + xy[..., 1:2] * self.y_axis

    def section_at(self, xy) -> str | None:
        """The name of the section containing UI point ``xy``, or ``None``."""
        return next((s.name for s in self.sections if s.contains(xy)), None)

    def outlines_camera(self) -> dict[str, np.ndarray]:
        """Each section's corners (top-left, top-right, bottom-right, bottom-left), camera frame."""
        out = {}
        for s in self.sections:
            x0, y0, x1, y1 = s.rect
            out[s.name] = self.to_camera(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
        return out

    def outlines_image(self, camera: Camera) -> dict[str, np.ndarray]:
        """Each section's corners in ``camera``'s pixels ``(4, 2)`` (through its lens distortion)."""
        return {
            k: np.asarray(camera.project(np.asarray(v)), float) for k, v in self.outlines_camera().items()
        }

    def to_content(self, xy, content_size) -> np.ndarray:
        """Content-image pixels ``(u, v)`` of UI points, for an image of ``content_size = (w, h)`` filling
        the layout (pixel edges on the rectangle's edges, as the keystone maps them)."""
        xy = np.asarray(xy, float)
        return np.stack([xy[..., 0] / self.size[0] * content_size[0] - 0.5,
                         xy[..., 1] / self.size[1] * content_size[1] - 0.5], axis=-1)  # fmt: skip


def parse_grid(text: str) -> tuple[int, int]:
    """``"3x2"`` → ``(3, 2)``: columns × rows of sections. **Raises** ``ValueError`` naming the text."""
    try:
        columns, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"expected COLUMNSxROWS such as 3x2, got {text!r}") from None
    if columns < 1 or rows < 1:
        raise ValueError(f"expected positive counts of columns and rows, got {text!r}")
    return columns, rows


class SectionEvents:
    """Press / hold / release events of touches on a layout's sections.

    :meth:`update` takes one frame's touches as ``{touch id: UI point}`` and returns that frame's events,
    each ``{"event": "press" | "hold" | "release", "section": name, "touch": id}``; a touch outside
    every section makes none. **Attributes:** ``active``: ``{touch id: section}`` held now.
    """

    def __init__(self, layout: UiLayout):
        self.layout = layout
        self.active: dict[int, str] = {}

    def update(self, touches: dict) -> list[dict]:
        events = []
        now = {i: self.layout.section_at(xy) for i, xy in touches.items()}
        for i, section in sorted(self.active.items()):
            if now.get(i) != section:
                events.append({"event": "release", "section": section, "touch": i})
                del self.active[i]
        for i, section in now.items():
            if section is None:
                continue
            events.append({"event": "hold" if i in self.active else "press", "section": section, "touch": i})
            self.active[i] = section
        return events
