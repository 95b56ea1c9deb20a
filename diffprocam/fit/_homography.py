"""Homographies as ``cv2.findHomography`` fits them: normalised DLT (optionally in RANSAC), then LM.

OpenCV's ``findHomography`` with ``method=0`` is not the bare DLT: it refines the DLT on the transfer
error ``Σ |π(H src) − dst|²`` with Levenberg–Marquardt; with ``cv2.RANSAC`` it first selects the inliers
(``|π(H src) − dst| ≤ threshold``) and refines on them. :func:`fit_homography` does the same, so its
results can be compared with OpenCV's to tight tolerance. The bare linear solver is
:func:`diffprocam.fit.homography_dlt`.
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._linear import (
    apply_homogeneous,
    homography_core,
    normalize_homography,
    normalized_homography_points,
    transfer_residual,
)
from ._ransac import ransac
from ._refine import refine_least_squares

METHODS = ("lsq", "ransac")


class HomographyFit(NamedTuple):
    """**Fields:** ``H`` (3×3, ``H[2, 2] = 1``); ``inliers`` ``(n,)`` bool (all True for ``lsq``);
    ``rms_px``: transfer-error RMS over the inliers; ``iterations``: RANSAC hypotheses (0 for ``lsq``)."""

    H: np.ndarray
    inliers: np.ndarray
    rms_px: float
    iterations: int


def _minimal(src, dst):
    return homography_core(src, dst)


def _homography_residual(y, observations, const):
    src, dst = observations
    H = const[:9].reshape(3, 3) @ y.reshape(3, 3) @ const[9:].reshape(3, 3)
    h = jnp.concatenate([src, jnp.ones_like(src[:, :1])], axis=1) @ H.T
    return h[:, :2] / h[:, 2:3] - dst


def fit_homography(
    src: Float[ArrayLike, "n 2"],
    dst: Float[ArrayLike, "n 2"],
    *,
    method: str = "lsq",
    threshold_px: float = 3.0,
    confidence: float = 0.995,
    max_iterations: int = 2000,
    seed: int = 0,
    refine: bool = True,
) -> HomographyFit:
    """Fit ``dst ~ H src`` like ``cv2.findHomography`` (same defaults for RANSAC).

    **Arguments:** ``src``, ``dst``: ``(n, 2)`` or ``(n, 1, 2)`` pixels, ``n ≥ 4``; ``method``: ``"lsq"``
    (all points, OpenCV's ``0``) or ``"ransac"``; ``threshold_px``: RANSAC's reprojection threshold;
    ``confidence``, ``max_iterations``, ``seed``: RANSAC's stop and sampler; ``refine``: LM on the
    transfer error after the linear fit.

    **Returns:** a :class:`HomographyFit`.

    **Raises:** :class:`~diffprocam.fit.FitInputError` subclasses for bad input (collinear
    points, too few, NaN, shapes); :class:`~diffprocam.fit.RansacFailedError`.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    src, dst, T1, T2 = normalized_homography_points(src, dst)
    data = (jnp.asarray(apply_homogeneous(T1, src)), jnp.asarray(apply_homogeneous(T2, dst)))
    if method == "ransac":
        found = ransac(
            _minimal, transfer_residual, data, 4, threshold_px * T2[0, 0], refit=homography_core,
            confidence=confidence, max_iterations=max_iterations, seed=seed,
        )  # fmt: skip
        Hn, inliers, iterations = np.asarray(found.model), found.inliers, found.iterations
    else:
        Hn, inliers, iterations = np.asarray(homography_core(*data)), np.ones(src.shape[0], bool), 0
    Hn = Hn / np.linalg.norm(Hn)
    if refine and inliers.sum() > 4:
        free = np.ones(9)
        free[int(np.argmax(np.abs(Hn)))] = 0.0  # H is defined up to scale: hold its largest entry
        const = np.concatenate([np.linalg.inv(T2).ravel(), T1.ravel()])
        solution = refine_least_squares(
            _homography_residual, (src[inliers], dst[inliers]), const, Hn.ravel(), free=free
        )
        Hn = solution.y.reshape(3, 3)
    H = normalize_homography(np.linalg.solve(T2, Hn @ T1))
    h = apply_homogeneous(H, src)
    errors = np.linalg.norm(h[:, :2] / h[:, 2:3] - dst, axis=1)
    return HomographyFit(H, inliers, float(np.sqrt(np.mean(errors[inliers] ** 2))), int(iterations))
