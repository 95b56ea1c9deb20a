"""A simulated procam rig and an occlusion-rich scene for the warp tests, and its ray-cast ideal.

World frame = camera frame. A wall at 2 m, two boxes and a ball in front of it; the projector sits
below and to the right of the camera with its principal point on its bottom edge (lens shift 0.5),
tilted slightly toward the scene, so it lights surfaces the camera cannot see (shadows behind the
boxes) and the camera sees surfaces the projector lights only from the side.
"""

import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform, so3_exp
from diffprocam.sim._scene import Box, Plane, Sphere, cast_rays, occluded


def make_rig(camera_size=(512, 424), projector_size=(1280, 800)) -> ProcamRig:
    w, h = camera_size
    s = w / 512
    camera = Camera(365.0 * s, 365.0 * s, (w - 1) / 2 + 3.0 * s, (h - 1) / 2 - 2.0 * s, w, h,
                    dist=[0.08, -0.12, 0.0005, -0.0003, 0.02])  # fmt: skip
    projector = Projector.from_throw_ratio(*projector_size, throw_ratio=1.1, lens_shift=(0.02, 0.5),
                                           dist=[0.03, -0.01, 0.0, 0.0, 0.0])  # fmt: skip
    R_camera_projector = np.asarray(so3_exp(jnp.array([0.06, -0.1, 0.01])))
    centre = np.array([0.3, 0.24, 0.02])  # projector centre in the camera frame: right of and below it
    T_camera_projector = RigidTransform(R_camera_projector, centre)
    return ProcamRig(camera, projector, T_camera_projector.inverse())


def make_scene() -> tuple:
    def at(x, y, z, rvec=(0.0, 0.0, 0.0)):
        return RigidTransform(so3_exp(jnp.asarray(rvec)), jnp.array([x, y, z]))

    return (
        Plane(at(0.0, 0.0, 2.0)),
        Box(at(-0.35, 0.05, 1.45, (0.1, 0.5, 0.05)), (0.15, 0.25, 0.1)),
        Box(at(0.3, -0.25, 1.7, (0.0, -0.3, 0.0)), (0.12, 0.12, 0.12)),
        Sphere(jnp.array([0.1, 0.25, 1.3]), 0.13),
    )


def render_depth(rig: ProcamRig, scene) -> np.ndarray:
    """Z-depth (metres, float32) the camera measures; 0 where its ray misses everything."""
    return np.asarray(_depth(rig, scene))


@jax.jit
def _depth(rig, scene):
    cam = rig.camera
    hit = cast_rays(scene, jnp.zeros(3), cam.rays(cam.pixel_grid()))
    return jnp.where(hit.hit, hit.point[..., 2], 0.0).astype(jnp.float32)


@jax.jit
def _projector_hits(rig, scene):
    proj, cam = rig.projector, rig.camera
    T_camera_projector = rig.T_projector_camera.inverse()
    rays = jnp.einsum("ij,hwj->hwi", T_camera_projector.R, proj.rays(proj.pixel_grid()))
    hit = cast_rays(scene, T_camera_projector.t, rays)
    blocked = occluded(scene, hit.point, jnp.zeros(3))
    return hit.hit, cam.project(hit.point), blocked


def content_image(width: int, height: int) -> np.ndarray:
    """A smooth colour texture (period ≫ a pixel, so bilinear sampling is near exact)."""
    u, v = np.meshgrid(np.arange(width) / width, np.arange(height) / height)
    r = 128 + 100 * np.sin(2 * np.pi * (3 * u + v))
    g = 128 + 100 * np.cos(2 * np.pi * (2 * v - u))
    b = 255 * u * (1 - v) + 40
    return np.clip(np.stack([r, g, b], -1), 0, 255).round().astype(np.uint8)


def _bilinear(image, uv):
    Hi, Wi = image.shape[:2]
    u = np.clip(uv[..., 0], 0, Wi - 1)
    v = np.clip(uv[..., 1], 0, Hi - 1)
    u0 = np.minimum(np.floor(u), Wi - 2).astype(int)
    v0 = np.minimum(np.floor(v), Hi - 2).astype(int)
    fu, fv = (u - u0)[..., None], (v - v0)[..., None]
    img = image.astype(np.float64)
    top = img[v0, u0] * (1 - fu) + img[v0, u0 + 1] * fu
    bottom = img[v0 + 1, u0] * (1 - fu) + img[v0 + 1, u0 + 1] * fu
    return top * (1 - fv) + bottom * fv


def ideal_camera_uv(rig: ProcamRig, scene):
    """The ray-cast ideal lookup: for each projector pixel, the first surface its ray hits, its camera
    pixel, and whether the camera sees that point (inside the hull of its pixel centres, not occluded).

    **Returns:** ``(uv float (H, W, 2), seen bool (H, W))``.
    """
    cam = rig.camera
    hit, uv, blocked = (np.asarray(a) for a in _projector_hits(rig, scene))
    inside = (
        (uv[..., 0] >= 0) & (uv[..., 0] <= cam.width - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= cam.height - 1)
    )
    return uv, hit & inside & ~blocked & np.all(np.isfinite(uv), axis=-1)


def ideal_projector_image(rig: ProcamRig, scene, content: np.ndarray):
    """The ray-cast ideal image: where the camera sees the projector pixel's surface point
    (:func:`ideal_camera_uv`), the content sampled bilinearly at its camera pixel (content covering
    the camera's field of view).

    **Returns:** ``(image float64 (H, W, 3), seen bool (H, W))``.
    """
    cam = rig.camera
    uv, seen = ideal_camera_uv(rig, scene)
    scale = np.array([content.shape[1] / cam.width, content.shape[0] / cam.height])
    image = _bilinear(content, (np.where(seen[..., None], uv, 0) + 0.5) * scale - 0.5)
    return np.where(seen[..., None], image, 0.0), seen
