"""``diffprocam fit trifocal``: the trifocal tensor of two cameras and a projector from pixel triplets."""

import argparse
import json
import pathlib

import jax
import numpy as np

from . import CommandError

COLUMNS = ("x1", "y1", "x2", "y2", "x3", "y3")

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


def read_triplets(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns ``x1 … y3`` of a CSV file as three ``(n, 2)`` arrays; errors name the file and line."""
    from ..io.csv_columns import read_csv_columns

    data, lines = read_csv_columns(path, COLUMNS)
    non_finite = ~np.all(np.isfinite(data), axis=1)
    if non_finite.any():
        raise CommandError(f"{path}: line {lines[non_finite][0]}: non-finite value")
    if len(data) < 7:
        raise CommandError(f"{path}: the trifocal tensor needs at least 7 correspondences, got {len(data)}")
    return data[:, 0:2], data[:, 2:4], data[:, 4:6]


def run(args) -> int:
    jax.config.update("jax_enable_x64", True)
    from ..fit.trifocal import fit_trifocal
    from ..io import TrifocalCalibration, save

    if not args.threshold > 0:
        raise CommandError(f"--threshold: expected a positive number of pixels, got {args.threshold}")
    x1, x2, x3 = read_triplets(args.csv)
    fit = fit_trifocal(
        x1, x2, x3, method=args.method, robust=args.robust, threshold_px=args.threshold, seed=args.seed
    )
    n, inliers = len(x1), int(np.sum(np.asarray(fit.inliers)))
    calibration = TrifocalCalibration(
        np.asarray(fit.T),
        np.asarray(fit.P),
        float(fit.rms_px),
        inliers,
        n,
        {"method": args.method, "robust": fit.robust},
    )
    save(calibration, args.out)
    summary = {
        "out": str(args.out),
        "method": args.method,
        "robust": fit.robust,
        "rms_px": float(fit.rms_px),
        "inliers": inliers,
        "n": n,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        robust = " (RANSAC)" if fit.robust else ""
        print(
            f"trifocal {args.method}{robust}: rms {fit.rms_px:.4f} px over {inliers}/{n} triplets -> {args.out}"
        )
    return 0
