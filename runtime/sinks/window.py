"""A fullscreen window on display N (SDL2 through pygame, the optional ``[display]`` extra): the projector.

A robot's computer often has several outputs, so the window first shows an identification pattern for
``identify_s`` seconds — a white border (is the whole image on screen?), a checkerboard, and the display
number and size in large digits — so that the person at the projector sees which output it is. SDL
windows belong to the thread that made them, so the window opens in :meth:`WindowSink.open`, which the
live loop calls from its output thread; constructing the sink only checks that pygame is installed.
"""

import os
import time

import cv2
import numpy as np

from ..errors import MissingDependency


def _import_pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as error:
        raise MissingDependency("pygame", "display", "the window sink") from error
    return pygame


def identification_pattern(width: int, height: int, display: int) -> np.ndarray:
    """uint8 RGB ``(height, width, 3)``: checkerboard, a 4-pixel white border and ``display`` / size in text."""
    v, u = np.mgrid[0:height, 0:width]
    cell = max(8, min(width, height) // 16)
    checker = ((u // cell + v // cell) % 2).astype(np.uint8) * 60
    image = np.repeat(checker[..., None], 3, axis=2)
    image[:4], image[-4:], image[:, :4], image[:, -4:] = 255, 255, 255, 255
    scale = min(width, height) / 90
    text = str(display)
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, max(2, int(scale * 2)))
    org = ((width - tw) // 2, (height + th) // 2)
    cv2.putText(
        image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 0), max(2, int(scale * 2)), cv2.LINE_AA
    )
    label = f"display {display}: {width}x{height}"
    small = min(width, height) / 600
    cv2.putText(
        image,
        label,
        (16, height - 24),
        cv2.FONT_HERSHEY_SIMPLEX,
        small,
        (255, 255, 255),
        max(1, int(small * 2)),
    )
    return image


class WindowSink:
    """Shows frames fullscreen on SDL display ``display`` (or in a window with ``fullscreen=False``).

    **Arguments:** ``size``: ``(W, H)`` of the frames (the projector's resolution); ``identify_s``: how
    long the identification pattern shows at open (0: not at all); ``on_quit``: called when the window
    is closed or Esc is pressed (the CLI passes the loop's ``stop``).

    Frames whose size differs from the window's are scaled to it (a projector should run at its native
    mode: scaling resamples the warped image).
    """

    def __init__(
        self, size, display: int = 0, fullscreen: bool = True, identify_s: float = 2.0, on_quit=None
    ):
        self._pg = _import_pygame()
        self.size = (int(size[0]), int(size[1]))
        self.display, self.fullscreen, self.identify_s, self.on_quit = (
            int(display),
            fullscreen,
            identify_s,
            on_quit,
        )
        self._screen = None
        self.frames = 0

    def open(self) -> None:
        pg = self._pg
        pg.display.init()
        count = pg.display.get_num_displays()
        if not 0 <= self.display < count:
            pg.display.quit()
            raise ValueError(
                f"window sink: display {self.display} does not exist ({count} found: 0..{count - 1})"
            )
        flags = pg.FULLSCREEN if self.fullscreen else 0
        self._screen = pg.display.set_mode(self.size, flags, display=self.display)
        pg.display.set_caption(f"diffprocam live: display {self.display}")
        pg.mouse.set_visible(False)
        if self.identify_s > 0:
            w, h = self._screen.get_size()
            self._show(identification_pattern(w, h, self.display))
            end = time.perf_counter() + self.identify_s
            while time.perf_counter() < end:
                self._pump()
                time.sleep(0.02)

    def _pump(self) -> None:
        pg = self._pg
        for event in pg.event.get():
            if event.type == pg.QUIT or (event.type == pg.KEYDOWN and event.key == pg.K_ESCAPE):
                if self.on_quit is not None:
                    self.on_quit()

    def _show(self, image: np.ndarray) -> None:
        pg = self._pg
        h, w = image.shape[:2]
        surface = pg.image.frombuffer(np.ascontiguousarray(image).tobytes(), (w, h), "RGB")
        if (w, h) != self._screen.get_size():
            surface = pg.transform.smoothscale(surface, self._screen.get_size())
        self._screen.blit(surface, (0, 0))
        pg.display.flip()

    def write(self, image: np.ndarray) -> None:
        if self._screen is None:
            self.open()
        self._pump()
        self._show(image)
        self.frames += 1

    def close(self) -> None:
        if self._screen is not None:
            self._pg.display.quit()
            self._screen = None
