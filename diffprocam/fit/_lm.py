"""Levenberg–Marquardt for block-structured least squares, as an optimistix solver.

Calibration problems share a few parameters between many independent groups of observations: a
camera's intrinsics (shared) and one board pose per view (per block); a procam rig's two devices and
their relative pose (shared) and the board poses (per block); a trifocal Gold Standard fit's cameras
(shared) and one 3-D point per correspondence (per block). The Jacobian is then block-arrow shaped::

    J = [ S₁  P₁          ]      S_i = ∂r_i/∂shared   (n·d × p)
        [ S₂      P₂      ]      P_i = ∂r_i/∂block_i  (n·d × k)
        [ ⋮           ⋱   ]

and the normal equations ``JᵀJ δ = −Jᵀr`` have the arrow form ``[[A, B], [Bᵀ, C]]`` with ``A`` (p × p),
``B = [B₁ … B_m]`` (p × k each) and ``C`` block-diagonal with ``m`` blocks of k × k. Eliminating the
blocks (the Schur complement, as in bundle adjustment) leaves one p × p system,

    (A − Σ Bᵢ Cᵢ⁻¹ Bᵢᵀ) δ_shared = −g_shared + Σ Bᵢ Cᵢ⁻¹ g_i,     δ_i = Cᵢ⁻¹ (−g_i − Bᵢᵀ δ_shared),

so a step costs O(m (k³ + p k²) + p³) instead of the O((p + m k)³) of a dense solve — for a 40-view
calibration that is the difference between milliseconds and seconds. The per-block Jacobians come from
``jax.jacfwd`` of the caller's residual function, vmapped over blocks; callers write only that function.

The parameters are pytrees: the shared ones a pytree of models (a camera, a projector and the pose
between them), each block one pytree with a leading axis ``m`` over the blocks (a batched pose). The
solver ravels them (``jax.flatten_util.ravel_pytree``, per block for the blocks) and does its algebra
on the flat vectors, so ``p`` and ``k`` count the elements of all leaves, in ravel order; the residual
function is called with the pytrees. Parts of the shared pytree that are never estimated (a camera's
skew, say) are split off with ``eqx.partition`` and passed as the problem's ``constants``, which are
combined back (``eqx.combine``) before every call.

The optimistix pieces: :class:`BlockDampedNewtonDescent` forms the blocks at each accepted point and
solves the damped system ``(JᵀJ + λ D) δ = −Jᵀr`` with Marquardt's scaling ``D = diag(JᵀJ)`` (which
makes the step invariant to the units of each parameter: focal lengths in pixels, rotations in radians);
:class:`BlockLevenbergMarquardt` pairs it with optimistix's classical trust region, which sets
``λ = λ₀/step_size``, and adds MINPACK's gradient test to optimistix's Cauchy termination.
:func:`solve_block_least_squares` runs ``optx.least_squares`` and returns a :class:`LeastSquaresResult`
with the covariance of the estimate. With a robust loss (:mod:`diffprocam.fit._robust`) the step is
iteratively reweighted least squares: ``JᵀWJ`` with ``W = ρ'(‖rᵢ‖²)`` and the exact gradient.

Fixed parameters are masked, not removed, so that one compiled solver serves every model variant: their
Jacobian columns are zeroed and their diagonal set to one, which makes their step exactly zero. The masks
are pytrees of the parameters' structure with a boolean per leaf (or per element), ravelled like them.
Padding blocks and padding observations (``block_mask``, ``point_mask``) let problems of different sizes
share a compiled solver. A Gaussian prior ``N(μ, σ²)`` on a shared parameter adds the residual ``(θ − μ)/σ``.
"""

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float, Int, PyTree, Scalar

from ._robust import AbstractLoss, TrivialLoss

Params = tuple[PyTree, PyTree]


def _ravel_point(y: Params):
    """Flat coordinates of ``y = (shared, blocks)``: ``shared (p,)``, ``blocks (m, k)``, and the maps
    back from a flat shared vector and from one flat block."""
    shared, blocks = y
    flat_shared, unravel_shared = jax.flatten_util.ravel_pytree(shared)
    _, unravel_block = jax.flatten_util.ravel_pytree(jax.tree_util.tree_map(lambda x: x[0], blocks))
    flat_blocks = jax.vmap(lambda block: jax.flatten_util.ravel_pytree(block)[0])(blocks)
    return flat_shared, flat_blocks, unravel_shared, unravel_block


def _unravel_point(y: Params, flat_shared: Float[Array, " p"], flat_blocks: Float[Array, "m k"]) -> Params:
    """Flat ``(shared (p,), blocks (m, k))`` back to pytrees shaped as ``y``."""
    _, _, unravel_shared, unravel_block = _ravel_point(y)
    return unravel_shared(flat_shared), jax.vmap(unravel_block)(flat_blocks)


@eqx.filter_custom_jvp
def _robust_residuals(loss, raw):
    return raw * loss.weight(jnp.sum(raw * raw, axis=-1))[:, None]


@_robust_residuals.def_jvp
def _robust_residuals_jvp(primals, tangents):
    loss, raw = primals
    _, t_raw = tangents
    out = _robust_residuals(loss, raw)
    if t_raw is None:
        return out, jnp.zeros_like(out)
    return out, t_raw * jnp.sqrt(loss.derivative(jnp.sum(raw * raw, axis=-1)))[:, None]


class BlockProblem(eqx.Module):
    """A least-squares problem whose residuals come in blocks that share some parameters.

    **Fields:**
    - ``residual_fn(shared, block, data) -> (n, d)``: the residuals of one block — ``n`` observations of
      dimension ``d`` (a corner's pixel error: ``d = 2``) — from the shared parameters (a pytree, with
      ``constants`` combined in), this block's parameters (a pytree, one slice of the blocks) and this
      block's slice of ``data``. Pass a module-level function: it is part of the compiled program's
      identity.
    - ``data``: a pytree of arrays with leading axis ``m`` (one slice per block).
    - ``point_mask``: ``(m, n)``, 1 for real observations and 0 for padding.
    - ``block_mask``: ``(m,)``, 1 for real blocks and 0 for padding blocks.
    - ``loss``: robust loss on each observation's squared norm (default: plain least squares).
    - ``shared_free``, ``block_free``: ``(p,)``, ``(k,)``; 1 where a parameter is estimated, 0 where it
      stays at its initial value (in ravel order; :func:`make_block_problem` ravels pytree masks).
    - ``prior_mean``, ``prior_inv_std``: ``(p,)`` Gaussian prior on the shared parameters; an inverse
      standard deviation of 0 means no prior.
    - ``constants``: the never-estimated part of the shared pytree (``eqx.partition``'s second half),
      or ``None`` when the shared parameters are the whole of it.
    """

    residual_fn: object
    data: PyTree
    point_mask: Float[Array, "m n"]
    block_mask: Float[Array, " m"]
    shared_free: Float[Array, " p"]
    block_free: Float[Array, " k"]
    prior_mean: Float[Array, " p"]
    prior_inv_std: Float[Array, " p"]
    loss: AbstractLoss = TrivialLoss()
    constants: PyTree = None

    def residual(self, shared, block, data):
        """``residual_fn`` with the constants combined into the shared parameters."""
        if self.constants is not None:
            shared = eqx.combine(shared, self.constants)
        return self.residual_fn(shared, block, data)

    def block_residuals(self, shared, block, data, point_mask, block_mask):
        """Robustly weighted, masked residuals of one block, flattened to ``(n·d,)``.

        The value is ``sqrt(ρ(s)/s)·r`` (so the squared norm is the robust cost) and the derivative the
        IRLS one, ``sqrt(ρ'(s))·∂r`` (a custom JVP), so that optimistix's trust region predicts the
        reduction with the same Hessian model as :func:`normal_equations`.
        """
        raw = self.residual(shared, block, data)
        return jnp.ravel(_robust_residuals(self.loss, raw) * (point_mask * block_mask)[:, None])

    def prior_residuals(self, shared: PyTree) -> Float[Array, " p"]:
        return (jax.flatten_util.ravel_pytree(shared)[0] - self.prior_mean) * self.prior_inv_std

    def residuals(self, y: Params, args=None):
        """All residuals as the pytree optimistix minimises: ``((m, n·d), (p,))``."""
        del args
        shared, blocks = y
        per_block = jax.vmap(self.block_residuals, in_axes=(None, 0, 0, 0, 0))(
            shared, blocks, self.data, self.point_mask, self.block_mask
        )
        return per_block, self.prior_residuals(shared)

    def observation_residuals(self, y: Params) -> Float[Array, "m n d"]:
        """Unweighted residuals of every observation, zero at padding."""
        shared, blocks = y
        raw = jax.vmap(self.residual, in_axes=(None, 0, 0))(shared, blocks, self.data)
        return raw * (self.point_mask * self.block_mask[:, None])[..., None]


class NormalEquations(eqx.Module):
    """The arrow-shaped ``JᵀJ`` and ``Jᵀr`` of a :class:`BlockProblem`, fixed parameters masked out.

    **Fields:** ``A`` ``(p, p)``; ``B`` ``(m, p, k)``; ``C`` ``(m, k, k)``; ``g_shared`` ``(p,)``;
    ``g_blocks`` ``(m, k)``.
    """

    A: Float[Array, "p p"]
    B: Float[Array, "m p k"]
    C: Float[Array, "m k k"]
    g_shared: Float[Array, " p"]
    g_blocks: Float[Array, "m k"]


def normal_equations(problem: BlockProblem, y: Params) -> NormalEquations:
    """Form the (IRLS-weighted) normal equations from per-block Jacobians (``jacfwd``, vmapped).

    With observation weights ``wᵢ = ρ'(‖rᵢ‖²)`` (1 without a robust loss, 0 at padding):
    ``JᵀJ = Σ wᵢ Jᵢᵀ Jᵢ`` and ``Jᵀr = Σ wᵢ Jᵢᵀ rᵢ``, the exact gradient of the robust cost.
    """
    shared, blocks, unravel_shared, unravel_block = _ravel_point(y)

    def flat_residual(shared, block, data):
        return problem.residual(unravel_shared(shared), unravel_block(block), data)

    jac_fn = jax.jacfwd(flat_residual, argnums=(0, 1))

    def one_block(block, data, point_mask, block_mask):
        raw = flat_residual(shared, block, data)
        J_s, J_b = jac_fn(shared, block, data)  # (n, d, p), (n, d, k)
        w = problem.loss.derivative(jnp.sum(raw * raw, axis=-1)) * point_mask * block_mask
        sqrt_w = jnp.sqrt(w)
        r = jnp.ravel(raw * sqrt_w[:, None])
        J_s = jnp.reshape(J_s * sqrt_w[:, None, None], (r.shape[0], -1))
        J_b = jnp.reshape(J_b * sqrt_w[:, None, None], (r.shape[0], -1))
        return J_s.T @ J_s, J_s.T @ J_b, J_b.T @ J_b, J_s.T @ r, J_b.T @ r

    AA, B, C, gs, gb = jax.vmap(one_block)(blocks, problem.data, problem.point_mask, problem.block_mask)
    prior = (shared - problem.prior_mean) * problem.prior_inv_std
    A = jnp.sum(AA, axis=0) + jnp.diag(problem.prior_inv_std**2)
    g_shared = jnp.sum(gs, axis=0) + problem.prior_inv_std * prior

    ms, mb = problem.shared_free, problem.block_free
    A = A * ms[:, None] * ms[None, :] + jnp.diag(1.0 - ms)
    B = B * ms[None, :, None] * mb[None, None, :]
    # Padding blocks have zero Jacobians; an identity keeps their (irrelevant) solve well posed.
    pad = 1.0 - problem.block_mask
    eye = jnp.eye(mb.shape[0], dtype=C.dtype)[None]
    C = C * mb[None, :, None] * mb[None, None, :] + jnp.diag(1.0 - mb)[None] + pad[:, None, None] * eye
    return NormalEquations(A, B, C, g_shared * ms, gb * mb[None, :])


def _schur_solve(eq: NormalEquations, A, C):
    """Solve ``[[A, B], [Bᵀ, C]] δ = −g`` by eliminating the blocks; also returns ``S`` and ``C⁻¹``."""
    k = C.shape[-1]
    if k:
        C_chol = jnp.linalg.cholesky(C)
        C_inv = jax.vmap(lambda L: jax.scipy.linalg.cho_solve((L, True), jnp.eye(k, dtype=L.dtype)))(C_chol)
        BC = jnp.einsum("mpk,mkl->mpl", eq.B, C_inv)  # Bᵢ Cᵢ⁻¹
        S = A - jnp.einsum("mpk,mqk->pq", BC, eq.B)
        rhs = -eq.g_shared + jnp.einsum("mpk,mk->p", BC, eq.g_blocks)
    else:
        C_inv = C
        S = A
        rhs = -eq.g_shared
    if S.shape[0]:
        S_chol = jnp.linalg.cholesky(S)
        d_shared = jax.scipy.linalg.cho_solve((S_chol, True), rhs)
    else:
        S_chol = S
        d_shared = rhs
    if k:
        d_blocks = jnp.einsum("mkl,ml->mk", C_inv, -eq.g_blocks - jnp.einsum("mpk,p->mk", eq.B, d_shared))
    else:
        d_blocks = eq.g_blocks
    return d_shared, d_blocks, S_chol, C_inv


def _damped_diagonal(H_diag):
    """Marquardt's scaling ``D = diag(JᵀJ)``, floored so that unobservable directions stay damped."""
    floor = 1e-12 * jnp.maximum(jnp.max(H_diag, initial=0.0), 1.0)
    return jnp.maximum(H_diag, floor)


class _BlockDescentState(eqx.Module):
    equations: NormalEquations
    y: Params  # the point the equations were formed at; the step takes its structure


class BlockDampedNewtonDescent(optx.AbstractDescent):
    """The Levenberg–Marquardt step of a :class:`BlockProblem`, solved by a Schur complement.

    ``query`` forms the block normal equations at each accepted point; ``step`` solves
    ``(JᵀJ + λ D) δ = −Jᵀr`` with ``λ = λ₀/step_size`` and ``D = diag(JᵀJ)`` (Marquardt). The trust
    region starts at ``step_size = 1``; ``λ₀ = 10⁻⁵`` makes the first step nearly Gauss–Newton, which a
    closed-form initial estimate deserves (on camera calibration it saves a third of the steps over
    the customary 10⁻³; a poor start costs a few rejected steps, each shrinking the region fourfold).
    """

    problem: BlockProblem
    lambda_0: float = 1e-5

    def init(self, y, f_info_struct):
        shared, blocks, _, _ = _ravel_point(y)
        p, (m, k) = shared.shape[0], blocks.shape
        dtype = shared.dtype
        zeros = NormalEquations(
            jnp.zeros((p, p), dtype),
            jnp.zeros((m, p, k), dtype),
            jnp.zeros((m, k, k), dtype),
            jnp.zeros((p,), dtype),
            jnp.zeros((m, k), dtype),
        )
        return _BlockDescentState(zeros, y)

    def query(self, y, f_info, state):
        del f_info, state
        return _BlockDescentState(normal_equations(self.problem, y), y)

    def step(self, step_size: Scalar, state: _BlockDescentState):
        eq = state.equations
        tiny = jnp.finfo(step_size.dtype).eps
        lam = self.lambda_0 * jnp.where(
            step_size > tiny, 1.0 / jnp.where(step_size > tiny, step_size, 1.0), 1 / tiny
        )
        A = eq.A + lam * jnp.diag(_damped_diagonal(jnp.diag(eq.A)))
        C_diag = jnp.diagonal(eq.C, axis1=-2, axis2=-1)
        C = eq.C + lam * jax.vmap(jnp.diag)(_damped_diagonal(C_diag))
        d_shared, d_blocks, _, _ = _schur_solve(eq, A, C)
        finite = jnp.all(jnp.isfinite(d_shared)) & jnp.all(jnp.isfinite(d_blocks))
        result = optx.RESULTS.where(finite, optx.RESULTS.successful, optx.RESULTS.nonfinite)
        d_shared = jnp.where(finite, d_shared, 0.0)
        d_blocks = jnp.where(finite, d_blocks, 0.0)
        return _unravel_point(state.y, d_shared, d_blocks), result


class BlockLevenbergMarquardt(optx.AbstractGaussNewton):
    """Levenberg–Marquardt on a :class:`BlockProblem`: :class:`BlockDampedNewtonDescent` + a trust region.

    **Arguments:** ``problem``; ``rtol``, ``atol``: optimistix's Cauchy termination (relative and absolute
    change of the parameters and the residuals between accepted steps); ``norm``: norm for that test;
    ``gtol``: MINPACK's gradient test, which also stops the solve when the cosine between the residual
    vector and every Jacobian column, ``|Jⱼᵀr| / (‖Jⱼ‖ ‖r‖)``, falls below ``gtol``; ``lambda_0``: see
    :class:`BlockDampedNewtonDescent`.

    The gradient test matters at the optimum: once the cost stops changing at rounding level, the
    trust region rejects every further step and shrinks, and the Cauchy test (evaluated on accepted
    steps only) would leave the solver spinning until ``max_steps``; the cosine is scale invariant and
    sits near machine precision there. The default ``gtol = 1e-8`` is SciPy's ``least_squares`` default.
    """

    rtol: float
    atol: float
    gtol: float
    norm: object
    descent: BlockDampedNewtonDescent
    search: optx.ClassicalTrustRegion
    verbose: object

    def __init__(
        self,
        problem: BlockProblem,
        rtol: float = 1e-10,
        atol: float = 1e-12,
        norm=optx.max_norm,
        lambda_0: float = 1e-5,
        gtol: float = 1e-8,
    ):
        self.rtol = rtol
        self.atol = atol
        self.gtol = gtol
        self.norm = norm
        self.descent = BlockDampedNewtonDescent(problem, lambda_0)
        self.search = optx.ClassicalTrustRegion()
        self.verbose = lambda **kwargs: None

    def terminate(self, fn, y, args, options, state, tags):
        done, result = super().terminate(fn, y, args, options, state, tags)
        eq = state.descent_state.equations
        g = jnp.concatenate([eq.g_shared, jnp.ravel(eq.g_blocks)])
        col_sq = jnp.concatenate([jnp.diag(eq.A), jnp.ravel(jnp.diagonal(eq.C, axis1=-2, axis2=-1))])
        r_sq = sum(jnp.sum(r**2) for r in jax.tree_util.tree_leaves(state.f_info.residual))
        cosine = jnp.max(jnp.abs(g) / jnp.sqrt(col_sq * r_sq + jnp.finfo(g.dtype).tiny), initial=0.0)
        stationary = (state.num_accepted_steps > 0) & (cosine < self.gtol)
        return done | stationary, result


class LeastSquaresResult(eqx.Module):
    """The outcome of :func:`solve_block_least_squares`.

    **Fields:**
    - ``shared``, ``blocks``: the estimate, pytrees shaped as the starting point.
    - ``converged``: True when the tolerance test was met (``result`` says why not otherwise).
    - ``result``: optimistix's ``RESULTS`` item; :attr:`reason` renders it.
    - ``iterations``: number of solver steps (accepted and rejected).
    - ``cost``: ``½ Σ ρ(‖rᵢ‖²)`` at the estimate (robust cost; plain SSE/2 without a loss).
    - ``rms``: ``sqrt(Σ‖rᵢ‖² / N)`` over the N real observations, unweighted (OpenCV's RMS).
    - ``block_rms`` ``(m,)``: the same per block (0 for padding).
    - ``residuals`` ``(m, n, d)``: unweighted residual of every observation (0 at padding).
    - ``sigma2``: residual variance ``Σ r² / (N·d − free parameters)``.
    - ``shared_cov`` ``(p, p)``: covariance ``σ² [(JᵀJ)⁻¹]_shared`` (0 for fixed parameters), rows and
      columns in the ravel order of ``shared``.
    - ``shared_std``, ``block_std``: standard deviations, pytrees shaped as ``shared`` and ``blocks``.
    """

    shared: PyTree
    blocks: PyTree
    converged: Bool[Array, ""]
    result: optx.RESULTS
    iterations: Int[Array, ""]
    cost: Float[Array, ""]
    rms: Float[Array, ""]
    block_rms: Float[Array, " m"]
    residuals: Float[Array, "m n d"]
    sigma2: Float[Array, ""]
    shared_cov: Float[Array, "p p"]
    shared_std: PyTree
    block_std: PyTree

    @property
    def reason(self) -> str:
        """Why the solver stopped, in words."""
        if bool(self.converged):
            return "converged: parameter and residual changes below tolerance"
        return optx.RESULTS[self.result] or "stopped"


def covariance(problem: BlockProblem, y: Params, sigma2, equations: NormalEquations | None = None):
    """Covariance of the estimate, ``σ² (JᵀJ)⁻¹``, from the Schur complement.

    The shared block is ``σ² S⁻¹`` with ``S = A − Σ Bᵢ Cᵢ⁻¹ Bᵢᵀ``; block i's own covariance is
    ``σ² (Cᵢ⁻¹ + Cᵢ⁻¹ Bᵢᵀ S⁻¹ Bᵢ Cᵢ⁻¹)``. Fixed parameters get zero variance. ``equations``: the normal
    equations at ``y`` if already formed (the solver's final state holds them).

    **Returns:** ``(shared_cov (p, p), block_var (m, k))``, in the ravel order of ``y``.
    """
    eq = normal_equations(problem, y) if equations is None else equations
    _, _, S_chol, C_inv = _schur_solve(eq, eq.A, eq.C)
    p, k = eq.A.shape[0], eq.C.shape[-1]
    if p:
        S_inv = jax.scipy.linalg.cho_solve((S_chol, True), jnp.eye(p, dtype=eq.A.dtype))
    else:
        S_inv = eq.A
    ms, mb = problem.shared_free, problem.block_free
    shared_cov = sigma2 * S_inv * ms[:, None] * ms[None, :]
    if k:
        CB = jnp.einsum("mkl,mpl->mkp", C_inv, eq.B)  # Cᵢ⁻¹ Bᵢᵀ
        block_var = jnp.diagonal(C_inv, axis1=-2, axis2=-1) + jnp.einsum("mkp,pq,mkq->mk", CB, S_inv, CB)
        block_var = sigma2 * block_var * mb[None, :] * problem.block_mask[:, None]
    else:
        block_var = jnp.zeros(eq.g_blocks.shape, eq.A.dtype)
    return shared_cov, block_var


def _as_float64(x):
    # JAX arrays (tracers included) stay JAX arrays; NumPy input goes to the jitted solver as is.
    return x.astype(jnp.float64) if isinstance(x, jax.Array) else np.asarray(x, dtype=np.float64)


class _FlatResidual(eqx.Module):
    """A problem's residuals as a function of the flat ``(p,)`` shared and ``(k,)`` block vectors."""

    residual: object  # BlockProblem.residual, bound
    unravel_shared: object
    unravel_block: object

    def __call__(self, shared, block, data):
        return self.residual(self.unravel_shared(shared), self.unravel_block(block), data)


@eqx.filter_jit
def _solve(problem: BlockProblem, y0: Params, rtol, atol, max_steps: int):
    # The solver iterates on the flat vectors, so that the trust region's arithmetic on y is one operation
    # per array, not one per leaf (a camera is a dozen scalars).
    shared0, blocks0, unravel_shared, unravel_block = _ravel_point(y0)
    residual_fn = _FlatResidual(problem.residual, unravel_shared, unravel_block)
    problem = eqx.tree_at(lambda pr: (pr.residual_fn, pr.constants), problem, (residual_fn, None),
                          is_leaf=lambda x: x is None)  # fmt: skip
    solver = BlockLevenbergMarquardt(problem, rtol=rtol, atol=atol)
    sol = optx.least_squares(problem.residuals, solver, (shared0, blocks0), max_steps=max_steps, throw=False)
    y = sol.value
    weighted, prior = problem.residuals(y)
    cost = 0.5 * (jnp.sum(weighted**2) + jnp.sum(prior**2))
    raw = problem.observation_residuals(y)
    valid = problem.point_mask * problem.block_mask[:, None]
    n_obs = jnp.sum(valid)
    sq = jnp.sum(raw**2, axis=-1)
    rms = jnp.sqrt(jnp.sum(sq) / n_obs)
    block_rms = jnp.sqrt(jnp.sum(sq, axis=1) / jnp.maximum(jnp.sum(valid, axis=1), 1.0))
    n_free = jnp.sum(problem.shared_free) + jnp.sum(problem.block_free) * jnp.sum(problem.block_mask)
    dof = n_obs * raw.shape[-1] - n_free
    sigma2 = jnp.sum(weighted**2) / jnp.maximum(dof, 1.0)
    # The descent state holds the normal equations at the last accepted point, which is sol.value.
    shared_cov, block_var = covariance(problem, y, sigma2, sol.state.descent_state.equations)
    shared, blocks = _unravel_point(y0, *y)
    shared_std, block_std = _unravel_point(y0, jnp.sqrt(jnp.diag(shared_cov)), jnp.sqrt(block_var))
    return LeastSquaresResult(
        shared=shared,
        blocks=blocks,
        converged=sol.result == optx.RESULTS.successful,
        result=sol.result,
        iterations=sol.stats["num_steps"],
        cost=cost,
        rms=rms,
        block_rms=block_rms,
        residuals=raw,
        sigma2=sigma2,
        shared_cov=shared_cov,
        shared_std=shared_std,
        block_std=block_std,
    )


def solve_block_least_squares(
    problem: BlockProblem,
    shared0: PyTree,
    blocks0: PyTree,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 100,
) -> LeastSquaresResult:
    """Minimise a :class:`BlockProblem` from ``(shared0, blocks0)`` with block Levenberg–Marquardt.

    **Arguments:** ``problem``; ``shared0`` (a pytree: a ``(p,)`` vector, or models) and ``blocks0`` (a
    pytree with leading axis ``m``: an ``(m, k)`` array, or batched poses): the starting point, with the
    structure of the problem's masks (fixed parameters keep these values); ``rtol``, ``atol``: termination tolerances; ``max_steps``: the most
    solver steps before giving up (``converged`` is then False).

    **Returns:** a :class:`LeastSquaresResult`. Jitted: problems with the same shapes, residual function
    and loss reuse one compiled program.
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "fitting needs float64: call jax.config.update('jax_enable_x64', True) before fitting"
        )
    y0 = jax.tree_util.tree_map(_as_float64, (shared0, blocks0))
    return _solve(problem, y0, np.float64(rtol), np.float64(atol), max_steps)


def _ravel_mask(mask: PyTree, shapes: list[tuple[int, ...]], name: str):
    """A mask pytree (a boolean or 0/1 per leaf, or per element) as a flat 0/1 vector in ravel order.

    ``shapes``: those of the parameters' leaves (of one block, for block masks). NumPy stays NumPy;
    JAX arrays (tracers included) make a JAX vector.
    """
    leaves = jax.tree_util.tree_leaves(mask)
    if len(leaves) != len(shapes):
        raise ValueError(
            f"{name}: expected a pytree shaped as the parameters ({len(shapes)} leaves), got {mask}"
        )
    xp = jnp if any(isinstance(leaf, jax.Array) for leaf in leaves) else np
    parts = [
        xp.ravel(xp.broadcast_to(xp.asarray(m, np.float64), shape))
        for m, shape in zip(leaves, shapes, strict=True)
    ]
    return xp.concatenate([xp.zeros(0), *parts])


def make_block_problem(
    residual_fn,
    data: PyTree,
    shared: PyTree,
    blocks: PyTree,
    *,
    point_mask=None,
    block_mask=None,
    shared_free: PyTree = None,
    block_free: PyTree = None,
    prior_mean=None,
    prior_std=None,
    loss: AbstractLoss | None = None,
    constants: PyTree = None,
) -> BlockProblem:
    """Build a :class:`BlockProblem` with defaults: everything free, no padding, no prior, plain loss.

    **Arguments:** ``residual_fn``, ``data``, ``loss``, ``constants``: as the fields of
    :class:`BlockProblem`; ``shared``, ``blocks``: the parameters' pytrees (the starting point, say; only
    their structure and shapes are read); ``shared_free``: a mask shaped as ``shared`` (a boolean per
    leaf, or an array of them per element); ``block_free``: one shaped as one block (``blocks`` without
    its leading axis); ``prior_mean``, ``prior_std``: ``(p,)`` in ravel order of ``shared``, ``inf``
    for "no prior" on a parameter; ``point_mask``, ``block_mask``: padding.

    ``point_mask`` defaults to the observation count of ``residual_fn`` on the first block (found by
    ``jax.eval_shape``). NumPy masks stay NumPy (the jitted solver takes them as inputs without an
    eager device copy each); JAX arrays, tracers included, stay JAX arrays, so problems can be built
    inside ``jit``/``vmap``.
    """
    m = jax.tree_util.tree_leaves(data)[0].shape[0]
    f64 = np.float64
    shared_shapes = [np.shape(x) for x in jax.tree_util.tree_leaves(shared)]
    block_shapes = [np.shape(x)[1:] for x in jax.tree_util.tree_leaves(blocks)]
    n_shared = sum(int(np.prod(shape)) for shape in shared_shapes)
    n_block = sum(int(np.prod(shape)) for shape in block_shapes)
    if point_mask is None:
        first = jax.tree_util.tree_map(lambda a: a[0], (blocks, data))
        full = shared if constants is None else eqx.combine(shared, constants)
        out = jax.eval_shape(residual_fn, full, *first)
        point_mask = np.ones((m, out.shape[0]), f64)
    ones = lambda n: np.ones(n, f64)  # noqa: E731
    if prior_std is None:
        prior_inv_std = np.zeros(n_shared, f64)
    else:
        prior_inv_std = 1.0 / _as_float64(prior_std)
    return BlockProblem(
        residual_fn=residual_fn,
        data=data,
        point_mask=_as_float64(point_mask),
        block_mask=ones(m) if block_mask is None else _as_float64(block_mask),
        shared_free=ones(n_shared)
        if shared_free is None
        else _ravel_mask(shared_free, shared_shapes, "shared_free"),
        block_free=ones(n_block)
        if block_free is None
        else _ravel_mask(block_free, block_shapes, "block_free"),
        prior_mean=np.zeros(n_shared, f64) if prior_mean is None else _as_float64(prior_mean),
        prior_inv_std=prior_inv_std,
        loss=TrivialLoss() if loss is None else loss,
        constants=constants,
    )


def dense_jacobian(problem: BlockProblem, y: Params) -> Float[Array, "N P"]:
    """The full Jacobian of :meth:`BlockProblem.residuals` as one matrix; columns in the solver's flat
    order: the ``p`` shared parameters, then block 0's ``k``, block 1's, …"""
    shared, blocks, _, _ = _ravel_point(y)
    p = shared.shape[0]

    def fn(v, _):
        point = _unravel_point(y, v[:p], v[p:].reshape(blocks.shape))
        return jax.flatten_util.ravel_pytree(problem.residuals(point))[0]

    return lx.JacobianLinearOperator(fn, jnp.concatenate([shared, jnp.ravel(blocks)])).as_matrix()
