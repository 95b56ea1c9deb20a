"""``diffprocam patterns``: write structured-light pattern images and their ``patterns.json``."""

import argparse
import json
import pathlib

import cv2

from ..io import save
from .arguments import image_size

EXAMPLE = """\
example:
  diffprocam patterns graycode --projector 1280x800 --out patterns/

writes white.png, black.png and, per Gray-code bit b of each axis, x<b>.png and x<b>_inv.png
(columns) and y<b>.png and y<b>_inv.png (rows), plus patterns.json (diffprocam.patterns/1) that names
each file's role. Project them full-screen in any order and capture one camera image per file.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser("patterns", help="write structured-light pattern images")
    kinds = parser.add_subparsers(dest="patterns_command", metavar="KIND", required=True)
    gray = kinds.add_parser(
        "graycode",
        help="Gray-code stripes (OpenCV GrayCodePattern compatible) with complements, white and black",
        description="Write a Gray-code pattern set and its patterns.json manifest.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    gray.add_argument("--projector", type=image_size, required=True, help="projector size WIDTHxHEIGHT")
    gray.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    gray.add_argument(
        "--axes", choices=("xy", "x", "y"), default="xy", help="columns, rows or both (default xy)"
    )
    gray.add_argument(
        "--no-complements",
        dest="complementary",
        action="store_false",
        help="positive images only (decoded against white/black)",
    )
    gray.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    gray.set_defaults(handler=run_graycode)
    from .patterns_checker import register_checker
    from .patterns_phase import register_phase

    register_phase(kinds)
    register_checker(kinds)


def run_graycode(args) -> int:
    from ..structured_light import gray_code_patterns

    width, height = args.projector
    images, manifest = gray_code_patterns(width, height, tuple(args.axes), args.complementary)
    args.out.mkdir(parents=True, exist_ok=True)
    for image, entry in zip(images, manifest.images, strict=True):
        if not cv2.imwrite(str(args.out / entry.file), image):
            raise OSError(f"could not write {args.out / entry.file}")
    save(manifest, args.out / "patterns.json")
    if args.json:
        print(
            json.dumps({"out": str(args.out), "images": len(manifest.images), "projector": [width, height]})
        )
    return 0
