"""``diffprocam fit direct``: the direct depth-camera → projector matrix from a CSV of correspondences."""

import argparse
import json
import pathlib
import sys
import warnings

import jax
import numpy as np

from . import CommandError
from .arguments import image_size

COLUMNS = ("x_c", "y_c", "d_c", "x_p", "y_p")

EXAMPLE = """\
example:
  diffprocam fit direct corr.csv --projector 1280x800 --out direct.json --model direct+distortion

corr.csv has a header row naming the columns x_c,y_c,d_c,x_p,y_p (depth-camera pixel, its z-depth in
metres, the projector pixel lighting that point; other columns are ignored) and one correspondence per
row, at least 6. Rows whose depth is 0, negative, NaN or inf mean "no measurement" and are skipped.
Models: direct (the 3x4 matrix of the Kinect report), direct+distortion (plus a projector-side radial
term a 3x4 matrix cannot express), affine (the report's depth-free baseline; give it a --threshold of
its own error, tens of pixels). RANSAC rejects gross outliers, then Levenberg-Marquardt minimises the
error in projector pixels. The output is a diffprocam.direct/1 file with M (||M||_F = 1, positive
projector depth), rms_px over the inliers, inliers and n.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "direct",
        help="fit the direct depth->projector matrix to x_c,y_c,d_c,x_p,y_p correspondences",
        description="Fit the direct depth-camera -> projector matrix (RANSAC, then LM on projector pixels).",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "csv", type=pathlib.Path, help="correspondences: CSV with columns x_c,y_c,d_c,x_p,y_p"
    )
    parser.add_argument("--projector", type=image_size, required=True, help="projector size WIDTHxHEIGHT")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output diffprocam.direct/1 JSON")
    parser.add_argument(
        "--model", choices=("direct", "affine", "direct+distortion"), default="direct", help="default: direct"
    )
    parser.add_argument(
        "--threshold", type=float, default=4.0, help="inlier threshold in projector pixels (default 4)"
    )
    parser.add_argument("--no-ransac", dest="robust", action="store_false", help="use every correspondence")
    parser.add_argument("--seed", type=int, default=0, help="RANSAC seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run)


def read_correspondences(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``(uv_c (n, 2), depth (n,), uv_p (n, 2), skipped)`` from the CSV; rows without depth are skipped.

    Errors name the file and line.
    """
    from ..io.csv_columns import read_csv_columns

    data, lines = read_csv_columns(path, COLUMNS)
    bad_pixel = ~np.all(np.isfinite(data[:, [0, 1, 3, 4]]), axis=1)
    if bad_pixel.any():
        raise CommandError(f"{path}: line {lines[bad_pixel][0]}: non-finite pixel coordinate")
    has_depth = np.isfinite(data[:, 2]) & (data[:, 2] > 0)  # DESIGN §1: 0, NaN and inf mean "no measurement"
    skipped = int(np.sum(~has_depth))
    if not has_depth.any():
        raise CommandError(f"{path}: no correspondences with a valid depth ({skipped} rows without one)")
    data = data[has_depth]
    return data[:, 0:2], data[:, 2], data[:, 3:5], skipped


def run(args) -> int:
    jax.config.update("jax_enable_x64", True)
    from ..fit import fit_direct_matrix
    from ..io import DirectCalibration, save

    if not args.threshold > 0:
        raise CommandError(f"--threshold: expected a positive number of pixels, got {args.threshold}")
    uv_c, depth, uv_p, skipped = read_correspondences(args.csv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = fit_direct_matrix(
            uv_c, depth, uv_p, args.projector, model=args.model, threshold_px=args.threshold,
            robust=args.robust, seed=args.seed,
        )  # fmt: skip
    for warning in caught:
        print(f"diffprocam fit direct: warning: {warning.message}", file=sys.stderr)
    n, inliers = len(depth), int(fit.inliers.sum())
    extra = {
        "mean_px": fit.mean_px,
        "threshold_px": fit.threshold_px,
        "ransac": bool(args.robust),
        "ransac_iterations": fit.ransac_iterations,
        "lm_iterations": fit.lm_iterations,
        "converged": fit.converged,
        "rows_without_depth": skipped,
    }
    width, height = args.projector
    calibration = DirectCalibration(
        np.asarray(fit.model.M),
        width,
        height,
        fit.rms_px,
        inliers,
        n,
        args.model,
        fit.model.distortion_dict(),
        extra,
    )
    save(calibration, args.out)
    if args.json:
        print(json.dumps({"out": str(args.out), "model": args.model, "rms_px": fit.rms_px, "inliers": inliers,
                          "n": n, **extra}))  # fmt: skip
    else:
        print(
            f"direct {args.model}: rms {fit.rms_px:.3f} px (mean {fit.mean_px:.3f}) over {inliers}/{n} "
            f"correspondences -> {args.out}"
        )
    return 0
