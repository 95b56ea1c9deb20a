"""Projector coordinates of chessboard corners from decoded structured light (Moreno & Taubin, 2012).

A projector cannot see the board, so its "corner detections" are inferred: structured light gives, for
every camera pixel, the projector pixel that lit it (a decoded map). Around each camera corner the board
is a plane, and a plane maps camera pixels to projector pixels by a homography; distortion of either
lens bends that map only slowly, so a *local* homography over a small window of decoded pixels is exact
to well below a pixel. Fitting it by least squares over a few hundred decoded pixels averages away the
integer quantisation of Gray codes (±0.5 px) and the sensor noise; applying it at the sub-pixel camera
corner gives the corner's projector coordinates.

Decoding fails near shadow edges and on dark print, and a wrong bit throws a pixel hundreds of projector
pixels off: the homography is fitted with RANSAC (4-point hypotheses scored by transfer error in
projector pixels), then refitted to its inliers by the normalised DLT. Every corner of every view is
processed at once: fixed-size windows, hypotheses and refits vmapped over corners, one compiled program
per window size (the RANSAC of :mod:`diffprocam.fit._ransac` serves one model at a time; this is the same
algorithm batched, with the DLT design of :func:`diffprocam.fit._linear.homography_design`).
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Bool, Float

from ._linear import homography_design

_CORNER_BUCKET = 64


class ProjectorCorners(NamedTuple):
    """**Fields:** ``uv`` ``(n, 2)``: projector pixel of each corner (NaN where ``ok`` is False);
    ``ok`` ``(n,)``: enough decoded inliers around the corner; ``inliers`` ``(n,)``: inlier count;
    ``decoded`` ``(n,)``: decoded pixels in the window; ``rms_px`` ``(n,)``: transfer RMS of the inliers,
    projector pixels (about 0.3 px for integer Gray codes: the quantisation's 1/√12)."""

    uv: np.ndarray
    ok: np.ndarray
    inliers: np.ndarray
    decoded: np.ndarray
    rms_px: np.ndarray


def _window_offsets(half_window: int) -> np.ndarray:
    k = np.arange(-half_window, half_window + 1)
    du, dv = np.meshgrid(k, k)
    return np.stack([du.ravel(), dv.ravel()], axis=-1)


def _apply(H, p):
    h = jnp.concatenate([p, jnp.ones_like(p[..., :1])], axis=-1) @ H.T
    return h[..., :2] / h[..., 2:3]


def _four_point_homography(src, dst):
    """The exact homography through 4 correspondences with ``H[2, 2] = 1``: an 8×8 linear solve (the
    minimal DLT; batched LU is much cheaper on CPU than the SVD of :func:`homography_core`, and a
    degenerate sample gives non-finite entries, which never score inliers)."""
    x, y, u, v = src[:, 0], src[:, 1], dst[:, 0], dst[:, 1]
    zero, one = jnp.zeros_like(x), jnp.ones_like(x)
    rows_u = jnp.stack([x, y, one, zero, zero, zero, -u * x, -u * y], axis=1)
    rows_v = jnp.stack([zero, zero, zero, x, y, one, -v * x, -v * y], axis=1)
    h = jnp.linalg.solve(jnp.concatenate([rows_u, rows_v]), jnp.concatenate([u, v]))
    return jnp.concatenate([h, jnp.ones(1, h.dtype)]).reshape(3, 3)


def _weighted_dlt(src, dst, w):
    """Normalised-coordinate DLT with per-point weights (0 drops a point): the null vector of the
    weighted design matrix (as :func:`homography_core`), taken as the smallest eigenvector of the 9×9
    ``AᵀA`` — in normalised coordinates and float64 as accurate as the SVD and far cheaper for a few
    hundred rows."""
    A = homography_design(src, dst) * jnp.concatenate([w, w])[:, None]
    return jnp.linalg.eigh(A.T @ A)[1][:, 0].reshape(3, 3)


def _local_homography(corner, pix, dst, valid, key, threshold, hypotheses, refits):
    """One corner: RANSAC + inlier refit in normalised coordinates; returns projector uv and stats."""
    n = pix.shape[0]
    vf = valid.astype(dst.dtype)
    count = jnp.maximum(jnp.sum(vf), 1.0)
    centre_d = (jnp.sum(dst * vf[:, None], axis=0) / count)[None, :]
    spread = jnp.sqrt(jnp.sum(jnp.sum((dst - centre_d) ** 2, axis=1) * vf) / count)
    scale_d = jnp.where(spread > 0, spread, 1.0)
    rel = pix - corner[None, :]
    spread_s = jnp.sqrt(jnp.mean(jnp.sum(rel**2, axis=1)))
    one = jnp.ones((n, 1), dst.dtype)
    src_n = jnp.concatenate([rel / spread_s, one], axis=1)
    dst_n = jnp.concatenate([jnp.where(valid[:, None], (dst - centre_d) / scale_d, 0.0), one], axis=1)
    thr = threshold / scale_d

    # 4 decoded pixels per hypothesis, drawn from the list of valid ones (one sort per corner; a
    # repeated pixel makes a degenerate sample, which scores nothing).
    order = jnp.argsort(~valid)
    pick = jax.random.randint(key, (hypotheses, 4), 0, jnp.maximum(jnp.sum(valid), 1))
    idx = order[pick]
    Hs = jax.vmap(lambda i: _four_point_homography(src_n[i], dst_n[i]))(idx)

    def residuals(H):
        return jnp.linalg.norm(_apply(H, src_n[:, :2]) - dst_n[:, :2], axis=1)

    def inliers_of(H):
        r = residuals(H)
        return valid & (r <= thr)  # NaN residual (degenerate sample) is never an inlier

    counts = jax.vmap(lambda H: jnp.sum(inliers_of(H)))(Hs)
    inl = inliers_of(Hs[jnp.argmax(counts)])
    for _ in range(refits):
        H = _weighted_dlt(src_n, dst_n, inl.astype(dst.dtype))
        inl = inliers_of(H)
    H = _weighted_dlt(src_n, dst_n, inl.astype(dst.dtype))
    r = residuals(H)
    n_in = jnp.sum(inl)
    rms = jnp.sqrt(jnp.sum(jnp.where(inl, r * r, 0.0)) / jnp.maximum(n_in, 1)) * scale_d
    uv = _apply(H, jnp.zeros(2, dst.dtype)) * scale_d + centre_d[0]
    return uv, n_in, jnp.sum(valid), rms


@eqx.filter_jit
def _all_corners(corners, proj_map, valid_map, offsets, key, threshold, hypotheses: int, refits: int):
    h, w = valid_map.shape
    centre = jnp.round(corners).astype(jnp.int32)
    pix_i = centre[:, None, :] + offsets[None, :, :]  # (n, N, 2)
    inside = (pix_i[..., 0] >= 0) & (pix_i[..., 0] < w) & (pix_i[..., 1] >= 0) & (pix_i[..., 1] < h)
    u = jnp.clip(pix_i[..., 0], 0, w - 1)
    v = jnp.clip(pix_i[..., 1], 0, h - 1)
    dst = proj_map[v, u].astype(corners.dtype)
    valid = inside & valid_map[v, u] & jnp.all(jnp.isfinite(dst), axis=-1)
    dst = jnp.where(valid[..., None], dst, 0.0)
    keys = jax.random.split(key, corners.shape[0])
    return jax.vmap(_local_homography, in_axes=(0, 0, 0, 0, 0, None, None, None))(
        corners, pix_i.astype(corners.dtype), dst, valid, keys, threshold, hypotheses, refits
    )


def projector_corners(
    corners: Float[ArrayLike, "n 2"],
    projector_map: Float[ArrayLike, "H W 2"],
    valid: Bool[ArrayLike, "H W"],
    *,
    half_window: int = 12,
    threshold_px: float = 1.5,
    min_inlier_fraction: float = 0.7,
    min_inliers: int = 24,
    hypotheses: int = 32,
    refits: int = 2,
    seed: int = 0,
) -> ProjectorCorners:
    """Projector pixels of camera corners by local homographies over a decoded camera→projector map.

    **Arguments:**
    - ``corners``: ``(n, 2)`` or OpenCV's ``(n, 1, 2)`` sub-pixel corners in the camera image.
    - ``projector_map``: ``(H, W, 2)`` decoded projector ``(u, v)`` of each camera pixel (``img[v, u]``
      indexing, DESIGN §1); integer Gray codes or sub-pixel phase codes alike.
    - ``valid``: ``(H, W)`` where the map holds a decoded value.
    - ``half_window``: the window is ``(2·half_window + 1)²`` camera pixels centred on the corner.
    - ``threshold_px``: RANSAC inlier threshold on the transfer error, projector pixels (Gray codes are
      quantised to ±0.5 px, blur adds a pixel near stripe edges).
    - ``min_inlier_fraction``, ``min_inliers``: a corner is ``ok`` when at least this fraction of the
      decoded pixels in its window, and at least ``min_inliers`` pixels, are inliers (fewer means a
      shadow edge, the board's edge or a decoding failure splits the window). Dark print often fails
      to decode, so the fraction is of the decoded pixels, not of the window.
    - ``hypotheses``: RANSAC 4-point samples per corner (decoded pixels are mostly right, so 32 samples
      hold an all-inlier one with near certainty); ``refits``: inlier re-selection rounds;
      ``seed``: the sampler's seed (results are deterministic in it).

    **Returns:** a :class:`ProjectorCorners`.
    """
    corners = np.asarray(corners, np.float64).reshape(-1, 2)
    projector_map = jnp.asarray(projector_map)
    valid = jnp.asarray(valid, bool)
    if projector_map.shape[:2] != valid.shape or projector_map.shape[-1] != 2:
        raise ValueError(
            f"projector_map {projector_map.shape} and valid {valid.shape}: expected (H, W, 2) and (H, W)"
        )
    n = corners.shape[0]
    if n == 0:
        empty = np.zeros(0)
        return ProjectorCorners(
            np.zeros((0, 2)), empty.astype(bool), empty.astype(int), empty.astype(int), empty
        )
    n_pad = -(-n // _CORNER_BUCKET) * _CORNER_BUCKET
    padded = np.concatenate([corners, np.repeat(corners[:1], n_pad - n, axis=0)])
    offsets = jnp.asarray(_window_offsets(half_window), jnp.int32)
    uv, n_in, n_valid, rms = _all_corners(
        jnp.asarray(padded), projector_map, valid, offsets, jax.random.PRNGKey(seed),
        jnp.asarray(threshold_px, jnp.float64), hypotheses, refits,
    )  # fmt: skip
    uv, n_in, n_valid, rms = (np.asarray(a)[:n] for a in (uv, n_in, n_valid, rms))
    ok = (n_in >= np.maximum(max(8, min_inliers), min_inlier_fraction * n_valid)) & np.all(
        np.isfinite(uv), axis=1
    )
    uv = np.where(ok[:, None], uv, np.nan)
    return ProjectorCorners(uv, ok, n_in.astype(int), n_valid.astype(int), np.where(ok, rms, np.nan))
