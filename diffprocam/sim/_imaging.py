"""Image formation for a projector–camera rig: what a camera sees when a projector lights a scene.

For a projector image ``P`` (grey levels 0–255) a camera pixel records

    I = 255 · response( albedo · (ambient + gain · cos θ · (d_ref / d)² · L(P)(u_p, v_p)) ) + noise

quantised to 8 bits, where ``(u_p, v_p) = projector.project(point)`` is the projector pixel lighting the
surface point (through the projector's lens distortion), ``L(P) = blur((P / 255)^γ_p)`` the projector's
emitted radiance (its gamma and defocus), sampled bilinearly, θ the angle of incidence, ``d`` the
distance to the projector (inverse-square fall-off, 1 at ``d_ref``), and the light is 0 where the
surface faces away from the projector, lies outside its image, or is shadowed by another object.
Anti-aliasing averages ``supersample²`` rays per pixel before the camera's defocus (a Gaussian blur) and
its response ``E ↦ clip(E, 0, 1)^(1/γ_c)``.

Rendering is split in two because a capture set lights one scene with many patterns: the geometry
pass (:func:`trace_procam_geometry`: rays, first hits, shadow rays, projector pixels) runs once per
view, :func:`shade` once per pattern. Everything is float32-friendly, jittable and differentiable.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, UInt8

from ..models import Camera, ProcamRig, Projector, RigidTransform
from ._scene import Scene, cast_rays, dot3, occluded


def cast_floats(tree, dtype):
    """Every floating-point array leaf of ``tree`` cast to ``dtype`` (renders run in the rays' precision,
    float32 for speed even when x64 is on; float64 rays for gradient checks)."""

    def cast(x):
        return x.astype(dtype) if eqx.is_array(x) and jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.tree.map(cast, tree)


class ImagingModel(eqx.Module):
    """Radiometry and optics of a projector–camera pair (all defaults: a plausible indoor rig).

    **Fields:** ``ambient``: room light, in units of the sensor's full scale over a white surface;
    ``gain``: projector white at ``reference_distance`` (metres) at normal incidence, same units;
    ``projector_gamma``: γ_p of the projector's response ``(P/255)^γ_p``; ``camera_gamma``: γ_c of the
    camera's response; ``camera_blur_px`` / ``projector_blur_px``: Gaussian defocus σ in each device's
    pixels; ``noise_sigma``: sensor noise σ in grey levels; ``supersample``: rays per pixel side.
    """

    ambient: float = 0.08
    gain: float = 0.85
    reference_distance: float = 0.75
    projector_gamma: float = 2.2
    camera_gamma: float = 1.0
    camera_blur_px: float = 0.6
    projector_blur_px: float = 0.0
    noise_sigma: float = 1.0
    supersample: int = eqx.field(static=True, default=2)


DEFAULT_MODEL = ImagingModel()


def sample_offsets(supersample: int, dtype=jnp.float32) -> Float[Array, "S 2"]:
    """``n²`` sub-pixel offsets (``n = supersample``) inside a pixel ``[-0.5, 0.5]²``: a sheared grid.

    Sample ``(i, j)`` sits at ``((i + (j + ½)/n)/n − ½, (j + (i + ½)/n)/n − ½)``: like a regular grid,
    but every sample has its own column and row ("n rooks"), so a near-vertical or near-horizontal
    edge — a chessboard's — is resolved in ``n²`` coverage steps instead of ``n``. That removes most of
    the bias a regular grid leaves in sub-pixel corner positions; the set stays point-symmetric about
    the pixel centre, so it adds no shift of its own.
    """
    n = supersample
    i, j = jnp.meshgrid(jnp.arange(n, dtype=dtype), jnp.arange(n, dtype=dtype))
    du = (i + (j + 0.5) / n) / n - 0.5
    dv = (j + (i + 0.5) / n) / n - 0.5
    return jnp.stack([du.ravel(), dv.ravel()], axis=-1)


def camera_rays(
    camera: Camera, supersample: int = 1, dtype=jnp.float32, region: tuple[int, int, int, int] | None = None
) -> Float[Array, "H W S 3"]:
    """Unit ray directions (camera frame) through ``supersample²`` points of every pixel.

    Through the camera's lens distortion (each sample is undistorted to convergence), so that a point
    rendered at a pixel projects back to it with :meth:`Camera.project`. Rays depend only on the
    camera: compute them once and pass them to every render of that camera. ``region = (u0, v0, w, h)``
    restricts them to a ``w × h`` window of pixels starting at pixel ``(u0, v0)`` (a crop renders
    exactly the pixels of the full image there).
    """
    u0, v0, w, h = region if region is not None else (0, 0, camera.width, camera.height)
    return _camera_rays(camera, supersample, dtype, int(u0), int(v0), int(w), int(h))


@eqx.filter_jit
def _camera_rays(camera: Camera, supersample: int, dtype, u0: int, v0: int, w: int, h: int):
    offsets = sample_offsets(supersample, camera.fx.dtype)

    def row(v):  # one image row at a time: bounded memory, and no giant constants for XLA to fold
        u = jnp.arange(u0, u0 + w, dtype=camera.fx.dtype)
        uv = jnp.stack(jnp.broadcast_arrays(u[:, None], v), axis=-1) + offsets[None]
        return camera.rays(uv).astype(dtype)

    return jax.lax.map(row, jnp.arange(v0, v0 + h, dtype=camera.fx.dtype), batch_size=32)


class LitSurface(eqx.Module):
    """What each camera ray sample sees, before any projector image is chosen.

    **Fields** (``*batch``: rays): ``albedo`` RGB (0 on a miss); ``irradiance``: projector light reaching
    the surface per unit emitted radiance, ``cos θ (d_ref/d)²``, 0 where unlit; ``projector_uv``: the
    projector pixel of the surface point; ``distance`` along the ray (``inf`` on a miss).
    """

    albedo: Float[Array, "*batch 3"]
    irradiance: Float[Array, "*batch"]
    projector_uv: Float[Array, "*batch 2"]
    distance: Float[Array, "*batch"]


class ProcamGeometry(eqx.Module):
    """The pattern-independent part of a view, resolved to camera pixels.

    Supersampling is resolved here, once per view: a pixel keeps the mean albedo of its samples (lit by
    the ambient light), the mean of albedo × projector irradiance (lit by the projector) and the
    irradiance-weighted mean projector pixel. Shading then samples the projector image once per pixel
    instead of once per sample: geometry (print edges, silhouettes, shadow boundaries) stays
    anti-aliased, and the projector's own blur, wider than the spread of a pixel's samples on its image,
    hides the approximation.

    **Fields:** ``albedo`` ``(H, W, C)``; ``lit_albedo`` ``(H, W, C)`` (``C`` = 3, or 1 after
    :meth:`grey`); ``projector_uv`` ``(H, W, 2)``.
    """

    albedo: Float[Array, "H W C"]
    lit_albedo: Float[Array, "H W C"]
    projector_uv: Float[Array, "H W 2"]

    @classmethod
    def from_samples(cls, surface: LitSurface) -> "ProcamGeometry":
        """Resolve ``(H, W, S)`` ray samples to pixels (means over the sample axis)."""
        weight = surface.irradiance * jnp.mean(surface.albedo, axis=-1)
        total = jnp.sum(weight, axis=-1, keepdims=True)
        uv_weighted = jnp.sum(weight[..., None] * surface.projector_uv, axis=-2) / jnp.where(
            total > 0, total, 1.0
        )
        uv = jnp.where(total > 0, uv_weighted, jnp.mean(surface.projector_uv, axis=-2))
        lit = jnp.mean(surface.albedo * surface.irradiance[..., None], axis=-2)
        return cls(jnp.mean(surface.albedo, axis=-2), lit, uv)

    def grey(self) -> "ProcamGeometry":
        """The same view for a monochrome camera: albedos reduced to their mean once per view, so that
        shading each pattern reads one channel instead of three."""
        return ProcamGeometry(
            jnp.mean(self.albedo, axis=-1, keepdims=True),
            jnp.mean(self.lit_albedo, axis=-1, keepdims=True),
            self.projector_uv,
        )


def _image_window(projector: Projector):
    """Extent of the projector's image in undistorted normalised coordinates (a guard against points
    far outside the frustum that a distortion polynomial would fold back inside)."""
    w, h = projector.width, projector.height
    s = jnp.linspace(0.0, 1.0, 9)
    border = jnp.concatenate(
        [
            jnp.stack([s * w - 0.5, jnp.full_like(s, -0.5)], -1),
            jnp.stack([s * w - 0.5, jnp.full_like(s, h - 0.5)], -1),
            jnp.stack([jnp.full_like(s, -0.5), s * h - 0.5], -1),
            jnp.stack([jnp.full_like(s, w - 0.5), s * h - 0.5], -1),
        ]
    ).astype(projector.fx.dtype)
    xy = jax.lax.stop_gradient(projector.normalized_from_pixel(border))
    return jnp.nanmin(xy, axis=0) - 0.1, jnp.nanmax(xy, axis=0) + 0.1


def trace_geometry(
    scene: Scene,
    origin: Float[Array, "3"],
    directions: Float[Array, "*batch 3"],
    projector: Projector,
    T_projector_world: RigidTransform,
    reference_distance: float = 0.75,
    shadows: bool = True,
) -> LitSurface:
    """Geometry pass for rays from ``origin`` (world frame) lit by a projector at ``T_projector_world``:
    first hits, the projector pixel of each hit, and its irradiance (incidence, fall-off, frustum and
    shadow rays towards the projector's centre)."""
    hit = cast_rays(scene, origin, directions)
    p_proj = T_projector_world.apply(hit.point)
    centre = T_projector_world.inverse().t
    to_projector = jnp.broadcast_to(centre, hit.point.shape) - hit.point
    distance = jnp.sqrt(dot3(to_projector, to_projector))
    cos_incidence = dot3(hit.normal, to_projector) / distance
    z = p_proj[..., 2]
    safe = jnp.where(z > 1e-6, z, 1.0)[..., None]
    xy = p_proj[..., :2] / safe
    lo, hi = _image_window(projector)
    in_window = jnp.all(
        (xy > jnp.broadcast_to(lo, xy.shape)) & (xy < jnp.broadcast_to(hi, xy.shape)), axis=-1
    )
    uv = projector.pixel_from_normalized(xy)
    inside = (
        (uv[..., 0] > -0.5)
        & (uv[..., 0] < projector.width - 0.5)
        & (uv[..., 1] > -0.5)
        & (uv[..., 1] < projector.height - 0.5)
    )
    lit = hit.hit & (z > 1e-6) & in_window & inside & (cos_incidence > 0)
    if shadows:
        lit = lit & ~occluded(scene, hit.point, centre)
    irradiance = jnp.where(lit, cos_incidence * (reference_distance / distance) ** 2, 0.0)
    return LitSurface(
        hit.albedo, irradiance.astype(directions.dtype), uv.astype(directions.dtype), hit.distance
    )


@eqx.filter_jit
def trace_procam_geometry(
    scene: Scene,
    rig: ProcamRig,
    rays: Float[Array, "H W S 3"],
    model: ImagingModel = DEFAULT_MODEL,
    shadows: bool = True,
) -> ProcamGeometry:
    """Geometry pass of a rig whose world frame is the camera frame; ``rays`` from :func:`camera_rays`.

    Runs over blocks of image rows so that the per-sample intermediates stay in cache (a 1280×960 view
    at 2×2 supersampling has five million samples).
    """
    scene, rig = cast_floats((scene, rig), rays.dtype)
    origin = jnp.zeros(3, dtype=rays.dtype)

    def rows(block):
        surface = trace_geometry(
            scene, origin, block, rig.projector, rig.T_projector_camera, model.reference_distance, shadows
        )
        return ProcamGeometry.from_samples(surface)

    return jax.lax.map(rows, rays, batch_size=16)


def gaussian_blur(image: Float[Array, "H W *C"], sigma: float) -> Float[Array, "H W *C"]:
    """Separable Gaussian blur of σ pixels with edge replication (truncated at 3σ; σ ≤ 0 is identity)."""
    if not sigma or sigma <= 0:
        return image
    radius = max(1, int(3.0 * sigma + 0.5))
    x = jnp.arange(-radius, radius + 1, dtype=image.dtype)
    kernel = jnp.exp(-0.5 * (x / sigma) ** 2)
    kernel = kernel / jnp.sum(kernel)
    h, w = image.shape[:2]
    pad = [(radius, radius), (0, 0)] + [(0, 0)] * (image.ndim - 2)
    padded = jnp.pad(image, pad, mode="edge")
    image = sum(kernel[i] * padded[i : i + h] for i in range(2 * radius + 1))
    pad = [(0, 0), (radius, radius)] + [(0, 0)] * (image.ndim - 2)
    padded = jnp.pad(image, pad, mode="edge")
    return sum(kernel[i] * padded[:, i : i + w] for i in range(2 * radius + 1))


def bilinear_sample(image: Float[Array, "H W *C"], uv: Float[Array, "*batch 2"]) -> Float[Array, "..."]:
    """Bilinear interpolation of ``image`` at pixel coordinates ``uv`` (integers = pixel centres), edges
    replicated. Differentiable in ``uv`` and ``image``."""
    h, w = image.shape[:2]
    flat = image.reshape(h * w, -1)
    u = jnp.clip(uv[..., 0], 0.0, w - 1.0)
    v = jnp.clip(uv[..., 1], 0.0, h - 1.0)
    u0 = jnp.clip(jnp.floor(u), 0, w - 2)
    v0 = jnp.clip(jnp.floor(v), 0, h - 2)
    fu, fv = (u - u0)[..., None], (v - v0)[..., None]
    i = v0.astype(jnp.int32) * w + u0.astype(jnp.int32)
    a, b = flat[i], flat[i + 1]
    c, d = flat[i + w], flat[i + w + 1]
    out = (a * (1 - fu) + b * fu) * (1 - fv) + (c * (1 - fu) + d * fu) * fv
    return out.reshape(uv.shape[:-1] + image.shape[2:])


def projector_radiance(projector_image: Float[Array, "Hp Wp *C"], model: ImagingModel, dtype=jnp.float32):
    """Emitted radiance of each projector pixel: gamma response to grey levels, then defocus.

    8-bit images go through a 256-entry table (what a projector's LUT does, and cheaper than a power per
    pixel); float images (differentiable content) through the power law.
    """
    projector_image = jnp.asarray(projector_image)
    if projector_image.dtype == jnp.uint8:
        table = (jnp.arange(256, dtype=dtype) / 255.0) ** model.projector_gamma
        radiance = table[projector_image]
    else:
        radiance = jnp.clip(projector_image.astype(dtype) / 255.0, 0.0, 1.0) ** model.projector_gamma
    return gaussian_blur(radiance, model.projector_blur_px)


@eqx.filter_jit
def shade(
    geometry: ProcamGeometry,
    projector_image: Float[Array, "Hp Wp *C"],
    model: ImagingModel = DEFAULT_MODEL,
    grey: bool = True,
) -> Float[Array, "H W *C"]:
    """The noiseless camera image (grey levels, float) of a traced view under one projector image.

    **Arguments:** ``geometry`` from :func:`trace_procam_geometry`; ``projector_image``: grey levels
    0–255, ``(Hp, Wp)`` or ``(Hp, Wp, 3)``; ``grey``: a monochrome camera (luminance of the RGB albedo)
    or a colour one.

    **Returns:** ``(H, W)`` for a grey camera, ``(H, W, 3)`` for a colour one; not yet noisy or quantised
    (:func:`add_sensor_noise`, :func:`quantize`), so that it can be differentiated.
    """
    dtype = geometry.albedo.dtype
    radiance = projector_radiance(projector_image, model, dtype)
    if radiance.ndim == 2:
        radiance = radiance[..., None]
    albedo, lit_albedo = geometry.albedo, geometry.lit_albedo
    if grey:
        albedo = jnp.mean(albedo, axis=-1, keepdims=True)
        lit_albedo = jnp.mean(lit_albedo, axis=-1, keepdims=True)
        radiance = jnp.mean(radiance, axis=-1, keepdims=True)
    light = bilinear_sample(radiance, geometry.projector_uv)
    exposure = model.ambient * albedo + model.gain * lit_albedo * light
    # Materialise the exposure once: otherwise XLA fuses its bilinear gathers into every blur tap.
    exposure = gaussian_blur(jax.lax.optimization_barrier(exposure), model.camera_blur_px)
    response = jnp.clip(exposure, 0.0, 1.0)
    if model.camera_gamma != 1.0:
        response = response ** (1.0 / model.camera_gamma)
    image = 255.0 * response
    return image[..., 0] if grey else image


def add_sensor_noise(image: Float[Array, "*shape"], key: Array, sigma: float) -> Float[Array, "*shape"]:
    """Additive Gaussian sensor noise of σ grey levels, deterministic in ``key``."""
    return image + sigma * jax.random.normal(key, image.shape, image.dtype)


def quantize(image: Float[Array, "*shape"]) -> UInt8[Array, "*shape"]:
    """Round to the nearest grey level and clip to 8 bits."""
    return jnp.clip(jnp.round(image), 0, 255).astype(jnp.uint8)


@eqx.filter_jit
def capture(
    geometry: ProcamGeometry,
    projector_image: Float[Array, "Hp Wp *C"],
    key: Array,
    model: ImagingModel = DEFAULT_MODEL,
    grey: bool = True,
) -> UInt8[Array, "H W *C"]:
    """The 8-bit image a camera records of a traced view: :func:`shade`, sensor noise, quantisation."""
    image = jax.lax.optimization_barrier(
        shade(geometry, projector_image, model, grey)
    )  # keep the blur unfused
    return quantize(add_sensor_noise(image, key, model.noise_sigma))


def render_procam(
    scene: Scene,
    rig: ProcamRig,
    projector_image: Float[Array, "Hp Wp *C"],
    model: ImagingModel = DEFAULT_MODEL,
    rays: Float[Array, "H W S 3"] | None = None,
    key: Array | None = None,
) -> Float[Array, "H W"] | UInt8[Array, "H W"]:
    """What the rig's (grey) camera records when its projector shows ``projector_image``.

    With a ``key`` the image gets sensor noise and 8-bit quantisation (a capture); without, it is the
    noiseless float image (for gradients). ``rays`` defaults to :func:`camera_rays` of the rig's camera.
    """
    if rays is None:
        rays = camera_rays(rig.camera, model.supersample)
    geometry = trace_procam_geometry(scene, rig, rays, model)
    return (
        shade(geometry, projector_image, model)
        if key is None
        else capture(geometry, projector_image, key, model)
    )
