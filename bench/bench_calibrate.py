"""Camera calibration: ``diffprocam.fit.calibrate_camera`` against ``cv2.calibrateCamera``.

Method: synthetic views of a 9×6 chessboard (25 mm squares) seen by a known 640×480 camera with
5-coefficient distortion, board poses drawn at random (0.3–0.7 m, tilts up to ±35°), Gaussian corner
noise of 0.2 px; the same corners go to both solvers. Each fit is timed from corners to result
(initialisation included for both) after one warm-up call, median of 7; OpenCV uses its default
criteria (30 iterations, ε = DBL_EPSILON) and flags. The first call of each view-count bucket is the
compile time; with ``JAX_COMPILATION_CACHE_DIR`` set it is a cache load after the first run ever.
"""

import time

import cv2
import numpy as np

from diffprocam.fit import calibrate_camera  # noqa: E402

from .timing import median_ms  # noqa: E402

TRUE_K = np.array([[520.0, 0.0, 322.0], [0.0, 518.0, 243.0], [0.0, 0.0, 1.0]])
TRUE_DIST = np.array([-0.28, 0.11, 0.0012, -0.0007, -0.03])
IMAGE_SIZE = (640, 480)


def board_points(cols: int = 9, rows: int = 6, square: float = 0.025) -> np.ndarray:
    """Inner corners of a chessboard in its own frame (``Z = 0``), OpenCV's order, metres."""
    k = np.arange(cols * rows)
    return np.stack([(k % cols) * square, (k // cols) * square, np.zeros(len(k))], axis=1)


def synthetic_views(n_views: int, noise_px: float = 0.2, seed: int = 0, K=TRUE_K, dist=TRUE_DIST):
    """``(image_points, object_points)`` of ``n_views`` random board poses fully inside the image."""
    rng = np.random.default_rng(seed)
    board = board_points()
    images, objects = [], []
    while len(images) < n_views:
        rvec = rng.uniform(-0.6, 0.6, 3) * np.array([1.0, 1.0, 0.5])
        tvec = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.06, 0.06), rng.uniform(0.3, 0.7)])
        t = tvec - cv2.Rodrigues(rvec)[0] @ board.mean(axis=0)  # board centre at tvec
        uv = cv2.projectPoints(board, rvec, t, K, dist)[0].reshape(-1, 2)
        if np.any(uv < 5) or np.any(uv[:, 0] > IMAGE_SIZE[0] - 6) or np.any(uv[:, 1] > IMAGE_SIZE[1] - 6):
            continue
        images.append(uv + rng.normal(0.0, noise_px, uv.shape))
        objects.append(board)
    return images, objects


def run() -> list[dict]:
    rows = []
    for n_views in (10, 40, 100):
        images, objects = synthetic_views(n_views, seed=n_views)
        start = time.perf_counter()
        result = calibrate_camera(images, objects, IMAGE_SIZE)
        compile_ms = (time.perf_counter() - start) * 1e3
        cv_obj = [o.astype(np.float32) for o in objects]
        cv_img = [i.astype(np.float32) for i in images]
        cv_rms, cv_K, *_ = cv2.calibrateCamera(cv_obj, cv_img, IMAGE_SIZE, None, None)
        ours = median_ms(lambda images=images, objects=objects: calibrate_camera(images, objects, IMAGE_SIZE))
        theirs = median_ms(
            lambda cv_obj=cv_obj, cv_img=cv_img: cv2.calibrateCamera(cv_obj, cv_img, IMAGE_SIZE, None, None)
        )
        rows.append(
            {
                "case": f"calibrate_camera {n_views} views",
                "median_ms": ours,
                "baseline": "cv2.calibrateCamera",
                "baseline_ms": theirs,
                "note": (
                    f"first call (compile or cache load) {compile_ms:.0f} ms; {int(result.solver.iterations)} steps; "
                    f"rms {result.rms:.4f} vs cv {cv_rms:.4f} px; fx err {float(result.camera.fx) - TRUE_K[0, 0]:+.3f} "
                    f"vs cv {cv_K[0, 0] - TRUE_K[0, 0]:+.3f} px"
                ),
            }
        )
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
