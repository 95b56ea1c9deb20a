"""Chessboards: object points, corner detection with OpenCV, and orientation.

A chessboard of ``nx × ny`` inner corners has its board frame at the first corner OpenCV reports, x along
its row and y down its columns, z into the board; corner ``k`` lies at ``((k % nx)·s, (k // nx)·s, 0)``
for square side ``s`` (metres). OpenCV may report the corners starting from either end of the board (a
180° turn of the same pattern); :func:`orient_chessboard` picks the end whose outer diagonal square is
black, so that every view of the board agrees on one frame.
"""

import cv2
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


def chessboard_object_points(inner_corners: tuple[int, int], square) -> Float[Array, "N 3"]:
    """OpenCV's chessboard object points ``(k % nx, k // nx, 0) · square`` for ``k < nx · ny``.

    ``square`` may be a traced value (the simulator differentiates through the board's size).
    """
    nx, ny = inner_corners
    k = jnp.arange(nx * ny)
    square = jnp.asarray(square, dtype=float)
    return jnp.stack([(k % nx) * square, (k // nx) * square, jnp.zeros_like(square) * k], axis=-1)


def detect_chessboard(
    image: np.ndarray, inner_corners: tuple[int, int], *, window: int | None = None
) -> np.ndarray | None:
    """Sub-pixel inner corners ``(n, 2)`` in OpenCV order with the black square at the first corner's
    outer diagonal (:func:`orient_chessboard`), or ``None`` when the board is not found.

    ``image``: a grey image, 8 or 16 bits. The classic detector first, the sector-based one
    (``findChessboardCornersSB``, better on small or blurred boards) as fallback; both refined by
    ``cornerSubPix``, run to convergence, over a search window of ``±window`` px (default: 40 % of the
    corner spacing, 2–11 px: larger windows average more noise, but must not reach the next corner; 11 is
    OpenCV's tutorial setting, which camera calibration keeps so that its results match a cv2 script's).
    """
    grey8 = image if image.dtype == np.uint8 else (image / 257).astype(np.uint8)
    found, corners = cv2.findChessboardCorners(grey8, inner_corners, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
    if not found:
        found, corners = cv2.findChessboardCornersSB(grey8, inner_corners)
    if not found:
        return None
    corners = np.asarray(corners, np.float32).reshape(-1, 1, 2)
    nx = inner_corners[0]
    flat = corners.reshape(-1, 2)
    spacing = min(np.linalg.norm(flat[1] - flat[0]), np.linalg.norm(flat[nx] - flat[0]))
    win = int(np.clip(0.4 * spacing, 2, 11)) if window is None else int(window)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)
    corners = (
        cv2.cornerSubPix(grey8, corners, (win, win), (-1, -1), criteria).reshape(-1, 2).astype(np.float64)
    )
    return orient_chessboard(grey8, corners, inner_corners)


def orient_chessboard(grey: np.ndarray, corners: np.ndarray, inner_corners: tuple[int, int]) -> np.ndarray:
    """``corners (n, 2)`` in OpenCV order, reversed if the square at the first corner's outer diagonal is
    white (the detector started at the other end: a 180° turn).

    It compares that square with its neighbour along the first row — the two squares at a corner that
    differ in colour (diagonal ones never do). On a board with an odd number of squares the two ends
    differ in colour, so this fixes the orientation; near the image border it leaves the order alone.
    """
    nx = inner_corners[0]
    along, across = corners[1] - corners[0], corners[nx] - corners[0]
    diagonal = _square_brightness(grey, corners[0] - 0.5 * along - 0.5 * across)
    beside = _square_brightness(grey, corners[0] + 0.5 * along - 0.5 * across)
    if diagonal is not None and beside is not None and diagonal > beside:
        return corners[::-1].copy()
    return corners


def _square_brightness(grey: np.ndarray, centre: np.ndarray) -> float | None:
    """Mean grey of the 3×3 pixels around a square's centre, ``None`` outside the image."""
    u, v = int(round(centre[0])), int(round(centre[1]))
    if not (1 <= v < grey.shape[0] - 1 and 1 <= u < grey.shape[1] - 1):
        return None
    return float(grey[v - 1 : v + 2, u - 1 : u + 2].mean())
