"""Recorded RGB-D sequences in a folder: uint16 depth PNGs with optional colour images beside them.

Layouts found, in this order: ``PATH/depth/*.png`` with ``PATH/registered|colour|color|rgb/*.png|jpg``
(what ``diffprocam simulate rgbd`` writes: ``registered/`` is the colour image resampled onto the depth
pixels, preferred because content drawn on it lands on the depth image; a separate colour camera's
``colour/`` only where nothing registered exists, assumed to share the depth camera's field of view);
or files named ``*depth*.png`` and ``*registered*|*colour*|*color*|*rgb*`` in ``PATH`` itself. Depth and colour are paired by
sorted order. Depth PNG values times ``depth_scale`` are metres (0.001 for Kinect-style millimetres);
0 stays 0 (no measurement).
"""

import pathlib

import cv2
import numpy as np

from ..errors import SourceExhausted
from ..frames import Frame
from .pacing import Pacer

_COLOUR_NAMES = ("registered", "colour", "color", "rgb")
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def find_sequence(path) -> tuple[list[pathlib.Path], list[pathlib.Path] | None]:
    """The depth files of a recorded folder and its colour files (``None`` without colour), paired."""
    root = pathlib.Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"dir source: {root} is not a folder")

    def images(folder, match=lambda name: True):
        return sorted(
            p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES and match(p.name.lower())
        )

    if (root / "depth").is_dir():
        depth = images(root / "depth")
        found = (images(root / n) for n in _COLOUR_NAMES if (root / n).is_dir())
        colour = next((files for files in found if files), None)
    else:
        depth = images(root, lambda n: "depth" in n)
        found = (images(root, lambda n, c=c: c in n) for c in _COLOUR_NAMES)
        colour = next((files for files in found if files), None)
    if not depth:
        raise FileNotFoundError(f"dir source: no depth PNGs in {root} (expected depth/*.png or *depth*.png)")
    if colour is not None and len(colour) != len(depth):
        raise ValueError(f"dir source: {len(depth)} depth images but {len(colour)} colour images in {root}")
    return depth, colour


def read_depth_png(path, depth_scale: float) -> np.ndarray:
    """A uint16 depth PNG as float32 metres."""
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
        got = "unreadable" if raw is None else f"{raw.dtype} {raw.shape}"
        raise ValueError(f"{path}: expected a single-channel uint16 depth PNG, got {got}")
    return raw.astype(np.float32) * np.float32(depth_scale)


def read_colour(path) -> np.ndarray:
    """A colour image as uint8 RGB."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{path}: not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class DirectorySource:
    """Plays a recorded folder at ``fps`` (``None``: as fast as read), looping unless ``loop=False``.

    **Attributes:** ``camera_size``: ``(w, h)`` of the depth images; ``depth_files``, ``colour_files``.
    """

    def __init__(self, path, depth_scale: float = 0.001, fps: float | None = 30.0, loop: bool = True):
        self.depth_files, self.colour_files = find_sequence(path)
        self.depth_scale, self.loop = float(depth_scale), loop
        h, w = read_depth_png(self.depth_files[0], self.depth_scale).shape
        self.camera_size = (w, h)
        self._pacer = Pacer(fps)
        self._index = 0

    def read(self) -> Frame:
        n = len(self.depth_files)
        if self._index >= n and not self.loop:
            raise SourceExhausted(f"dir source: all {n} frames played")
        k = self._index % n
        depth = read_depth_png(self.depth_files[k], self.depth_scale)
        colour = read_colour(self.colour_files[k]) if self.colour_files else None
        t = self._pacer.wait()
        self._index += 1
        return Frame(self._index - 1, t, depth, colour)

    def close(self) -> None:
        pass
