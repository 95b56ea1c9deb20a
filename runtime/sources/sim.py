"""The simulator as a live source: the Kinect-v2-like rig watching the simulator's moving scene.

Each frame is the depth camera's noisy depth (``diffprocam.sim.simulate_depth_measurement``: axial
noise growing with distance, no measurement at depth edges, grazing incidence and out of range) and a
colour image on the same pixels (the surface albedo under a light at the camera: what a registered
Kinect colour image gives a content callback). Ray casting a 512×424 frame takes ~0.1 s on a CPU, too
slow for 30–60 fps, so the source renders ``cycle`` frames at start-up (scene times ``k / fps``) and
plays them forward and back (a ping-pong loop has no jump where it wraps) at ``fps``. Sequence numbers
keep counting across cycles; frames are timestamped when they are delivered, as a driver would.
"""

import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.sim import (
    DepthRender,
    KinectNoise,
    MovingScene,
    RgbdRig,
    camera_rays,
    cast_rays,
    default_rgbd_rig,
    simulate_depth_measurement,
)
from diffprocam.sim._imaging import cast_floats

from ..frames import Frame
from .pacing import Pacer


@jax.jit
def _render(scene, rays, key):
    hit = cast_rays(scene, jnp.zeros(3, rays.dtype), rays)
    cos = jnp.abs(jnp.sum(hit.normal * rays, axis=-1))
    exact = DepthRender(
        jnp.where(hit.hit, hit.distance * rays[..., 2], jnp.inf), cos, hit.object_id, hit.point
    )
    depth = simulate_depth_measurement(exact, key, KinectNoise()).astype(jnp.float32)
    colour = jnp.clip(255.0 * hit.albedo * (0.35 + 0.65 * cos[..., None]), 0, 255)
    return depth, jnp.round(colour).astype(jnp.uint8)


def render_rgbd(scene: tuple, rays, key) -> tuple[np.ndarray, np.ndarray]:
    """Noisy z-depth (float32 metres, 0 = no measurement) and a Lambert-shaded colour image (uint8 RGB)
    of ``scene`` seen along ``rays`` (unit float32 directions ``(h, w, 3)`` from the depth camera's centre)."""
    depth, colour = _render(cast_floats(scene, rays.dtype), rays, key)
    return np.asarray(depth), np.asarray(colour)


class SimSource:
    """Pre-rendered RGB-D frames of a moving scene, played at ``fps``.

    **Arguments:** ``scene_at``: ``t (seconds) -> scene`` (a tuple of primitives in the depth camera's
    frame; default: ``MovingScene.from_seed(seed).at``, a ball, a box and a person-sized cylinder);
    ``rig``: an :class:`~diffprocam.sim.RgbdRig` (default: ``default_rgbd_rig()``); ``fps``: playback
    rate (``None``: as fast as read; the scene is sampled at 30 Hz then); ``cycle``: frames rendered;
    ``seed``: scene paths and depth noise.

    **Attributes:** ``rig``; ``camera_size``: ``(w, h)`` of the depth images; ``frames``: the rendered
    ``(depth, colour)`` pairs, played forward and back.
    """

    def __init__(self, scene_at=None, rig: RgbdRig | None = None, fps: float | None = 30.0, cycle: int = 30,
                 seed: int = 0):  # fmt: skip
        self.rig = rig if rig is not None else default_rgbd_rig()
        camera = self.rig.depth_camera
        self.camera_size = (camera.width, camera.height)
        scene_at = scene_at or MovingScene.from_seed(seed).at
        rays = camera_rays(camera, 1)[..., 0, :].astype(jnp.float32)
        keys = jax.random.split(jax.random.PRNGKey(seed), cycle)
        rate = fps or 30.0
        self.frames = [render_rgbd(scene_at(k / rate), rays, keys[k]) for k in range(cycle)]
        self._order = list(range(cycle)) + list(range(cycle - 2, 0, -1))
        self._pacer = Pacer(fps)
        self._index = 0

    def read(self) -> Frame:
        depth, colour = self.frames[self._order[self._index % len(self._order)]]
        t = self._pacer.wait()
        self._index += 1
        return Frame(self._index - 1, t, depth, colour)

    def close(self) -> None:
        pass
