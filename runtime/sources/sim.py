"""The simulator as a live source: the Kinect-v2-like rig watching the simulator's moving scene.

Each frame is the depth camera's noisy depth (``diffprocam.sim.simulate_depth_measurement``: axial
noise growing with distance, no measurement at depth edges, grazing incidence and out of range) and a
colour image on the same pixels (the surface albedo under a light at the camera: what a registered
Kinect colour image gives a content callback). Ray casting a 512×424 frame takes ~0.1 s on a CPU, too
slow for 30–60 fps, so the source renders ``cycle`` frames at start-up (scene times ``k / fps``) and
plays them forward and back (a ping-pong loop has no jump where it wraps) at ``fps``. Sequence numbers
keep counting across cycles; frames are timestamped when they are delivered, as a driver would.
"""

import time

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


class PhotometricSimSource:
    """A closed loop: the simulated RGB-D camera films what the loop's projector shows on a static table.

    The camera (:func:`~diffprocam.sim.photometric_rig` at ``scale``: 640×480 at 1, with its 1280×800
    projector) watches :func:`~diffprocam.sim.table_scene`; each frame's colour image is rendered under the
    projector image last given to :meth:`show` (the sink calls it: :class:`runtime.refine.FeedbackSink`),
    with the simulator's unknown albedo, room light, gamma, defocus and noise, and carries that image as
    ``Frame.shown``. From frame ``bump_at`` on the projector is knocked by ``bump_deg`` degrees and
    ``bump_mm`` millimetres (:func:`~diffprocam.sim.bump_projector`) while the loop's calibration stays
    what it was: what a refiner must detect and repair. The light of both poses is traced at start-up;
    the depth camera's noise for ``cycle`` frames, played in turn, is drawn then too, so that a frame
    costs one shading pass: fast enough for 30 fps at ``scale`` 0.5.

    **Attributes:** ``rig``: the :class:`~diffprocam.models.ProcamRig` before the bump; ``bumped``: after; ``camera_size``; ``true_depth``: the
    scene's exact depth; ``bump_time``: ``perf_counter()`` when the first knocked frame was rendered;
    ``true_rig(index)``: the rig frame ``index`` was rendered with.
    """

    def __init__(self, scale: float = 0.5, fps: float | None = 30.0, bump_at: int | None = 100,
                 bump_deg: float = 0.8, bump_mm: float = 8.0, cycle: int = 30, seed: int = 0):  # fmt: skip
        import threading

        from diffprocam.models import ProcamRig
        from diffprocam.sim import PhotometricScene, bump_projector, photometric_rig, table_scene

        self.rig = photometric_rig(scale)
        T = bump_projector(self.rig.T_projector_camera, bump_deg, bump_mm / 1000, seed)
        self.bumped = ProcamRig(self.rig.camera, self.rig.projector, T)
        self.world = PhotometricScene(table_scene(seed), self.rig.camera)
        self.true_depth = self.world.true_depth
        self._geometry = [self.world.geometry(self.rig), self.world.geometry(self.bumped)]
        # Depth noise for a cycle of frames, drawn now: a frame then costs only its camera image.
        keys = jax.random.split(jax.random.PRNGKey(seed + 1), cycle)
        self._depths = [np.asarray(self.world.depth(k)) for k in keys]
        self.camera_size = self.rig.camera.size
        self.bump_at = bump_at
        self.bump_time: float | None = None  # perf_counter() when the first bumped frame was rendered
        W, H = self.rig.projector.size
        self._shown = np.zeros((H, W, 3), np.uint8)
        self._lock = threading.Lock()
        self._key = jax.random.PRNGKey(seed)
        self._pacer = Pacer(fps)
        self._index = 0
        self.read_once()  # compile the shading now, not in the first timed frame
        self._index = 0

    def true_rig(self, index: int):
        """The rig that rendered frame ``index``."""
        return self.bumped if self.bump_at is not None and index >= self.bump_at else self.rig

    def show(self, image: np.ndarray) -> None:
        """The projector now shows ``image`` (uint8 ``(Hp, Wp, 3)``); thread-safe."""
        with self._lock:
            self._shown = image

    def read_once(self) -> Frame:
        """Render the next frame now (no pacing)."""
        with self._lock:
            shown = self._shown
        grey = np.round(shown.mean(axis=-1)).astype(np.uint8) if shown.ndim == 3 else shown
        geometry = self._geometry[self.true_rig(self._index) is self.bumped]
        camera = np.asarray(self.world.image(geometry, grey, jax.random.fold_in(self._key, self._index)))
        depth = self._depths[self._index % len(self._depths)]
        if self._index == self.bump_at:
            self.bump_time = time.perf_counter()
        self._index += 1
        colour = np.repeat(camera[..., None], 3, axis=-1)
        return Frame(self._index - 1, 0.0, depth, colour, shown)

    def read(self) -> Frame:
        frame = self.read_once()
        t = self._pacer.wait()
        return Frame(frame.index, t, frame.depth, frame.colour, frame.shown)

    def close(self) -> None:
        pass
