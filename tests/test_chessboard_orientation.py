"""The chessboard detector's orientation: the black square sits at the first corner's outer diagonal."""

import cv2
import numpy as np
import pytest

from diffprocam.boards import detect_chessboard, orient_chessboard

INNER = (9, 6)  # 10 × 7 squares: an odd total, so the two ends of the board differ in colour


def _board_image(square: int = 30, margin: int = 40) -> np.ndarray:
    """A 10 × 7 chessboard, square (0, 0) black, as a uint8 image with a white margin, slightly blurred."""
    nx, ny = INNER[0] + 1, INNER[1] + 1
    image = np.full((ny * square + 2 * margin, nx * square + 2 * margin), 255, np.uint8)
    for j in range(ny):
        for i in range(nx):
            if (i + j) % 2 == 0:
                y, x = margin + j * square, margin + i * square
                image[y : y + square, x : x + square] = 0
    return cv2.GaussianBlur(image, (5, 5), 1.0)


def _outer_diagonal_grey(image: np.ndarray, corners: np.ndarray) -> float:
    nx = INNER[0]
    centre = corners[0] - 0.5 * (corners[1] - corners[0]) - 0.5 * (corners[nx] - corners[0])
    return float(image[int(round(centre[1])), int(round(centre[0]))])


@pytest.mark.parametrize("turns", [0, 1, 2, 3])
def test_first_corner_has_the_black_square_outside_whatever_the_rotation(turns):
    image = np.ascontiguousarray(np.rot90(_board_image(), turns))
    corners = detect_chessboard(image, INNER)
    assert corners is not None and corners.shape == (INNER[0] * INNER[1], 2)
    assert _outer_diagonal_grey(image, corners) < 64  # black


def test_a_detection_that_starts_at_the_white_end_is_turned_round():
    """OpenCV may report the corners from either end; reversed corners must come back in board order."""
    image = _board_image()
    corners = detect_chessboard(image, INNER)
    assert np.array_equal(orient_chessboard(image, corners[::-1].copy(), INNER), corners)
    assert np.array_equal(orient_chessboard(image, corners, INNER), corners)
