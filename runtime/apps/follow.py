"""``diffprocam live --app follow``: the mobile base follows its user (Claassen et al. 2014, §3).

Per depth frame: track the person (:class:`diffprocam.perceive.PersonTracker`), compute the follower's
command with the laser corridor (:func:`diffprocam.control.follow_command`) and send it: with
``--sink ros`` as ``geometry_msgs/Twist`` on ``cmd_vel`` and the track as ``geometry_msgs/PointStamped``
on ``person`` (:class:`runtime.ros_follow.RosFollowPublisher`); with any sink, one JSON line per frame
on stdout, ``{"frame", "status", "v", "omega", "person": [x, y] | null}``, when ``--json`` is not given.
Any frame the tracker cannot use (no depth, no floor, a floor the mounting makes steep) and a lost
track give a zero command with the tracker's status.

``--source sim`` is the simulated mobile robot in closed loop: the commands drive its unicycle base
through the scripted walks (:func:`diffprocam.sim.follow_walks`), its laser feeds the corridor and its
odometry the tracker. A real source (``dir:``, ``bag:``, ``realsense``) has no laser here: the corridor
then sees nothing, which the start-up line says.
"""

import collections
import json
import math
import time

import numpy as np

from diffprocam.control import FollowerConfig, VelocityCommand, follow_command, scan_points
from diffprocam.perceive import PersonTracker, PersonTrackerConfig
from diffprocam.sim import follow_walks, frame_key, unicycle_step


class FollowSim:
    """The simulated robot as a closed-loop source: :meth:`read` renders what it sees now,
    :meth:`drive` moves it; the scripted walks play one after the other.

    **Attributes:** ``camera``; ``world``: the current :class:`~diffprocam.sim.MobileWorld`; ``pose``.
    """

    def __init__(self, rate_hz: float = 10.0, seed: int = 0, scale: float = 1.0):
        self.walks = follow_walks(scale)
        self.rate_hz, self.seed = rate_hz, seed
        self.camera = self.walks[0][0].camera
        self.camera_size = (self.camera.width, self.camera.height)
        self._walk, self.frames = -1, 0
        self._next_walk()

    def _next_walk(self):
        self._walk = (self._walk + 1) % len(self.walks)
        self.world, start = self.walks[self._walk]
        self.pose, self.t = tuple(start), 0.0
        self.new_walk = True

    def read(self):
        """``(t, depth, laser points (N, 2) in the base frame, odometry pose, clearance)``."""
        if self.t > self.world.walk.duration_s + 3.0:
            self._next_walk()
        frame = self.world.frame(self.t, self.pose, frame_key(self.seed, self.frames))
        self.frames += 1
        points = scan_points(frame.scan, self.world.laser_angles)
        return self.t, frame.depth, points, self.pose, self.world.clearance(self.pose, self.t)

    def drive(self, command: VelocityCommand) -> None:
        dt = 1.0 / self.rate_hz
        self.pose = unicycle_step(self.pose, command.v, command.omega, dt)
        self.t += dt

    def close(self) -> None:
        pass


def _mount(text: str) -> tuple[float, float]:
    try:
        height, pitch = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--follow-mount: expected HEIGHT,PITCH such as 0.9,0, got {text!r}") from None
    return height, pitch


def _device_frames(args, camera_size):
    import runtime

    source = runtime.open_source(args.source, fps=args.fps or None, depth_scale=args.depth_scale)
    if tuple(source.camera_size) != tuple(camera_size):
        source.close()
        raise ValueError(f"--source {args.source}: depth is {source.camera_size[0]}x{source.camera_size[1]}, "
                         f"the camera {camera_size[0]}x{camera_size[1]}")  # fmt: skip
    return source


def run(args, log) -> int:
    import diffprocam
    import runtime

    if args.frames is not None and args.frames < 1:
        raise ValueError("--frames: expected a positive number of frames")
    if not args.follow_radius > 0:
        raise ValueError(f"--follow-radius: expected a positive distance, got {args.follow_radius}")
    height, pitch = _mount(args.follow_mount)
    sink_kind = args.sink.partition(":")[0]
    if sink_kind not in ("ros", "null"):
        raise ValueError(f"--sink {args.sink}: --app follow sends velocity commands: use ros or null")
    publisher = None
    if sink_kind == "ros":
        from ..ros_follow import RosFollowPublisher

        try:
            publisher = RosFollowPublisher(master_timeout_s=args.ros_timeout, log=log)
        except runtime.MissingDependency as error:
            raise ValueError(str(error)) from error
    sim = args.source == "sim"
    try:
        if sim:
            source = FollowSim(seed=args.seed, scale=args.sim_scale)
            camera = source.camera
            height, pitch = source.world.camera_height, source.world.camera_pitch_deg
        else:
            if args.calib is None:
                raise ValueError(
                    f"--calib camera.json (the depth camera) is required for --source {args.source}"
                )
            camera = diffprocam.load(args.calib).camera
            source = _device_frames(args, camera.size)
            log("live: follow: no laser on this source: the corridor sees no obstacles")
        tracker = PersonTracker(camera, PersonTrackerConfig(camera_height_m=height, camera_pitch_deg=pitch))
        follower = FollowerConfig(radius_m=args.follow_radius)
        log(f"live: follow, {args.source} -> {args.sink}, target circle {args.follow_radius:g} m")
        command, last_t = VelocityCommand.stop("start"), None
        statuses, errors, collisions, n = collections.Counter(), [], 0, 0
        started = time.perf_counter()
        while args.frames is None or n < args.frames:
            if sim:
                t, depth, points, odometry, clearance = source.read()
                if source.new_walk:
                    tracker.reset()
                    source.new_walk, last_t = False, None
                collisions += clearance < 0
            else:
                try:
                    frame = source.read()
                except runtime.SourceExhausted:
                    break
                if frame is None:
                    continue
                t, depth, points, odometry = frame.t, frame.depth, np.zeros((0, 2)), None
            dt = 1.0 / 10.0 if last_t is None else max(t - last_t, 1e-3)
            last_t = t
            track = tracker.update(depth, t, odometry)
            person = track.floor if track.has_track else None
            command = follow_command(person, track.velocity, points, command, dt, follower)
            if not track.has_track:
                command = VelocityCommand.stop(track.status)
            if publisher is not None:
                publisher.publish(command, person)
            if sim:
                x, y, *_ = source.world.walk.state(t)
                errors.append(abs(math.hypot(x - odometry[0], y - odometry[1]) - args.follow_radius))
                source.drive(command)
            statuses[track.status] += 1
            if not args.json:
                person_xy = None if person is None else [round(float(v), 3) for v in person]
                print(json.dumps({"frame": n, "status": track.status, "v": round(command.v, 3),
                                  "omega": round(command.omega, 3), "person": person_xy}), flush=True)  # fmt: skip
            n += 1
    finally:
        if publisher is not None:
            publisher.close()
        if "source" in locals():
            source.close()
    if args.json:
        summary = {"frames": n, "fps": round(n / max(time.perf_counter() - started, 1e-9), 2),
                   "statuses": dict(statuses)}  # fmt: skip
        if publisher is not None:
            summary["published"] = {"cmd_vel": publisher.commands, "person": publisher.points}
        if sim and errors:
            summary["follow"] = {"mean_distance_error_m": round(float(np.mean(errors)), 4),
                                 "collisions": int(collisions)}  # fmt: skip
        print(json.dumps(summary))
    return 0
