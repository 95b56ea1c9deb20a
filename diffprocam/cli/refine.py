"""``diffprocam refine``: refine a stale projector–camera calibration from RGB-D frames of ordinary content."""

import argparse
import json
import pathlib
import sys

from .arguments import output_path

EXAMPLE = """\
examples:
  diffprocam simulate refine --out frames/            # frames/NNN/*.png, frames/stale.json, frames/truth.json
  diffprocam refine --calib frames/stale.json --frames frames/ --out refined.json --json

--frames DIR holds one folder per frame, DIR/000, DIR/001, ... (at least 3, of different content), each with
projector.png (the content the projector showed: 8-bit grey or colour, the projector's size), camera.png (the
8-bit camera image taken meanwhile, registered to the depth) and depth.png (camera-frame z-depth, 16-bit
millimetres, 0 = no reading), all of a static scene. The projector's intrinsics and T_projector_camera are
refined until the predicted camera images match (albedo, room light and projector gain eliminated per
pixel, the projector's gamma estimated), coarse to fine; the camera stays fixed unless --free-camera.
--json prints {"frames", "pixels", "rms_grey", "gamma", "levels", "std", "out"} on stdout.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "refine",
        help="refine a projector-camera calibration from RGB-D frames of projected content",
        description="Refine a stale projector-camera calibration photometrically: the camera images of "
        "known projected content, predicted through the depth, are made to match the captured ones.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--calib", type=pathlib.Path, required=True, help="the calibration to refine (rig.json)"
    )
    parser.add_argument("--frames", type=pathlib.Path, required=True, help="folder of frames DIR/NNN/*.png")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="the refined calibration to write")
    parser.add_argument("--free-camera", action="store_true", help="refine the camera's fx, fy, cx, cy too")
    parser.add_argument(
        "--gamma", type=float, default=2.2, help="projector gamma to start from (default 2.2)"
    )
    parser.add_argument("--json", action="store_true", help="print a one-line JSON summary on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from . import CommandError

    out = output_path(args.out)
    if not args.gamma > 0:
        raise CommandError(f"--gamma: expected a positive exponent, got {args.gamma}")
    import diffprocam
    from diffprocam.fit import PhotometricOptions

    calibration = diffprocam.load(args.calib)
    if getattr(calibration, "projector", None) is None:
        raise CommandError(
            f"--calib {args.calib}: expected a camera + projector calibration (diffprocam.calibration/1)"
        )
    options = PhotometricOptions(gamma=args.gamma, free_camera=args.free_camera)
    refined = diffprocam.refine(calibration, args.frames, progress=lambda line: print(line, file=sys.stderr),
                                options=options)  # fmt: skip
    diffprocam.save(refined, out)
    summary = refined.extra["photometric_refinement"]
    print(f"refine: wrote {out} (rms {summary['rms_grey']:.2f} grey levels over {summary['pixels']} pixels)",
          file=sys.stderr)  # fmt: skip
    if args.json:
        print(json.dumps({**{k: summary[k] for k in ("frames", "pixels", "rms_grey", "gamma", "levels")},
                          "std": refined.std["parameters"], "out": str(out)}))  # fmt: skip
    return 0
