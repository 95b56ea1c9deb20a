"""Closed-form camera initialisation from plane homographies (Zhang 2000) and planar PnP.

A planar target in the plane ``Z = 0`` is imaged by the homography ``H ∝ K [r₁ r₂ t]``. Because ``r₁`` and
``r₂`` are orthonormal, each view gives two linear constraints on the image of the absolute conic
``B = K⁻ᵀ K⁻¹``:

    h₁ᵀ B h₂ = 0,      h₁ᵀ B h₁ − h₂ᵀ B h₂ = 0.

With three or more views in general position the six entries of the symmetric ``B`` follow up to scale
(the null vector of the stacked constraints; a zero-skew row is added), and ``K`` from ``B`` in closed
form (Zhang, "A flexible new technique for camera calibration", appendix B). With the principal point
known — fewer views, or the caller fixes it — ``B`` is diagonal after shifting the image origin to the
principal point and the two constraints are linear in ``(1/fx², 1/fy²)``; this is how OpenCV initialises
``calibrateCamera``. Distortion is ignored here; bundle adjustment estimates it afterwards.

The board pose then follows from ``K⁻¹ H ∝ [r₁ r₂ t]``: scale so the rotation columns have unit norm,
complete ``r₃ = r₁ × r₂``, and project onto SO(3) by SVD.
"""

import numpy as np
from jaxtyping import Float


class DegenerateViewsError(ValueError):
    """The views do not determine the intrinsics (too few, or boards parallel to each other)."""


def _v(H, i, j):
    hi, hj = H[:, i], H[:, j]
    return np.array(
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    )


def _pixel_normalisation(width: int, height: int) -> np.ndarray:
    s = 2.0 / (width + height)
    return np.array([[s, 0.0, -s * (width - 1) / 2], [0.0, s, -s * (height - 1) / 2], [0.0, 0.0, 1.0]])


def _intrinsics_full(Hs: np.ndarray) -> np.ndarray | None:
    """Zhang's closed form with zero skew; ``None`` when ``B`` is not a valid conic."""
    rows = []
    for H in Hs:
        H = H / np.linalg.norm(H)
        rows += [_v(H, 0, 1), _v(H, 0, 0) - _v(H, 1, 1)]
    rows.append(np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]))  # zero skew: B12 = 0
    b = np.linalg.svd(np.asarray(rows))[2][-1]
    B11, B12, B22, B13, B23, B33 = b
    den = B11 * B22 - B12 * B12
    if B11 == 0 or den == 0:
        return None
    v0 = (B12 * B13 - B11 * B23) / den
    lam = B33 - (B13 * B13 + v0 * (B12 * B13 - B11 * B23)) / B11
    if lam / B11 <= 0 or lam * B11 / den <= 0:
        return None
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / den)
    u0 = -B13 * alpha * alpha / lam
    return np.array([[alpha, 0.0, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])


def _intrinsics_known_centre(Hs: np.ndarray) -> np.ndarray | None:
    """Focal lengths with the principal point at the origin (OpenCV's initialisation)."""
    rows, rhs = [], []
    for H in Hs:
        H = H / np.linalg.norm(H)
        h1, h2 = H[:, 0], H[:, 1]
        rows += [[h1[0] * h2[0], h1[1] * h2[1]], [h1[0] ** 2 - h2[0] ** 2, h1[1] ** 2 - h2[1] ** 2]]
        rhs += [-h1[2] * h2[2], -(h1[2] ** 2 - h2[2] ** 2)]
    (a, b), *_ = np.linalg.lstsq(np.asarray(rows), np.asarray(rhs), rcond=None)
    if a <= 0 or b <= 0:
        return None
    return np.array([[1 / np.sqrt(a), 0.0, 0.0], [0.0, 1 / np.sqrt(b), 0.0], [0.0, 0.0, 1.0]])


def intrinsics_from_homographies(
    homographies: Float[np.ndarray, "m 3 3"],
    width: int,
    height: int,
    principal_point: tuple[float, float] | None = None,
) -> Float[np.ndarray, "3 3"]:
    """The intrinsic matrix (zero skew) from the board-to-image homographies of several views.

    **Arguments:**
    - ``homographies``: ``(m, 3, 3)``, each mapping board ``(X, Y, 1)`` (metres, ``Z = 0``) to pixels.
    - ``width``, ``height``: image size; used to condition the problem (pixels are shifted to the image
      centre and scaled to about unit range before solving).
    - ``principal_point``: ``(cx, cy)`` if known; otherwise estimated when ``m ≥ 3`` (Zhang), and taken
      as the image centre when fewer views are given or Zhang's conic is not positive definite.

    **Returns:** ``K`` ``(3, 3)``.

    **Raises:** :class:`DegenerateViewsError` when even the focal lengths are undetermined (e.g. every
    board fronto-parallel).
    """
    Hs = np.asarray(homographies, dtype=np.float64)
    N = _pixel_normalisation(width, height)
    K_norm = None
    if principal_point is None and len(Hs) >= 3:
        K_norm = _intrinsics_full(np.einsum("ij,mjk->mik", N, Hs))
    if K_norm is None:
        if principal_point is None:
            principal_point = ((width - 1) / 2, (height - 1) / 2)
        c = N @ np.array([principal_point[0], principal_point[1], 1.0])
        shift = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, 1.0]])
        K_norm = _intrinsics_known_centre(np.einsum("ij,jk,mkl->mil", shift, N, Hs))
        if K_norm is None:
            raise DegenerateViewsError(
                "the board views do not determine the focal length: tilt the board by 20–45° in "
                "different directions between views"
            )
        K_norm[:2, 2] = c[:2]
    return np.linalg.solve(N, K_norm)


def pose_from_homography(
    K: Float[np.ndarray, "3 3"], H: Float[np.ndarray, "*batch 3 3"]
) -> tuple[Float[np.ndarray, "*batch 3 3"], Float[np.ndarray, "*batch 3"]]:
    """``(R, t)`` of ``T_camera_board`` from board-to-image homographies and the intrinsics.

    The board lies in front of the camera (``t_z > 0``); the rotation is the nearest one (SVD) to
    ``[r₁ r₂ r₁×r₂]``. Batched over leading axes of ``H``.
    """
    M = np.linalg.solve(K, np.asarray(H, dtype=np.float64))
    norms = np.linalg.norm(M[..., :, 0], axis=-1) + np.linalg.norm(M[..., :, 1], axis=-1)
    scale = 2.0 / norms * np.where(M[..., 2, 2] < 0, -1.0, 1.0)
    r1, r2, t = (scale[..., None] * M[..., :, j] for j in range(3))
    U, _, Vt = np.linalg.svd(np.stack([r1, r2, np.cross(r1, r2)], axis=-1))
    flip = np.ones(U.shape[:-1])
    flip[..., 2] = np.linalg.det(U @ Vt)
    return (U * flip[..., None, :]) @ Vt, t
