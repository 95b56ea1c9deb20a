"""Structured-light patterns and their decoding: Gray codes (DESIGN §1, OpenCV ``GrayCodePattern``).

Projector column ``u`` carries the Gray code ``g = u ^ (u >> 1)``; the image of bit ``b`` is bright
(255) where ``(g >> b) & 1`` is 1 and dark where it is 0, and its complement the other way round; rows
likewise with ``v``. ``ceil(log2(W))`` bits name every column. Adjacent columns differ in one bit, so
a camera pixel straddling a stripe edge is off by at most one column, never by half the image.

Decoding classifies each bit per camera pixel by comparing the pixel under the bit's image, ``p``, with
the pixel under its complement, ``p̄`` (robust to albedo, ambient light and defocus). A set of
positives only with white ``W`` and black ``B`` images stands in ``p̄ = W + B − p`` (light adds up:
a pattern and its complement together are white plus black), which is the comparison of ``p`` with
the mid-level ``(W + B) / 2``; a bit with only its complement is handled the same way. The Gray bits
become binary (``b_i = b_{i+1} xor g_i`` from the most significant bit down), and pixels keep a
position where every bit was decided with enough contrast.

Any subset of bits decodes: the bits from the most significant one down to just above the first bit
that cannot be classified (its image missing, or its complement missing without white and black) are
used, and the position is the centre of the stripe the unused bits leave (a set without
its finest bits, for a projector finer than the camera, decodes to 2-, 4-, … pixel stripes). Without
the most significant bit the code repeats across the projector, so that is an error.

Images may be 8-bit, 16-bit or float: every threshold is in *8-bit grey levels*, i.e. a fraction of
the image's full scale times 255 (full scale 255 for uint8, 65535 for uint16, 255 for floats unless
given), so one set of thresholds works for either bit depth.

With ``robust=True`` bits are classified by Moreno & Taubin's rule on Nayar's direct/global separation
(:mod:`diffprocam.structured_light._direct_global`), which leaves bits that global light could have flipped
undecided instead of wrong. The decoder is driven by the manifest alone, so capture sets from other
tools decode too.
"""

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, UInt8

from ._direct_global import classify_bits_robust, separate_direct_global
from ._manifest import PatternImage, PatternManifest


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

    **Fields:**

    - ``u``, ``v``: projector column / row seen by each camera pixel (pixel-centre convention, NaN where
      unknown), ``(H, W)``; ``valid_u``, ``valid_v``: where each was decoded reliably.
    - ``confidence``: per pixel, the smallest decision margin over every bit used (``|p − p̄|``, or the
      robust rule's slack), divided by the pixel's full pattern contrast ``W − B`` (without white and
      black: its largest ``|p − p̄|``), clipped to [0, 1]; 1 is a bit as clear as white against black,
      0 a bit on its threshold; 0 in shadow.
    - ``shadow``: pixels the projector does not measurably light (``W − B`` below ``min_lit_contrast``;
      without white and black, no bit reaching it; with ``robust``, also direct light ``L_d`` below it):
      cast shadows, outside the projection, surfaces too dark. Distinct from :attr:`undecodable`.
    - ``direct_light``, ``global_light``: Nayar's ``L_d``, ``L_g`` in 8-bit grey levels when decoded
      with ``robust=True`` (black subtracted where the set has a black image), else ``None``.
    """

    u: Float[Array, "H W"]
    v: Float[Array, "H W"]
    valid_u: Bool[Array, "H W"]
    valid_v: Bool[Array, "H W"]
    confidence: Float[Array, "H W"]
    shadow: Bool[Array, "H W"]
    direct_light: Float[Array, "H W"] | None = None
    global_light: Float[Array, "H W"] | None = None

    @property
    def valid(self) -> Bool[Array, "H W"]:
        """Pixels with both coordinates."""
        return self.valid_u & self.valid_v

    @property
    def undecodable(self) -> Bool[Array, "H W"]:
        """Lit pixels (not :attr:`shadow`) where some bit could not be decided."""
        return ~self.shadow & ~self.valid


def image_full_scale(dtype, full_scale: float | None = None) -> float:
    """The grey level of white in images of ``dtype``: 255 for uint8, 65535 for uint16, 255 for floats
    (images already on an 8-bit scale), or ``full_scale`` when given (e.g. 4095 for 12-bit data in
    16-bit files). Thresholds of the decoders are in 8-bit grey levels: ``255 / full_scale`` converts."""
    if full_scale is not None:
        if not full_scale > 0:
            raise ValueError(f"full_scale: expected a positive grey level, got {full_scale}")
        return float(full_scale)
    dtype = np.dtype(dtype)
    if dtype == np.uint8 or np.issubdtype(dtype, np.floating):
        return 255.0
    if dtype == np.uint16:
        return 65535.0
    raise ValueError(f"images: expected uint8, uint16 or float images, got {dtype}; pass full_scale")


def _axis_plan(manifest, axis: str, has_white_black: bool):
    """``(bits, lowest, size)`` for the bits usable from the most significant down, each
    ``(bit, positive index or −1, complement index or −1)``; ``None`` without Gray images on ``axis``."""
    positives, negatives = {}, {}
    for i, image in enumerate(manifest.images):
        if image.role == "gray" and image.axis == axis:
            (negatives if image.inverted else positives)[int(image.bit)] = i
    size = manifest.projector_width if axis == "x" else manifest.projector_height
    if not positives and not negatives:
        return None
    n_bits = gray_code_bits(size)
    bits = []
    for bit in reversed(range(n_bits)):
        pos, neg = positives.get(bit, -1), negatives.get(bit, -1)
        if not ((pos >= 0 and neg >= 0) or (max(pos, neg) >= 0 and has_white_black)):
            break
        bits.append((bit, pos, neg))
    if not bits:
        have = sorted(set(positives) | set(negatives), reverse=True)
        need = (
            "the bit's image"
            if has_white_black
            else "the bit's image and its complement (or white and black)"
        )
        raise ValueError(
            f"patterns: axis {axis} has Gray bits {have} but the most significant one, {n_bits - 1}, is "
            f"not decodable (needs {need}); without it the code repeats across the {size} pixels"
        )
    return tuple(bits), bits[-1][0], size


def _role_index(manifest, role: str) -> int:
    return next((i for i, image in enumerate(manifest.images) if image.role == role), -1)


def decode_gray(
    images: Float[Array, "N H W"] | UInt8[Array, "N H W"],
    manifest,
    min_contrast: float = 10.0,
    min_lit_contrast: float = 20.0,
    *,
    full_scale: float | None = None,
    robust: bool = False,
    high_frequency_bits: int = 2,
    black_level: float = 0.0,
) -> GrayDecoding:
    """Decode camera images of a Gray-code set into projector coordinates per camera pixel.

    **Arguments:**

    - ``images``: the camera image of each manifest entry, in manifest order, ``(N, H, W)`` uint8,
      uint16 or float (see ``full_scale``).
    - ``manifest``: a ``PatternManifest``: complementary pairs, or positives with white and black, any
      subset of bits (module docstring).
    - ``min_contrast``: smallest decision margin that decides a bit (``|p − p̄|``, so ``2·|p − mid|``
      for positives), 8-bit grey levels; with ``robust`` also the band ``m`` of the rule.
    - ``min_lit_contrast``: smallest ``W − B`` (and with ``robust``, ``L_d``) of a lit pixel, 8-bit
      grey levels; pixels below it are :attr:`GrayDecoding.shadow`.
    - ``full_scale``: the images' white level (default from the dtype: :func:`image_full_scale`).
    - ``robust``: classify bits by Moreno & Taubin's rule on the direct/global separation of the
      ``high_frequency_bits`` finest bits of each axis and their complements; ``black_level``: the
      projector's ``b`` for sets without a black image (with one, it is subtracted and ``b = 0``).

    **Returns:** a :class:`GrayDecoding`. Raises ``ValueError`` for a set that cannot be decoded.
    """
    images = jnp.asarray(images)
    if images.ndim != 3 or images.shape[0] != len(manifest.images):
        raise ValueError(
            f"images: expected ({len(manifest.images)}, H, W) for this manifest, got {images.shape}"
        )
    scale = 255.0 / image_full_scale(images.dtype, full_scale)
    white, black = _role_index(manifest, "white"), _role_index(manifest, "black")
    plans = {axis: _axis_plan(manifest, axis, white >= 0 and black >= 0) for axis in ("x", "y")}
    if plans["x"] is None and plans["y"] is None:
        raise ValueError("patterns: the manifest has no Gray-code images")
    if robust and high_frequency_bits < 1:
        raise ValueError(f"high_frequency_bits: expected at least 1, got {high_frequency_bits}")
    b = 0.0 if black >= 0 else float(black_level)
    if robust and not 0.0 <= b < 1.0:
        raise ValueError(f"black_level: expected b in [0, 1), got {black_level}")
    options = (float(min_contrast), float(min_lit_contrast), bool(robust), int(high_frequency_bits), b)
    return _decode(images, plans["x"], plans["y"], white, black, scale, options)


@jax.jit(static_argnums=(1, 2, 3, 4, 5, 6))
def _decode(images, plan_x, plan_y, white, black, scale, options):
    # One pass over the bits with (H, W) accumulators (running xor for Gray → binary, smallest
    # margin, all decided), so XLA fuses the whole decode into a few loops over the input images
    # instead of materialising (bits, H, W) float intermediates: the decode is memory-bound.
    min_contrast, min_lit_contrast, robust, high_frequency_bits, black_level = options
    shape = images.shape[1:]
    base = images[black].astype(jnp.float32) * scale if black >= 0 else 0.0

    def level(i):
        """Image ``i`` in 8-bit grey levels, black subtracted where there is one."""
        return images[i].astype(jnp.float32) * scale - base

    full = level(white) if white >= 0 and black >= 0 else None  # W − B: the pixel's pattern contrast

    def pair(p, n):
        return (level(p) if p >= 0 else full - level(n)), (level(n) if n >= 0 else full - level(p))

    plans = [plan for plan in (plan_x, plan_y) if plan is not None]
    if full is None:
        full = functools.reduce(jnp.maximum, [jnp.abs(a - b) for plan in plans for a, b in
                                              (pair(p, n) for _, p, n in plan[0])])  # fmt: skip
    shadow = full < min_lit_contrast
    direct = global_light = None
    if robust:
        finest = [x for plan in plans for _, p, n in plan[0][-high_frequency_bits:] for x in pair(p, n)]
        direct, global_light = separate_direct_global(jnp.stack(finest), black_level)
        shadow = shadow | (direct < min_lit_contrast)
    smallest = jnp.full(shape, jnp.inf, jnp.float32)

    def axis(plan, smallest):
        if plan is None:
            return jnp.full(shape, jnp.nan, jnp.float32), jnp.zeros(shape, bool), smallest
        bits, lowest, size = plan
        parity = jnp.zeros(shape, bool)
        code = jnp.zeros(shape, jnp.int32)
        decided_all = ~shadow
        for bit, p, n in bits:  # most significant first: b_i = b_{i+1} xor g_i
            pos, neg = pair(p, n)
            if robust:
                on, decided, margin = classify_bits_robust(pos, neg, direct, global_light, min_contrast)
            else:
                on, margin = pos > neg, jnp.abs(pos - neg)
                decided = True
            parity = parity ^ on
            code = code | (parity.astype(jnp.int32) << bit)
            decided_all = decided_all & decided & (margin >= min_contrast)
            smallest = jnp.minimum(smallest, margin)
        # The centre of the stripe the unused bits leave, clipped to the projector (a last stripe may
        # be cut short by a size that is not a power of two).
        last = jnp.minimum(code + ((1 << lowest) - 1), size - 1)
        value = 0.5 * (code + last).astype(jnp.float32)
        valid = decided_all & (code < size)
        return jnp.where(valid, value, jnp.nan), valid, smallest

    u, valid_u, smallest = axis(plan_x, smallest)
    v, valid_v, smallest = axis(plan_y, smallest)
    confidence = jnp.where(shadow, 0.0, jnp.clip(smallest / jnp.maximum(full, 1e-6), 0.0, 1.0))
    return GrayDecoding(u, v, valid_u, valid_v, confidence, shadow, direct, global_light)


def opencv_graycode_manifest(width: int, height: int, *, inverted: bool = True) -> PatternManifest:
    """The pattern set of OpenCV's ``structured_light::GrayCodePattern(width, height)``, in its order, as
    kamino410/procam-calibration and OpenCV's tutorials write captures of it: ``graycode_00.png``, …

    ``GrayCodePattern::generate`` makes ``ceil(log2(width))`` column bits then ``ceil(log2(height))``
    row bits, most significant first, each as a positive image (bright where the bit of the column's or
    row's Gray code ``g = u ^ (u >> 1)`` is 1, our convention) followed by its inverse;
    ``getImagesForShadowMasks`` adds white then black. Image ``i`` of that sequence is
    ``graycode_{i:02d}.png``: for 1024 × 768, 10 + 10 bits, ``00``–``19`` the columns, ``20``–``39`` the
    rows, ``40`` white, ``41`` black.

    **Arguments:** ``inverted``: include the inverse images (``False``: the positives with white and
    black alone, which decode against the mid-level; names keep their place in the full sequence).

    **Returns:** the :class:`PatternManifest` (kind ``graycode``), in the capture's order.
    """
    images, index = [], 0
    for axis, size in (("x", width), ("y", height)):
        for bit in reversed(range(gray_code_bits(size))):
            for is_inverse in (False, True):
                if inverted or not is_inverse:
                    name = f"graycode_{index:02d}.png"
                    images.append(PatternImage(name, "gray", axis=axis, bit=bit, inverted=is_inverse))
                index += 1
    images += [PatternImage(f"graycode_{index:02d}.png", "white"),
               PatternImage(f"graycode_{index + 1:02d}.png", "black")]  # fmt: skip
    return PatternManifest("graycode", width, height, images)
