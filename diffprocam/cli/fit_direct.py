"""``diffprocam fit direct``: the direct depth-camera → projector matrix from a CSV of correspondences."""

import argparse
import json
import pathlib
import sys
import warnings

from . import CommandError
from .arguments import image_size, output_path

EXAMPLE = """\
example:
  diffprocam fit direct corr.csv --projector 1280x800 --out direct.json --model direct+distortion

corr.csv has a header row naming the columns x_c,y_c,d_c,x_p,y_p (depth-camera pixel, its z-depth in
metres, the projector pixel lighting that point; other columns are ignored) and one correspondence per
row, at least 6. Rows whose depth is 0, negative, NaN or inf mean "no measurement" and are skipped.
Models: direct (one 3x4 matrix M: projector pixel = (a/c, b/c) with (a, b, c) = M [x_c d_c, y_c d_c,
d_c, 1], no intrinsics needed), direct+distortion (plus a projector-side radial term a 3x4 matrix cannot
express), affine (a depth-free 2-D affine map of the camera pixel, a baseline; give it a --threshold of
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


def run(args) -> int:
    from ..io import save
    from ..pipelines import SettingError, fit_direct

    output_path(args.out)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            calibration = fit_direct(
                args.csv, args.projector, model=args.model, threshold_px=args.threshold, robust=args.robust,
                seed=args.seed,
            )  # fmt: skip
        except SettingError as error:
            raise CommandError(f"--threshold: {error.reason}") from None
    for warning in caught:
        print(f"diffprocam fit direct: warning: {warning.message}", file=sys.stderr)
    save(calibration, args.out)
    c, extra = calibration, calibration.extra
    if args.json:
        print(json.dumps({"out": str(args.out), "model": c.model, "rms_px": c.rms_px, "inliers": c.inliers,
                          "n": c.n, **extra}))  # fmt: skip
    else:
        print(
            f"direct {c.model}: rms {c.rms_px:.3f} px (mean {extra['mean_px']:.3f}) over {c.inliers}/{c.n} "
            f"correspondences -> {args.out}"
        )
    return 0
