"""``diffprocam live --app spotlight``: spotlight the salient objects of a table, one at a time, until the
user confirms one; then reconstruct it and servo the gripper to it (Shen et al. 2013).

On the simulated stereo rig (``--source sim``, the only source with two cameras and a projector here): the
projector shows Gray stripes (disparity), every candidate pair is checked with a projected spot, the matched
objects are lit in saliency order with their feedback ellipses for ``--spotlight-dwell`` seconds each,
the user's ``confirm``/``skip`` arrives from ``--spotlight-input`` (a simulated user, the keyboard, a ROS
topic, or a press on the projected touch interface's first or second section), and the confirmed object is
reconstructed from the two views and grasped by position-based visual servoing of the simulated gripper.
Projector frames go to ``--sink``; ``--json`` prints a summary line.
"""

import json
import queue
import sys
import threading
import time


def _stdin_commands(out: queue.Queue) -> None:
    for line in sys.stdin:
        word = line.strip().lower()
        if word in ("c", "confirm"):
            out.put("confirm")
        elif word in ("s", "skip"):
            out.put("skip")


# The projected touch interface (``live --app touch --touch-sections 2x1 --sink ros``) as the input: a press
# on its first section confirms, on its second skips.
TOUCH_COMMANDS = {"1": "confirm", "2": "skip"}


def touch_command(message: str) -> str | None:
    """The command of one JSON event of the touch interface's topic (``{"event", "section", ...}``):
    ``"confirm"`` or ``"skip"`` for a press on section 1 or 2, else ``None``."""
    try:
        event = json.loads(message)
    except ValueError:
        return None
    if not isinstance(event, dict) or event.get("event") != "press":
        return None
    return TOUCH_COMMANDS.get(str(event.get("section")))


def _input(spec: str, log, ros_timeout_s: float = 10.0):
    """``(poll() -> command | None, confirm_at | None)`` for ``--spotlight-input``."""
    kind, _, arg = spec.partition(":")
    if kind == "auto":
        if not arg.isdigit() or int(arg) < 1:
            raise ValueError(
                f"--spotlight-input {spec}: expected auto:K with K = 1, 2, … (the object to confirm)"
            )
        return (lambda: None), int(arg)
    commands: queue.Queue = queue.Queue()
    if kind == "stdin":
        threading.Thread(target=_stdin_commands, args=(commands,), daemon=True).start()
        log("live: spotlight: type c (confirm) or s (skip) and Enter")
    elif kind in ("ros", "touch"):
        from runtime.errors import MissingDependency
        from runtime.ros import import_rospy, init_node

        try:
            rospy, _ = import_rospy()
        except MissingDependency as error:
            raise ValueError(f"--spotlight-input {spec}: {error}") from None
        from std_msgs.msg import String

        init_node(master_timeout_s=ros_timeout_s, log=log)
        if kind == "ros":
            topic, parse = arg or "spotlight/command", str.strip
        else:
            topic, parse = arg or "touch/events", touch_command
            log(f"live: spotlight: press section 1 of the touch interface ({topic}) to confirm, 2 to skip")
        rospy.Subscriber(topic, String, lambda message: commands.put(parse(message.data)))
    else:
        raise ValueError(f"--spotlight-input {spec}: expected auto:K, stdin, ros[:TOPIC] or touch[:TOPIC]")

    def poll():
        try:
            command = commands.get_nowait()
        except queue.Empty:
            return None
        return command if command in ("confirm", "skip") else None

    return poll, None


def run(args, log) -> int:
    import numpy as np

    from diffprocam.control import reconstruct_target
    from diffprocam.perceive import SpotlightCycle, ellipse_pattern
    from diffprocam.pipelines import simulate_grasp_servoing, spotlight_simulated_scene, stereo_scene_cameras
    from diffprocam.sim import stereo_object_scene, table_stereo_procam_rig
    from runtime.sinks import open_sink

    if args.source != "sim":
        raise ValueError(
            f"--source {args.source}: --app spotlight needs the stereo rig; only sim has one here"
        )
    if not args.spotlight_dwell > 0:
        raise ValueError(
            f"--spotlight-dwell: expected a positive number of seconds, got {args.spotlight_dwell}"
        )
    poll, confirm_at = _input(args.spotlight_input, log, args.ros_timeout)
    scene = stereo_object_scene(args.seed)
    size = (scene.rig.projector.width, scene.rig.projector.height)
    sink = open_sink(args.sink, size)
    try:
        log(f"live: spotlight: {len(scene.objects)} objects on the table, looking for the salient ones")
        objects, score, shown = spotlight_simulated_scene(scene, seed=args.seed)
        log(f"live: spotlight: {len(objects)} matched and verified ({shown} projector images)")
        cycle = SpotlightCycle(len(objects), args.spotlight_dwell)
        # A person gets the dwell time on the real clock and the loop waits for them (or --frames); the
        # simulated user answers at once on a simulated clock when its K-th presentation is lit.
        auto = confirm_at is not None
        t, frames, lit = 0.0, 0, 0
        while objects and cycle.confirmed is None:
            if args.frames is not None and frames >= args.frames:
                break
            command = ("confirm" if cycle.presented == confirm_at else None) if auto else poll()
            index = cycle.update(t if auto else time.monotonic(), command)
            if cycle.confirmed is not None:
                break
            if cycle.presented != lit:
                lit = cycle.presented
                ellipse = objects[index].ellipse
                image = (
                    ellipse_pattern(size, ellipse) if ellipse is not None else np.zeros(size[::-1], np.uint8)
                )
                sink.write(np.repeat(image[..., None], 3, axis=2))
                frames += 1
                log(f"live: spotlight: object {index} lit (saliency {objects[index].saliency:.2f})")
            if auto:
                t += args.spotlight_dwell
            else:
                time.sleep(0.05)
        summary = {"objects": len(objects), "spotlit": score.spotlit, "both_views": score.both,
                   "bad": score.bad, "frames": frames, "confirmed": cycle.confirmed}  # fmt: skip
        if cycle.confirmed is not None:
            chosen = objects[cycle.confirmed]
            P = stereo_scene_cameras(scene)
            target = reconstruct_target(P[0], P[1], (chosen.left.centroid, chosen.right.centroid),
                                        (chosen.left.contour, chosen.right.contour))  # fmt: skip
            goal = np.eye(4)
            goal[:3, 3] = target.centre + np.array([0.0, 0.0, 0.02])  # 20 mm behind the object's centre
            start = goal.copy()  # the gripper's home: 10 cm above and 8 cm in front of the grasp pose
            start[:3, 3] += (0.0, -0.10, -0.08)
            try:
                # The same rig at the cameras' full 640×480 resolution tracks the gripper's fiducial.
                servo = simulate_grasp_servoing(table_stereo_procam_rig(1.0)[0], start, goal, seed=args.seed)
            except RuntimeError as error:  # the fiducial left a camera's view
                raise ValueError(f"live: spotlight: visual servoing stopped: {error}") from None
            truth = scene.object_centres()
            nearest = float(np.min(np.linalg.norm(truth - target.centre, axis=1)))
            summary.update(target_m=[round(float(x), 4) for x in target.centre],
                           target_error_m=round(nearest, 4), servo_frames=len(servo.errors_m),
                           servo_error_mm=round(1000 * servo.final_m, 2),
                           servo_error_deg=round(servo.final_deg, 2))  # fmt: skip
            log(
                f"live: spotlight: object {cycle.confirmed} confirmed; gripper at {1000 * servo.final_m:.1f} mm, "
                f"{servo.final_deg:.2f} deg from its grasp pose after {len(servo.errors_m)} frames"
            )
    finally:
        sink.close()
    if args.json:
        print(json.dumps(summary))
    return 0
