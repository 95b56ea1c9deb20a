"""``diffprocam spotlight``: the salient objects of a stereo pair and the projector pixels that light them."""

import argparse
import json
import pathlib

from .arguments import image_size

EXAMPLE = """\
example:
  diffprocam spotlight --left left.png --right right.png --calib tri.json --json

tri.json is a diffprocam.trifocal/1 file (`diffprocam fit trifocal`) with the views in the order left
camera, right camera, projector, and the camera matrices P with P[0] = K1[I | 0]; the images are the two
cameras' undistorted (pinhole) images, the same size. Objects are found by visual saliency (Itti-Koch),
segmented by colour, matched between the views by area, Hu moments and the epipolar constraint, and
transferred into the projector through the trifocal tensor (point-line-point). From two still images
the matches are not verified with a projected spot; `diffprocam live --app spotlight` does that.
--json prints {"objects": [{"left": [u, v], "right": [u, v], "projector": [u, v], "saliency",
"verified", "area_px", "ellipse"}, ...]}, most salient first; an empty list when nothing is salient.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "spotlight",
        help="find the salient objects of a stereo pair and their projector pixels (trifocal transfer)",
        description="Find salient objects in both cameras of a stereo pair, match them, and transfer "
        "each into the projector through the trifocal tensor (Shen et al. 2013).",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--left", type=pathlib.Path, required=True, help="the left camera's image")
    parser.add_argument("--right", type=pathlib.Path, required=True, help="the right camera's image")
    parser.add_argument(
        "--calib",
        type=pathlib.Path,
        required=True,
        help="diffprocam.trifocal/1 file (left, right, projector)",
    )
    parser.add_argument(
        "--projector",
        type=image_size,
        default=None,
        help="projector size WxH: drop objects whose projector pixel falls outside it",
    )
    parser.add_argument("--json", action="store_true", help="print the objects as one JSON object on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from ..pipelines import spotlight

    result = spotlight(args.left, args.right, args.calib, projector_size=args.projector)
    if args.json:
        print(json.dumps(result.to_json()))
        return 0
    objects = result.to_json()["objects"]
    for k, o in enumerate(objects):
        print(
            f"object {k}: left ({o['left'][0]:.1f}, {o['left'][1]:.1f}), right ({o['right'][0]:.1f}, "
            f"{o['right'][1]:.1f}) -> projector ({o['projector'][0]:.1f}, {o['projector'][1]:.1f}), "
            f"saliency {o['saliency']:.2f}"
        )
    print(f"spotlight: {len(objects)} object{'s' * (len(objects) != 1)} salient in both views")
    return 0
