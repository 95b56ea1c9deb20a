"""``diffprocam calibrate procam``: calibrate a camera + projector rig from a structured-light capture set.

Pipeline (composes ``render`` decoding with ``fit``, which must not import each other): per view,
chessboard corners in the white image (OpenCV detector + ``cornerSubPix``, then the blurred X-junction
fit of :mod:`diffprocam.fit.procam_xjunction`, which removes cornerSubPix's 0.06 px bias), Gray-code decoding
(:func:`diffprocam.render.decode_gray`, refined to sub-pixel by phase-shift images where the manifest
has them, :mod:`diffprocam.render.phase_shift`), projector coordinates of the corners by local homographies
with RANSAC (:func:`diffprocam.fit.procam_corners.projector_corners`), optionally dense board points
(``--dense-points``, :mod:`diffprocam.fit.procam_dense`), then one joint bundle adjustment
(:func:`diffprocam.fit.procam.calibrate_procam`). Writes ``diffprocam.calibration/1`` with
standard deviations, per-view residuals and decode coverage, warnings, and next to it
``<out>.uncertainty.png`` (projector-space 1σ of the camera-pixel + depth → projector-pixel mapping)
and ``<out>.residuals.png``.
"""

import argparse
import json
import pathlib
import sys
import time
import warnings

import cv2
import numpy as np

from . import CommandError

EXAMPLE = """\
examples:
  diffprocam simulate procam --out capture/ --views 9
  diffprocam calibrate procam capture/ --out rig.json --cross-validate
  diffprocam calibrate procam capture/ --out rig.json --camera camera.json --json
  diffprocam calibrate procam capture/ --out rig.json --dense-points --corners subpix

The capture folder is any diffprocam.capture/1 set (capture.json + one folder per board pose holding the
camera image of every pattern in the manifest): complementary Gray codes or positives with white and
black, any subset of bits. The board is read from capture.json ("inner_corners", "square_m").
--camera keeps a calibrated camera's intrinsics fixed (recommended with few or weakly tilted views).
Output: rig.json (diffprocam.calibration/1), rig.uncertainty.png, rig.residuals.png.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "procam",
        help="calibrate a camera + projector from a structured-light capture set",
        description="Joint calibration of camera, projector and T_projector_camera from Gray-code captures.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("capture", type=pathlib.Path, help="capture folder (capture.json inside)")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output calibration JSON")
    parser.add_argument(
        "--camera", type=pathlib.Path, help="calibrated camera (any file diffprocam load reads)"
    )
    parser.add_argument(
        "--cross-validate",
        action="store_true",
        help="leave-one-view-out prediction error of the projector corners",
    )
    parser.add_argument("--k3", action="store_true", help="estimate k3 on both devices (default: fixed at 0)")
    parser.add_argument(
        "--window", type=int, help="local homography half-window, camera px (default: 1.1 corner spacings)"
    )
    parser.add_argument(
        "--corners",
        choices=("xjunction", "subpix"),
        default="xjunction",
        help="camera corner refinement: fit of a blurred X-junction model (default; unbiased) or "
        "OpenCV's cornerSubPix alone",
    )
    parser.add_argument(
        "--dense-points",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also fit decoded camera pixels on the board (subsampled) as projector observations "
        "(default: on when the capture has phase-shift images, whose codes are sub-pixel)",
    )
    parser.add_argument(
        "--min-contrast",
        type=float,
        default=3.0,
        help="smallest bit contrast that decodes, 8-bit grey levels (default 3)",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run)


_START = [time.perf_counter()]
# Dense board points help where the codes are sub-pixel (phase shift): on four simulated half-size
# default-rig captures with Gray + 8-step phase images the mapping error went from 0.061 / 0.145 px
# (mean / p95, averaged) to 0.044 / 0.110. From integer Gray codes alone they do not (four captures: 0.048 /
# 0.117 without, 0.048 / 0.142 with): the quantisation error of neighbouring pixels is one moiré
# pattern, not independent noise. Hence the default: on exactly when the capture has phase images.


def _progress(text: str) -> None:
    print(f"calibrate procam: [{time.perf_counter() - _START[0]:5.1f} s] {text}", file=sys.stderr, flush=True)


def read_grey(path: pathlib.Path) -> np.ndarray:
    """An image file as a 2-D grey array, keeping 8 or 16 bits (colour → luminance)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise CommandError(f"{path}: missing or not an image")
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    if image.dtype not in (np.uint8, np.uint16):
        raise CommandError(f"{path}: expected an 8- or 16-bit image, got {image.dtype}")
    return image


def detect_chessboard(image: np.ndarray, inner_corners: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners ``(n, 2)`` in OpenCV order with the black square at the first corner's
    outer diagonal (the orientation the board frame assumes), or ``None`` when not found.

    The classic detector first, the sector-based one (``findChessboardCornersSB``, better on small or
    blurred boards) as fallback; both refined by ``cornerSubPix`` with a window of ~40 % of the
    corner spacing (larger windows average more noise, but must not reach the next corner).
    """
    grey8 = image if image.dtype == np.uint8 else (image / 257).astype(np.uint8)
    found, corners = cv2.findChessboardCorners(grey8, inner_corners, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
    if not found:
        found, corners = cv2.findChessboardCornersSB(grey8, inner_corners)
    if not found:
        return None
    corners = np.asarray(corners, np.float32).reshape(-1, 1, 2)
    nx = inner_corners[0]
    flat = corners.reshape(-1, 2)
    spacing = min(np.linalg.norm(flat[1] - flat[0]), np.linalg.norm(flat[nx] - flat[0]))
    win = int(np.clip(0.4 * spacing, 2, 11))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)
    corners = (
        cv2.cornerSubPix(grey8, corners, (win, win), (-1, -1), criteria).reshape(-1, 2).astype(np.float64)
    )
    return orient_chessboard(grey8, corners, inner_corners)


def orient_chessboard(grey: np.ndarray, corners: np.ndarray, inner_corners: tuple[int, int]) -> np.ndarray:
    """``corners (n, 2)`` in OpenCV order, reversed if the square at the first corner's outer diagonal is
    white (the detector started at the other end: a 180° turn).

    It compares that square with its neighbour along the first row — the two squares at a corner that
    differ in colour (diagonal ones never do). On a board with an odd number of squares the two ends
    differ in colour, so this fixes the orientation; near the image border it leaves the order alone.
    """
    nx = inner_corners[0]
    along, across = corners[1] - corners[0], corners[nx] - corners[0]
    diagonal = _square_brightness(grey, corners[0] - 0.5 * along - 0.5 * across)
    beside = _square_brightness(grey, corners[0] + 0.5 * along - 0.5 * across)
    if diagonal is not None and beside is not None and diagonal > beside:
        return corners[::-1].copy()
    return corners


def _square_brightness(grey: np.ndarray, centre: np.ndarray) -> float | None:
    """Mean grey of the 3×3 pixels around a square's centre, ``None`` outside the image."""
    u, v = int(round(centre[0])), int(round(centre[1]))
    if not (1 <= v < grey.shape[0] - 1 and 1 <= u < grey.shape[1] - 1):
        return None
    return float(grey[v - 1 : v + 2, u - 1 : u + 2].mean())


def auto_window(corner_sets, inner_corners: tuple[int, int]) -> int:
    """Half-window of the local homographies: 1.1 × the median corner spacing (camera px), 6–48.

    The board is a plane, so the camera→projector map is a homography over it up to the lenses'
    distortion: a window of about two squares across averages many decoded pixels while distortion stays
    negligible inside it (on the default rig at half size, 18 px beat 8, 12, 26 and 36). One size for
    all views keeps one compiled program."""
    nx = inner_corners[0]
    spacing = [np.median(np.linalg.norm(np.diff(c.reshape(-1, nx, 2), axis=1), axis=-1)) for c in corner_sets]
    return int(np.clip(round(1.1 * float(np.median(spacing))), 6, 48))


def decode_view(capture_dir: pathlib.Path, manifest, view: str, min_contrast: float):
    """Read one view's images and decode them: ``(white, projector_map (H, W, 2), valid (H, W))``.
    ``min_contrast`` is in 8-bit grey levels for 8- and 16-bit images alike."""
    from .decode import decode_images, read_view_images

    patterns = manifest.patterns
    white_index = next((i for i, e in enumerate(patterns.images) if e.role == "white"), None)
    if white_index is None:
        raise CommandError(
            "capture.json: the pattern set has no white image (role 'white') to find the board in"
        )
    stack = read_view_images(pathlib.Path(capture_dir) / view, patterns)
    _, u, v, valid = decode_images(stack, patterns, min_contrast)
    return stack[white_index], np.stack([u, v], axis=-1).astype(np.float64), valid


def _board(manifest) -> tuple[tuple[int, int], float]:
    board = manifest.board
    if board.get("kind") != "chessboard" or "inner_corners" not in board or "square_m" not in board:
        raise CommandError("capture.json: board: expected a chessboard with inner_corners and square_m")
    return (int(board["inner_corners"][0]), int(board["inner_corners"][1])), float(board["square_m"])


def _save_png(path: pathlib.Path, figure) -> None:
    figure.savefig(path, dpi=100)


def _write_figures(out: pathlib.Path, calibration, umap):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = out.with_suffix("")
    fig, ax = plt.subplots(figsize=(8, 5.5))
    extent = (0, calibration.projector.width, calibration.projector.height, 0)
    im = ax.imshow(umap, extent=extent, cmap="viridis")
    fig.colorbar(im, ax=ax, label="1σ mapping error, projector px")
    ax.set_title("camera pixel + depth → projector pixel: predicted uncertainty")
    ax.set_xlabel("projector u")
    ax.set_ylabel("projector v")
    uncertainty = pathlib.Path(f"{base}.uncertainty.png")
    _save_png(uncertainty, fig)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, residuals, name, size in (
        (axes[0], calibration.residuals_camera, "camera", calibration.camera.size),
        (axes[1], calibration.residuals_projector, "projector", calibration.projector.size),
    ):
        flat = residuals.reshape(-1, 2)
        ok = np.all(np.isfinite(flat), axis=1)
        ax.scatter(flat[ok, 0], flat[ok, 1], s=4, alpha=0.6)
        r = max(float(np.nanmax(np.abs(flat))) if ok.any() else 1.0, 1e-3)
        ax.set_xlim(-r, r)
        ax.set_ylim(r, -r)
        ax.set_aspect("equal")
        ax.set_title(f"{name} residuals, px (RMS {calibration.rms_px[name]:.3f}, {size[0]}x{size[1]})")
    residuals_png = pathlib.Path(f"{base}.residuals.png")
    _save_png(residuals_png, fig)
    plt.close(fig)
    return uncertainty, residuals_png


def run(args) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..fit.procam import (
        PARAMETER_NAMES,
        ProcamOptions,
        calibrate_procam,
        cross_validate,
        projector_uncertainty_map,
    )
    from ..fit.procam_corners import projector_corners
    from ..fit.procam_dense import dense_board_points
    from ..fit.procam_xjunction import default_half_window, refine_chessboard_corners
    from ..io import Calibration, load, save
    from ..models import Camera
    from ..structured_light import CaptureManifest

    _START[0] = t_start = time.perf_counter()
    manifest = load(args.capture)
    if not isinstance(manifest, CaptureManifest):
        raise CommandError(
            f"{args.capture}: expected a diffprocam.capture/1 folder, got {type(manifest).__name__}"
        )
    inner, square = _board(manifest)
    nx, ny = inner
    k = np.arange(nx * ny)
    board_points = np.stack([(k % nx) * square, (k // nx) * square, np.zeros(nx * ny)], axis=1)
    camera = None
    if args.camera is not None:
        given = load(args.camera)
        camera = getattr(given, "camera", given)
        if not isinstance(camera, Camera):
            raise CommandError(
                f"--camera {args.camera}: expected a camera calibration, got {type(given).__name__}"
            )
    boards, cam_corners, proj_corners, views, names = [], [], [], [], []
    camera_size = None
    decoded = []
    for view in manifest.views:
        white, proj_map, valid = decode_view(args.capture, manifest, view, args.min_contrast)
        camera_size = (white.shape[1], white.shape[0])
        corners = detect_chessboard(white, inner)
        if corners is None:
            _progress(f"{view}: chessboard {nx}x{ny} not found in the white image; view skipped")
            views.append({"name": view, "used": False, "reason": "chessboard not found"})
            continue
        decoded.append((view, corners, proj_map, valid, white))
    window = args.window
    if window is None and decoded:
        window = auto_window([corners for _, corners, _, _, _ in decoded], inner)
    if args.corners == "xjunction" and decoded:
        xj_window = default_half_window([corners for _, corners, _, _, _ in decoded], inner)
        _progress(f"camera corners: blurred X-junction fit over {2 * xj_window + 1}x{2 * xj_window + 1} px "
                  "windows (after cornerSubPix)")  # fmt: skip
        decoded = [(view, refine_chessboard_corners(white, corners, inner, half_window=xj_window), proj_map,
                    valid, white) for view, corners, proj_map, valid, white in decoded]  # fmt: skip
    use_dense = args.dense_points
    if use_dense is None:
        use_dense = any(entry.role == "phase" for entry in manifest.patterns.images)
    dense = [] if use_dense else None
    for view, corners, proj_map, valid, white in decoded:
        found = projector_corners(corners, proj_map, valid, half_window=window)
        if dense is not None:
            dense.append(dense_board_points(corners, proj_map, valid, white))
        hull = cv2.convexHull(corners.astype(np.float32))
        mask = np.zeros(valid.shape, np.uint8)
        cv2.fillConvexPoly(mask, hull.astype(np.int32), 1)
        board_coverage = float(valid[mask > 0].mean()) if mask.any() else 0.0
        dense_note = f", {len(dense[-1].camera_uv)} dense board points" if dense is not None else ""
        _progress(f"{view}: {len(corners)} corners, {int(found.ok.sum())} located in the projector{dense_note}, "
                  f"decoded {100 * valid.mean():.1f}% of the image / {100 * board_coverage:.1f}% of the board")  # fmt: skip
        boards.append(board_points)
        cam_corners.append(corners)
        proj_corners.append(found.uv)
        names.append(view)
        views.append({"name": view, "used": True, "corners": len(corners), "projector_corners": int(found.ok.sum()),
                      "decode_coverage_image": float(valid.mean()), "decode_coverage_board": board_coverage,
                      "local_fit_rms_px": float(np.nanmedian(found.rms_px)) if found.ok.any() else None})  # fmt: skip
    del decoded
    if len(boards) < 2:
        raise CommandError(
            f"{args.capture}: the board was found in {len(boards)} views; at least 2 are needed"
        )
    if camera is not None and camera.size != camera_size:
        raise CommandError(f"--camera: calibrated for {camera.size[0]}x{camera.size[1]}, images are "
                           f"{camera_size[0]}x{camera_size[1]}")  # fmt: skip
    options = ProcamOptions(fix_k3=not args.k3, fix_camera=camera is not None)
    projector_size = (manifest.projector_width, manifest.projector_height)
    with_dense = " with dense board points" if dense is not None else " (corners only, no dense board points)"
    _progress(f"bundle adjustment of {len(boards)} views{with_dense} ...")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate_procam(boards, cam_corners, proj_corners, camera_size, projector_size, options,
                                  camera=camera, dense=dense)  # fmt: skip
    dense_rms = (f", dense points {result.rms_dense_px:.3f} px ({int(result.dense_used.sum())} kept)"
                 if dense is not None else "")  # fmt: skip
    _progress(f"RMS camera {result.rms_px['camera']:.3f} px, projector {result.rms_px['projector']:.3f} px"
              f"{dense_rms} ({result.iterations} iterations)")  # fmt: skip
    cv_errors = None
    if args.cross_validate:
        if len(boards) < 3:
            raise CommandError("--cross-validate needs at least 3 views with the board found")
        _progress("leave-one-view-out cross-validation ...")
        cv_errors = cross_validate(boards, cam_corners, proj_corners, result, options, dense=dense)
        _progress(f"held-out projector corners: RMS {np.sqrt(np.nanmean(cv_errors**2)):.3f} px")
    used = iter(range(len(names)))
    for entry in views:
        if entry["used"]:
            i = next(used)
            entry["rms_px"] = {
                "camera": float(result.view_rms[i, 0]),
                "projector": float(result.view_rms[i, 1]),
            }
            entry["T_camera_board"] = {"rvec": result.T_camera_board[i, :3].tolist(),
                                       "tvec": result.T_camera_board[i, 3:].tolist()}  # fmt: skip
            if cv_errors is not None:
                entry["held_out_projector_rms_px"] = float(cv_errors[i])
    _progress("uncertainty map ...")
    step = max(4, manifest.projector_width // 64)
    umap = projector_uncertainty_map(result, step_px=step)
    std = {"parameters": dict(result.std), "T_projector_camera_units": "rvec radians, t metres",
           "mapping_px": {"median": float(np.nanmedian(umap)), "max": float(np.nanmax(umap))}}  # fmt: skip
    extra = {"warnings": list(result.warnings), "noise_sigma_px": result.sigma_px,
             "options": {"fix_k3": options.fix_k3, "fix_camera": options.fix_camera, "window_px": window,
                         "corners": args.corners, "dense_points": dense is not None},
             "parameter_names": list(PARAMETER_NAMES), "covariance": result.cov.tolist()}  # fmt: skip
    if cv_errors is not None:
        extra["cross_validation"] = {"held_out_projector_rms_px": float(np.sqrt(np.nanmean(cv_errors**2))),
                                     "per_view_px": [float(e) for e in cv_errors]}  # fmt: skip
    calibration = Calibration(result.camera, result.projector, result.T_projector_camera, rms_px=result.rms_px,
                              std=std, views=views, extra=extra)  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save(calibration, args.out)
    figures = _write_figures(args.out, result, umap)
    for note in result.warnings:
        print(f"diffprocam calibrate procam: warning: {note}", file=sys.stderr)
    _progress(
        f"wrote {args.out}, {figures[0].name}, {figures[1].name} in {time.perf_counter() - t_start:.1f} s"
    )
    if args.json:
        summary = {"out": str(args.out), "views_used": len(names), "rms_px": result.rms_px,
                   "projector": {"fx": float(result.projector.fx), "fy": float(result.projector.fy),
                                 "cx": float(result.projector.cx), "cy": float(result.projector.cy)},
                   "std": {k: result.std[k] for k in ("projector.fx", "projector.cy", "camera.fx")},
                   "warnings": list(result.warnings), "figures": [str(f) for f in figures]}  # fmt: skip
        if cv_errors is not None:
            summary["cross_validation_px"] = extra["cross_validation"]["held_out_projector_rms_px"]
        print(json.dumps(summary))
    return 0
