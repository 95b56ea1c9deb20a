"""Homography and direct-matrix fits: ``fit_homography`` against ``cv2.findHomography``; ``fit_direct_matrix``.

Method: homographies from 200 random correspondences in a 640×480 image (0.3 px noise; with RANSAC 30 %
gross outliers ≥ 30 px), the same arrays to both, OpenCV's defaults (threshold 3 px, confidence 0.995,
2000 iterations). Direct matrix: the Kinect-like rig of ``tests/direct_rig.py`` (400 correspondences,
10 % outliers), no OpenCV equivalent. Median of 7 after one warm-up; the warm-up (compile, or a cache
load with ``JAX_COMPILATION_CACHE_DIR``) is reported in the note.
"""

import time

import cv2
import numpy as np

from diffprocam.fit import fit_direct_matrix, fit_homography  # noqa: E402

from .timing import median_ms  # noqa: E402


def _homography_data(n=200, outliers=0.0, seed=0):
    rng = np.random.default_rng(seed)
    H = np.array([[0.9, -0.1, 40.0], [0.05, 1.1, -20.0], [2e-4, 1e-4, 1.0]])
    src = rng.uniform([0, 0], [640, 480], (n, 2))
    h = np.c_[src, np.ones(n)] @ H.T
    dst = h[:, :2] / h[:, 2:] + rng.normal(0, 0.3, (n, 2))
    out = rng.random(n) < outliers
    dst[out] += rng.uniform(30, 300, (out.sum(), 2))
    return src, dst


def _first_call_s(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def run() -> list[dict]:
    rows = []
    for method, cv_method, outliers in (("lsq", 0, 0.0), ("ransac", cv2.RANSAC, 0.3)):
        src, dst = _homography_data(outliers=outliers)
        ours = lambda src=src, dst=dst, method=method: fit_homography(src, dst, method=method)  # noqa: E731
        first = _first_call_s(ours)
        rows.append(
            {
                "case": f"homography {method}, 200 points",
                "median_ms": median_ms(ours),
                "baseline": f"cv2.findHomography({'RANSAC' if cv_method else 0})",
                "baseline_ms": median_ms(lambda s=src, d=dst, m=cv_method: cv2.findHomography(s, d, m, 3.0)),
                "note": f"first call {first:.1f} s",
            }
        )
    from tests.direct_rig import sample

    c = sample(400, seed=0)
    for model in ("direct", "direct+distortion"):
        fit = lambda model=model: fit_direct_matrix(c.uv_c, c.depth, c.uv_p, (1280, 800), model=model)  # noqa: E731
        first = _first_call_s(fit)
        rows.append(
            {
                "case": f"fit_direct_matrix {model}, 400 points, 10 % outliers",
                "median_ms": median_ms(fit),
                "baseline": "",
                "baseline_ms": None,
                "note": f"RANSAC + LM; first call {first:.1f} s",
            }
        )
    return rows
