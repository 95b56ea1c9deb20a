"""``diffprocam capture import``: describe another tool's structured-light capture as a diffprocam.capture/1 set.

A shell over :func:`diffprocam.pipelines.import_capture`.
"""

import argparse
import json
import pathlib
import sys

from .arguments import image_size, output_path
from .calibrate_camera import board_spec

# diffprocam.pipelines.CAPTURE_LAYOUTS, written out so that building the parser does not import the pipelines
LAYOUTS = ("opencv-graycode",)

EXAMPLE = """\
examples:
  diffprocam capture import sample_data/ --layout opencv-graycode --projector 1024x768 --board 9x7 \\
      --square 0.075 --out capture/
  diffprocam calibrate procam capture/ --out rig.json --cross-validate

Layout opencv-graycode: one folder per board pose (capture_0/, capture_1/, ...) holding OpenCV
GrayCodePattern(W, H)'s images as kamino410/procam-calibration writes them: graycode_00.png ... with
ceil(log2 W) column bits then ceil(log2 H) row bits, most significant first, each a positive and an
inverted image, then white and black (42 images for 1024x768). --projector must be the size the patterns
were generated for. Views lacking images are skipped with a warning; when no view is complete, views with
every positive image plus white and black are kept. The views of OUT are links to the source folders
(copies where links cannot be made), so the images are not renamed.
"""


def add_import_options(parser: argparse.ArgumentParser, *, required: bool) -> None:
    """``--layout``, ``--projector``, ``--board``, ``--square``: what a foreign capture needs said."""
    group = parser.add_argument_group("for a capture of another tool (what its files do not say)")
    group.add_argument(
        "--layout", choices=LAYOUTS, required=required, help="how the source capture is laid out"
    )
    group.add_argument(
        "--projector", type=image_size, metavar="WxH", help="projector resolution the patterns were made for"
    )
    group.add_argument(
        "--board", type=board_spec, metavar="COLSxROWS", help="chessboard inner corners, e.g. 9x7"
    )
    group.add_argument("--square", type=float, help="chessboard square side in metres, e.g. 0.075")


def check_import_options(args) -> None:
    """``--projector``, ``--board`` and ``--square`` all with ``--layout``, none without it."""
    from . import CommandError

    names = ("projector", "board", "square")
    if args.layout is None:
        given = [f"--{name}" for name in names if getattr(args, name) is not None]
        if given:
            raise CommandError(f"{', '.join(given)}: only with --layout (a diffprocam.capture/1 folder "
                               "has them in capture.json)")  # fmt: skip
        return
    missing = [f"--{name}" for name in names if getattr(args, name) is None]
    if missing:
        raise CommandError(f"--layout {args.layout} needs {', '.join(missing)}")


def import_from_args(args, src, out, command: str):
    """Run :func:`~diffprocam.pipelines.import_capture` on ``src`` into ``out`` with the options of
    :func:`add_import_options`, printing each skipped view as a warning on stderr; returns the manifest."""
    from ..boards import Board
    from ..pipelines import import_capture

    check_import_options(args)

    def warn(text: str) -> None:
        print(f"diffprocam {command}: warning: {text}", file=sys.stderr, flush=True)

    board = Board.parse(args.board, square_m=args.square)
    return import_capture(src, args.layout, args.projector, board, out, progress=warn)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "capture",
        help="import another tool's structured-light capture",
        description="Capture sets of other tools, described as diffprocam.capture/1 without renaming their images.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    capture_subparsers = parser.add_subparsers(dest="capture_command", metavar="ACTION", required=True)
    parser = capture_subparsers.add_parser(
        "import",
        help="describe a capture of another tool as a diffprocam.capture/1 set (images not renamed)",
        description="Write OUT/capture.json and one link per board pose to the source folders.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("src", metavar="SRC", type=pathlib.Path, help="folder of view folders")
    parser.add_argument(
        "--out", type=pathlib.Path, required=True, help="capture folder to write (new or empty)"
    )
    add_import_options(parser, required=True)
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    output_path(args.out, folder=True)
    manifest = import_from_args(args, args.src, args.out, "capture import")
    skipped = manifest.extra["import"]["skipped"]
    if args.json:
        summary = {"out": str(args.out), "views": list(manifest.views), "images_per_view": len(manifest.patterns.images),
                   "skipped": [{"view": s["view"], "images": s["images"]} for s in skipped]}  # fmt: skip
        print(json.dumps(summary))
        return 0
    inverted = sum(image.inverted for image in manifest.patterns.images)
    print(f"wrote {args.out / 'capture.json'}: {len(manifest.views)} views of {len(manifest.patterns.images)} images "
          f"({inverted} inverted), projector {manifest.projector_width}x{manifest.projector_height}")  # fmt: skip
    print(f"  views: {', '.join(manifest.views)}")
    for entry in skipped:
        print(f"  skipped: {entry['view']} ({entry['images']} of {len(manifest.patterns.images)} images)")
    return 0
