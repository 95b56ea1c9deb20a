"""The laser corridor of Claassen et al. 2014 (§3.2, Fig. 5b): keep the follower's path free.

Around the follower's velocity vector lies a corridor; every laser point inside it is an obstacle. A
point ``q`` (base frame, x forward, y left, metres) is inside when all four limits of Fig. 5 hold:

- it is at most ``max_distance_m`` from the robot, ``|q| ≤ d_max``;
- it is at most ``half_width_m`` from the line of the vector, ``|q × u| ≤ w`` (``u`` the unit vector);
- it is at most ``max_angle_deg`` off the vector's direction, ``∠(q, u) ≤ α`` (ahead, not beside);
- it is more than ``person_radius_m`` from the tracked person (the target's own legs are no obstacle).

While the corridor holds points, the vector is turned by ``step_deg`` alternately to either side, up to
``max_shift_deg``, and the first free direction is taken; if none is free the robot stops (turning on
the spot towards the person is still allowed: the base is round). The nearest point ahead slows the
robot down linearly from ``slow_distance_m`` to a stop at ``stop_distance_m``.
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class CorridorConfig:
    """The corridor's limits (see the module docstring); ``robot_v_max`` (m/s) is the speed the slow-down
    scales from."""

    max_distance_m: float = 1.5
    half_width_m: float = 0.34
    max_angle_deg: float = 80.0
    person_radius_m: float = 0.45
    step_deg: float = 10.0
    max_shift_deg: float = 60.0
    stop_distance_m: float = 0.32
    slow_distance_m: float = 1.0
    robot_v_max: float = 1.0


@dataclasses.dataclass(frozen=True)
class CorridorResult:
    """**Fields:** ``heading``: the free direction (rad, base frame) or ``None`` when every direction up
    to the shift limit is blocked; ``shift``: its angle from the requested one (rad); ``speed_limit``
    (m/s) from the nearest point ahead; ``nearest_m``: that point's distance (``inf``: none);
    ``status``: ``"free"``, ``"steering"`` or ``"blocked"``."""

    heading: float | None
    shift: float
    speed_limit: float
    nearest_m: float
    status: str


def scan_points(ranges, angles) -> np.ndarray:
    """Laser ranges (m; ``inf``/NaN/0: no return) at bearings ``angles`` (rad) → points ``(N, 2)``."""
    r, a = np.asarray(ranges, float), np.asarray(angles, float)
    keep = np.isfinite(r) & (r > 0)
    return np.stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])], axis=1)


def in_corridor(
    points, direction: float, person=None, config: CorridorConfig = CorridorConfig()
) -> np.ndarray:
    """Which ``points`` ``(N, 2)`` lie inside the corridor around ``direction`` (rad): the four limits."""
    q = np.asarray(points, float).reshape(-1, 2)
    u = np.array([math.cos(direction), math.sin(direction)])
    distance = np.hypot(q[:, 0], q[:, 1])
    along = q @ u
    off_line = np.abs(q[:, 0] * u[1] - q[:, 1] * u[0])
    angle_ok = along >= distance * math.cos(math.radians(config.max_angle_deg))
    inside = (distance <= config.max_distance_m) & (off_line <= config.half_width_m) & angle_ok & (along > 0)
    if person is not None:
        inside &= np.hypot(q[:, 0] - person[0], q[:, 1] - person[1]) > config.person_radius_m
    return inside


def corridor_check(points, direction: float, person=None, config: CorridorConfig = CorridorConfig()):
    """Shift the velocity vector until its corridor is free (Fig. 5b); a :class:`CorridorResult`.

    **Arguments:** ``points``: laser points ``(N, 2)`` in the base frame; ``direction``: the requested
    vector's bearing (rad); ``person``: the tracked person ``(x, y)`` or ``None``.
    """
    q = np.asarray(points, float).reshape(-1, 2)
    if person is not None and len(q):
        q = q[np.hypot(q[:, 0] - person[0], q[:, 1] - person[1]) > config.person_radius_m]
    steps = int(config.max_shift_deg // config.step_deg)
    shifts = [0.0] + [s * k * math.radians(config.step_deg) for k in range(1, steps + 1) for s in (1, -1)]
    for shift in shifts:
        heading = direction + shift
        if not in_corridor(q, heading, None, config).any():
            nearest = _nearest_ahead(q, heading, config)
            return CorridorResult(heading, shift, _speed_limit(nearest, config), nearest,
                                  "free" if shift == 0.0 else "steering")  # fmt: skip
    return CorridorResult(None, 0.0, 0.0, _nearest_ahead(q, direction, config), "blocked")


def _nearest_ahead(q, heading, config) -> float:
    """The nearest point in a band of the corridor's width straight ahead along ``heading``."""
    if not len(q):
        return math.inf
    u = np.array([math.cos(heading), math.sin(heading)])
    along = q @ u
    band = (along > 0) & (np.abs(q[:, 0] * u[1] - q[:, 1] * u[0]) <= config.half_width_m)
    return float(along[band].min()) if band.any() else math.inf


def _speed_limit(nearest: float, config: CorridorConfig) -> float:
    span = config.slow_distance_m - config.stop_distance_m
    return config.robot_v_max * float(np.clip((nearest - config.stop_distance_m) / span, 0.0, 1.0))
