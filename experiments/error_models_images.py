"""The mapping error through rendered images on rigs of varied lenses, against the OpenCV Moreno–Taubin
pipeline: the whole of both pipelines, from the camera's images of the projected patterns to the
mapping camera pixel + depth → projector pixel.

Run: ``.venv/bin/python -m experiments.error_models_images [--out experiments]``. Writes
``error_models_images.md`` and a PNG. ``tests/test_error_models.py`` asserts the ratio with these functions.

**Set-up.** Each rig of :func:`diffprocam.sim.lens_procam_rig` ("k3": a 6th-order radial term on both
devices; "wide": a wide-angle camera and a ceiling-mount projector, both with ``k3 ≠ 0``) is rendered by
:func:`diffprocam.pipelines.simulate_procam_capture` (9 board poses, Gray code, 1 grey level of noise,
3×3 rays per pixel), then calibrated twice:

- **ours**: :func:`diffprocam.calibrate_procam` as the command line runs it (lens models chosen from
  the data, X-junction corners, local-homography projector corners);
- **the peer**, as users run it (kamino410/procam-calibration, Moreno & Taubin 2012): the same decoded
  maps and chessboard detection, a ``cv2.findHomography`` RANSAC fit in the same window around every
  camera corner for its projector corner, ``calibrateCamera`` for each device and ``stereoCalibrate``
  with the intrinsics fixed — with its default flags and with ``CALIB_FIX_K3``.

Both are scored by OpenCV's undistortion and projection on the same 3000 random points of the working
volume (camera pixels inside the hull of the true corners, depths within the boards' range) against the
true rig. The corner-level comparison of ``experiments/error_models_procam.py`` gives both the same
corners; here each pipeline finds its own, so the corner detector and the decoding enter.
"""

import argparse
import pathlib
import tempfile
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.boards import detect_chessboard
from diffprocam.io import load
from diffprocam.pipelines import calibrate_procam, decode_view, simulate_procam_capture
from diffprocam.sim import LENS_RIGS, lens_procam_rig
from experiments.error_models_procam import OPENCV_FLAGS, mapping_errors, opencv_moreno_taubin, working_volume

ROOT = pathlib.Path(__file__).resolve().parent.parent
RANSAC_THRESHOLD_PX = 1.5  # projector pixels: a Gray code is exact to a pixel, so farther is a decoding error
MIN_HOMOGRAPHY_POINTS = 8


def moreno_taubin_projector_corners(corners, projector_map, valid, half_window: int):
    """The peer's projector corners: for each camera corner, the homography (``cv2.findHomography``,
    RANSAC) from the decoded camera pixels within ``half_window`` of it to their projector pixels,
    applied to the corner. **Returns** ``(projector corners (k, 2), kept (n,) bool)``: corners with too
    few decoded pixels for a homography are dropped."""
    import cv2

    r = np.arange(-half_window, half_window + 1)
    offsets = np.stack(np.meshgrid(r, r), -1).reshape(-1, 2)
    kept, found = [], []
    for c in np.asarray(corners, dtype=np.float64).reshape(-1, 2):
        pixels = np.round(c).astype(int) + offsets
        ok = valid[pixels[:, 1], pixels[:, 0]]
        src = pixels[ok].astype(np.float32)
        dst = projector_map[pixels[ok, 1], pixels[ok, 0]].astype(np.float32)
        H = None
        if len(src) >= MIN_HOMOGRAPHY_POINTS:
            H, _ = cv2.findHomography(src, dst, cv2.RANSAC, RANSAC_THRESHOLD_PX)
        kept.append(H is not None)
        if H is not None:
            h = H @ np.array([c[0], c[1], 1.0])
            found.append(h[:2] / h[2])
    return np.asarray(found, dtype=np.float64).reshape(-1, 2), np.asarray(kept)


def peer_calibrations(capture_dir, rig, half_window: int) -> dict:
    """``{flag set: (K1, d1, K2, d2, R, t)}`` of the OpenCV pipeline on the capture in ``capture_dir``."""
    manifest = load(capture_dir)
    nx, ny = manifest.board["inner_corners"]
    k = np.arange(nx * ny)
    square = manifest.board["square_m"]
    X = np.stack([(k % nx) * square, (k // nx) * square, np.zeros(nx * ny)], axis=1)
    objects, cams, projs = [], [], []
    for view in manifest.views:
        white, projector_map, valid = decode_view(capture_dir, manifest, view, 3.0)
        corners = np.asarray(detect_chessboard(white, (nx, ny)), dtype=np.float64).reshape(-1, 2)
        found, kept = moreno_taubin_projector_corners(corners, projector_map, valid, half_window)
        objects.append(X[kept])
        cams.append(corners[kept])
        projs.append(found)
    return {name: opencv_moreno_taubin(objects, cams, projs, rig, flags) for name, flags in OPENCV_FLAGS}


def _true_volume(capture_dir, rig):
    """The working volume of the capture: the true corners of every view in the camera and their depths."""
    truth = load(pathlib.Path(capture_dir) / "truth.json")
    board = load(capture_dir).board
    nx, ny = board["inner_corners"]
    k = np.arange(nx * ny)
    X = np.stack(
        [(k % nx) * board["square_m"], (k // nx) * board["square_m"], np.zeros(nx * ny), np.ones(nx * ny)]
    )
    points = np.stack([(np.asarray(view["T_camera_board"]) @ X)[:3].T for view in truth.views])
    cam = np.asarray(rig.camera.project(jnp.asarray(points)))
    return working_volume({"rig": rig, "cam": cam, "depths": (points[..., 2].min(), points[..., 2].max())})


def image_comparison(kind: str, work: pathlib.Path) -> dict:
    """Render rig ``kind`` into ``work``, calibrate it both ways and score both: ``{"ours": errors,
    "peer": {flag set: errors}, "models": ours' lens models}`` (errors per point of the volume, px)."""
    jax.config.update("jax_enable_x64", True)
    rig = lens_procam_rig(kind)
    simulate_procam_capture(work, rig=rig, views=9, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # weak-geometry notes: the views are the same for both
        ours = calibrate_procam(work)
    volume = _true_volume(work, rig)
    T = ours.T_projector_camera_matrix
    mine = (ours.camera_parameters.K, ours.camera_parameters.dist, ours.projector_parameters.K,
            ours.projector_parameters.dist, T[:3, :3], T[:3, 3])  # fmt: skip
    peer = peer_calibrations(work, rig, ours.extra["options"]["window_px"])
    return {"ours": mapping_errors(mine, volume), "models": ours.extra["options"]["distortion"],
            "peer": {name: mapping_errors(model, volume) for name, model in peer.items()}}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="accepted for make experiments; the run is the same"
    )
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        results = {kind: image_comparison(kind, pathlib.Path(folder) / kind) for kind in LENS_RIGS}
    seconds = time.perf_counter() - started

    fig, axes = plt.subplots(1, len(LENS_RIGS), figsize=(5.2 * len(LENS_RIGS), 3.8), layout="constrained")
    for ax, kind in zip(np.atleast_1d(axes), LENS_RIGS, strict=True):
        r = results[kind]
        top = np.percentile(np.concatenate([r["ours"], *r["peer"].values()]), 99)
        bins = np.linspace(0, top, 40)
        ax.hist(r["ours"], bins, alpha=0.6, label="ours")
        for name, errors in r["peer"].items():
            ax.hist(errors, bins, histtype="step", lw=1.5, label=f"OpenCV, {name}")
        ax.set_xlabel("mapping error (projector px)")
        ax.set_ylabel("points of the working volume")
        ax.set_title(f"rig {kind!r}, through rendered images")
        ax.legend(fontsize=8)
    fig.savefig(args.out / "error_models_images.png", dpi=90)
    plt.close(fig)

    lines = ["# Mapping error through rendered images on varied lenses, against OpenCV", "",
             f"Recorded run of `python -m experiments.error_models_images` (shared 2-core CPU, {seconds:.0f} s). "
             "Method: the script's docstring. Projector pixels, mean / 95th percentile over the working volume.", "",
             "| rig | our lens models (camera / projector) | ours | OpenCV, default flags | OpenCV, CALIB_FIX_K3 | "
             "ours / the better OpenCV (mean) | (p95) |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for kind, r in results.items():
        stats = {name: (e.mean(), np.percentile(e, 95)) for name, e in r["peer"].items()}
        best = min(stats, key=lambda name: stats[name][0])
        ours = (r["ours"].mean(), np.percentile(r["ours"], 95))
        lines.append(f"| {kind} | {r['models']['camera']} / {r['models']['projector']} | "
                     f"{ours[0]:.3f} / {ours[1]:.3f} | "
                     + " | ".join(f"{stats[n][0]:.3f} / {stats[n][1]:.3f}" for n, _ in OPENCV_FLAGS)
                     + f" | {ours[0] / stats[best][0]:.2f} ({best}) | {ours[1] / stats[best][1]:.2f} |")  # fmt: skip
    ratios = [r["ours"].mean() / min(e.mean() for e in r["peer"].values()) for r in results.values()]
    lines += ["", "![mapping error histograms](error_models_images.png)", "",
              f"Through images our mean mapping error is {min(ratios):.2f}–{max(ratios):.2f}× the better OpenCV "
              "flag set's. On corners alone (`error_models_procam.md`) the difference is smaller, because there "
              "both fit the same unbiased corners; here the peer's `cornerSubPix` corners carry the detector's "
              "pixel-locking error (`corner_detector_error.md`), which the X-junction fit does not."]  # fmt: skip
    (args.out / "error_models_images.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
