"""``diffprocam calibrate procam``: calibrate a camera + projector rig from a structured-light capture set.

A shell over :func:`diffprocam.pipelines.calibrate_procam` (the pipeline's docstring has the method).
Writes ``diffprocam.calibration/1`` with standard deviations, per-view residuals and decode coverage,
warnings, and next to it ``<out>.uncertainty.png`` (projector-space 1σ of the camera-pixel + depth →
projector-pixel mapping) and ``<out>.residuals.png``.
"""

import argparse
import json
import pathlib
import sys
import tempfile
import time

from .arguments import output_path
from .capture import add_import_options, check_import_options, import_from_args

EXAMPLE = """\
examples:
  diffprocam simulate procam --out capture/ --views 9
  diffprocam calibrate procam capture/ --out rig.json --cross-validate
  diffprocam calibrate procam capture/ --out rig.json --camera camera.json --json
  diffprocam calibrate procam capture/ --out rig.json --dense-points --corners subpix
  diffprocam calibrate procam capture/ --out rig.json --distortion camera=k1k2p1p2,projector=auto --next-pose
  diffprocam calibrate procam sample_data/ --layout opencv-graycode --projector 1024x768 --board 9x7 \
      --square 0.075 --out rig.json       # an OpenCV GrayCodePattern capture, as shipped

The capture folder is any diffprocam.capture/1 set (capture.json + one folder per board pose holding the
camera image of every pattern in the manifest): complementary Gray codes or positives with white and
black, any subset of bits. The board is read from capture.json ("inner_corners", "square_m").
With --layout the capture is another tool's, imported on the fly as `diffprocam capture import` does
(see its --help; --projector, --board and --square are then required).
--camera keeps a calibrated camera's intrinsics fixed (recommended with few or weakly tilted views).
Each device's distortion terms are chosen from the data unless --distortion forces them (see
docs/uncertainty.md); the choice and its evidence are printed and stored in the file.
Output: rig.json (diffprocam.calibration/1), rig.uncertainty.png (mapping 1σ at three depths; with
--cross-validate also the disjoint-view difference), rig.residuals.png, rig.next_pose.png (--next-pose).
"""


# the names of diffprocam.fit.DISTORTION_MODELS, spelled out so that --help does not import JAX
_MODELS = ("none", "k1", "k1k2", "k1k2k3", "k1k2p1p2", "k1k2p1p2k3")


def _distortion(text: str):
    """``auto``, a model name, or ``camera=MODEL,projector=MODEL`` (argparse type)."""
    if "=" not in text:
        if text != "auto" and text not in _MODELS:
            raise argparse.ArgumentTypeError(
                f"expected auto, one of {', '.join(_MODELS)} or camera=MODEL,projector=MODEL"
            )
        return text
    models = {}
    for part in text.split(","):
        device, _, model = part.partition("=")
        if device not in ("camera", "projector") or (model != "auto" and model not in _MODELS):
            raise argparse.ArgumentTypeError(f"{part!r}: expected camera=MODEL or projector=MODEL, MODEL one of "
                                             f"auto, {', '.join(_MODELS)}")  # fmt: skip
        models[device] = model
    return models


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
        help="leave-one-view-out prediction error of the projector corners, and the mapping difference of "
        "two calibrations from disjoint views against their uncertainties",
    )
    parser.add_argument(
        "--distortion",
        type=_distortion,
        default="auto",
        metavar="MODEL",
        help="distortion terms to estimate: auto (default: chosen per device from the data, evidence in the "
        f"file), one of {', '.join(_MODELS)} for both devices, or camera=MODEL,projector=MODEL",
    )
    parser.add_argument(
        "--criterion",
        choices=("aic", "bic"),
        default="aic",
        help="information criterion of the automatic choice (default aic)",
    )
    parser.add_argument(
        "--next-pose",
        action="store_true",
        help="also advise where to hold the board next (a line and <out>.next_pose.png)",
    )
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
    add_import_options(parser, required=False)
    parser.set_defaults(handler=run)


def run(args) -> int:
    from ..io import save
    from ..pipelines import calibrate_procam, next_pose_figure_path, procam_figure_paths

    check_import_options(args)
    started = time.perf_counter()

    def progress(text: str) -> None:
        print(
            f"calibrate procam: [{time.perf_counter() - started:5.1f} s] {text}", file=sys.stderr, flush=True
        )

    output_path(args.out)
    figures = args.out.with_suffix("")
    capture, skipped = args.capture, []
    if args.layout is not None:
        # the imported set lives as long as this call (the object's finalizer removes the folder)
        imported = tempfile.TemporaryDirectory(prefix="diffprocam-capture-")
        capture = pathlib.Path(imported.name) / "capture"
        skipped = import_from_args(args, args.capture, capture, "calibrate procam").extra["import"]["skipped"]
    calibration = calibrate_procam(
        capture,
        camera=args.camera,
        distortion=args.distortion,
        criterion=args.criterion,
        next_pose=args.next_pose,
        window=args.window,
        corners=args.corners,
        dense_points=args.dense_points,
        min_contrast=args.min_contrast,
        cross_validation=args.cross_validate,
        figures=figures,
        progress=progress,
    )
    save(calibration, args.out)
    extra = calibration.extra
    for note in extra["warnings"]:
        print(f"diffprocam calibrate procam: warning: {note}", file=sys.stderr)
    paths = procam_figure_paths(figures) + ((next_pose_figure_path(figures),) if args.next_pose else ())
    progress(
        f"wrote {args.out}, {', '.join(path.name for path in paths)} in {time.perf_counter() - started:.1f} s"
    )
    if args.json:
        projector, std = calibration.projector, calibration.std["parameters"]
        summary = {"out": str(args.out), "views_used": sum(v["used"] for v in calibration.views),
                   "rms_px": calibration.rms_px,
                   "projector": {"fx": float(projector.fx), "fy": float(projector.fy),
                                 "cx": float(projector.cx), "cy": float(projector.cy)},
                   "std": {k: std[k] for k in ("projector.fx", "projector.cy", "camera.fx")},
                   "warnings": list(extra["warnings"]), "figures": [str(f) for f in paths]}  # fmt: skip
        summary["distortion"] = extra["options"]["distortion"]
        if "cross_validation" in extra:
            summary["cross_validation_px"] = extra["cross_validation"]["held_out_projector_rms_px"]
            if "difference" in extra["cross_validation"]:
                summary["cross_validation_difference_ratio"] = extra["cross_validation"]["difference"][
                    "median_ratio"
                ]
        if "next_pose" in extra:
            summary["next_pose"] = extra["next_pose"]["advice"]
        if args.layout is not None:
            summary["skipped_views"] = [entry["view"] for entry in skipped]
        print(json.dumps(summary))
    return 0
