"""The depth touch detector on simulated sequences, scored against the hand simulator's ground truth.

A 512×424 Kinect-v2-like depth camera about 1 m above a tilted table (noise σ(z), missing pixels at
edges, grazing incidence and 1 % at random); one hand tapping 15 points, and two hands tapping 8 points
each at the same time; every touch preceded by a hover 15–40 mm above the point; approach angles
20–70°. The targets: recall ≥ 95 % (2 frames of onset latency, 1 of release), mean 3-D contact error
≤ 5 mm, false touches in ≤ 2 % of frames.
"""

import numpy as np
import pytest

from diffprocam.perceive import Surface, TouchDetector, TouchSettings
from diffprocam.pipelines import detect_touches, evaluate_touches, simulate_touch


@pytest.fixture(scope="module")
def one_hand():
    session = simulate_touch(seed=1, hands=1, n_points=15, distance_m=1.0, tilt_deg=25.0)
    depth = list(session.frames())
    return session, list(detect_touches(depth, session.camera)), depth


@pytest.fixture(scope="module")
def two_hands(one_hand):
    session = simulate_touch(seed=2, hands=2, n_points=8, distance_m=0.95, tilt_deg=35.0, azimuth_deg=30.0,
                             renderer=one_hand[0].renderer)  # fmt: skip
    depth = list(session.frames())
    return session, list(detect_touches(depth, session.camera)), depth


@pytest.mark.parametrize("name", ["one_hand", "two_hands"])
def test_touch_accuracy_targets(name, request):
    session, frames, _ = request.getfixturevalue(name)
    score = evaluate_touches(session.sequence, frames)
    print(f"{name}: {score}")
    assert score.touches >= 15
    assert score.recall >= 0.95, score
    assert score.mean_error_m <= 0.005, score
    assert score.false_touch_rate <= 0.02, score


def test_the_sequences_cover_the_required_conditions(one_hand, two_hands):
    for session, _, depth in (one_hand, two_hands):
        truth = [h for frame in session.sequence.truth for h in frame]
        hovers = [h.gap for h in truth if h.state == "hover"]
        approach = np.rad2deg([h.approach for h in truth if h.state == "touch"])
        assert 0.015 <= min(hovers) and max(hovers) <= 0.040
        assert approach.min() < 30 and approach.max() > 60
        assert depth[0].shape == (424, 512) and 0.005 < np.mean(depth[0] == 0) < 0.2
    simultaneous = sum(sum(h.state == "touch" for h in f) == 2 for f in two_hands[0].sequence.truth)
    assert simultaneous >= 10  # two touches at once: multi-touch
    assert max(len(f.touches) for f in two_hands[1]) == 2


def test_hovering_is_never_a_touch(one_hand):
    session, frames, _ = one_hand
    for truth, frame in zip(session.sequence.truth, frames, strict=True):
        for hand in truth:
            if hand.state == "hover":
                assert all(np.linalg.norm(t.point - hand.contact) > 0.02 for t in frame.touches)
                assert any(np.linalg.norm(t.point - hand.contact) < 0.02 for t in frame.hovering)


def test_touch_ids_last_while_the_touch_lasts(one_hand):
    _, frames, _ = one_hand
    ids = [t.id for f in frames for t in f.touches]
    assert min(ids) >= 0
    runs = 0
    previous = None
    for f in frames:
        current = f.touches[0].id if f.touches else None
        runs += current is not None and current != previous
        previous = current
    assert runs == len(set(ids))  # one id per touch, never reused


def test_learning_then_tracking_status(one_hand):
    session, frames, depth = one_hand
    learn = TouchSettings().learn_frames
    assert [f.status for f in frames[: learn - 1]] == ["learning"] * (learn - 1)
    assert all(f.status == "tracking" for f in frames[learn - 1 :])
    detector = TouchDetector(session.camera)
    for d in depth[:learn]:
        detector.update(d)
    fitted, truth = detector.surface, session.surface
    assert np.degrees(np.arccos(fitted.normal @ truth.normal)) < 0.3
    assert abs(fitted.height(truth.origin)) < 0.002


def test_bad_input_gives_a_status_and_never_a_touch(one_hand):
    session, _, depth = one_hand
    camera = session.camera
    h, w = camera.height, camera.width
    detector = TouchDetector(camera)
    frames = [detector.update(np.zeros((h, w), np.float32)) for _ in range(40)]
    assert {f.status for f in frames} == {"no depth"} and not any(f.touches for f in frames)

    rng = np.random.default_rng(0)  # a still, cluttered view with no flat part: depth over 0.6-3 m
    clutter = rng.uniform(0.6, 3.0, (h, w)).astype(np.float32)
    detector = TouchDetector(camera)
    frames = [detector.update(clutter + rng.normal(0, 0.002, (h, w)).astype(np.float32)) for _ in range(35)]
    assert any(f.status == "no surface" for f in frames)
    assert "no surface" in next(f.message for f in frames if f.status == "no surface")
    assert not any(f.touches for f in frames)

    # the surface moves 4 cm towards the camera after it was learnt, with a hand touching it
    detector = TouchDetector(camera)
    touching = next(k for k, t in enumerate(session.sequence.truth) if t and t[0].state == "touch") + 3
    frames = [detector.update(d) for d in depth[:30]]
    frames += [detector.update(np.where(depth[touching] > 0, depth[touching] - 0.04, 0)) for _ in range(5)]
    assert [f.status for f in frames[30:33]] == ["surface moved"] * 3
    assert not any(f.touches for f in frames[30:])
    assert frames[-1].status in ("learning", "surface moved")
    with pytest.raises(ValueError, match="camera's size"):
        detector.update(np.zeros((10, 10), np.float32))


def test_a_surface_from_the_arm_kinematics_replaces_the_fit(one_hand):
    session, _, depth = one_hand
    truth = session.surface
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = truth.R_camera_surface, truth.origin
    detector = TouchDetector(session.camera, surface=Surface.from_pose(T))
    frames = [detector.update(d) for d in depth[:130]]
    assert detector.surface.normal @ truth.normal == pytest.approx(1.0)
    errors = [
        min(np.linalg.norm(t.point - hand.contact) for t in frame.touches)
        for frame, hands in zip(frames, session.sequence.truth[:130], strict=True)
        for hand in hands
        if hand.state == "touch" and frame.touches
    ]
    assert len(errors) >= 15 and np.mean(errors) < 0.005
