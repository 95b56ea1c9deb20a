"""``diffprocam patterns``: write structured-light pattern images and their ``patterns.json``.

Each kind is a subcommand: ``graycode`` and ``circles`` here, ``phase`` (``cli/patterns_phase.py``) and
``checker`` (``cli/patterns_checker.py``). Building the parser imports nothing heavy; the handlers
import OpenCV and the pattern generators.
"""

import argparse
import pathlib

from .arguments import image_size, output_path
from .patterns_output import print_summary, write_pattern_set

GROUP_EXAMPLES = """\
examples:
  diffprocam patterns graycode --projector 1280x800 --out patterns/
  diffprocam patterns phase --projector 1280x800 --out patterns/ --steps 8 --period 16
  diffprocam patterns circles --projector 1280x800 --out circles/ --frames 40
  diffprocam patterns checker --projector 1280x800 --out checker/ --inner-corners 9x6

Every kind writes its images and a patterns.json (diffprocam.patterns/1) naming each file's role;
`diffprocam patterns KIND --help` says what each image is and what to do with the captures.
"""

GRAYCODE_EXAMPLE = """\
example:
  diffprocam patterns graycode --projector 1280x800 --out patterns/

writes white.png, black.png and, per Gray-code bit b of each axis, x<b>.png and x<b>_inv.png
(columns) and y<b>.png and y<b>_inv.png (rows), plus patterns.json (diffprocam.patterns/1) that names
each file's role. Project them full-screen in any order and capture one camera image per file.
"""

CIRCLES_EXAMPLE = """\
example:
  diffprocam patterns circles --projector 1280x800 --out circles/ --frames 40 --radius 12

writes black.png and circles_000.png ... : three filled circles per frame, red, green and blue, at
random projector positions at least 6 radii apart, on black, plus patterns.json (diffprocam.patterns/1,
kind "circles") whose entries list each frame's circle centres in projector pixels (red, green, blue).
Project black.png and each frame onto the scene, capture a colour image and a depth image of each, and
pair the circles the camera finds with these centres (diffprocam.structured_light.circle_correspondences):
rows x_c,y_c,d_c,x_p,y_p for `diffprocam fit direct`.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "patterns",
        help="write structured-light pattern images",
        description="Write the images to project for a capture, with a patterns.json manifest.",
        epilog=GROUP_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = parser.add_subparsers(dest="patterns_command", metavar="KIND", required=True)
    gray = kinds.add_parser(
        "graycode",
        help="Gray-code stripes (OpenCV GrayCodePattern compatible) with complements, white and black",
        description="Write a Gray-code pattern set and its patterns.json manifest.",
        epilog=GRAYCODE_EXAMPLE,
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
    from .patterns_phase import register_phase

    register_phase(kinds)
    circles = kinds.add_parser(
        "circles",
        help="red, green and blue circles at known projector positions (direct-matrix correspondences)",
        description="Write coloured-circle pattern frames and their patterns.json manifest.",
        epilog=CIRCLES_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    circles.add_argument("--projector", type=image_size, required=True, help="projector size WIDTHxHEIGHT")
    circles.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    circles.add_argument("--frames", type=int, default=40, help="circle frames, 3 circles each (default 40)")
    circles.add_argument(
        "--radius", type=float, default=12.0, help="circle radius, projector px (default 12)"
    )
    circles.add_argument("--seed", type=int, default=0, help="seed of the random positions (default 0)")
    circles.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    circles.set_defaults(handler=run_circles)
    from .patterns_checker import register_checker

    register_checker(kinds)


def run_graycode(args) -> int:
    from ..structured_light import gray_code_patterns

    output_path(args.out, folder=True)

    width, height = args.projector
    images, manifest = gray_code_patterns(width, height, tuple(args.axes), args.complementary)
    write_pattern_set(args.out, images, manifest)
    print_summary(args, manifest)
    return 0


def run_circles(args) -> int:
    from . import CommandError

    output_path(args.out, folder=True)

    width, height = args.projector
    if args.frames < 1:
        raise CommandError(f"--frames: expected at least 1 frame, got {args.frames}")
    if not args.radius > 0:
        raise CommandError(f"--radius: expected a positive radius in projector pixels, got {args.radius}")
    # three centres 6 radii apart, 2 radii from the edges: the image must hold a 12-radius span
    if min(width, height) < 16 * args.radius:
        raise CommandError(
            f"--radius: {args.radius:g} px circles do not fit three to a {width}x{height} frame "
            f"(the shorter side must be at least 16 radii)"
        )
    import numpy as np

    from ..structured_light import circle_patterns

    images, manifest = circle_patterns(width, height, args.frames, args.radius, args.seed)
    bgr = np.ascontiguousarray(images[..., ::-1])  # the PNGs hold RGB; OpenCV writes BGR arrays
    write_pattern_set(args.out, bgr, manifest)
    print_summary(args, manifest, frames=args.frames)
    return 0
