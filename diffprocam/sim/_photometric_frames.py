"""RGB-D frames of a projector showing ordinary content onto a table with boxes: the data of end-to-end
photometric refinement, with the truth it was rendered from.

The rig is a registered RGB-D camera (its colour image resampled onto its 640×480 depth pixels, as a
Kinect driver delivers it; no distortion after registration) with the projector of
:func:`~diffprocam.sim.default_rgbd_rig` (1280×800, 25 cm above, aimed 2 m ahead). The camera looks
down at a table 1.6–2.5 m away with boxes on it and a wall behind. Each frame shows one content image
(:func:`ordinary_content`: 1/f noise, the power spectrum of natural images, so it has structure at every
scale the refinement's coarse-to-fine pyramid looks at) and records

- the camera image through the simulator's imaging model (:func:`~diffprocam.sim.capture`): per-object
  albedo, room light, the projector's gamma, incidence and fall-off, shadows, the defocus of both lenses,
  sensor noise, 8 bits — none of it known to the refinement;
- the depth camera's z-depth with Kinect-like noise and no measurement at edges
  (:func:`~diffprocam.sim.simulate_depth_measurement`).

:func:`bump_projector` moves the projector as a knock does (a rotation about a random axis and a
translation in a random direction); :class:`PhotometricScene` renders frames for any rig, so a sequence
can switch rigs mid-way.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, UInt8

from ..models import Camera, ProcamRig, RigidTransform, so3_exp
from ._depth import KinectNoise, render_depth, simulate_depth_measurement
from ._imaging import ImagingModel, camera_rays, capture, trace_procam_geometry
from ._rigs import default_rgbd_rig, scale_camera
from ._scene import Box, Plane

# Unknown to the refinement: room light, the projector's gain and gamma, both lenses' defocus, noise.
PHOTOMETRIC_MODEL = ImagingModel(
    ambient=0.18, gain=0.75, reference_distance=2.0, projector_gamma=2.0, camera_gamma=1.0,
    camera_blur_px=0.7, projector_blur_px=1.0, noise_sigma=1.5, supersample=1,
)  # fmt: skip


def photometric_rig(scale: float = 1.0) -> ProcamRig:
    """A registered 640×480 RGB-D camera with :func:`~diffprocam.sim.default_rgbd_rig`'s 1280×800 projector
    and its pose; ``scale`` shrinks both images (0.5: 320×240 and 640×400) with the same geometry."""
    rgbd = default_rgbd_rig()
    camera = Camera(525.0, 525.0, 319.5, 239.5, 640, 480)
    projector = rgbd.projector
    if scale != 1.0:
        camera, projector = scale_camera(camera, scale), scale_camera(projector, scale)
    return ProcamRig(camera, projector, rgbd.T_projector_depth)


def _frame(normal, origin) -> RigidTransform:
    """A frame at ``origin`` whose z axis is ``normal`` and whose x axis is the camera's x."""
    z = np.asarray(normal, float) / np.linalg.norm(normal)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    return RigidTransform(jnp.asarray(np.stack([x, np.cross(z, x), z], axis=1)), jnp.asarray(origin, float))


def table_scene(seed: int = 0, pitch_deg: float = 35.0) -> tuple:
    """A table seen by a camera pitched ``pitch_deg`` down, its top crossing the optical axis 1.9 m away,
    with five boxes of random size, place, turn and albedo on it and a wall 3.4 m away behind it.

    **Returns:** the scene (wall, table, boxes), in the camera frame (x right, y down, z forward).
    """
    rng = np.random.default_rng(seed)
    phi = np.deg2rad(pitch_deg)
    up = np.array([0.0, -np.cos(phi), -np.sin(phi)])  # the table's normal, towards the camera
    forward = np.cross(np.array([1.0, 0.0, 0.0]), up)  # along the table top, away from the camera
    if forward[2] < 0:
        forward = -forward
    centre = np.array([0.0, 0.0, 1.9])
    table = Plane(_frame(up, centre), bounds=(-1.2, 1.2, -1.2, 1.5), albedo=(0.62, 0.55, 0.45))
    wall = Plane(_frame([0.0, 0.0, -1.0], [0.0, 0.0, 3.4]), albedo=(0.7, 0.72, 0.7))
    boxes = []
    for k in range(5):
        half = rng.uniform([0.06, 0.05, 0.06], [0.16, 0.15, 0.16])  # across, height, along
        place = (
            centre + rng.uniform(-0.55, 0.55) * np.array([1.0, 0.0, 0.0]) + rng.uniform(-0.4, 0.7) * forward
        )
        base = place + up * half[1]
        turn = rng.uniform(-0.6, 0.6)
        R_table = np.stack([np.array([1.0, 0.0, 0.0]), -up, forward], axis=1)  # box y along "down"
        R = R_table @ np.asarray(so3_exp(jnp.array([0.0, turn, 0.0])))
        albedo = rng.uniform(0.25, 0.9, 3)
        boxes.append(Box(RigidTransform(jnp.asarray(R), jnp.asarray(base)), half, albedo=tuple(albedo)))
        del k
    return (wall, table, *boxes)


def ordinary_content(
    size: tuple[int, int], n: int, seed: int = 0, exponent: float = 1.0
) -> UInt8[np.ndarray, "n H W"]:
    """``n`` grey content images ``(H, W)`` of 1/f noise: amplitude spectrum ``∝ 1/f^exponent`` (natural
    images have exponent ≈ 1), random phases, stretched to 2–98 % percentiles over 0–255."""
    W, H = size
    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(H)[:, None]
    fx = np.fft.rfftfreq(W)[None, :]
    f = np.sqrt(fx**2 + fy**2)
    amplitude = 1.0 / np.maximum(f, 1.0 / max(W, H)) ** exponent
    images = []
    for _ in range(n):
        spectrum = amplitude * np.exp(2j * np.pi * rng.uniform(size=f.shape)) * rng.rayleigh(size=f.shape)
        image = np.fft.irfft2(spectrum, s=(H, W))
        lo, hi = np.percentile(image, [2, 98])
        images.append(np.clip(np.round((image - lo) / (hi - lo) * 255.0), 0, 255).astype(np.uint8))
    return np.stack(images)


def bump_projector(
    T_projector_camera: RigidTransform, rotation_deg: float, translation_m: float, seed: int = 0
) -> RigidTransform:
    """``T_projector_camera`` after a knock: the projector turned by ``rotation_deg`` about a random axis
    through its centre and moved ``translation_m`` in a random direction (both in the projector frame)."""
    rng = np.random.default_rng(seed)
    axis, direction = rng.normal(size=3), rng.normal(size=3)
    rvec = axis / np.linalg.norm(axis) * np.deg2rad(rotation_deg)
    knock = RigidTransform(
        so3_exp(jnp.asarray(rvec)), jnp.asarray(direction / np.linalg.norm(direction) * translation_m)
    )
    return knock @ T_projector_camera


class PhotometricFrame(eqx.Module):
    """One frame. **Fields:** ``projector``: the content shown, uint8 ``(Hp, Wp)``; ``camera``: the camera's
    grey image, uint8 ``(h, w)``; ``depth``: measured z-depth in metres, float32 ``(h, w)``, 0 = none."""

    projector: UInt8[Array, "Hp Wp"]
    camera: UInt8[Array, "h w"]
    depth: Float[Array, "h w"]


class PhotometricScene:
    """A static scene seen by a rig's camera, rendered for any projector pose and content.

    **Arguments:** ``scene``; ``camera``: the registered RGB-D camera (the world frame is its frame);
    ``model``: the imaging model (default :data:`PHOTOMETRIC_MODEL`); ``noise``: depth noise.

    The scene's depth and the camera rays are computed once; :meth:`geometry` traces the projector's
    light for one rig (once per pose: a bump is a new geometry), :meth:`frame` shades one content
    image under it (cheap, so a live source can render every frame).
    """

    def __init__(self, scene, camera: Camera, model: ImagingModel = PHOTOMETRIC_MODEL,
                 noise: KinectNoise | None = None):  # fmt: skip
        self.scene, self.camera, self.model, self.noise = scene, camera, model, noise or KinectNoise()
        self.rays = camera_rays(camera, model.supersample)
        self.exact_depth = render_depth(
            scene, camera, self.rays[..., 0, :] if model.supersample == 1 else None
        )
        self.true_depth = np.asarray(
            jnp.where(jnp.isfinite(self.exact_depth.depth), self.exact_depth.depth, 0.0), np.float32
        )

    def geometry(self, rig: ProcamRig):
        """The pattern-independent light of ``rig``'s projector on the scene
        (:func:`~diffprocam.sim.trace_procam_geometry`)."""
        return trace_procam_geometry(self.scene, rig, self.rays, self.model)

    def frame(self, geometry, content: UInt8[Array, "Hp Wp"], key: Array) -> PhotometricFrame:
        """The camera image and measured depth while the projector shows ``content`` (one compiled call)."""
        key_image, key_depth = jax.random.split(key)
        return PhotometricFrame(
            jnp.asarray(content), self.image(geometry, content, key_image), self.depth(key_depth)
        )

    def image(self, geometry, content: UInt8[Array, "Hp Wp"], key: Array) -> UInt8[Array, "h w"]:
        """The camera's 8-bit grey image while the projector shows ``content``."""
        return capture(geometry, jnp.asarray(content), key, self.model, grey=True)

    def depth(self, key: Array) -> Float[Array, "h w"]:
        """One noisy depth measurement of the scene, metres, 0 = none."""
        return _measure_depth(self.exact_depth, key, self.noise)


@eqx.filter_jit
def _measure_depth(exact_depth, key, noise):
    return simulate_depth_measurement(exact_depth, key, noise).astype(jnp.float32)


def simulate_photometric_frames(
    rig: ProcamRig,
    content: UInt8[np.ndarray, "K Hp Wp"],
    seed: int = 0,
    scene=None,
    model: ImagingModel = PHOTOMETRIC_MODEL,
) -> tuple[list[PhotometricFrame], PhotometricScene]:
    """Frames of ``rig`` showing each ``content`` image in turn on :func:`table_scene` (or ``scene``).

    Frame ``k`` draws its noise from ``fold_in(key(seed), k)``. **Returns:** ``(frames, scene)``, the
    :class:`PhotometricScene` holding the exact depth.
    """
    world = PhotometricScene(table_scene(seed) if scene is None else scene, rig.camera, model)
    geometry = world.geometry(rig)
    key = jax.random.PRNGKey(seed)
    frames = [world.frame(geometry, image, jax.random.fold_in(key, k)) for k, image in enumerate(content)]
    return frames, world
