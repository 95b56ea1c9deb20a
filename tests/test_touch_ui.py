"""UI sections and their events, finger drawing, and the paper's MOG2 + colour route."""

import cv2
import numpy as np
import pytest

from diffprocam.perceive import ColourTouchDetector, FingerDrawing, SectionEvents, UiLayout
from diffprocam.pipelines import simulate_touch

CORNERS = np.array([[-0.15, -0.1, 1.0], [0.15, -0.1, 1.0], [0.15, 0.1, 1.0], [-0.15, 0.1, 1.0]])


def test_layout_coordinates_and_the_six_sections():
    layout = UiLayout.from_corners(CORNERS).with_grid(3, 2)
    assert layout.size == pytest.approx((0.3, 0.2))
    assert [s.name for s in layout.sections] == ["1", "2", "3", "4", "5", "6"]
    assert np.allclose(layout.to_camera([0.3, 0.2]), CORNERS[2])
    assert np.allclose(layout.to_ui(CORNERS[1] + [0, 0, -0.02]), [0.3, 0.0])  # a point above: onto the plane
    assert layout.section_at([0.05, 0.05]) == "1" and layout.section_at([0.25, 0.15]) == "6"
    assert layout.section_at([0.1, 0.1]) is None  # on the margin between sections
    assert np.allclose(layout.to_content([[0, 0], [0.3, 0.2]], (600, 400)), [[-0.5, -0.5], [599.5, 399.5]])
    with pytest.raises(ValueError, match="section names"):
        layout.with_grid(3, 2, names=["a"])


def test_press_hold_release():
    events = SectionEvents(UiLayout.from_corners(CORNERS).with_grid(3, 2))
    assert events.update({0: [0.05, 0.05]}) == [{"event": "press", "section": "1", "touch": 0}]
    assert events.update({0: [0.06, 0.05], 1: [0.25, 0.15]}) == [
        {"event": "hold", "section": "1", "touch": 0},
        {"event": "press", "section": "6", "touch": 1},
    ]
    assert events.update({0: [0.15, 0.05], 1: [0.25, 0.15]}) == [  # touch 0 slides into section 2
        {"event": "release", "section": "1", "touch": 0},
        {"event": "press", "section": "2", "touch": 0},
        {"event": "hold", "section": "6", "touch": 1},
    ]
    assert events.update({}) == [
        {"event": "release", "section": "2", "touch": 0},
        {"event": "release", "section": "6", "touch": 1},
    ]
    assert events.active == {}


def test_finger_drawing_draws_where_the_finger_moves_and_clears():
    layout = UiLayout.from_corners(CORNERS)
    drawing = FingerDrawing(layout, (300, 200), thickness=3)
    for x in np.linspace(0.05, 0.25, 20):
        drawing.update({0: [x, 0.1]})
    assert len(drawing.strokes) == 1 and len(drawing.strokes[0][1]) == 20
    image = drawing.render()
    row = image[:, :, 0].max(axis=1)
    assert row[99:101].min() == 255 and row[:90].max() == 0 and row[110:].max() == 0  # y = 0.1 m → v = 99.5
    cols = np.nonzero(image[100, :, 0])[0]
    # x 0.05 … 0.25 m → u 49.5 … 249.5, give or take the round caps of a 3-pixel anti-aliased line
    assert abs(cols.min() - 49.5) <= 4 and abs(cols.max() - 249.5) <= 4
    drawing.update({})
    drawing.update({3: [0.1, 0.05]})
    assert len(drawing.strokes) == 2  # a new touch starts a new stroke
    from diffprocam.perceive import UiSection

    clearing = FingerDrawing(UiLayout(layout.origin, layout.x_axis, layout.y_axis, layout.size,
                                      (UiSection("clear", (0.25, 0.0, 0.3, 0.05)),)))  # fmt: skip
    clearing.update({0: [0.1, 0.1]})
    clearing.update({1: [0.28, 0.02]})
    assert clearing.strokes == []


def test_colour_route_presses_the_section_under_the_hand():
    session = simulate_touch(seed=4, hands=1, n_points=1, empty_frames=12)
    renderer, camera = session.renderer, session.camera
    point = session.sequence.truth[-8][0].contact  # the tap's point, camera frame
    uv = np.asarray(camera.project(point))
    outlines = {"tap": np.array([uv + d for d in ([-15, -15], [15, -15], [15, 15], [-15, 15])]),
                "far": np.array([uv + d for d in ([150, -15], [180, -15], [180, 15], [150, 15])])}  # fmt: skip
    detector = ColourTouchDetector(outlines, camera.size[::-1], learn_frames=12)
    rng = np.random.default_rng(0)
    pressed = []
    for hands, truth in zip(session.sequence.poses, session.sequence.truth, strict=True):
        _, colour = renderer.render(hands, rng, colour=True)
        pressed.append((detector.update(colour), truth[0].state if truth else None))
    assert all(p == set() for p, _ in pressed[:12])
    touching = [p for p, state in pressed if state == "touch"]
    assert sum("tap" in p for p in touching) >= len(touching) - 2
    assert not any("far" in p for p, _ in pressed)
    hovering = [p for p, state in pressed if state == "hover"]
    assert any("tap" in p for p in hovering)  # colour cannot tell a hover from a touch: the depth route can
    assert cv2.countNonZero(detector.masks["tap"].astype(np.uint8)) > 700
