"""Trifocal calibration accuracy: the paper's table and a noise sweep against the maximum-likelihood bound.

Run: ``.venv/bin/python -m experiments.trifocal_accuracy [--trials 100 | --quick] [--out experiments]``.
Writes ``trifocal_accuracy.md`` and two PNGs to the output folder.

1. **The paper's table** (Shen et al. 2013, §V-A: 20 points from a checkerboard projected onto planes,
   reprojection error 0.278 px for the linear solution, 0.068 px after Levenberg–Marquardt). Our rig is
   the paper's hardware in simulation (:func:`trifocal_scene.procam_rig_scene`: a 640×480 stereo webcam
   with a 6 cm baseline on a 1024×768 projector, points on four boards), with the pixel noise σ chosen so
   that the expected maximum-likelihood residual equals the paper's 0.068 px: σ = 0.068 / √(2(1 − 78/120)).
2. **The linear solution's residual**, which the paper's table gives and this rig does not reproduce:
   on the paper's rig widened (the cameras' offsets from the projector scaled 1–4×), and as the error of
   the linear tensor's point transfer into the projector (:func:`diffprocam.models.transfer_point`)
   instead of a reprojection through cameras built from it.
3. **Noise sweep** on the cube scene (:func:`trifocal_scene.cube_scene`: f = 2500 px, 1800×1200,
   1.4 m from a 40 cm cube, 20 points), σ = 0–3 px, of the linear, algebraic and Gold Standard fits.

The residual is ``rms_px``: per-point 2-D RMS over the three views, sqrt(Σ‖x̂ − x‖² / 3n). The ML bound:
with N = 6n coordinates each with noise σ and d = 18 + 3n fitted parameters (the tensor's 18 degrees of
freedom and 3 per point), E[Σ‖x̂ − x‖²] = σ²(N − d) to first order (H&Z §5.1.3, result 5.2), so per
2-D point E[rms_px²] = σ²(N − d)/(3n) = 2σ²(1 − d/N), i.e. rms_px ≈ σ·√(2(1 − (18 + 3n)/(6n))) — the
expected formula, which is per point (2-D) with σ per coordinate. Per coordinate it is σ·√(1 − d/N).
"""

import argparse
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from diffprocam.fit._trifocal import TRIFOCAL_METHODS, fit_trifocal, trifocal_reprojection_residuals  # noqa: E402
from diffprocam.models import transfer_point  # noqa: E402
from experiments.trifocal_scene import (  # noqa: E402
    RIG_SIZES,
    board_points,
    cube_scene,
    procam_rig,
    procam_rig_scene,
    project,
)

ROOT = pathlib.Path(__file__).resolve().parent.parent

PAPER = {"linear": 0.278, "gold": 0.068}
N_POINTS = 20
SIGMAS = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
BASELINE_FACTORS = (1.0, 2.0, 3.0, 4.0)


def ml_residual(sigma: float, n: int) -> float:
    """Expected per-point 2-D RMS of the maximum-likelihood fit: σ·√(2(1 − (18 + 3n)/(6n)))."""
    return sigma * np.sqrt(2.0 * (1.0 - (18 + 3 * n) / (6 * n)))


def wider_rig_scene(factor: float):
    """:func:`trifocal_scene.procam_rig_scene` with the two cameras' centres ``factor`` times farther from
    the projector (same orientations, same boards): ``factor = 1`` is the paper's rig."""
    K, Rt = procam_rig()
    R, t = Rt[..., :3], Rt[..., 3]
    centres = -np.einsum("vba,vb->va", R, t) * factor
    Rt = np.concatenate([R, -np.einsum("vab,vb->va", R, centres)[..., None]], axis=2)
    P = np.einsum("vab,vbc->vac", K, Rt)

    def scene(n: int, sigma: float, seed: int):
        rng = np.random.default_rng(seed)
        X = board_points(n, rng, K, Rt, RIG_SIZES)
        x_true = project(P, X)
        return P, X, x_true, x_true + sigma * rng.standard_normal(x_true.shape)

    return scene


def run_trials(scene, sigma: float, trials: int, first_seed: int = 0) -> dict:
    """Mean, std and median over ``trials`` scenes of each method's ``rms_px``, the true cameras' residual,
    and (``"transfer <method>"``) the RMS error of the fitted tensor's point transfer of the noisy view-1
    and view-2 pixels into view 3 against its noisy pixels."""
    rms = {m: [] for m in (*TRIFOCAL_METHODS, "true cameras", "transfer linear", "transfer gold")}
    for seed in range(first_seed, first_seed + trials):
        P, _, _, x = scene(n=N_POINTS, sigma=sigma, seed=seed)
        for method in TRIFOCAL_METHODS:
            fit = fit_trifocal(*x, method=method, robust=False)
            rms[method].append(fit.rms_px)
            if method in ("linear", "gold"):
                x3, valid = (np.asarray(a) for a in transfer_point(fit.T, x[0], x[1]))
                rms[f"transfer {method}"].append(
                    float(np.sqrt(np.mean(np.sum((x3 - x[2])[valid] ** 2, axis=1))))
                )
        residuals, _ = trifocal_reprojection_residuals(P, *x)
        rms["true cameras"].append(float(np.sqrt(np.mean(np.asarray(residuals) ** 2))))
    return {
        m: {"mean": float(np.mean(v)), "std": float(np.std(v)), "median": float(np.median(v))}
        for m, v in rms.items()
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="10 trials (CI)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    trials = 10 if args.quick else args.trials
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    sigma_paper = PAPER["gold"] / ml_residual(1.0, N_POINTS)
    wider = {f: run_trials(wider_rig_scene(f), sigma_paper, trials) for f in BASELINE_FACTORS}
    paper_rig = wider[1.0]
    small = run_trials(procam_rig_scene, sigma_paper / 8, trials)
    # independent scenes and noise for every σ (seeds do not repeat across σ)
    sweep = {s: run_trials(cube_scene, s, trials, 1000 * (i + 1)) for i, s in enumerate(SIGMAS)}
    elapsed = time.perf_counter() - started

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sigmas = np.asarray(SIGMAS)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    for method, style in (("linear", "o-"), ("algebraic", "s-"), ("gold", "^-"), ("true cameras", "x:")):
        ax.plot(sigmas, [sweep[s][method]["mean"] for s in SIGMAS], style, label=method)
    ax.plot(sigmas, [ml_residual(s, N_POINTS) for s in SIGMAS], "k--", label="ML bound σ√(2(1−(18+3n)/6n))")
    ax.set_xlabel("pixel noise σ per coordinate (px)")
    ax.set_ylabel("rms_px: per-point 2-D RMS over 3 views (px)")
    ax.set_title(f"Trifocal fits on the cube scene, n = {N_POINTS}, {trials} trials per σ")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(args.out / "trifocal_accuracy_noise_sweep.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    factors = np.asarray(BASELINE_FACTORS)
    for method, style in (("linear", "o-"), ("gold", "^-"), ("transfer linear", "s--")):
        ax.plot(
            6 * factors,
            [wider[f][method]["median"] for f in BASELINE_FACTORS],
            style,
            label=f"{method}, median",
        )
    ax.axhline(PAPER["linear"], color="C0", lw=0.8, ls=":", label="paper, linear (0.278 px)")
    ax.axhline(PAPER["gold"], color="C1", lw=0.8, ls=":", label="paper, Gold Standard (0.068 px)")
    ax.set_xlabel("stereo baseline (cm); the cameras' offset from the projector scales with it")
    ax.set_ylabel("px")
    ax.set_yscale("log")
    ax.set_title(f"The paper's rig widened, σ = {sigma_paper:.3f} px, {trials} trials")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    fig.savefig(args.out / "trifocal_accuracy_linear.png", dpi=100)
    plt.close(fig)

    row = lambda r: f"{r['mean']:.3f} ± {r['std']:.3f} px | {r['median']:.3f} px"  # noqa: E731
    ratio = paper_rig["linear"]["median"] / paper_rig["gold"]["median"]
    widest = wider[BASELINE_FACTORS[-1]]
    lines = ["# Trifocal calibration accuracy", "",
             f"Recorded run of `python -m experiments.trifocal_accuracy{' --quick' if args.quick else f' --trials {trials}'}` "
             f"(shared 2-core CPU under load from other jobs, float64, {elapsed:.0f} s). Method: the script's docstring.", "",
             "**Residual.** `rms_px` is the per-point 2-D RMS reprojection error over the three views, "
             "sqrt(Σ‖x̂ − x‖² / 3n), with the 3-D points re-estimated optimally for each method's cameras (for the "
             "linear tensor, the cameras of H&Z §15.1.3; \"true cameras\" re-fits only the points).", "",
             "**The maximum-likelihood bound.** n triplets give N = 6n coordinates, each with noise σ; the Gold "
             "Standard fits d = 18 + 3n parameters. To first order E[Σ‖x̂ − x‖²] = σ²(N − d) (H&Z result 5.2), so "
             "per 2-D image point rms_px ≈ σ·√(2(1 − (18 + 3n)/(6n))); the true cameras fit only the 3n points: σ.", "",
             f"## 1. The paper's table (Shen et al. 2013, §V-A: 20 points; ours: {trials} trials)", "",
             f"Matched noise: σ = {sigma_paper:.4f} px per coordinate, so that the expected ML residual is "
             f"{ml_residual(sigma_paper, N_POINTS):.3f} px.", "",
             "| fit | paper (one real calibration) | ours, simulated paper rig: mean ± std | median |", "|---|---|---|---|",
             f"| linear | {PAPER['linear']:.3f} px | {row(paper_rig['linear'])} |",
             f"| algebraic (H&Z 16.2) | — | {row(paper_rig['algebraic'])} |",
             f"| Gold Standard LM | {PAPER['gold']:.3f} px | {row(paper_rig['gold'])} |",
             f"| true cameras (points re-fitted) | — | {row(paper_rig['true cameras'])} |",
             f"| ML bound | — | {ml_residual(sigma_paper, N_POINTS):.3f} px | |", "",
             f"Linear / Gold Standard: paper {PAPER['linear'] / PAPER['gold']:.2f}×, ours {ratio:.1f}× (medians).", "",
             "The Gold Standard reproduces the paper's 0.068 px. The linear solution's 0.278 px does not "
             "reproduce on this rig; section 2 measures the difference.", "",
             "## 2. The linear solution's 0.278 px, measured", "",
             "The linear tensor (H&Z 16.1) ignores the tensor's internal constraints; its residual depends on "
             "how well the epipoles, read off the unconstrained tensor to build cameras, are determined, i.e. "
             "on the rig's geometry and the noise. The paper gives its rig only as \"the stereo camera rigidly "
             "attached on top of the projector\" (a Minoru webcam, 6 cm baseline). The simulated rig widened (the "
             "cameras' offsets from the projector scaled together, same boards and noise):", "",
             "| stereo baseline | linear: median (mean) | Gold Standard: median | linear / Gold | linear tensor's "
             "point transfer into the projector: median |", "|---|---|---|---|---|",
             *[f"| {6 * f:.0f} cm | {r['linear']['median']:.3f} ({r['linear']['mean']:.3f}) px | {r['gold']['median']:.3f} px | "
               f"{r['linear']['median'] / r['gold']['median']:.1f}× | {r['transfer linear']['median']:.3f} px |"
               for f, r in wider.items()],
             "", "![the linear solution on wider rigs](trifocal_accuracy_linear.png)", "",
             f"- **Geometry.** On the paper's 6 cm rig the linear residual is {paper_rig['linear']['median']:.2f} px "
             f"(median; mean {paper_rig['linear']['mean']:.2f} px, a long tail), {ratio:.0f}× the Gold Standard; on "
             f"the rig widened to {6 * BASELINE_FACTORS[-1]:.0f} cm it is {widest['linear']['median']:.2f} px "
             f"({widest['linear']['median'] / widest['gold']['median']:.0f}×), while the Gold Standard stays at the ML "
             "bound. No rig of this family gives the paper's 4.1×; the cube scene's 15° views give "
             f"{sweep[1.0]['linear']['mean'] / sweep[1.0]['gold']['mean']:.1f}× (section 3).",
             f"- **Noise.** At σ/8 ({sigma_paper / 8:.4f} px) the linear residual on the paper's rig is still "
             f"{small['linear']['median']:.3f} px (median), {small['linear']['median'] / small['gold']['median']:.0f}× the "
             f"Gold Standard: it shrinks by {paper_rig['linear']['median'] / small['linear']['median']:.1f}× for 8× less "
             "noise, so on this geometry the cameras built from the unconstrained tensor carry an error that is not a "
             "small-noise perturbation (the epipoles, read off a tensor that violates its constraints, are "
             "ill-determined when the three centres are a few centimetres apart at a metre).",
             f"- **The measure.** Transferring each noisy (left, right) pair into the projector with the tensor "
             f"(point–line–point, no cameras, `transfer_point`) gives {paper_rig['transfer linear']['median']:.3f} px "
             f"median for the linear tensor, of the order of the paper's 0.278 px, but "
             f"{paper_rig['transfer gold']['median']:.3f} px for the Gold Standard's too: a transfer error does not "
             "separate the two fits, so it does not produce the paper's 0.278 → 0.068 px either.",
             "- **So**: the paper's Gold Standard figure, which is the ML residual and fixes the noise level, is "
             "reproduced; its linear figure is not, by any of rig geometry, noise level or error measure tried here. "
             "It comes from one real calibration (\"in a typical experiment\") whose linear-solution error the paper "
             "does not define, and whose rig it gives only as a stereo webcam on top of the projector.", "",
             f"## 3. Noise sweep: cube scene, n = {N_POINTS}, mean rms_px over {trials} trials", "",
             "| σ (px) | linear | algebraic | Gold Standard | ML bound | Gold / ML | algebraic / ML | true cameras |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for sigma, r in sweep.items():
        ml = ml_residual(sigma, N_POINTS)
        g, a = r["gold"]["mean"], r["algebraic"]["mean"]
        ratios = f"{g / ml:.3f} | {a / ml:.3f}" if sigma > 0 else "— | —"
        lines.append(
            f"| {sigma:.2f} | {r['linear']['mean']:.3f} | {a:.3f} | {g:.3f} | {ml:.3f} | {ratios} "
            f"| {r['true cameras']['mean']:.3f} |"
        )
    lines += ["", "![noise sweep](trifocal_accuracy_noise_sweep.png)", "",
              "The Gold Standard sits on the ML bound at every σ and below the residual of the true cameras, as an "
              "ML estimate with 18 more free parameters must; the algebraic fit is a little above it, the linear "
              "one further. All residuals scale linearly with σ: the fits are in their small-noise regime."]  # fmt: skip
    (args.out / "trifocal_accuracy.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
