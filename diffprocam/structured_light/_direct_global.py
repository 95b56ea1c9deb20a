"""Direct/global separation and robust bit classification for structured light.

A camera pixel lit by a projector sees the light that arrives straight from the projector (the
*direct* component ``L_d``) plus light that reached it after inter-reflections, subsurface scattering,
or veiling glare in the lens (the *global* component ``L_g``). Nayar et al. (2006) showed that
under patterns of high spatial frequency, half lit, the global component is the same whatever the
phase of the pattern, so over a few such images the brightest and darkest value of a pixel give

    L_max = L_d + (1 + b) L_g / 2 ,       L_min = b L_d + (1 + b) L_g / 2 ,
    L_d = (L_max − L_min) / (1 − b) ,     L_g = 2 (L_min − b L_max) / (1 − b²) ,

with ``b ∈ [0, 1)`` the light a switched-off projector pixel still emits, as a fraction of a switched-on
one. Moreno & Taubin (2012, §3) take ``L_max``/``L_min`` over the finest Gray-code images and their
complements, and classify each bit of a pixel by Xu & Aliaga's (2007) rule, with ``p`` the pixel under
the bit's image, ``p̄`` under its complement and ``m`` an uncertainty band:

    L_d < m                 → uncertain
    L_d > L_g and p > p̄     → on             L_d > L_g and p < p̄ → off
    p < L_d and p̄ > L_g     → off            p > L_g and p̄ < L_d → on
    otherwise               → uncertain

Where direct light dominates, comparing with the complement is safe: the two global terms differ by
at most ``L_g``. Where global light dominates (dark albedo next to bright surfaces, translucent
material, concave corners), a bit is decided only if the pixel is brighter than all the global light
could make it (so the projector lights it) with the complement darker than the direct light alone
(so it does not), or the other way round. The rule never disagrees with ``p > p̄`` when it decides: it
turns the bits that global light could have flipped into *uncertain* instead of wrong.
"""

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float


def separate_direct_global(
    high_frequency: Float[Array, "K H W"], black_level: float = 0.0
) -> tuple[Float[Array, "H W"], Float[Array, "H W"]]:
    """Nayar et al.'s direct and global components from ``K`` images of half-lit high-frequency patterns.

    **Arguments:** ``high_frequency``: camera images under patterns whose stripes are much finer than
    the global light's spatial scale, such that every pixel is lit in at least one and dark in at least
    one (a Gray code's finest bits with their complements); ``black_level``: ``b``, the projector's
    black as a fraction of its white (0 when a black image was subtracted first).

    **Returns:** ``(L_d, L_g)`` in the images' units, ``(H, W)``; ``L_g`` includes constant ambient light
    unless it was subtracted (the black image holds it).
    """
    if not 0.0 <= black_level < 1.0:
        raise ValueError(f"black_level: expected b in [0, 1), got {black_level}")
    l_max = jnp.max(high_frequency, axis=0)
    l_min = jnp.min(high_frequency, axis=0)
    b = black_level
    return (l_max - l_min) / (1.0 - b), 2.0 * (l_min - b * l_max) / (1.0 - b * b)


def classify_bits_robust(
    positive: Float[Array, "*shape"],
    complement: Float[Array, "*shape"],
    direct: Float[Array, "*shape"],
    global_light: Float[Array, "*shape"],
    band: float,
) -> tuple[Bool[Array, "*shape"], Bool[Array, "*shape"], Float[Array, "*shape"]]:
    """Moreno & Taubin's per-bit rule (module docstring), elementwise (e.g. one bit of every pixel).

    **Arguments:** ``positive``/``complement``: the pixel under each bit's image and under its
    complement; ``direct``/``global_light``: :func:`separate_direct_global`'s ``L_d``, ``L_g``;
    ``band``: ``m``, the least direct light that decides anything.

    **Returns:** ``(on, decided, margin)``: the bit where decided; whether the rule decided it; how far
    the deciding inequalities hold (``|p − p̄|`` where direct light dominates, else the smaller slack
    of the two inequalities; 0 where uncertain), in the images' units.
    """
    p, q, d, g = positive, complement, direct, global_light
    strong = d > g
    weak_on = (p > g) & (q < d)
    weak_off = (p < d) & (q > g)
    on = jnp.where(strong, p > q, weak_on)
    decided = (d >= band) & jnp.where(strong, p != q, weak_on | weak_off)
    weak_margin = jnp.where(weak_on, jnp.minimum(p - g, d - q), jnp.minimum(d - p, q - g))
    margin = jnp.where(decided, jnp.where(strong, jnp.abs(p - q), weak_margin), 0.0)
    return on, decided, margin
