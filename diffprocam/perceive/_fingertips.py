"""Hands above a surface and their fingertips, from a height image.

Input is each pixel's height above the learned surface (:class:`~diffprocam.perceive.TouchDetector`
computes it from depth). A hand or arm is a connected region clearly above the surface (the *core*,
``h > core_m``), grown into the connected pixels that are above the surface by more than the sensor's
noise (the *rim*, ``h > k·σ``): the fingertip of a touching finger lies only a finger's thickness above
the surface, and its rim lower still, so a single threshold cannot both reject noise and keep it (the
hysteresis flood fill of Wilson 2010 and DIRECT, Xiao et al. 2016).

Fingers are the thin parts of a hand: a morphological opening with a disc wider than a finger keeps
the palm and the arm and removes the fingers (OmniTouch, Harrison et al. 2011, finds fingers as
thin slabs the same way). Each remaining thin component that is long enough is a finger; its tip is
the pixel farthest from where it joins the palm. All sizes are in metres on the surface and turned
into pixels at the hand's depth, so the same settings work near and far.
"""

import dataclasses

import cv2
import numpy as np


@dataclasses.dataclass(frozen=True)
class Fingertip:
    """A fingertip candidate. **Fields:** ``pixel (2,)``: ``(u, v)`` of the tip pixel; ``tip_pixels
    (n, 2)``: ``(v, u)`` indices of the finger's pixels within ``tip_radius`` of the tip;
    ``base (2,)``: ``(u, v)`` where the finger joins the palm;
    ``hand``: index of the hand it belongs to in this frame."""

    pixel: np.ndarray
    tip_pixels: np.ndarray
    base: np.ndarray
    hand: int


def _disc(diameter_px: float) -> np.ndarray:
    d = max(3, int(round(diameter_px)) | 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))


def find_fingertips(
    height: np.ndarray,
    rim_m: np.ndarray,
    depth: np.ndarray,
    focal_px: float,
    core_m: float = 0.012,
    min_hand_m2: float = 6e-4,
    palm_width_m: float = 0.030,
    min_finger_m: float = 0.012,
    tip_radius_m: float = 0.012,
) -> list[Fingertip]:
    """Fingertip candidates of all hands in a height image.

    **Arguments:** ``height``: ``(H, W)`` float32 metres above the surface (0 where unknown); ``rim_m``:
    ``(H, W)`` the rim threshold per pixel (a few times the sensor's noise), metres; ``depth``: z-depth, metres (for the pixel scale);
    ``focal_px``: the camera's focal length in pixels; ``core_m``: height that surely is a hand;
    ``min_hand_m2``: smallest hand area on the surface; ``palm_width_m``: diameter of the opening disc
    (wider than a finger, narrower than a palm); ``min_finger_m``: shortest finger length kept;
    ``tip_radius_m``: the radius of the tip region around the tip pixel.

    **Returns:** a list of :class:`Fingertip`.
    """
    # Hands are found on every other pixel each way (a quarter of the work; a finger is still two
    # samples wide), then segmented at full resolution in their boxes.
    core = (height[::2, ::2] > core_m).view(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8)
    tips: list[Fingertip] = []
    hand = 0
    h_img, w_img = height.shape
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        z = depth[2 * y : 2 * (y + h) : 2, 2 * x : 2 * (x + w) : 2][labels[y : y + h, x : x + w] == k]
        z = float(np.median(z[z > 0])) if np.any(z > 0) else 1.0
        px_per_m = focal_px / max(z, 1e-3)
        if 4 * area < min_hand_m2 * px_per_m**2:
            continue
        pad = int(np.ceil(0.03 * px_per_m))
        y0, y1 = max(2 * y - pad, 0), min(2 * (y + h) + pad, h_img)
        x0, x1 = max(2 * x - pad, 0), min(2 * (x + w) + pad, w_img)
        roi_height = height[y0:y1, x0:x1]
        roi_core = roi_height > core_m
        # the rim pixels connected to this hand's core
        rim = (roi_height > rim_m[y0:y1, x0:x1]).view(np.uint8)
        m, rim_labels = cv2.connectedComponents(rim, connectivity=8)
        keep = np.zeros(m, bool)
        keep[np.unique(rim_labels[roi_core])] = True
        keep[0] = False
        blob = (keep[rim_labels] | roi_core).view(np.uint8)
        blob = cv2.morphologyEx(blob, cv2.MORPH_CLOSE, _disc(3))  # fill single missing pixels
        palm = cv2.morphologyEx(blob, cv2.MORPH_OPEN, _disc(palm_width_m * px_per_m))
        near_palm = cv2.dilate(palm, _disc(3))
        thin = blob & (1 - near_palm)
        f, finger_labels, finger_stats, _ = cv2.connectedComponentsWithStats(thin, connectivity=8)
        joint = cv2.dilate(palm, _disc(5)) & (1 - palm)
        min_tip_px = max(4, int(0.5 * (tip_radius_m * px_per_m) ** 2))  # a real tip fills about twice that
        for j in range(1, f):
            fx, fy, fw, fh, farea = finger_stats[j]
            if farea < (min_finger_m * px_per_m) * 2:
                continue
            vv, uu = np.nonzero(finger_labels[fy : fy + fh, fx : fx + fw] == j)
            vv, uu = vv + fy, uu + fx
            at_joint = joint[vv, uu] > 0
            if not at_joint.any():  # a thin part that does not join the palm: not a finger of this hand
                continue
            base = np.array([uu[at_joint].mean(), vv[at_joint].mean()])
            reach = np.hypot(uu - base[0], vv - base[1])
            t = int(np.argmax(reach))
            if reach[t] < min_finger_m * px_per_m:
                continue
            close = np.hypot(uu - uu[t], vv - vv[t]) <= tip_radius_m * px_per_m
            if np.count_nonzero(close) < min_tip_px:  # a sliver, not a fingertip
                continue
            tip_pixels = np.stack([vv[close] + y0, uu[close] + x0], axis=1)
            tips.append(Fingertip(np.array([uu[t] + x0, vv[t] + y0], float), tip_pixels,
                                  base + np.array([x0, y0]), hand))  # fmt: skip
        hand += 1
    return tips
