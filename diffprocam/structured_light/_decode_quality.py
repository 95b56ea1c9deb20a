"""How good a decoded camera → projector map is, without ground truth: coverage and smoothness.

A surface that is smooth seen by the camera maps smoothly into the projector, so along camera rows
and columns the decoded projector coordinate changes almost linearly: its second difference
``m[i−1] − 2 m[i] + m[i+1]`` is near 0 (an integer Gray map's is −1, 0 or 1 from quantisation;
phase-refined maps' a few hundredths). Wrong bits show up as jumps of many columns, so the median
|second difference| says how smooth the map is and the share above ``outlier_px`` how many pixels
decoded badly. Depth edges also count as jumps: measure over one surface (``region``) where possible.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float


class DecodeQuality(eqx.Module):
    """**Fields:** ``coverage``: share of the camera's pixels (of ``region``'s, when given) decoded;
    ``smoothness_px``: ``(u, v)`` median |second difference| of each map along camera rows and columns,
    projector px, where three consecutive pixels are valid (NaN if none; exactly 0 for most integer
    Gray maps, whose steps are mostly 0 or 1); ``mean_second_difference_px``: their ``(u, v)`` means
    (quantisation and noise show here); ``outliers``: ``(u, v)`` share of those second differences
    above ``outlier_px``; ``pixels``: number of valid pixels counted.
    """

    coverage: Float[Array, ""]
    smoothness_px: Float[Array, "2"]
    mean_second_difference_px: Float[Array, "2"]
    outliers: Float[Array, "2"]
    pixels: Float[Array, ""]


def _second_differences(m, valid):
    """|second difference| along x then y where all three pixels are valid, NaN elsewhere (flattened)."""
    out = []
    for axis in (1, 0):
        n = m.shape[axis]
        a, b, c = (jnp.take(m, jnp.arange(k, n - 2 + k), axis=axis) for k in range(3))
        va, vb, vc = (jnp.take(valid, jnp.arange(k, n - 2 + k), axis=axis) for k in range(3))
        out.append(jnp.where(va & vb & vc, jnp.abs(a - 2 * b + c), jnp.nan).ravel())
    return jnp.concatenate(out)


def decode_quality(
    u: Float[Array, "H W"],
    v: Float[Array, "H W"],
    valid: Bool[Array, "H W"],
    region: Bool[Array, "H W"] | None = None,
    outlier_px: float = 2.0,
) -> DecodeQuality:
    """Coverage and smoothness (module docstring) of decoded maps ``u``, ``v`` with mask ``valid``.

    **Arguments:** ``region``: where to measure (e.g. the board's silhouette), default the whole
    image; ``outlier_px``: the second difference that counts as a jump, projector px.

    **Returns:** a :class:`DecodeQuality`.
    """
    valid = jnp.asarray(valid, bool)
    region = jnp.ones(valid.shape, bool) if region is None else jnp.asarray(region, bool)
    inside = valid & region
    coverage = jnp.sum(inside) / jnp.maximum(jnp.sum(region), 1)
    smooth, mean, outliers = [], [], []
    for m in (u, v):
        d = _second_differences(jnp.asarray(m, jnp.float32), inside)
        counted = jnp.sum(jnp.isfinite(d))
        smooth.append(jnp.nanmedian(d))
        mean.append(jnp.nanmean(d))
        outliers.append(jnp.sum(d > outlier_px) / jnp.maximum(counted, 1))
    pixels = jnp.sum(inside).astype(jnp.float32)
    return DecodeQuality(coverage, jnp.stack(smooth), jnp.stack(mean), jnp.stack(outliers), pixels)
