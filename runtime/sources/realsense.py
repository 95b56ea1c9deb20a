"""An Intel RealSense depth camera through ``pyrealsense2`` (the optional ``[realsense]`` extra).

Depth (z16, scaled to metres by the device's depth scale) with the colour stream aligned to the depth
image (``rs.align``), so content drawn on the colour image lands on the depth pixels the warp uses. A
device that stops answering raises :class:`~runtime.errors.SourceDisconnected` and is restarted on the
next read.
"""

import time

import numpy as np

from ..errors import MissingDependency, SourceDisconnected
from ..frames import Frame


def _import_realsense():
    try:
        import pyrealsense2
    except ImportError as error:
        raise MissingDependency("pyrealsense2", "realsense", "the realsense source") from error
    return pyrealsense2


class RealSenseSource:
    """Aligned depth + colour frames of the first (or ``serial``) RealSense device.

    **Arguments:** ``width``, ``height``, ``fps``: the depth stream's mode (colour uses the same);
    ``timeout_ms``: how long a read waits for a frame before returning ``None``.
    """

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30, serial: str | None = None,
                 timeout_ms: int = 200):  # fmt: skip
        self._rs = _import_realsense()
        self.camera_size = (int(width), int(height))
        self.fps, self.serial, self.timeout_ms = int(fps), serial, int(timeout_ms)
        self._pipeline = None
        self._start()
        self._index = 0

    def _start(self) -> None:
        rs = self._rs
        config = rs.config()
        if self.serial:
            config.enable_device(self.serial)
        w, h = self.camera_size
        config.enable_stream(rs.stream.depth, w, h, rs.format.z16, self.fps)
        config.enable_stream(rs.stream.color, w, h, rs.format.rgb8, self.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as error:
            raise SourceDisconnected(f"realsense source: {error}") from error
        self._depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        self._align = rs.align(rs.stream.depth)
        self._pipeline = pipeline

    def read(self) -> Frame | None:
        if self._pipeline is None:
            self._start()
        try:
            ok, frames = self._pipeline.try_wait_for_frames(self.timeout_ms)
        except RuntimeError as error:  # the device was unplugged
            self.close()
            raise SourceDisconnected(f"realsense source: {error}") from error
        if not ok:
            return None
        t = time.perf_counter()
        frames = self._align.process(frames)
        depth = np.asanyarray(frames.get_depth_frame().get_data()).astype(np.float32) * np.float32(
            self._depth_scale
        )
        colour_frame = frames.get_color_frame()
        colour = np.array(colour_frame.get_data(), dtype=np.uint8) if colour_frame else None
        self._index += 1
        return Frame(self._index - 1, t, depth, colour)

    def close(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
            self._pipeline = None
