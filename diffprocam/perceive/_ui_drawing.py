"""Finger drawing on the projected interface: every touch draws a stroke where it moves.

The projection-mapping report's drawing demo, with the finger as the pen: each touch (one per touch id,
so two fingers draw two strokes at once) adds its UI-coordinate contact points to its stroke; a stroke
ends when the touch lifts. Touching the layout's section named ``clear`` wipes the canvas. The canvas
is rendered in the layout's content pixels, which the keystone maps onto the surface.
"""

import cv2
import numpy as np

from ._ui_sections import UiLayout

_COLOURS = ((255, 255, 255), (255, 200, 40), (60, 200, 255), (120, 255, 120))


class FingerDrawing:
    """Strokes drawn by touches. **Arguments:** ``layout``; ``content_size``: ``(w, h)`` of the rendered
    canvas; ``thickness``: stroke width, content pixels; ``min_step_m``: a new point is added once the
    finger has moved this far (noise does not thicken a stroke in place).

    **Attributes:** ``strokes``: finished and open strokes, each ``(colour, points (n, 2) UI metres)``.
    """

    def __init__(
        self, layout: UiLayout, content_size=(640, 400), thickness: int = 4, min_step_m: float = 0.002
    ):
        self.layout, self.content_size = layout, tuple(content_size)
        self.thickness, self.min_step_m = int(thickness), float(min_step_m)
        self.strokes: list[tuple[tuple[int, int, int], list]] = []
        self._open: dict[int, int] = {}

    def update(self, touches: dict) -> None:
        """Add one frame's touches ``{touch id: UI point (2,)}``."""
        if any(self.layout.section_at(xy) == "clear" for xy in touches.values()):
            self.strokes.clear()
            self._open.clear()
            return
        self._open = {i: k for i, k in self._open.items() if i in touches}
        for i, xy in touches.items():
            xy = np.asarray(xy, float)
            if i not in self._open:
                self._open[i] = len(self.strokes)
                self.strokes.append((_COLOURS[i % len(_COLOURS)], [xy]))
                continue
            points = self.strokes[self._open[i]][1]
            if np.linalg.norm(xy - points[-1]) >= self.min_step_m:
                points.append(xy)

    def render(self, image: np.ndarray | None = None) -> np.ndarray:
        """The strokes drawn onto ``image`` (uint8 ``(h, w, 3)`` of ``content_size``; default black)."""
        w, h = self.content_size
        image = np.zeros((h, w, 3), np.uint8) if image is None else image
        for colour, points in self.strokes:
            uv = self.layout.to_content(np.asarray(points), self.content_size)
            pts = np.round(uv).astype(np.int32).reshape(-1, 1, 2)
            if len(points) == 1:
                cv2.circle(
                    image, tuple(int(c) for c in pts[0, 0]), self.thickness // 2, colour, -1, cv2.LINE_AA
                )
            else:
                cv2.polylines(image, [pts], False, colour, self.thickness, cv2.LINE_AA)
        return image
