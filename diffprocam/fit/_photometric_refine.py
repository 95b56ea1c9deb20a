"""Photometric refinement of a projector–camera calibration from RGB-D frames of known content.

Given frames ``k = 1 … K`` of a static scene — the content ``P_k`` the projector showed, the camera
image ``I_k`` it took meanwhile, its z-depth — and a forward image model that predicts the light
``L_k(x; θ)`` each camera pixel receives (``diffprocam.render.projector_light``: equation (1) there), the
calibration ``θ`` (projector intrinsics and ``T_projector_camera``; the camera's intrinsics when asked)
is refined by minimising

    E(θ, γ) = Σ_x ρ( min_{a_x, b_x} Σ_k (I_k(x) − a_x L_k(x; θ, γ) − b_x)² ).                      (2)

*The photometric nuisance is eliminated, not estimated* (variable projection, Golub & Pereyra 1973):
for fixed ``θ`` the per-pixel albedo-and-gain ``a_x`` and room light ``b_x`` are a linear least-squares
problem in two unknowns with the closed-form solution ``a = Σ_k L̃_k Ĩ_k / Σ_k L̃_k²`` (tildes: minus
the mean over frames) and ``b = Ī − a L̄``, so the residual of pixel ``x`` is the part of its temporal
intensity profile that an affine function of the predicted light cannot explain,

    r_x = Ĩ − a L̃      (K values per pixel, K − 2 degrees of freedom).                               (3)

Unknown albedo, ambient light and projector gain then cost nothing (no per-pixel parameters in the
solver, no initial guess for them), the projector's gamma ``γ`` stays one shared parameter, and the
residual is differentiated through the closed form by JAX, which gives the exact variable-projection
Jacobian (Golub–Pereyra's, not Kaufman's approximation). It needs content that varies over the frames at
every pixel: pixels whose predicted light barely changes carry no information and are masked.

*Levenberg–Marquardt and its covariance* are :func:`~diffprocam.fit.solve_block_least_squares` (the
block solver on optimistix) with the pixels as observations of dimension ``K`` and no per-block
parameters, a Cauchy loss on each pixel's ``‖r_x‖²`` (its scale from the median residual at the start of
each level) for the pixels the model does not describe: specular highlights, depth errors at edges, a
person walking through. The covariance ``σ² (JᵀWJ)⁻¹`` counts ``K − 2`` degrees of freedom per pixel
(equation (3)), so ``σ²`` is not underestimated by the eliminated nuisance.

*Coarse to fine.* A bump of a few degrees moves the projector image tens of pixels, far outside the
basin of a pixel-scale image comparison, so the fit runs on a pyramid: at factor ``f`` the camera images
are averaged over ``f × f`` blocks, each block is one observation at its centre with its mean depth, and
the content is blurred by the projector footprint of a block (a box of ``f`` camera pixels has standard
deviation ``f/√12``) on top of the lenses' defocus. Each level starts where the previous ended; the
finest level's covariance is the result's. Every level samples at most ``max_pixels`` observations
(padding the rest with zero weight), so one compiled solver serves all of them.

Visibility (which pixels the projector lights: inside its image and not shadowed) depends on the
calibration, so it is recomputed at the start of each level by the ``visibility`` callable the caller
passes (``diffprocam.render.projector_visibility``: the forward warp's z-buffer); it stays fixed
during a level's iterations.

This module composes the image model given to it (``light``, ``visibility``, ``blur``) with the solver
and knows nothing of how the model renders, so the rendering package stays independent of fitting.
"""

import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..models import Camera, ProcamRig, Projector, RigidTransform, so3_log
from ._lm import make_block_problem, solve_block_least_squares
from ._parameters import PoseParameters, parameter_names
from ._robust import CauchyLoss

_MIN_LIGHT_STD = 0.02  # light (0–1) varying less over the frames than this carries no information
_SATURATED = (1, 254)  # 8-bit grey levels at which the camera clips: the affine model does not hold
_MAX_DEPTH_SPREAD = 0.03  # relative depth range within a coarse block above which it straddles an edge


class PhotometricParameters(eqx.Module):
    """What the refinement estimates: the devices, the pose ``T_projector_camera`` and the projector's
    response exponent ``gamma``; its field names prefix :func:`photometric_parameter_names`."""

    camera: Camera
    projector: Projector
    T: PoseParameters
    gamma: Float[Array, ""]


@dataclasses.dataclass(frozen=True)
class PhotometricOptions:
    """How :func:`refine_photometric` runs.

    **Fields:** ``levels``: pyramid factors, coarse to fine (``(1,)``: no pyramid; default: powers of
    two from the largest that leaves ``min_coarse_pixels`` blocks down to 1); ``max_pixels``: observations per level (random pixels of the valid ones beyond it);
    ``max_steps``: LM steps per level; ``defocus_px``: σ of both lenses' defocus in projector pixels
    (the content's blur at the finest level); ``gamma``: the projector's response exponent to start from;
    ``free_camera``: refine the camera's ``fx, fy, cx, cy`` too; ``fix_gamma``: keep ``gamma``;
    ``min_coarse_pixels``: see ``levels``; ``robust_scale``: the Cauchy scale in multiples of the median per-pixel residual norm; ``rtol``,
    ``atol``: the solver's termination tolerances (relative and absolute change of parameters and
    residuals between accepted steps); ``seed``: the pixel sample's.
    """

    levels: tuple[int, ...] | None = None
    max_pixels: int = 32768
    max_steps: int = 15
    defocus_px: float = 1.5
    gamma: float = 2.2
    free_camera: bool = False
    fix_gamma: bool = False
    robust_scale: float = 3.0
    rtol: float = 1e-6
    atol: float = 1e-9
    seed: int = 0
    min_coarse_pixels: int = 4000

    def factors(self, size: tuple[int, int]) -> tuple[int, ...]:
        """The pyramid factors for a camera of ``size = (w, h)``."""
        if self.levels is not None:
            return tuple(int(f) for f in self.levels)
        f = 1
        while (size[0] // (2 * f)) * (size[1] // (2 * f)) >= self.min_coarse_pixels:
            f *= 2
        return tuple(2**k for k in range(int(np.log2(f)), -1, -1))


@dataclasses.dataclass(frozen=True)
class LevelReport:
    """One pyramid level: ``factor``; ``pixels`` observed; ``rms``: grey levels per frame, before and
    after; ``iterations``; ``converged``."""

    factor: int
    pixels: int
    rms_before: float
    rms_after: float
    iterations: int
    converged: bool


@dataclasses.dataclass(frozen=True)
class PhotometricRefinement:
    """The outcome of :func:`refine_photometric`.

    **Fields:** ``rig``: the refined :class:`~diffprocam.models.ProcamRig`; ``gamma``; ``rms``: residual
    of equation (3) per frame and pixel at the finest level, grey levels; ``sigma``: the noise σ it
    implies (``K − 2`` degrees of freedom per pixel); ``names``, ``cov``: the estimated parameters
    (:func:`photometric_parameter_names`) and their covariance; ``std``: ``{name: σ}``;
    ``levels``: a :class:`LevelReport` per level; ``pixels``: observations at the finest level.
    """

    rig: ProcamRig
    gamma: float
    rms: float
    sigma: float
    names: tuple[str, ...]
    cov: np.ndarray
    std: dict
    levels: tuple[LevelReport, ...]
    pixels: int


def _split(parameters: PhotometricParameters, options: "PhotometricOptions"):
    """``eqx.partition`` into the estimated part — the projector's ``fx, fy, cx, cy``, the pose, ``gamma``
    unless fixed, the camera's ``fx, fy, cx, cy`` when asked — and the constants (distortion, skew and
    whatever is not estimated). Only estimated parameters are differentiated: the Jacobian's cost grows
    with their number."""
    mask = jax.tree_util.tree_map(lambda _: False, parameters)
    intrinsics = lambda device: (device.fx, device.fy, device.cx, device.cy)  # noqa: E731
    mask = eqx.tree_at(lambda m: (*intrinsics(m.projector), m.T.rvec, m.T.t), mask, (True,) * 6)
    if not options.fix_gamma:
        mask = eqx.tree_at(lambda m: m.gamma, mask, True)
    if options.free_camera:
        mask = eqx.tree_at(lambda m: intrinsics(m.camera), mask, (True,) * 4)
    return eqx.partition(parameters, mask)


def photometric_parameter_names(options: "PhotometricOptions" = None) -> tuple[str, ...]:
    """Names of the estimated parameters in ravel order (``camera.fx`` …, ``projector.fx`` …, ``T.rx`` …,
    ``gamma``)."""
    dummy = PhotometricParameters(
        Camera(1.0, 1.0, 0.0, 0.0, 1, 1), Projector(1.0, 1.0, 0.0, 0.0, 1, 1),
        PoseParameters(np.zeros(3), np.zeros(3)), jnp.asarray(1.0),
    )  # fmt: skip
    return parameter_names(_split(dummy, options or PhotometricOptions())[0])


def eliminate_affine(light: Float[Array, "n K"], observed: Float[Array, "n K"]) -> Float[Array, "n K"]:
    """Equation (3): the residual of each pixel's best affine fit ``I ≈ a L + b`` over its ``K`` frames.

    ``a = Σ L̃ Ĩ / Σ L̃²`` with a floor on ``Σ L̃²`` (a pixel whose light does not vary keeps its
    centred intensity as residual, with zero derivative, instead of dividing by zero).
    """
    light_c = light - jnp.mean(light, axis=-1, keepdims=True)
    observed_c = observed - jnp.mean(observed, axis=-1, keepdims=True)
    energy = jnp.sum(light_c * light_c, axis=-1, keepdims=True)
    floor = jnp.asarray(light.shape[-1] * _MIN_LIGHT_STD**2 * 1e-2, light.dtype)
    a = jnp.sum(light_c * observed_c, axis=-1, keepdims=True) / jnp.maximum(energy, floor)
    return observed_c - a * light_c


class PhotometricData(eqx.Module):
    """One level's observations, with a leading block axis of 1. **Fields:** ``uv`` ``(1, n, 2)``: camera
    pixels (block centres); ``depth`` ``(1, n)``; ``observed`` ``(1, n, K)``: grey levels."""

    uv: Float[Array, "1 n 2"]
    depth: Float[Array, "1 n"]
    observed: Float[Array, "1 n K"]


class _Residual(eqx.Module):
    """Equation (3) for every observation of one block, from the shared parameters (the content frames
    among the constants). ``light`` is the image model's ``(rig, gamma, uv, depth, content) -> (light
    (K, n), projector_uv)``; static, so it is part of the compiled program's identity."""

    light: Callable = eqx.field(static=True)

    def __call__(self, shared, block, data):
        del block
        parameters, content = shared
        rig = ProcamRig(parameters.camera, parameters.projector, parameters.T.transform())
        light, _ = self.light(rig, parameters.gamma, data.uv, data.depth, content)
        return eliminate_affine(light.T, data.observed)


def _block_mean(image: np.ndarray, f: int) -> np.ndarray:
    h, w = image.shape[-2] // f * f, image.shape[-1] // f * f
    image = image[..., :h, :w]
    return image.reshape(*image.shape[:-2], h // f, f, w // f, f).mean(axis=(-3, -1))


def _block_all(mask: np.ndarray, f: int) -> np.ndarray:
    h, w = mask.shape[0] // f * f, mask.shape[1] // f * f
    return mask[:h, :w].reshape(h // f, f, w // f, f).all(axis=(1, 3))


@eqx.filter_jit
def _map_pixels(rig: ProcamRig, uv, depth):
    """Camera pixels + depth → projector pixels (compiled: eagerly, the undistortion would compile anew)."""
    return rig.projector_pixel_of_camera_point(rig.camera.unproject(uv, depth))


@eqx.filter_jit
def _call(function, *args):
    """``function(*args)`` compiled, ``function`` static (one program per image model and shapes)."""
    return function(*args)


def _footprint_px(rig: ProcamRig, depth: np.ndarray) -> float:
    """Projector pixels per camera pixel near the image centre at the median depth (the scale of a block)."""
    z = float(np.median(depth[depth > 0]))
    cam = rig.camera
    c = np.array([[cam.cx, cam.cy], [cam.cx + 1.0, cam.cy], [cam.cx, cam.cy + 1.0]])
    p = np.asarray(_map_pixels(rig, jnp.asarray(c), jnp.full(3, z)))
    e1, e2 = p[1] - p[0], p[2] - p[0]
    return float(np.sqrt(abs(e1[0] * e2[1] - e1[1] * e2[0])))


def _level_samples(rig, depth, camera, lit, f, max_pixels, rng):
    """Observations of level ``f``: ``(uv (n, 2), depth (n,), observed (n, K), index)`` of at most
    ``max_pixels`` valid blocks (all pixels with depth, lit and unsaturated; depth consistent)."""
    valid = lit & np.all((camera >= _SATURATED[0]) & (camera <= _SATURATED[1]), axis=0)
    safe = np.where(valid, depth, 0.0)
    ok = _block_all(valid, f)
    if f > 1:
        h, w = ok.shape
        d = safe[: h * f, : w * f].reshape(h, f, w, f)
        ok &= d.max(axis=(1, 3)) <= d.min(axis=(1, 3)) * (1 + _MAX_DEPTH_SPREAD)
    mean_depth = _block_mean(safe, f)
    observed = _block_mean(camera.astype(np.float64), f)
    vs, us = np.nonzero(ok)
    if len(us) > max_pixels:
        pick = np.sort(rng.choice(len(us), max_pixels, replace=False))
        us, vs = us[pick], vs[pick]
    uv = np.stack([(us + 0.5) * f - 0.5, (vs + 0.5) * f - 0.5], axis=-1)
    return uv, mean_depth[vs, us], observed[:, vs, us].T


def _pad(array: np.ndarray, n: int, fill: float) -> np.ndarray:
    pad = [(0, n - array.shape[0])] + [(0, 0)] * (array.ndim - 1)
    return np.pad(array, pad, constant_values=fill)


def _to_parameters(rig: ProcamRig, gamma: float) -> PhotometricParameters:
    T = rig.T_projector_camera
    pose = PoseParameters(
        np.asarray(so3_log(jnp.asarray(T.R, jnp.float64)), np.float64), np.asarray(T.t, np.float64)
    )

    def f64(d):
        return type(d)(d.fx, d.fy, d.cx, d.cy, d.width, d.height, dist=d.dist, skew=d.skew, dtype=jnp.float64)

    return PhotometricParameters(f64(rig.camera), f64(rig.projector), pose, jnp.asarray(gamma, jnp.float64))


def _to_rig(parameters: PhotometricParameters) -> ProcamRig:
    T = parameters.T.transform()
    return ProcamRig(parameters.camera, parameters.projector, RigidTransform(T.R, T.t))


def refine_photometric(
    rig: ProcamRig,
    content: np.ndarray,
    camera_images: np.ndarray,
    depth: np.ndarray,
    light: Callable,
    visibility: Callable,
    blur: Callable,
    options: PhotometricOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> PhotometricRefinement:
    """Refine ``rig`` by equation (2), coarse to fine (see the module docstring).

    **Arguments:** ``rig``: the starting calibration (float64 is used throughout); ``content``: the
    shown frames, uint8 ``(K, Hp, Wp)`` (or with 3 channels); ``camera_images``: the camera's grey
    images, ``(K, h, w)``; ``depth``: z-depth in metres of the (static) scene, ``(h, w)``, 0 = none;
    ``light``: the image model ``(rig, gamma, uv, depth, content) -> (light (K, n), projector_uv)``;
    ``visibility``: ``(rig, depth) -> lit (h, w)`` bool; ``blur``: ``(content, sigma_px) -> (K, Hp, Wp)``
    floats in [0, 1]; ``options``; ``progress``: called with a line per level.

    **Returns:** a :class:`PhotometricRefinement`. Needs float64 (``jax_enable_x64``).

    **Raises:** ``ValueError`` when no pixel of a level is observable (no lit, unsaturated pixel with
    depth whose light varies over the frames).
    """
    options = options or PhotometricOptions()
    camera_images = np.asarray(camera_images, np.float64)
    depth = np.asarray(depth, np.float64)
    rng = np.random.default_rng(options.seed)
    parameters = _to_parameters(rig, options.gamma)
    residual_fn = _Residual(light)
    footprint = _footprint_px(rig, depth)
    reports = []
    blocks = np.zeros((1, 0))
    n = options.max_pixels
    for f in options.factors(rig.camera.size):
        current = _to_rig(parameters)
        lit = np.asarray(visibility(current, depth.astype(np.float32)))
        uv, d, observed = _level_samples(current, depth, camera_images, lit, f, n, rng)
        sigma = (
            float(np.hypot(options.defocus_px, footprint * f / np.sqrt(12.0)))
            if f > 1
            else options.defocus_px
        )
        frames = jnp.asarray(blur(content, sigma), jnp.float64)
        count = len(uv)
        if count == 0:
            raise ValueError(
                f"level {f}: no camera pixel is lit by the projector, unsaturated and with depth"
            )
        data = PhotometricData(
            jnp.asarray(_pad(uv, n, 0.0)[None]), jnp.asarray(_pad(d, n, 1.0)[None]),
            jnp.asarray(_pad(observed, n, 0.0)[None]),
        )  # fmt: skip
        mask = np.zeros((1, n))
        mask[0, :count] = 1.0
        shared, constants = _split(parameters, options)
        # The informative pixels: the light at the current estimate varies over the frames.
        light_now, _ = _call(light, current, parameters.gamma, data.uv[0], data.depth[0], frames)
        mask[0] *= np.asarray(jnp.std(light_now, axis=0)) >= _MIN_LIGHT_STD
        if not mask.any():
            raise ValueError(f"level {f}: the shown content does not vary at any lit camera pixel")
        norms = np.linalg.norm(np.asarray(eliminate_affine(light_now.T, data.observed[0])), axis=-1)[
            mask[0] > 0
        ]
        K = observed.shape[1]
        rms_before = float(np.sqrt(np.mean(norms**2) / K))
        scale = options.robust_scale * float(np.median(norms))
        problem = make_block_problem(
            residual_fn, data, (shared, None), blocks, point_mask=mask, constants=(constants, frames),
            loss=CauchyLoss(jnp.asarray(max(scale, 1e-3))),
        )  # fmt: skip
        result = solve_block_least_squares(
            problem, (shared, None), blocks, max_steps=options.max_steps, rtol=options.rtol, atol=options.atol
        )
        parameters = eqx.combine(result.shared[0], constants)
        used = int(mask.sum())
        rms_after = float(result.rms) / np.sqrt(K)
        reports.append(LevelReport(f, used, float(rms_before), rms_after, int(result.iterations),
                                   bool(result.converged)))  # fmt: skip
        if progress is not None:
            progress(f"level 1/{f}: {used} pixels, rms {float(rms_before):.2f} -> {rms_after:.2f} grey levels, "
                     f"{int(result.iterations)} steps")  # fmt: skip
    names = photometric_parameter_names(options)
    n_free = len(names)
    # The solver's σ² counts K degrees of freedom per pixel; the eliminated a, b take two of them.
    dof_solver = max(used * K - n_free, 1)
    dof_true = max(used * (K - 2) - n_free, 1)
    cov = np.asarray(result.shared_cov) * dof_solver / dof_true
    sigma2 = float(result.sigma2) * dof_solver / dof_true
    std = {name: float(np.sqrt(max(cov[i, i], 0.0))) for i, name in enumerate(names)}
    return PhotometricRefinement(
        rig=_to_rig(parameters), gamma=float(parameters.gamma), rms=float(rms_after), sigma=float(np.sqrt(sigma2)),
        names=names, cov=cov, std=std, levels=tuple(reports), pixels=used,
    )  # fmt: skip
