"""The practical baseline for the person tracker: ground-plane people detection by clustering.

The depth route of the people detectors robots use (Munaro & Menegatti 2014, "Fast RGB-D people
tracking for service robots", the ``people`` module of PCL): remove the floor, cluster what stands on
it, and keep the clusters of a person's size. Here the points above the floor (the same floor fit,
eq. 5, as :class:`~diffprocam.perceive.PersonTracker`) are binned into a ``cell_m`` grid over the floor,
the occupied cells (dilated by one cell, so that legs and arms join their body) are split into
connected components (``cv2.connectedComponentsWithStats``), and a component is a person when its top
lies between ``min_top_m`` and ``max_height_m`` and its footprint is ``min_width_m``–``max_width_m``
across. The position is the footprint's centroid pushed back by ``surface_to_axis_m`` along the line
of sight; of several people the one nearest the last position is kept (the nearest to the robot at
the start). PCL confirms clusters with a HOG classifier on the colour image; OpenCV 5 has no HOG
people detector, so this baseline is the depth stage alone. It has no shape check beyond size and no
motion model, so a person-sized cabinet is a person to it.
"""

import math

import cv2
import numpy as np

from ..models import Camera
from ._person import TRACKING, PersonTrack, PersonTracker, PersonTrackerConfig


class ClusterPersonDetector:
    """Ground-plane clustering of the depth points (see the module docstring).

    **Arguments:** ``camera``: the depth camera; ``config``: the mounting, the floor clearance, the size
    limits and the surface-to-axis offset, as for :class:`~diffprocam.perceive.PersonTracker`;
    ``cell_m``: the floor grid's cell.
    """

    def __init__(self, camera: Camera, config: PersonTrackerConfig | None = None, cell_m: float = 0.06):
        self.floor = PersonTracker(camera, config)  # its floor fit and unprojection
        self.config = self.floor.config
        self.cell_m = cell_m
        self._last = None

    def update(self, depth: np.ndarray, timestamp: float = 0.0) -> PersonTrack:
        """One frame: a :class:`PersonTrack`, ``"tracking"`` when a person-sized cluster was found."""
        c = self.config
        checked = self.floor._points(depth)
        if isinstance(checked, PersonTrack):
            return checked
        d, valid, points = checked
        status, message = self.floor._fit_floor(points)
        if status:
            return PersonTrack(status, message)
        level = points[valid] @ self.floor._R.T
        heights = self.floor._h - level[:, 1]
        keep = (
            (heights > c.floor_clearance_m) & (heights < c.max_height_m + 0.3) & (level[:, 2] < c.max_range_m)
        )
        level, heights = level[keep], heights[keep]
        half = c.max_range_m
        n = int(2 * half / self.cell_m) + 1
        i = np.clip(((level[:, 2]) / self.cell_m).astype(int), 0, n - 1)
        j = np.clip(((level[:, 0] + half) / self.cell_m).astype(int), 0, n - 1)
        count = np.zeros((n, n), np.int32)
        np.add.at(count, (i, j), 1)
        top = np.zeros((n, n), np.float32)
        np.maximum.at(top, (i, j), heights.astype(np.float32))
        occupied = cv2.dilate((count >= 2).astype(np.uint8), np.ones((3, 3), np.uint8))
        labels_n, labels, stats, _ = cv2.connectedComponentsWithStats(occupied, connectivity=8)
        found = []
        for label in range(1, labels_n):
            rows = stats[label, cv2.CC_STAT_HEIGHT] * self.cell_m
            cols = stats[label, cv2.CC_STAT_WIDTH] * self.cell_m
            cells = labels == label
            height = float(top[cells].max())
            if not (c.min_top_m <= height <= c.max_height_m):
                continue
            if not (c.min_width_m <= max(rows, cols) <= c.max_width_m + 0.2):
                continue
            weights = count[cells].astype(float)
            ii, jj = np.nonzero(cells)
            z = float((ii + 0.5) @ weights / weights.sum()) * self.cell_m
            x = float((jj + 0.5) @ weights / weights.sum()) * self.cell_m - half
            r = math.hypot(x, z)
            k = (r + c.surface_to_axis_m) / max(r, 1e-9)
            found.append(np.array([z * k, -x * k]))
        if not found:
            return PersonTrack("searching", "no person-sized cluster on the floor")
        anchor = self._last if self._last is not None else np.zeros(2)
        best = min(found, key=lambda p: math.hypot(*(p - anchor)))
        self._last = best
        return PersonTrack(TRACKING, "", self.floor.floor_to_camera(best), best)
