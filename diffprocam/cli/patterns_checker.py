"""``diffprocam patterns checker``: a projected checkerboard for calibrating a stereo pair + projector.

Hooked into ``diffprocam patterns`` (``cli/patterns.py``) through :func:`register_checker`.
"""

import argparse
import json
import pathlib

import cv2

from ..io import save
from .arguments import image_size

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

    width, height = args.projector
    image, corners, manifest = checker_pattern(width, height, args.inner_corners, args.square)
    args.out.mkdir(parents=True, exist_ok=True)
    entry = manifest.images[0]
    if not cv2.imwrite(str(args.out / entry.file), image):
        raise OSError(f"could not write {args.out / entry.file}")
    save(manifest, args.out / "patterns.json")
    if args.json:
        summary = {
            "out": str(args.out),
            "projector": [width, height],
            "inner_corners": list(args.inner_corners),
            "square_px": entry.extra["square_px"],
            "corners": len(corners),
        }
        print(json.dumps(summary))
    return 0
