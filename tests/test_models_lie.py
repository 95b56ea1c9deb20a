"""SO(3)/SE(3) maps and rigid transforms: OpenCV agreement, round trips, finite gradients at θ = 0."""

import cv2
import hypothesis.extra.numpy as hnp
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam import RigidTransform
from diffprocam.models import se3_exp, se3_log, so3_exp, so3_log

_exp = jax.jit(so3_exp)
_log = jax.jit(so3_log)
_se3_round_trip = jax.jit(lambda xi: se3_log(*se3_exp(xi)))


def _axis_angle(direction, angle):
    direction = np.asarray(direction, dtype=np.float64)
    norm = np.linalg.norm(direction)
    return np.zeros(3) if norm < 1e-9 else direction / norm * angle


# Angles from exactly 0 through the Taylor threshold (θ² = 1e-6) up to just below π.
angles = st.one_of(
    st.just(0.0),
    st.floats(1e-12, 1e-2),
    st.floats(9.9e-4, 1.01e-3),
    st.floats(1e-2, np.pi - 1e-6),
    st.floats(np.pi - 1e-6, np.pi - 1e-9),
)
directions = hnp.arrays(np.float64, 3, elements=st.floats(-1.0, 1.0))


@settings(max_examples=150, deadline=None)
@given(direction=directions, angle=angles)
def test_so3_exp_equals_rodrigues_and_log_inverts_it(direction, angle):
    omega = _axis_angle(direction, angle)
    R = np.asarray(_exp(jnp.asarray(omega)))
    np.testing.assert_allclose(R, cv2.Rodrigues(omega)[0], atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    recovered = np.asarray(_log(jnp.asarray(R)))
    np.testing.assert_allclose(np.asarray(_exp(jnp.asarray(recovered))), R, atol=1e-12)
    if angle < np.pi - 1e-4:  # near π the axis sign is ambiguous; the rotation above is what counts
        np.testing.assert_allclose(recovered, omega, atol=1e-11)


@settings(max_examples=80, deadline=None)
@given(
    direction=directions, angle=angles, translation=hnp.arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))
)
def test_se3_log_inverts_exp(direction, angle, translation):
    xi = np.concatenate([translation, _axis_angle(direction, min(angle, np.pi - 1e-4))])
    np.testing.assert_allclose(np.asarray(_se3_round_trip(jnp.asarray(xi))), xi, atol=1e-9)


def _check_derivatives(fn, x):
    forward = jax.jit(jax.jacfwd(fn))(x)
    reverse = jax.jit(jax.jacrev(fn))(x)
    fn = jax.jit(fn)
    step = 1e-6
    numeric = jnp.stack(
        [(fn(x + step * e) - fn(x - step * e)) / (2 * step) for e in jnp.eye(x.shape[0], dtype=x.dtype)],
        axis=-1,
    )
    assert np.all(np.isfinite(forward)) and np.all(np.isfinite(reverse))
    np.testing.assert_allclose(forward, reverse, atol=1e-12)
    np.testing.assert_allclose(forward, numeric, atol=1e-7)


@pytest.mark.parametrize("omega", [[0.0, 0.0, 0.0], [1e-5, -2e-5, 3e-6], [0.3, -0.2, 0.9]])
def test_so3_derivatives_are_finite_and_agree(omega):
    omega = jnp.asarray(omega)
    _check_derivatives(so3_exp, omega)
    _check_derivatives(lambda w: so3_log(so3_exp(w)), omega)


@pytest.mark.parametrize(
    "xi", [np.zeros(6), [0.1, -0.2, 0.3, 0.0, 0.0, 0.0], [0.1, -0.2, 0.3, 0.4, 0.1, -0.7]]
)
def test_se3_derivatives_are_finite_and_agree(xi):
    xi = jnp.asarray(xi, dtype=jnp.float64)
    _check_derivatives(lambda v: jnp.concatenate([a.ravel() for a in se3_exp(v)]), xi)
    _check_derivatives(lambda v: se3_log(*se3_exp(v)), xi)


def test_frame_naming_composes_like_the_subscripts():
    rng = np.random.default_rng(3)
    T_world_camera = RigidTransform.from_rvec_tvec(rng.normal(size=3), rng.normal(size=3))
    T_camera_board = RigidTransform.from_rvec_tvec(rng.normal(size=3), rng.normal(size=3))
    p_board = jnp.asarray(rng.normal(size=(5, 3)))
    T_world_board = T_world_camera @ T_camera_board
    np.testing.assert_allclose(
        T_world_board.apply(p_board), T_world_camera.apply(T_camera_board.apply(p_board)), atol=1e-12
    )
    np.testing.assert_allclose(
        T_world_board.matrix(), T_world_camera.matrix() @ T_camera_board.matrix(), atol=1e-12
    )
    identity = T_world_board @ T_world_board.inverse()
    np.testing.assert_allclose(identity.matrix(), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(RigidTransform.from_matrix(T_world_board.matrix()).R, T_world_board.R)
    np.testing.assert_allclose(
        RigidTransform.exp(T_world_board.log()).matrix(), T_world_board.matrix(), atol=1e-12
    )


def test_transform_matches_opencv_pose_convention():
    """``from_rvec_tvec`` is OpenCV's object→camera pose: it reproduces cv2.projectPoints."""
    rvec, tvec = np.array([0.2, -0.4, 0.1]), np.array([0.05, -0.02, 1.2])
    points = np.random.default_rng(4).normal(size=(6, 3)) * 0.1
    T_camera_object = RigidTransform.from_rvec_tvec(rvec, tvec)
    p = np.asarray(T_camera_object.apply(jnp.asarray(points)))
    expected, _ = cv2.projectPoints(points, rvec, tvec, np.eye(3), None)
    np.testing.assert_allclose(p[:, :2] / p[:, 2:], expected[:, 0], atol=1e-12)
    np.testing.assert_allclose(T_camera_object.rvec(), rvec, atol=1e-12)


def test_batched_transforms_apply_per_batch_element():
    rvecs = jnp.asarray(np.random.default_rng(5).normal(size=(4, 3)))
    T = RigidTransform.from_rvec_tvec(rvecs, jnp.zeros((4, 3)))
    points = jnp.ones((4, 3))
    out = T.apply(points)
    for i in range(4):
        np.testing.assert_allclose(out[i], cv2.Rodrigues(np.asarray(rvecs[i]))[0] @ np.ones(3), atol=1e-12)
    assert T.matrix().shape == (4, 4, 4)
