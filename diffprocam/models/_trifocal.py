"""The trifocal tensor of three views (Hartley & Zisserman, *Multiple View Geometry*, ch. 15).

Three cameras ``P = [I | 0]``, ``P′ = [A | a₄]``, ``P″ = [B | b₄]`` see a point ``X`` at ``x``, ``x′``,
``x″``. Their trifocal tensor is the 3×3×3 array

    T_i = a_i b₄ᵀ − a₄ b_iᵀ          (a_i, b_i: the i-th columns of P′, P″; H&Z eq. 15.1)

stored with the index convention ``T[i, j, k] = T_i^{jk}``: ``i`` indexes view 1 (a point coordinate),
``j`` and ``k`` index views 2 and 3 (line coordinates). For general cameras ``T_i^{qr} =
(−1)^{i+1} det[~aⁱ; b^q; c^r]`` with ``~aⁱ`` the first camera without its row ``i`` (H&Z eq. 17.12), which
reduces to the formula above when ``P = [I | 0]``.

The tensor couples the views through *incidence relations*: a point ``x`` in view 1 and lines ``l′``,
``l″`` through the corresponding points in views 2 and 3 satisfy ``xⁱ l′_j l″_k T_i^{jk} = 0``. Fixing
``l′`` turns ``Σ xⁱ T_i`` into a homography from view 1 to view 3 (the plane back-projected from ``l′``),
which is how a stereo pair hands a point to a projector: :func:`transfer_point` (Shen et al. 2013, eq. 6).

All functions are pure, jittable JAX and take float arrays; epipoles and lines are homogeneous 3-vectors
defined up to scale.
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ._lie import hat

__all__ = [
    "LEVI_CIVITA",
    "cameras_from_trifocal",
    "epipoles_from_trifocal",
    "fundamental_from_trifocal",
    "line_line_line_residual",
    "point_line_point_residual",
    "point_point_point_residual",
    "transfer_point",
    "trifocal_from_cameras",
    "trifocal_from_canonical_cameras",
]


def _levi_civita() -> Array:
    eps = [[[0.0] * 3 for _ in range(3)] for _ in range(3)]
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i][j][k] = 1.0
        eps[i][k][j] = -1.0
    return jnp.asarray(eps)


LEVI_CIVITA: Float[Array, "3 3 3"] = _levi_civita()
"""The permutation symbol ε_ijk (``ε_012 = 1``): ``(a × b)_i = ε_ijk a_j b_k``."""


def trifocal_from_canonical_cameras(
    P2: Float[ArrayLike, "3 4"], P3: Float[ArrayLike, "3 4"]
) -> Float[Array, "3 3 3"]:
    """The tensor of ``[I | 0]``, ``P′ = P2``, ``P″ = P3``: ``T_i = a_i b₄ᵀ − a₄ b_iᵀ`` (H&Z eq. 15.1).

    **Arguments:** ``P2``, ``P3``: the second and third cameras, 3×4, in the frame where the first camera
    is ``[I | 0]``.

    **Returns:** ``T`` with ``T[i, j, k] = T_i^{jk}``.
    """
    a = jnp.asarray(P2)
    b = jnp.asarray(P3)
    # T[i, j, k] = a_i^j b_4^k − a_4^j b_i^k
    return jnp.einsum("ji,k->ijk", a[:, :3], b[:, 3]) - jnp.einsum("j,ki->ijk", a[:, 3], b[:, :3])


def trifocal_from_cameras(
    P1: Float[ArrayLike, "3 4"], P2: Float[ArrayLike, "3 4"], P3: Float[ArrayLike, "3 4"]
) -> Float[Array, "3 3 3"]:
    """The tensor of three general cameras: ``T_i^{qr} = (−1)^{i+1} det[~aⁱ; b^q; c^r]`` (H&Z eq. 17.12).

    ``~aⁱ`` is ``P1`` with row ``i`` deleted, ``b^q`` and ``c^r`` are rows of ``P2`` and ``P3``. The tensor
    does not depend on the world frame (a change of frame scales it by a determinant), so for
    ``P1 = [I | 0]`` this is exactly :func:`trifocal_from_canonical_cameras`.

    **Returns:** ``T`` with ``T[i, j, k] = T_i^{jk}``, shape (3, 3, 3).
    """
    P1, P2, P3 = (jnp.asarray(P) for P in (P1, P2, P3))
    rows_without = jnp.asarray([[1, 2], [0, 2], [0, 1]])
    signs = jnp.asarray([1.0, -1.0, 1.0])
    a = P1[rows_without]  # (i, 2, 4)
    stacked = jnp.concatenate(
        [
            jnp.broadcast_to(a[:, None, None], (3, 3, 3, 2, 4)),
            jnp.broadcast_to(P2[None, :, None, None, :], (3, 3, 3, 1, 4)),
            jnp.broadcast_to(P3[None, None, :, None, :], (3, 3, 3, 1, 4)),
        ],
        axis=-2,
    )
    return signs[:, None, None] * jnp.linalg.det(stacked)


def _null_left(M: Float[Array, "3 3"]) -> Float[Array, "3"]:
    u, _, _ = jnp.linalg.svd(M)
    return u[:, -1]


def _null_right(M: Float[Array, "3 3"]) -> Float[Array, "3"]:
    _, _, vt = jnp.linalg.svd(M)
    return vt[-1]


def epipoles_from_trifocal(T: Float[ArrayLike, "3 3 3"]) -> tuple[Float[Array, "3"], Float[Array, "3"]]:
    """The epipoles ``e′``, ``e″``: images of the first camera's centre in views 2 and 3 (H&Z §15.1.3).

    Each ``T_i`` has rank 2; its left null vectors ``u_i`` (``u_iᵀ T_i = 0``) are epipolar lines in view 2,
    all through ``e′``, and its right null vectors ``v_i`` are epipolar lines in view 3 through ``e″``. So
    ``e′`` is the common perpendicular of the ``u_i`` (the left null vector of ``[u₁ u₂ u₃]``), likewise
    ``e″``. Computed by SVD, so an estimated tensor that is not exactly rank-deficient still gives the
    least-squares epipoles.

    **Returns:** ``(e2, e3)``, unit 3-vectors (sign arbitrary).
    """
    T = jnp.asarray(T)
    u = jnp.stack([_null_left(T[i]) for i in range(3)], axis=1)
    v = jnp.stack([_null_right(T[i]) for i in range(3)], axis=1)
    return _null_left(u), _null_left(v)


def fundamental_from_trifocal(
    T: Float[ArrayLike, "3 3 3"],
) -> tuple[Float[Array, "3 3"], Float[Array, "3 3"]]:
    """The fundamental matrices ``F21 = [e′]× [T₁, T₂, T₃] e″`` and ``F31 = [e″]× [T₁ᵀ, T₂ᵀ, T₃ᵀ] e′``.

    ``[T₁, T₂, T₃] e″`` is the 3×3 matrix with columns ``T_i e″`` (H&Z §15.1.3).

    **Returns:** ``(F21, F31)`` with ``x′ᵀ F21 x = 0`` and ``x″ᵀ F31 x = 0`` for corresponding points,
    each scaled to unit Frobenius norm.
    """
    T = jnp.asarray(T)
    e2, e3 = epipoles_from_trifocal(T)
    F21 = hat(e2) @ jnp.einsum("ijk,k->ji", T, e3)
    F31 = hat(e3) @ jnp.einsum("ijk,j->ki", T, e2)
    return F21 / jnp.linalg.norm(F21), F31 / jnp.linalg.norm(F31)


def cameras_from_trifocal(T: Float[ArrayLike, "3 3 3"]) -> Float[Array, "3 3 4"]:
    """Three cameras consistent with ``T`` (H&Z §15.1.3, table 15.1), in the frame where the first is ``[I | 0]``.

    ``P′ = [[T₁, T₂, T₃] e″ | e′]`` and ``P″ = [(e″e″ᵀ − I) [T₁ᵀ, T₂ᵀ, T₃ᵀ] e′ | e″]`` with unit
    epipoles. They are defined up to the projective ambiguity that fixes ``P = [I | 0]``; for an exact
    tensor :func:`trifocal_from_canonical_cameras` of them returns ``T`` up to scale. (Shen et al. eq. 4
    prints ``(e″e″ᵀ)ᵀ`` without the ``− I``; that matrix has rank 1 and would not give a camera.)

    **Returns:** ``P`` of shape (3, 3, 4): ``P[0] = [I | 0]``, ``P[1] = P′``, ``P[2] = P″``.
    """
    T = jnp.asarray(T)
    e2, e3 = epipoles_from_trifocal(T)
    A = jnp.einsum("ijk,k->ji", T, e3)
    B = (jnp.outer(e3, e3) - jnp.eye(3, dtype=T.dtype)) @ jnp.einsum("ijk,j->ki", T, e2)
    P1 = jnp.concatenate([jnp.eye(3, dtype=T.dtype), jnp.zeros((3, 1), T.dtype)], axis=1)
    P2 = jnp.concatenate([A, e2[:, None]], axis=1)
    P3 = jnp.concatenate([B, e3[:, None]], axis=1)
    return jnp.stack([P1, P2, P3])


def _homogeneous(x: Float[ArrayLike, "*batch d"]) -> Array:
    """Pixels (…, 2) get a 1 appended; homogeneous (…, 3) vectors pass through."""
    x = jnp.asarray(x)
    if x.shape[-1] == 2:
        return jnp.concatenate([x, jnp.ones_like(x[..., :1])], axis=-1)
    if x.shape[-1] != 3:
        raise ValueError(f"expected points of shape (..., 2) or homogeneous (..., 3), got {x.shape}")
    return x


def point_point_point_residual(
    T: Float[ArrayLike, "3 3 3"],
    x1: Float[ArrayLike, "*batch d"],
    x2: Float[ArrayLike, "*batch d"],
    x3: Float[ArrayLike, "*batch d"],
) -> Float[Array, "*batch 3 3"]:
    """``[x′]× (Σ_i xⁱ T_i) [x″]×``, zero for corresponding points (H&Z table 15.1; Shen et al. eq. 5).

    Points are pixels ``(…, 2)`` or homogeneous ``(…, 3)``. Nine equations per triplet, four independent.
    """
    x1, x2, x3 = _homogeneous(x1), _homogeneous(x2), _homogeneous(x3)
    return hat(x2) @ jnp.einsum("...i,ijk->...jk", x1, jnp.asarray(T)) @ hat(x3)


def point_line_point_residual(
    T: Float[ArrayLike, "3 3 3"],
    x1: Float[ArrayLike, "*batch d"],
    l2: Float[ArrayLike, "*batch 3"],
    x3: Float[ArrayLike, "*batch d"],
) -> Float[Array, "*batch 3"]:
    """``l′ᵀ (Σ_i xⁱ T_i) [x″]×``, zero when the line ``l′`` passes through the view-2 image of ``x``'s point."""
    x1, x3 = _homogeneous(x1), _homogeneous(x3)
    H = jnp.einsum("...i,ijk->...jk", x1, jnp.asarray(T))
    return jnp.einsum("...j,...jk->...k", jnp.asarray(l2), H @ hat(x3))


def line_line_line_residual(
    T: Float[ArrayLike, "3 3 3"],
    l1: Float[ArrayLike, "*batch 3"],
    l2: Float[ArrayLike, "*batch 3"],
    l3: Float[ArrayLike, "*batch 3"],
) -> Float[Array, "*batch 3"]:
    """``(l′ᵀ [T₁, T₂, T₃] l″) [l]×``, zero for the images of one 3-D line (H&Z eq. 15.3).

    ``l_i = l′ᵀ T_i l″`` transfers the two lines into view 1; the residual is its cross product with ``l``.
    """
    transferred = jnp.einsum("...j,ijk,...k->...i", jnp.asarray(l2), jnp.asarray(T), jnp.asarray(l3))
    return jnp.einsum("...i,...ik->...k", transferred, hat(jnp.asarray(l1)))


def transfer_point(
    T: Float[ArrayLike, "3 3 3"],
    x1: Float[ArrayLike, "*batch 2"],
    x2: Float[ArrayLike, "*batch 2"],
    tol: float = 1e-9,
) -> tuple[Float[Array, "*batch 2"], Bool[Array, "*batch"]]:
    """Transfer a correspondence ``x ↔ x′`` of views 1 and 2 to view 3: ``x″ = (Σ_i xⁱ T_i)ᵀ l′``.

    This is the point–line–point relation ``x″^k = xⁱ l′_j T_i^{jk}`` (H&Z §15.1.4; Shen et al. 2013, eq. 6,
    which writes the same product without the transpose). The line ``l′`` must pass through ``x′``; any
    such line works except the epipolar line of ``x`` (then the back-projected plane contains the first
    camera's centre and the homography degenerates), so we take the line through ``x′`` perpendicular to
    the epipolar line ``F21 x`` (H&Z §15.1.4). For noisy ``x ↔ x′`` this transfers the point of the
    epipolar line nearest ``x′`` (the perpendicular line meets it there), i.e. ``x′`` corrected onto the
    epipolar geometry along the shortest path.

    **Arguments:**

    - ``T``: the tensor, ``T[i, j, k] = T_i^{jk}``; view 3 is typically the projector.
    - ``x1``, ``x2``: pixels in views 1 and 2, shape ``(…, 2)``.
    - ``tol``: relative threshold of the degeneracy tests.

    **Returns:** ``(x3, valid)``: the view-3 pixel ``(…, 2)`` and a mask that is ``False`` where the
    transfer is undefined: ``x`` at the view-1 epipole or ``x′`` at the view-2 epipole (the 3-D point lies
    on the baseline of cameras 1 and 2, so the two rays coincide and do not fix a point), or the
    transferred point at infinity in view 3 (the point lies on the third camera's principal plane).
    Invalid entries hold ``nan``.
    """
    T = jnp.asarray(T)
    x1h, x2h = _homogeneous(x1), _homogeneous(x2)
    F21, _ = fundamental_from_trifocal(T)
    e2, _ = epipoles_from_trifocal(T)
    epipolar = jnp.einsum("jk,...k->...j", F21, x1h)
    # The line through x′ = (u, v, 1) perpendicular to the epipolar line (a, b, c) has direction (a, b).
    a, b = epipolar[..., 0], epipolar[..., 1]
    u, v = x2h[..., 0] / x2h[..., 2], x2h[..., 1] / x2h[..., 2]
    line = jnp.stack([b, -a, a * v - b * u], axis=-1)
    x3h = jnp.einsum("...i,ijk,...j->...k", x1h, T, line)
    # F21 has unit norm, so |F21 x| / |x| is scale-free; it vanishes only at the epipole.
    at_epipole_1 = jnp.hypot(a, b) <= tol * jnp.linalg.norm(x1h, axis=-1)
    x2n = x2h / jnp.linalg.norm(x2h, axis=-1, keepdims=True)
    at_epipole_2 = jnp.linalg.norm(jnp.cross(x2n, e2), axis=-1) <= tol
    scale = jnp.linalg.norm(x3h, axis=-1)
    at_infinity = jnp.abs(x3h[..., 2]) <= tol * scale
    valid = ~(at_epipole_1 | at_epipole_2 | at_infinity | (scale == 0))
    pixel = x3h[..., :2] / jnp.where(valid, x3h[..., 2], 1.0)[..., None]
    return jnp.where(valid[..., None], pixel, jnp.nan), valid
