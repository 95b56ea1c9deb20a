"""``diffprocam calibrate``: calibrate a camera or a projector-camera rig from images."""

import argparse
import importlib

_CALIBRATE_MODULES = ("calibrate_camera", "calibrate_procam")

EXAMPLES = """\
examples:
  diffprocam calibrate camera --images 'shots/*.jpg' --board 9x6 --square 0.025 --out camera.json
  diffprocam calibrate procam capture/ --out rig.json
  diffprocam calibrate procam capture/ --out rig.json --camera camera.json   # intrinsics kept fixed

camera: intrinsics and distortion from images of a chessboard or ChArUco board. procam: camera,
projector and T_projector_camera from a structured-light capture of a board (diffprocam.capture/1, as
`diffprocam simulate procam` writes). Both write a diffprocam.calibration/1 file.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="calibrate a camera or a projector-camera rig",
        description="Calibrate a camera from board images, or a camera + projector rig from a capture.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    calibrate_subparsers = parser.add_subparsers(dest="calibrate_command", metavar="TARGET", required=True)
    for name in _CALIBRATE_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(calibrate_subparsers)
