"""Planar keystone: find a projection area on a known plane and pre-warp content onto it.

The projected-touch interface (Claassen et al. 2014, §2.2–2.3) projects a user interface onto a known
plane: it searches "for the largest possible projection area to fit the FOV of the projector starting
from the intersection of the central projection ray and iteratively incrementing the projection area
until the limitation of the projector FOV is reached", requires at least 10 × 6 cm, and pre-warps the
image with the plane's homography so that it appears without perspective distortion.

Here the rectangle is centred on the central ray's hit point (the ray through the projector image
centre, not the principal point, which lens shift moves to the image edge), its sides run along the
projector's x axis projected onto the plane and the plane normal × that axis, and its size grows by
doubling, then bisection, until a point of its outline leaves the projector image. The outline is
sampled along the edges, so a distorting lens, whose field on the plane has curved sides, is handled.
"""

import dataclasses

import cv2
import jax.numpy as jnp
import numpy as np

from ..models import ProcamRig

_EDGE_SAMPLES = 16


@dataclasses.dataclass(frozen=True)
class ProjectionArea:
    """A rectangle on a plane, in the projector's field.

    **Fields:** ``corners_camera (4, 3)``: top-left, top-right, bottom-right, bottom-left in the camera
    frame (metres); ``corners_projector (4, 2)``: their projector pixels; ``width_m``, ``height_m``;
    ``centre_camera (3,)``: where the central projector ray meets the plane.
    """

    corners_camera: np.ndarray
    corners_projector: np.ndarray
    width_m: float
    height_m: float
    centre_camera: np.ndarray


def find_projection_area(
    rig: ProcamRig,
    plane_point,
    plane_normal,
    aspect: float = 16 / 10,
    min_size=(0.10, 0.06),
    tolerance_m: float = 1e-4,
) -> ProjectionArea:
    """Largest rectangle of ``aspect`` (width / height) on the plane, centred on the central ray's hit.

    **Arguments:** ``rig``: the calibrated projector (camera frame = the plane's frame); ``plane_point``,
    ``plane_normal``: the plane in the camera frame (metres); ``aspect``; ``min_size``: ``(width, height)``
    the area must reach, metres (the paper's 10 × 6 cm); ``tolerance_m``: precision of the size.

    **Returns:** a :class:`ProjectionArea`. **Raises** ``ValueError`` if the central ray misses the plane
    or the largest rectangle is smaller than ``min_size``.
    """
    projector = rig.projector
    T_camera_projector = rig.T_projector_camera.inverse()
    R = np.asarray(T_camera_projector.R, np.float64)
    origin = np.asarray(T_camera_projector.t, np.float64)
    n = np.asarray(plane_normal, np.float64)
    n = n / np.linalg.norm(n)
    p0 = np.asarray(plane_point, np.float64)
    centre_pixel = jnp.array([(projector.width - 1) / 2, (projector.height - 1) / 2])
    direction = R @ np.asarray(projector.rays(centre_pixel), np.float64)
    denom = n @ direction
    s = n @ (p0 - origin) / denom if abs(denom) > 1e-12 else -1.0
    if not s > 0:
        raise ValueError("plane: the projector's central ray does not meet it in front of the projector")
    centre = origin + s * direction
    e1 = R[:, 0] - (R[:, 0] @ n) * n  # the projector's x axis, laid onto the plane
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    if e2 @ R[:, 1] < 0:  # keep image-down pointing down
        e2 = -e2
    t = np.linspace(0.0, 1.0, _EDGE_SAMPLES, endpoint=False)[:, None]

    def corners(height):
        hw, hh = 0.5 * aspect * height, 0.5 * height
        return np.stack(
            [
                centre - hw * e1 - hh * e2,
                centre + hw * e1 - hh * e2,
                centre + hw * e1 + hh * e2,
                centre - hw * e1 + hh * e2,
            ]
        )

    def project(points):
        local = (points - origin) @ R  # camera frame → projector frame: Rᵀ (x − origin)
        return np.asarray(projector.project(jnp.asarray(local)), np.float64), local[:, 2]

    def fits(height):
        c = corners(height)
        outline = np.concatenate([c[i] + t * (c[(i + 1) % 4] - c[i]) for i in range(4)])
        uv, z = project(outline)
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= projector.width - 0.5)
        inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] <= projector.height - 0.5)
        return bool(np.all(inside & (z > 0) & np.all(np.isfinite(uv), axis=1)))

    low, high = 0.0, tolerance_m
    while fits(high):  # grow from the centre until the field is left …
        low, high = high, 2 * high
        if high > 1e3:
            raise ValueError(
                "plane: the projection area is unbounded (the plane is parallel to the projector's field)"
            )
    while high - low > tolerance_m:  # … then bisect to the boundary
        mid = 0.5 * (low + high)
        low, high = (mid, high) if fits(mid) else (low, mid)
    width, height = aspect * low, low
    if width < min_size[0] or height < min_size[1]:
        raise ValueError(
            f"plane: the largest {aspect:.3g}:1 area in the projector's field is {width * 100:.1f} x "
            f"{height * 100:.1f} cm, less than the {min_size[0] * 100:.0f} x {min_size[1] * 100:.0f} cm required"
        )
    c = corners(low)
    return ProjectionArea(c, project(c)[0], float(width), float(height), centre)


def keystone_homography(area: ProjectionArea, content_size: tuple[int, int]) -> np.ndarray:
    """The 3×3 homography from content pixels to projector pixels that fills ``area`` (§2.3).

    Content pixel edges (``(−0.5, −0.5)`` … ``(w − 0.5, h − 0.5)``, DESIGN §1) map to the area's corners.
    Exact for a distortion-free projector; :func:`keystone_warp` also handles lens distortion.
    """
    w, h = content_size
    src = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]], np.float32)
    return cv2.getPerspectiveTransform(src, area.corners_projector.astype(np.float32))


def keystone_warp(content: np.ndarray, rig: ProcamRig, area: ProjectionArea) -> np.ndarray:
    """Projector image that shows ``content`` undistorted, filling ``area`` (black elsewhere).

    Each projector pixel's ray is intersected with the area's plane and read off in the rectangle's
    own coordinates, so the lens' distortion is inverted too; for a pinhole projector this equals
    ``cv2.warpPerspective`` with :func:`keystone_homography`.
    """
    projector = rig.projector
    h, w = content.shape[:2]
    T_camera_projector = rig.T_projector_camera.inverse()
    R = np.asarray(T_camera_projector.R, np.float64)
    origin = np.asarray(T_camera_projector.t, np.float64)
    rays = np.asarray(projector.rays(projector.pixel_grid()), np.float64) @ R.T
    tl, tr, _, bl = area.corners_camera
    ex, ey = tr - tl, bl - tl
    n = np.cross(ex, ey)
    s = ((tl - origin) @ n) / (rays @ n)
    hit = origin + s[..., None] * rays
    a = (hit - tl) @ ex / (ex @ ex)
    b = (hit - tl) @ ey / (ey @ ey)
    # Clamped to the outer pixel centres, so the rectangle's rim is not blended with the black border.
    map_x = np.clip(a * w - 0.5, 0, w - 1).astype(np.float32)
    map_y = np.clip(b * h - 0.5, 0, h - 1).astype(np.float32)
    outside = ~((s > 0) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1))
    map_x[outside] = -1e4
    return cv2.remap(content, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
