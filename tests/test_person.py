"""The person tracker against the simulator's truth, its pieces against closed forms, its faults.

The sequence: the robot turns on the spot (±57°, an 11 s period) while the person walks 1.2–4 m away,
turns, pauses, leaves the view at the sides and is absent for seconds, with two person-sized cabinets,
a pole and a crate in the room, on the Kinect-like depth camera with its noise. It is rendered once
(half resolution, 256×212: the tracker then works on every pixel, the same sampling as every second
pixel of 512×424) and shared by the tests.
"""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from diffprocam.control import VelocityCommand, follow_command
from diffprocam.perceive import (
    ClusterPersonDetector,
    ConstantVelocityKalman,
    PersonTracker,
    PersonTrackerConfig,
    histogram_threshold,
    level_rotation,
)
from diffprocam.pipelines import person_json, score_person_tracks, simulated_person_frames, track_person
from diffprocam.sim import MobileWorld, frame_key, turning_robot_sequence
from diffprocam.sim._rigs import default_rgbd_rig, scale_camera

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent
FRAMES, RATE, SCALE = 120, 8.0, 0.5


@pytest.fixture(scope="module")
def sequence():
    camera = scale_camera(default_rgbd_rig().depth_camera, SCALE)
    camera, frames = simulated_person_frames(FRAMES, rate_hz=RATE, seed=3, camera=camera, with_truth=True)
    return camera, list(frames)


def _world(**mounting) -> MobileWorld:
    """The test sequence's room with another camera mounting (the same scene: nothing to recompile)."""
    world, _ = turning_robot_sequence()
    return dataclasses.replace(world, camera=None, scale=SCALE, **mounting)


def _config():
    return PersonTrackerConfig(stride=1)


@pytest.mark.parametrize(
    "odometry, stride",
    [(True, 1), (False, 1), (True, None)],
    ids=["with-odometry", "robot-frame", "default-stride"],
)
def test_tracker_finds_the_person_from_a_turning_robot(sequence, odometry, stride):
    """Every pixel here samples the body as every 2nd of 512x424 does; the default stride here (2)
    samples it more coarsely than the default at 512x424 (every 3rd pixel)."""
    camera, frames = sequence
    if not odometry:
        frames = [f[:4] for f in frames]
    tracks = [track for _, track in track_person(frames, camera, PersonTrackerConfig(stride=stride))]
    truths = [f[5] for f in sequence[1]]
    score = score_person_tracks(tracks, truths)
    # the sequence has what it promises: the person in view (at least half of them) for more than half
    # of the frames, partly out of view at the sides, absent for seconds, near and far
    visible = np.array([t.visible_fraction for t in truths])
    ranges = np.array([np.hypot(*t.person_base) for t in truths])
    assert score["in_view"] == np.sum(visible >= 0.5) >= FRAMES // 2
    assert np.sum((visible > 0) & (visible < 0.5)) >= 5 and np.sum(visible == 0) >= 2 * RATE
    assert ranges.min() < 1.6 and ranges.max() > 3.5
    assert score["detection_rate"] >= 0.95, score
    assert score["mean_error_m"] <= 0.10, score
    assert score["false_report_rate"] <= 0.02, score


def test_the_clustering_baseline_takes_the_cabinets_for_people(sequence):
    """The practical baseline (ground-plane clustering with size limits) on the same frames: its false
    reports stand on the person-sized cabinets, which the depth tracker's head check rejects; so the
    depth tracker is the default."""
    camera, frames = sequence
    detector = ClusterPersonDetector(camera, _config())
    tracks = [detector.update(f[2], f[1]) for f in frames]
    truths = [f[5] for f in frames]
    score = score_person_tracks(tracks, truths)
    assert score["false_report_rate"] > 0.1, score
    world, _ = turning_robot_sequence()
    cabinets = [o for o in world.obstacles if o.name == "cabinet"]
    for track, f in zip(tracks, frames, strict=True):
        error = np.hypot(*(track.floor - f[5].person_base)) if track.measured else 0.0
        if track.measured and (f[5].visible_fraction == 0.0 or error > 0.5):
            x, y, th = f[4]
            c, s = math.cos(th), math.sin(th)
            point = np.array(
                [[x + c * track.floor[0] - s * track.floor[1], y + s * track.floor[0] + c * track.floor[1]]]
            )
            assert min(float(o.distance(point)[0]) for o in cabinets) < 0.3


def test_the_reported_point_is_the_body_axis_not_the_visible_surface(sequence):
    """The visible surface's centroid lies ~0.11 m nearer than the axis; without the correction the
    error along the line of sight is that large, with it near zero."""
    camera, frames = sequence
    along = {}
    for offset in (0.0, 0.11):
        config = PersonTrackerConfig(stride=1, surface_to_axis_m=offset)
        errors = []
        for (_, track), f in zip(track_person(frames[:60], camera, config), frames[:60], strict=True):
            truth = f[5]
            if track.measured and truth.visible_fraction >= 0.9:
                sight = truth.person_base / np.linalg.norm(truth.person_base)
                errors.append(float((track.floor - truth.person_base) @ sight))
        along[offset] = float(np.median(errors))
    assert along[0.0] < -0.07
    assert abs(along[0.11]) < 0.04


def test_histogram_threshold_is_the_deepest_valley_between_two_peaks():
    # eqs. 6-8 by hand: peaks of 50 (bin 2) and 80 (bin 8), the valley floor 3 at bin 5
    h = np.array([0, 10, 50, 20, 8, 3, 9, 30, 80, 40, 5])
    k = histogram_threshold(h)
    left = [max(h[:i]) - h[i] for i in range(1, len(h) - 1)]
    right = [max(h[i + 1 :]) - h[i] for i in range(1, len(h) - 1)]
    assert k == 1 + int(np.argmax(np.add(left, right))) == 5


def test_floor_rotation_recovers_the_mounting():
    """Eq. 5's R fitted from the floor equals the simulated camera's true pitch and roll."""
    world = _world(camera_pitch_deg=7.0, camera_roll_deg=3.0)
    frame = world.frame(0.0, (1.1, 3.7, 0.0), frame_key(0, 0))
    track = PersonTracker(world.camera, PersonTrackerConfig(stride=1)).update(frame.depth, 0.0)
    R_base_camera = world.T_base_camera()[:3, :3]
    true_up = R_base_camera.T @ np.array([0.0, 0.0, 1.0])
    expected = level_rotation(true_up)
    angle = np.degrees(np.arccos(np.clip((np.trace(track.R_level_camera.T @ expected) - 1) / 2, -1, 1)))
    assert angle < 0.3
    assert abs(track.floor_height - 0.9) < 0.01


def test_kalman_filter_follows_a_constant_velocity_and_rejects_a_jump():
    R = np.eye(2) * 0.03**2
    exact = ConstantVelocityKalman([0.0, 0.0], 0.05, q=0.5)
    noisy = ConstantVelocityKalman([0.0, 0.0], 0.05, q=0.5)
    rng = np.random.default_rng(0)
    for k in range(1, 40):
        for f, noise in ((exact, 0.0), (noisy, 0.03)):
            f.predict(0.1)
            assert f.update(np.array([0.08 * k, -0.05 * k]) + rng.normal(0, noise, 2), R)
    # on a straight walk at constant speed the model is exact: position and velocity converge to it
    np.testing.assert_allclose(exact.x, [0.08 * 39, -0.05 * 39, 0.8, -0.5], atol=1e-6)
    # with noise the velocity error is within three of the filter's own standard deviations
    sigma = np.sqrt(np.diag(noisy.P)[2:])
    assert np.all(np.abs(noisy.velocity - [0.8, -0.5]) < 3 * sigma)
    before = exact.position
    exact.predict(0.1)
    assert not exact.update(exact.position + [1.5, 0.0], R)  # 1.5 m in 0.1 s: not this person
    np.testing.assert_allclose(exact.position, before + 0.1 * exact.velocity, atol=1e-12)


def _stopped(track):
    return follow_command(track.floor if track.has_track else None, track.velocity, np.zeros((0, 2)),
                          VelocityCommand(0.4, 0.2, "following"), 0.1)  # fmt: skip


def test_bad_input_gives_a_status_and_a_zero_command(sequence):
    camera, frames = sequence
    tracker = PersonTracker(camera, _config())
    zero = tracker.update(np.zeros((camera.height, camera.width)), 0.0)
    assert zero.status == "no_depth" and zero.camera is None
    wall_only = np.zeros((camera.height, camera.width))
    wall_only[: camera.height // 2] = 2.0  # a wall above the horizon, nothing returned from below it
    wall = tracker.update(wall_only, 0.1)
    assert wall.status == "no_floor" and wall.camera is None
    # the camera on its side: the floor is a vertical plane in the image
    side = tracker.update(
        _world(camera_roll_deg=90.0).frame(0.0, (1.1, 3.7, 0.0), frame_key(0, 0)).depth, 0.2
    )
    assert side.status == "floor_not_level" and "pitch and roll" in side.message
    for track in (zero, wall, side):
        command = _stopped(track)
        assert (command.v, command.omega) == (0.0, 0.0) and "no track" in command.status
    with pytest.raises(ValueError, match="vertical"):
        PersonTrackerConfig(camera_pitch_deg=85.0)
    with pytest.raises(ValueError, match="256x212"):
        tracker.update(np.zeros((10, 10)), 0.3)


def test_track_person_cli_prints_a_line_per_frame(sequence, tmp_path):
    import cv2

    import diffprocam
    from diffprocam.io import Calibration

    camera, frames = sequence
    folder = tmp_path / "rec" / "depth"
    folder.mkdir(parents=True)
    picked = frames[:12]
    for k, f in enumerate(picked):
        cv2.imwrite(str(folder / f"{k:06d}.png"), np.round(f[2] * 1000).astype(np.uint16))
    cv2.imwrite(str(folder / f"{len(picked):06d}.png"), np.zeros((camera.height, camera.width), np.uint16))
    diffprocam.save(Calibration(camera=camera), tmp_path / "camera.json")
    run = subprocess.run(
        [sys.executable, "-m", "diffprocam", "track", "person", "--source", f"dir:{tmp_path / 'rec'}",
         "--camera", str(tmp_path / "camera.json"), "--fps", "10", "--json"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    lines = [json.loads(line) for line in run.stdout.splitlines()]
    assert [line["frame"] for line in lines] == list(range(len(picked) + 1))
    assert lines[-1] == {"frame": len(picked), "person": None, "status": "no_depth"}
    reported = [(line, f[5]) for line, f in zip(lines, picked, strict=False) if line["person"] is not None]
    assert len(reported) >= 10
    for line, truth in reported:
        assert set(line["person"]) == {"x", "y", "z"}
        p = np.array([line["person"][k] for k in "xyz"])
        assert math.hypot(*(p - truth.person_camera)[[0, 2]]) < 0.2
    # a camera of another size than the recording: one line, exit 2
    small = scale_camera(camera, 0.5)
    diffprocam.save(Calibration(camera=small), tmp_path / "small.json")
    bad = subprocess.run(
        [sys.executable, "-m", "diffprocam", "track", "person", "--source", f"dir:{tmp_path / 'rec'}",
         "--camera", str(tmp_path / "small.json"), "--json"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2 and bad.stdout == "" and "depth is 256x212" in bad.stderr
    # a mounting that would make the floor vertical: refused before any frame, one line, exit 2
    steep = subprocess.run(
        [sys.executable, "-m", "diffprocam", "track", "person", "--source", "sim", "--pitch", "80", "--json"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert steep.returncode == 2 and steep.stdout == "" and len(steep.stderr.strip().splitlines()) == 1
    assert "--height/--pitch" in steep.stderr and "vertical" in steep.stderr


def test_person_json_format():
    from diffprocam.perceive import PersonTrack

    line = person_json(3, PersonTrack("tracking", camera=np.array([0.1, 0.9, 2.0])))
    assert line == {"frame": 3, "person": {"x": 0.1, "y": 0.9, "z": 2.0}, "status": "tracking"}
    assert person_json(4, PersonTrack("coasting", camera=np.zeros(3)))["person"] is None
