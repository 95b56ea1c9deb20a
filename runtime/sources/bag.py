"""ROS bag files as a source: ``sensor_msgs/Image`` depth (and colour) topics, through the ``rosbags`` library.

ROS 1 ``.bag`` files and ROS 2 bags (a folder with ``metadata.yaml`` and sqlite3 or MCAP storage) are
read without a ROS installation (``rosbags`` is pure Python; the optional ``[ros]`` extra). Each depth
message becomes a frame, paired with the latest colour message before it. Depth encodings: ``16UC1`` /
``mono16`` (× ``depth_scale`` metres, millimetres by ROS convention) and ``32FC1`` (metres); colour:
``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``. Playback is paced at ``fps`` like the other
recorded sources (not at the recorded timestamps) and loops unless ``loop=False``.
"""

import pathlib

import numpy as np

from ..errors import MissingDependency, SourceExhausted
from ..frames import Frame
from .pacing import Pacer

_COLOUR_HINTS = ("color", "colour", "rgb", "image")


def _import_rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as error:
        raise MissingDependency("rosbags", "ros", "the bag source") from error
    return AnyReader, get_typestore(Stores.ROS2_HUMBLE)


def image_to_array(msg) -> np.ndarray:
    """The pixels of a ``sensor_msgs/Image`` message: ``(h, w)`` for one channel, ``(h, w, 3)`` RGB else."""
    channels = {"16UC1": ("u2", 1), "mono16": ("u2", 1), "32FC1": ("f4", 1), "mono8": ("u1", 1), "8UC1": ("u1", 1),
                "rgb8": ("u1", 3), "bgr8": ("u1", 3), "rgba8": ("u1", 4), "bgra8": ("u1", 4)}  # fmt: skip
    if msg.encoding not in channels:
        raise ValueError(
            f"bag source: unsupported image encoding {msg.encoding!r} (expected one of {sorted(channels)})"
        )
    kind, n = channels[msg.encoding]
    dtype = np.dtype(kind).newbyteorder(">" if msg.is_bigendian else "<")
    row = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)[
        :, : msg.width * n * dtype.itemsize
    ]
    pixels = row.copy().view(dtype).reshape(msg.height, msg.width, n).astype(dtype.newbyteorder("="))
    if msg.encoding.startswith("bgr"):
        pixels = pixels[..., 2::-1]
    elif n == 4:
        pixels = pixels[..., :3]
    return pixels[..., 0] if n == 1 else np.ascontiguousarray(pixels)


class BagSource:
    """Depth (+ colour) frames from a ROS 1 or ROS 2 bag.

    **Arguments:** ``path``: the ``.bag`` file or ROS 2 bag folder; ``depth_topic`` / ``colour_topic``:
    default: the ``sensor_msgs/Image`` topic with "depth" in its name, and another image topic (one
    named like colour/rgb/image first; ``colour_topic=""`` for none); ``depth_scale``: metres per unit of
    integer depth; ``fps``: playback rate; ``loop``.

    **Attributes:** ``camera_size``; ``depth_topic``; ``colour_topic``; ``frames``: depth messages.
    """

    def __init__(self, path, depth_topic=None, colour_topic=None, depth_scale: float = 0.001,
                 fps: float | None = 30.0, loop: bool = True):  # fmt: skip
        reader_cls, self._typestore = _import_rosbags()
        self.path = pathlib.Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"bag source: {self.path} does not exist")
        self._reader = reader_cls([self.path], default_typestore=self._typestore)
        self._reader.open()
        images = sorted(
            {c.topic for c in self._reader.connections if c.msgtype.endswith("sensor_msgs/msg/Image")}
        )
        self.depth_topic = depth_topic or next((t for t in images if "depth" in t.lower()), None)
        if self.depth_topic not in images:
            self._reader.close()
            raise ValueError(
                f"bag source: no depth image topic {self.depth_topic or ''!r} in {self.path} (image topics: {images})"
            )
        if colour_topic is None:
            others = [t for t in images if t != self.depth_topic]
            colour_topic = next((t for t in others if any(h in t.lower() for h in _COLOUR_HINTS)), None) or (
                others[0] if others else ""
            )
        self.colour_topic = colour_topic or None
        self.depth_scale, self.loop = float(depth_scale), loop
        self.frames = sum(c.msgcount for c in self._reader.connections if c.topic == self.depth_topic)
        self._messages = self._iterate()
        self._pacer = Pacer(fps)
        self._index = 0
        first = self._next_pair()
        self.camera_size = (first[0].shape[1], first[0].shape[0])
        self._pending = first

    def _iterate(self):
        topics = {self.depth_topic, self.colour_topic} - {None}
        connections = [c for c in self._reader.connections if c.topic in topics]
        return self._reader.messages(connections=connections)

    def _depth_metres(self, msg) -> np.ndarray:
        pixels = image_to_array(msg)
        if pixels.ndim != 2:
            raise ValueError(
                f"bag source: depth topic {self.depth_topic} has colour encoding {msg.encoding!r}"
            )
        if pixels.dtype == np.float32:
            return pixels
        return pixels.astype(np.float32) * np.float32(self.depth_scale)

    def _next_pair(self):
        colour = getattr(self, "_colour", None)
        for connection, _, raw in self._messages:
            msg = self._reader.deserialize(raw, connection.msgtype)
            if connection.topic == self.colour_topic:
                pixels = image_to_array(msg)
                colour = self._colour = (
                    pixels if pixels.ndim == 3 else np.repeat(pixels[..., None], 3, axis=2)
                )
            else:
                return self._depth_metres(msg), colour
        if not self.loop or self._index == 0:
            raise SourceExhausted(
                f"bag source: all {self.frames} depth messages of {self.depth_topic} played"
            )
        self._messages = self._iterate()
        return self._next_pair()

    def read(self) -> Frame:
        if self._pending is not None:
            pair, self._pending = self._pending, None
        else:
            pair = self._next_pair()
        t = self._pacer.wait()
        self._index += 1
        return Frame(self._index - 1, t, pair[0], pair[1])

    def close(self) -> None:
        self._reader.close()
