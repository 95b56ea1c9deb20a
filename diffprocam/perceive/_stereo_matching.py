"""Matching salient objects between the two cameras (Shen et al. 2013, §IV-B).

**Candidates.** Regions segmented from the saliency map (:func:`~diffprocam.perceive.salient_candidates`)
with their centroid ``c``, area and Hu moments.

**Pre-filter.** Two cameras close to each other and facing alike see an object with a similar area and
shape, so for each left region ``r`` only right regions ``r′`` with

    |area(r) − area(r′)| < T_a · max(area(r), area(r′))   and   S(r, r′) < T_s,
    S(r, r′) = Σ_{i=1..7} |1/m_i − 1/m′_i|,   m_i = sign(h_i) log₁₀|h_i|

are kept (``h_i`` the Hu moments; the paper's similarity, which is OpenCV's ``CONTOURS_MATCH_I1``; the
paper's area threshold is absolute, a relative one works at any image size).

**Epipolar constraint.** The calibration's ``F21`` (from the trifocal tensor,
:func:`~diffprocam.models.fundamental_from_trifocal`) maps the left centroid to its epipolar line
``l′ = F21 c`` in the right image; the right region must meet it. A region's centroid is not the image
of one 3-D point, so the test allows the region's own extent across the line: the distance from ``c′`` to
``l′`` must be below ``epipolar_slack`` times the region's standard deviation along the line's normal
(from its second moments) plus ``epipolar_px``. An object that only one camera sees has no true partner;
the pre-filter and the epipolar test leave it few candidates, and the spotlight verification
(:mod:`diffprocam.perceive._spotlight`) rejects the rest, so it is never matched.
"""

import dataclasses

import cv2
import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class Candidate:
    """A salient region in one camera. **Fields:** ``mask`` ``(H, W)`` bool; ``contour`` ``(n, 2)``
    (outer outline, pixels); ``centroid`` ``(2,)``; ``area`` (pixels); ``hu`` ``(7,)``; ``saliency``:
    the peak saliency that seeded it (the order of attention); ``covariance`` ``(2, 2)``: second central
    moments of the region (pixels²)."""

    mask: np.ndarray
    contour: np.ndarray
    centroid: np.ndarray
    area: float
    hu: np.ndarray
    saliency: float
    covariance: np.ndarray

    @classmethod
    def from_mask(cls, mask: np.ndarray, saliency: float) -> "Candidate | None":
        """The candidate of a region (its largest connected part), or ``None`` for an empty mask."""
        mask = np.asarray(mask, bool)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        if n < 2:
            return None
        mask = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
        contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        contour = max(contours, key=cv2.contourArea).reshape(-1, 2).astype(np.float64)
        centroid = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
        cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
        return cls(mask, contour, centroid, float(m["m00"]), cv2.HuMoments(m).ravel(), float(saliency), cov)


def hu_similarity(hu_a: np.ndarray, hu_b: np.ndarray) -> float:
    """``S = Σ |1/m_i − 1/m′_i|`` with ``m_i = sign(h_i) log₁₀|h_i|`` (module docstring); as in OpenCV's
    ``matchShapes``, a moment below ``1e-5`` in either region is left out (the higher Hu moments of
    compact shapes are that small, and their logarithms are noise)."""
    total = 0.0
    for a, b in zip(np.asarray(hu_a, float), np.asarray(hu_b, float), strict=True):
        if abs(a) > 1e-5 and abs(b) > 1e-5:
            total += abs(1.0 / (np.sign(a) * np.log10(abs(a))) - 1.0 / (np.sign(b) * np.log10(abs(b))))
    return float(total)


def epipolar_distance(F21: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> float:
    """Distance in pixels from ``x2`` to the epipolar line ``F21 x1`` in view 2."""
    line = np.asarray(F21, float) @ np.array([x1[0], x1[1], 1.0])
    return float(abs(line @ np.array([x2[0], x2[1], 1.0])) / np.hypot(line[0], line[1]))


@dataclasses.dataclass(frozen=True)
class MatchingThresholds:
    """``area``: ``T_a`` (relative area difference); ``hu``: ``T_s``; ``epipolar_slack``, ``epipolar_px``:
    the epipolar test (module docstring)."""

    area: float = 0.7
    hu: float = 1.0
    epipolar_slack: float = 1.5
    epipolar_px: float = 3.0


DEFAULT_THRESHOLDS = MatchingThresholds()


def match_candidates(
    left: list[Candidate],
    right: list[Candidate],
    F21: np.ndarray,
    thresholds: MatchingThresholds = DEFAULT_THRESHOLDS,
) -> list[list[int]]:
    """For each left candidate, the indices of the right candidates that pass the pre-filter and the
    epipolar test, best first (by epipolar distance in units of the allowance, plus ``S``).

    **Arguments:** ``left``, ``right``: candidates of the two cameras; ``F21``: ``x′ᵀ F21 x = 0``.
    """
    F21 = np.asarray(F21, float)
    out = []
    for a in left:
        line = F21 @ np.array([a.centroid[0], a.centroid[1], 1.0])
        normal = line[:2] / np.hypot(line[0], line[1])
        scored = []
        for j, b in enumerate(right):
            if abs(a.area - b.area) >= thresholds.area * max(a.area, b.area):
                continue
            s = hu_similarity(a.hu, b.hu)
            if s >= thresholds.hu:
                continue
            allowance = (
                thresholds.epipolar_slack * np.sqrt(normal @ b.covariance @ normal) + thresholds.epipolar_px
            )
            distance = epipolar_distance(F21, a.centroid, b.centroid)
            if distance < allowance:
                scored.append((distance / allowance + s, j))
        out.append([j for _, j in sorted(scored)])
    return out
