"""Small stand-ins for the runtime tests: an in-memory depth source, a fast warper, sinks that misbehave."""

import threading
import time

import numpy as np

from runtime import Frame, SourceExhausted
from runtime.sources import Pacer


class CountingSource:
    """Frames 0, 1, 2, … of constant depth (2 m) and a colour image holding the index, at ``fps``.

    Timestamps are taken at delivery, so a frame is late only if something held it back.
    """

    def __init__(self, shape=(12, 16), fps: float | None = 200.0, limit: int | None = None):
        self.shape, self.limit = shape, limit
        self.camera_size = (shape[1], shape[0])
        self._pacer = Pacer(fps)
        self.index = 0
        self.closed = False

    def read(self) -> Frame:
        if self.limit is not None and self.index >= self.limit:
            raise SourceExhausted("done")
        t = self._pacer.wait()
        colour = np.full((*self.shape, 3), self.index % 256, np.uint8)
        frame = Frame(self.index, t, np.full(self.shape, 2.0, np.float32), colour)
        self.index += 1
        return frame

    def close(self) -> None:
        self.closed = True


def passthrough_warper(delay_s: float = 0.0):
    """A warper that returns the content unchanged after ``delay_s`` (a stand-in for the real warp)."""

    def warp(depth, image):
        if delay_s:
            time.sleep(delay_s)
        return image

    return warp


def colour_content(frame):
    return frame.colour


class SlowSink:
    """Takes ``delay_s`` per write."""

    def __init__(self, delay_s: float):
        self.delay_s, self.frames = delay_s, 0

    def write(self, image):
        time.sleep(self.delay_s)
        self.frames += 1

    def close(self):
        pass


class BlockingSink:
    """Blocks in its first write until ``release`` is set (a hung display driver)."""

    def __init__(self):
        self.release = threading.Event()
        self.entered = threading.Event()

    def write(self, image):
        self.entered.set()
        self.release.wait()

    def close(self):
        self.release.set()


class FlakySink:
    """Raises on every ``every``-th write, accepts the others."""

    def __init__(self, every: int = 3):
        self.every, self.calls, self.frames = every, 0, 0

    def write(self, image):
        self.calls += 1
        if self.calls % self.every == 0:
            raise RuntimeError("display lost")
        self.frames += 1

    def close(self):
        pass


def apt_install(*packages: str) -> None:
    """Install Debian packages for a test where that is possible (root with apt); a failed install
    is retried once after ``apt-get update`` (a fresh machine may have no package lists)."""
    import os
    import shutil
    import subprocess

    if not shutil.which("apt-get") or os.geteuid() != 0:
        return
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    install = ["apt-get", "install", "-y", "-qq", *packages]
    if subprocess.run(install, capture_output=True, timeout=900, env=env).returncode != 0:
        subprocess.run(["apt-get", "update", "-qq"], capture_output=True, timeout=600, env=env)
        subprocess.run(install, capture_output=True, timeout=900, env=env)


ROS_PACKAGES = ("python3-rospy", "python3-rosmaster", "python3-sensor-msgs")
"""The Debian ROS 1 packages of the projector node's tests."""


def ros_tools(*packages: str) -> None:
    """Make sure ``rosmaster`` and the Debian ROS 1 ``packages`` are there (installing them through apt
    where possible), else skip the test saying which packages could not be had."""
    import shutil

    import pytest

    if shutil.which("rosmaster") is None:
        apt_install(*packages)
    if shutil.which("rosmaster") is None:
        pytest.skip(f"rosmaster not available and apt cannot install {' '.join(packages)}")


def ros_session():
    """A real ``rosmaster --core`` on a free local port and this process's client node registered with it,
    for a session-scoped fixture (rospy allows one node per process): yields ``rospy``, sets
    ``ROS_MASTER_URI`` for this process and its children, stops the master afterwards. Skips the tests
    when ROS 1 cannot be had or the master does not come up within 10 s."""
    import os
    import socket
    import subprocess

    import pytest

    from runtime.ros import import_rospy

    ros_tools(*ROS_PACKAGES)
    try:
        rospy, _ = import_rospy()
    except ImportError as error:  # MissingDependency is an ImportError
        pytest.skip(f"{error} (apt could not install {' '.join(ROS_PACKAGES)})")
    import rosgraph

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    uri = f"http://127.0.0.1:{port}"
    server = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    os.environ["ROS_MASTER_URI"] = uri
    os.environ.setdefault("ROS_HOSTNAME", "127.0.0.1")
    for _ in range(100):
        if rosgraph.is_master_online(uri):
            break
        time.sleep(0.1)
    else:
        server.kill()
        pytest.skip("rosmaster did not come up")
    rospy.init_node("diffprocam_test_client", anonymous=True, disable_signals=True)
    try:
        yield rospy
    finally:
        server.terminate()
        server.wait(10)
