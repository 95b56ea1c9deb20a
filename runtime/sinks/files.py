"""Sinks that do not drive a display: nothing, numbered PNG files, a video file."""

import pathlib

import cv2
import numpy as np


class NullSink:
    """Accepts every frame and does nothing: measures the loop without an output device.

    **Attributes:** ``frames``: how many frames were written; ``last``: the last one.
    """

    def __init__(self):
        self.frames, self.last = 0, None

    def write(self, image: np.ndarray) -> None:
        self.frames += 1
        self.last = image

    def close(self) -> None:
        pass


class DirectorySink:
    """Writes each frame as ``PATH/frame_000000.png`` (RGB images, numbered in write order)."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        target = self.path / f"frame_{self.frames:06d}.png"
        if not cv2.imwrite(str(target), cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)):
            raise OSError(f"dir sink: could not write {target}")
        self.frames += 1

    def close(self) -> None:
        pass


class VideoSink:
    """Writes frames to a video file with ``cv2.VideoWriter`` (codec from the suffix: ``.avi`` → MJPG,
    otherwise mp4v), opened at the first frame's size."""

    def __init__(self, path, fps: float = 30.0):
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self._writer = None
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        h, w = image.shape[:2]
        if self._writer is None:
            fourcc = cv2.VideoWriter_fourcc(*("MJPG" if self.path.suffix.lower() == ".avi" else "mp4v"))
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
            if not self._writer.isOpened():
                self._writer = None
                raise OSError(f"video sink: cannot open {self.path} for writing")
            self._size = (w, h)
        if (w, h) != self._size:
            raise ValueError(
                f"video sink: frame size {w}x{h} differs from the video's {self._size[0]}x{self._size[1]}"
            )
        self._writer.write(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
