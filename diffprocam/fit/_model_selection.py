"""Which distortion terms a calibration estimates, chosen per device from the data.

A lens model with too few terms biases every parameter and makes the covariance a lie (the error is
then model error, which no covariance from the residuals can show); one with too many fits noise and
inflates the uncertainty of the mapping. Which terms a device needs depends on its lens, so the
procam calibration (:func:`diffprocam.fit.calibrate_procam`) fits the richest model of the family
(``k1, k2, p1, p2, k3`` on both devices), and then scores every nested candidate of
:data:`DISTORTION_MODELS` per device by an information criterion, without refitting each one.

**The Wald approximation.** Near the optimum the cost is quadratic in the parameters, so holding a set
``S`` of the full model's parameters at zero raises the minimum of the noise-normalised cost
``χ² = Σ (rᵢ/σᵢ)²`` by

    Δχ²(S) ≈ θ_Sᵀ (Σ_SS)⁻¹ θ_S,

with ``θ_S`` the full fit's estimate of those parameters and ``Σ_SS`` their block of its covariance
(the other parameters, board poses included, re-adjust: that is what the marginal covariance block
accounts for). This is the Wald statistic, exact for a linear model and first-order accurate for a
nonlinear one; every candidate's score then costs one small solve. The chosen model is refitted
exactly (warm-started), and its exact ``Δχ²`` is reported next to the approximation.

**The criteria.** With ``k`` distortion terms free and ``N`` scalar residuals, Akaike's
``AIC = Δχ² + 2k`` (the default: asymptotically equivalent to leave-one-out cross-validation, i.e. it
picks the model that best predicts new views) or Schwarz's ``BIC = Δχ² + k ln N`` (consistent: it picks
the true model as ``N → ∞``, at the price of dropping weak terms on small data). The combination of
one model per device with the smallest score wins, among the admissible ones.

**Admissibility: honest σ before parsimony.** A term the data cannot see (a real ``k3`` on boards that
never reach the image corners) has a small Wald statistic, so the criterion drops it; but if it is
correlated with the kept terms (``k3`` with ``k2``: ρ ≈ 0.95), holding it at zero shrinks their σ by
``1/sqrt(1 − ρ²)`` and shifts them by ``ρ/sqrt(1 − ρ²)`` times the term's true value in units of its σ:
a stated σ three times too small, bought by the assumption alone. So a candidate is admissible only
if no kept parameter's σ shrinks by more than :data:`MAX_SIGMA_INFLATION` (1.25, i.e. ρ ≤ 0.6: a bias of
at most 0.75 σ per σ of the dropped term's true value). Terms nearly independent of the rest — the
tangential pair of a centred lens, all of a distortion-free one's — can still be dropped; correlated
radial terms stay free, with the σ the data support.

The 8-term rational model (OpenCV's ``CALIB_RATIONAL_MODEL``, radial factor
``(1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)``) is not in the procam family. A board must
lie inside both devices' images, so the views cover the camera only as far as the projector's frustum
reaches; over that range of ``r²`` a cubic over a cubic has more coefficients than the radial curve has
shape, and the numerator's and the denominator's terms trade off along directions the residuals cannot
see. Even for a simulated 112° fisheye camera, whose curve no polynomial follows, the correlation
matrix of the rational fit's parameters has eigenvalues near 10⁻¹⁰ on such views, and its coefficients
wander to tens at the same residual: the fit reaches a lower cost but carries no usable covariance, and
an honest σ is what this module selects for.
Camera-only calibration, whose boards reach the image corners, offers it (``--rational``), and a camera
calibrated so is held fixed in a procam calibration with all eight coefficients (``--camera``).
"""

import dataclasses
import itertools

import numpy as np

DISTORTION_MODELS = {
    "none": (False, False, False, False, False),
    "k1": (True, False, False, False, False),
    "k1k2": (True, True, False, False, False),
    "k1k2k3": (True, True, False, False, True),
    "k1k2p1p2": (True, True, True, True, False),
    "k1k2p1p2k3": (True, True, True, True, True),
}
"""Per model name, which of ``(k1, k2, p1, p2, k3)`` it estimates (the others stay at zero)."""

FULL_MODEL = "k1k2p1p2k3"
CRITERIA = ("aic", "bic")
MAX_SIGMA_INFLATION = 1.25
"""A candidate may hold terms at zero only if no kept parameter's σ in the full model exceeds its σ
with those terms fixed by more than this factor (the module docstring's admissibility)."""
_DIST = ("k1", "k2", "p1", "p2", "k3")


def check_distortion_model(name: str, what: str = "distortion model") -> str:
    """``name`` if it is a model of :data:`DISTORTION_MODELS`, else a ``ValueError`` listing them."""
    if name not in DISTORTION_MODELS:
        raise ValueError(f"{what}: expected one of {', '.join(DISTORTION_MODELS)}, got {name!r}")
    return name


@dataclasses.dataclass(frozen=True)
class ModelSelection:
    """The evidence for the distortion models a calibration chose.

    **Fields:**
    - ``criterion``: ``"aic"`` or ``"bic"``; ``n_residuals``: ``N``, scalar residuals of the fit.
    - ``chosen``: ``{device: model name}``.
    - ``candidates``: per device, a list of ``{"model", "terms", "delta_chi2", "sigma_inflation",
      "admissible", "score", "delta_score"}`` over its candidates, the other devices at their chosen
      models (``terms``: distortion terms free in the combination; ``delta_chi2``: the Wald
      approximation of the cost increase over the full model; ``sigma_inflation``: the largest ratio
      of a kept parameter's σ in the full model to its σ in the candidate; ``delta_score``: over the
      best admissible combination).
    - ``delta_chi2_refit``: the exact cost increase of the chosen combination, from its refit
      (``None`` until it is refitted, and 0 when the full model itself is chosen).
    """

    criterion: str
    n_residuals: int
    chosen: dict
    candidates: dict
    delta_chi2_refit: float | None = None

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    def lines(self) -> list[str]:
        """The evidence in plain text, one line per device."""
        out = []
        for device, rows in self.candidates.items():
            ranked = sorted(rows, key=lambda row: row["score"])
            shown = ", ".join(f"{row['model']} Δ{self.criterion.upper()} {row['delta_score']:.1f}"
                              + ("" if row["admissible"] else f" (σ ×{row['sigma_inflation']:.1f} too small)")
                              for row in ranked)  # fmt: skip
            out.append(f"{device} distortion: {self.chosen[device]} ({self.criterion.upper()}; {shown})")
        return out


def _wald(theta: np.ndarray, cov: np.ndarray, held: np.ndarray) -> tuple[float, float]:
    """``(Δχ², inflation)``: the Wald statistic of holding ``held`` at zero, and the largest ratio of a
    kept parameter's σ in the full model to its σ with ``held`` fixed (conditional covariance
    ``Σ_KK − Σ_KS Σ_SS⁻¹ Σ_SK``)."""
    if not held.any():
        return 0.0, 1.0
    block = cov[np.ix_(held, held)]
    value = theta[held]
    delta = float(value @ np.linalg.lstsq(block, value, rcond=None)[0])
    kept = ~held & (np.diag(cov) > 0)
    cross = cov[np.ix_(kept, held)]
    conditional = np.diag(cov)[kept] - np.einsum(
        "ks,ks->k", cross, np.linalg.lstsq(block, cross.T, rcond=None)[0].T
    )
    ratio = np.sqrt(np.diag(cov)[kept] / np.maximum(conditional, 1e-300 + 1e-12 * np.diag(cov)[kept]))
    return delta, float(ratio.max(initial=1.0))


def select_distortion(
    params: np.ndarray,
    cov: np.ndarray,
    names: tuple[str, ...],
    devices: tuple[str, ...],
    n_residuals: int,
    criterion: str = "aic",
    max_inflation: float = MAX_SIGMA_INFLATION,
) -> ModelSelection:
    """Score every combination of :data:`DISTORTION_MODELS`, one per device in ``devices``, against the
    full fit ``(params, cov)`` (the module docstring's Wald approximation and criteria).

    **Arguments:** ``params`` ``(p,)`` and ``cov`` ``(p, p)``: the full model's estimate and covariance,
    named by ``names`` (``"camera.k1"`` …), the distortion terms of each selected device free there;
    ``devices``: the name prefixes to select for (``("camera", "projector")``, or ``("projector",)``
    when the camera is fixed); ``n_residuals``: ``N``; ``criterion``: ``"aic"`` or ``"bic"``;
    ``max_inflation``: the admissibility bound of the module docstring.
    """
    if criterion not in CRITERIA:
        raise ValueError(
            f"model selection criterion: expected one of {', '.join(CRITERIA)}, got {criterion!r}"
        )
    params, cov = np.asarray(params, float), np.asarray(cov, float)
    index = {device: [names.index(f"{device}.{term}") for term in _DIST] for device in devices}
    penalty = 2.0 if criterion == "aic" else float(np.log(n_residuals))
    scores = {}
    for combination in itertools.product(DISTORTION_MODELS, repeat=len(devices)):
        held = np.zeros(len(names), bool)
        for device, model in zip(devices, combination, strict=True):
            held[np.asarray(index[device])[~np.asarray(DISTORTION_MODELS[model])]] = True
        delta, inflation = _wald(params, cov, held)
        terms = sum(sum(DISTORTION_MODELS[model]) for model in combination)
        score = delta + penalty * terms if inflation <= max_inflation else np.inf
        scores[combination] = (delta, terms, score, inflation)
    best = min(scores, key=lambda c: scores[c][2])
    chosen = dict(zip(devices, best, strict=True))
    candidates = {}
    for d, device in enumerate(devices):
        rows = []
        for model in DISTORTION_MODELS:
            combination = best[:d] + (model,) + best[d + 1 :]
            delta, terms, score, inflation = scores[combination]
            rows.append({"model": model, "terms": terms, "delta_chi2": delta, "sigma_inflation": inflation,
                         "admissible": bool(np.isfinite(score)), "score": float(delta + penalty * terms),
                         "delta_score": float(delta + penalty * terms - scores[best][2])})  # fmt: skip
        candidates[device] = rows
    return ModelSelection(criterion, int(n_residuals), chosen, candidates)
