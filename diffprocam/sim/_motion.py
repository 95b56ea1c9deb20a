"""Moving scenes for the runtime: a ball, a box and a person-sized cylinder in front of a wall and
above a floor, on smooth paths (sums of slow sinusoids) whose amplitudes, frequencies and phases are
drawn from a seed. The frame is a depth camera's (x right, y down, z forward), the camera ~1 m above
the floor looking horizontally at a wall 3 m away.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..models import RigidTransform, so3_exp
from ._scene import Box, Cylinder, Plane, Sphere

_FLOOR_Y = 1.0  # metres below the camera
_WALL_Z = 3.0


class MovingScene(eqx.Module):
    """Smooth trajectories of three objects; :meth:`at` gives the scene at time ``t`` seconds.

    **Fields:** ``amplitude``, ``frequency`` (Hz), ``phase``: ``(3, 3)`` per object and axis;
    ``centre``: ``(3, 3)`` rest positions; ``spin``: the box's rotation rate (rad/s).
    """

    amplitude: Float[Array, "3 3"]
    frequency: Float[Array, "3 3"]
    phase: Float[Array, "3 3"]
    centre: Float[Array, "3 3"]
    spin: Float[Array, ""]

    @classmethod
    def from_seed(cls, seed: int = 0) -> "MovingScene":
        """Paths drawn deterministically from ``seed``, kept between floor, wall and camera."""
        rng = np.random.default_rng(seed)
        centre = np.array([[-0.5, 0.1, 1.8], [0.5, 0.7, 2.0], [0.0, _FLOOR_Y - 0.85, 2.4]])
        amplitude = np.array([[0.4, 0.25, 0.3], [0.3, 0.0, 0.3], [0.8, 0.0, 0.2]]) * rng.uniform(
            0.6, 1.0, (3, 3)
        )
        frequency = rng.uniform(0.05, 0.25, (3, 3))
        phase = rng.uniform(0, 2 * np.pi, (3, 3))
        return cls(
            jnp.asarray(amplitude),
            jnp.asarray(frequency),
            jnp.asarray(phase),
            jnp.asarray(centre),
            jnp.asarray(rng.uniform(0.3, 0.8)),
        )

    def positions(self, t: Float[Array, ""]) -> Float[Array, "3 3"]:
        """Object centres at time ``t`` (ball, box, cylinder)."""
        return self.centre + self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)

    def at(self, t: Float[Array, ""]) -> tuple:
        """The scene at time ``t``: wall, floor, ball, box, cylinder (object ids 0–4)."""
        p = self.positions(jnp.asarray(t, dtype=self.centre.dtype))
        eye = jnp.eye(3, dtype=self.centre.dtype)
        wall = Plane(RigidTransform(eye, jnp.array([0.0, 0.0, _WALL_Z])), albedo=(0.75, 0.72, 0.65))
        floor_R = jnp.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # plane y → world z
        floor = Plane(
            RigidTransform(floor_R, jnp.array([0.0, _FLOOR_Y, 0.0])),
            bounds=(-5.0, 5.0, -0.5, _WALL_Z),
            albedo=(0.45, 0.4, 0.35),
        )
        ball = Sphere(p[0], 0.12, albedo=(0.8, 0.25, 0.2))
        box_R = so3_exp(jnp.stack([0.0 * t, self.spin * t, 0.0 * t]).astype(self.centre.dtype))
        box = Box(RigidTransform(box_R, p[1]), (0.2, 0.3, 0.2), albedo=(0.25, 0.5, 0.8))
        person = Cylinder(RigidTransform(eye, p[2]), 0.2, 0.85, albedo=(0.55, 0.6, 0.5))
        return (wall, floor, ball, box, person)
