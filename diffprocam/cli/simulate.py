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
  diffprocam simulate refine --out frames/

procam renders a calibration board held in --views poses (0.5-1 m, tilted up to 35 deg, whole sheet
inside the camera and the projector) lit by each image of a pattern set (the project's Gray code, or
the images described by --patterns DIR/patterns.json) on the default 1280x960 camera + 1280x800
projector rig, and writes a diffprocam.capture/1 set (capture.json, view_XX/<pattern file>.png) and
truth.json (diffprocam.calibration/1 of the true rig; the board pose of every view in "views").
refine renders frames of 1/f-noise content projected onto a table with boxes (640x480 RGB-D camera,
1280x800 projector): NNN/projector.png, NNN/camera.png, NNN/depth.png, truth.json and stale.json (the
projector bumped by --bump-deg and --bump-mm, its focal length 1 % off), the input of `diffprocam refine`.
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
    follow = kinds.add_parser(
        "follow",
        help="the person follower in closed loop on the simulated mobile robot (5 scripted walks)",
        description="Drive the simulated mobile robot after a person on scripted walks past obstacles: depth "
        "person tracker, follower on a 1 m target circle, laser corridor. Reports the distance error to the "
        "circle, collisions and the time without a track.",
        epilog="example:\n  diffprocam simulate follow --walks 5 --json\n"
        '--json prints one line: {"walks": [per walk], "frames", "mean_distance_error_m", "collisions", '
        '"min_clearance_m", "track_kept", "lost_track_s"}.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    follow.add_argument("--walks", type=int, default=5, help="how many of the 5 scripted walks (default 5)")
    follow.add_argument("--scale", type=float, default=1.0, help="depth image scale (default 1: 512x424)")
    follow.add_argument("--seed", type=int, default=0, help="depth noise (default 0)")
    follow.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    follow.set_defaults(handler=run_follow)
    refine = kinds.add_parser(
        "refine",
        help="frames of ordinary content on a table with boxes, a bumped stale.json and truth.json (for refine)",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    refine.add_argument("--out", type=pathlib.Path, required=True, help="output frames folder")
    refine.add_argument("--frames", type=int, default=4, help="content frames (default 4)")
    refine.add_argument("--seed", type=int, default=0, help="scene, content, bump and noise (default 0)")
    refine.add_argument(
        "--scale", type=float, default=1.0, help="image size factor (default 1: 640x480 camera)"
    )
    refine.add_argument(
        "--bump-deg", type=float, default=0.8, help="stale.json's projector rotation (default 0.8)"
    )
    refine.add_argument("--bump-mm", type=float, default=8.0, help="stale.json's projector shift (default 8)")
    refine.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    refine.set_defaults(handler=run_refine)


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


def run_refine(args) -> int:
    from ..pipelines import simulate_refine_frames

    output_path(args.out, folder=True)
    if args.frames < 3:
        raise CommandError(f"--frames: expected at least 3 frames, got {args.frames}")
    summary = simulate_refine_frames(args.out, frames=args.frames, seed=args.seed, scale=args.scale,
                                     bump_deg=args.bump_deg, bump_mm=args.bump_mm, progress=_say)  # fmt: skip
    if args.json:
        print(json.dumps(summary))
    else:
        error = summary["stale_error_px"]
        print(f"wrote {args.frames} frames, stale.json (mapping error {error['mean']:.1f} px mean) and truth.json "
              f"to {args.out}")  # fmt: skip
    return 0


def run_follow(args) -> int:
    from ..pipelines import simulate_follow

    try:
        summary, _ = simulate_follow(walks=args.walks, scale=args.scale, seed=args.seed, progress=_say)
    except ValueError as error:
        raise CommandError(f"--{error}") from None
    if args.json:
        print(json.dumps(summary))
    else:
        for walk in summary["walks"]:
            print(f"{walk['walk']}: distance error {walk['mean_distance_error_m']:.3f} m, "
                  f"{walk['collisions']} collisions, track kept {100 * walk['track_kept']:.1f} %")  # fmt: skip
        print(f"all: distance error {summary['mean_distance_error_m']:.3f} m, {summary['collisions']} collisions, "
              f"track kept {100 * summary['track_kept']:.1f} %, {summary['lost_track_s']} s without a track")  # fmt: skip
    return 0
