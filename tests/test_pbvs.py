"""Position-based visual servoing of a simulated gripper tracked with Lucas–Kanade in the stereo pair.

References: exact triangulation and Procrustes of known points, the closed-form exponential decay of the
PBVS error, and the simulator's true gripper pose for the convergence from 20 random starts.
"""

import cv2
import numpy as np
import pytest

from diffprocam.control import (
    PbvsGains,
    SimulatedGripper,
    kabsch,
    pbvs_velocity,
    pose_error,
    reconstruct_target,
    triangulate,
)
from diffprocam.pipelines import random_servo_starts, simulate_grasp_servoing
from diffprocam.sim import table_stereo_procam_rig


@pytest.fixture(scope="module")
def rig():
    return table_stereo_procam_rig(1.0)


def _cameras(rig):
    poses = (np.eye(4), np.asarray(rig[0].T_right_left.matrix(), float))
    return [np.asarray(c.K, float) @ T[:3] for c, T in zip(rig[0].cameras, poses, strict=True)]


def test_triangulate_exact(rig):
    P1, P2 = _cameras(rig)
    X = np.random.default_rng(0).uniform([-0.2, -0.1, 0.6], [0.2, 0.1, 1.0], (12, 3))
    x = [(h := np.c_[X, np.ones(12)] @ P.T)[:, :2] / h[:, 2:] for P in (P1, P2)]
    assert triangulate(P1, P2, x[0], x[1]) == pytest.approx(X, abs=1e-9)


def test_kabsch_recovers_a_pose():
    R = cv2.Rodrigues(np.array([0.3, -0.2, 0.5]))[0]
    t = np.array([0.1, -0.05, 0.8])
    model = np.random.default_rng(1).normal(size=(9, 3))
    R_hat, t_hat = kabsch(model, model @ R.T + t)
    assert R_hat == pytest.approx(R, abs=1e-12) and t_hat == pytest.approx(t, abs=1e-12)


def test_pbvs_error_decays_exponentially():
    """With exact pose feedback and no saturation each axis decays as ``(1 − λ dt)ⁿ``, which for small
    steps is ``exp(−λ t)``: after 2 s at dt = 1 ms the error is ``e₀ exp(−2λ)`` to 0.2 %."""
    gains = PbvsGains(translation=(1.0, 0.5, 1.0), rotation=1.0, max_speed=10.0, max_turn=10.0)
    goal = np.eye(4)
    start = np.eye(4)
    start[:3, 3] = (0.05, 0.04, -0.03)
    start[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.2, 0.0]))[0]
    gripper = SimulatedGripper(start)
    for _ in range(2000):
        v, omega = pbvs_velocity(gripper.pose, goal, gains)
        gripper.move(v, omega, 1e-3)
    assert gripper.pose[:3, 3] == pytest.approx(
        np.array([0.05, 0.04, -0.03]) * np.exp([-2.0, -1.0, -2.0]), rel=2e-3
    )
    # The rotation error turns about a fixed axis and decays at the same rate: 0.2 rad · e⁻².
    assert np.radians(pose_error(gripper.pose, goal)[1]) == pytest.approx(0.2 * np.exp(-2.0), rel=2e-3)


def test_reconstruct_target_on_a_rendered_object(rig):
    """The target's centre from two views of a sphere: within 1 cm of the truth (the centroids of the two
    silhouettes are not the images of its centre, and a ball is seen a little from above)."""
    rig_, T_left_room = rig
    P1, P2 = _cameras(rig)
    centre_room = np.array([0.02, -0.04, 0.7])
    centre = np.asarray(T_left_room.apply(centre_room))
    contours, centroids = [], []
    for P in (P1, P2):
        points = centre + 0.04 * np.array([[np.cos(a), np.sin(a) * np.cos(b), np.sin(a) * np.sin(b)]
                                           for a in np.linspace(0, np.pi, 30) for b in np.linspace(0, 2 * np.pi, 60)])  # fmt: skip
        x = (h := np.c_[points, np.ones(len(points))] @ P.T)[:, :2] / h[:, 2:]
        hull = cv2.convexHull(x.astype(np.float32)).reshape(-1, 2)
        contours.append(hull)
        m = cv2.moments(hull)
        centroids.append(np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]))
    target = reconstruct_target(P1, P2, centroids, contours)
    assert np.linalg.norm(target.centre - centre) < 0.01
    assert target.semi_axes == pytest.approx([0.04, 0.04], rel=0.1)


def test_pbvs_converges_from_20_random_starts(rig):
    rig_, T_left_room = rig
    goal = np.eye(4)
    goal[:3, 3] = np.asarray(T_left_room.apply(np.array([0.0, -0.08, 0.7])))
    finals = []
    for k, start in enumerate(random_servo_starts(goal, 20, seed=0)):
        run = simulate_grasp_servoing(rig_, start, goal, seed=k, max_frames=20)
        assert run.errors_m[0] > 0.04
        finals.append((run.final_m, run.final_deg))
    finals = np.array(finals)
    assert np.all(finals[:, 0] < 0.005), finals
    assert np.all(finals[:, 1] < 2.0), finals
