"""Block Levenberg–Marquardt: every loss on every problem, Jacobians against finite differences,
masks, priors, padding, covariance and the stopping reason; the Schur step and covariance against a
dense solve of the same equations; pytree parameters."""

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from diffprocam.fit import CauchyLoss, HuberLoss, TrivialLoss, make_block_problem, solve_block_least_squares
from diffprocam.fit._lm import BlockDampedNewtonDescent, covariance, dense_jacobian, normal_equations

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
    return (jnp.asarray(x), jnp.asarray(y)), np.array([1.0, -0.5]), np.zeros((6, 1)), truth


def make_circle(rng, outliers=False):
    theta = np.linspace(0.0, 5.0, 15)
    obs = np.array([1.0, -2.0]) + 3.0 * np.stack([np.cos(theta), np.sin(theta)], 1)
    obs = obs + 0.01 * rng.normal(size=obs.shape)
    if outliers:
        obs[::5] += 2.0
    truth = (np.array([1.0, -2.0, 3.0]), theta[:, None])
    y0 = np.array([0.8, -1.7, 2.5]), (theta + 0.1 * rng.normal(size=theta.shape))[:, None]
    return (jnp.asarray(obs[:, None, :]),), y0[0], y0[1], truth


def make_rational(rng, outliers=False):
    x = np.linspace(0.0, 3.0, 40)
    y = (1.0 + 2.0 * x) / (1.0 + 0.5 * x) + 0.01 * rng.normal(size=x.shape)
    if outliers:
        y[::6] += 2.0
    truth = (np.array([1.0, 2.0, 0.5]), np.zeros((1, 0)))
    return (
        (jnp.asarray(x[None]), jnp.asarray(y[None])),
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
    return (jnp.asarray(src), jnp.asarray(dst)), np.zeros(0), y0, (np.zeros(0), params)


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
    data, shared0, blocks0, truth = maker(np.random.default_rng(seed), outliers)
    problem = make_block_problem(fn, data, shared0, blocks0, loss=loss, **kwargs)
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
        _exp_offsets,
        (pad_x, pad_y),
        shared0,
        jnp.concatenate([blocks0, blocks0[:2]]),
        point_mask=mask,
        block_mask=np.r_[np.ones(6), np.zeros(2)],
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


# --- the block-Schur step and covariance against a dense solve of the same damped normal equations ---


def _affine_points(shared, block, data):
    """Pytree parameters: a shared upper-triangular map ``{aspect, scale, shear}``, and per block a rotation
    angle and a translation ``{angle, t (2,)}``: ``R(angle) A x + t`` against 2-D observations."""
    src, dst = data
    A = jnp.array([[shared["scale"], shared["shear"]], [0.0, shared["scale"] * shared["aspect"]]])
    c, s = jnp.cos(block["angle"]), jnp.sin(block["angle"])
    R = jnp.array([[c, -s], [s, c]])
    return src @ (R @ A).T + block["t"][None, :] - dst


def masked_affine_problem(loss):
    """Six blocks of 12 points, two of them padding, the last three points of every block padding; aspect
    fixed, one translation axis fixed, a prior on the scale (ravel order: aspect, scale, shear), and
    gross outliers for the robust losses. Returns the problem and a point away from the optimum."""
    rng = np.random.default_rng(4)
    src = rng.normal(size=(6, 12, 2))
    angle, t = rng.uniform(-1, 1, 6), rng.normal(size=(6, 2))
    A = np.array([[1.3, 0.2], [0.0, 1.3 * 0.9]])
    R = np.stack([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]).transpose(2, 0, 1)
    dst = np.einsum("mij,jk,mnk->mni", R, A, src) + t[:, None] + 0.01 * rng.normal(size=src.shape)
    dst[:, ::4] += 0.5  # outliers (on real points too)
    shared = {"aspect": jnp.asarray(0.9), "scale": jnp.asarray(1.1), "shear": jnp.asarray(0.1)}
    blocks = {"angle": jnp.asarray(angle + 0.05), "t": jnp.asarray(t - 0.1)}
    point_mask = np.ones((6, 12))
    point_mask[:, 9:] = 0.0
    problem = make_block_problem(
        _affine_points,
        (jnp.asarray(src), jnp.asarray(dst)),
        shared,
        blocks,
        point_mask=point_mask,
        block_mask=np.r_[np.ones(4), np.zeros(2)],
        shared_free={"aspect": False, "scale": True, "shear": True},
        block_free={"angle": True, "t": np.array([True, False])},
        prior_mean=np.array([0.0, 1.25, 0.0]),
        prior_std=np.array([np.inf, 0.05, np.inf]),
        loss=loss,
    )
    return problem, (shared, blocks)


def _dense_normal_equations(problem, y):
    """``JᵀWJ`` and ``JᵀWr`` over all parameters at once, from :func:`dense_jacobian` (whose rows are
    ``sqrt(ρ')·∂r``, masked, then the prior's) and the raw residuals; fixed parameters masked and padding
    blocks given a unit diagonal as in :func:`normal_equations`."""
    J = np.asarray(eqx.filter_jit(dense_jacobian)(problem, y))
    raw = np.asarray(eqx.filter_jit(lambda pr, y: pr.observation_residuals(y))(problem, y))
    w = np.asarray(problem.loss.derivative(jnp.asarray(np.sum(raw**2, axis=-1))))
    prior = np.asarray(eqx.filter_jit(lambda pr, s: pr.prior_residuals(s))(problem, y[0]))
    r = np.r_[np.ravel(raw * np.sqrt(w)[..., None]), prior]
    m, k = len(problem.block_mask), len(problem.block_free)
    free = np.r_[problem.shared_free, np.tile(problem.block_free, m)]
    padding = np.r_[np.zeros(len(problem.shared_free)), np.repeat(1.0 - np.asarray(problem.block_mask), k)]
    H = (J.T @ J) * np.outer(free, free) + np.diag(1.0 - free + padding)
    return H, (J.T @ r) * free, free


def _step_cases():
    cases = [("masked_affine", loss) for loss in LOSSES]
    return cases + [("exp_offsets", "huber"), ("circle_points", "cauchy")]


def _step_problem(name, loss):
    if name == "masked_affine":
        return masked_affine_problem(LOSSES[loss])
    p = {"exp_offsets": 2, "circle_points": 3}[name]
    prior = {"prior_mean": np.ones(p), "prior_std": np.full(p, 0.5)}
    problem, shared0, blocks0, _ = build(name, LOSSES[loss], outliers=True, **prior)
    return problem, (shared0, blocks0)


@pytest.mark.parametrize("step_size", [1.0, 1e-3])
@pytest.mark.parametrize("name, loss", _step_cases())
def test_block_schur_step_equals_dense_damped_solve(name, loss, step_size):
    """The descent's step solves ``(JᵀWJ + λ D) δ = −JᵀWr`` (``λ = λ₀/step_size``, ``D = diag(JᵀWJ)``):
    the same δ as a dense solve, with masks, padding, a prior and a robust loss in the system."""
    problem, y = _step_problem(name, loss)
    descent = BlockDampedNewtonDescent(problem)

    @eqx.filter_jit
    def step(descent, y, step_size):
        state = descent.query(y, None, descent.init(y, None))
        return descent.step(step_size, state)

    (d_shared, d_blocks), result = step(descent, y, jnp.asarray(step_size))
    assert result == optx.RESULTS.successful
    H, g, free = _dense_normal_equations(problem, y)
    lam = descent.lambda_0 / step_size
    expected = np.linalg.solve(H + lam * np.diag(np.diag(H)), -g)
    ours = np.asarray(flat_point(problem, (d_shared, d_blocks)))
    np.testing.assert_allclose(ours, expected, rtol=1e-8, atol=1e-12 * np.abs(expected).max())
    assert np.all(ours[free == 0] == 0.0)
    assert np.abs(expected).max() > 1e-3  # a real step, not a trivial zero


@pytest.mark.parametrize("loss", LOSSES)
def test_covariance_equals_dense_inverse_with_masks_padding_prior_and_loss(loss):
    problem, y = masked_affine_problem(LOSSES[loss])
    H, _, free = _dense_normal_equations(problem, y)
    dense = 2.5 * np.linalg.inv(H) * np.outer(free, free)
    shared_cov, block_var = eqx.filter_jit(covariance)(problem, y, 2.5)
    p = len(problem.shared_free)
    real = np.repeat(np.asarray(problem.block_mask), len(problem.block_free))
    np.testing.assert_allclose(shared_cov, dense[:p, :p], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(np.ravel(block_var), np.diag(dense)[p:] * real, rtol=1e-9, atol=1e-15)
    assert float(shared_cov[0, 0]) == 0.0 and np.all(np.asarray(block_var)[:, 2] == 0.0)


def flat_point(problem, y):
    """A point ``(shared, blocks)`` of pytrees in the solver's flat order (that of dense_jacobian)."""
    shared = jax.flatten_util.ravel_pytree(y[0])[0]
    blocks = jax.vmap(lambda b: jax.flatten_util.ravel_pytree(b)[0])(y[1])
    return jnp.concatenate([shared, jnp.ravel(blocks)])


def test_pytree_parameters_solve_as_their_flat_vectors():
    """Parameters as pytrees (dicts here, models in the calibrations) and as the flat vectors they ravel
    to give one solution, masks and prior included; results come back shaped as the start."""
    problem, y = masked_affine_problem(TrivialLoss())
    result = solve_block_least_squares(problem, *y)
    assert bool(result.converged), result.reason
    assert set(result.shared) == {"aspect", "scale", "shear"} and result.blocks["t"].shape == (6, 2)
    assert float(result.shared["aspect"]) == 0.9 and float(result.shared_std["aspect"]) == 0.0
    np.testing.assert_array_equal(result.blocks["t"][:, 1], y[1]["t"][:, 1])

    def flat_residuals(shared, block, data):
        tree = {"aspect": shared[0], "scale": shared[1], "shear": shared[2]}
        return _affine_points(tree, {"angle": block[0], "t": block[1:]}, data)

    flat_y = np.asarray(flat_point(problem, y))
    flat_problem = eqx.tree_at(lambda pr: pr.residual_fn, problem, flat_residuals)
    flat = solve_block_least_squares(flat_problem, flat_y[:3], flat_y[3:].reshape(6, 3))
    np.testing.assert_allclose(flat_point(problem, (result.shared, result.blocks)),
                               np.r_[flat.shared, np.ravel(flat.blocks)], rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(result.shared_cov, flat.shared_cov, rtol=1e-10)
