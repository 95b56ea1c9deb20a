"""A projected checkerboard: the calibration pattern of a stereo pair + projector (Shen et al. 2013, §III).

The projector shows a checkerboard whose inner corners it knows exactly; cameras that see the
pattern on a surface find the corners, and each corner becomes a correspondence between every camera
and the projector (a triplet for a stereo pair). Squares are whole pixels and start on a pixel
boundary, so with the pixel-centre convention (DESIGN §1: the top-left pixel covers ``[-0.5, 0.5]²``)
every inner corner sits exactly on a pixel corner, at half-integer coordinates
``(u0 + (i + 1)·s − ½, v0 + (j + 1)·s − ½)``; no anti-aliasing blurs the position.

The board is ``(nx + 1) × (ny + 1)`` squares centred in the image on white (a quiet zone the detector
needs). The square on the outer diagonal of the first corner is black, which with an odd × even corner
count is the orientation the board frame of :class:`~diffprocam.sim.Chessboard` assumes, and
corners are numbered in OpenCV's order: ``k = j · nx + i``, rows top to bottom.
"""

import numpy as np
from jaxtyping import Float, UInt8

from ._manifest import PatternImage, PatternManifest


def checker_pattern(
    width: int, height: int, inner_corners: tuple[int, int] = (9, 6), square_px: int | None = None
) -> tuple[UInt8[np.ndarray, "H W"], Float[np.ndarray, "N 2"], PatternManifest]:
    """A ``width × height`` projector image of a checkerboard and its inner corners.

    **Arguments:**

    - ``inner_corners``: ``(nx, ny)`` inner corners per row and per column.
    - ``square_px``: side of a square in projector pixels; default: the largest whole number that keeps
      the board and a one-square white border within 90 % of the image in each direction.

    **Returns:** ``(image, corners, manifest)``: the uint8 image ``(H, W)`` (255 white, 0 black); the inner
    corners' projector pixels ``(nx · ny, 2)`` in OpenCV order; a ``diffprocam.patterns/1`` manifest
    (kind ``checker``) with one image ``checker.png`` whose ``extra`` holds ``inner_corners``,
    ``square_px``, ``origin_px`` (the board's top-left pixel) and ``corners``.

    **Raises:** ``ValueError`` when the board does not fit the image or has fewer than 2 × 2 corners.
    """
    nx, ny = (int(n) for n in inner_corners)
    if nx < 2 or ny < 2:
        raise ValueError(f"inner_corners: expected at least 2x2, got {nx}x{ny}")
    if square_px is None:
        square_px = int(0.9 * min(width / (nx + 3), height / (ny + 3)))
    s = int(square_px)
    board_w, board_h = (nx + 1) * s, (ny + 1) * s
    if s < 2 or board_w + 2 * s > width or board_h + 2 * s > height:
        raise ValueError(
            f"a {nx}x{ny} checkerboard of {s} px squares with a one-square white border does not fit a "
            f"{width}x{height} projector; use fewer corners or smaller squares"
        )
    u0, v0 = (width - board_w) // 2, (height - board_h) // 2
    v, u = np.mgrid[0:board_h, 0:board_w]
    black = ((u // s + v // s) % 2) == 0
    image = np.full((height, width), 255, np.uint8)
    image[v0 : v0 + board_h, u0 : u0 + board_w] = np.where(black, 0, 255).astype(np.uint8)
    k = np.arange(nx * ny)
    corners = np.stack([u0 + (k % nx + 1) * s - 0.5, v0 + (k // nx + 1) * s - 0.5], axis=1).astype(np.float64)
    extra = {
        "inner_corners": [nx, ny],
        "square_px": s,
        "origin_px": [int(u0), int(v0)],
        "corners": corners.tolist(),
    }
    manifest = PatternManifest(
        "checker", width, height, [PatternImage("checker.png", "checker", extra=extra)]
    )
    return image, corners, manifest
