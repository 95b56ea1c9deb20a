"""The ROS 1 projector node against a real ``rosmaster``: depth + camera-space image in, projector image out.

Uses Debian's ``python3-rospy``, ``python3-rosmaster`` and ``python3-sensor-msgs`` (installed here through
apt when missing and possible; skipped with the reason where they cannot be had). The node runs as
``diffprocam live --source ros --content topic --sink ros`` in a subprocess; this test is a second node
that publishes real ``sensor_msgs/Image`` messages and checks that the projector image published back
equals the warp of what it sent.
"""

import json
import os
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

import diffprocam
from diffprocam.io import DirectCalibration

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
h, w, W, H = 24, 32, 64, 40

NODE = """
import argparse, sys
from diffprocam.cli import live
parser = argparse.ArgumentParser()
live.register(parser.add_subparsers())
args = parser.parse_args(["live", *sys.argv[1:]])
sys.exit(args.handler(args))
"""


@pytest.fixture(scope="module")
def master(ros):
    from runtime.ros import import_rospy

    return import_rospy()


@pytest.mark.slow  # ~30 s on a loaded 2-core machine: rig and warp set-up, not the loop
def test_projector_node_publishes_the_warp_of_the_image_it_receives(tmp_path, master):
    rospy, Image = master
    from diffprocam.render import Warper
    from runtime.ros import image_message

    # A pinhole depth camera and a projector 10 cm to its right: M = K_p [R | t] diag(K_c^-1, 1).
    K_c = np.array([[30.0, 0, (w - 1) / 2], [0, 30.0, (h - 1) / 2], [0, 0, 1]])
    K_p = np.array([[60.0, 0, (W - 1) / 2], [0, 60.0, (H - 1) / 2], [0, 0, 1]])
    Rt = np.hstack([np.eye(3), [[-0.1], [0.0], [0.0]]])
    M = K_p @ Rt @ np.block([[np.linalg.inv(K_c), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
    calibration = DirectCalibration(M / np.linalg.norm(M), W, H)
    diffprocam.save(calibration, tmp_path / "direct.json")

    depth_mm = np.full((h, w), 1500, np.uint16)
    depth_mm[8:16, 10:20] = 1000  # a box in front of a wall
    content = np.zeros((h, w, 3), np.uint8)
    content[4:20, 6:26] = (255, 128, 0)
    content[10:14] = (0, 0, 255)
    received = []
    sub = rospy.Subscriber("/projector/image", Image, lambda m: received.append(m), queue_size=10)
    pub_depth = rospy.Publisher("/depth", Image, queue_size=1)
    pub_image = rospy.Publisher("/image", Image, queue_size=1)
    node = subprocess.Popen(
        [sys.executable, "-c", NODE, "--source", "ros", "--content", "topic", "--sink", "ros",
         "--calib", str(tmp_path / "direct.json"), "--frames", "15", "--json", "--log-every", "1"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # The node starts up (imports, warp compilation) while this process computes the expected image.
        # (the direct-matrix Warper broadcasts (h, w, 2) * (2,), which the suite's strict promotion refuses)
        with jax.numpy_rank_promotion("allow"):
            depth_m = depth_mm.astype(np.float32) * np.float32(0.001)
            expected = Warper(calibration, camera_size=(w, h))(depth_m, content)
        assert expected.any()
        depth_msg = Image(
            height=h, width=w, encoding="16UC1", is_bigendian=0, step=2 * w, data=depth_mm.tobytes()
        )
        deadline = time.time() + 120
        while node.poll() is None and time.time() < deadline:
            pub_image.publish(image_message(content))
            time.sleep(0.01)
            pub_depth.publish(depth_msg)
            time.sleep(0.04)
        out, err = node.communicate(timeout=30)
    finally:
        if node.poll() is None:
            node.kill()
        sub.unregister()
    assert node.returncode == 0, err[-2000:]
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["frames"] == 15 and summary["errors"] == 0
    assert received, "the node published nothing"
    last = received[-1]
    assert (last.width, last.height, last.encoding) == (W, H, "rgb8")
    got = np.frombuffer(bytes(last.data), np.uint8).reshape(H, W, 3)
    np.testing.assert_array_equal(got, expected)
