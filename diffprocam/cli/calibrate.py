"""``diffprocam calibrate``: calibrate a camera or a projector-camera rig from images."""

import importlib

_CALIBRATE_MODULES = ("calibrate_camera", "calibrate_procam")


def register(subparsers) -> None:
    parser = subparsers.add_parser("calibrate", help="calibrate a camera or a projector-camera rig")
    calibrate_subparsers = parser.add_subparsers(dest="calibrate_command", metavar="TARGET", required=True)
    for name in _CALIBRATE_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(calibrate_subparsers)
