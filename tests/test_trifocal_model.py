"""The trifocal tensor's formulas (diffprocam.models._trifocal) against hand computation and geometry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam.models._lie import hat as skew
from diffprocam.models._trifocal import (
    cameras_from_trifocal,
    epipoles_from_trifocal,
    fundamental_from_trifocal,
    line_line_line_residual,
    point_line_point_residual,
    point_point_point_residual,
    transfer_point,
    trifocal_from_cameras,
    trifocal_from_canonical_cameras,
)

P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
# Hand example: P′ = [I | a₄], P″ = [I | b₄] with a₄ = (2, 0, 1), b₄ = (0, 1, −1), so T_i = e_i b₄ᵀ − a₄ e_iᵀ.
P2_INT = np.array([[1, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 1]], float)
P3_INT = np.array([[1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, -1]], float)
# Worked by hand: e₁b₄ᵀ puts b₄ in row 1, a₄e_iᵀ puts a₄ in column i.
T_INT = np.array(
    [
        [[-2, 1, -1], [0, 0, 0], [-1, 0, 0]],
        [[0, -2, 0], [0, 1, -1], [0, -1, 0]],
        [[0, 0, -2], [0, 0, 0], [0, 1, -2]],
    ],
    float,
)


def _random_rig(seed):
    rng = np.random.default_rng(seed)
    P2, P3 = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    X = np.hstack([rng.normal(size=(6, 3)), np.ones((6, 1))])
    X[:, 2] += 5.0  # in front of every camera is not needed for the algebra, only finite images
    x = [X @ P.T for P in (P1, P2, P3)]
    return P2, P3, X, x


def _up_to_scale(a, b):
    a, b = np.ravel(a), np.ravel(b)
    return np.abs(a / np.linalg.norm(a) - np.sign(a @ b) * b / np.linalg.norm(b)).max()


def test_hand_computed_integer_example():
    T = np.asarray(trifocal_from_canonical_cameras(P2_INT, P3_INT))
    assert np.array_equal(T, T_INT)
    T_general = np.asarray(trifocal_from_cameras(P1, P2_INT, P3_INT))
    assert np.array_equal(np.round(T_general), T_INT) and np.abs(T_general - T_INT).max() < 1e-12
    e2, e3 = epipoles_from_trifocal(T)
    assert _up_to_scale(e2, [2, 0, 1]) < 1e-12 and _up_to_scale(e3, [0, 1, -1]) < 1e-12
    F21, F31 = fundamental_from_trifocal(T)
    assert _up_to_scale(F21, skew(jnp.array([2.0, 0.0, 1.0]))) < 1e-12  # [a₄]× A with A = I
    assert _up_to_scale(F31, skew(jnp.array([0.0, 1.0, -1.0]))) < 1e-12
    # X = (1, 2, 3, 1) is seen at x = (1, 2, 3), x′ = (3, 2, 4), x″ = (1, 3, 2).
    x1, x2, x3 = np.array([1.0, 2, 3]), np.array([3.0, 2, 4]), np.array([1.0, 3, 2])
    assert np.array_equal(np.asarray(point_point_point_residual(T, x1, x2, x3)), np.zeros((3, 3)))
    x3_transferred, valid = transfer_point(T, x1[:2] / x1[2], x2[:2] / x2[2])
    assert bool(valid) and np.abs(x3_transferred - x3[:2] / x3[2]).max() < 1e-12


def test_general_and_canonical_forms_agree_and_are_frame_invariant():
    P2, P3, _, _ = _random_rig(0)
    T = trifocal_from_canonical_cameras(P2, P3)
    assert np.abs(trifocal_from_cameras(P1, P2, P3) - T).max() < 1e-12
    H = np.random.default_rng(1).normal(size=(4, 4))
    assert _up_to_scale(trifocal_from_cameras(P1 @ H, P2 @ H, P3 @ H), T) < 1e-12


def test_cameras_from_tensor_reproduce_it():
    P2, P3, X, x = _random_rig(2)
    T = trifocal_from_canonical_cameras(P2, P3)
    P = cameras_from_trifocal(T)
    assert np.array_equal(np.asarray(P[0]), P1)
    assert _up_to_scale(trifocal_from_canonical_cameras(P[1], P[2]), T) < 1e-12
    e2, e3 = epipoles_from_trifocal(T)
    assert _up_to_scale(e2, P2[:, 3]) < 1e-12 and _up_to_scale(e3, P3[:, 3]) < 1e-12


def test_incidence_relations_hold_for_matches_and_fail_otherwise():
    P2, P3, X, x = _random_rig(3)
    T = trifocal_from_canonical_cameras(P2, P3)
    scale = np.abs(np.asarray(T)).max()
    ppp = point_point_point_residual(T, *x)
    assert np.abs(ppp).max() < 1e-12 * scale * np.abs(np.stack(x)).max() ** 3
    wrong = point_point_point_residual(T, x[0], x[1][::-1], x[2])
    assert np.abs(wrong).max() > 1e-3
    F21, F31 = fundamental_from_trifocal(T)
    assert np.abs(np.einsum("ni,ij,nj->n", x[1], F21, x[0])).max() < 1e-12 * np.abs(x[1]).max() ** 2
    assert np.abs(np.einsum("ni,ij,nj->n", x[2], F31, x[0])).max() < 1e-12 * np.abs(x[2]).max() ** 2
    # a line through x′ (any direction) and the images of a 3-D line (through X₀ and X₁)
    l2 = np.cross(x[1][0], [0.3, -1.0, 2.0])
    assert np.abs(point_line_point_residual(T, x[0][0], l2, x[2][0])).max() < 1e-10
    lines = [np.cross(xi[0], xi[1]) for xi in x]
    assert np.abs(line_line_line_residual(T, *lines)).max() < 1e-9
    assert np.abs(line_line_line_residual(T, lines[0], lines[1], np.cross(x[2][0], x[2][2]))).max() > 1e-3


def test_transfer_is_exact_and_uses_a_non_epipolar_line():
    P2, P3, X, x = _random_rig(4)
    T = trifocal_from_canonical_cameras(P2, P3)
    px = [xi[:, :2] / xi[:, 2:] for xi in x]
    x3, valid = jax.jit(transfer_point)(T, px[0], px[1])
    assert bool(jnp.all(valid)) and np.abs(x3 - px[2]).max() < 1e-9
    # Why not the epipolar line: its homography sends x to the zero vector (undefined point).
    F21, _ = fundamental_from_trifocal(T)
    epipolar = F21 @ x[0][0]
    degenerate = jnp.einsum("i,ijk,j->k", x[0][0], T, epipolar)
    assert np.linalg.norm(degenerate) < 1e-12 * np.linalg.norm(T) * np.linalg.norm(x[0][0]) * np.linalg.norm(
        epipolar
    )


def test_transfer_flags_degenerate_configurations():
    P2, P3, _, _ = _random_rig(5)
    T = trifocal_from_canonical_cameras(P2, P3)
    C1 = np.array([0.0, 0, 0, 1])
    C2 = np.linalg.svd(P2)[2][-1]
    on_baseline = 0.3 * C1 + 0.7 * C2 / C2[3]
    principal_plane_3 = np.linalg.svd(np.vstack([P3[2], np.random.default_rng(0).normal(size=(2, 4))]))[2][-1]
    points = np.stack([on_baseline, principal_plane_3, np.array([0.2, 0.1, 4.0, 1.0])])
    x1, x2 = points @ P1.T, points @ P2.T
    x3, valid = transfer_point(T, x1[:, :2] / x1[:, 2:], x2[:, :2] / x2[:, 2:])
    assert valid.tolist() == [False, False, True]
    assert np.all(np.isnan(x3[:2])) and np.all(np.isfinite(x3[2]))


def test_point_shapes_are_checked():
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\) or homogeneous"):
        point_point_point_residual(T_INT, np.zeros(4), np.zeros(3), np.zeros(3))


def test_transfer_derivatives_match_finite_differences():
    P2, P3, _, x = _random_rig(6)
    T = trifocal_from_canonical_cameras(P2, P3)
    x1, x2 = x[0][0, :2] / x[0][0, 2], x[1][0, :2] / x[1][0, 2]

    def f(p):
        return transfer_point(T, p[:2], p[2:])[0]

    p = jnp.concatenate([x1, x2])
    J = jax.jacfwd(f)(p)
    h = 1e-6
    J_fd = np.stack([(f(p.at[k].add(h)) - f(p.at[k].add(-h))) / (2 * h) for k in range(4)], axis=1)
    assert np.all(np.isfinite(J)) and np.abs(J - J_fd).max() < 1e-6 * max(1.0, np.abs(J).max())


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_tensor_properties_hold_for_random_rigs(seed):
    """Frame invariance, camera retrieval and transfer on random cameras (property test)."""
    P2, P3, _, x = _random_rig(seed)
    T = trifocal_from_canonical_cameras(P2, P3)
    H = np.random.default_rng(seed + 1).normal(size=(4, 4))
    assert _up_to_scale(trifocal_from_cameras(P1 @ H, P2 @ H, P3 @ H), T) < 1e-8
    P = cameras_from_trifocal(T)
    assert _up_to_scale(trifocal_from_canonical_cameras(P[1], P[2]), T) < 1e-8
    px = [xi[:, :2] / xi[:, 2:] for xi in x]
    x3, valid = transfer_point(T, px[0], px[1])
    scale = 1.0 + np.abs(px[2]).max()
    assert np.all(~np.asarray(valid) | (np.abs(np.asarray(x3) - px[2]).max(axis=1) < 1e-6 * scale))
