"""The forward image model of a projector–camera rig: what the camera should see when the projector shows
known content, as a differentiable function of the calibration.

A camera pixel ``x`` with z-depth ``d`` (an RGB-D camera's colour image registered to its depth) is the
surface point ``X = unproject(x, d)`` (:meth:`~diffprocam.models.Camera.unproject`); the projector lights
it from its pixel ``p = project(T_projector_camera · X)`` (:meth:`~diffprocam.models.Projector.project`,
through the projector's lens distortion). When the projector shows content ``P_k`` (grey levels scaled
to [0, 1]) the pixel records

    I_k(x) = a(x) · L_k(x) + b(x) + noise,      L_k(x) = [(G_σ * P_k)(p)]^γ,                      (1)

where ``G_σ *`` is the defocus of the projector and camera lenses (a Gaussian of σ projector pixels),
``(·)(p)`` bilinear interpolation at the projector pixel (pixel centres at integers, DESIGN §1), ``γ``
the projector's response (its gamma), ``a(x)`` the surface albedo times the projector's gain, incidence
and fall-off, and ``b(x)`` the room light reflected by the surface. ``a`` and ``b`` are unknown per
pixel and the same for every content frame of a static scene (:func:`projector_light` predicts
``L_k``; the fit eliminates ``a`` and ``b``). Taking the gamma after the blur instead of before is
exact for smooth content and symmetric at edges: it changes how an edge looks, not where it is.

Pixels the projector cannot light carry no information and are masked, not modelled: those outside
its image, and those whose surface it does not see (shadowed by a nearer surface, or facing away).
Visibility from the projector's side is decided the way the forward warp decides it
(:class:`~diffprocam.render.Warper`): the depth mesh is rasterised into the projector with a z-buffer,
and a camera pixel is lit where the projector pixel it maps to looks back at it
(:func:`projector_visibility`).

:func:`projector_mapping_error` measures a calibration against a reference the way a user sees it: the
distance between the projector pixels that the two put on the same camera pixel and depth.
"""

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero
from jaxtyping import Array, Bool, Float

from ..models import ProcamRig
from ._warp import Warper, _projector_planes, camera_to_projector_mapping


def _bilinear(content: Float[Array, "K Hp Wp"], uv: Float[Array, "n 2"]):
    """Bilinear values of every frame at ``uv`` and their derivatives along ``u`` and ``v``, ``(K, n)`` each;
    outside the image the edge is replicated (zero derivative across it)."""
    K, H, W = content.shape
    u = jnp.clip(uv[:, 0], 0.0, W - 1.0)
    v = jnp.clip(uv[:, 1], 0.0, H - 1.0)
    u0 = jnp.clip(jnp.floor(u), 0, W - 2)
    v0 = jnp.clip(jnp.floor(v), 0, H - 2)
    fu, fv = (u - u0)[None], (v - v0)[None]
    i = v0.astype(jnp.int32) * W + u0.astype(jnp.int32)
    flat = content.reshape(K, H * W)
    a, b, c, d = flat[:, i], flat[:, i + 1], flat[:, i + W], flat[:, i + W + 1]
    top, bottom = a + (b - a) * fu, c + (d - c) * fu
    inside_u = ((uv[:, 0] >= 0) & (uv[:, 0] <= W - 1))[None]
    inside_v = ((uv[:, 1] >= 0) & (uv[:, 1] <= H - 1))[None]
    d_u = jnp.where(inside_u, (b - a) * (1 - fv) + (d - c) * fv, 0.0)
    d_v = jnp.where(inside_v, bottom - top, 0.0)
    return top + (bottom - top) * fv, d_u, d_v


@jax.custom_jvp
def sample_content(content: Float[Array, "K Hp Wp"], uv: Float[Array, "n 2"]) -> Float[Array, "K n"]:
    """Bilinear interpolation of every content frame at projector pixels ``uv`` (integers: pixel centres),
    edges replicated; differentiable in ``uv`` and ``content``.

    The derivative is the interpolant's own (piecewise bilinear), written out: the corners are gathered
    once and every tangent direction is a multiply-add on them, where automatic differentiation of
    the gathers would gather again per direction (a Jacobian of a dozen calibration parameters would
    cost a dozen gathers of every frame).
    """
    return _bilinear(content, uv)[0]


def _sample_content_jvp(primals, tangents):
    content, uv = primals
    content_dot, uv_dot = tangents
    value, d_u, d_v = _bilinear(content, uv)
    tangent = jnp.zeros_like(value)
    if not isinstance(uv_dot, SymbolicZero):
        tangent = tangent + d_u * uv_dot[None, :, 0] + d_v * uv_dot[None, :, 1]
    if not isinstance(content_dot, SymbolicZero):
        tangent = tangent + _bilinear(content_dot, uv)[0]
    return value, tangent


sample_content.defjvp(_sample_content_jvp, symbolic_zeros=True)


def projector_light(
    rig: ProcamRig,
    gamma: Float[Array, ""],
    uv: Float[Array, "n 2"],
    depth: Float[Array, " n"],
    content: Float[Array, "K Hp Wp"],
) -> tuple[Float[Array, "K n"], Float[Array, "n 2"]]:
    """``L_k`` of equation (1): the light each camera pixel receives from each content frame.

    **Arguments:** ``rig``: camera (the pixels' device), projector and ``T_projector_camera``;
    ``gamma``: the projector's response exponent; ``uv``: camera pixels ``(n, 2)`` (any sub-pixel
    position: the centre of a block of pixels at a coarse scale); ``depth``: their z-depth in metres,
    ``(n,)``, all valid; ``content``: the shown frames as the projector emits them after its defocus,
    ``(K, Hp, Wp)`` in [0, 1] (:func:`blurred_content`).

    **Returns:** ``(light (K, n), projector_uv (n, 2))``. Pure JAX: differentiable in every field of
    ``rig`` and in ``gamma``.
    """
    points = rig.camera.unproject(uv, depth)
    projector_uv = rig.projector_pixel_of_camera_point(points)
    value = sample_content(content, projector_uv)
    tiny = jnp.asarray(1e-6, value.dtype)
    return jnp.maximum(value, tiny) ** gamma, projector_uv


def blurred_content(images, sigma_px: float) -> np.ndarray:
    """Content frames as equation (1) samples them: grey in [0, 1] (the mean of RGB), blurred by a
    Gaussian of ``sigma_px`` projector pixels (OpenCV, edges replicated).

    **Arguments:** ``images``: uint8 ``(K, Hp, Wp)`` or ``(K, Hp, Wp, 3)``; ``sigma_px`` ≥ 0.
    **Returns:** float32 ``(K, Hp, Wp)``.
    """
    import cv2

    frames = []
    for image in images:
        grey = np.asarray(image, np.float32)
        grey = grey.mean(axis=-1) if grey.ndim == 3 else grey
        grey = grey / 255.0
        if sigma_px > 0:
            grey = cv2.GaussianBlur(grey, (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE)
        frames.append(grey)
    return np.stack(frames)


def projector_visibility(
    calibration, depth: Float[np.ndarray, "h w"], tolerance_px: float = 1.5, margin_px: float = 1.0
) -> Bool[np.ndarray, "h w"]:
    """Camera pixels the projector lights, as the forward warp decides it.

    The depth mesh is rasterised into the projector with the warp's z-buffer (front-most surface, quads
    across occlusions and seen from behind dropped: :meth:`~diffprocam.render.Warper.lookup`); a camera
    pixel is lit when the projector pixel nearest to where it maps looks back at a camera point within
    ``tolerance_px`` camera pixels of it, and that projector pixel is at least ``margin_px`` inside the
    projector's image. A pixel behind an occluder (in its shadow) maps to a projector pixel that looks
    at the occluder, far away in the camera image.

    **Arguments:** ``calibration``: a rig (``Calibration``, :class:`~diffprocam.models.ProcamRig`);
    ``depth``: z-depth in metres of the calibrated camera's size (0/NaN/inf: none).

    **Returns:** boolean ``(h, w)``; False where there is no depth.
    """
    depth = np.asarray(depth, np.float32)
    h, w = depth.shape
    warper = Warper(calibration, camera_size=(w, h))
    lookup, lit = warper.lookup(depth)
    mapping, (W, H) = camera_to_projector_mapping(calibration, camera_size=(w, h))
    valid = np.isfinite(depth) & (depth > 0)
    pu, pv, pz = np.asarray(_projector_planes(mapping, jnp.asarray(np.where(valid, depth, 1.0))))
    inside = (
        valid & (pz > 0) & (pu >= margin_px) & (pu <= W - 1 - margin_px) & (pv >= margin_px)
        & (pv <= H - 1 - margin_px)
    )  # fmt: skip
    iu = np.clip(np.round(np.where(inside, pu, 0)), 0, W - 1).astype(np.intp)
    iv = np.clip(np.round(np.where(inside, pv, 0)), 0, H - 1).astype(np.intp)
    back = lookup[iv, iu]
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    distance = np.hypot(back[..., 0] - u, back[..., 1] - v)
    return inside & lit[iv, iu] & (distance <= tolerance_px)


def projector_mapping_error(
    calibration, reference, depth: Float[np.ndarray, "h w"], mask: Bool[np.ndarray, "h w"] | None = None
) -> Float[np.ndarray, "h w"]:
    """Distance in projector pixels between where ``calibration`` and ``reference`` map each camera pixel
    with its depth (:func:`~diffprocam.render.camera_to_projector_mapping` of each).

    **Arguments:** two rigs of the same camera size (``Calibration``, :class:`~diffprocam.models.ProcamRig`);
    ``depth``: z-depth in metres; ``mask``: the pixels to measure (default: those ``reference`` puts
    inside its projector's image).

    **Returns:** ``(h, w)`` errors, NaN outside the mask and where there is no depth.
    """
    depth = np.asarray(depth, np.float32)
    h, w = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    safe = jnp.asarray(np.where(valid, depth, 1.0))
    (mu, mv, _), _ = _planes(calibration, (w, h), safe)
    (ru, rv, rz), (W, H) = _planes(reference, (w, h), safe)
    if mask is None:
        mask = (rz > 0) & (ru >= -0.5) & (ru <= W - 0.5) & (rv >= -0.5) & (rv <= H - 0.5)
    error = np.hypot(mu - ru, mv - rv)
    return np.where(valid & mask, error, np.nan)


def _planes(calibration, camera_size, depth):
    mapping, size = camera_to_projector_mapping(calibration, camera_size=camera_size)
    return tuple(np.asarray(a, np.float64) for a in _projector_planes(mapping, depth)), size
