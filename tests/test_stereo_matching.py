"""Matching candidates between the two cameras: Hu moments (against OpenCV), the epipolar distance (closed
form) and the pre-filter that keeps a one-camera object unmatched."""

import cv2
import numpy as np
import pytest

from diffprocam.perceive import Candidate, epipolar_distance, hu_similarity, match_candidates


def _mask(shape, draw):
    image = np.zeros(shape, np.uint8)
    draw(image)
    return image


@pytest.mark.parametrize(
    "draw_b",
    [
        lambda im: cv2.ellipse(im, (60, 50), (30, 14), 20, 0, 360, 255, -1),
        lambda im: cv2.rectangle(im, (30, 30), (80, 60), 255, -1),
        lambda im: cv2.fillPoly(im, [np.array([[20, 80], [60, 10], [100, 85]], np.int32)], 255),
    ],
)
def test_hu_similarity_is_opencv_match_shapes_i1(draw_b):
    a = _mask((120, 140), lambda im: cv2.ellipse(im, (70, 60), (35, 18), 0, 0, 360, 255, -1))
    b = _mask((120, 140), draw_b)
    ca, cb = (cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)[0][0] for m in (a, b))
    ha, hb = (cv2.HuMoments(cv2.moments(c)).ravel() for c in (ca, cb))
    assert hu_similarity(ha, hb) == pytest.approx(cv2.matchShapes(ca, cb, cv2.CONTOURS_MATCH_I1, 0), rel=1e-9)


def test_epipolar_distance_rectified():
    """For rectified cameras F = [e']× with e' = (1, 0, 0): the epipolar line of (u, v) is the row v."""
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    assert epipolar_distance(F, np.array([10.0, 40.0]), np.array([3.0, 47.5])) == pytest.approx(7.5)
    assert epipolar_distance(F, np.array([10.0, 40.0]), np.array([300.0, 40.0])) == pytest.approx(0.0)


def _candidate(centre, axes, angle=0.0, saliency=1.0):
    mask = _mask((200, 300), lambda im: cv2.ellipse(im, centre, axes, angle, 0, 360, 255, -1)) > 0
    return Candidate.from_mask(mask, saliency)


def test_candidate_moments():
    c = _candidate((100, 80), (30, 12))
    assert c.centroid == pytest.approx([100.0, 80.0], abs=0.05)
    assert c.area == pytest.approx(np.pi * 30 * 12, rel=0.08)  # cv2.ellipse fills its outline too
    # Second moments of a filled ellipse: a²/4 and b²/4.
    assert np.diag(c.covariance) == pytest.approx([30**2 / 4, 12**2 / 4], rel=0.1)


def test_match_candidates_prefilter_and_epipolar():
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # rectified: same row
    left = [_candidate((100, 60), (30, 12)), _candidate((200, 150), (14, 14)), _candidate((60, 150), (40, 7))]
    right = [
        _candidate((70, 61), (29, 12)),  # the first object, shifted by its disparity
        _candidate((170, 151), (14, 14)),  # the second
        _candidate((150, 40), (40, 7)),  # an object only the right camera sees, on another row
    ]
    options = match_candidates(left, right, F)
    assert options[0][0] == 0
    assert options[1] == [1]  # a disc does not pass as an elongated ellipse, nor off its row
    assert options[2] == []  # the third left object has no partner on its row
    assert all(2 not in o for o in options)
