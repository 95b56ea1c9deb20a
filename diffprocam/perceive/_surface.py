"""The projection surface: a plane found in depth, or given by the arm's kinematics, and its coordinates.

The projected-touch paper (Claassen et al. 2014, §2.2) needs "a flat plane in which a rectangular shape
of at least ten centimeters in width and six centimeters in height may be fitted", found either by the
camera or from the robot's forward kinematics (hand-eye calibration gives the camera's pose, hence the
known plane's pose in the camera frame). With a depth camera the first route is a robust plane fit:

- **RANSAC** (:func:`diffprocam.fit.ransac`) on a fixed-size random sample of the back-projected pixels:
  three points span a plane ``n·p + c = 0``; a point is an inlier within ``threshold_m`` of it. The
  sample has a fixed size so that the compiled hypothesis scorer is reused for every frame.
- **Refinement** on all valid pixels: the total-least-squares plane (the smallest singular vector of the
  centred inliers) is refitted while the inlier band shrinks to ``max(3σ, 2 mm)`` of its own residuals,
  so the band follows the sensor's noise rather than the RANSAC threshold.

Points are then expressed in **surface coordinates** by the rotation of the paper's eq. 5,
``p_t = R p``, with ``R = R_surface_camera`` whose rows are the surface's axes in the camera frame:
``x`` the camera's x axis laid onto the plane, ``z`` the normal *into* the surface (away from the
camera, like a camera's forward axis and a chessboard's z), ``y = z × x`` (down in the image, as the
camera sees the plane). After subtracting the surface origin, a point's ``z`` is minus its height above
the surface. The largest projection area on the plane is :func:`diffprocam.render.find_projection_area`
(a pipeline composes the two: perception does not import rendering).
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..fit import RansacFailedError, TooFewPointsError, ransac
from ..models import Camera, RigidTransform

_SAMPLE = 2048  # RANSAC points: a fixed size, so the scorer compiles once
_RAYS: dict = {}


class NoSurfaceError(ValueError):
    """No plane of enough support in view: too little valid depth, or no flat part large enough."""


@eqx.filter_jit
def _normalised_grid(camera: Camera):
    return camera.normalized_from_pixel(camera.pixel_grid())


def pixel_rays(camera: Camera) -> np.ndarray:
    """``(H, W, 3)`` float32 ``(x, y, 1)``: each pixel centre's normalised coordinates through the lens
    distortion (so a pixel's 3-D point is ``depth · ray``, z-depth convention). Cached per camera."""
    key = tuple(np.asarray(v, float).tobytes() for v in (camera.fx, camera.fy, camera.cx, camera.cy,
                                                         camera.dist, camera.skew)) + camera.size  # fmt: skip
    if key not in _RAYS:
        xy = np.asarray(_normalised_grid(camera), np.float32)
        _RAYS[key] = np.concatenate([xy, np.ones_like(xy[..., :1])], axis=-1)
    return _RAYS[key]


@dataclasses.dataclass(frozen=True)
class Surface:
    """A plane in the camera frame with its surface coordinates.

    **Fields:** ``origin (3,)``: a point of the plane (where the optical axis meets it when fitted),
    metres; ``R_surface_camera (3, 3)``: the eq. 5 rotation (rows: the surface's x, y, z axes in the
    camera frame, z into the surface); ``inlier_fraction``: share of the valid pixels on the plane;
    ``rms_m``: RMS distance of those pixels from it.
    """

    origin: np.ndarray
    R_surface_camera: np.ndarray
    inlier_fraction: float = 1.0
    rms_m: float = 0.0

    @property
    def normal(self) -> np.ndarray:
        """Unit normal out of the surface, towards the camera (camera frame)."""
        return -self.R_surface_camera[2]

    @property
    def T_camera_surface(self) -> RigidTransform:
        """Surface coordinates → camera frame."""
        return RigidTransform(jnp.asarray(self.R_surface_camera.T), jnp.asarray(self.origin))

    @classmethod
    def from_normal(cls, point, normal, **fields) -> "Surface":
        """The plane through ``point`` with ``normal`` (either sign; camera frame), axes as in eq. 5."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        into = n if n @ np.asarray(point, float) > 0 else -n  # away from the camera centre
        x = np.array([1.0, 0.0, 0.0]) - into[0] * into
        if np.linalg.norm(x) < 1e-6:  # the camera's x axis is the normal: use its y axis
            x = np.array([0.0, 1.0, 0.0]) - into[1] * into
        x /= np.linalg.norm(x)
        return cls(np.asarray(point, float), np.stack([x, np.cross(into, x), into]), **fields)

    @classmethod
    def from_pose(cls, T_camera_surface) -> "Surface":
        """The paper's kinematic route: the surface's pose in the camera frame, from the arm's forward
        kinematics and the hand-eye calibration (``T_camera_surface = T_camera_robot @ T_robot_surface``),
        its z axis the plane's normal. Only the plane matters: the axes are re-derived as in eq. 5."""
        T = (
            T_camera_surface
            if isinstance(T_camera_surface, RigidTransform)
            else RigidTransform.from_matrix(jnp.asarray(T_camera_surface))
        )
        return cls.from_normal(np.asarray(T.t, float), np.asarray(T.R, float)[:, 2])

    def to_surface(self, points) -> np.ndarray:
        """Eq. 5: camera-frame points ``(..., 3)`` in surface coordinates ``R (p − origin)``; the third
        coordinate is minus the height above the surface."""
        return (np.asarray(points, float) - self.origin) @ self.R_surface_camera.T

    def to_camera(self, points_surface) -> np.ndarray:
        """Surface coordinates ``(..., 3)`` (or ``(..., 2)`` on the plane) → camera-frame points."""
        q = np.asarray(points_surface, float)
        if q.shape[-1] == 2:
            q = np.concatenate([q, np.zeros_like(q[..., :1])], axis=-1)
        return self.origin + q @ self.R_surface_camera

    def height(self, points) -> np.ndarray:
        """Signed distance of camera-frame points above the surface (towards the camera), metres."""
        return (np.asarray(points, float) - self.origin) @ self.normal

    def project(self, points) -> np.ndarray:
        """Camera-frame points moved along the normal onto the plane."""
        p = np.asarray(points, float)
        return p - self.height(p)[..., None] * self.normal

    def ray_hit(self, rays) -> np.ndarray:
        """Where camera rays ``(..., 3)`` from the camera centre meet the plane (``nan`` behind it)."""
        r = np.asarray(rays, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (self.origin @ self.normal) / (r @ self.normal)
        return np.where((s > 0)[..., None], s[..., None] * r, np.nan)


def _plane_from_three(p):
    n = jnp.cross(p[1] - p[0], p[2] - p[0])
    n = n / jnp.linalg.norm(n)  # NaN for a degenerate sample: never an inlier
    return jnp.append(n, -n @ p[0])


def _plane_residual(plane, points):
    return jnp.abs(points @ plane[:3] + plane[3])


def _plane_lstsq(points):
    centre = jnp.mean(points, axis=0)
    n = jnp.linalg.svd(points - centre[None], full_matrices=False)[2][-1]
    return jnp.append(n, -n @ centre)


def fit_surface(
    depth: np.ndarray,
    camera: Camera,
    threshold_m: float = 0.01,
    min_inlier_fraction: float = 0.3,
    min_points: int = 500,
    seed: int = 0,
) -> Surface:
    """The dominant plane in a depth image (RANSAC + refinement, see the module docstring).

    **Arguments:** ``depth``: ``(H, W)`` z-depth in metres (0, NaN, inf: none), of ``camera``'s size;
    ``threshold_m``: RANSAC inlier distance; ``min_inlier_fraction``: share of valid pixels the plane
    must hold; ``min_points``: valid pixels needed at all; ``seed``: RANSAC's sampler.

    **Returns:** a :class:`Surface` whose origin is where the optical axis meets the plane (the plane's
    point nearest the inliers' centroid when the axis misses it).

    **Raises:** :class:`NoSurfaceError` with the reason (too few valid pixels, no plane with enough
    support).
    """
    depth = np.asarray(depth, np.float32)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(
            f"depth: expected {camera.height}x{camera.width} (the camera's size), got {depth.shape}"
        )
    valid = np.isfinite(depth) & (depth > 0)
    n_valid = int(np.count_nonzero(valid))
    if n_valid < min_points:
        raise NoSurfaceError(f"no surface: {n_valid} pixels have depth, {min_points} are needed")
    points = (pixel_rays(camera)[valid] * depth[valid][:, None]).astype(np.float64)
    rng = np.random.default_rng(seed)
    sample = points[rng.choice(n_valid, _SAMPLE, replace=n_valid < _SAMPLE)]
    try:
        found = ransac(_plane_from_three, _plane_residual, (jnp.asarray(sample, jnp.float32),), 3,
                       threshold_m, refit=_plane_lstsq, seed=seed)  # fmt: skip
    except (RansacFailedError, TooFewPointsError) as error:
        raise NoSurfaceError(f"no surface: {error}") from None
    plane = np.asarray(found.model, np.float64)
    band = threshold_m
    for _ in range(4):  # refinement on every valid pixel, the band shrinking to the noise
        inliers = np.abs(points @ plane[:3] + plane[3]) <= band
        if np.count_nonzero(inliers) < min_points:
            break
        centre = points[inliers].mean(axis=0)
        n = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][-1]
        plane = np.append(n, -n @ centre)
        band = max(3.0 * float(np.std(points[inliers] @ n - n @ centre)), 0.002)
    residual = points @ plane[:3] + plane[3]
    inliers = np.abs(residual) <= band
    fraction = float(np.count_nonzero(inliers)) / n_valid
    if fraction < min_inlier_fraction:
        raise NoSurfaceError(
            f"no surface: the best plane holds {100 * fraction:.0f} % of the valid pixels, "
            f"{100 * min_inlier_fraction:.0f} % are needed"
        )
    n, c = plane[:3], plane[3]
    if abs(n[2]) > 1e-6 and -c / n[2] > 0:
        origin = np.array([0.0, 0.0, -c / n[2]])
    else:
        centre = points[inliers].mean(axis=0)
        origin = centre - (centre @ n + c) * n
    rms = float(np.sqrt(np.mean(residual[inliers] ** 2)))
    return Surface.from_normal(origin, n, inlier_fraction=fraction, rms_m=rms)
