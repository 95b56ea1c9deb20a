"""Structured-light patterns and their decoding: Gray codes (DESIGN §1, OpenCV ``GrayCodePattern``).

Projector column ``u`` carries the Gray code ``g = u ^ (u >> 1)``; the image of bit ``b`` is bright
(255) where ``(g >> b) & 1`` is 1 and dark where it is 0, and its complement the other way round; rows
likewise with ``v``. ``ceil(log2(W))`` bits name every column. Adjacent columns differ in one bit, so
a camera pixel straddling a stripe edge is off by at most one column, never by half the image.

Decoding classifies each bit per camera pixel, against its complement where the set has one (robust
to albedo, ambient light and defocus) or against the mid-level of the white and black images, turns
the Gray bits into binary (``b_i = b_{i+1} xor g_i`` from the most significant bit down) and keeps
pixels where every bit was decided with enough contrast. A set may omit the lowest bits (for a
projector too fine for the camera): the decoded position is then the centre of the coarser stripe.
The decoder is driven by the manifest alone, so capture sets from other tools decode too.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, UInt8

from ..io import PatternImage, PatternManifest


def gray_code_bits(size: int) -> int:
    """Bits needed to give each of ``size`` columns (or rows) its own code: ``ceil(log2(size))``."""
    return max(1, math.ceil(math.log2(size)))


def gray_code_patterns(
    width: int, height: int, axes: tuple[str, ...] = ("x", "y"), complementary: bool = True
) -> tuple[UInt8[np.ndarray, "N H W"], PatternManifest]:
    """The project's Gray-code pattern set for a ``width × height`` projector.

    **Arguments:** ``axes``: ``"x"`` (columns) and/or ``"y"`` (rows); ``complementary``: also emit the
    inverted image of every bit.

    **Returns:** ``(images, manifest)``: ``images[i]`` is the uint8 picture described by
    ``manifest.images[i]``; white, black, then each axis from its most significant bit down, each bit
    followed by its complement (file names ``white.png``, ``black.png``, ``x10.png``, ``x10_inv.png``, …).
    """
    images = [np.full((height, width), 255, np.uint8), np.zeros((height, width), np.uint8)]
    entries = [PatternImage("white.png", "white"), PatternImage("black.png", "black")]
    for axis in axes:
        if axis not in ("x", "y"):
            raise ValueError(f"axes: expected 'x' and/or 'y', got {axis!r}")
        size = width if axis == "x" else height
        index = np.arange(size)
        code = index ^ (index >> 1)
        for bit in reversed(range(gray_code_bits(size))):
            stripe = (((code >> bit) & 1) * 255).astype(np.uint8)
            image = np.broadcast_to(stripe[None, :] if axis == "x" else stripe[:, None], (height, width))
            images.append(np.ascontiguousarray(image))
            entries.append(PatternImage(f"{axis}{bit:02d}.png", "gray", axis=axis, bit=bit))
            if complementary:
                images.append(255 - images[-1])
                entries.append(
                    PatternImage(f"{axis}{bit:02d}_inv.png", "gray", axis=axis, bit=bit, inverted=True)
                )
    return np.stack(images), PatternManifest("graycode", width, height, entries)


class GrayDecoding(eqx.Module):
    """Dense camera → projector correspondences from Gray codes.

    **Fields:** ``u``, ``v``: projector column / row seen by each camera pixel (pixel-centre convention,
    NaN where unknown), ``(H, W)``; ``valid_u``, ``valid_v``: where each was decoded reliably.
    """

    u: Float[Array, "H W"]
    v: Float[Array, "H W"]
    valid_u: Bool[Array, "H W"]
    valid_v: Bool[Array, "H W"]

    @property
    def valid(self) -> Bool[Array, "H W"]:
        """Pixels with both coordinates."""
        return self.valid_u & self.valid_v


def _axis_plan(manifest, axis: str):
    """Per bit present, most significant first: (bit, positive index, complement index or −1)."""
    positives, negatives = {}, {}
    for i, image in enumerate(manifest.images):
        if image.role == "gray" and image.axis == axis:
            (negatives if image.inverted else positives)[int(image.bit)] = i
    size = manifest.projector_width if axis == "x" else manifest.projector_height
    if not positives:
        if negatives:
            raise ValueError(
                f"patterns: axis {axis} has only inverted Gray images; the positive ones are needed"
            )
        return None
    n_bits = gray_code_bits(size)
    present = sorted(positives, reverse=True)
    lowest = present[-1]
    if present != list(range(n_bits - 1, lowest - 1, -1)):
        raise ValueError(
            f"patterns: axis {axis} has Gray bits {present}; decoding needs every bit from {n_bits - 1} "
            f"(the most significant for {size} pixels) down to the lowest one used"
        )
    return tuple((b, positives[b], negatives.get(b, -1)) for b in present), lowest, size


def _role_index(manifest, role: str) -> int:
    return next((i for i, image in enumerate(manifest.images) if image.role == role), -1)


def decode_gray(
    images: Float[Array, "N H W"] | UInt8[Array, "N H W"],
    manifest,
    min_contrast: float = 10.0,
    min_lit_contrast: float = 20.0,
) -> GrayDecoding:
    """Decode camera images of a Gray-code set into projector coordinates per camera pixel.

    **Arguments:** ``images``: the camera image of each manifest entry, in manifest order, grey levels;
    ``manifest``: a ``PatternManifest`` (any subset of bits from each axis' most significant one down;
    complementary pairs, or positives with white and black); ``min_contrast``: smallest
    ``|positive − complement|`` (or ``2·|positive − mid-level|``) that decides a bit; ``min_lit_contrast``:
    smallest ``white − black`` where both are present (pixels the projector does not reach fail it).

    **Returns:** a :class:`GrayDecoding`. Raises ``ValueError`` for a set that cannot be decoded.
    """
    images = jnp.asarray(images)
    if images.ndim != 3 or images.shape[0] != len(manifest.images):
        raise ValueError(
            f"images: expected ({len(manifest.images)}, H, W) for this manifest, got {images.shape}"
        )
    plans = {axis: _axis_plan(manifest, axis) for axis in ("x", "y")}
    if plans["x"] is None and plans["y"] is None:
        raise ValueError("patterns: the manifest has no Gray-code images")
    white, black = _role_index(manifest, "white"), _role_index(manifest, "black")
    for axis, plan in plans.items():
        if plan is not None and any(neg < 0 for _, _, neg in plan[0]) and (white < 0 or black < 0):
            raise ValueError(f"patterns: axis {axis} lacks complements, so white and black images are needed")
    return _decode(images, plans["x"], plans["y"], white, black, float(min_contrast), float(min_lit_contrast))


@jax.jit(static_argnums=(1, 2, 3, 4, 5, 6))
def _decode(images, plan_x, plan_y, white, black, min_contrast, min_lit_contrast):
    images = images.astype(jnp.float32)
    lit = jnp.ones(images.shape[1:], bool)
    if white >= 0 and black >= 0:
        lit = (images[white] - images[black]) >= min_lit_contrast
        threshold = 0.5 * (images[white] + images[black])

    def axis(plan):
        if plan is None:
            nan = jnp.full(images.shape[1:], jnp.nan, jnp.float32)
            return nan, jnp.zeros(images.shape[1:], bool)
        bits, lowest, size = plan
        pos = images[jnp.array([p for _, p, _ in bits])]
        neg_index = [n for _, _, n in bits]
        if all(n >= 0 for n in neg_index):
            contrast = pos - images[jnp.array(neg_index)]
        else:
            reference = jnp.stack([images[n] if n >= 0 else threshold for n in neg_index])
            scale = jnp.array([1.0 if n >= 0 else 2.0 for n in neg_index], jnp.float32)[:, None, None]
            contrast = (pos - reference) * scale
        gray = (contrast > 0).astype(jnp.int32)
        binary = jnp.cumsum(gray, axis=0) % 2  # b_i = xor of the Gray bits from the top down to i
        weights = jnp.array([1 << b for b, _, _ in bits], jnp.int32)[:, None, None]
        coarse = jnp.sum(binary * weights, axis=0)
        value = coarse.astype(jnp.float32) + 0.5 * ((1 << lowest) - 1)
        valid = lit & jnp.all(jnp.abs(contrast) >= min_contrast, axis=0) & (value < size)
        return jnp.where(valid, value, jnp.nan), valid

    u, valid_u = axis(plan_x)
    v, valid_v = axis(plan_y)
    return GrayDecoding(u, v, valid_u, valid_v)
