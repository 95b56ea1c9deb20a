"""``diffprocam warp``: one depth image + camera-space content → the projector image (DESIGN §3)."""

import json
import os
import time

from . import CommandError
from .arguments import output_path
from .progress import SlowStepNotice

_EXAMPLE = """example:
  diffprocam warp --calib rig.json --depth depth.png --depth-scale 0.001 --image content.png --out projector.png

The depth PNG is uint16 (0 = no measurement) times --depth-scale metres, or a float image in metres,
of the calibrated camera's size (--resize-depth: or the same lens at another resolution, same aspect
ratio). The content image covers the depth camera's field of view, at any resolution."""


def register(subparsers) -> None:
    import argparse

    parser = subparsers.add_parser(
        "warp",
        help="warp camera-space content into projector pixels using a depth image",
        description="Forward-warp an image from the depth camera's view into the projector, hole-free and "
        "occlusion-aware, with a diffprocam.calibration/1 rig or a diffprocam.direct/1 matrix.",
        epilog=_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--calib", required=True, help="rig.json (calibration/1 with a projector) or direct.json"
    )
    parser.add_argument("--depth", required=True, help="depth image (uint16 PNG, or float32 metres)")
    parser.add_argument(
        "--depth-scale", type=float, default=0.001, help="metres per depth unit (default 0.001)"
    )
    parser.add_argument("--image", required=True, help="content image in the camera's view (8-bit colour)")
    parser.add_argument("--out", required=True, help="projector image to write (PNG)")
    parser.add_argument("--projector", help="output size WxH (default: the calibrated projector's)")
    parser.add_argument(
        "--resize-depth",
        action="store_true",
        help="accept a depth image of another size than the calibrated camera's (same aspect ratio) by "
        "rescaling the camera's intrinsics: the same lens at another resolution",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run)


def _size(text: str | None):
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CommandError(f"--projector: expected WxH such as 1280x800, got {text!r}") from None
    if w < 1 or h < 1:
        raise CommandError(f"--projector: expected a positive size, got {text!r}")
    return w, h


def run(args) -> int:
    import cv2
    import numpy as np

    from ..io import load
    from ..render import DepthSizeError, Warper

    if not args.depth_scale > 0:
        raise CommandError(
            f"--depth-scale: expected a positive number of metres per unit, got {args.depth_scale}"
        )
    out = output_path(args.out)
    if not cv2.haveImageWriter(str(out)):
        raise CommandError(f"--out: cannot tell an image format from {out.name} (use .png)")
    calibration = load(args.calib)
    for option, path in (("--depth", args.depth), ("--image", args.image)):
        if not os.path.isfile(path):
            raise CommandError(f"{option}: no such file {path}")
    raw = cv2.imread(args.depth, cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise CommandError(f"--depth: cannot read an image from {args.depth}")
    if raw.ndim != 2:
        raise CommandError(
            f"--depth: expected a single-channel depth image, got shape {raw.shape} in {args.depth}"
        )
    if raw.dtype in (np.uint16, np.uint8):
        depth = raw.astype(np.float32) * np.float32(args.depth_scale)
    elif raw.dtype in (np.float32, np.float64):
        depth = raw.astype(np.float32)
    else:
        raise CommandError(f"--depth: expected uint16 or float depth, got {raw.dtype} in {args.depth}")
    image = cv2.imread(args.image, cv2.IMREAD_COLOR)
    if image is None:
        raise CommandError(f"--image: cannot read an image from {args.image}")
    h, w = depth.shape
    compiling = SlowStepNotice(f"compiling the warp for {w}x{h} depth images (first run only) ...")
    try:
        warper = Warper(
            calibration,
            camera_size=(w, h),
            projector_size=_size(args.projector),
            resize_depth=args.resize_depth,
        )
        start = time.perf_counter()
        projector_image = warper(depth, image)  # channel order passes through: BGR in, BGR out
        elapsed_ms = (time.perf_counter() - start) * 1e3
    except DepthSizeError as error:
        message = DepthSizeError(error.depth_size, error.camera_size, resize_option="--resize-depth")
        raise CommandError(f"--depth {args.depth} with --calib {args.calib}: {message}") from None
    finally:
        compiling.done()
    if not cv2.imwrite(str(out), projector_image):
        raise CommandError(f"--out: cannot write an image to {args.out}")
    lit = float(np.mean(projector_image.max(axis=-1) > 0))
    summary = {
        "out": args.out,
        "projector": list(warper.projector_size),
        "camera": [w, h],
        "valid_depth_fraction": float(np.mean(np.isfinite(depth) & (depth > 0))),
        "non_black_fraction": lit,
        "warp_ms_first_call": elapsed_ms,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"wrote {args.out} ({warper.projector_size[0]}x{warper.projector_size[1]}, {lit:.1%} non-black)"
        )
    return 0
