"""Synthetic three-view scenes for the trifocal experiments and tests.

The default scene is the one of the trifocal issue: three 2500 px cameras with 1800×1200 images, each
about 1.4 m from a 40 cm cube that holds the points, looking at the cube's centre from directions 15°
apart. :func:`procam_rig_scene` is the paper's hardware instead (Shen et al. 2013, §V-A): a stereo
webcam 6 cm wide on top of a DLP projector, points on planes about a metre away.
"""

import numpy as np


def look_at(centre: np.ndarray, target: np.ndarray, up=(0.0, -1.0, 0.0)) -> np.ndarray:
    """World→device ``[R | t]`` (3×4) of a device at ``centre`` whose z axis points at ``target``."""
    z = target - centre
    z = z / np.linalg.norm(z)
    x = np.cross(np.asarray(up, float), z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return np.concatenate([R, (-R @ centre)[:, None]], axis=1)


def intrinsics(f: float, width: int, height: int, cy: float | None = None) -> np.ndarray:
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2 if cy is None else cy], [0, 0, 1]])


def project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixels ``(views, n, 2)`` of points ``X`` ``(n, 3)`` under cameras ``P`` ``(views, 3, 4)``."""
    x = np.einsum("vab,nb->vna", P, np.concatenate([X, np.ones((len(X), 1))], axis=1))
    return x[..., :2] / x[..., 2:]


def cube_scene(
    n: int = 20,
    sigma: float = 1.0,
    seed: int = 0,
    f: float = 2500.0,
    size: tuple[int, int] = (1800, 1200),
    distance: float = 1.4,
    cube: float = 0.4,
    angle_deg: float = 15.0,
):
    """Three cameras around a cube of ``n`` random points; Gaussian pixel noise ``sigma`` per coordinate.

    **Returns:** ``(P, X, x_true, x_noisy)``: true cameras ``(3, 3, 4)`` (pixels, world frame), points
    ``(n, 3)``, exact and noisy pixels ``(3, n, 2)``.
    """
    rng = np.random.default_rng(seed)
    K = intrinsics(f, *size)
    X = rng.uniform(-cube / 2, cube / 2, size=(n, 3))
    P = []
    for azimuth, elevation in ((-angle_deg, 0.0), (0.0, angle_deg / 2), (angle_deg, -angle_deg / 3)):
        a, e = np.radians(azimuth), np.radians(elevation)
        centre = distance * np.array([np.sin(a) * np.cos(e), -np.sin(e), -np.cos(a) * np.cos(e)])
        P.append(K @ look_at(centre, np.zeros(3)))
    P = np.stack(P)
    x_true = project(P, X)
    return P, X, x_true, x_true + sigma * rng.standard_normal(x_true.shape)


RIG_SIZES = ((640, 480), (640, 480), (1024, 768))


def procam_rig() -> tuple[np.ndarray, np.ndarray]:
    """The paper's rig: a 640×480 stereo webcam (f 800 px, 6 cm baseline) 8 cm above a 1024×768
    projector (f 1800 px, principal point at the bottom edge: lens shift); world frame = projector.

    **Returns:** ``(K, Rt)``: intrinsics ``(3, 3, 3)`` and world→device ``[R | t]`` ``(3, 3, 4)`` of the
    left camera, the right camera and the projector.
    """
    target = np.array([0.0, -0.23, 1.1])  # the middle of the projector's upward-thrown image
    K = np.stack(
        [intrinsics(800.0, 640, 480), intrinsics(800.0, 640, 480), intrinsics(1800.0, 1024, 768, cy=767.0)]
    )
    Rt = np.stack(
        [
            look_at(np.array([-0.03, -0.08, 0.0]), target),
            look_at(np.array([0.03, -0.08, 0.0]), target),
            np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1),
        ]
    )
    return K, Rt


def board_points(n: int, rng: np.random.Generator, K: np.ndarray, Rt: np.ndarray, sizes) -> np.ndarray:
    """``n`` projector pixels thrown onto four boards 0.8–1.4 m away at different tilts (projector frame),
    kept where all three views see them: the corners of a checkerboard projected onto planes at several
    positions (Shen et al. §III).

    **Arguments:** ``K``, ``Rt``: as :func:`procam_rig` (the projector last); ``sizes``: ``(W, H)`` per view.
    """
    depths = rng.uniform(0.8, 1.4, size=4)
    P = np.einsum("vab,vbc->vac", K, Rt)
    X = []
    while len(X) < n:
        i = len(X)
        u, v = rng.uniform(50, sizes[2][0] - 50), rng.uniform(50, sizes[2][1] - 50)
        ray = np.linalg.solve(K[2], np.array([u, v, 1.0]))
        tilt = 0.15 * (i % 4 - 1.5)
        point = ray * depths[i % 4] / (1.0 + tilt * ray[0])
        x = project(P, point[None])[:, 0]
        if all(0 <= x[k, 0] <= w - 1 and 0 <= x[k, 1] <= h - 1 for k, (w, h) in enumerate(sizes)):
            X.append(point)
    return np.asarray(X)


def procam_rig_scene(n: int = 20, sigma: float = 0.08, seed: int = 0):
    """Board points seen by :func:`procam_rig`'s three views, with Gaussian pixel noise ``sigma``.

    **Returns:** ``(P, X, x_true, x_noisy)`` as :func:`cube_scene`, views ordered left, right, projector.
    """
    rng = np.random.default_rng(seed)
    K, Rt = procam_rig()
    P = np.einsum("vab,vbc->vac", K, Rt)
    X = board_points(n, rng, K, Rt, RIG_SIZES)
    x_true = project(P, X)
    return P, X, x_true, x_true + sigma * rng.standard_normal(x_true.shape)
