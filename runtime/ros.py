"""ROS 1 topics as the live loop's ends: the report's projector node (§4.5) without a catkin workspace.

The node subscribes a **depth** topic (``sensor_msgs/Image``, ``16UC1`` millimetres or ``32FC1`` metres,
straight from the RGB-D driver) and an **image** topic (camera-space content a client publishes), warps
the content through the live depth and publishes the projector image (``rgb8``). Here that is
:class:`~runtime.LiveLoop` with :class:`RosDepthSource`, :class:`RosImageContent` and
:class:`RosImageSink`: ``diffprocam live --source ros --content topic --sink ros --calib rig.json``.

``rospy`` comes from Debian (``apt install python3-rospy python3-sensor-msgs``) or a ROS install; a
virtual environment does not see Debian's packages, so they are looked for in
``/usr/lib/python3/dist-packages`` as a last resort. Message timestamps come from another clock, so a
frame's capture time is when its message arrived; ROS subscriber queues drop silently, so gaps are not
seen, but a depth topic that falls silent for ``disconnect_after_s`` counts as a disconnect.
``rospy.init_node`` waits for the master forever; :func:`init_node` waits at most ``master_timeout_s``
and raises :class:`~runtime.RosMasterUnavailable`.
"""

import pathlib
import socket
import sys
import threading
import time
import urllib.parse

import numpy as np

from .errors import MissingDependency, RosMasterUnavailable, SourceDisconnected
from .frames import Frame
from .mailbox import Mailbox
from .sources.bag import image_to_array

_DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def import_rospy():
    """``(rospy, sensor_msgs.msg.Image)``, from this environment or Debian's packages."""
    try:
        import rospy
        from sensor_msgs.msg import Image
    except ImportError:
        if not pathlib.Path(_DEBIAN_DIST_PACKAGES, "rospy").is_dir() or _DEBIAN_DIST_PACKAGES in sys.path:
            raise MissingDependency(
                "rospy",
                None,
                "ROS topics",
                "apt install python3-rospy python3-sensor-msgs (Debian), or source a ROS 1 setup",
            ) from None
        sys.path.append(_DEBIAN_DIST_PACKAGES)  # after the environment's own packages: they win
        return import_rospy()
    return rospy, Image


def _master_answers(uri: str, timeout_s: float) -> bool:
    """Whether a ROS master answers at ``uri``: a TCP connection within ``timeout_s`` (an unreachable host
    must not block), then its XML-RPC ``getPid``."""
    import rosgraph

    parts = urllib.parse.urlsplit(uri)
    try:
        with socket.create_connection((parts.hostname, parts.port or 11311), timeout=max(timeout_s, 0.05)):
            pass
    except (OSError, ValueError):
        return False
    return rosgraph.is_master_online(uri)


def wait_for_master(timeout_s: float = 10.0, log=None) -> str:
    """The master's URI (``ROS_MASTER_URI``) once it answers, polled for at most ``timeout_s`` seconds.

    **Arguments:** ``log``: called with one line when the master does not answer at once.

    **Raises:** :class:`~runtime.RosMasterUnavailable` when it has not answered by then.
    """
    import_rospy()  # rosgraph comes with rospy (from Debian's packages where the environment has none)
    import rosgraph

    uri = rosgraph.get_master_uri()
    deadline = time.monotonic() + timeout_s
    if _master_answers(uri, min(1.0, timeout_s)):
        return uri
    if log is not None:
        log(f"live: waiting for the ROS master at {uri} (up to {timeout_s:g} s)")
    while (left := deadline - time.monotonic()) > 0:
        time.sleep(min(0.25, left))
        if _master_answers(uri, min(1.0, max(deadline - time.monotonic(), 0.0))):
            return uri
    raise RosMasterUnavailable(
        f"no ROS master answered at {uri} within {timeout_s:g} s: start one (roscore), "
        "or point ROS_MASTER_URI at it"
    )


def init_node(name: str = "diffprocam_projector", master_timeout_s: float = 10.0, log=None) -> None:
    """Register this process with the ROS master once (signals stay with the program, not rospy), waiting
    for the master at most ``master_timeout_s`` seconds (:func:`wait_for_master`, which ``log`` reports)."""
    rospy, _ = import_rospy()
    if not rospy.core.is_initialized():
        wait_for_master(master_timeout_s, log)
        rospy.init_node(name, anonymous=False, disable_signals=True)


def image_message(image: np.ndarray):
    """A ``sensor_msgs/Image`` (``rgb8``) holding a uint8 ``(H, W, 3)`` RGB image."""
    _, Image = import_rospy()
    image = np.ascontiguousarray(image, np.uint8)
    h, w = image.shape[:2]
    return Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w, data=image.tobytes())


class RosDepthSource:
    """Depth frames from a ``sensor_msgs/Image`` topic (latest message only).

    **Arguments:** ``topic``; ``depth_scale``: metres per unit of ``16UC1``; ``wait_s``: how long the
    constructor waits for the first message (its size is the camera size); ``timeout_s``: how long a
    read waits; ``disconnect_after_s``: silence after which reads raise ``SourceDisconnected``.
    """

    def __init__(self, topic: str = "depth", depth_scale: float = 0.001, wait_s: float = 30.0,
                 timeout_s: float = 0.2, disconnect_after_s: float = 1.0):  # fmt: skip
        rospy, Image = import_rospy()
        init_node()
        self.topic, self.depth_scale = topic, float(depth_scale)
        self.timeout_s, self.disconnect_after_s = timeout_s, disconnect_after_s
        self._box = Mailbox()
        self._count = 0
        self._last = time.perf_counter()
        self._subscriber = rospy.Subscriber(topic, Image, self._receive, queue_size=1, buff_size=2**24)
        first = self._box.take(wait_s)
        if first is None:
            self.close()
            raise OSError(f"ros source: no message on {rospy.resolve_name(topic)} within {wait_s:g} s")
        self._first = first
        self.camera_size = (first.depth.shape[1], first.depth.shape[0])

    def _receive(self, msg) -> None:
        t = time.perf_counter()
        pixels = image_to_array(msg)
        depth = (
            pixels if pixels.dtype == np.float32 else pixels.astype(np.float32) * np.float32(self.depth_scale)
        )
        self._last = t
        self._box.put(Frame(self._count, t, depth))
        self._count += 1

    def read(self) -> Frame | None:
        if self._first is not None:
            frame, self._first = self._first, None
            return frame
        frame = self._box.take(self.timeout_s)
        if frame is None and time.perf_counter() - self._last > self.disconnect_after_s:
            raise SourceDisconnected(f"ros source: nothing on {self.topic} for {self.disconnect_after_s:g} s")
        return frame

    def close(self) -> None:
        self._subscriber.unregister()


class RosImageContent:
    """The latest camera-space image published on ``topic`` (black until the first arrives)."""

    def __init__(self, topic: str = "image"):
        rospy, Image = import_rospy()
        init_node()
        self._lock = threading.Lock()
        self._image = None
        self.received = 0
        self._subscriber = rospy.Subscriber(topic, Image, self._receive, queue_size=1, buff_size=2**24)

    def _receive(self, msg) -> None:
        pixels = image_to_array(msg)
        image = pixels if pixels.ndim == 3 else np.repeat(pixels[..., None], 3, axis=2)
        with self._lock:
            self._image = image.astype(np.uint8, copy=False)
            self.received += 1

    def __call__(self, frame: Frame) -> np.ndarray:
        with self._lock:
            image = self._image
        return image if image is not None else np.zeros((*frame.depth.shape, 3), np.uint8)


class RosImageSink:
    """Publishes projector frames as ``rgb8`` ``sensor_msgs/Image`` on ``topic``."""

    def __init__(self, topic: str = "projector/image"):
        rospy, Image = import_rospy()
        init_node()
        self._publisher = rospy.Publisher(topic, Image, queue_size=1)
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        self._publisher.publish(image_message(image))
        self.frames += 1

    def close(self) -> None:
        self._publisher.unregister()
