"""The person follower in closed loop on the simulated mobile robot.

Each step renders what the robot's depth camera and laser see from its current pose
(:class:`~diffprocam.sim.MobileWorld`), tracks the person (:class:`~diffprocam.perceive.PersonTracker`,
given the base's odometry), computes the follower's command with the laser corridor
(:func:`~diffprocam.control.follow_command`) and drives the unicycle base with it for one frame
period. The score uses the simulator's truth: the distance error to the target circle,
``| |P − robot| − r |``, collisions (the base's footprint overlapping an obstacle or the person) and the
share of frames with a track.
"""

import dataclasses
import math

import numpy as np

from ..control import CorridorConfig, FollowerConfig, VelocityCommand, follow_command, scan_points
from ..perceive import PersonTracker, PersonTrackerConfig
from ..sim import MobileWorld, follow_walks, frame_key, unicycle_step


@dataclasses.dataclass(frozen=True)
class FollowRun:
    """One closed-loop run. **Fields:** ``name``; ``times`` ``(N,)`` s; ``robot`` ``(N, 3)`` poses;
    ``person`` ``(N, 2)`` true positions; ``commands`` ``(N, 2)`` ``(v, ω)``; ``statuses``: the tracker's
    per frame; ``distance_error`` ``(N,)`` m; ``clearance`` ``(N,)`` m; ``obstacles``: the world's."""

    name: str
    times: np.ndarray
    robot: np.ndarray
    person: np.ndarray
    commands: np.ndarray
    statuses: tuple[str, ...]
    distance_error: np.ndarray
    clearance: np.ndarray
    obstacles: tuple

    def summary(self) -> dict:
        """``{"walk", "frames", "seconds", "mean_distance_error_m", "max_distance_error_m", "collisions",
        "min_clearance_m", "track_kept", "lost_track_s"}``."""
        kept = np.array([s in ("tracking", "coasting") for s in self.statuses])
        dt = float(np.median(np.diff(self.times))) if len(self.times) > 1 else 0.0
        return {
            "walk": self.name,
            "frames": len(self.times),
            "seconds": round(float(self.times[-1] - self.times[0] + dt), 2) if len(self.times) else 0.0,
            "mean_distance_error_m": round(float(np.mean(self.distance_error)), 4),
            "max_distance_error_m": round(float(np.max(self.distance_error)), 4),
            "collisions": int(np.sum(self.clearance < 0.0)),
            "min_clearance_m": round(float(np.min(self.clearance)), 4),
            "track_kept": round(float(np.mean(kept)), 4),
            "lost_track_s": round(float(np.sum(~kept) * dt), 2),
        }


def run_follow(world: MobileWorld, start, duration_s: float | None = None, rate_hz: float = 10.0,
               seed: int = 0, follower: FollowerConfig | None = None,
               corridor: CorridorConfig | None = None, progress=None) -> FollowRun:  # fmt: skip
    """Follow ``world``'s walk from robot pose ``start`` for ``duration_s`` seconds (default: the walk
    and 3 s more) at ``rate_hz``; a :class:`FollowRun`."""
    follower, corridor = follower or FollowerConfig(), corridor or CorridorConfig()
    tracker = PersonTracker(
        world.camera,
        PersonTrackerConfig(camera_height_m=world.camera_height, camera_pitch_deg=world.camera_pitch_deg),
    )
    duration_s = world.walk.duration_s + 3.0 if duration_s is None else duration_s
    dt = 1.0 / rate_hz
    pose, command = tuple(start), VelocityCommand.stop("start")
    rows, statuses = [], []
    angles = world.laser_angles
    for k in range(int(round(duration_s * rate_hz))):
        t = k * dt
        frame = world.frame(t, pose, frame_key(seed, k))
        track = tracker.update(frame.depth, t, odometry=pose)
        person = track.floor if track.has_track else None
        command = follow_command(person, track.velocity, scan_points(frame.scan, angles), command, dt,
                                 follower, corridor)  # fmt: skip
        x, y, *_ = world.walk.state(t)
        distance = math.hypot(x - pose[0], y - pose[1])
        rows.append((t, *pose, x, y, command.v, command.omega, abs(distance - follower.radius_m),
                     world.clearance(pose, t)))  # fmt: skip
        statuses.append(track.status)
        pose = unicycle_step(pose, command.v, command.omega, dt)
        if progress is not None and k % 50 == 0:
            progress(f"{world.walk.name}: {t:.1f} s, {track.status}, v {command.v:.2f} m/s")
    a = np.array(rows)
    return FollowRun(world.walk.name, a[:, 0], a[:, 1:4], a[:, 4:6], a[:, 6:8], tuple(statuses), a[:, 8],
                     a[:, 9], world.obstacles)  # fmt: skip


def simulate_follow(walks: int = 5, scale: float = 1.0, rate_hz: float = 10.0, seed: int = 0,
                    duration_s: float | None = None, progress=None) -> tuple[dict, list[FollowRun]]:  # fmt: skip
    """The closed loop over the first ``walks`` scripted walks (:func:`~diffprocam.sim.follow_walks`).

    **Returns:** ``(summary, runs)``: the summary holds each walk's :meth:`FollowRun.summary` under
    ``"walks"`` and over all frames ``"mean_distance_error_m"``, ``"collisions"``, ``"track_kept"``,
    ``"lost_track_s"``.
    """
    if not 1 <= walks <= 5:
        raise ValueError(f"walks: expected 1 to 5 scripted walks, got {walks}")
    if not 0.25 <= scale <= 1.0:
        raise ValueError(f"scale: expected an image scale in [0.25, 1], got {scale}")
    runs = [run_follow(world, start, duration_s, rate_hz, seed, progress=progress)
            for world, start in follow_walks(scale)[:walks]]  # fmt: skip
    errors = np.concatenate([r.distance_error for r in runs])
    kept = np.concatenate([[s in ("tracking", "coasting") for s in r.statuses] for r in runs])
    summary = {
        "walks": [r.summary() for r in runs],
        "frames": int(errors.size),
        "mean_distance_error_m": round(float(np.mean(errors)), 4),
        "collisions": int(sum(np.sum(r.clearance < 0.0) for r in runs)),
        "min_clearance_m": round(float(min(np.min(r.clearance) for r in runs)), 4),
        "track_kept": round(float(np.mean(kept)), 4),
        "lost_track_s": round(float(np.sum(~kept) / rate_hz), 2),
    }
    return summary, runs
