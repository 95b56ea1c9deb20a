"""The follower in closed loop on the simulated mobile robot, and the ROS node that sends its commands.

The closed loop runs one scripted walk (a zigzag between crates and a pole) at half resolution; the full
five walks at 512×424 are the experiment ``experiments/follow_walks.py``. The ROS test runs
``diffprocam live --app follow --source sim --sink ros`` against a real ``rosmaster`` and checks that
the ``geometry_msgs/Twist`` on ``cmd_vel`` and the ``geometry_msgs/PointStamped`` on ``person`` are the
commands and tracks the node computed.
"""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from runtime_fakes import apt_install

from diffprocam.pipelines import run_follow
from diffprocam.sim import follow_walks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_closed_loop_follows_without_collisions():
    world, start = follow_walks(scale=0.5)[2]
    assert world.walk.name == "zigzag"
    run = run_follow(world, start)  # the whole walk, past the crates and the pole, and 3 s more
    summary = run.summary()
    assert summary["collisions"] == 0 and summary["min_clearance_m"] > 0.05, summary
    assert summary["mean_distance_error_m"] <= 0.15, summary
    assert summary["track_kept"] >= 0.98, summary
    # the robot really went somewhere: it followed the person more than 3 m
    assert np.hypot(*(run.robot[-1, :2] - run.robot[0, :2])) > 3.0


def test_simulate_follow_refuses_a_walk_it_does_not_have():
    run = subprocess.run([sys.executable, "-m", "diffprocam", "simulate", "follow", "--walks", "7", "--json"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)  # fmt: skip
    assert run.returncode == 2 and run.stdout == ""
    assert "--walks: expected 1 to 5" in run.stderr


@pytest.fixture(scope="module")
def master(ros):
    from runtime.ros_follow import import_geometry_msgs

    try:
        return ros, *import_geometry_msgs()
    except ImportError:  # MissingDependency is an ImportError
        apt_install("python3-geometry-msgs")
    try:
        return ros, *import_geometry_msgs()
    except ImportError as error:
        pytest.skip(f"{error} (apt could not install python3-geometry-msgs)")


def test_follow_node_publishes_twist_and_point(master):
    rospy, Twist, PointStamped = master
    twists, points = [], []
    subs = [rospy.Subscriber("/cmd_vel", Twist, twists.append, queue_size=100),
            rospy.Subscriber("/person", PointStamped, points.append, queue_size=100)]  # fmt: skip
    node = subprocess.run(
        [sys.executable, "-m", "diffprocam", "live", "--app", "follow", "--source", "sim", "--sink", "ros",
         "--sim-scale", "0.5", "--frames", "25", "--ros-timeout", "20"],
        capture_output=True, text=True, cwd=ROOT, timeout=240,
    )  # fmt: skip
    time.sleep(0.5)
    for sub in subs:
        sub.unregister()
    assert node.returncode == 0, node.stderr[-2000:]
    lines = [json.loads(line) for line in node.stdout.splitlines()]
    assert len(lines) == 25
    # publishers connect asynchronously: the first messages may be lost, the rest arrive in order
    assert len(twists) >= 15 and len(points) >= 15
    sent = [(line["v"], line["omega"]) for line in lines]
    got = [(round(t.linear.x, 3), round(t.angular.z, 3)) for t in twists]
    assert got == sent[len(sent) - len(got) :]
    assert any(v > 0.05 for v, _ in got)  # the person walks away: the robot drives after them
    tracked = [line["person"] for line in lines if line["person"] is not None]
    got_points = [[round(p.point.x, 3), round(p.point.y, 3)] for p in points]
    assert got_points == tracked[len(tracked) - len(got_points) :]
    assert all(p.header.frame_id == "base_link" and p.point.z == 0.0 for p in points)
    assert all(0.8 < x < 2.5 for x, _ in got_points)  # the person 1-2 m ahead of the base
