"""The laser corridor of Fig. 5 and the follower's law, against hand-worked geometry."""

import math

import numpy as np

from diffprocam.control import (
    CorridorConfig,
    FollowerConfig,
    VelocityCommand,
    corridor_check,
    follow_command,
    follower_command,
    in_corridor,
    scan_points,
    target_point,
)

CONFIG = CorridorConfig(max_distance_m=1.5, half_width_m=0.3, max_angle_deg=60.0, person_radius_m=0.4)


def test_a_point_is_in_the_corridor_only_inside_all_four_limits():
    points = np.array([
        [1.0, 0.2],  # inside
        [1.0, 0.35],  # too far from the line
        [1.6, 0.0],  # beyond the maximum distance
        [0.1, 0.25],  # off the line by less than the width, but 68 deg off the vector: beside, not ahead
        [-0.5, 0.0],  # behind
        [2.0, 0.1],  # beyond, near the person
    ])  # fmt: skip
    inside = in_corridor(points, 0.0, person=(1.1, 0.25), config=CONFIG)
    assert inside.tolist() == [False, False, False, False, False, False]  # (1.0, 0.2) is the person's leg
    inside = in_corridor(points, 0.0, person=(3.0, 0.0), config=CONFIG)
    assert inside.tolist() == [True, False, False, False, False, False]
    # rotating the frame rotates the corridor
    c, s = math.cos(0.7), math.sin(0.7)
    turned = points @ np.array([[c, s], [-s, c]])
    assert in_corridor(turned, 0.7, person=None, config=CONFIG).tolist() == [
        True,
        False,
        False,
        False,
        False,
        True,
    ][:5] + [False]


def test_the_vector_is_shifted_to_the_first_free_side_or_the_robot_stops():
    # a post 1 m ahead, 0.1 m to the left: straight on is blocked; the vector turns in 10 deg steps,
    # alternately left and right, and takes the first direction that leaves the post > 0.3 m off its line
    post = np.array([[1.0, 0.1]])
    result = corridor_check(post, 0.0, person=(3.0, 0.0), config=CONFIG)
    shifted = result.heading
    u = np.array([math.cos(shifted), math.sin(shifted)])
    assert result.status == "steering" and abs(post[0, 0] * u[1] - post[0, 1] * u[0]) > 0.3
    for smaller in np.arange(0.0, abs(shifted) - 1e-9, math.radians(CONFIG.step_deg)):
        for sign in (1, -1):
            assert in_corridor(post, sign * smaller, None, CONFIG).any()
    # a wall across the way: nothing free within 60 deg -> blocked, and the command stops
    wall = np.stack([np.full(41, 0.8), np.linspace(-2, 2, 41)], axis=1)
    assert corridor_check(wall, 0.0, person=(3.0, 0.0), config=CONFIG).status == "blocked"
    command = follow_command((3.0, 0.0), None, wall, VelocityCommand(0.0, 0.0, ""), 1.0, corridor=CONFIG)
    assert command.status == "blocked" and command.v == 0.0


def test_the_follower_holds_the_target_circle():
    p = np.array([3.0, 4.0])  # 5 m away
    np.testing.assert_allclose(target_point(p, 1.0), p * 0.8)
    config = FollowerConfig(k_v=0.5, k_omega=1.0, v_max=10, omega_max=10, a_max=1e9, alpha_max=1e9)
    straight = follower_command((3.0, 0.0), None, VelocityCommand(0, 0, ""), 0.1, config)
    assert math.isclose(straight.v, 0.5 * (3.0 - 1.0)) and straight.omega == 0.0
    # the person walking away at 0.6 m/s is fed forward
    walking = follower_command((3.0, 0.0), (0.6, 0.0), VelocityCommand(0, 0, ""), 0.1, config)
    assert math.isclose(walking.v, 1.0 + 0.6)
    # off to the left: turn towards them, speed scaled by cos(bearing)
    side = follower_command(p, None, VelocityCommand(0, 0, ""), 0.1, config)
    bearing = math.atan2(4.0, 3.0)
    assert math.isclose(side.omega, bearing) and math.isclose(side.v, 0.5 * 4.0 * math.cos(bearing))
    # acceleration limits: from standstill, at most a_max * dt
    limited = follower_command((3.0, 0.0), None, VelocityCommand(0, 0, ""), 0.1, FollowerConfig())
    assert math.isclose(limited.v, FollowerConfig().a_max * 0.1)
    # no track: stop
    assert follower_command(None, None, limited, 0.1).v == 0.0


def test_scan_points_drop_missing_returns():
    pts = scan_points([1.0, np.inf, 0.0, 2.0], [0.0, 0.5, 1.0, math.pi / 2])
    np.testing.assert_allclose(pts, [[1.0, 0.0], [0.0, 2.0]], atol=1e-12)
