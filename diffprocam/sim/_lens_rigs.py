"""Simulated projector–camera rigs with lenses unlike the default rig's, for studies of error models.

The default rig (:func:`~diffprocam.sim.default_procam_rig`) has ``k3 = 0`` on both devices and no
tangential term on the projector: a calibration that fixes those terms at zero is then exactly right
there, and would look honest on it while being biased on real lenses. These rigs are "independent" of
that choice:

- ``"k3"``: a 640×480 camera of 63° horizontal field with a 6th-order radial term (``k3 = −0.12``) and
  some decentring, and a table-top 640×400 projector throwing upward with ``k3 ≠ 0`` too.
- ``"wide"``: a wide-angle 640×480 camera (88° horizontal field, strong barrel distortion with
  ``k3 ≠ 0``) and a ceiling-mount projector: mounted upside down 35 cm above the camera and throwing
  down and forward, so that ``T_projector_camera`` holds a half turn about the viewing direction and
  the projector's principal point lies beyond the top of the image as the room sees it.

Both keep the half-size default rig's image sizes (640×480 camera, 640×400 projector), so one compiled
calibration serves all of them.
"""

import jax.numpy as jnp
import numpy as np

from ..models import Camera, ProcamRig, Projector, RigidTransform, so3_exp
from ._rigs import _aim_projector

LENS_RIGS = ("k3", "wide")


def _ceiling_mount(T_projector_world: RigidTransform, target) -> RigidTransform:
    """The same projector turned upside down: a half turn of the device about the line from its centre
    to ``target`` (the image-centre ray keeps landing on the target; up and down swap)."""
    T_world_projector = T_projector_world.inverse()
    centre = np.asarray(T_world_projector.t, float)
    axis = np.asarray(target, float) - centre
    R_half = np.asarray(so3_exp(jnp.asarray(np.pi * axis / np.linalg.norm(axis))))
    R = R_half @ np.asarray(T_world_projector.R, float)
    return RigidTransform(jnp.asarray(R), jnp.asarray(centre)).inverse()


def lens_procam_rig(kind: str) -> ProcamRig:
    """One of the rigs of :data:`LENS_RIGS` (see the module docstring); the camera frame is the world."""
    if kind == "k3":
        camera = Camera(520.0, 519.0, 322.4, 236.8, 640, 480, dist=[-0.21, 0.11, 3e-4, -2e-4, -0.12])
        projector = Projector.from_throw_ratio(
            640, 400, 1.0, lens_shift=(-0.02, 0.5), dist=[0.04, -0.05, 0.0, 0.0, 0.1]
        )
        T = _aim_projector(projector, centre=(-0.15, 0.02, 0.0), target=(0.0, 0.0, 0.75))
    elif kind == "wide":
        camera = Camera(330.0, 330.5, 318.2, 243.1, 640, 480, dist=[-0.28, 0.09, -2e-4, 4e-4, -0.012])
        projector = Projector.from_throw_ratio(
            640, 400, 0.8, lens_shift=(0.0, 0.6), dist=[0.05, -0.08, 0.0, 0.0, 0.06]
        )
        target = (0.0, 0.05, 0.7)
        T = _ceiling_mount(_aim_projector(projector, centre=(0.02, -0.35, 0.05), target=target), target)
    else:
        raise ValueError(f"lens rig: expected one of {', '.join(LENS_RIGS)}, got {kind!r}")
    return ProcamRig(camera, projector, T)
