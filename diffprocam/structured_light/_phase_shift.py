"""N-step phase-shift patterns, and sub-pixel decoding that refines Gray codes.

Gray codes give each camera pixel an integer projector column, off by up to half a column (the
quantisation's RMS is 1/√12 ≈ 0.29 px). Phase shifting adds ``N ≥ 3`` sinusoids per axis,

    P_k(u) = 127.5 · (1 + cos(2π u / T − 2π k / N)),      k = 0 … N − 1,

of period ``T`` projector pixels. A camera pixel records ``I_k = A + B cos(φ − 2π k / N)`` whatever its
albedo ``B`` and ambient light ``A``, and the phase follows in closed form,
``φ = atan2(Σ I_k sin(2πk/N), Σ I_k cos(2πk/N))``, so ``u ≡ φ T / 2π (mod T)``. The Gray-code column
(from :func:`diffprocam.structured_light.decode_gray`) says which period the pixel lies in: ``u = n T + u_φ``
with ``n = round((u_gray − u_φ) / T)``. Pixels whose refined column lies more than ``max_jump``
columns from the Gray one, or whose modulation ``B = (2/N) |Σ I_k e^{2πik/N}|`` is weak, keep nothing.

A projector's gamma distorts the sinusoid into harmonics; ``N`` steps cancel harmonics up to order
``N − 2`` exactly, so ``N = 8`` is immune to a gamma-2.2 projector where ``N = 4`` is not.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, UInt8

from ._gray_code import image_full_scale
from ._manifest import PatternImage, PatternManifest


def phase_shift_patterns(
    width: int, height: int, period: int = 16, steps: int = 8, axes: tuple[str, ...] = ("x", "y")
) -> tuple[UInt8[np.ndarray, "N H W"], PatternManifest]:
    """``steps`` sinusoids of ``period`` projector pixels per axis (role ``phase``; each image's
    ``extra`` holds ``step``, ``steps``, ``period``), file names ``px_00.png``, ``py_03.png``, ….

    **Returns:** ``(images (N, height, width) uint8, manifest)`` (kind ``phase``). Combine with
    :func:`~diffprocam.structured_light.gray_code_patterns` (concatenate images and manifest entries) for a
    capture set that decodes to sub-pixel maps.
    """
    if steps < 3:
        raise ValueError(f"steps: phase shifting needs at least 3 images per axis, got {steps}")
    if period < 2:
        raise ValueError(f"period: expected at least 2 projector pixels, got {period}")
    images, entries = [], []
    for axis in axes:
        if axis not in ("x", "y"):
            raise ValueError(f"axes: expected 'x' and/or 'y', got {axis!r}")
        size = width if axis == "x" else height
        coord = np.arange(size)
        for k in range(steps):
            wave = 127.5 * (1.0 + np.cos(2 * np.pi * coord / period - 2 * np.pi * k / steps))
            wave = np.round(wave).astype(np.uint8)
            image = np.broadcast_to(wave[None, :] if axis == "x" else wave[:, None], (height, width))
            images.append(np.ascontiguousarray(image))
            extra = {"step": k, "steps": steps, "period": period}
            entries.append(PatternImage(f"p{axis}_{k:02d}.png", "phase", axis=axis, extra=extra))
    return np.stack(images), PatternManifest("phase", width, height, entries)


def _phase_plan(manifest, axis: str):
    entries = [(i, e) for i, e in enumerate(manifest.images) if e.role == "phase" and e.axis == axis]
    if not entries:
        return None
    steps = {int(e.extra["steps"]) for _, e in entries}
    periods = {float(e.extra["period"]) for _, e in entries}
    if len(steps) != 1 or len(periods) != 1:
        raise ValueError(f"patterns: axis {axis} phase images disagree on steps/period")
    n = steps.pop()
    by_step = {int(e.extra["step"]): i for i, e in entries}
    if sorted(by_step) != list(range(n)):
        raise ValueError(f"patterns: axis {axis} needs phase steps 0..{n - 1}, got {sorted(by_step)}")
    return tuple(by_step[k] for k in range(n)), periods.pop()


def refine_with_phase(
    images: Float[Array, "N H W"] | UInt8[Array, "N H W"],
    manifest,
    u: Float[Array, "H W"],
    v: Float[Array, "H W"],
    valid: Bool[Array, "H W"],
    min_amplitude: float = 4.0,
    max_jump: float = 1.0,
    *,
    full_scale: float | None = None,
) -> tuple[Float[Array, "H W"], Float[Array, "H W"], Bool[Array, "H W"], Float[Array, "H W"]]:
    """Refine Gray-decoded columns/rows ``u``, ``v`` to sub-pixel with the manifest's phase images.

    **Arguments:** ``images``: every manifest image in manifest order; ``u``, ``v``, ``valid``: the
    Gray decoding (:class:`~diffprocam.structured_light.GrayDecoding` fields; an axis without phase images is
    returned unchanged); ``min_amplitude``: smallest modulation ``B`` that refines, 8-bit grey levels
    whatever the images' bit depth (as :func:`~diffprocam.structured_light.decode_gray`); ``max_jump``: largest
    accepted change from the Gray value, columns; ``full_scale``: the images' white level (default
    from the dtype: :func:`~diffprocam.structured_light.image_full_scale`).

    **Returns:** ``(u, v, valid, amplitude)``: refined maps, the pixels where every axis decoded,
    and the smallest modulation of the two axes (a per-pixel confidence, 8-bit grey levels).
    """
    images = jnp.asarray(images)
    scale = 255.0 / image_full_scale(images.dtype, full_scale)
    plans = {axis: _phase_plan(manifest, axis) for axis in ("x", "y")}
    if plans["x"] is None and plans["y"] is None:
        raise ValueError("patterns: the manifest has no phase images")
    out, amplitude = {}, jnp.full(images.shape[1:], jnp.inf, jnp.float32)
    valid = jnp.asarray(valid)
    for axis, coarse in (("x", u), ("y", v)):
        coarse = jnp.asarray(coarse, jnp.float32)
        if plans[axis] is None:
            out[axis] = coarse
            continue
        indices, period = plans[axis]
        fine, b = _refine_axis(images, jnp.asarray(indices), coarse, float(period))
        b = b * scale
        ok = (b >= min_amplitude) & (jnp.abs(fine - coarse) <= max_jump)
        valid = valid & ok
        out[axis] = jnp.where(ok, fine, jnp.nan)
        amplitude = jnp.minimum(amplitude, b)
    return out["x"], out["y"], valid, amplitude


@jax.jit(static_argnums=(3,))
def _refine_axis(images, indices, coarse, period: float):
    stack = images[indices].astype(jnp.float32)
    n = indices.shape[0]
    angle = 2 * math.pi * jnp.arange(n, dtype=jnp.float32) / n
    s = jnp.einsum("k,khw->hw", jnp.sin(angle), stack)
    c = jnp.einsum("k,khw->hw", jnp.cos(angle), stack)
    phi = jnp.mod(jnp.arctan2(s, c), 2 * math.pi)
    u_phase = phi * period / (2 * math.pi)
    wraps = jnp.round((coarse - u_phase) / period)
    return wraps * period + u_phase, (2.0 / n) * jnp.sqrt(s * s + c * c)
