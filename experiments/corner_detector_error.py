"""Bias and spread of the chessboard corner detectors against the simulator's truth, and the noise level
the projector–camera calibration estimates from its residuals beside them.

Run: ``.venv/bin/python -m experiments.corner_detector_error [--quick] [--out experiments]``.
Writes ``corner_detector_error.md`` and two PNGs to the output folder.
``tests/test_corner_detector_error.py`` asserts the same quantities with these functions.

**Set-up.** The default rig at half size (640×480 camera, :func:`diffprocam.sim.default_procam_rig`), the
simulated capture's board (9×6 inner corners, 30 mm squares) in poses of
:func:`diffprocam.sim.sample_board_poses`, lit by the projector's white image and rendered with 3×3 rays
per pixel, as the calibration's white images are. The geometry is traced once per view; each camera blur
(Gaussian σ of 0.5 px "sharp", the simulator's default 0.6 px, 1.5 px "defocused") and sensor noise
(0, 1 — the default — and 3 grey levels) is a new capture of it. The true corner is the camera's
projection of the board corner (``rig.camera.project``, the same lens model that cast the rays).

**Detectors**, as the calibration runs them (``calibrate_procam(corners=...)``): ``subpix`` is
:func:`diffprocam.boards.detect_chessboard` (``findChessboardCorners`` + ``cornerSubPix`` to
convergence); ``xjunction`` refines those corners with the blurred X-junction fit
(:func:`diffprocam.fit.refine_chessboard_corners`, one half-window for all views,
:func:`diffprocam.fit.default_half_window`).

**What is measured** per detector, over the corners ``e = ĉ − c`` of all views:

- the *bias*: the mean error vector and its length;
- the error's dependence on the corner's *sub-pixel phase* ``φ = c − round(c)`` (per axis, ``[−½, ½)``,
  integer coordinates being pixel centres): the mean error along an axis binned by the phase along it,
  and the amplitude ``√(a² + b²)`` of its first harmonic, ``e ≈ a sin 2πφ + b cos 2πφ + const`` fitted
  by least squares. Pixel locking — sampled gradients of a sharp edge pulling the estimate to the pixel
  grid — shows as such a periodic curve; averaged over random phases it cancels from the mean error, so
  the phase amplitude, not the mean, is the bias a corner at a given position carries;
- the standard deviation per axis, the 2-D RMS error ``√ mean ‖e‖²`` and the 95th percentile of ``‖e‖``.

**The calibration's noise estimate.** :func:`diffprocam.fit.calibrate_procam` states per device the
noise ``sigma_px`` it weights the devices by: the 2-D RMS of its residuals divided by ``√(1 − P/N)``
for the ``P`` parameters it fits to ``N`` residuals, an unbiased estimate of the detector's 2-D RMS
error when that error is white. It is compared with the detector's RMS error against the truth in two
ways: (1) on every blur level, the fit on the rendered views' camera corners with projector corners
that are exact plus Gaussian noise of :data:`PROJECTOR_SIGMA_PX` per axis (the size the Gray-code
pipeline's projector corners have on this rig, section 3 of the report), and for the default blur
with larger projector noise, from the unit-weight pass alone and from the calibration's noise-weighted
passes (the unit-weight pass lets the projector's noise leak into the camera's); (2) end to end, on a
capture set of :func:`diffprocam.pipelines.simulate_procam_capture` (default blur and noise, Gray code,
the board in front of a wall) calibrated by :func:`diffprocam.pipelines.calibrate_procam` with either
detector, the detector's error measured on the same white images against ``truth.json``.
"""

import argparse
import dataclasses
import os
import pathlib
import tempfile
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.boards import detect_chessboard  # noqa: E402
from diffprocam.fit import (  # noqa: E402
    ProcamOptions,
    calibrate_procam,
    default_half_window,
    refine_chessboard_corners,
)
from diffprocam.io import load  # noqa: E402
from diffprocam.models import ProcamRig, RigidTransform  # noqa: E402
from diffprocam.pipelines import calibrate_procam as calibrate_procam_capture  # noqa: E402
from diffprocam.pipelines import simulate_procam_capture  # noqa: E402
from diffprocam.sim import (  # noqa: E402
    Chessboard,
    ImagingModel,
    camera_rays,
    capture,
    default_procam_rig,
    sample_board_poses,
    trace_procam_geometry,
)

ROOT = pathlib.Path(__file__).resolve().parent.parent
INNER_CORNERS = (9, 6)
SQUARE_M, MARGIN_M = 0.03, 0.02  # the board of every simulated capture
SCALE = 0.5
SUPERSAMPLE = 3
BLURS = {"sharp": 0.5, "default": ImagingModel().camera_blur_px, "defocused": 1.5}
NOISES = (0.0, 1.0, 3.0)
DETECTORS = ("subpix", "xjunction")
PROJECTOR_SIGMA_PX = 0.035
PHASE_BINS = 10
# Room light only, the projector off: every white square equally bright, where the projector's light
# falls off across the board (distance, incidence) and with it the grey levels across a corner's window.
UNIFORM_LIGHT = {"ambient": 0.9, "gain": 0.0}


def _board(pose: RigidTransform) -> Chessboard:
    return Chessboard(pose, INNER_CORNERS, SQUARE_M, MARGIN_M)


@dataclasses.dataclass(frozen=True)
class BoardViews:
    """Traced board views of the half-size default rig and their true corners.

    **Fields:** ``rig``; ``geometries``: one traced view per pose (pattern-independent); ``camera_truth``,
    ``projector_truth``: ``(m, n, 2)`` true corners in each device's pixels; ``board``: ``(n, 3)`` the
    board's corners in its own frame, metres.
    """

    rig: ProcamRig
    geometries: list
    camera_truth: np.ndarray
    projector_truth: np.ndarray
    board: np.ndarray


def board_views(n_views: int, seed: int = 0, supersample: int = SUPERSAMPLE) -> BoardViews:
    """``n_views`` board poses traced with ``supersample²`` rays per pixel."""
    rig = default_procam_rig(SCALE)
    X = _board(RigidTransform.identity()).corners()
    rays = camera_rays(rig.camera, supersample)
    model = ImagingModel(supersample=supersample)
    geometries, cam, proj = [], [], []
    for pose in sample_board_poses(rig, _board(RigidTransform.identity()), n_views, seed=seed):
        geometries.append(trace_procam_geometry((_board(pose),), rig, rays, model))
        points = pose.apply(X)
        cam.append(np.asarray(rig.camera.project(points)))
        proj.append(np.asarray(rig.projector.project(rig.T_projector_camera.apply(points))))
    return BoardViews(rig, geometries, np.stack(cam), np.stack(proj), np.asarray(X, np.float64))


def detect_corners(images: list, camera_truth: np.ndarray) -> dict[str, np.ndarray]:
    """``{detector: (m, n, 2)}`` corners of both detectors in the white ``images`` of the views.

    The detections are checked against the truth (every corner within a pixel of its true position:
    found, and in the truth's order) so that a mismatch cannot pass as a large error."""
    subpix = []
    for image, truth in zip(images, camera_truth, strict=True):
        corners = detect_chessboard(image, INNER_CORNERS)
        if corners is None or np.max(np.linalg.norm(corners - truth, axis=1)) > 1.0:
            raise RuntimeError("the chessboard was not found, or not in the truth's corner order")
        subpix.append(corners)
    window = default_half_window(subpix, INNER_CORNERS)
    xjunction = [
        refine_chessboard_corners(image, corners, INNER_CORNERS, half_window=window)
        for image, corners in zip(images, subpix, strict=True)
    ]
    return {"subpix": np.stack(subpix), "xjunction": np.stack(xjunction)}


def capture_and_detect(
    views: BoardViews, blur_px: float, noise_sigma: float, seed: int = 0, lighting: dict | None = None
) -> dict:
    """Capture every view under projector white with this camera blur and noise (and ``lighting``: other
    :class:`~diffprocam.sim.ImagingModel` fields, e.g. :data:`UNIFORM_LIGHT`); :func:`detect_corners`."""
    model = ImagingModel(
        camera_blur_px=blur_px, noise_sigma=noise_sigma, supersample=SUPERSAMPLE, **(lighting or {})
    )
    white = jnp.full((views.rig.projector.height, views.rig.projector.width), 255.0, jnp.float32)
    key = jax.random.key(seed)
    images = [
        np.asarray(capture(geometry, white, jax.random.fold_in(key, i), model))
        for i, geometry in enumerate(views.geometries)
    ]
    return detect_corners(images, views.camera_truth)


def sub_pixel_phase(truth: np.ndarray) -> np.ndarray:
    """``c − round(c)`` per coordinate, in ``[−½, ½)``: where in its pixel a corner lies."""
    return truth - np.floor(truth + 0.5)


def phase_amplitude(errors: np.ndarray, phase: np.ndarray) -> float:
    """First-harmonic amplitude ``√(a² + b²)`` of ``errors ≈ a sin 2πφ + b cos 2πφ + const`` (1-D)."""
    design = np.stack([np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase), np.ones_like(phase)], axis=1)
    (a, b, _), *_ = np.linalg.lstsq(design, errors, rcond=None)
    return float(np.hypot(a, b))


def phase_curve(corners: np.ndarray, truth: np.ndarray, bins: int = PHASE_BINS) -> dict:
    """The error along each axis binned by the phase along it, both axes pooled (the detectors treat
    rows and columns alike): ``{"centres", "mean", "sem"}``, ``(bins,)`` each (``sem``: standard error
    of the bin's mean)."""
    e = (corners - truth).reshape(-1, 2).T.ravel()
    phase = sub_pixel_phase(truth).reshape(-1, 2).T.ravel()
    which = np.clip(((phase + 0.5) * bins).astype(int), 0, bins - 1)
    mean = np.array([e[which == k].mean() for k in range(bins)])
    sem = np.array([e[which == k].std(ddof=1) / np.sqrt(np.sum(which == k)) for k in range(bins)])
    return {"centres": (np.arange(bins) + 0.5) / bins - 0.5, "mean": mean, "sem": sem}


def error_statistics(corners: np.ndarray, truth: np.ndarray) -> dict:
    """Bias, phase dependence and spread of detected ``corners`` against the ``truth`` (module docstring).

    **Returns:** ``bias`` ``(2,)`` mean error (u, v); ``bias_norm``; ``phase_amplitude`` ``(2,)`` per axis;
    ``std`` ``(2,)`` per axis; ``rms`` the 2-D RMS; ``p95`` of ``‖e‖``; ``n`` corners."""
    e = (corners - truth).reshape(-1, 2)
    phase = sub_pixel_phase(truth).reshape(-1, 2)
    norm = np.linalg.norm(e, axis=1)
    bias = e.mean(axis=0)
    return {
        "bias": bias,
        "bias_norm": float(np.linalg.norm(bias)),
        "phase_amplitude": np.array([phase_amplitude(e[:, k], phase[:, k]) for k in range(2)]),
        "std": e.std(axis=0, ddof=1),
        "rms": float(np.sqrt(np.mean(norm**2))),
        "p95": float(np.percentile(norm, 95)),
        "n": len(e),
    }


def calibration_sigma(
    views: BoardViews,
    camera_corners: np.ndarray,
    projector_sigma_px: float = PROJECTOR_SIGMA_PX,
    seed: int = 5,
    reweight: bool = True,
) -> float:
    """The camera's noise level ``sigma_px["camera"]`` that :func:`diffprocam.fit.calibrate_procam`
    estimates from its residuals, fitted to ``camera_corners`` and the true projector corners plus
    Gaussian noise of ``projector_sigma_px`` per axis (``reweight=False``: the unit-weight pass's
    estimate alone)."""
    rng = np.random.default_rng(seed)
    projector = views.projector_truth + rng.normal(0.0, projector_sigma_px, views.projector_truth.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # weak-geometry notes of the fit, not errors of the measure
        result = calibrate_procam([views.board] * len(camera_corners), list(camera_corners), list(projector),
                                  views.rig.camera.size, views.rig.projector.size,
                                  options=ProcamOptions(reweight=reweight))  # fmt: skip
    return float(result.sigma_px["camera"])


def pipeline_comparison(folder: pathlib.Path, n_views: int) -> dict:
    """End to end: a simulated capture set in ``folder``, calibrated by the pipeline with each detector.

    **Returns:** ``{detector: {"sigma_px": the pipeline's noise estimates per device, "detector":
    error_statistics of the detector on the capture's white images against truth.json}}``."""
    simulate_procam_capture(folder, views=n_views, scale=SCALE, supersample=SUPERSAMPLE)
    manifest, truth = load(folder / "capture.json"), load(folder / "truth.json")
    white = next(e.file for e in manifest.patterns.images if e.role == "white")
    images = [cv2.imread(str(folder / view / white), cv2.IMREAD_GRAYSCALE) for view in manifest.views]
    X = _board(RigidTransform.identity()).corners()
    camera_truth = np.stack([
        np.asarray(truth.camera.project(RigidTransform.from_matrix(jnp.asarray(v["T_camera_board"])).apply(X)))
        for v in truth.views
    ])  # fmt: skip
    corners = detect_corners(images, camera_truth)
    out = {}
    for detector in DETECTORS:
        calibration = calibrate_procam_capture(folder, corners=detector)
        out[detector] = {"sigma_px": calibration.extra["noise_sigma_px"],
                         "detector": error_statistics(corners[detector], camera_truth)}  # fmt: skip
    return out


def _table_row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="6 views instead of 16, no renderer check (CI)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    started = time.perf_counter()
    n_views = 6 if args.quick else 16
    views = board_views(n_views)
    stats, curves, errors, sigmas = {}, {}, {}, {}
    for blur_name, blur in BLURS.items():
        for noise in NOISES:
            corners = capture_and_detect(views, blur, noise)
            for detector in DETECTORS:
                stats[blur_name, noise, detector] = error_statistics(corners[detector], views.camera_truth)
                if noise == 1.0:
                    curves[blur_name, detector] = phase_curve(corners[detector], views.camera_truth)
                    errors[blur_name, detector] = (corners[detector] - views.camera_truth).reshape(-1, 2)
                    sigmas[blur_name, detector] = calibration_sigma(views, corners[detector])
            if blur_name == "default" and noise == 1.0:
                leak = {
                    (s, reweight): calibration_sigma(views, corners["xjunction"], s, reweight=reweight)
                    for s in (0.0, PROJECTOR_SIGMA_PX, 0.1, 0.2)
                    for reweight in (False, True)
                }
    lighting = {
        (blur_name, light, detector): error_statistics(corners[detector], views.camera_truth)
        for blur_name in ("default", "defocused")
        for light, model in (("projector white", None), ("uniform room light", UNIFORM_LIGHT))
        for corners in [capture_and_detect(views, BLURS[blur_name], 0.0, lighting=model)]
        for detector in DETECTORS
    }
    floor = None
    if not args.quick:
        fine = board_views(n_views, supersample=6)
        floor = {
            rays: error_statistics(capture_and_detect(v, BLURS["default"], 0.0)["xjunction"], v.camera_truth)
            for rays, v in ((SUPERSAMPLE, views), (6, fine))
        }
    with tempfile.TemporaryDirectory() as folder:
        pipeline = pipeline_comparison(pathlib.Path(folder), 9)
    seconds = time.perf_counter() - started

    colours = {"subpix": "tab:red", "xjunction": "tab:blue"}
    fig, axes = plt.subplots(1, len(BLURS), figsize=(12, 3.6), sharey=True, layout="constrained")
    for ax, (blur_name, blur) in zip(axes, BLURS.items(), strict=True):
        for detector in DETECTORS:
            c = curves[blur_name, detector]
            ax.errorbar(c["centres"], c["mean"], c["sem"], marker="o", ms=3, capsize=2, color=colours[detector],
                        label=detector)  # fmt: skip
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(f"{blur_name}: blur σ = {blur} px, noise 1 grey level", fontsize=10)
        ax.set_xlabel("sub-pixel phase φ of the true corner, px")
    axes[0].set_ylabel("mean error along φ's axis, px (±1 s.e.)")
    axes[0].legend()
    fig.savefig(args.out / "corner_detector_error_phase.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(BLURS), figsize=(12, 4.2), sharex=True, sharey=True, layout="constrained")
    for ax, (blur_name, blur) in zip(axes, BLURS.items(), strict=True):
        for detector in DETECTORS:
            e = errors[blur_name, detector]
            ax.scatter(e[:, 0], e[:, 1], s=4, alpha=0.5, color=colours[detector], label=detector)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_aspect("equal")
        ax.set_title(f"{blur_name}: blur σ = {blur} px")
        ax.set_xlabel("error u, px")
    axes[0].set_ylabel("error v, px")
    axes[0].legend(markerscale=3)
    fig.savefig(args.out / "corner_detector_error_scatter.png", dpi=90)
    plt.close(fig)

    n = stats["default", 1.0, "xjunction"]["n"]
    lines = ["# Chessboard corner detectors against the simulator's truth", "",
             f"Recorded run of `python -m experiments.corner_detector_error{' --quick' if args.quick else ''}` "
             f"({os.cpu_count()}-core CPU, {seconds:.0f} s). Method: the script's docstring. "
             f"{n_views} views, {n} corners per row; errors `ĉ − c` in camera pixels of the 640×480 camera.", "",
             "## 1. Bias, phase dependence and spread", "",
             "| blur | noise (grey levels) | detector | bias (u, v) | ‖bias‖ | phase amplitude (u, v) | σ (u, v) | "
             "RMS ‖e‖ | p95 ‖e‖ |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for (blur_name, noise, detector), s in stats.items():
        lines.append(_table_row([f"{blur_name} ({BLURS[blur_name]} px)", f"{noise:g}", detector,
                                 f"({s['bias'][0]:+.4f}, {s['bias'][1]:+.4f})", f"{s['bias_norm']:.4f}",
                                 f"({s['phase_amplitude'][0]:.4f}, {s['phase_amplitude'][1]:.4f})",
                                 f"({s['std'][0]:.4f}, {s['std'][1]:.4f})", f"{s['rms']:.4f}", f"{s['p95']:.4f}"]))  # fmt: skip
    lines += ["", f"The sampling spread of a mean over {n} corners is σ/√{n}, "
              f"{stats['sharp', 1.0, 'xjunction']['std'].mean() / np.sqrt(n):.4f} px per axis for the X-junction fit "
              f"and {stats['sharp', 1.0, 'subpix']['std'].mean() / np.sqrt(n):.4f} px for cornerSubPix on sharp images; "
              "that of a phase amplitude about √2 times it.", "",
              "![mean error against sub-pixel phase](corner_detector_error_phase.png)", "",
              "![error scatter](corner_detector_error_scatter.png)", "",
              "## 2. The calibration's camera noise estimate against the detector's error", "",
              f"`calibrate_procam` (the fit) on the rendered views' camera corners (noise 1 grey level) and exact "
              f"projector corners plus {PROJECTOR_SIGMA_PX} px noise per axis; both σ are 2-D RMS.", "",
              "| blur | detector | detector RMS ‖e‖ (truth) | calibration `sigma_px[\"camera\"]` | ratio detector / calibration |",
              "|---|---|---|---|---|"]  # fmt: skip
    for (blur_name, detector), sigma in sigmas.items():
        rms = stats[blur_name, 1.0, detector]["rms"]
        lines.append(_table_row([f"{blur_name} ({BLURS[blur_name]} px)", detector, f"{rms:.4f}", f"{sigma:.4f}",
                                 f"{rms / sigma:.2f}"]))  # fmt: skip
    rms_default = stats["default", 1.0, "xjunction"]["rms"]
    lines += ["", "Noisier projector corners and the camera's estimate (default blur, X-junction corners, detector RMS "
              f"{rms_default:.4f} px): the unit-weight pass alone, and the calibration's weighted passes.", "",
              "| projector corner noise per axis, px | unit-weight pass `sigma_px[\"camera\"]` | ratio | "
              "calibration `sigma_px[\"camera\"]` | ratio |", "|---|---|---|---|---|"]  # fmt: skip
    for s in sorted({s for s, _ in leak}):
        alone, final = leak[s, False], leak[s, True]
        lines.append(_table_row([f"{s:g}", f"{alone:.4f}", f"{rms_default / alone:.2f}", f"{final:.4f}",
                                 f"{rms_default / final:.2f}"]))  # fmt: skip
    lines += ["", "## 3. End to end: the calibration pipeline on a simulated capture set", "",
              "`simulate_procam_capture(views=9, scale=0.5)` (default blur and noise, Gray code, board in front of "
              "a wall), `calibrate_procam(capture, corners=...)`; the detector's error on the same white images "
              "against truth.json.", "",
              "| detector | detector RMS ‖e‖ | p95 ‖e‖ | pipeline `noise_sigma_px` camera | ratio | "
              "pipeline `noise_sigma_px` projector |", "|---|---|---|---|---|---|"]  # fmt: skip
    for detector, r in pipeline.items():
        s = r["detector"]
        lines.append(_table_row([detector, f"{s['rms']:.4f}", f"{s['p95']:.4f}", f"{r['sigma_px']['camera']:.4f}",
                                 f"{s['rms'] / r['sigma_px']['camera']:.2f}", f"{r['sigma_px']['projector']:.4f}"]))  # fmt: skip
    lines += ["", "## 4. The light across a corner's window", "",
              "Noise-free captures lit by the projector's white image (its light falls off with distance and incidence "
              "across the board) and by uniform room light alone (`UNIFORM_LIGHT`: every white square equally bright).",
              "", "| blur | light | detector | bias (u, v) | phase amplitude (u, v) | σ (u, v) | RMS ‖e‖ |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for (blur_name, light, detector), s in lighting.items():
        lines.append(_table_row([f"{blur_name} ({BLURS[blur_name]} px)", light, detector,
                                 f"({s['bias'][0]:+.4f}, {s['bias'][1]:+.4f})",
                                 f"({s['phase_amplitude'][0]:.4f}, {s['phase_amplitude'][1]:.4f})",
                                 f"({s['std'][0]:.4f}, {s['std'][1]:.4f})", f"{s['rms']:.4f}"]))  # fmt: skip
    if floor is not None:
        lines += ["", "## 5. The renderer's share of the error floor", "",
                  "X-junction corners on noise-free images at the default blur, rendered with 3×3 and 6×6 rays per "
                  "pixel (the truth is exact; what changes is the renderer's anti-aliasing).", "",
                  "| rays per pixel | ‖bias‖ | phase amplitude (u, v) | RMS ‖e‖ | p95 ‖e‖ |", "|---|---|---|---|---|"]  # fmt: skip
        for rays, s in floor.items():
            lines.append(_table_row([f"{rays}×{rays}", f"{s['bias_norm']:.4f}",
                                     f"({s['phase_amplitude'][0]:.4f}, {s['phase_amplitude'][1]:.4f})",
                                     f"{s['rms']:.4f}", f"{s['p95']:.4f}"]))  # fmt: skip
    sharp = {d: stats["sharp", 1.0, d] for d in DETECTORS}
    defocus = {d: stats["defocused", 1.0, d] for d in DETECTORS}
    ratios = [stats[b, 1.0, d]["rms"] / sigma for (b, d), sigma in sigmas.items()]
    uniform = lighting["defocused", "uniform room light", "xjunction"]
    lines += ["", "**Reading it.**", "",
              "- cornerSubPix locks to the pixel grid on sharp images: its error along an axis swings with the corner's "
              f"sub-pixel phase with an amplitude of {sharp['subpix']['phase_amplitude'].mean():.3f} px "
              f"({sharp['xjunction']['phase_amplitude'].mean():.4f} px for the X-junction fit), whatever the noise. "
              "Averaged over the random phases of many corners the swing cancels, so its mean error stays small "
              f"({sharp['subpix']['bias_norm']:.4f} px) although every single corner carries a bias of the size of "
              "the swing: a bias that depends on where the corner lies, which no calibration can model. Defocus "
              f"washes the locking out ({defocus['subpix']['phase_amplitude'].mean():.3f} px at 1.5 px blur).",
              f"- The X-junction fit's error is {sharp['xjunction']['rms'] / sharp['subpix']['rms']:.2f}× cornerSubPix's "
              f"(RMS) on sharp images and {stats['default', 1.0, 'xjunction']['rms'] / stats['default', 1.0, 'subpix']['rms']:.2f}× "
              f"at the default blur; its mean error is {sharp['xjunction']['bias_norm']:.4f} px, within the "
              "sampling spread. Defocused, its lead shrinks "
              f"({defocus['xjunction']['rms']:.3f} against {defocus['subpix']['rms']:.3f} px) and it has a mean error "
              f"of {defocus['xjunction']['bias_norm']:.4f} px. Both come from the light, not the blur: under uniform light (section 4) the same defocused "
              f"views give {uniform['rms']:.3f} px RMS and a mean error of {uniform['bias_norm']:.4f} px. The model "
              "holds its light and dark levels constant over the window; the projector's light falls off across it, "
              "and a blur as wide as the defocused one shifts the fitted edges along that slope.",
              "- The calibration's camera noise estimate agrees with the detector's error against the truth: "
              f"ratios {min(ratios):.2f}–{max(ratios):.2f} over both detectors and all blur levels, and "
              f"{min(r['detector']['rms'] / r['sigma_px']['camera'] for r in pipeline.values()):.2f}–"
              f"{max(r['detector']['rms'] / r['sigma_px']['camera'] for r in pipeline.values()):.2f} end to end. "
              "From the unit-weight pass alone, the projector corners' noise would leak into it through the shared "
              "poses when it is much larger than the camera's: with 0.2 px per axis on the projector corners that "
              f"estimate is {leak[0.2, False] / rms_default:.2f}× the X-junction corners' error. The calibration "
              "estimates it again from each noise-weighted pass until it settles, and lands at "
              f"{leak[0.2, True] / rms_default:.2f}×."]  # fmt: skip
    if floor is not None:
        coarse, fine_floor = floor[SUPERSAMPLE]["rms"], floor[6]["rms"]
        lines += ["- Part of the X-junction fit's error is the renderer's: with 6×6 instead of 3×3 rays per pixel the "
                  f"noise-free error falls from {coarse:.4f} to {fine_floor:.4f} px RMS (section 5), so about "
                  f"{np.sqrt(max(coarse**2 - fine_floor**2, 0.0)):.3f} px of it (in quadrature) is the 3×3 anti-aliasing "
                  "of the calibration's white images, not the detector."]  # fmt: skip
    (args.out / "corner_detector_error.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
