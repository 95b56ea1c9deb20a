"""Linear (algebraic) solvers with Hartley normalisation: homography, 3×4 projection, direct matrix.

Every solver here writes the model as a homogeneous linear system ``A m = 0`` in the unknown entries
``m`` and takes the right singular vector of the smallest singular value of ``A``: the ``m`` with
``‖m‖ = 1`` that minimises the *algebraic* error ``‖A m‖``. That error weights points unequally, so on
its own it is a starting point, not the answer: :func:`diffprocam.fit.fit_direct_matrix` and
:func:`diffprocam.fit.fit_homography` refine it on the geometric error in pixels.

The algebraic minimiser depends on the coordinate frame. Hartley's normalisation (*In defense of the
eight-point algorithm*, 1997) moves image points to zero mean and mean distance √2; without it ``A`` mixes
entries of order 1 and of order 10⁶ and the solution is dominated by rounding. The 3-D points of a
projection or direct fit are whitened (zero mean, unit covariance) instead of scaled isotropically: the
direct matrix's points ``q = (x_c·d_c, y_c·d_c, d_c)`` mix pixel·metres with metres, so one common scale
would leave the depth axis at 10⁻³ of the others. Any affine normalisation ``T`` is allowed because the
model transforms covariantly (``M = T₂⁻¹ M' T₃``).

Conventions: pixels as in OpenCV (DESIGN §1); a projection or direct matrix is returned with
``‖M‖_F = 1`` and the sign that makes the third (depth) row positive on the data; a homography with
``H[2, 2] = 1`` when possible (OpenCV's convention), else ``‖H‖_F = 1``.

Degenerate input raises a :class:`FitInputError` subclass that says what to change; nearly degenerate
input gives an :class:`IllConditionedWarning`.
"""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

# Relative thickness (smallest / largest singular value of the centred, axis-standardised points) below
# which points count as collinear or coplanar, and below which a fit is only warned about.
_DEGENERATE_RATIO = 1e-2
_WARN_RATIO = 5e-2
# Depth range (max − min) / median below which the depth axis is undetermined, and warned about.
_DEPTH_RANGE_ERROR = 1e-2
_DEPTH_RANGE_WARN = 5e-2


class FitInputError(ValueError):
    """Input that no fit can use: the message says what is wrong and what to do."""


class ShapeMismatchError(FitInputError):
    """Arrays of the wrong shape, or of different lengths that should correspond."""


class NonFiniteInputError(FitInputError):
    """NaN or infinite coordinates among the correspondences."""


class TooFewPointsError(FitInputError):
    """Fewer correspondences than the model has degrees of freedom."""


class CollinearPointsError(FitInputError):
    """Image points on (or within noise of) one line: a homography or affine map is undetermined."""


class CoplanarPointsError(FitInputError):
    """3-D points on one plane: a 3×4 projection or direct matrix is undetermined (a 1-D family fits)."""


class InsufficientDepthRangeError(FitInputError):
    """All depths (nearly) equal: the depth dependence of the direct matrix is undetermined."""


class IllConditionedWarning(UserWarning):
    """The data determine the model only weakly (nearly coplanar points, small depth range, …)."""


# ---------------------------------------------------------------------------------------------------
# Input validation


def as_points(x: ArrayLike, dim: int, name: str) -> np.ndarray:
    """``x`` as a float64 ``(n, dim)`` array; accepts OpenCV's ``(n, 1, dim)``.

    **Raises:** :class:`ShapeMismatchError` for another shape, :class:`NonFiniteInputError` for NaN/inf,
    ``RuntimeError`` when JAX runs in float32 (every fit starts here, and float32 loses the digits a
    DLT needs).
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError("fitting needs float64: call jax.config.update('jax_enable_x64', True) first")
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 3 and a.shape[1] == 1:
        a = a[:, 0, :]
    if a.ndim != 2 or a.shape[1] != dim:
        raise ShapeMismatchError(f"{name}: expected an (n, {dim}) array of points, got shape {a.shape}")
    bad = ~np.all(np.isfinite(a), axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)
        raise NonFiniteInputError(
            f"{name}: {rows.size} point(s) with NaN or infinite coordinates (first at index {rows[0]}); "
            "drop them before fitting"
        )
    return a


def as_depths(d: ArrayLike, n: int, name: str = "depth") -> np.ndarray:
    """``d`` as a float64 ``(n,)`` array of positive, finite z-depths in metres."""
    a = np.asarray(d, dtype=np.float64)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.shape != (n,):
        raise ShapeMismatchError(f"{name}: expected shape ({n},) to match the pixels, got {a.shape}")
    bad = ~np.isfinite(a) | (a <= 0)
    if bad.any():
        rows = np.flatnonzero(bad)
        raise NonFiniteInputError(
            f"{name}: {rows.size} depth(s) that are 0, negative, NaN or infinite (first at index {rows[0]}, "
            f"value {a[rows[0]]}); these mean 'no measurement': drop those correspondences"
        )
    return a


def require_same_length(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape[0] != b.shape[0]:
        raise ShapeMismatchError(
            f"{names}: expected the same number of points, got {a.shape[0]} and {b.shape[0]}"
        )


def require_count(n: int, minimum: int, what: str) -> None:
    if n < minimum:
        raise TooFewPointsError(f"{what} needs at least {minimum} correspondences, got {n}")


def thickness_ratio(points: np.ndarray) -> float:
    """Smallest over largest singular value of the centred points after standardising each axis.

    0 for points on a line (2-D) or a plane (3-D), about 1 for a well spread cloud. Standardising first
    makes the ratio independent of each axis' units.
    """
    centred = points - points.mean(axis=0)
    std = centred.std(axis=0)
    scale = np.where(std > 0, std, 1.0)
    s = np.linalg.svd(centred / scale, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


def check_not_collinear(points: np.ndarray, name: str) -> None:
    """Raise :class:`CollinearPointsError` if the 2-D ``points`` lie on a line (or all coincide)."""
    ratio = thickness_ratio(points)
    if ratio < _DEGENERATE_RATIO:
        raise CollinearPointsError(
            f"{name}: the points lie on a line (thickness {ratio:.1e} of their extent); "
            "spread them over the image in both directions"
        )
    if ratio < _WARN_RATIO:
        warnings.warn(
            f"{name}: the points are nearly collinear (thickness {ratio:.1e} of their extent); the fit is "
            "poorly determined across that line",
            IllConditionedWarning,
            stacklevel=3,
        )


def check_not_coplanar(points: np.ndarray, name: str) -> None:
    """Raise :class:`CoplanarPointsError` if the 3-D ``points`` lie on a plane."""
    ratio = thickness_ratio(points)
    if ratio < _DEGENERATE_RATIO:
        raise CoplanarPointsError(
            f"{name}: the points lie on a plane (thickness {ratio:.1e} of their extent), so a 3x4 matrix is "
            "undetermined: move the board/scene to at least two depths or use a homography"
        )
    if ratio < _WARN_RATIO:
        warnings.warn(
            f"{name}: the points are nearly coplanar (thickness {ratio:.1e} of their extent); the matrix is "
            "poorly determined off that plane: add points at other depths",
            IllConditionedWarning,
            stacklevel=3,
        )


def check_depth_range(depth: np.ndarray) -> None:
    """Raise :class:`InsufficientDepthRangeError` if the depths barely vary; warn if they vary little."""
    median = float(np.median(depth))
    span = float(depth.max() - depth.min())
    if span < _DEPTH_RANGE_ERROR * median:
        raise InsufficientDepthRangeError(
            f"depth: all depths lie within {span:.4f} m of each other (median {median:.3f} m), so the "
            "depth dependence is undetermined: place the board/scene at two or more depths at least "
            f"{_DEPTH_RANGE_WARN * median:.2f} m apart, or fit the affine model"
        )
    if span < _DEPTH_RANGE_WARN * median:
        warnings.warn(
            f"depth: the depth range is only {span:.3f} m at a median of {median:.3f} m; the matrix will "
            "extrapolate poorly to other depths",
            IllConditionedWarning,
            stacklevel=3,
        )


# ---------------------------------------------------------------------------------------------------
# Normalisation


def hartley_normalization(points: Float[ArrayLike, "n 2"]) -> np.ndarray:
    """Hartley's similarity ``T`` (3×3) moving 2-D points to zero mean and mean distance √2."""
    points = np.asarray(points, dtype=np.float64)
    centroid = points.mean(axis=0)
    mean_dist = np.mean(np.linalg.norm(points - centroid, axis=1))
    s = np.sqrt(2.0) / mean_dist if mean_dist > 0 else 1.0
    return np.array([[s, 0.0, -s * centroid[0]], [0.0, s, -s * centroid[1]], [0.0, 0.0, 1.0]])


def whitening_normalization(points: Float[ArrayLike, "n 3"]) -> np.ndarray:
    """Affine ``T`` (4×4) moving 3-D points to zero mean and identity covariance (PCA whitening).

    Singular directions (coplanar points) are scaled as the largest one; callers check coplanarity first.
    """
    points = np.asarray(points, dtype=np.float64)
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, s, vt = np.linalg.svd(centred / np.sqrt(points.shape[0]), full_matrices=False)
    s = np.where(s > s[0] * 1e-12, s, s[0]) if s[0] > 0 else np.ones_like(s)
    A = (vt.T / s).T  # rows: principal axes divided by their standard deviation
    T = np.eye(4)
    T[:3, :3] = A
    T[:3, 3] = -A @ centroid
    return T


def apply_homogeneous(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Homogeneous coordinates of ``T`` applied to Cartesian ``points``: ``(n, k) → (n, k + 1)``."""
    return np.concatenate([points, np.ones((points.shape[0], 1))], axis=1) @ T.T


def direct_points(uv_c: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The direct matrix's 3-D points ``q = (x_c·d_c, y_c·d_c, d_c)``, shape ``(n, 3)``."""
    return np.concatenate([uv_c * depth[:, None], depth[:, None]], axis=1)


# ---------------------------------------------------------------------------------------------------
# Cores: normalised coordinates in, normalised model out. Pure JAX so RANSAC can vmap them.


def _null_vector(A: Float[Array, "r c"]) -> Float[Array, " c"]:
    # Pad to at least as many rows as columns so the last right singular vector exists for minimal sets.
    rows, cols = A.shape
    if rows < cols:
        A = jnp.concatenate([A, jnp.zeros((cols - rows, cols), A.dtype)], axis=0)
    _, _, vt = jnp.linalg.svd(A, full_matrices=False)
    return vt[-1]


def homography_design(src: Float[Array, "n 3"], dst: Float[Array, "n 3"]) -> Float[Array, "2n 9"]:
    """DLT rows of ``dst × (H src) = 0`` (two per point) for homogeneous ``src``, ``dst`` (last entry 1)."""
    zeros = jnp.zeros_like(src)
    r1 = jnp.concatenate([zeros, -src, dst[:, 1:2] * src], axis=1)
    r2 = jnp.concatenate([src, zeros, -dst[:, 0:1] * src], axis=1)
    return jnp.concatenate([r1, r2], axis=0)


def projection_design(X: Float[Array, "n 4"], uv: Float[Array, "n 3"]) -> Float[Array, "2n 12"]:
    """DLT rows of ``u (m₃·X) = m₁·X`` and ``v (m₃·X) = m₂·X`` for homogeneous ``X``, ``uv``."""
    zeros = jnp.zeros_like(X)
    r1 = jnp.concatenate([X, zeros, -uv[:, 0:1] * X], axis=1)
    r2 = jnp.concatenate([zeros, X, -uv[:, 1:2] * X], axis=1)
    return jnp.concatenate([r1, r2], axis=0)


def homography_core(src: Float[Array, "n 3"], dst: Float[Array, "n 3"]) -> Float[Array, "3 3"]:
    """Homography (unit Frobenius norm, sign arbitrary) from normalised homogeneous points."""
    return _null_vector(homography_design(src, dst)).reshape(3, 3)


def projection_core(X: Float[Array, "n 4"], uv: Float[Array, "n 3"]) -> Float[Array, "3 4"]:
    """3×4 matrix (unit Frobenius norm, sign arbitrary) from normalised homogeneous points."""
    return _null_vector(projection_design(X, uv)).reshape(3, 4)


def affine_core(src: Float[Array, "n 3"], dst: Float[Array, "n 3"]) -> Float[Array, "3 3"]:
    """Least-squares affine map ``dst ≈ A src`` as a 3×3 matrix with last row ``(0, 0, 1)``.

    Normal equations: the points are normalised, so ``srcᵀ src`` is well conditioned, and a 3×3 solve
    compiles and vmaps far more cheaply than a general least-squares solver.
    """
    top = jnp.linalg.solve(src.T @ src, src.T @ dst[:, :2]).T
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 1.0]], dtype=top.dtype)], axis=0)


def transfer_residual(
    P: Float[Array, "3 k"], src: Float[Array, "n k"], dst: Float[Array, "n 3"]
) -> Float[Array, " n"]:
    """``|π(P src) − dst|`` for homogeneous ``src`` and ``dst`` (last entry 1), in ``dst``'s units."""
    h = src @ P.T
    return jnp.linalg.norm(h[:, :2] / h[:, 2:3] - dst[:, :2], axis=1)


# ---------------------------------------------------------------------------------------------------
# Public solvers


def normalize_projection(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Scale a 3×4 ``P`` to ``‖P‖_F = 1`` with the sign giving positive depth ``P₃·[X, 1]`` at most of
    the 3-D points ``X`` ``(n, 3)`` (the convention of DESIGN §1 for stored matrices)."""
    P = P / np.linalg.norm(P)
    depth = apply_homogeneous(np.eye(4), X) @ P[2]
    return -P if np.median(depth) < 0 else P


def normalize_homography(H: np.ndarray) -> np.ndarray:
    """``H / H[2, 2]`` (OpenCV's convention), or ``H / ‖H‖_F`` when ``H[2, 2]`` vanishes."""
    if abs(H[2, 2]) > 1e-12 * np.linalg.norm(H):
        return H / H[2, 2]
    return H / np.linalg.norm(H)


def normalized_homography_points(src, dst):
    """Validated ``src``, ``dst`` ``(n, 2)`` and their Hartley normalisations ``T1``, ``T2`` ``(3, 3)``.

    **Raises:** as :func:`homography_dlt`.
    """
    src = as_points(src, 2, "src")
    dst = as_points(dst, 2, "dst")
    require_same_length(src, dst, "src, dst")
    require_count(src.shape[0], 4, "a homography")
    check_not_collinear(src, "src")
    check_not_collinear(dst, "dst")
    return src, dst, hartley_normalization(src), hartley_normalization(dst)


def homography_dlt(src: Float[ArrayLike, "n 2"], dst: Float[ArrayLike, "n 2"]) -> np.ndarray:
    """The normalised DLT homography ``H`` with ``dst ~ H src`` (Hartley & Zisserman, alg. 4.2).

    **Arguments:** ``src``, ``dst``: ``(n, 2)`` (or OpenCV's ``(n, 1, 2)``) pixel coordinates, ``n ≥ 4``.

    **Returns:** ``H`` (3×3), ``H[2, 2] = 1`` unless that entry vanishes (then ``‖H‖_F = 1``). On
    noise-free data it is exact; on noisy data it minimises the algebraic, not the geometric, error.

    **Raises:** :class:`ShapeMismatchError`, :class:`NonFiniteInputError`, :class:`TooFewPointsError`,
    :class:`CollinearPointsError`.
    """
    src, dst, T1, T2 = normalized_homography_points(src, dst)
    Hn = np.asarray(
        homography_core(jnp.asarray(apply_homogeneous(T1, src)), jnp.asarray(apply_homogeneous(T2, dst)))
    )
    return normalize_homography(np.linalg.solve(T2, Hn @ T1))


def projection_dlt(points: Float[ArrayLike, "n 3"], uv: Float[ArrayLike, "n 2"]) -> np.ndarray:
    """The normalised DLT 3×4 matrix ``P`` with ``uv ~ P [X, 1]`` (Hartley & Zisserman, alg. 7.1).

    **Arguments:** ``points``: ``(n, 3)`` 3-D points; ``uv``: ``(n, 2)`` pixels; ``n ≥ 6``.

    **Returns:** ``P`` (3×4), ``‖P‖_F = 1``, sign giving positive depth. Exact on noise-free data.

    **Raises:** as :func:`homography_dlt`, and :class:`CoplanarPointsError` for points on one plane
    (then a one-parameter family of matrices fits equally well).
    """
    X = as_points(points, 3, "points")
    uv = as_points(uv, 2, "uv")
    require_same_length(X, uv, "points, uv")
    require_count(X.shape[0], 6, "a 3x4 projection matrix")
    check_not_coplanar(X, "points")
    return _projection_dlt_checked(X, uv)


def _projection_dlt_checked(X: np.ndarray, uv: np.ndarray) -> np.ndarray:
    T3, T2 = whitening_normalization(X), hartley_normalization(uv)
    Xn, un = jnp.asarray(apply_homogeneous(T3, X)), jnp.asarray(apply_homogeneous(T2, uv))
    A = np.asarray(projection_design(Xn, un))
    s = np.linalg.svd(A, compute_uv=False)
    if s.size < 12 or s[-2] < 1e-10 * s[0]:
        raise CoplanarPointsError(
            "the design matrix has more than one null direction: the points are in a degenerate "
            "configuration (a plane, a line or a twisted cubic through the centre): move the board/scene "
            "to at least two depths"
        )
    Pn = np.asarray(projection_core(Xn, un))
    return normalize_projection(np.linalg.solve(T2, Pn @ T3), X)


def direct_matrix_dlt(
    uv_c: Float[ArrayLike, "n 2"],
    depth: Float[ArrayLike, " n"],
    uv_p: Float[ArrayLike, "n 2"],
    *,
    normalize: bool = True,
) -> np.ndarray:
    """The Kinect report's direct matrix ``M`` by normalised DLT (its §4.3.2, with Hartley normalisation).

    ``M`` (3×4) maps ``q = [x_c·d_c, y_c·d_c, d_c, 1]`` to the homogeneous projector pixel: with
    ``(a, b, c) = M q``, ``(x_p, y_p) = (a/c, b/c)``. Because ``q`` is the camera intrinsics applied to
    the 3-D point, ``M`` is an ordinary projection matrix in ``q``-space, found with the rows
    ``M₁·q − x_p M₃·q = 0``, ``M₂·q − y_p M₃·q = 0``.

    **Arguments:** ``uv_c``: ``(n, 2)`` depth-camera pixels; ``depth``: ``(n,)`` z-depths in metres
    (positive, finite); ``uv_p``: ``(n, 2)`` projector pixels; ``n ≥ 6``; ``normalize``: ``False``
    solves in raw pixel/metre coordinates exactly as the report does (kept to reproduce its numbers:
    the depth column is then 10³ smaller than the others and the fit is markedly worse).

    **Returns:** ``M`` (3×4), ``‖M‖_F = 1``, sign making projector depth ``M₃·q`` positive.

    **Raises:** as :func:`projection_dlt`, and :class:`InsufficientDepthRangeError` when all depths are
    (nearly) equal.
    """
    uv_c = as_points(uv_c, 2, "uv_c")
    uv_p = as_points(uv_p, 2, "uv_p")
    require_same_length(uv_c, uv_p, "uv_c, uv_p")
    depth = as_depths(depth, uv_c.shape[0])
    require_count(uv_c.shape[0], 6, "a direct depth->projector matrix")
    check_depth_range(depth)
    q = direct_points(uv_c, depth)
    check_not_coplanar(q, "camera points (x_c*d_c, y_c*d_c, d_c)")
    if not normalize:
        M = np.asarray(
            projection_core(
                jnp.asarray(apply_homogeneous(np.eye(4), q)), jnp.asarray(apply_homogeneous(np.eye(3), uv_p))
            )
        )
        return normalize_projection(M, q)
    return _projection_dlt_checked(q, uv_p)


def projection_two_subset(
    points: Float[ArrayLike, "n 3"], uv: Float[ArrayLike, "n 2"], n1: int | None = None
) -> np.ndarray:
    """Leung et al.'s two-subset linear fit of a 3×4 matrix (projected-touch paper, §2.1, eqs. (2)–(3)).

    The correspondences are split into a first subset of ``n1 ≥ 8`` and a second of ``n2 = n − n1 ≥ 4``.
    Equation (2), ``v (m₁·X) − u (m₂·X) = 0``, involves only the first two rows: their 8 entries are the
    null vector of the ``n1 × 8`` system (SVD). With ``m₁`` known, equation (3),
    ``u (m₃·X) = m₁·X``, is linear and inhomogeneous in the third row: least squares on the second
    subset. Both equations hold in any affine frame, so they are solved in normalised coordinates.
    It uses each point for only one of its two constraints, so it is noisier than :func:`projection_dlt`;
    it is here as the paper's baseline.

    **Arguments:** ``points`` ``(n, 3)``, ``uv`` ``(n, 2)``; ``n1``: size of the first subset (the first
    ``n1`` correspondences); default ``n // 2`` clipped to ``[8, n − 4]``.

    **Returns:** ``P`` (3×4), ``‖P‖_F = 1``, positive depth.
    """
    X = as_points(points, 3, "points")
    uv = as_points(uv, 2, "uv")
    require_same_length(X, uv, "points, uv")
    n = X.shape[0]
    require_count(n, 12, "the two-subset fit (n1 >= 8 plus n2 >= 4)")
    n1 = min(max(n // 2, 8), n - 4) if n1 is None else int(n1)
    if n1 < 8 or n - n1 < 4:
        raise TooFewPointsError(
            f"the two-subset fit needs n1 >= 8 and n2 = n - n1 >= 4, got n1={n1}, n2={n - n1}"
        )
    check_not_coplanar(X, "points")
    T3, T2 = whitening_normalization(X), hartley_normalization(uv)
    Xn, un = apply_homogeneous(T3, X), apply_homogeneous(T2, uv)
    X1, u1 = Xn[:n1], un[:n1]
    A2 = np.concatenate([u1[:, 1:2] * X1, -u1[:, 0:1] * X1], axis=1)  # eq. (2) on (m1, m2)
    m12 = np.linalg.svd(A2)[2][-1]
    m1, m2 = m12[:4], m12[4:]
    X2, u2 = Xn[n1:], un[n1:]
    m3 = np.linalg.lstsq(u2[:, 0:1] * X2, X2 @ m1, rcond=None)[0]  # eq. (3) on m3
    Pn = np.stack([m1, m2, m3])
    return normalize_projection(np.linalg.solve(T2, Pn @ T3), X)


def direct_matrix_two_subset(
    uv_c: Float[ArrayLike, "n 2"],
    depth: Float[ArrayLike, " n"],
    uv_p: Float[ArrayLike, "n 2"],
    n1: int | None = None,
) -> np.ndarray:
    """:func:`projection_two_subset` on the direct matrix's points ``q = (x_c·d_c, y_c·d_c, d_c)``."""
    uv_c = as_points(uv_c, 2, "uv_c")
    depth = as_depths(depth, uv_c.shape[0])
    check_depth_range(depth)
    return projection_two_subset(direct_points(uv_c, depth), uv_p, n1=n1)


def affine_direct_matrix(uv_c: Float[ArrayLike, "n 2"], uv_p: Float[ArrayLike, "n 2"]) -> np.ndarray:
    """The report's baseline: an affine map camera pixel → projector pixel that ignores depth.

    Least squares (which here is the geometric error in projector pixels: the model is linear). Written
    as a direct matrix ``[[a, b, t_x, 0], [c, d, t_y, 0], [0, 0, 1, 0]]`` scaled to ``‖M‖_F = 1``, so that
    ``M q = d_c (x_p, y_p, 1)`` and everything that consumes a direct matrix consumes it.

    **Arguments:** ``uv_c``, ``uv_p``: ``(n, 2)`` pixels, ``n ≥ 3``, not collinear.
    """
    uv_c = as_points(uv_c, 2, "uv_c")
    uv_p = as_points(uv_p, 2, "uv_p")
    require_same_length(uv_c, uv_p, "uv_c, uv_p")
    require_count(uv_c.shape[0], 3, "an affine map")
    check_not_collinear(uv_c, "uv_c")
    T1, T2 = hartley_normalization(uv_c), hartley_normalization(uv_p)
    An = np.asarray(
        affine_core(jnp.asarray(apply_homogeneous(T1, uv_c)), jnp.asarray(apply_homogeneous(T2, uv_p)))
    )
    return affine_to_direct(np.linalg.solve(T2, An @ T1))


def affine_to_direct(A: Float[ArrayLike, "3 3"]) -> np.ndarray:
    """The direct matrix (‖M‖_F = 1) of a 3×3 affine pixel map with last row ``(0, 0, 1)``."""
    A = np.asarray(A, dtype=np.float64)
    M = np.zeros((3, 4))
    M[:, :3] = A / A[2, 2]
    return M / np.linalg.norm(M)


def projection_residuals(P: Float[ArrayLike, "3 4"], points: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Reprojection error ``|π(P [X, 1]) − uv|`` in pixels, shape ``(n,)``."""
    h = apply_homogeneous(np.eye(4), points) @ np.asarray(P).T
    return np.linalg.norm(h[:, :2] / h[:, 2:3] - uv, axis=1)
