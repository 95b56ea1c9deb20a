"""``diffprocam calibrate camera``: intrinsics and distortion from images of a chessboard or ChArUco board."""

import argparse
import dataclasses
import glob
import json
import pathlib
import re
import sys

import numpy as np

from . import CommandError

EXAMPLE = """\
examples:
  diffprocam calibrate camera --images 'shots/left*.jpg' --board 9x6 --square 0.025 --out camera.json
  diffprocam calibrate camera --images 'shots/*.png' --board charuco:5x7 --square 0.04 --marker 0.03 \\
      --dictionary DICT_5X5_100 --out camera.json --rational --plot coverage.png

--board COLSxROWS counts a chessboard's inner corners (9x6 for the OpenCV sample board); charuco:XxY
counts a ChArUco board's squares. --square is the square side in metres, --marker the ArUco marker side.
The output is a diffprocam.calibration/1 file with the camera, rms_px, standard deviations (std: fx, fy,
cx, cy, dist) and per-view detail (views: image, corners, rms_px, outlier). A view is flagged as an
outlier when its RMS exceeds 3x the median view RMS: check that image (motion blur, a bent board, a
wrong detection) and drop it.
"""

_CHESSBOARD = re.compile(r"^\s*(\d{1,3})\s*[xX]\s*(\d{1,3})\s*$")
_CHARUCO = re.compile(r"^\s*charuco\s*:\s*(\d{1,3})\s*[xX]\s*(\d{1,3})\s*$", re.IGNORECASE)


def board_spec(text: str) -> tuple[str, int, int]:
    """``"9x6"`` → ``("chessboard", 9, 6)`` (inner corners); ``"charuco:5x7"`` → ``("charuco", 5, 7)`` (squares)."""
    for kind, pattern, minimum in (("chessboard", _CHESSBOARD, 2), ("charuco", _CHARUCO, 2)):
        match = pattern.match(text)
        if match:
            cols, rows = int(match.group(1)), int(match.group(2))
            if min(cols, rows) < minimum:
                raise argparse.ArgumentTypeError(f"board {text!r}: need at least {minimum} in each direction")
            return kind, cols, rows
    raise argparse.ArgumentTypeError(
        f"expected COLSxROWS inner corners (e.g. 9x6) or charuco:XxY squares (e.g. charuco:5x7), got {text!r}"
    )


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "camera",
        help="calibrate a camera from images of a chessboard or ChArUco board",
        description="Calibrate a camera: detect board corners (OpenCV), Zhang initialisation, bundle adjustment.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--images", required=True, help="glob of the board images (quote it), e.g. 'dir/*.jpg'"
    )
    parser.add_argument(
        "--board", type=board_spec, required=True, help="COLSxROWS inner corners, or charuco:XxY"
    )
    parser.add_argument("--square", type=float, required=True, help="square side in metres")
    parser.add_argument("--marker", type=float, help="ChArUco marker side in metres")
    parser.add_argument(
        "--dictionary", default="DICT_5X5_100", help="ChArUco ArUco dictionary (default DICT_5X5_100)"
    )
    parser.add_argument(
        "--out", type=pathlib.Path, required=True, help="output diffprocam.calibration/1 JSON"
    )
    parser.add_argument("--fix-k3", action="store_true", help="keep k3 = 0")
    parser.add_argument("--rational", action="store_true", help="8 distortion coefficients (k4, k5, k6 too)")
    parser.add_argument("--zero-tangent", action="store_true", help="keep p1 = p2 = 0")
    parser.add_argument("--fix-aspect", action="store_true", help="keep fx = fy")
    parser.add_argument(
        "--fix-principal-point", action="store_true", help="keep (cx, cy) at the image centre"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.add_argument(
        "--plot", type=pathlib.Path, help="write a PNG of corner coverage and residual vectors"
    )
    parser.set_defaults(handler=run)


def _object_points_chessboard(cols: int, rows: int, square: float) -> np.ndarray:
    k = np.arange(cols * rows)
    return np.stack([(k % cols) * square, (k // cols) * square, np.zeros(len(k))], axis=1)


class BoardDetector:
    """Corner detection with OpenCV: ``detect(gray) -> (image_points (n, 2), object_points (n, 3)) | None``."""

    def __init__(self, kind: str, cols: int, rows: int, square: float, marker: float | None, dictionary: str):
        import cv2

        self.kind = kind
        if square <= 0:
            raise CommandError(f"--square must be positive (metres), got {square}")
        if kind == "chessboard":
            self.pattern = (cols, rows)
            self.objects = _object_points_chessboard(cols, rows, square)
            return
        if marker is None or not 0 < marker < square:
            raise CommandError(
                "a ChArUco board needs --marker, the marker side in metres, smaller than --square"
            )
        name = dictionary.upper()
        if not hasattr(cv2.aruco, name):
            raise CommandError(f"--dictionary: unknown ArUco dictionary {dictionary!r} (e.g. DICT_5X5_100)")
        board = cv2.aruco.CharucoBoard(
            (cols, rows), square, marker, cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        )
        self.objects = np.asarray(board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        self.detector = cv2.aruco.CharucoDetector(board)

    def detect(self, gray: np.ndarray):
        import cv2

        if self.kind == "chessboard":
            flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
            found, corners = cv2.findChessboardCorners(gray, self.pattern, flags=flags)
            if not found:
                return None
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
            corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
            return np.asarray(corners, np.float64).reshape(-1, 2), self.objects
        corners, ids, _, _ = self.detector.detectBoard(gray)
        if ids is None or len(ids) < 6:
            return None
        return np.asarray(corners, np.float64).reshape(-1, 2), self.objects[np.asarray(ids).ravel()]


def _enable_fitting_runtime() -> None:
    """float64 for fitting (the persistent compilation cache is enabled by ``diffprocam.cli.main``)."""
    import jax

    jax.config.update("jax_enable_x64", True)


def run(args) -> int:
    import cv2

    from ..io import Calibration, save

    paths = sorted(glob.glob(args.images))
    if not paths:
        raise CommandError(f"--images {args.images!r} matches no files")
    kind, cols, rows = args.board
    detector = BoardDetector(kind, cols, rows, args.square, args.marker, args.dictionary)
    images, objects, names, size = [], [], [], None
    for index, path in enumerate(paths, start=1):
        gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if gray is None:
            raise CommandError(f"{path}: not a readable image")
        if size is None:
            size = (gray.shape[1], gray.shape[0])
        elif (gray.shape[1], gray.shape[0]) != size:
            raise CommandError(
                f"{path}: image is {gray.shape[1]}x{gray.shape[0]} but earlier images are {size[0]}x{size[1]}"
            )
        found = detector.detect(gray)
        status = "board not found, skipped" if found is None else f"{len(found[0])} corners"
        print(f"[{index}/{len(paths)}] {path}: {status}", file=sys.stderr, flush=True)
        if found is not None:
            images.append(found[0])
            objects.append(found[1])
            names.append(path)
    if len(images) < 2:
        raise CommandError(
            f"the board was found in {len(images)} of {len(paths)} images; need at least 2 (3+ recommended)"
        )

    _enable_fitting_runtime()
    from ..fit import CameraModelOptions, calibrate_camera

    options = CameraModelOptions(
        fix_k3=args.fix_k3,
        rational=args.rational,
        zero_tangent=args.zero_tangent,
        fix_aspect=args.fix_aspect,
        fix_principal_point=args.fix_principal_point,
    )
    print(f"calibrating from {len(images)} views ...", file=sys.stderr, flush=True)
    fit = calibrate_camera(images, objects, size, options)
    if not bool(fit.solver.converged):
        print(
            f"diffprocam calibrate camera: warning: not converged after {int(fit.solver.iterations)} steps "
            f"({fit.solver.reason}); the model may have more parameters than these views determine "
            "(e.g. --rational with few views): try --fix-k3, or more views with the board near the corners",
            file=sys.stderr,
        )
    for i in fit.outlier_views:
        print(
            f"diffprocam calibrate camera: warning: outlier view {names[i]}: rms {fit.view_rms[i]:.3f} px "
            f"(median {np.median(fit.view_rms):.3f} px); check it and consider dropping it",
            file=sys.stderr,
        )
    views = [
        {"image": name, "corners": len(uv), "rms_px": float(rms), "outlier": i in fit.outlier_views}
        for i, (name, uv, rms) in enumerate(zip(names, images, fit.view_rms, strict=True))
    ]
    model = {
        "board": {"kind": kind, "size": [cols, rows], "square_m": args.square},
        "options": dataclasses.asdict(options),
        "solver": {
            "converged": bool(fit.solver.converged),
            "reason": fit.solver.reason,
            "iterations": int(fit.solver.iterations),
        },
    }
    save(
        Calibration(
            fit.camera, rms_px={"camera": fit.rms}, std=fit.std, views=views, extra={"calibration": model}
        ),
        args.out,
    )
    if args.plot is not None:
        plot_coverage(args.plot, fit, images, size)
    summary = {
        "out": str(args.out),
        "views": len(images),
        "rms_px": fit.rms,
        "K": np.asarray(fit.camera.K).tolist(),
        "dist": np.asarray(fit.camera.dist).tolist(),
        "std": fit.std,
        "outlier_views": [names[i] for i in fit.outlier_views],
    }
    if args.json:
        print(json.dumps(summary))
    else:
        cam = fit.camera
        print(
            f"rms {fit.rms:.4f} px over {len(images)} views; fx {float(cam.fx):.3f} ± {fit.std['fx']:.3f}, "
            f"fy {float(cam.fy):.3f} ± {fit.std['fy']:.3f}, cx {float(cam.cx):.3f} ± {fit.std['cx']:.3f}, "
            f"cy {float(cam.cy):.3f} ± {fit.std['cy']:.3f}; wrote {args.out}"
        )
    return 0


def plot_coverage(path: pathlib.Path, fit, images, size) -> None:
    """PNG: detected corners of every view over the image (coverage), and the residual vectors magnified."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    width, height = size
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    colours = plt.cm.viridis(np.linspace(0, 1, len(images)))
    for uv, colour in zip(images, colours, strict=True):
        left.plot(uv[:, 0], uv[:, 1], ".", color=colour, markersize=3)
    left.set_title(f"corner coverage, {len(images)} views")
    errors = np.concatenate([fit.residuals[i, : len(uv)] for i, uv in enumerate(images)])
    points = np.concatenate(images)
    scale = 0.05 * max(width, height) / max(float(np.percentile(np.linalg.norm(errors, axis=1), 95)), 1e-9)
    right.quiver(
        points[:, 0],
        points[:, 1],
        errors[:, 0] * scale,
        errors[:, 1] * scale,
        np.linalg.norm(errors, axis=1),
        angles="xy",
        scale_units="xy",
        scale=1,
        cmap="magma",
    )
    right.set_title(f"residuals (projected - detected) x{scale:.0f}, rms {fit.rms:.3f} px")
    for axis in (left, right):
        axis.set_xlim(-0.5, width - 0.5)
        axis.set_ylim(height - 0.5, -0.5)
        axis.set_aspect("equal")
        axis.set_xlabel("u (px)")
        axis.set_ylabel("v (px)")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
