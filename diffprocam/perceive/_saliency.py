"""Itti–Koch visual saliency with a disparity channel and information weighting (Shen et al. 2013, §IV-A).

**The model** (Itti, Koch & Niebur 1998). Dyadic Gaussian pyramids ``σ = 0 … 8`` of the intensity
``I = (r + g + b) / 3`` and of the broadly tuned colour channels ``R = r − (g + b)/2``,
``G = g − (r + b)/2``, ``B = b − (r + g)/2``, ``Y = (r + g)/2 − |r − g|/2 − b`` (negatives set to 0;
r, g, b normalised by ``I`` where ``I`` exceeds a tenth of its maximum, so hue is decoupled from
intensity), and Gabor orientation pyramids ``O(σ, θ)``, ``θ ∈ {0°, 45°, 90°, 135°}``. Centre–surround
differences ``⊖`` between a centre scale ``c ∈ {2, 3, 4}`` and a surround scale ``s = c + δ``,
``δ ∈ {3, 4}`` (the surround map interpolated to the centre's size, point-wise difference) give the
feature maps

    I(c, s) = |I(c) ⊖ I(s)|,   RG(c, s) = |(R(c) − G(c)) ⊖ (G(s) − R(s))|,
    BY(c, s) = |(B(c) − Y(c)) ⊖ (Y(s) − B(s))|,   O(c, s, θ) = |O(c, θ) ⊖ O(s, θ)|,

which the normalisation operator ``N(·)`` (scale to [0, 1], then multiply by ``(1 − m̄)²`` with ``m̄`` the
mean of the other local maxima: a map with one strong peak is promoted, one with many comparable peaks
suppressed) and across-scale addition ``⊕`` combine into conspicuity maps ``Ī``, ``C̄``, ``Ō``.

**Disparity channel and weighting** (Shen et al. §IV-A). The disparity map with its background removed
(:func:`~diffprocam.perceive.remove_background`) is a fourth conspicuity map ``D̄``. Instead of Itti's
equal weights, each map ``M`` (scaled to [0, 1]) is weighted by the information of observing it,
``I(M) = −log p(M)`` with ``p(M)`` the probability of a conspicuous event, the fraction of the map above
the conspicuity threshold ``τ`` (:func:`information_weight`): a map that is conspicuous everywhere tells
little, a map with few salient regions much. ``S = Σ_i I(M_i) M_i``. A map with nothing above ``τ`` has
no events and weight 0, and a uniform image has zero maps (``N`` of a constant is 0): zero saliency.

The maps are kept at the centre scale ``map_level`` (Itti uses 4, 1/16 of the image; the default 2
keeps the outlines of objects a few tens of pixels wide).
"""

import dataclasses

import cv2
import numpy as np

from ._segmentation import DepthColourSegmenter
from ._stereo_matching import Candidate

ORIENTATIONS_DEG = (0.0, 45.0, 90.0, 135.0)


@dataclasses.dataclass(frozen=True, eq=False)
class SaliencyMaps:
    """**Fields:** ``saliency`` ``(H, W)`` in [0, 1] at the input's resolution; ``conspicuity``: the
    maps by name (``"intensity"``, ``"colour"``, ``"orientation"``, ``"disparity"``) at ``map_level``,
    each in [0, 1]; ``weights``: their information weights ``I(M) = −log p(M)``."""

    saliency: np.ndarray
    conspicuity: dict
    weights: dict


def _pyramid(image: np.ndarray, levels: int) -> list[np.ndarray]:
    out = [image.astype(np.float32)]
    for _ in range(levels):
        out.append(cv2.pyrDown(out[-1]))
    return out


def _resize(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return cv2.resize(image, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def _local_maxima_mean(m: np.ndarray) -> float:
    """The mean of the local maxima of ``m`` other than its global maximum (Itti's ``m̄``); a plateau of
    equal maxima (a flat-topped region) is one maximum."""
    dilated = cv2.dilate(m, np.ones((3, 3), np.uint8))
    peaks = (m == dilated) & (m > 0.05)
    n, labels = cv2.connectedComponents(peaks.astype(np.uint8), connectivity=8)
    if n <= 2:
        return 0.0
    values = np.zeros(n)
    np.maximum.at(values, labels[peaks], m[peaks])
    values = np.sort(values[1:])
    return float(values[:-1].mean())


def itti_normalise(m: np.ndarray) -> np.ndarray:
    """Itti's ``N(·)``: scale to [0, 1] and multiply by ``(1 − m̄)²`` (module docstring); a constant map
    gives zeros."""
    m = np.asarray(m, np.float32)
    lo, hi = float(m.min()), float(m.max())
    if not hi - lo > 1e-6:
        return np.zeros_like(m)
    m = (m - lo) / (hi - lo)
    return m * (1.0 - _local_maxima_mean(m)) ** 2


def information_weight(m: np.ndarray, tau: float = 0.5) -> float:
    """``I(M) = −log p(M)`` for ``M`` scaled to [0, 1], with ``p(M)`` the probability of observing a
    conspicuous event in the map: the fraction of its pixels above ``τ`` (Shen et al. §IV-A, after
    Tsotsos' information-theoretic attention). The paper prints ``p = Σ M_τ / Σ M``; read as a ratio of
    summed values it would give a map with one clean region ``p ≈ 1`` and no weight, the opposite of the
    stated aim ("feature maps with fewer regions standing out from the background should be favored"),
    so ``M_τ`` is read as the indicator of an event. A map with no pixel above ``τ`` has no event and
    weight 0."""
    m = np.asarray(m, np.float64)
    if m.size == 0:
        return 0.0
    events = np.count_nonzero(m > tau)
    if events == 0:
        return 0.0
    return float(-np.log(events / m.size))


def _unit(m: np.ndarray) -> np.ndarray:
    hi = float(m.max()) if m.size else 0.0
    return m / hi if hi > 1e-9 else np.zeros_like(m)


def _centre_surround(pyr_centre, pyr_surround, centres, deltas, level, shape):
    """``⊕_{c,s} N(|P_c(c) ⊖ P_s(s)|)`` at ``level``'s ``shape``."""
    acc = np.zeros(shape, np.float32)
    for c in centres:
        for delta in deltas:
            s = c + delta
            if s >= len(pyr_surround):
                continue
            diff = np.abs(pyr_centre[c] - _resize(pyr_surround[s], pyr_centre[c].shape))
            acc += _resize(itti_normalise(diff), shape)
    return acc


def itti_koch_saliency(
    rgb: np.ndarray,
    disparity: np.ndarray | None = None,
    *,
    centres: tuple[int, ...] = (2, 3, 4),
    deltas: tuple[int, ...] = (3, 4),
    map_level: int = 2,
    tau: float = 0.5,
) -> SaliencyMaps:
    """The saliency map of an RGB image, with the foreground disparity as a fourth channel (module docstring).

    **Arguments:** ``rgb``: ``(H, W, 3)`` uint8 or floats in [0, 1], RGB order; ``disparity``: ``(H, W)``
    foreground disparity (:func:`~diffprocam.perceive.remove_background`), or ``None`` for Itti's three
    channels; ``centres``, ``deltas``: the centre scales and surround offsets; ``map_level``: the scale of
    the conspicuity maps; ``tau``: the conspicuity threshold of the information weights.

    **Returns:** :class:`SaliencyMaps`. **Raises:** ``ValueError`` for an image that is not ``(H, W, 3)``
    or a disparity of another size.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"image: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    if disparity is not None and np.shape(disparity) != rgb.shape[:2]:
        raise ValueError(f"disparity: expected the image's size {rgb.shape[:2]}, got {np.shape(disparity)}")
    img = rgb.astype(np.float32) / (255.0 if rgb.dtype == np.uint8 else 1.0)
    levels = max(centres) + max(deltas)
    intensity = img.mean(axis=2)
    r, g, b = (img[..., k] for k in range(3))
    chromatic = intensity > 0.1 * max(float(intensity.max()), 1e-6)
    scale = np.where(chromatic, 1.0 / np.maximum(intensity, 1e-6), 0.0) / 3.0
    r, g, b = r * scale, g * scale, b * scale
    R = np.maximum(r - (g + b) / 2, 0)
    G = np.maximum(g - (r + b) / 2, 0)
    B = np.maximum(b - (r + g) / 2, 0)
    Y = np.maximum((r + g) / 2 - np.abs(r - g) / 2 - b, 0)
    pyr_i = _pyramid(intensity, levels)
    shape = pyr_i[map_level].shape
    conspicuity = {"intensity": _centre_surround(pyr_i, pyr_i, centres, deltas, map_level, shape)}
    pyr_r, pyr_g, pyr_b, pyr_y = (_pyramid(x, levels) for x in (R, G, B, Y))
    rg_c = [a - b_ for a, b_ in zip(pyr_r, pyr_g, strict=True)]
    gr_s = [b_ - a for a, b_ in zip(pyr_r, pyr_g, strict=True)]
    by_c = [a - b_ for a, b_ in zip(pyr_b, pyr_y, strict=True)]
    yb_s = [b_ - a for a, b_ in zip(pyr_b, pyr_y, strict=True)]
    conspicuity["colour"] = _centre_surround(
        rg_c, gr_s, centres, deltas, map_level, shape
    ) + _centre_surround(by_c, yb_s, centres, deltas, map_level, shape)
    orientation = np.zeros(shape, np.float32)
    for theta in ORIENTATIONS_DEG:
        kernel = cv2.getGaborKernel((9, 9), 2.0, np.radians(theta), 5.0, 1.0, 0.0)
        kernel -= kernel.mean()
        pyr_o = [np.abs(cv2.filter2D(level, -1, kernel)) for level in pyr_i]
        orientation += itti_normalise(_centre_surround(pyr_o, pyr_o, centres, deltas, map_level, shape))
    conspicuity["orientation"] = orientation
    if disparity is not None:
        d = np.nan_to_num(np.asarray(disparity, np.float32))
        conspicuity["disparity"] = _resize(cv2.GaussianBlur(d, (0, 0), 2.0**map_level / 2), shape)
    conspicuity = {name: _unit(itti_normalise(m)) for name, m in conspicuity.items()}
    weights = {name: information_weight(m, tau) for name, m in conspicuity.items()}
    total = sum(weights[name] * m for name, m in conspicuity.items())
    saliency = _unit(_resize(np.asarray(total, np.float32), rgb.shape[:2]))
    return SaliencyMaps(saliency, conspicuity, weights)


def salient_candidates(
    rgb: np.ndarray,
    saliency: np.ndarray,
    disparity: np.ndarray | None = None,
    segmenter=None,
    min_solidity: float = 0.6,
) -> list:
    """Object candidates of one camera in the order of attention: the salient regions
    (:class:`~diffprocam.perceive.DepthColourSegmenter` by default, or any segmenter with its call
    signature) as :class:`~diffprocam.perceive.Candidate` s with centroids, areas and Hu moments.

    A region less convex than ``min_solidity`` (area over its convex hull's) is a sliver of background
    around an object, not an object, and is dropped.
    """
    segmenter = DepthColourSegmenter() if segmenter is None else segmenter
    out = []
    for mask, peak in segmenter(rgb, saliency, disparity):
        candidate = Candidate.from_mask(mask, peak)
        if candidate is None or len(candidate.contour) < 5:
            continue
        hull = cv2.contourArea(cv2.convexHull(candidate.contour.astype(np.float32)))
        if hull > 0 and candidate.area / hull >= min_solidity:
            out.append(candidate)
    return out
