"""A small Kinect-v2-like depth camera + projector generator for the direct-matrix tests.

Depth camera: 512×424, fx = fy = 365 px (Kinect v2 depth intrinsics), distortion-free (a registered /
undistorted depth image). Depth noise σ(z) = 1.2 mm + 1.9 mm·(z − 0.4 m)² (the Kinect v2 axial noise model
the simulator issue uses), 0.3 px pixel noise on the detected camera pixels. Projector: 1280×800,
throw ratio 1.0, lens shift sy = 0.5 (principal point on the bottom edge), mild radial distortion, 15 cm
from the camera and tilted down 10°. Scene: three tilted boards at about 1.2, 1.8 and 2.4 m, so the 3-D
points are far from coplanar. Outliers replace the projector pixel by a uniformly random one.
"""

from dataclasses import dataclass

import numpy as np

from diffprocam.models import Camera, Projector, RigidTransform

CAMERA = Camera(365.0, 365.0, 255.5, 211.5, 512, 424)
PROJECTOR = Projector.from_throw_ratio(
    1280, 800, 1.0, lens_shift=(0.0, 0.5), dist=(0.05, -0.02, 0.0, 0.0, 0.0)
)
_ANGLE = np.deg2rad(10.0)
T_PROJECTOR_CAMERA = RigidTransform.from_rvec_tvec(
    np.array([_ANGLE, 0.03, 0.0]), np.array([-0.15, 0.25, 0.02])
)
# Board planes n·X = c in camera coordinates (unit normals, c in metres).
_BOARDS = [
    (np.array([0.25, -0.15, -1.0]), -1.2),
    (np.array([-0.3, 0.1, -1.0]), -1.8),
    (np.array([0.1, 0.35, -1.0]), -2.4),
]


@dataclass
class Correspondences:
    uv_c: np.ndarray  # (n, 2) measured camera pixels
    depth: np.ndarray  # (n,) measured depths, metres
    uv_p: np.ndarray  # (n, 2) projector pixels (outliers replaced)
    inlier: np.ndarray  # (n,) bool: not a gross outlier
    uv_c_true: np.ndarray
    depth_true: np.ndarray


def depth_sigma(z):
    return 1.2e-3 + 1.9e-3 * (z - 0.4) ** 2


def sample(
    n: int, seed: int, pixel_sigma=0.3, depth_noise=True, outlier_fraction=0.1, boards=None
) -> Correspondences:
    rng = np.random.default_rng(seed)
    boards = _BOARDS if boards is None else boards
    uvs, ds, ps = [], [], []
    while sum(len(u) for u in uvs) < n:
        m = 4 * n
        uv = rng.uniform([0, 0], [511, 423], size=(m, 2))
        which = rng.integers(len(boards), size=m)
        normal = np.stack([boards[i][0] / np.linalg.norm(boards[i][0]) for i in which])
        c = np.array([boards[i][1] / np.linalg.norm(boards[i][0]) for i in which])
        ray = np.c_[(uv - [float(CAMERA.cx), float(CAMERA.cy)]) / float(CAMERA.fx), np.ones(m)]  # pinhole
        z = c / np.sum(normal * ray, axis=1)
        X = ray * z[:, None]
        Xp = np.asarray(T_PROJECTOR_CAMERA.apply(X))
        p = np.asarray(PROJECTOR.project(Xp))
        ok = (Xp[:, 2] > 0) & (z > 0.9) & (z < 2.6) & np.all((p >= 0) & (p <= [1279, 799]), axis=1)
        uvs.append(uv[ok]), ds.append(z[ok]), ps.append(p[ok])
    uv, d, p = (np.concatenate(a)[:n] for a in (uvs, ds, ps))
    uv_meas = uv + rng.normal(0, pixel_sigma, uv.shape)
    d_meas = d + (rng.normal(0, 1, d.shape) * depth_sigma(d) if depth_noise else 0.0)
    outlier = rng.random(n) < outlier_fraction
    p_meas = p.copy()
    p_meas[outlier] = rng.uniform([0, 0], [1279, 799], size=(int(outlier.sum()), 2))
    return Correspondences(uv_meas, d_meas, p_meas, ~outlier, uv, d)


def truth(n: int, seed: int):
    """Noise-free held-out points: ``(uv_c, depth, uv_p)``."""
    c = sample(n, seed, pixel_sigma=0.0, depth_noise=False, outlier_fraction=0.0)
    return c.uv_c, c.depth, c.uv_p
