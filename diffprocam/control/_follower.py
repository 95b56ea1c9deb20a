"""The person follower of Claassen et al. 2014 (§3.2, Fig. 5a): hold the person on a target circle.

The target point ``T`` is where the straight line from the robot to the person ``P`` crosses the circle
of radius ``r`` around the person: ``T = P (1 − r / |P|)`` in the robot's base frame (x forward, y left,
metres). The translational velocity points at ``T`` with a magnitude proportional to the distance,
``k_v |T|`` (negative, backing off, when the person is inside the circle), and the heading turns towards
the person, ``ω = k_ω · atan2(P_y, P_x)``, so the person stays in the depth camera's view.

Added to the paper's law, for a moving person and a real base: the person's velocity along the line
of sight (the tracker's Kalman estimate) is fed forward, so a person walking away at a steady speed is
followed without the steady lag ``v / k_v`` a proportional law leaves; a unicycle drives along its
heading only, so the speed is scaled by ``cos`` of the bearing (no driving sideways past the person);
speeds and accelerations are limited; and without a track the command is a stop (decelerating within
the acceleration limits is the base's job: the command is zero).
"""

import dataclasses
import math

import numpy as np

from ._corridor import CorridorConfig, corridor_check


@dataclasses.dataclass(frozen=True)
class FollowerConfig:
    """**Fields:** ``radius_m``: the target circle (the paper's ~1 m); ``k_v`` (1/s), ``k_omega`` (1/s):
    the proportional gains; ``feed_forward``: share of the person's radial velocity added; ``v_max``,
    ``v_min`` (m/s, ``v_min ≤ 0`` backs off), ``omega_max`` (rad/s); ``a_max`` (m/s²), ``alpha_max``
    (rad/s²): acceleration limits."""

    radius_m: float = 1.0
    k_v: float = 1.2
    k_omega: float = 2.0
    feed_forward: float = 1.0
    v_max: float = 1.0
    v_min: float = -0.3
    omega_max: float = 1.5
    a_max: float = 1.5
    alpha_max: float = 4.0


@dataclasses.dataclass(frozen=True)
class VelocityCommand:
    """A base command: ``v`` forward (m/s), ``omega`` counter-clockwise (rad/s), ``status`` (why)."""

    v: float
    omega: float
    status: str

    @classmethod
    def stop(cls, status: str) -> "VelocityCommand":
        return cls(0.0, 0.0, status)


def target_point(person, radius_m: float) -> np.ndarray:
    """``T = P (1 − r/|P|)``: the target circle's point on the line from the robot to the person."""
    p = np.asarray(person, float)
    distance = float(np.hypot(*p))
    return p * (1.0 - radius_m / max(distance, 1e-9))


def limit_acceleration(value: float, previous: float, rate: float, dt: float) -> float:
    """``value`` moved at most ``rate · dt`` away from ``previous``."""
    step = rate * max(dt, 0.0)
    return float(np.clip(value, previous - step, previous + step))


def follow_velocity(person, person_velocity=None, config: FollowerConfig = FollowerConfig()):
    """The unlimited speed along the velocity vector and its bearing, ``(speed, bearing)``.

    **Arguments:** ``person``: ``(x, y)`` in the base frame (m); ``person_velocity``: the person's velocity
    over the floor in the base's axes (m/s) or ``None``. ``speed = k_v (|P| − r)`` plus the fed-forward
    radial velocity; the vector points at the target ``T``, i.e. along the bearing of ``P``.
    """
    p = np.asarray(person, float)
    distance = float(np.hypot(*p))
    speed = config.k_v * (distance - config.radius_m)
    if person_velocity is not None:
        speed += config.feed_forward * float(np.dot(person_velocity, p / max(distance, 1e-9)))
    return speed, math.atan2(p[1], p[0])


def follower_command(person, person_velocity, previous: VelocityCommand, dt: float,
                     config: FollowerConfig = FollowerConfig(), heading=None,
                     speed_limit: float | None = None) -> VelocityCommand:  # fmt: skip
    """The limited unicycle command for the follower's velocity vector; ``person`` ``None`` (no track)
    stops.

    **Arguments:** ``previous``: the last command (for the acceleration limits); ``dt``: seconds since it;
    ``heading``: the direction to drive in instead of the person's bearing (radians in the base frame:
    the corridor check's shifted vector), or ``None``; ``speed_limit``: a cap on the forward speed (m/s,
    the corridor's slow-down). The base drives along its heading, so the speed is the vector's
    component along it (``cos`` of the angle to turn); the turn rate is ``k_ω`` times that angle.
    """
    if person is None:
        return VelocityCommand.stop("no track: stopped")
    speed, bearing = follow_velocity(person, person_velocity, config)
    direction = bearing if heading is None else heading
    v = speed * max(math.cos(direction), 0.0) if speed > 0 else speed * max(math.cos(bearing), 0.0)
    v = float(
        np.clip(v, config.v_min, config.v_max if speed_limit is None else min(config.v_max, speed_limit))
    )
    omega = float(np.clip(config.k_omega * direction, -config.omega_max, config.omega_max))
    v = limit_acceleration(v, previous.v, config.a_max, dt)
    omega = limit_acceleration(omega, previous.omega, config.alpha_max, dt)
    return VelocityCommand(v, omega, "following")


def follow_command(person, person_velocity, scan_points, previous: VelocityCommand, dt: float,
                   config: FollowerConfig = FollowerConfig(), corridor=None) -> VelocityCommand:  # fmt: skip
    """One step of the follower with the laser corridor (Fig. 5): the command for this frame.

    **Arguments:** ``person``: the tracked person ``(x, y)`` in the base frame, ``None`` without a track
    (→ stop); ``person_velocity``: its velocity (m/s) or ``None``; ``scan_points``: laser points ``(N, 2)``
    in the base frame; ``previous``: the last command; ``dt``: seconds since it; ``corridor``: a
    :class:`~diffprocam.control.CorridorConfig` (default limits).

    **Returns:** a :class:`VelocityCommand` whose ``status`` is ``"following"``, ``"steering"`` (the
    vector shifted round an obstacle), ``"blocked"`` (stopped, turning towards the person) or
    ``"no track: stopped"``.
    """
    if person is None:
        return VelocityCommand.stop("no track: stopped")
    corridor = corridor or CorridorConfig()
    speed, bearing = follow_velocity(person, person_velocity, config)
    if speed <= 0:  # holding or backing off: the corridor ahead does not matter, the rear is not scanned
        return follower_command(person, person_velocity, previous, dt, config, speed_limit=0.0)
    check = corridor_check(scan_points, bearing, person, corridor)
    if check.heading is None:
        command = follower_command(person, person_velocity, previous, dt, config, speed_limit=0.0)
        return VelocityCommand(command.v, command.omega, "blocked")
    command = follower_command(person, person_velocity, previous, dt, config, heading=check.heading,
                               speed_limit=check.speed_limit)  # fmt: skip
    return VelocityCommand(command.v, command.omega, "following" if check.status == "free" else "steering")
