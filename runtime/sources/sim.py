"""The simulator as a live source: depth and colour frames of the Kinect-v2-like rig watching a moving scene.

Ray casting a 512×424 frame takes ~0.1 s on a CPU, too slow for 30–60 fps, so the source renders a
cycle of ``cycle`` frames at start-up (scene times ``k / fps``) and plays it in a loop at ``fps``; the
scene's motion should be periodic over the cycle for a seamless loop. Sequence numbers keep counting
across cycles. Frames are timestamped when they are delivered, as a device driver would.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.models import RigidTransform
from diffprocam.render.imaging import camera_rays
from diffprocam.render.rigs import RgbdRig, default_rgbd_rig
from diffprocam.render.scene import Box, Plane, Sphere, cast_rays

from ..frames import Frame
from .pacing import Pacer


def orbiting_ball_scene(t: float, period_s: float = 1.0) -> tuple:
    """A wall 3 m away, a box standing before it and a ball circling in front of both once per
    ``period_s`` (periodic, so a pre-rendered cycle of one period loops seamlessly)."""
    phase = 2 * np.pi * t / period_s
    ball = Sphere(
        jnp.array([0.45 * np.cos(phase), 0.1 + 0.2 * np.sin(phase), 2.0]), 0.22, albedo=(0.9, 0.35, 0.25)
    )
    box = Box(
        RigidTransform(jnp.eye(3), jnp.array([-0.55, 0.35, 2.6])), (0.25, 0.35, 0.2), albedo=(0.3, 0.5, 0.85)
    )
    wall = Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, 3.0])), albedo=0.75)
    return (wall, box, ball)


def render_rgbd(scene: tuple, rays) -> tuple[np.ndarray, np.ndarray]:
    """Z-depth (float32 metres, NaN on a miss) and a Lambert-shaded colour image (uint8 RGB) of a scene
    seen along ``rays`` (unit directions ``(h, w, 3)`` from the depth camera's centre)."""
    depth, colour = _render(scene, rays)
    return np.asarray(depth), np.asarray(colour)


@jax.jit
def _render(scene, rays):
    hit = cast_rays(scene, jnp.zeros(3, rays.dtype), rays)
    depth = jnp.where(hit.hit, hit.distance * rays[..., 2], jnp.nan).astype(jnp.float32)
    facing = jnp.abs(jnp.sum(hit.normal * rays, axis=-1))[..., None]  # light at the camera
    colour = jnp.clip(255.0 * hit.albedo * (0.35 + 0.65 * facing), 0, 255)
    return depth, jnp.round(colour).astype(jnp.uint8)


class SimSource:
    """Pre-rendered RGB-D frames of a moving scene, played at ``fps``.

    **Arguments:** ``scene_at``: ``t (seconds) -> scene`` (a tuple of primitives in the depth camera's
    frame; default: :func:`orbiting_ball_scene` with one orbit per cycle); ``rig``: an :class:`~diffprocam.render.rigs.RgbdRig` (default: ``default_rgbd_rig()``);
    ``fps``: playback rate (``None``: as fast as read); ``cycle``: frames rendered and looped.

    **Attributes:** ``rig``; ``camera_size``: ``(w, h)`` of the depth images; ``frames``: the cycle, a
    list of ``(depth, colour)``.
    """

    def __init__(self, scene_at=None, rig: RgbdRig | None = None, fps: float | None = 30.0, cycle: int = 30):
        self.rig = rig if rig is not None else default_rgbd_rig()
        camera = self.rig.depth_camera
        self.camera_size = (camera.width, camera.height)
        rays = camera_rays(camera, 1)[..., 0, :]
        rate = fps or 30.0
        if scene_at is None:
            scene_at = functools.partial(orbiting_ball_scene, period_s=cycle / rate)
        self.frames = [render_rgbd(scene_at(k / rate), rays) for k in range(cycle)]
        self._pacer = Pacer(fps)
        self._index = 0

    def read(self) -> Frame:
        depth, colour = self.frames[self._index % len(self.frames)]
        t = self._pacer.wait()
        self._index += 1
        return Frame(self._index - 1, t, depth, colour)

    def close(self) -> None:
        pass
