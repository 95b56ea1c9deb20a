"""``diffprocam track person``: the followed person, frame by frame, from a depth stream."""

import argparse
import json
import sys

from . import CommandError
from .depth_frames import depth_frames, parse_source

_EXAMPLE = """examples:
  diffprocam track person --source sim --json                      # the simulated turning robot
  diffprocam track person --source dir:recording --camera camera.json --json
  diffprocam track person --source realsense --camera camera.json --height 0.9 --pitch 5
  diffprocam track person --source bag:walk.bag --camera camera.json --json

--source: dir:DIR (depth PNGs, uint16 x --depth-scale metres, 0 = no reading: DIR/depth/*.png or
DIR/*depth*.png, played at --fps for the motion model's clock), sim (the simulated mobile robot: a
512x424 depth camera 0.9 m above the floor on a base turning on the spot while a person walks 1.2-4 m
away past a cabinet and a pole), realsense (needs pyrealsense2), bag:PATH (a ROS 1/2 bag's depth topic;
needs rosbags). --height and --pitch give the camera's mounting (the floor is re-fitted every frame).
--json prints one line per frame, every frame:
  {"frame": i, "person": {"x": X, "y": Y, "z": Z}, "status": "tracking"}   or   {"frame": i, "person": null, ...}
where (X, Y, Z) is the person's body axis (the torso's vertical axis) where it meets the floor, in the
depth camera's frame (x right, y down, z forward, metres). status: tracking, coasting (briefly unseen),
searching, no_depth, no_floor, floor_not_level; "person" is given only while tracking.
Without --json: a line per change of status and a summary. Exit code 2 when no frame had a floor
(wrong mounting, no depth), with the reason."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "track",
        help="track the user a mobile robot follows, from depth (track person)",
        description="Track things in a depth stream: `track person` follows the user of a mobile robot.",
        epilog=_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = parser.add_subparsers(dest="track_command", metavar="WHAT", required=True)
    person = kinds.add_parser(
        "person",
        help="the person in front of the robot: body axis on the floor per frame",
        description="Find the person from the depth histogram, then follow them by region growing with a "
        "shape check and a constant-velocity Kalman filter (Claassen et al. 2014, section 3.1).",
        epilog=_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    person.add_argument("--source", default="sim", help="dir:DIR | sim | realsense | bag:PATH (default sim)")
    person.add_argument("--camera", help="camera.json (diffprocam.calibration/1): the depth camera")
    person.add_argument(
        "--depth-scale", type=float, default=0.001, help="metres per depth unit (default 0.001)"
    )
    person.add_argument(
        "--fps", type=float, default=30.0, help="dir: frame rate of the recording (default 30)"
    )
    person.add_argument(
        "--height", type=float, default=0.9, help="camera height above the floor, m (default 0.9)"
    )
    person.add_argument("--pitch", type=float, default=0.0, help="camera pitch, degrees down (default 0)")
    person.add_argument("--frames", type=int, help="stop after N frames (sim: default 150)")
    person.add_argument("--seed", type=int, default=0, help="sim: the depth noise (default 0)")
    person.add_argument("--json", action="store_true", help="one JSON object per frame on stdout")
    person.set_defaults(handler=run)


def run(args) -> int:
    kind, _ = parse_source(args.source, args.depth_scale)
    if not args.fps > 0:
        raise CommandError(f"--fps: expected a positive frame rate, got {args.fps}")
    if args.frames is not None and args.frames < 1:
        raise CommandError("--frames: expected a positive number of frames")
    if args.camera is None and kind != "sim":
        raise CommandError(
            f"--camera FILE is required for --source {args.source} (only sim knows its camera)"
        )
    from ..io import load
    from ..perceive import PersonTrackerConfig
    from ..pipelines import person_json, simulated_person_frames, track_person

    try:
        config = PersonTrackerConfig(camera_height_m=args.height, camera_pitch_deg=args.pitch)
    except ValueError as error:
        raise CommandError(f"--height/--pitch: {error}") from None
    camera = load(args.camera).camera if args.camera is not None else None
    if kind == "sim":
        camera, frames = simulated_person_frames(args.frames or 150, seed=args.seed, camera=camera)
    else:
        recorded = args.source.startswith("dir:")
        frames = (
            (index, index / args.fps if recorded else t, depth)
            for index, t, depth in depth_frames(args.source, args.depth_scale, camera.size)
        )
    counts = {"frames": 0, "tracking": 0, "floor": 0}
    previous, last_fault = None, ""
    for index, track in track_person(frames, camera, config):
        if args.frames is not None and counts["frames"] >= args.frames:
            break
        counts["frames"] += 1
        counts["tracking"] += track.measured
        counts["floor"] += track.status not in ("no_depth", "no_floor", "floor_not_level")
        last_fault = track.message if not track.has_track and track.status != "searching" else last_fault
        if args.json:
            print(json.dumps(person_json(index, track)), flush=True)
        elif track.status != previous:
            where = ""
            if track.measured:
                x, y, z = track.camera
                where = f" at ({x:.2f}, {y:.2f}, {z:.2f}) m"
            print(f"frame {index}: {track.status}{where}" + (f" ({track.message})" if track.message else ""))
        previous = track.status
    if counts["frames"] and not counts["floor"]:
        raise CommandError(f"--source {args.source}: no frame could be tracked: {last_fault}")
    if not args.json:
        print(f"track person: {counts['frames']} frames, the person measured in {counts['tracking']}",
              file=sys.stdout)  # fmt: skip
    return 0
