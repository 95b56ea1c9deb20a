"""``diffprocam convert IN OUT``: between diffprocam JSON, OpenCV FileStorage YAML/XML and ROS camera_info."""

import argparse

from .arguments import output_path
from .info import add_load_options, load_with_options

# diffprocam.io.TARGETS (tests/test_cli_help.py checks they agree), written out so that building the
# parser does not import the writers
TARGETS = ("json", "opencv-yaml", "opencv-xml", "ros")

EXAMPLES = """examples:
  diffprocam convert camera.json camera.yml                      # OpenCV FileStorage YAML
  diffprocam convert left_intrinsics.yml camera.json             # OpenCV -> diffprocam
  diffprocam convert rig.json projector.yaml --to ros --device projector
  diffprocam convert calibration_result.xml rig.json --projector 1024x768 --unit mm
  diffprocam convert ensemble.xml rig.json --kinect center --projector-name left   # RoomAlive

The target format follows OUT's extension (.json, .yml/.yaml: OpenCV YAML, .xml: OpenCV XML) unless
--to says otherwise; ROS camera_info needs --to ros. OpenCV and ROS files hold one device, so a rig
needs --device camera|projector.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="convert between diffprocam JSON, OpenCV YAML/XML and ROS camera_info",
        description="Read IN (any format `diffprocam info` reads) and write OUT atomically.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", help="file to read")
    parser.add_argument("output", metavar="OUT", help="file to write (replaced atomically)")
    parser.add_argument("--to", choices=TARGETS, help="target format (default: from OUT's extension)")
    parser.add_argument("--device", choices=("camera", "projector"), help="which device of a rig to export")
    add_load_options(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..io import save, target_for

    output_path(args.output, option="OUT")
    record = load_with_options(args, args.input)
    to = args.to or target_for(args.output)
    save(record, args.output, to=to, device=args.device)
    print(f"wrote {args.output} ({to})")
    return 0
