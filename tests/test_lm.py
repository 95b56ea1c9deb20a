"""Block Levenberg–Marquardt: every loss on every problem, Jacobians against finite differences,
masks, priors, padding, covariance and the stopping reason."""

import os

os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", ".cache", "jax")
)

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import (
    CauchyLoss,
    HuberLoss,
    TrivialLoss,
    make_block_problem,
    normal_equations,
    solve_block_least_squares,
)
from diffprocam.fit.lm import covariance, dense_jacobian

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])


# --- problems: module-level residual functions (they are part of the compiled program's identity) -----


def _exp_offsets(shared, block, data):
    """Shared decay ``a·exp(b x)``, one offset per block: n scalar observations per block."""
    x, y = data
    return (shared[0] * jnp.exp(shared[1] * x) + block[0] - y)[:, None]


def _circle_points(shared, block, data):
    """Shared circle (centre, radius), one angle per block (a 'point' block, as in Gold Standard fits)."""
    (obs,) = data
    p = shared[:2] + shared[2] * jnp.stack([jnp.cos(block[0]), jnp.sin(block[0])])
    return (p - obs[0])[None, :]


def _rational_dense(shared, block, data):
    """One block, no per-block parameters (a dense model such as a homography refinement)."""
    del block
    x, y = data
    return ((shared[0] + shared[1] * x) / (1.0 + shared[2] * x) - y)[:, None]


def _pose_only(shared, block, data):
    """No shared parameters: independent 2-D similarity fits per block."""
    del shared
    src, dst = data
    c, s = jnp.cos(block[0]), jnp.sin(block[0])
    R = jnp.array([[c, -s], [s, c]])
    return src @ R.T * block[1] + block[None, 2:4] - dst


def make_exp(rng, outliers=False):
    x = np.tile(np.linspace(0.0, 2.0, 25), (6, 1))
    c = rng.normal(size=(6, 1))
    y = 2.0 * np.exp(-1.3 * x) + c + 0.01 * rng.normal(size=x.shape)
    if outliers:
        y[:, ::7] += 3.0
    truth = (np.array([2.0, -1.3]), c)
    return (jnp.asarray(x), jnp.asarray(y)), 2, 1, np.array([1.0, -0.5]), np.zeros((6, 1)), truth


def make_circle(rng, outliers=False):
    theta = np.linspace(0.0, 5.0, 15)
    obs = np.array([1.0, -2.0]) + 3.0 * np.stack([np.cos(theta), np.sin(theta)], 1)
    obs = obs + 0.01 * rng.normal(size=obs.shape)
    if outliers:
        obs[::5] += 2.0
    truth = (np.array([1.0, -2.0, 3.0]), theta[:, None])
    y0 = np.array([0.8, -1.7, 2.5]), (theta + 0.1 * rng.normal(size=theta.shape))[:, None]
    return (jnp.asarray(obs[:, None, :]),), 3, 1, y0[0], y0[1], truth


def make_rational(rng, outliers=False):
    x = np.linspace(0.0, 3.0, 40)
    y = (1.0 + 2.0 * x) / (1.0 + 0.5 * x) + 0.01 * rng.normal(size=x.shape)
    if outliers:
        y[::6] += 2.0
    truth = (np.array([1.0, 2.0, 0.5]), np.zeros((1, 0)))
    return (
        (jnp.asarray(x[None]), jnp.asarray(y[None])),
        3,
        0,
        np.array([0.5, 1.0, 0.1]),
        np.zeros((1, 0)),
        truth,
    )


def make_pose_only(rng, outliers=False):
    src = rng.normal(size=(4, 12, 2))
    params = np.stack(
        [rng.uniform(-1, 1, 4), rng.uniform(0.5, 2, 4), rng.normal(size=4), rng.normal(size=4)], 1
    )
    dst = np.stack([_np_similarity(p, s) for p, s in zip(params, src, strict=True)])
    dst = dst + 0.01 * rng.normal(size=dst.shape)
    if outliers:
        dst[:, ::5] += 1.5
    y0 = params + 0.1 * rng.normal(size=params.shape)
    return (jnp.asarray(src), jnp.asarray(dst)), 0, 4, np.zeros(0), y0, (np.zeros(0), params)


def _np_similarity(p, src):
    c, s = np.cos(p[0]), np.sin(p[0])
    return src @ np.array([[c, -s], [s, c]]).T * p[1] + p[2:4]


PROBLEMS = {
    "exp_offsets": (_exp_offsets, make_exp),
    "circle_points": (_circle_points, make_circle),
    "rational_dense": (_rational_dense, make_rational),
    "pose_only": (_pose_only, make_pose_only),
}
LOSSES = {"trivial": TrivialLoss(), "huber": HuberLoss(0.05), "cauchy": CauchyLoss(0.05)}


def build(name, loss=None, outliers=False, seed=0, **kwargs):
    fn, maker = PROBLEMS[name]
    data, p, k, shared0, blocks0, truth = maker(np.random.default_rng(seed), outliers)
    problem = make_block_problem(fn, data, p, k, loss=loss, **kwargs)
    return problem, jnp.asarray(shared0, jnp.float64), jnp.asarray(blocks0, jnp.float64), truth


def flat(y):
    return jnp.concatenate([y[0], jnp.ravel(y[1])])


def _residual_vector(problem, shape, raw=False):
    p = shape[0]

    @eqx.filter_jit
    def fn(problem, x):
        y = (x[:p], x[p:].reshape(shape[1]))
        if raw:
            return jnp.ravel(problem.observation_residuals(y))
        return jnp.concatenate([jnp.ravel(r) for r in jax.tree_util.tree_leaves(problem.residuals(y))])

    return lambda x: np.asarray(fn(problem, jnp.asarray(x)))


def _central_jacobian(fn, x0, h=1e-6):
    return np.stack([(fn(x0 + h * e) - fn(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))], axis=1)


@pytest.mark.parametrize(
    "name, loss",
    [(name, "trivial") for name in PROBLEMS]
    + [
        ("circle_points", "huber"),
        ("rational_dense", "cauchy"),
        ("pose_only", "cauchy"),
        ("exp_offsets", "huber"),
    ],
)
def test_every_solver_on_every_problem_reaches_the_minimum(name, loss):
    """Block LM (plain, Huber, Cauchy) reaches the minimum SciPy's dense least squares finds."""
    import scipy.optimize

    problem, shared0, blocks0, truth = build(name, LOSSES[loss], outliers=loss != "trivial")
    result = solve_block_least_squares(problem, shared0, blocks0)
    assert bool(result.converged), result.reason
    fn = _residual_vector(problem, (shared0.shape[0], blocks0.shape))
    x0 = np.asarray(flat((shared0, blocks0)))
    reference = scipy.optimize.least_squares(fn, x0, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    cost_ref = 0.5 * np.sum(fn(reference.x) ** 2)
    assert float(result.cost) <= cost_ref * (1 + 1e-9) + 1e-14
    np.testing.assert_allclose(flat((result.shared, result.blocks)), reference.x, atol=1e-5)
    np.testing.assert_allclose(result.shared, truth[0], atol=0.05)


@pytest.mark.parametrize("loss", LOSSES)
@pytest.mark.parametrize("name", PROBLEMS)
def test_block_normal_equations_match_finite_differences(name, loss):
    """Per-block jacfwd normal equations against central differences.

    ``Jᵀr`` is the exact gradient of the robust cost ``½ Σ ρ(‖rᵢ‖²)``; ``JᵀJ`` is the IRLS Hessian
    ``Σ ρ'(‖rᵢ‖²) Jᵢᵀ Jᵢ`` of the raw residuals (the plain ``JᵀJ`` without a loss).
    """
    problem, shared0, blocks0, _ = build(name, LOSSES[loss], outliers=True)
    y = (shared0, blocks0)
    x0 = np.asarray(flat(y))
    p, (m, k) = shared0.shape[0], blocks0.shape
    residual_fn = _residual_vector(problem, (p, blocks0.shape))
    cost = lambda x: 0.5 * np.sum(residual_fn(x) ** 2)  # noqa: E731
    grad = np.array([(cost(x0 + 1e-6 * e) - cost(x0 - 1e-6 * e)) / 2e-6 for e in np.eye(len(x0))])
    raw_fn = _residual_vector(problem, (p, blocks0.shape), raw=True)
    J = _central_jacobian(raw_fn, x0)
    raw = raw_fn(x0).reshape(-1, problem.point_mask.shape[1], _d(problem, y))
    w = np.asarray(LOSSES[loss].derivative(jnp.asarray(np.sum(raw**2, axis=-1)))).ravel()
    w_rows = np.repeat(w, raw.shape[-1])
    H = J.T @ (w_rows[:, None] * J) + np.diag(np.r_[np.asarray(problem.prior_inv_std) ** 2, np.zeros(m * k)])
    if loss == "trivial":
        np.testing.assert_allclose(
            np.asarray(eqx.filter_jit(dense_jacobian)(problem, y))[: J.shape[0]], J, atol=1e-6
        )
    eq = eqx.filter_jit(normal_equations)(problem, y)
    np.testing.assert_allclose(eq.g_shared, grad[:p], atol=1e-5, rtol=1e-6)
    np.testing.assert_allclose(np.ravel(eq.g_blocks), grad[p:], atol=1e-5, rtol=1e-6)
    np.testing.assert_allclose(eq.A, H[:p, :p], atol=1e-5, rtol=1e-6)
    for i in range(m):
        cols = slice(p + i * k, p + (i + 1) * k)
        np.testing.assert_allclose(eq.B[i], H[:p, cols], atol=1e-5, rtol=1e-6)
        np.testing.assert_allclose(eq.C[i], H[cols, cols], atol=1e-5, rtol=1e-6)


def _d(problem, y):
    return problem.observation_residuals(y).shape[-1]


@pytest.mark.parametrize("name", ["exp_offsets", "circle_points"])
def test_schur_covariance_equals_dense_inverse(name):
    problem, shared0, blocks0, _ = build(name)
    result = solve_block_least_squares(problem, shared0, blocks0)
    y = (result.shared, result.blocks)
    J = np.asarray(eqx.filter_jit(dense_jacobian)(problem, y))
    cov = float(result.sigma2) * np.linalg.inv(J.T @ J)
    p = shared0.shape[0]
    np.testing.assert_allclose(result.shared_cov, cov[:p, :p], rtol=1e-7)
    np.testing.assert_allclose(np.ravel(result.block_std), np.sqrt(np.diag(cov)[p:]), rtol=1e-7)
    n_obs = J.shape[0] - p  # prior residuals are zero rows here
    assert float(result.sigma2) == pytest.approx(2 * float(result.cost) / (n_obs - J.shape[1]), rel=1e-12)


def test_fixed_parameters_stay_and_get_zero_variance():
    problem, shared0, blocks0, truth = build("exp_offsets", shared_free=np.array([1.0, 0.0]))
    shared0 = shared0.at[1].set(-1.3)
    result = solve_block_least_squares(problem, shared0, blocks0)
    assert float(result.shared[1]) == -1.3
    assert float(result.shared_std[1]) == 0.0 and float(result.shared_std[0]) > 0
    assert float(result.shared[0]) == pytest.approx(truth[0][0], abs=0.02)
    frozen_blocks = build("pose_only", block_free=np.array([1.0, 0.0, 1.0, 1.0]))
    result = solve_block_least_squares(*frozen_blocks[:3])
    np.testing.assert_array_equal(result.blocks[:, 1], frozen_blocks[2][:, 1])
    assert np.all(np.asarray(result.block_std[:, 1]) == 0.0)


def test_gaussian_prior_pulls_towards_its_mean():
    tight = build("exp_offsets", prior_mean=np.array([2.5, 0.0]), prior_std=np.array([1e-6, np.inf]))
    result = solve_block_least_squares(*tight[:3])
    assert float(result.shared[0]) == pytest.approx(2.5, abs=1e-4)
    loose = build("exp_offsets", prior_mean=np.array([2.5, 0.0]), prior_std=np.array([1e6, np.inf]))
    free = build("exp_offsets")
    np.testing.assert_allclose(
        solve_block_least_squares(*loose[:3]).shared, solve_block_least_squares(*free[:3]).shared, atol=1e-6
    )


def test_padding_blocks_and_points_change_nothing():
    problem, shared0, blocks0, _ = build("exp_offsets")
    x, y = problem.data
    wide_x = jnp.concatenate([x, x[:, :5]], 1)
    wide_y = jnp.concatenate([y, y[:, :5] + 7.0], 1)
    pad_x = jnp.concatenate([wide_x, wide_x[:2]], 0)
    pad_y = jnp.concatenate([wide_y, wide_y[:2] - 5.0], 0)
    mask = np.zeros((8, 30))
    mask[:6, :25] = 1.0
    padded = make_block_problem(
        _exp_offsets, (pad_x, pad_y), 2, 1, point_mask=mask, block_mask=np.r_[np.ones(6), np.zeros(2)]
    )
    a = solve_block_least_squares(problem, shared0, blocks0)
    b = solve_block_least_squares(padded, shared0, jnp.concatenate([blocks0, blocks0[:2]]))
    np.testing.assert_allclose(b.shared, a.shared, atol=1e-9)
    np.testing.assert_allclose(b.blocks[:6], a.blocks, atol=1e-9)
    assert float(b.rms) == pytest.approx(float(a.rms), rel=1e-9)
    np.testing.assert_array_equal(b.block_rms[6:], 0.0)


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_robust_losses_resist_gross_outliers(loss):
    problem, shared0, blocks0, truth = build("rational_dense", LOSSES[loss], outliers=True)
    plain, *_ = build("rational_dense", outliers=True)
    robust_error = np.abs(
        np.asarray(solve_block_least_squares(problem, shared0, blocks0).shared) - truth[0]
    ).max()
    plain_error = np.abs(
        np.asarray(solve_block_least_squares(plain, shared0, blocks0).shared) - truth[0]
    ).max()
    assert robust_error < 0.2 * plain_error


def test_step_limit_is_reported_as_not_converged():
    problem, shared0, blocks0, _ = build("circle_points")
    result = solve_block_least_squares(problem, shared0, blocks0, max_steps=2)
    assert not bool(result.converged)
    assert "maximum number of steps" in result.reason.lower() or "max" in result.reason.lower()
    assert int(result.iterations) == 2


def test_covariance_of_padded_blocks_is_zero():
    problem, shared0, blocks0, _ = build("exp_offsets", block_mask=np.r_[np.ones(5), 0.0])
    _, block_var = eqx.filter_jit(covariance)(problem, (shared0, blocks0), 1.0)
    assert float(block_var[5, 0]) == 0.0
