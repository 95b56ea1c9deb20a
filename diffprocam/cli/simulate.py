"""``diffprocam simulate``: synthetic capture sets and RGB-D sequences with their ground truth."""

import argparse
import json
import pathlib
import sys

from . import CommandError
from .arguments import output_path

EXAMPLE = """\
examples:
  diffprocam simulate procam --out capture/ --views 9 --seed 0
  diffprocam calibrate procam capture/ --out rig.json        # compare with capture/truth.json
  diffprocam simulate rgbd --out seq/ --frames 60 --seed 1

procam renders a calibration board held in --views poses (0.5-1 m, tilted up to 35 deg, whole sheet
inside the camera and the projector) lit by each image of a pattern set (the project's Gray code, or
the images described by --patterns DIR/patterns.json) on the default 1280x960 camera + 1280x800
projector rig, and writes a diffprocam.capture/1 set (capture.json, view_XX/<pattern file>.png) and
truth.json (diffprocam.calibration/1 of the true rig; the board pose of every view in "views").
rgbd renders a ball, a box and a person-sized cylinder moving in front of a wall on a Kinect-v2-like
depth camera: depth/NNNNNN.png (uint16 millimetres, 0 = no measurement), colour/NNNNNN.png
(1920x1080), registered/NNNNNN.png (colour on the depth pixels) and truth.json.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="render synthetic capture sets and RGB-D sequences",
        description="Render synthetic data from the built-in simulated rigs, with ground truth.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = parser.add_subparsers(dest="simulate_command", metavar="RIG", required=True)
    procam = kinds.add_parser(
        "procam",
        help="a projector-camera calibration capture set + truth.json",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    procam.add_argument("--out", type=pathlib.Path, required=True, help="output capture folder")
    procam.add_argument("--views", type=int, default=9, help="board poses (default 9)")
    procam.add_argument("--seed", type=int, default=0, help="poses and noise (default 0)")
    procam.add_argument(
        "--patterns", type=pathlib.Path, help="folder with patterns.json to render instead of Gray code"
    )
    _common(procam, supersample=3)
    procam.set_defaults(handler=run_procam)
    rgbd = kinds.add_parser(
        "rgbd",
        help="a depth + colour sequence of moving objects + truth.json",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rgbd.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    rgbd.add_argument("--frames", type=int, default=30, help="number of frames (default 30)")
    rgbd.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    rgbd.add_argument("--seed", type=int, default=0, help="object paths and noise (default 0)")
    _common(rgbd, supersample=1)
    rgbd.set_defaults(handler=run_rgbd)


def _common(parser, supersample: int) -> None:
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="image size factor of every device, same optics (default 1; 0.5 for quick runs)",
    )
    parser.add_argument(
        "--supersample",
        type=int,
        default=supersample,
        help=f"rays per pixel side for anti-aliasing (default {supersample})",
    )
    parser.add_argument(
        "--noise", type=float, default=1.0, help="camera noise sigma in grey levels (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _as_flag(error) -> CommandError:
    """A pipeline's setting error worded for the flag that set it (the flags carry the settings' names)."""
    return CommandError(f"--{error.parameter}: {error.reason}")


def run_procam(args) -> int:
    from ..pipelines import SettingError, simulate_procam_capture

    output_path(args.out, folder=True)
    try:
        manifest = simulate_procam_capture(
            args.out, views=args.views, seed=args.seed, scale=args.scale, noise=args.noise,
            supersample=args.supersample, patterns=args.patterns, progress=_say,
        )  # fmt: skip
    except SettingError as error:
        raise _as_flag(error) from None
    if args.json:
        summary = {
            "out": str(args.out),
            "views": len(manifest.views),
            "images_per_view": len(manifest.patterns.images),
        }
        print(json.dumps(summary))
    else:
        print(f"wrote {len(manifest.views)} views of {len(manifest.patterns.images)} images, capture.json and "
              f"truth.json to {args.out}")  # fmt: skip
    return 0


def run_rgbd(args) -> int:
    from ..pipelines import SettingError, simulate_rgbd_sequence

    output_path(args.out, folder=True)
    try:
        simulate_rgbd_sequence(
            args.out, frames=args.frames, fps=args.fps, seed=args.seed, scale=args.scale, noise=args.noise,
            supersample=args.supersample, progress=_say,
        )  # fmt: skip
    except SettingError as error:
        raise _as_flag(error) from None
    if args.json:
        print(json.dumps({"out": str(args.out), "frames": args.frames}))
    else:
        print(f"wrote {args.frames} depth, colour and registered colour frames and truth.json to {args.out}")
    return 0
