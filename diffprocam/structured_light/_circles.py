"""Coloured-circle correspondences (the Kinect projection-mapping report, §4.3.1).

Each pattern frame shows three filled circles — red, green, blue — at random, well separated projector
positions on black. The camera records the scene before (the frame's ``black`` image) and while it is
lit; the difference removes everything static. Blurring the difference with a Gaussian of σ = 8.5 px
makes each circle's image peak at its centre, and the channel contrast ``R − G/2 − B/2`` (likewise for
green and blue) separates the three circles and rejects white light. The peak of each contrast image is
the circle's camera position ``(x_c, y_c)``; the depth image there gives ``d_c``; the circle's known
projector centre is ``(x_p, y_p)``.

The report validated the pairs by hand. Here a pair is dropped automatically when its peak contrast is
weak compared with the frame's noise (the circle missed the scene or fell in shadow), when the runner-up
peak of the same channel is nearly as strong (two blobs: a reflection, or a circle split by an edge),
or when no depth is measured there. Geometric outliers that survive (a circle on a surface the depth
camera sees differently) are for the fit to reject: ``diffprocam fit direct`` runs RANSAC.
"""

from typing import NamedTuple

import cv2
import numpy as np
from jaxtyping import Float, UInt8

from ._manifest import PatternImage, PatternManifest

CHANNELS = ("red", "green", "blue")


def circle_patterns(
    width: int, height: int, frames: int, radius: float = 12.0, seed: int = 0, margin: float | None = None
) -> tuple[UInt8[np.ndarray, "N H W 3"], PatternManifest]:
    """``frames`` RGB pattern images of three circles each, after one all-black image.

    Centres are uniform in the image (``margin`` from its edges, default ``2·radius``) and at least
    ``6·radius`` apart within a frame, so that the blurred blobs do not merge. Each circle image's
    ``extra`` holds ``{"centres": [[x, y] × 3]}`` (red, green, blue; projector pixels).
    """
    rng = np.random.default_rng(seed)
    margin = 2 * radius if margin is None else margin
    v, u = np.mgrid[0:height, 0:width]
    images = [np.zeros((height, width, 3), np.uint8)]
    entries = [PatternImage("black.png", "black")]
    for f in range(frames):
        centres = []
        while len(centres) < 3:
            c = rng.uniform([margin, margin], [width - 1 - margin, height - 1 - margin])
            if all(np.hypot(*(c - d)) >= 6 * radius for d in centres):
                centres.append(c)
        image = np.zeros((height, width, 3), np.uint8)
        for channel, (cx, cy) in enumerate(centres):
            image[..., channel][(u - cx) ** 2 + (v - cy) ** 2 <= radius**2] = 255
        images.append(image)
        extra = {"centres": [[float(x), float(y)] for x, y in centres]}
        entries.append(PatternImage(f"circles_{f:03d}.png", "circles", extra=extra))
    return np.stack(images), PatternManifest("circles", width, height, entries)


class CircleDetection(NamedTuple):
    """**Fields** (one row per circle, red, green, blue): ``camera_uv`` ``(3, 2)``; ``depth`` ``(3,)``
    (NaN without a measurement); ``contrast`` ``(3,)``: blurred peak contrast, grey levels;
    ``ok`` ``(3,)``: passed the automatic checks."""

    camera_uv: np.ndarray
    depth: np.ndarray
    contrast: np.ndarray
    ok: np.ndarray


def _subpixel_peak(image: np.ndarray, v: int, u: int) -> tuple[float, float]:
    """Parabola through the peak and its neighbours, per axis."""
    h, w = image.shape

    def offset(a, b, c):
        den = a - 2 * b + c
        return 0.0 if den >= 0 else 0.5 * (a - c) / den

    du = offset(image[v, u - 1], image[v, u], image[v, u + 1]) if 0 < u < w - 1 else 0.0
    dv = offset(image[v - 1, u], image[v, u], image[v + 1, u]) if 0 < v < h - 1 else 0.0
    return u + du, v + dv


def detect_circles(
    before: Float[np.ndarray, "H W 3"],
    after: Float[np.ndarray, "H W 3"],
    depth: Float[np.ndarray, "H W"] | None = None,
    sigma: float = 8.5,
    min_snr: float = 8.0,
    max_runner_up: float = 0.6,
) -> CircleDetection:
    """Locate the red, green and blue circles of one frame in a colour camera (RGB channel order).

    **Arguments:** ``before``, ``after``: camera images without and with the circles, ``(H, W, 3)``;
    ``depth``: z-depth registered to the camera (0/NaN/inf: none), or ``None``; ``sigma``: blur, px
    (the report's 8.5); ``min_snr``: a peak must exceed this many times the contrast image's robust
    noise level (1.4826 · median absolute deviation); ``max_runner_up``: the strongest peak farther
    than ``4σ`` from the first must be below this fraction of it.
    """
    diff = np.clip(np.asarray(after, np.float32) - np.asarray(before, np.float32), 0.0, None)
    radius = max(1, int(3.0 * sigma + 0.5))  # truncated at 3σ, edges replicated
    blurred = cv2.GaussianBlur(diff, (2 * radius + 1, 2 * radius + 1), sigma, borderType=cv2.BORDER_REPLICATE)
    v, u = np.mgrid[0 : diff.shape[0], 0 : diff.shape[1]]
    uv, depths, contrasts, oks = [], [], [], []
    for c in range(3):
        others = [k for k in range(3) if k != c]
        contrast = blurred[..., c] - 0.5 * blurred[..., others[0]] - 0.5 * blurred[..., others[1]]
        peak_v, peak_u = np.unravel_index(int(np.argmax(contrast)), contrast.shape)
        peak = float(contrast[peak_v, peak_u])
        noise = 1.4826 * float(np.median(np.abs(contrast - np.median(contrast)))) + 1e-6
        far = (u - peak_u) ** 2 + (v - peak_v) ** 2 > (4 * sigma) ** 2
        runner_up = float(contrast[far].max()) if far.any() else 0.0
        x, y = _subpixel_peak(contrast, peak_v, peak_u)
        d = np.nan
        if depth is not None:
            window = np.asarray(depth, np.float64)[
                max(peak_v - 1, 0) : peak_v + 2, max(peak_u - 1, 0) : peak_u + 2
            ]
            good = window[np.isfinite(window) & (window > 0)]
            d = float(np.median(good)) if good.size else np.nan
        ok = peak > min_snr * noise and runner_up < max_runner_up * peak and (depth is None or np.isfinite(d))
        uv.append((x, y))
        depths.append(d)
        contrasts.append(peak)
        oks.append(ok)
    return CircleDetection(np.array(uv), np.array(depths), np.array(contrasts), np.array(oks))


def circle_correspondences(frames_after, before, manifest, depth=None, **detect_options) -> np.ndarray:
    """``(n, 5)`` rows ``x_c, y_c, d_c, x_p, y_p`` from the camera images of a :func:`circle_patterns`
    set (``frames_after[i]`` under ``manifest``'s i-th ``circles`` image, ``before`` under its black
    image), keeping the circles that pass :func:`detect_circles`' checks — the input of
    ``diffprocam fit direct``."""
    circles = [e for e in manifest.images if e.role == "circles"]
    if len(circles) != len(frames_after):
        raise ValueError(f"got {len(frames_after)} camera frames for {len(circles)} circle patterns")
    rows = []
    for entry, after in zip(circles, frames_after, strict=True):
        found = detect_circles(before, after, depth, **detect_options)
        for k in np.flatnonzero(found.ok):
            rows.append([*found.camera_uv[k], found.depth[k], *entry.extra["centres"][k]])
    return np.asarray(rows, np.float64).reshape(-1, 5)
