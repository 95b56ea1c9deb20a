"""``diffprocam fit trifocal``: the trifocal tensor of two cameras and a projector from pixel triplets."""

import argparse
import json
import pathlib

from . import CommandError
from .arguments import output_path

EXAMPLE = """\
example:
  diffprocam fit trifocal corr.csv --method gold --out tri.json

corr.csv has a header row naming the columns x1,y1,x2,y2,x3,y3 (pixels of one point in views 1, 2 and
3; other columns are ignored) and one matched point per row, at least 7 rows. View 3 is usually the
projector. Without --ransac/--no-ransac the fit switches to RANSAC by itself when a first non-robust fit
shows gross outliers. The output is a diffprocam.trifocal/1 file with T (T[i][j][k] = T_i^jk), the
cameras P (P[0] = [I | 0], a projective frame), rms_px (per-point 2-D RMS over the three views and the
inliers), inliers and n.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "trifocal",
        help="fit the trifocal tensor of three views (two cameras + projector) to x1,y1,x2,y2,x3,y3",
        description="Fit the trifocal tensor of three views to matched pixels (Hartley & Zisserman ch. 16).",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("csv", type=pathlib.Path, help="correspondences: CSV with columns x1,y1,x2,y2,x3,y3")
    parser.add_argument(
        "--method",
        choices=("linear", "algebraic", "gold"),
        default="gold",
        help="linear (H&Z 16.1), algebraic (16.2) or gold: maximum likelihood (16.3, default)",
    )
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output diffprocam.trifocal/1 JSON")
    robust = parser.add_mutually_exclusive_group()
    robust.add_argument("--ransac", dest="robust", action="store_const", const=True, help="always use RANSAC")
    robust.add_argument(
        "--no-ransac", dest="robust", action="store_const", const=False, help="use every correspondence"
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=3.0,
        help="inlier threshold: a triplet's 2-D RMS reprojection error in pixels (default 3; use about 3σ of the matching noise)",
    )
    parser.add_argument("--seed", type=int, default=0, help="RANSAC seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run, robust=None)


def run(args) -> int:
    from ..io import save
    from ..pipelines import SettingError, fit_trifocal

    output_path(args.out)
    try:
        calibration = fit_trifocal(
            args.csv, method=args.method, robust=args.robust, threshold_px=args.threshold, seed=args.seed
        )
    except SettingError as error:
        raise CommandError(f"--threshold: {error.reason}") from None
    save(calibration, args.out)
    c, robust = calibration, calibration.extra["robust"]
    summary = {
        "out": str(args.out),
        "method": args.method,
        "robust": robust,
        "rms_px": c.rms_px,
        "inliers": c.inliers,
        "n": c.n,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"trifocal {args.method}{' (RANSAC)' if robust else ''}: rms {c.rms_px:.4f} px over "
            f"{c.inliers}/{c.n} triplets -> {args.out}"
        )
    return 0
