"""``diffprocam patterns checker``: a projected checkerboard for calibrating a stereo pair + projector.

Hooked into ``diffprocam patterns`` (``cli/patterns.py``) through :func:`register_checker`.
"""

import argparse
import pathlib

from .arguments import image_size, output_path
from .patterns_output import print_summary, write_pattern_set

EXAMPLE = """\
example:
  diffprocam patterns checker --projector 1280x800 --out checker/ --inner-corners 9x6

writes checker.png, a checkerboard of whole-pixel squares centred on white, and patterns.json
(diffprocam.patterns/1, kind "checker") whose image entry lists inner_corners, square_px, origin_px
and the projector pixel of every inner corner in OpenCV order (integer = pixel centre, so the corners
sit at half-integers). Project it onto a plane held at several poses, find the corners in each
camera (cv2.findChessboardCornersSB) and pair them with these pixels: corner triplets for
`diffprocam fit trifocal` (x1,y1 left camera, x2,y2 right camera, x3,y3 projector).
"""


def register_checker(kinds) -> None:
    """Add the ``checker`` kind to ``diffprocam patterns``' subparsers."""
    parser = kinds.add_parser(
        "checker",
        help="a checkerboard with known projector corners (stereo + projector calibration)",
        description="Write a projected-checkerboard image and its patterns.json manifest.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--projector", type=image_size, required=True, help="projector size WIDTHxHEIGHT")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    parser.add_argument(
        "--inner-corners", type=image_size, default=(9, 6), help="inner corners COLSxROWS (default 9x6)"
    )
    parser.add_argument(
        "--square", type=int, help="square side in projector pixels (default: the largest that fits)"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run_checker)


def run_checker(args) -> int:
    from ..structured_light import checker_pattern

    output_path(args.out, folder=True)

    width, height = args.projector
    image, corners, manifest = checker_pattern(width, height, args.inner_corners, args.square)
    write_pattern_set(args.out, [image], manifest)
    print_summary(
        args,
        manifest,
        inner_corners=list(args.inner_corners),
        square_px=manifest.images[0].extra["square_px"],
        corners=len(corners),
    )
    return 0
