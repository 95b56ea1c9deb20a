"""An OpenCV ``VideoCapture`` (a webcam or a video file) as a colour-only source.

Such a camera measures no depth, so every frame carries a constant depth ``plane_depth_m``: the warp then
maps the image as if it lay on a fronto-parallel plane at that distance (the report's affine case). A
device that stops delivering is released and reopened on the next read (the loop retries with backoff).
"""

import time

import cv2
import numpy as np

from ..errors import SourceDisconnected, SourceExhausted
from ..frames import Frame


class VideoSource:
    """Frames of ``cv2.VideoCapture(device)``; ``device`` an index (``"0"``) or a file or stream URL.

    **Arguments:** ``camera_size``: ``(w, h)`` to resize frames to (the calibrated camera's size;
    default: as captured); ``plane_depth_m``: the depth given to every pixel; ``loop``: restart a file
    at its end instead of ending.
    """

    def __init__(self, device: str, camera_size=None, plane_depth_m: float = 2.0, loop: bool = False):
        self.device = int(device) if str(device).isdigit() else str(device)
        self.is_file = not isinstance(self.device, int)
        self.plane_depth_m, self.loop = float(plane_depth_m), loop
        self._capture = self._open()
        if self._capture is None:
            raise OSError(f"video source: cannot open {device!r}")
        if camera_size is None:
            w = int(self._capture.get(cv2.CAP_PROP_FRAME_WIDTH))
            h = int(self._capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
            camera_size = (w, h)
        self.camera_size = tuple(int(s) for s in camera_size)
        self._index = 0

    def _open(self):
        capture = cv2.VideoCapture(self.device)
        if not capture.isOpened():
            capture.release()
            return None
        return capture

    def read(self) -> Frame:
        if self._capture is None:
            self._capture = self._open()
            if self._capture is None:
                raise SourceDisconnected(f"video source: {self.device!r} not available")
        ok, bgr = self._capture.read()
        if not ok:
            if self.is_file and self.loop:
                self._capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                ok, bgr = self._capture.read()
            if not ok and self.is_file:
                raise SourceExhausted(f"video source: end of {self.device}")
            if not ok:
                self._capture.release()
                self._capture = None
                raise SourceDisconnected(f"video source: {self.device!r} stopped delivering frames")
        t = time.perf_counter()
        w, h = self.camera_size
        if bgr.shape[:2] != (h, w):
            bgr = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_AREA)
        colour = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        depth = np.full((h, w), self.plane_depth_m, np.float32)
        self._index += 1
        return Frame(self._index - 1, t, depth, colour)

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()
            self._capture = None
