"""The whole ``diffprocam calibrate camera`` command against a plain OpenCV script on the same images.

Method: both are run as fresh processes on the same chessboard images, so each pays what a user pays
for one calibration: interpreter start, imports, reading the images, corner detection and the fit. Ours
is ``diffprocam calibrate camera --images ... --board 9x6 --square 0.025 --out FILE`` (it also writes
the calibration file with standard deviations and per-view detail; with ``JAX_COMPILATION_CACHE_DIR``
set, as ``make bench`` does, its compiled program is a cache load after the first run ever). The
baseline is the script every OpenCV tutorial shows: ``cv2.findChessboardCorners`` and
``cv2.cornerSubPix`` (the same flags, window and criteria as ours) on each image, then
``cv2.calibrateCamera`` with its default flags. The two commands alternate, one untimed run of each
per round first, median of 5 timed runs each (``bench.timing.interleaved_median_ms``); the very first
run of ours is reported apart. ``OPENBLAS_NUM_THREADS=1`` for both.

Images: OpenCV's sample chessboard ``left*.jpg`` (13 views, 640×480, 9×6 inner corners) from the data
folder (``DIFFPROCAM_DATA``, default ``../shared/data``), or, where that folder is absent, 13 views of a
9×6 board drawn here with ``cv2.warpPerspective``.
"""

import json
import os
import pathlib
import shutil
import sys
import tempfile
import time

import cv2
import numpy as np

from .processes import diffprocam_command, run_process
from .timing import interleaved_median_ms

ROOT = pathlib.Path(__file__).resolve().parent.parent

OPENCV_SCRIPT = """\
import glob, json, sys
import cv2
import numpy as np

paths = sorted(glob.glob(sys.argv[1]))
objp = np.zeros((9 * 6, 3), np.float32)
objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
objects, images, size = [], [], None
for path in paths:
    gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    size = gray.shape[::-1]
    found, corners = cv2.findChessboardCorners(gray, (9, 6), flags=flags)
    if found:
        objects.append(objp)
        images.append(cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria))
rms, K, dist, _, _ = cv2.calibrateCamera(objects, images, size, None, None)
print(json.dumps({"views": len(images), "rms_px": rms, "fx": K[0, 0]}))
"""


def _sample_images(folder: pathlib.Path) -> tuple[str, str]:
    """A glob of the chessboard images and where they came from."""
    data = pathlib.Path(os.environ.get("DIFFPROCAM_DATA", ROOT.parent / "shared" / "data"))
    samples = data / "opencv" / "samples" / "data"
    if sorted(samples.glob("left*.jpg")):
        return str(samples / "left*.jpg"), f"OpenCV's {len(sorted(samples.glob('left*.jpg')))} left*.jpg"
    return _drawn_images(folder), "13 drawn 640x480 views (OpenCV samples not found)"


def _drawn_images(folder: pathlib.Path, n_views: int = 13) -> str:
    """Perspective views of a 9×6-inner-corner chessboard (25 mm squares) seen by a 640×480 camera."""
    ppm, square = 2000, 0.025  # board image pixels per metre; square side
    cells = np.indices((7, 10)).sum(axis=0) % 2  # 10 × 7 squares: 9 × 6 inner corners
    texture = np.kron(1 - cells, np.ones((int(square * ppm),) * 2)).astype(np.uint8) * 255
    texture = cv2.copyMakeBorder(texture, 50, 50, 50, 50, cv2.BORDER_CONSTANT, value=255)
    K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
    centre = np.array([0.125, 0.0875, 0.0])
    rng = np.random.default_rng(0)
    offset = 50 / ppm  # the white border
    A = np.array([[1 / ppm, 0, 0.5 / ppm - offset], [0, 1 / ppm, 0.5 / ppm - offset], [0, 0, 1]])
    for i in range(n_views):
        R = cv2.Rodrigues(rng.uniform(-0.35, 0.35, 3))[0]
        t = np.array([0.0, 0.0, 0.6]) - R @ centre
        H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
        view = cv2.warpPerspective(texture, H, (640, 480), flags=cv2.INTER_AREA, borderValue=255)
        cv2.imwrite(str(folder / f"left{i:02d}.png"), view)
    return str(folder / "left*.png")


def run() -> list[dict]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    folder = pathlib.Path(tempfile.mkdtemp(prefix="bench_calibrate_cli_"))
    try:
        pattern, source = _sample_images(folder)
        (folder / "calibrate_opencv.py").write_text(OPENCV_SCRIPT)
        out = folder / "camera.json"
        ours = [
            *diffprocam_command(),
            *("calibrate", "camera", "--images", pattern, "--board", "9x6", "--square", "0.025"),
            *("--out", str(out), "--json"),
        ]
        theirs = [sys.executable, str(folder / "calibrate_opencv.py"), pattern]

        start = time.perf_counter()
        summary = json.loads(run_process(ours, env))
        first_ms = (time.perf_counter() - start) * 1e3
        baseline = json.loads(run_process(theirs, env))
        times = interleaved_median_ms(
            {"ours": lambda: run_process(ours, env), "opencv": lambda: run_process(theirs, env)},
            rounds=5,
            block=1,
            warmup_s=0.0,
        )
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return [
        {
            "case": f"diffprocam calibrate camera, whole command, {summary['views']} chessboard views",
            "median_ms": times["ours"],
            "baseline": "python script: findChessboardCorners + cornerSubPix + calibrateCamera",
            "baseline_ms": times["opencv"],
            "note": (
                f"{source}; fresh processes; first run {first_ms:.0f} ms; "
                f"rms {summary['rms_px']:.4f} vs cv {baseline['rms_px']:.4f} px over {baseline['views']} views"
            ),
        }
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
