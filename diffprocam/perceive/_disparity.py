"""Stereo disparity from the projector's Gray stripes, and its background removed (Shen et al. 2013, §IV-A).

The paper builds its disparity map with temporally coded binary stripes from the projector: both cameras
watch the same stripe sequence, so each camera pixel decodes the code of the projector column (and row)
that lights it, and a left pixel and a right pixel that decoded the same code see the same surface
point. Their horizontal offset ``d = u_left − u_right`` is the disparity (larger for nearer points with
the right camera to the right of the left one). The decoding is :func:`diffprocam.structured_light.decode_gray`;
codes are compared on a grid of ``code_step`` projector pixels, so a pixel matches the right camera's
pixels of its projector cell (their mean position).

**Background removal.** A background wall fills most of the image at one disparity, so the mode of the
disparity histogram is the background, and pixels near it are suppressed (§IV-A). A table top seen
from above is a plane, whose disparity in (near-)parallel cameras is an affine function of the pixel,
``d ≈ a u + b v + c``: :func:`remove_background` fits that plane robustly (iteratively trimmed least
squares) and takes the histogram of the residuals, whose mode is the background — for a wall, ``a = b = 0``
and this is the paper's rule. What stands out towards the cameras (objects on the table) is kept.
"""

import dataclasses

import numpy as np

from ..structured_light import decode_gray


@dataclasses.dataclass(frozen=True, eq=False)
class StripeDisparity:
    """One camera's map. **Fields:** ``disparity`` ``(H, W)`` float (``u_left − u_right`` of the pixel and
    its match, NaN where no match); ``valid`` ``(H, W)`` bool; ``projector_uv`` ``(H, W, 2)``: the
    camera's decoded projector pixel (NaN where undecoded), a camera → projector map for overlays."""

    disparity: np.ndarray
    valid: np.ndarray
    projector_uv: np.ndarray


def stripe_disparity(
    left_images, right_images, manifest, code_step: int = 2, **decode_options
) -> tuple[StripeDisparity, StripeDisparity]:
    """Disparity maps of both cameras from Gray-stripe images of both cameras.

    **Arguments:** ``left_images``, ``right_images``: ``(N, H, W)`` camera images of the manifest's
    patterns (both cameras the same size); ``manifest``: the :class:`~diffprocam.structured_light.PatternManifest`
    (column and row stripes); ``code_step``: projector cell size in pixels over which codes are taken to
    be equal (decoding is exact to a projector pixel only where the camera resolves it);
    ``decode_options``: :func:`~diffprocam.structured_light.decode_gray`'s thresholds.

    **Returns:** ``(left, right)`` :class:`StripeDisparity` s; both hold ``u_left − u_right`` of the
    matched pixels (the right map at the right camera's pixels). **Raises:** ``ValueError`` for images of different shapes.
    """
    left_images, right_images = np.asarray(left_images), np.asarray(right_images)
    if left_images.shape != right_images.shape:
        raise ValueError(
            f"stripe images: the left and right cameras must have the same shape, got "
            f"{left_images.shape} and {right_images.shape}"
        )
    if code_step < 1:
        raise ValueError(f"code_step: expected a positive number of projector pixels, got {code_step}")
    decoded = [decode_gray(images, manifest, **decode_options) for images in (left_images, right_images)]
    cells_w = -(-manifest.projector_width // code_step)
    cells_h = -(-manifest.projector_height // code_step)

    def cells(decoding):
        u, v = np.asarray(decoding.u), np.asarray(decoding.v)
        valid = np.asarray(decoding.valid)
        cell = np.where(
            valid,
            (np.nan_to_num(v) // code_step).astype(int) * cells_w
            + (np.nan_to_num(u) // code_step).astype(int),
            -1,
        )
        return cell, valid

    (cell_l, valid_l), (cell_r, valid_r) = cells(decoded[0]), cells(decoded[1])
    h, w = cell_r.shape
    columns = np.broadcast_to(np.arange(w, dtype=float), (h, w))
    n_cells = cells_w * cells_h

    def matched_columns(cell_a, valid_a, cell_b, valid_b):
        """For each pixel of camera a, the mean column of camera b's pixels with its code (NaN: none)."""
        counts = np.bincount(cell_b[valid_b], minlength=n_cells)
        sums = np.bincount(cell_b[valid_b], weights=columns[valid_b], minlength=n_cells)
        index = np.maximum(cell_a, 0)
        matched = valid_a & (counts[index] > 0)
        return np.where(matched, sums[index] / np.maximum(counts[index], 1), np.nan), matched

    u_right, matched_l = matched_columns(cell_l, valid_l, cell_r, valid_r)
    u_left, matched_r = matched_columns(cell_r, valid_r, cell_l, valid_l)
    out = []
    for decoding, disparity, matched in (
        (decoded[0], columns - u_right, matched_l),
        (decoded[1], u_left - columns, matched_r),
    ):
        uv = np.stack([np.asarray(decoding.u), np.asarray(decoding.v)], axis=-1)
        valid = np.asarray(decoding.valid)
        out.append(
            StripeDisparity(
                np.where(matched, disparity, np.nan), matched, np.where(valid[..., None], uv, np.nan)
            )
        )
    return out[0], out[1]


def remove_background(
    disparity: np.ndarray, tolerance_px: float | None = None, bins: int = 128, iterations: int = 5
) -> np.ndarray:
    """The foreground disparity ``(H, W)``: the residual above the background plane where it stands out of
    the background's histogram peak, 0 elsewhere (module docstring).

    **Arguments:** ``disparity``: ``(H, W)``, NaN where unknown; ``tolerance_px``: how far above the
    background a pixel must stand (default: three robust standard deviations of the residual around the
    histogram peak, at least 1 px); ``bins``: histogram bins; ``iterations``: trimmed refits of the plane.

    **Returns:** ``(H, W)`` float, ≥ 0 (unknown pixels are 0).
    """
    disparity = np.asarray(disparity, dtype=np.float64)
    known = np.isfinite(disparity)
    out = np.zeros_like(disparity)
    if known.sum() < 10:
        return out
    v, u = np.nonzero(known)
    d = disparity[known]
    A = np.stack([u, v, np.ones_like(u)], axis=1).astype(np.float64)
    keep = np.ones(len(d), bool)
    for _ in range(iterations):
        coef, *_ = np.linalg.lstsq(A[keep], d[keep], rcond=None)
        residual = d - A @ coef
        spread = 1.4826 * np.median(np.abs(residual[keep] - np.median(residual[keep]))) + 1e-9
        keep = np.abs(residual) < 2.5 * spread
    counts, edges = np.histogram(residual, bins=bins)
    peak = int(np.argmax(counts))
    mode = 0.5 * (edges[peak] + edges[peak + 1])
    tolerance = max(1.0, 3.0 * spread) if tolerance_px is None else float(tolerance_px)
    above = residual - mode
    out[known] = np.where(above > tolerance, above, 0.0)
    return out
