"""``diffprocam patterns phase``: Gray codes plus N-step phase shift, for sub-pixel decoding.

Hooked into ``diffprocam patterns`` (``cli/patterns.py``) through :func:`register_phase`.
"""

import argparse
import pathlib

from .arguments import image_size, output_path
from .patterns_output import print_summary, write_pattern_set

EXAMPLE = """\
example:
  diffprocam patterns phase --projector 1280x800 --out patterns/ --steps 8 --period 16

writes the Gray-code set (white, black, complementary bits) followed by --steps sinusoids of --period
projector pixels per axis (px_00.png ..., py_00.png ...) and one patterns.json describing all of them.
The Gray code says which period a camera pixel sees, the phase where inside it: sub-pixel maps.
8 steps cancel the harmonics of a gamma-2.2 projector; 4 are enough with a linearised one.
"""


def register_phase(kinds) -> None:
    """Add the ``phase`` kind to ``diffprocam patterns``' subparsers."""
    parser = kinds.add_parser(
        "phase",
        help="Gray codes + N-step phase shift (sub-pixel decoding)",
        description="Write Gray-code and phase-shift patterns with one patterns.json manifest.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--projector", type=image_size, required=True, help="projector size WIDTHxHEIGHT")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    parser.add_argument("--steps", type=int, default=8, help="phase steps per axis, >= 3 (default 8)")
    parser.add_argument("--period", type=int, default=16, help="sinusoid period, projector px (default 16)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.set_defaults(handler=run_phase)


def run_phase(args) -> int:
    import numpy as np

    from ..structured_light import PatternManifest, gray_code_patterns, phase_shift_patterns

    output_path(args.out, folder=True)

    width, height = args.projector
    gray, gray_manifest = gray_code_patterns(width, height)
    phase, phase_manifest = phase_shift_patterns(width, height, args.period, args.steps)
    manifest = PatternManifest("graycode+phase", width, height, gray_manifest.images + phase_manifest.images)
    write_pattern_set(args.out, np.concatenate([gray, phase]), manifest)
    print_summary(args, manifest)
    return 0
