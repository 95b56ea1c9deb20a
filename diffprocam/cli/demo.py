"""``diffprocam demo``: the main job on the simulated rig (``runtime.demo``)."""

import argparse
import json
import pathlib
import sys

from .arguments import output_path

EXAMPLE = """\
example:
  diffprocam demo --out out/demo          # what `make demo` runs; then open out/demo/report.md

Simulates Gray-code captures of a chessboard on the default camera + lens-shifted projector rig,
calibrates the rig from them (diffprocam calibrate procam), measures the calibration against the truth,
runs the live projection-mapping loop on a moving scene with the estimated calibration, renders what the
camera sees of the projected result, and writes report.md with the numbers and pictures.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="end to end on the simulated rig: capture, calibrate, project live, write report.md",
        description="Capture, calibrate and project live on the simulated rig, and write report.md with "
        "the calibration errors, the loop's timings and pictures.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/demo"), help="output folder")
    parser.add_argument("--views", type=int, default=9, help="board poses to capture (default 9)")
    parser.add_argument("--frames", type=int, default=150, help="live frames to run (default 150)")
    parser.add_argument("--seed", type=int, default=0, help="board poses, noise and scene (default 0)")
    parser.add_argument(
        "--scale", type=float, default=1.0, help="image size factor of the simulated rig (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from runtime.demo import run_demo

    output_path(args.out, folder=True)
    summary = run_demo(args.out, views=args.views, frames=args.frames, seed=args.seed, scale=args.scale,
                       log=lambda line: print(line, file=sys.stderr, flush=True))  # fmt: skip
    if args.json:
        print(json.dumps(summary))
    return 0
