"""``diffprocam fit``: fit a model to correspondences in a CSV file."""

import argparse
import importlib

_FIT_MODULES = ("fit_direct", "fit_trifocal")

EXAMPLES = """\
examples:
  diffprocam fit direct corr.csv --projector 1280x800 --out direct.json
  diffprocam fit direct corr.csv --projector 1280x800 --out direct.json --model direct+distortion
  diffprocam fit trifocal triplets.csv --out tri.json

direct: the 3x4 matrix taking a depth-camera pixel and its depth to the projector pixel that lights it,
from rows x_c,y_c,d_c,x_p,y_p (for example the circles of `diffprocam patterns circles`); `diffprocam
warp --calib direct.json` uses it. trifocal: the trifocal tensor of two cameras and a projector, from
rows x1,y1,x2,y2,x3,y3 (for example the corners of `diffprocam patterns checker`).
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fit",
        help="fit a direct depth->projector matrix or a trifocal tensor to a CSV",
        description="Fit a model of the rig to correspondences in a CSV file, rejecting gross outliers.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fit_subparsers = parser.add_subparsers(dest="fit_command", metavar="MODEL", required=True)
    for name in _FIT_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(fit_subparsers)
