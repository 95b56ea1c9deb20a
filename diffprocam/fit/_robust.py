"""Robust losses for least squares, applied by square-root reweighting.

A robust loss replaces the squared norm ``s = ‖r‖²`` of one observation's residual (a corner's 2-vector,
say) by ``ρ(s)``, which grows like ``s`` for small residuals and more slowly for large ones, so that a
few gross outliers cannot drag the fit. Gauss–Newton solvers want plain residuals, so each residual is
rescaled to

    r̃ = sqrt(ρ(s) / s) · r,      ‖r̃‖² = ρ(s),

and the solver minimises ``½ Σ ρ(sᵢ)`` exactly. Differentiating ``r̃`` gives the first-order (Triggs)
correction of iteratively reweighted least squares without a separate reweighting loop, and the
accept/reject test of the trust region sees the true robust cost. ``sqrt(ρ(s)/s) → 1`` as ``s → 0``; the
ratio is evaluated on a value that cannot be zero and the limit selected with ``where`` so that the
derivative stays finite at a zero residual.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


class AbstractLoss(eqx.Module):
    """A robust loss ``ρ(s)`` of the squared residual norm ``s``, with ``ρ(s) ≈ s`` near 0."""

    @abc.abstractmethod
    def rho(self, s: Float[Array, "*batch"]) -> Float[Array, "*batch"]:
        """The loss of squared norms ``s ≥ 0``."""

    def weight(self, s: Float[Array, "*batch"]) -> Float[Array, "*batch"]:
        """``sqrt(ρ(s)/s)``: the factor each residual is multiplied by (1 at ``s = 0``)."""
        tiny = jnp.finfo(jnp.result_type(s)).tiny
        small = s <= tiny
        safe = jnp.where(small, 1.0, s)
        return jnp.where(small, 1.0, jnp.sqrt(self.rho(safe) / safe))

    def derivative(self, s: Float[Array, "*batch"]) -> Float[Array, "*batch"]:
        """``ρ'(s)``: the IRLS weight of each observation (1 for plain least squares)."""
        return jax.grad(lambda t: jnp.sum(self.rho(t)))(s)


class TrivialLoss(AbstractLoss):
    """Plain least squares, ``ρ(s) = s``."""

    def rho(self, s):
        return s

    def weight(self, s):
        return jnp.ones_like(s)

    def derivative(self, s):
        return jnp.ones_like(s)


class HuberLoss(AbstractLoss):
    """Huber's loss: quadratic up to ``scale`` (in residual units, e.g. pixels), linear beyond.

    ``ρ(s) = s`` for ``s ≤ δ²``, ``2 δ sqrt(s) − δ²`` beyond, with ``δ = scale``.
    """

    scale: float = 1.0

    def rho(self, s):
        d2 = self.scale**2
        safe = jnp.maximum(s, d2)
        return jnp.where(s <= d2, s, 2.0 * self.scale * jnp.sqrt(safe) - d2)


class CauchyLoss(AbstractLoss):
    """The Cauchy (Lorentzian) loss ``ρ(s) = δ² log(1 + s/δ²)``, ``δ = scale``.

    Redescending in effect: an outlier's influence falls off like ``1/r``, so it suits data with many
    gross errors once the initial estimate is roughly right.
    """

    scale: float = 1.0

    def rho(self, s):
        d2 = self.scale**2
        return d2 * jnp.log1p(s / d2)
