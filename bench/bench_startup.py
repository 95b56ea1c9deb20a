"""Start-up and first run of the command line: ``--help``, ``info``, and ``warp`` on a fresh install.

Method: every case is a fresh process, timed from start to exit, as a user pays for it.
``diffprocam --help`` and ``diffprocam info rig.json`` (the simulator's Kinect-v2-like rig, 512×424 depth
camera + 1280×800 projector) are the median of 7 runs after one untimed run. ``diffprocam warp`` of one
512×424 depth frame into the 1280×800 projector is timed twice over: *first run*, as after a fresh clone
or install, with empty compilation caches (``JAX_COMPILATION_CACHE_DIR`` and ``NUMBA_CACHE_DIR`` set to
new empty folders for every run: XLA compiles the mapping, numba the rasteriser), median of
``DIFFPROCAM_BENCH_FIRST_RUNS`` runs (default 3; each takes about a minute); *later runs*, with
those caches filled, median of 7; and *first run after* ``make install``, which compiles the rasteriser
(:func:`diffprocam.render.compile_warp`, untimed here): numba's cache filled that way, XLA's empty, median
of ``DIFFPROCAM_BENCH_FIRST_RUNS``. ``OPENBLAS_NUM_THREADS=1`` for all. The baseline column is
``python -c pass``, the interpreter's own start-up, measured in the same run.
"""

import os
import pathlib
import shutil
import statistics
import sys
import tempfile
import time

import cv2
import numpy as np

from .processes import diffprocam_command, run_process
from .timing import median_ms

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _inputs(folder: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path, pathlib.Path]:
    """rig.json (the simulator's RGB-D rig), a depth PNG (a wall at 1.8 m with a ball) and a content
    image, both of the depth camera's size."""
    from diffprocam.io import Calibration, save
    from diffprocam.sim import default_rgbd_rig

    rig = default_rgbd_rig().procam
    save(Calibration.from_rig(rig), folder / "rig.json")
    w, h = rig.camera.size
    v, u = np.mgrid[0:h, 0:w]
    ball = np.hypot(u - w / 2, v - h / 2) < h / 4
    depth_mm = np.where(ball, 1200, 1800).astype(np.uint16)
    cv2.imwrite(str(folder / "depth.png"), depth_mm)
    content = np.zeros((h, w, 3), np.uint8)
    content[(u // 16 + v // 16) % 2 == 0] = (40, 200, 80)
    cv2.imwrite(str(folder / "content.png"), content)
    return folder / "rig.json", folder / "depth.png", folder / "content.png"


def _first_runs_ms(command: list[str], env: dict, folder: pathlib.Path, runs: int) -> float:
    times = []
    for k in range(runs):
        fresh = dict(
            env,
            JAX_COMPILATION_CACHE_DIR=str(folder / f"jax_cache_{k}"),
            NUMBA_CACHE_DIR=str(folder / f"numba_cache_{k}"),
        )
        start = time.perf_counter()
        run_process(command, fresh)
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def run() -> list[dict]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    first_runs = int(os.environ.get("DIFFPROCAM_BENCH_FIRST_RUNS", "3"))
    folder = pathlib.Path(tempfile.mkdtemp(prefix="bench_startup_"))
    try:
        rig, depth, content = _inputs(folder)
        ours = diffprocam_command()
        python = median_ms(lambda: run_process([sys.executable, "-c", "pass"], env), repeats=7)
        help_ms = median_ms(lambda: run_process([*ours, "--help"], env), repeats=7)
        info_ms = median_ms(lambda: run_process([*ours, "info", str(rig)], env), repeats=7)
        warp = [*ours, "warp", "--calib", str(rig), "--depth", str(depth), "--image", str(content)]
        warp += ["--out", str(folder / "projector.png")]
        first_ms = _first_runs_ms(warp, env, folder, first_runs)
        warm = dict(env, JAX_COMPILATION_CACHE_DIR=str(folder / "jax_cache_0"))
        warm["NUMBA_CACHE_DIR"] = str(folder / "numba_cache_0")
        later_ms = median_ms(lambda: run_process(warp, warm), repeats=7)
        installed = dict(env, NUMBA_CACHE_DIR=str(folder / "numba_cache_install"))
        run_process(
            [sys.executable, "-c", "import diffprocam.render; diffprocam.render.compile_warp()"], installed
        )
        after_install = []
        for k in range(first_runs):
            start = time.perf_counter()
            run_process(
                warp, dict(installed, JAX_COMPILATION_CACHE_DIR=str(folder / f"jax_cache_install_{k}"))
            )
            after_install.append((time.perf_counter() - start) * 1e3)
        after_install_ms = statistics.median(after_install)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    baseline = "python -c pass"
    return [
        {"case": "diffprocam --help", "median_ms": help_ms, "baseline": baseline, "baseline_ms": python,
         "note": "fresh processes, median of 7"},
        {"case": "diffprocam info rig.json", "median_ms": info_ms, "baseline": baseline, "baseline_ms": python,
         "note": "fresh processes, median of 7; reads NumPy parameters, no JAX"},
        {"case": "diffprocam warp 512x424 -> 1280x800, first run (empty caches)", "median_ms": first_ms,
         "baseline": baseline, "baseline_ms": python,
         "note": f"empty JAX and numba caches each run, median of {first_runs}"},
        {"case": "diffprocam warp 512x424 -> 1280x800, first run after make install", "median_ms": after_install_ms,
         "baseline": baseline, "baseline_ms": python,
         "note": f"rasteriser compiled by make install, empty JAX cache each run, median of {first_runs}"},
        {"case": "diffprocam warp 512x424 -> 1280x800, later runs", "median_ms": later_ms,
         "baseline": baseline, "baseline_ms": python, "note": "caches filled, median of 7"},
    ]  # fmt: skip


if __name__ == "__main__":
    for row in run():
        print(row)
