"""``diffprocam live``: the runtime loop — live depth in, projector frames out (``runtime.LiveLoop``)."""

import argparse
import importlib
import json
import pathlib
import sys

from . import CommandError
from .arguments import image_size

EXAMPLE = """\
examples:
  diffprocam live --source sim --sink null --frames 300 --json
  diffprocam live --source sim --sink null --frames 300 --faults --json
  diffprocam live --source dir:recording --calib rig.json --sink window:1
  diffprocam live --source realsense --calib direct.json --sink video:out.mp4 --content spotlight
  diffprocam live --source ros --content topic --sink ros --calib direct.json   # the ROS 1 projector node
  diffprocam live --refine --frames 400 --json           # knock the simulated projector, watch it recover

--source: sim (the simulated Kinect-v2-like rig watching a moving scene, pre-rendered as a looped cycle),
dir:PATH (depth PNGs, uint16 x --depth-scale metres, with optional colour images: depth/*.png + colour/*.png
or *depth*.png + *colour*.png), bag:PATH (a ROS 1 .bag or ROS 2 bag folder with sensor_msgs/Image depth
and colour topics; needs rosbags), video:DEV (an OpenCV camera index or file; no depth: a plane at 2 m),
realsense (needs pyrealsense2), ros[:TOPIC] (a ROS 1 sensor_msgs/Image depth topic, default depth).
--sink: null, dir:PATH (PNG per frame), video:PATH (.mp4/.avi),
window[:N] (fullscreen on display N after an identification pattern; needs pygame), ros[:TOPIC]
(publish sensor_msgs/Image rgb8, default projector/image). --content topic projects the camera-space
image a client publishes on --image-topic: with --source ros and --sink ros this is a ROS projector
node (depth + image topics in, projector image out).
Without --calib the sim source uses the simulator's true rig, and a dir: recording its truth.json
(as `diffprocam simulate rgbd` writes); other sources need --calib
(a diffprocam.calibration/1 rig or a diffprocam.direct/1 matrix). Depth images must have the calibrated
camera's size; --resize-depth accepts the same lens at another resolution (same aspect ratio).
With a ROS source, sink or content the command waits --ros-timeout seconds for the ROS master.
A sink that cannot open (no such display) ends the command with an error.
--json prints one line: {"frames", "fps", "latency_ms": {"p50", "p95"}, "dropped", "errors", "health", "faults"}.
Progress lines go to stderr every --log-every seconds.
"""

CONTENTS = ("demo", "spotlight", "grid", "camera", "topic")
# The live applications, each a module of runtime/apps with run(args, log) -> exit code.
APPS = ("touch", "follow", "spotlight")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "live",
        help="run the live projection-mapping loop: depth source -> content -> warp -> projector sink",
        description="Run the live loop: depth frames in, warped camera-space content out to a projector sink.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--source", default="sim", help="sim | dir:PATH | bag:PATH | video:DEV | realsense (default sim)"
    )
    parser.add_argument(
        "--sink", default="null", help="null | dir:PATH | video:PATH | window[:N] (default null)"
    )
    parser.add_argument(
        "--frames", type=int, default=None, help="stop after N processed frames (default: run until Ctrl-C)"
    )
    parser.add_argument(
        "--calib", type=pathlib.Path, help="calibration: diffprocam.calibration/1 rig or diffprocam.direct/1"
    )
    parser.add_argument("--content", choices=CONTENTS, default="demo",
                        help="what to project: demo (spotlight with a label on the moving object + a camera-space grid), "
                        "spotlight, grid, camera (the camera's own view), topic (the image on --image-topic); default demo")  # fmt: skip
    parser.add_argument(
        "--projector", type=image_size, help="output size WxH (default: the calibration's projector)"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="playback rate of sim/dir sources, 0 = as fast as read (default 30)",
    )
    parser.add_argument(
        "--depth-scale", type=float, default=0.001, help="metres per depth-PNG unit (default 0.001)"
    )
    parser.add_argument(
        "--faults",
        action="store_true",
        help="inject faults (invalid depth, missing/late/duplicated frames, disconnects)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the simulated scene and of the injected faults (default 0)",
    )
    parser.add_argument(
        "--cycle", type=int, default=30, help="frames the sim source pre-renders and loops (default 30)"
    )
    parser.add_argument(
        "--sim-scale",
        type=float,
        default=1.0,
        help="image scale of the simulated rig (default 1: 512x424 depth)",
    )
    parser.add_argument(
        "--identify",
        type=float,
        default=2.0,
        help="seconds a window shows its identification pattern (default 2)",
    )
    parser.add_argument(
        "--log-every", type=float, default=2.0, help="seconds between progress lines on stderr (default 2)"
    )
    parser.add_argument(
        "--image-topic",
        default="image",
        help="with --content topic: the camera-space image topic (default image)",
    )
    parser.add_argument(
        "--resize-depth",
        action="store_true",
        help="accept depth images of another size than the calibrated camera's (same aspect ratio) by "
        "rescaling the camera's intrinsics: the same lens at another resolution",
    )
    parser.add_argument(
        "--ros-timeout",
        type=float,
        default=10.0,
        help="seconds to wait for the ROS master with a ROS source, sink or content (default 10)",
    )
    parser.add_argument(
        "--app",
        choices=APPS,
        help="run a live application instead of projecting --content: touch (the projected touch interface), "
        "follow (follow the user with the mobile base), spotlight (spotlight salient objects with the stereo rig)",
    )
    parser.add_argument("--touch-ui", choices=("buttons", "drawing"), default="buttons",
                        help="--app touch: buttons (sections light up when touched; events as JSON lines) or "
                        "drawing (the finger draws; touch the 'clear' section to wipe); default buttons")  # fmt: skip
    parser.add_argument("--touch-sections", default="3x2",
                        help="--app touch: the interface's sections COLUMNSxROWS (default 3x2)")  # fmt: skip
    parser.add_argument("--follow-radius", type=float, default=1.0,
                        help="--app follow: the target circle around the person, m (default 1)")  # fmt: skip
    parser.add_argument("--follow-mount", default="0.9,0",
                        help="--app follow: the depth camera's HEIGHT,PITCH (m, degrees down; default 0.9,0); "
                        "with --source sim the simulated robot drives the commands (5 scripted walks)")  # fmt: skip
    parser.add_argument("--spotlight-dwell", type=float, default=5.0,
                        help="--app spotlight: seconds each object stays lit waiting for the user (default 5)")  # fmt: skip
    parser.add_argument("--spotlight-input", default="auto:1",
                        help="--app spotlight: the user's confirm/skip: auto:K (the simulated user confirms "
                        "the K-th object shown, 1 = the first), stdin (type c or s and Enter), ros[:TOPIC] "
                        "(std_msgs/String 'confirm' or 'skip'; default topic spotlight/command), touch[:TOPIC] "
                        "(a press on section 1 or 2 of the projected touch interface, live --app touch "
                        "--touch-sections 2x1 --sink ros; default topic touch/events); default auto:1")  # fmt: skip
    parser.add_argument(
        "--refine",
        action="store_true",
        help="keep the calibration true: refine it photometrically in the background from the camera images of "
        "what is projected, swapping it in when it predicts held-back pixels better (with --source sim: a "
        "closed loop on a table whose projector is knocked at --bump-at; --sim-scale 0.5 by default there)",
    )
    parser.add_argument("--bump-at", type=int, default=100, help="with --refine --source sim: the frame at which "
                        "the simulated projector is knocked by 0.8 deg and 8 mm (default 100)")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print a one-line JSON summary on stdout")
    parser.set_defaults(handler=run)


def _content(name: str, image_topic: str = "image"):
    from runtime import content

    if name == "topic":
        from runtime.ros import RosImageContent

        return RosImageContent(image_topic)
    spotlight = content.Spotlight(colour=(255, 255, 255), label=None if name == "spotlight" else "tracked")
    if name == "demo":
        return content.Layers(content.Grid(spacing=32, thickness=1, colour=(0, 160, 0)), spotlight)
    return {"spotlight": spotlight, "grid": content.Grid(), "camera": content.CameraImage()}[name]


def _calibration(args, source, loaded, log):
    """The calibration to warp with: ``--calib``, else what the source knows about its rig."""
    import diffprocam

    if loaded is not None:
        return loaded
    if hasattr(source, "rig"):
        return source.rig.procam
    truth = pathlib.Path(args.source.partition(":")[2]) / "truth.json"
    if args.source.startswith("dir:") and truth.is_file():  # a sequence from `diffprocam simulate rgbd`
        log(f"live: no --calib: using the recording's true rig {truth}")
        return diffprocam.load(truth)
    raise CommandError(
        f"--calib FILE is required for --source {args.source} "
        "(only the sim source and recordings with a truth.json know their rig)"
    )


def _uses_ros(args) -> bool:
    return "ros" in (args.source.partition(":")[0], args.sink.partition(":")[0]) or args.content == "topic"


def _warper(args, calibration, source):
    from diffprocam.render import DepthSizeError, Warper

    try:
        return Warper(calibration, camera_size=source.camera_size, projector_size=args.projector,
                      resize_depth=args.resize_depth)  # fmt: skip
    except DepthSizeError as error:
        message = DepthSizeError(error.depth_size, error.camera_size, resize_option="--resize-depth")
        raise CommandError(f"--source {args.source}: {message}") from None


def run(args) -> int:
    if args.frames is not None and args.frames < 1:
        raise CommandError("--frames: expected a positive number of frames")
    if not args.ros_timeout >= 0:
        raise CommandError(f"--ros-timeout: expected a number of seconds, got {args.ros_timeout}")
    import diffprocam
    import runtime

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if args.app is not None:
        return importlib.import_module(f"runtime.apps.{args.app}").run(args, log)
    if args.refine:
        if args.source == "sim" and args.sim_scale == 1.0:
            args.sim_scale = 0.5  # the closed loop renders every frame: half size keeps 30 fps on a CPU
        return importlib.import_module("runtime.refine").run(args, log)

    loaded = diffprocam.load(args.calib) if args.calib is not None else None
    if _uses_ros(args):  # before anything opens a topic: rospy alone would wait for the master forever
        from runtime.ros import init_node

        try:
            init_node(master_timeout_s=args.ros_timeout, log=log)
        except runtime.MissingDependency as error:
            raise CommandError(str(error)) from error
    camera = getattr(loaded, "camera", None)  # a colour-only camera is resized to the calibrated size
    try:
        source = runtime.open_source(args.source, fps=args.fps or None, depth_scale=args.depth_scale,
                                     camera_size=(camera.width, camera.height) if camera is not None else None,
                                     cycle=args.cycle, sim_scale=args.sim_scale, seed=args.seed)  # fmt: skip
    except runtime.MissingDependency as error:
        raise CommandError(str(error)) from error
    try:
        calibration = _calibration(args, source, loaded, log)
        warper = _warper(args, calibration, source)
        if args.faults:
            source = runtime.FaultInjector(source, runtime.FaultPlan(seed=args.seed))
        try:
            sink = runtime.open_sink(
                args.sink, warper.projector_size, fps=args.fps or 30.0, identify_s=args.identify
            )
        except runtime.MissingDependency as error:
            raise CommandError(str(error)) from error
        try:
            content = _content(args.content, args.image_topic)
            loop = runtime.LiveLoop(source, content, warper, sink, log=log, log_every_s=args.log_every)
            if hasattr(sink, "on_quit"):  # closing the window ends the run
                sink.on_quit = loop.stop
            (w, h), (pw, ph) = source.camera_size, warper.projector_size
            log(
                f"live: {args.source} {w}x{h} -> {args.sink} {pw}x{ph}"
                + (" with faults" if args.faults else "")
            )
            try:
                result = loop.run(frames=args.frames)
            except runtime.SinkUnavailable as error:
                raise CommandError(f"--sink {args.sink}: {error}") from None
        finally:
            sink.close()
    finally:
        source.close()
    if args.json:
        summary = result.summary()
        if args.faults:
            summary["faults"] = dict(source.injected)
        print(json.dumps(summary))
    return 0
