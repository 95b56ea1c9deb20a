"""Person tracking over a depth sequence, and its scoring against the simulator's truth."""

import math

import numpy as np

from ..perceive import PersonTracker, PersonTrackerConfig


def person_json(frame: int, track) -> dict:
    """The command line's line for one frame: ``{"frame": i, "person": {"x", "y", "z"} | null}`` (the
    body axis on the floor in the camera frame, metres, while the person is measured), plus the
    tracker's ``status``."""
    person = None
    if track.measured:
        x, y, z = (round(float(v), 4) for v in track.camera)
        person = {"x": x, "y": y, "z": z}
    return {"frame": int(frame), "person": person, "status": track.status}


def score_person_tracks(tracks, truths, min_visible: float = 0.5, false_error_m: float = 0.5) -> dict:
    """Detection and accuracy against the simulator's :class:`~diffprocam.sim.FrameTruth` s.

    **Returns:** ``frames``; ``in_view``: frames with at least ``min_visible`` of the person in view;
    ``detection_rate``: share of those with a report; ``mean_error_m``, ``p95_error_m``: floor-position
    error of those reports (m); ``false_reports``: reports on frames without the person in view or more
    than ``false_error_m`` off; ``false_report_rate``: their share of all frames.
    """
    in_view = errors = false = 0
    error_values = []
    for track, truth in zip(tracks, truths, strict=True):
        visible = truth.visible_fraction >= min_visible
        in_view += visible
        if not track.measured:
            continue
        error = float(np.hypot(*(np.asarray(track.floor) - truth.person_base)))
        if truth.visible_fraction == 0.0 or error > false_error_m:
            false += 1
        elif visible:
            errors += 1
            error_values.append(error)
    n = len(truths)
    return {
        "frames": n,
        "in_view": in_view,
        "detection_rate": errors / in_view if in_view else math.nan,
        "mean_error_m": float(np.mean(error_values)) if error_values else math.nan,
        "p95_error_m": float(np.percentile(error_values, 95)) if error_values else math.nan,
        "false_reports": false,
        "false_report_rate": false / n if n else math.nan,
    }


def simulated_person_frames(frames: int = 150, rate_hz: float = 10.0, seed: int = 0, camera=None,
                            with_truth: bool = False):  # fmt: skip
    """The turning-robot sequence (:func:`~diffprocam.sim.turning_robot_sequence`), rendered lazily.

    **Returns:** ``(camera, frames)``: the depth camera and a generator of ``(k, t, depth)`` (with
    ``with_truth``: ``(k, t, depth, colour, odometry, truth)``), ``t = k / rate_hz`` seconds.
    ``camera`` replaces the simulated lens (same mounting).
    """
    import dataclasses

    from ..sim import frame_key, turning_robot_sequence

    world, pose_at = turning_robot_sequence()
    if camera is not None:
        world = dataclasses.replace(world, camera=camera)

    def generate():
        for k in range(frames):
            t = k / rate_hz
            pose = pose_at(t)
            f = world.frame(t, pose, frame_key(seed, k))
            yield (k, t, f.depth, f.colour, pose, f.truth) if with_truth else (k, t, f.depth)

    return world.camera, generate()


def track_person(frames, camera, config: PersonTrackerConfig | None = None):
    """Track the person over ``frames`` of ``(index, t, depth)`` or ``(index, t, depth, colour, odometry,
    …)``: a generator of ``(index, PersonTrack)`` (:class:`~diffprocam.perceive.PersonTracker`; the
    odometry, where given, lets it tell the robot's turns from the person's walk)."""
    tracker = PersonTracker(camera, config)
    for frame in frames:
        index, t, depth = frame[:3]
        odometry = frame[4] if len(frame) > 4 else None
        yield index, tracker.update(depth, t, odometry)
