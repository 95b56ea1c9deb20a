"""Object masks: a depth + colour segmenter (the default) and segmentation models as plug-ins.

**Depth + colour segmenter.** Itti's model finds *where* something is salient, not its outline. The
outline is grown from the saliency peaks (winner-take-all, then inhibition of return: the most salient
pixel not yet explained seeds the next region, Itti et al. 1998): a flood fill over the image's
chromaticity ``(r, g) / (r + g + b)`` that admits the connected pixels whose chromaticity is within a
tolerance of the seed's (shading changes brightness, not chromaticity, so the lit and the shaded faces of
a box join; the table or an object of another colour does not), and never crosses a disparity edge (a jump of more than
``disparity_jump`` pixels between neighbours: two objects at different depths stay apart even when
their colours are alike, the paper's reason for the disparity channel). A region that grows past
``max_area`` has leaked into the background (a seed on the table) and is discarded.

**Segmentation models.** Any callable ``model(rgb) -> masks`` that returns an ``(n, H, W)`` boolean or
probability tensor plugs in through :class:`ModelSegmenter` — for instance torchvision's Mask R-CNN
(``maskrcnn_resnet50_fpn(weights="DEFAULT")``, whose output's ``"masks"`` are ``(n, 1, H, W)``
probabilities) wrapped in a two-line function. Torch tensors are handed over without a copy through
DLPack (:func:`diffprocam.models.as_numpy_array`). torchvision and its weights are not dependencies of
diffprocam; the depth + colour segmenter needs neither.

:func:`masks_to_projector` pushes camera masks into the projector through the camera → projector map
that the stripe decoding gives (:class:`~diffprocam.perceive.StripeDisparity`'s ``projector_uv``): the
segmentation overlay of the projection-mapping report, each object lit with its own mask.
"""

import dataclasses
from collections.abc import Callable

import cv2
import numpy as np

from ..models import as_numpy_array


def chromaticity_image(rgb: np.ndarray) -> np.ndarray:
    """The chromaticity ``(r, g) / (r + g + b)`` of an RGB image (uint8, or floats in [0, 1]) as an 8-bit
    3-channel image ``(H, W, 3)`` (the third channel 0), scaled by 1.5 · 255: the colour of a Lambertian
    surface under white light without its shading, so the lit and the shaded faces of a box agree."""
    rgb = np.asarray(rgb, np.float32) * (1.0 if np.asarray(rgb).dtype == np.uint8 else 255.0)
    rgb = cv2.GaussianBlur(rgb, (3, 3), 0.0)
    chroma = rgb[..., :2] / np.maximum(rgb.sum(axis=-1, keepdims=True), 1.0) * (1.5 * 255.0)
    return np.clip(np.concatenate([chroma, np.zeros_like(chroma[..., :1])], axis=-1), 0, 255).astype(np.uint8)


def disparity_edges(disparity: np.ndarray | None, jump_px: float, shape) -> np.ndarray:
    """Pixels ``(H, W)`` whose disparity differs by more than ``jump_px`` from a neighbour's, among pixels
    with a known disparity (all False without a disparity map)."""
    if disparity is None:
        return np.zeros(shape, bool)
    d = np.asarray(disparity, np.float32)
    known = np.isfinite(d)
    # A 5×5 median of the known values first: decoding noise is isolated pixels, an object's edge is not.
    d = np.where(known, cv2.medianBlur(np.where(known, d, 0.0).astype(np.float32), 5), np.nan)
    known = np.isfinite(d)
    kernel = np.ones((3, 3), np.uint8)
    highest = cv2.dilate(np.where(known, d, -1e9).astype(np.float32), kernel)
    lowest = cv2.erode(np.where(known, d, 1e9).astype(np.float32), kernel)
    return known & (highest - lowest > jump_px) & (highest > -1e8) & (lowest < 1e8)


@dataclasses.dataclass(frozen=True)
class DepthColourSegmenter:
    """Regions grown from saliency peaks by colour and depth (module docstring).

    **Fields:** ``chroma_tolerance``: the flood fill's tolerance around the seed's chromaticity
    (:func:`chromaticity_image` levels); ``disparity_jump``: the disparity edge in pixels; ``min_area``,
    ``max_area_fraction``: region sizes kept (pixels, fraction of the image); ``max_width_fraction``: a
    region wider than this fraction of the image is background (a wall's strip); ``stop_fraction``: seeds
    stop when the most salient unexplained pixel is below this fraction of the maximum;
    ``max_regions``; ``inhibition_radius``: pixels around a rejected seed that no later seed may use.
    """

    chroma_tolerance: float = 16.0
    disparity_jump: float = 4.0
    min_area: int = 40
    max_area_fraction: float = 0.05
    max_width_fraction: float = 0.6
    stop_fraction: float = 0.3
    max_regions: int = 12
    inhibition_radius: int = 6

    def __call__(
        self, rgb: np.ndarray, saliency: np.ndarray, disparity: np.ndarray | None = None
    ) -> list[tuple[np.ndarray, float]]:
        """Regions in saliency order: a list of ``(mask (H, W) bool, peak saliency)``.

        **Arguments:** ``rgb`` ``(H, W, 3)``; ``saliency`` ``(H, W)`` in [0, 1]
        (:func:`~diffprocam.perceive.itti_koch_saliency`); ``disparity``: the raw disparity ``(H, W)``
        (NaN where unknown) for the depth edges, or ``None``.
        """
        chroma = chromaticity_image(rgb)
        h, w = chroma.shape[:2]
        blocked = disparity_edges(disparity, self.disparity_jump, (h, w))
        remaining = np.asarray(saliency, np.float32).copy()
        top = float(remaining.max()) if remaining.size else 0.0
        regions: list[tuple[np.ndarray, float]] = []
        if not top > 1e-6:
            return regions
        tol = (self.chroma_tolerance, self.chroma_tolerance, 0.0)
        for _ in range(4 * self.max_regions):
            if len(regions) == self.max_regions:
                break
            peak = float(remaining.max())
            if peak < self.stop_fraction * top:
                break
            v, u = np.unravel_index(int(np.argmax(remaining)), remaining.shape)
            flood = np.zeros((h + 2, w + 2), np.uint8)
            flood[1:-1, 1:-1] = blocked
            for mask, _ in regions:  # regions already found are not grown into again
                flood[1:-1, 1:-1] |= mask
            if flood[v + 1, u + 1]:
                cv2.circle(remaining, (int(u), int(v)), self.inhibition_radius, 0.0, -1)
                continue
            flags = 8 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (2 << 8)
            cv2.floodFill(chroma, flood, (int(u), int(v)), 0, tol, tol, flags)
            mask = flood[1:-1, 1:-1] == 2
            area = int(mask.sum())
            columns = np.flatnonzero(mask.any(axis=0))
            narrow = columns.size > 0 and columns[-1] - columns[0] < self.max_width_fraction * w
            if self.min_area <= area <= self.max_area_fraction * h * w and narrow:
                mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
                regions.append((mask, peak))
                remaining[cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0] = 0.0
            else:
                cv2.circle(remaining, (int(u), int(v)), self.inhibition_radius, 0.0, -1)
        return regions


@dataclasses.dataclass(frozen=True)
class ModelSegmenter:
    """A segmentation model as a plug-in: ``model(rgb) -> masks``, masks ``(n, H, W)`` (or ``(n, 1, H, W)``)
    booleans or probabilities as a numpy array, a JAX array or a CPU torch tensor (taken through DLPack
    without a copy), thresholded at ``threshold``."""

    model: Callable
    threshold: float = 0.5

    def __call__(self, rgb: np.ndarray, saliency=None, disparity=None) -> list[tuple[np.ndarray, float]]:
        masks = as_numpy_array(self.model(rgb))
        if masks.ndim == 4:
            masks = masks[:, 0]
        if masks.ndim != 3 or masks.shape[1:] != np.shape(rgb)[:2]:
            raise ValueError(
                f"segmentation model: expected masks (n, {np.shape(rgb)[0]}, {np.shape(rgb)[1]}), got {masks.shape}"
            )
        out = []
        for mask in masks:
            binary = mask > self.threshold if mask.dtype != bool else mask
            score = float(np.mean(saliency[binary])) if saliency is not None and binary.any() else 1.0
            out.append((binary, score))
        return sorted(out, key=lambda r: -r[1])


def masks_to_projector(
    masks: list[np.ndarray], projector_uv: np.ndarray, projector_size: tuple[int, int], close_px: int = 3
) -> np.ndarray:
    """A projector label image ``(Hp, Wp)`` int (0: nothing, ``k + 1``: mask ``k``) from camera masks.

    **Arguments:** ``masks``: ``(H, W)`` booleans; ``projector_uv``: the camera → projector map ``(H, W, 2)``
    (NaN where unknown); ``projector_size``: ``(width, height)``; ``close_px``: the closing that fills
    the gaps between the scattered pixels.
    """
    width, height = projector_size
    labels = np.zeros((height, width), np.int32)
    for k, mask in enumerate(masks):
        uv = projector_uv[np.asarray(mask, bool)]
        uv = uv[np.all(np.isfinite(uv), axis=1)]
        iu, iv = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
        inside = (iu >= 0) & (iu < width) & (iv >= 0) & (iv < height)
        layer = np.zeros((height, width), np.uint8)
        layer[iv[inside], iu[inside]] = 1
        kernel = np.ones((close_px, close_px), np.uint8)
        labels[cv2.morphologyEx(layer, cv2.MORPH_CLOSE, kernel) > 0] = k + 1
    return labels
