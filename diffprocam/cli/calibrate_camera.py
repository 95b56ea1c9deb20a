"""``diffprocam calibrate camera``: intrinsics and distortion from images of a chessboard or ChArUco board.

A shell over :func:`diffprocam.pipelines.calibrate_camera`.
"""

import argparse
import json
import pathlib
import sys

import numpy as np

from .arguments import output_path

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


def board_spec(text: str) -> str:
    """``--board``: checked here so that a typo is a usage error before any image is read."""
    from ..boards import BoardSpecError, parse_board_size

    try:
        parse_board_size(text)
    except BoardSpecError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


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


def run(args) -> int:
    from ..boards import Board
    from ..fit import CameraModelOptions
    from ..io import save
    from ..pipelines import calibrate_camera

    output_path(args.out)
    if args.plot is not None:
        output_path(args.plot, "--plot")
    board = Board.parse(args.board, args.square, args.marker, args.dictionary)
    options = CameraModelOptions(
        fix_k3=args.fix_k3,
        rational=args.rational,
        zero_tangent=args.zero_tangent,
        fix_aspect=args.fix_aspect,
        fix_principal_point=args.fix_principal_point,
    )
    calibration = calibrate_camera(
        args.images,
        board,
        options,
        plot=args.plot,
        progress=lambda text: print(text, file=sys.stderr, flush=True),
    )
    solver = calibration.extra["calibration"]["solver"]
    if not solver["converged"]:
        print(
            f"diffprocam calibrate camera: warning: not converged after {solver['iterations']} steps "
            f"({solver['reason']}); the model may have more parameters than these views determine "
            "(e.g. --rational with few views): try --fix-k3, or more views with the board near the corners",
            file=sys.stderr,
        )
    view_rms = np.array([view["rms_px"] for view in calibration.views])
    outliers = [view for view in calibration.views if view["outlier"]]
    for view in outliers:
        print(
            f"diffprocam calibrate camera: warning: outlier view {view['image']}: rms {view['rms_px']:.3f} px "
            f"(median {np.median(view_rms):.3f} px); check it and consider dropping it",
            file=sys.stderr,
        )
    save(calibration, args.out)
    cam, std, rms = calibration.camera, calibration.std, calibration.rms_px["camera"]
    if args.json:
        summary = {
            "out": str(args.out),
            "views": len(calibration.views),
            "rms_px": rms,
            "K": np.asarray(cam.K).tolist(),
            "dist": np.asarray(cam.dist).tolist(),
            "std": std,
            "outlier_views": [view["image"] for view in outliers],
        }
        print(json.dumps(summary))
    else:
        print(
            f"rms {rms:.4f} px over {len(calibration.views)} views; fx {float(cam.fx):.3f} ± {std['fx']:.3f}, "
            f"fy {float(cam.fy):.3f} ± {std['fy']:.3f}, cx {float(cam.cx):.3f} ± {std['cx']:.3f}, "
            f"cy {float(cam.cy):.3f} ± {std['cy']:.3f}; wrote {args.out}"
        )
    return 0
