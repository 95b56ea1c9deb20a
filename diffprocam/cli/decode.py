"""``diffprocam decode``: dense camera → projector maps from a structured-light capture.

A shell over :func:`diffprocam.pipelines.decode_capture`: every view of a ``diffprocam.capture/1``
folder (or those given with ``--view``), or one folder with a ``patterns.json``; per view ``map.npy``,
``confidence.npy``, ``valid.png``, ``confidence.png``, ``map.png`` (and with ``--robust`` ``direct.npy``,
``global.npy``), plus one ``decode.json`` with coverage and smoothness (docs/formats.md, "decode").
"""

import argparse
import json
import pathlib
import sys

from .arguments import output_path

EXAMPLE = """\
examples:
  diffprocam decode capture/ --out decoded/
  diffprocam decode capture/ --out decoded/ --view view_03 --robust --json
  diffprocam decode scan/ --out decoded/ --full-scale 4095     # 12-bit images in 16-bit PNGs

CAPTURE is a diffprocam.capture/1 folder (capture.json), or a folder holding patterns.json and the
camera's image of each pattern under the pattern's file name. 8- and 16-bit images decode alike:
thresholds are in 8-bit grey levels (a fraction of full scale times 255).
Per view (OUT/<view>/, or OUT/ for a patterns folder):
  map.npy         float32 (H, W, 2): projector (u, v) per camera pixel, NaN where not decoded
  confidence.npy  float32 (H, W): smallest bit margin / (white - black), 0..1
  valid.png       255 decoded, 128 lit but undecodable, 0 shadow (the projector does not light it)
  confidence.png  8-bit, 255 x confidence;  map.png  colour view (red = u, green = v)
  direct.npy, global.npy   with --robust: direct and global light, 8-bit grey levels
OUT/decode.json: per view coverage and smoothness (median |second difference| of the maps).
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "decode",
        help="decode a structured-light capture into camera-to-projector maps",
        description="Decode Gray-code (+ phase-shift) captures into dense camera → projector maps.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("capture", type=pathlib.Path, help="capture folder (capture.json or patterns.json)")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    parser.add_argument("--view", action="append", help="decode only this view (repeatable)")
    parser.add_argument(
        "--min-contrast", type=float, default=10.0, help="smallest bit margin, 8-bit grey levels (default 10)"
    )
    parser.add_argument(
        "--min-lit-contrast",
        type=float,
        default=20.0,
        help="smallest white - black of a lit pixel, 8-bit grey levels (default 20)",
    )
    parser.add_argument(
        "--full-scale", type=float, help="white level of the images (default: from bit depth)"
    )
    parser.add_argument(
        "--robust",
        action="store_true",
        help="direct/global separation and Moreno-Taubin's robust bit rule (strong indirect light)",
    )
    parser.add_argument(
        "--high-frequency-bits",
        type=int,
        default=2,
        help="finest bits per axis used to separate direct and global light (default 2)",
    )
    parser.add_argument(
        "--black-level", type=float, default=0.0, help="projector black / white, without a black image"
    )
    parser.add_argument("--json", action="store_true", help="print the summary JSON on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from ..pipelines import decode_capture

    output_path(args.out, folder=True)
    summary = decode_capture(
        args.capture,
        args.out,
        views=args.view,
        min_contrast=args.min_contrast,
        min_lit_contrast=args.min_lit_contrast,
        full_scale=args.full_scale,
        robust=args.robust,
        high_frequency_bits=args.high_frequency_bits,
        black_level=args.black_level,
        progress=lambda text: print(f"decode: {text}", file=sys.stderr, flush=True),
    )
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        coverage = [view["coverage"] for view in summary["views"]]
        print(f"decoded {len(coverage)} view(s), {100 * min(coverage):.1f}–{100 * max(coverage):.1f}% of each "
              f"image; maps and decode.json in {args.out}")  # fmt: skip
    return 0
