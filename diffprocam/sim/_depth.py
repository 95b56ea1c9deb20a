"""A time-of-flight / structured-light depth camera (Kinect class) and its registered colour image.

The depth camera measures z-depth (metres, not ray length) along one ray per pixel. Its noise is
axial and grows with distance, σ(z) = 1.2 mm + 1.9 mm·(z − 0.4 m)² (Nguyen, Izadi & Lovell 2012, fitted
on a Kinect; the same order as Kinect v2 at room range), and it returns no measurement (0) where it
cannot: outside its range, at grazing incidence (too little light comes back) and at depth edges,
where one pixel's footprint straddles two surfaces ("flying pixels", which real drivers filter out).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, UInt16

from ..models import Camera
from ._imaging import (
    ImagingModel,
    ProcamGeometry,
    bilinear_sample,
    camera_rays,
    capture,
    cast_floats,
    quantize,
    trace_geometry,
)
from ._rigs import RgbdRig
from ._scene import Scene, cast_rays


class KinectNoise(eqx.Module):
    """Depth noise and validity. **Fields:** ``sigma0`` (m), ``sigma2`` (m per m²), ``z0`` (m):
    σ(z) = sigma0 + sigma2·(z − z0)²; ``min_depth``/``max_depth``: the working range (m);
    ``max_incidence_deg``: steeper surfaces return nothing; ``edge_jump``: a pixel whose 4-neighbour
    depth differs by more than ``edge_jump · z`` is a depth edge."""

    sigma0: float = 0.0012
    sigma2: float = 0.0019
    z0: float = 0.4
    min_depth: float = 0.5
    max_depth: float = 4.5
    max_incidence_deg: float = 75.0
    edge_jump: float = 0.04


DEFAULT_NOISE = KinectNoise()
# The colour camera of an RGB-D rig works in room light; the projector adds to it.
ROOM_LIGHT_MODEL = ImagingModel(ambient=0.55, gain=0.6, supersample=1)


def kinect_depth_sigma(
    z: Float[Array, "*shape"], noise: KinectNoise = DEFAULT_NOISE
) -> Float[Array, "*shape"]:
    """Axial noise σ(z) in metres at z-depth ``z`` metres."""
    return noise.sigma0 + noise.sigma2 * (z - noise.z0) ** 2


class DepthRender(eqx.Module):
    """Noiseless depth of a scene. **Fields:** ``depth``: z-depth, metres (``inf`` on a miss);
    ``cos_incidence``: cosine between each ray and the surface normal; ``object_id`` (−1: miss);
    ``point``: the hit in the world frame."""

    depth: Float[Array, "H W"]
    cos_incidence: Float[Array, "H W"]
    object_id: Array
    point: Float[Array, "H W 3"]


@eqx.filter_jit
def render_depth(scene: Scene, camera: Camera, rays: Float[Array, "H W 3"] | None = None) -> DepthRender:
    """Exact z-depth per pixel of a camera at the world origin (one ray through each pixel centre)."""
    if rays is None:
        rays = camera_rays(camera)[..., 0, :]
    scene = cast_floats(scene, rays.dtype)
    hit = cast_rays(scene, jnp.zeros(3, rays.dtype), rays)
    depth = jnp.where(hit.hit, hit.distance * rays[..., 2], jnp.inf)
    cos = jnp.abs(jnp.sum(hit.normal * rays, axis=-1))
    return DepthRender(depth, cos, hit.object_id, hit.point)


def depth_edges(depth: Float[Array, "H W"], edge_jump: float) -> Bool[Array, "H W"]:
    """Pixels whose depth differs from a 4-neighbour's by more than ``edge_jump`` × their depth."""
    finite = jnp.where(jnp.isfinite(depth), depth, 1e6)
    padded = jnp.pad(finite, 1, mode="edge")
    h, w = depth.shape
    neighbours = jnp.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]])
    return jnp.any(jnp.abs(neighbours - finite[None]) > edge_jump * finite[None], axis=0)


def simulate_depth_measurement(
    render: DepthRender, key: Array, noise: KinectNoise = DEFAULT_NOISE
) -> Float[Array, "H W"]:
    """A noisy depth image in metres, 0 where the sensor returns nothing (see the module docstring)."""
    z = render.depth
    valid = jnp.isfinite(z) & (z >= noise.min_depth) & (z <= noise.max_depth)
    valid &= render.cos_incidence >= jnp.cos(jnp.deg2rad(noise.max_incidence_deg))
    valid &= ~depth_edges(z, noise.edge_jump)
    z_safe = jnp.where(valid, z, noise.z0)
    noisy = z_safe + kinect_depth_sigma(z_safe, noise) * jax.random.normal(key, z.shape, z.dtype)
    return jnp.where(valid, noisy, 0.0)


def depth_to_millimetres(depth: Float[Array, "H W"]) -> UInt16[Array, "H W"]:
    """Depth in metres → uint16 millimetres (the Kinect PNG convention, ``--depth-scale 0.001``); 0 stays
    "no measurement", values beyond 65.535 m clip."""
    mm = jnp.where(jnp.isfinite(depth) & (depth > 0), jnp.round(depth * 1000.0), 0.0)
    return jnp.clip(mm, 0, 65535).astype(jnp.uint16)


class RgbdFrame(eqx.Module):
    """One simulated RGB-D frame. **Fields:** ``depth``: metres, 0 = none, ``(Hd, Wd)``; ``colour``: the
    colour camera's 8-bit RGB image ``(Hc, Wc, 3)``; ``registered_colour``: colour resampled onto the
    depth pixels ``(Hd, Wd, 3)`` (black where depth is missing); ``true_depth``: noiseless z-depth."""

    depth: Float[Array, "Hd Wd"]
    colour: Array
    registered_colour: Array
    true_depth: Float[Array, "Hd Wd"]


def render_rgbd_frame(
    scene: Scene,
    rig: RgbdRig,
    key: Array,
    projector_image: Float[Array, "Hp Wp *C"] | None = None,
    model: ImagingModel = ROOM_LIGHT_MODEL,
    noise: KinectNoise = DEFAULT_NOISE,
    colour_rays: Float[Array, "Hc Wc S 3"] | None = None,
    depth_rays: Float[Array, "Hd Wd 3"] | None = None,
) -> RgbdFrame:
    """Depth, colour and registered colour of a scene in the depth camera's frame, the projector showing
    ``projector_image`` (black if ``None``: room light only).

    Registration maps each valid depth pixel's 3-D point into the colour camera and samples the colour
    image there, as a Kinect driver does.
    """
    key_depth, key_colour = jax.random.split(key)
    render = render_depth(scene, rig.depth_camera, depth_rays)
    depth = simulate_depth_measurement(render, key_depth, noise)
    if colour_rays is None:
        colour_rays = camera_rays(rig.colour_camera, model.supersample)
    if projector_image is None:
        projector_image = jnp.zeros((rig.projector.height, rig.projector.width), colour_rays.dtype)
    colour = _render_colour(scene, rig, colour_rays, projector_image, model, key_colour)
    point_colour = rig.T_colour_depth.apply(render.point.astype(rig.T_colour_depth.R.dtype))
    uv = rig.colour_camera.project(point_colour)
    registered = bilinear_sample(colour.astype(jnp.float32), uv.astype(jnp.float32))
    registered = jnp.where((depth > 0)[..., None] & (point_colour[..., 2:] > 0), registered, 0.0)
    return RgbdFrame(
        depth, colour, quantize(registered), jnp.where(jnp.isfinite(render.depth), render.depth, 0.0)
    )


@eqx.filter_jit
def _render_colour(scene, rig: RgbdRig, rays, projector_image, model, key):
    scene, rig = cast_floats((scene, rig), rays.dtype)
    T_depth_colour = rig.T_colour_depth.inverse()
    directions = jnp.einsum("ij,...j->...i", T_depth_colour.R, rays)
    surface = trace_geometry(
        scene, T_depth_colour.t, directions, rig.projector, rig.T_projector_depth, model.reference_distance
    )
    return capture(ProcamGeometry.from_samples(surface), projector_image, key, model, grey=False)
