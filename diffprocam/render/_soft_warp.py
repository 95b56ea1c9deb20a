"""Soft forward warp: softmax splatting (Niklaus & Liu 2020), differentiable in everything.

Each depth pixel ``i`` becomes a point at projector pixel ``p_i`` with projector depth ``z_i``; it
splats its colour ``c_i`` bilinearly onto the four projector pixels around ``p_i`` with weight
``b_{iq} · exp(−(z_i − z_q)/τ)``, and the result is normalised:

    I(q) = Σ_i b_iq e^{−z_i/τ} c_i / Σ_i b_iq e^{−z_i/τ}     (0 where nothing lands).

The exponential is a soft z-buffer: among points landing on the same pixel the nearest dominates as
``τ → 0`` (``z_q``, the nearest depth landing on pixel ``q``, keeps the exponentials in range and
cancels in the ratio).
Unlike the hard warp's rasteriser, every operation is smooth almost everywhere, so gradients flow to
the camera and projector intrinsics and distortion, the pose, the depth and the colour — what
end-to-end refinement needs (it is piecewise smooth: kinks where a point crosses a pixel line, and a
jump where a point first reaches an empty pixel, as in any normalised splat). It leaves holes where the projector is finer than the depth image; the
returned weight says where (compare images only where it is large).
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..models import ProcamRig


def soft_forward_warp(
    rig: ProcamRig,
    depth: Float[Array, "h w"],
    colour: Float[Array, "h w c"],
    tau: float = 0.01,
) -> tuple[Float[Array, "H W c"], Float[Array, "H W"]]:
    """Softmax-splat camera-space ``colour`` into the projector of ``rig`` using ``depth``.

    **Arguments:** ``rig``: camera (the depth image's size), projector (the output's size) and
    ``T_projector_camera``; ``depth``: z-depth in metres, ``(h, w)`` (non-positive or non-finite: no
    point); ``colour``: ``(h, w, c)`` floats; ``tau``: softness of the z-test in metres (surfaces closer
    than a few ``τ`` blend).

    **Returns:** ``(image (H, W, c), weight (H, W))``: the normalised splat and its total bilinear
    weight, the nearest surface's counting fully (0 where nothing landed).
    """
    camera, projector = rig.camera, rig.projector
    W, H = projector.width, projector.height
    valid = jnp.isfinite(depth) & (depth > 0)
    safe_depth = jnp.where(valid, depth, 1.0)  # a finite stand-in keeps the gradients of invalid pixels 0
    points = camera.unproject(camera.pixel_grid(dtype=safe_depth.dtype), safe_depth)
    points_p = rig.T_projector_camera.apply(points)
    z = points_p[..., 2]
    valid = valid & (z > 0)
    uv = projector.project(points_p)
    valid = valid & jnp.all(jnp.isfinite(uv), axis=-1)
    uv = jnp.where(valid[..., None], uv, -2.0).reshape(-1, 2)
    z = jnp.where(valid, z, jnp.inf).reshape(-1)
    colour = colour.reshape(-1, colour.shape[-1])
    u0 = jnp.floor(uv[:, 0])
    v0 = jnp.floor(uv[:, 1])
    fu, fv = uv[:, 0] - u0, uv[:, 1] - v0
    taps = []
    for du, dv, b in (
        (0, 0, (1 - fu) * (1 - fv)),
        (1, 0, fu * (1 - fv)),
        (0, 1, (1 - fu) * fv),
        (1, 1, fu * fv),
    ):
        iu, iv = u0.astype(jnp.int32) + du, v0.astype(jnp.int32) + dv
        inside = (iu >= 0) & (iu < W) & (iv >= 0) & (iv < H) & valid.reshape(-1)
        inside = inside & (b > 0)
        taps.append((jnp.where(inside, iv * W + iu, H * W), jnp.where(inside, b, 0.0)))
    # The nearest depth landing on each pixel: exponentials relative to it stay in range, and it
    # cancels exactly in the ratio, so holding it constant under the gradient changes nothing.
    z_ref = jnp.full(H * W + 1, jnp.inf, z.dtype)
    for index, _ in taps:
        z_ref = z_ref.at[index].min(jax.lax.stop_gradient(z))
    numerator = jnp.zeros((H * W + 1, colour.shape[-1]), colour.dtype)
    denominator = jnp.zeros(H * W + 1, z.dtype)
    for index, b in taps:
        weight = b * jnp.exp(-(jnp.where(b > 0, z - z_ref[index], 0.0)) / tau)
        numerator = numerator.at[index].add(weight[:, None] * colour)
        denominator = denominator.at[index].add(weight)
    numerator, denominator = numerator[:-1], denominator[:-1]
    hit = denominator > 0
    image = jnp.where(hit[:, None], numerator / jnp.where(hit, denominator, 1.0)[:, None], 0.0)
    return image.reshape(H, W, -1), denominator.reshape(H, W)
