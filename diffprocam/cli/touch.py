"""``diffprocam touch``: touches on the projection surface, frame by frame, from a depth stream."""

import argparse
import json
import sys

from . import CommandError
from .depth_frames import depth_frames, parse_source

_EXAMPLE = """examples:
  diffprocam touch --source sim --json                                  # the hand simulator
  diffprocam touch --source dir:recording --camera camera.json --json
  diffprocam touch --source dir:recording --camera camera.json --calib rig.json --json   # + UI sections
  diffprocam touch --source realsense --camera camera.json
  diffprocam touch --source bag:session.bag --camera camera.json --json

--source: dir:DIR (DIR/depth/NNNNNN.png: uint16 x --depth-scale metres, 0 = no reading, six-digit frame
numbers), sim (the hand simulator: a 512x424 depth camera 1 m above a tilted table, hands tapping and
hovering), realsense (needs pyrealsense2), bag:PATH (a ROS bag's depth topic; needs rosbags).
The first --learn-frames frames (default 30) must show the empty surface: the detector learns it.
--json prints one line per frame, in frame order:
  {"frame": i, "touches": [{"x": X, "y": Y, "z": Z, "id": N}, ...], "status": "tracking"}
with each contact point (the fingertip's centre projected onto the surface) in camera-frame metres;
with --calib also "ui" (metres on the interface), "section" and the frame's "events" (press, hold, release).
status: learning, tracking, no depth, no surface, surface moved (never a touch but when tracking).
Without --json: one line per section event or touch start and a summary. Exit code 2 when no frame
could be tracked (no depth, no surface), with the reason."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "touch",
        help="detect fingertip touches on the projection surface from depth (the projected touch interface)",
        description="Learn the empty surface from the first frames, then report every fingertip touching it "
        "(contact points in camera-frame metres) with hysteresis, so hovering is not a touch.",
        epilog=_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--source", default="sim", help="dir:DIR | sim | realsense | bag:PATH (default sim)")
    parser.add_argument("--camera", help="camera.json (diffprocam.calibration/1): the depth camera")
    parser.add_argument("--calib", help="rig.json with the projector: lay out the UI sections and name them")
    parser.add_argument(
        "--depth-scale", type=float, default=0.001, help="metres per depth unit (default 0.001)"
    )
    parser.add_argument(
        "--learn-frames", type=int, default=30, help="frames of the empty surface (default 30)"
    )
    parser.add_argument("--frames", type=int, help="stop after N frames")
    parser.add_argument(
        "--sections", default="3x2", help="UI sections COLUMNSxROWS with --calib (default 3x2)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="sim: the scripted hands and the noise (default 0)"
    )
    parser.add_argument("--hands", type=int, choices=(1, 2), default=1, help="sim: hands at once (default 1)")
    parser.add_argument("--json", action="store_true", help="one JSON object per frame on stdout")
    parser.set_defaults(handler=run)


def run(args) -> int:
    kind, arg = parse_source(args.source, args.depth_scale)
    if args.learn_frames < 2:
        raise CommandError(f"--learn-frames: expected at least 2 frames, got {args.learn_frames}")
    if args.frames is not None and args.frames < 1:
        raise CommandError("--frames: expected a positive number of frames")
    from ..perceive import parse_grid

    try:
        columns, rows = parse_grid(args.sections)
    except ValueError as error:
        raise CommandError(f"--sections: {error}") from None
    if args.camera is None and kind != "sim":
        raise CommandError(
            f"--camera FILE is required for --source {args.source} (only sim knows its camera)"
        )
    from ..io import load
    from ..perceive import TouchSettings
    from ..pipelines import TouchInterface, read_depth_recording, simulate_touch
    from ..sim import default_rgbd_rig

    camera = load(args.camera).camera if args.camera is not None else None
    rig = None
    if args.calib is not None:
        calibration = load(args.calib)
        if calibration.projector is None:
            raise CommandError(f"--calib: {args.calib} holds a camera only; the UI needs the projector too")
        rig = calibration.rig
        camera = camera if camera is not None else rig.camera
    elif kind == "sim" and camera is None:
        rig = default_rgbd_rig().procam
    if kind == "sim":
        session = simulate_touch(
            seed=args.seed, hands=args.hands, camera=camera, empty_frames=args.learn_frames
        )
        camera = session.camera
        frames = enumerate(session.frames())
    elif kind == "dir":
        frames = read_depth_recording(arg, args.depth_scale, size=camera.size)
    else:
        frames = (
            (index, depth) for index, _, depth in depth_frames(args.source, args.depth_scale, camera.size)
        )
    interface = TouchInterface(
        camera, rig, TouchSettings(learn_frames=args.learn_frames), columns=columns, rows=rows
    )
    counts, tracked, last_message, warned = {"frames": 0, "touch_frames": 0}, 0, "", False
    previous_status, previous_ids = None, set()
    for number, depth in frames:
        if args.frames is not None and counts["frames"] >= args.frames:
            break
        frame = interface.update(depth)
        record = interface.record(number, frame)
        counts["frames"] += 1
        counts["touch_frames"] += bool(frame.touches)
        tracked += frame.status == "tracking"
        last_message = frame.message or last_message
        if rig is not None and interface.layout_error and not warned:
            print(f"touch: no UI: {interface.layout_error}", file=sys.stderr)
            warned = True
        if args.json:
            print(json.dumps(record), flush=True)
            continue
        if frame.status != previous_status and frame.status != "learning":
            print(f"frame {number}: {frame.status}" + (f" ({frame.message})" if frame.message else ""))
        for event in record.get("events", []):
            if event["event"] != "hold":
                print(f"frame {number}: {event['event']} section {event['section']} (touch {event['touch']})")
        if "events" not in record:
            for t in record["touches"]:
                if t["id"] not in previous_ids:
                    print(f"frame {number}: touch {t['id']} at ({t['x']:.3f}, {t['y']:.3f}, {t['z']:.3f}) m")
        previous_ids = {t["id"] for t in record["touches"]}
        previous_status = frame.status
    if not tracked:
        raise CommandError(
            f"--source {args.source}: no frame could be tracked: {last_message or 'no frames'}"
        )
    if not args.json:
        print(f"touch: {counts['frames']} frames, {counts['touch_frames']} with touches")
    return 0
