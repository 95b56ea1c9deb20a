"""Dense board points: every decoded camera pixel on the board as a projector observation.

The chessboard corners give each view 63-odd projector "detections", each inferred from a local fit
(:mod:`diffprocam.fit._procam_corners`). But every decoded camera pixel inside the board is itself a
correspondence camera pixel ``u`` ↔ projector pixel ``p`` of a point on a *known plane* (the board, whose
pose the camera corners fix): the point is where ``u``'s ray meets the board, and the projector must
see it at ``p``. The camera pixel is a pixel centre, exact; only ``p`` is noisy (Gray codes: the
quantisation's 1/√12 ≈ 0.29 px per axis, unbiased). A few thousand such points per view constrain the
projector's intrinsics, distortion and pose far better than the corners do, and they bypass the
corner detector's error altogether (the corners' projector coordinates inherit the camera corner's
error through the local homography). :func:`diffprocam.fit.calibrate_procam` takes them as
``dense=``.

Decoded pixels are taken inside the convex hull of the inner corners (shrunk by ``margin_px``): there
the surface is surely the board, not a wall behind it or the board's white margin where a shadow edge
may cut in. They are subsampled on a regular grid of camera pixels (neighbouring pixels that share one
projector pixel carry one quantisation error, so taking all of them adds little); gross decoding errors
are rejected inside the bundle adjustment against the corners-only fit (a robust gate, then a Huber
loss), where the model to compare with is known.
"""

from typing import NamedTuple

import cv2
import numpy as np
from jaxtyping import ArrayLike, Bool, Float


class DensePoints(NamedTuple):
    """**Fields:** ``camera_uv`` ``(k, 2)``: camera pixel centres on the board; ``projector_uv``
    ``(k, 2)``: their decoded projector pixels."""

    camera_uv: np.ndarray
    projector_uv: np.ndarray


def dense_board_points(
    corners: Float[ArrayLike, "n 2"],
    projector_map: Float[ArrayLike, "H W 2"],
    valid: Bool[ArrayLike, "H W"],
    brightness: Float[ArrayLike, "H W"] | None = None,
    *,
    min_brightness: float = 0.4,
    max_points: int = 2000,
    margin_px: float = 2.0,
) -> DensePoints:
    """Decoded camera pixels inside the board (the hull of its inner corners), subsampled.

    **Arguments:**
    - ``corners``: ``(n, 2)`` or ``(n, 1, 2)`` camera corners of the board in this view.
    - ``projector_map``: ``(H, W, 2)`` decoded projector ``(u, v)`` per camera pixel (``img[v, u]``).
    - ``valid``: ``(H, W)`` where the map holds a decoded value.
    - ``brightness``: ``(H, W)`` the board lit by full white (the white image, less the black one
      where there is one), or ``None`` to keep every decoded pixel; ``min_brightness``: pixels darker
      than this fraction of the board's bright level (95th percentile inside the hull) are dropped.
      The finest Gray bits reach the camera with the least contrast, and on the black squares it is
      small against the sensor noise: there a bit flips often, and such pixels, off by a projector
      pixel or more, would double the points' error over the quantisation's own (1/√12 px).
    - ``max_points``: at most this many points: the pixels are taken on a regular grid whose stride
      (the same in ``u`` and ``v``) is the smallest that keeps the count under it.
    - ``margin_px``: distance kept from the hull's edge, camera pixels.

    **Returns:** a :class:`DensePoints` (possibly empty), ordered by row then column.
    """
    corners = np.asarray(corners, np.float64).reshape(-1, 2)
    projector_map = np.asarray(projector_map, np.float64)
    valid = np.asarray(valid, bool)
    if projector_map.shape[:2] != valid.shape or projector_map.shape[-1] != 2:
        raise ValueError(
            f"projector_map {projector_map.shape} and valid {valid.shape}: expected (H, W, 2) and (H, W)"
        )
    hull = cv2.convexHull(corners.astype(np.float32)).reshape(-1, 2)
    inside = np.zeros(valid.shape, np.uint8)
    cv2.fillConvexPoly(inside, np.round(hull).astype(np.int32), 1)
    if margin_px > 0:
        size = 2 * int(np.ceil(margin_px)) + 1
        inside = cv2.erode(inside, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
    keep = (inside > 0) & valid & np.all(np.isfinite(projector_map), axis=-1)
    if brightness is not None and keep.any():
        brightness = np.asarray(brightness, np.float64)
        if brightness.shape != valid.shape:
            raise ValueError(f"brightness {brightness.shape}: expected the map's {valid.shape}")
        keep &= brightness >= min_brightness * np.percentile(brightness[keep], 95)
    count = int(keep.sum())
    stride = max(1, int(np.ceil(np.sqrt(count / max(max_points, 1)))))
    while keep[::stride, ::stride].sum() > max_points:
        stride += 1
    grid = np.zeros_like(keep)
    grid[::stride, ::stride] = True
    v, u = np.nonzero(keep & grid)
    uv = np.stack([u, v], axis=-1).astype(np.float64)
    return DensePoints(uv, projector_map[v, u])
