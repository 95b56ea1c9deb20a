"""Trifocal calibration accuracy: the paper's table and a noise sweep against the maximum-likelihood bound.

Run: ``.venv/bin/python -m experiments.trifocal_accuracy [--trials 100] [--out out/experiments/trifocal]``.
Writes ``table.md``, ``results.json`` and ``noise_sweep.png`` to the output folder; the committed
``experiments/trifocal_accuracy.md`` records one run.

1. **The paper's table** (Shen et al. 2013, §V-A: 20 points from a checkerboard projected onto planes,
   reprojection error 0.278 px for the linear solution, 0.068 px after Levenberg–Marquardt). Our rig is
   the paper's hardware in simulation (:func:`trifocal_scene.procam_rig_scene`: a 640×480 stereo webcam
   with a 6 cm baseline on a 1024×768 projector, points on four boards), with the pixel noise σ chosen so
   that the expected maximum-likelihood residual equals the paper's 0.068 px: σ = 0.068 / √(2(1 − 78/120)).
2. **Noise sweep** on the cube scene (:func:`trifocal_scene.cube_scene`: f = 2500 px, 1800×1200,
   1.4 m from a 40 cm cube, 20 points), σ = 0–3 px, of the linear, algebraic and Gold Standard fits.

The residual is ``rms_px``: per-point 2-D RMS over the three views, sqrt(Σ‖x̂ − x‖² / 3n). The ML bound:
with N = 6n coordinates each with noise σ and d = 18 + 3n fitted parameters (the tensor's 18 degrees of
freedom and 3 per point), E[Σ‖x̂ − x‖²] = σ²(N − d) to first order (H&Z §5.1.3, result 5.2), so per
2-D point E[rms_px²] = σ²(N − d)/(3n) = 2σ²(1 − d/N), i.e. rms_px ≈ σ·√(2(1 − (18 + 3n)/(6n))) — the
expected formula, which is per point (2-D) with σ per coordinate. Per coordinate it is σ·√(1 − d/N).
"""

import argparse
import json
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from diffprocam.fit._trifocal import TRIFOCAL_METHODS, fit_trifocal, trifocal_reprojection_residuals  # noqa: E402
from experiments.trifocal_scene import cube_scene, procam_rig_scene  # noqa: E402

PAPER = {"linear": 0.278, "gold": 0.068}
N_POINTS = 20
SIGMAS = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def ml_residual(sigma: float, n: int) -> float:
    """Expected per-point 2-D RMS of the maximum-likelihood fit: σ·√(2(1 − (18 + 3n)/(6n)))."""
    return sigma * np.sqrt(2.0 * (1.0 - (18 + 3 * n) / (6 * n)))


def run_trials(scene, sigma: float, trials: int, first_seed: int = 0) -> dict:
    rms = {m: [] for m in (*TRIFOCAL_METHODS, "true cameras")}
    for seed in range(first_seed, first_seed + trials):
        P, _, _, x = scene(n=N_POINTS, sigma=sigma, seed=seed)
        for method in TRIFOCAL_METHODS:
            rms[method].append(fit_trifocal(*x, method=method, robust=False).rms_px)
        residuals, _ = trifocal_reprojection_residuals(P, *x)
        rms["true cameras"].append(float(np.sqrt(np.mean(np.asarray(residuals) ** 2))))
    return {
        m: {"mean": float(np.mean(v)), "std": float(np.std(v)), "median": float(np.median(v))}
        for m, v in rms.items()
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/experiments/trifocal"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    sigma_paper = PAPER["gold"] / ml_residual(1.0, N_POINTS)
    paper_rig = run_trials(procam_rig_scene, sigma_paper, args.trials)
    # independent scenes and noise for every σ (seeds do not repeat across σ)
    sweep = {s: run_trials(cube_scene, s, args.trials, 1000 * (i + 1)) for i, s in enumerate(SIGMAS)}
    elapsed = time.perf_counter() - started

    lines = [
        f"## 1. The paper's table (20 points; ours: mean ± std over {args.trials} trials)",
        "",
        f"Matched noise: σ = {sigma_paper:.4f} px per coordinate, so that the expected ML residual is "
        f"{ml_residual(sigma_paper, N_POINTS):.3f} px.",
        "",
        "| fit | paper (one real calibration) | ours, simulated paper rig: mean ± std | median |",
        "|---|---|---|---|",
    ]
    for method, label in (
        ("linear", "linear"),
        ("algebraic", "algebraic (H&Z 16.2)"),
        ("gold", "Gold Standard LM"),
    ):
        paper = f"{PAPER[method]:.3f} px" if method in PAPER else "—"
        r = paper_rig[method]
        lines.append(f"| {label} | {paper} | {r['mean']:.3f} ± {r['std']:.3f} px | {r['median']:.3f} px |")
    r = paper_rig["true cameras"]
    lines.append(
        f"| true cameras (points re-fitted) | — | {r['mean']:.3f} ± {r['std']:.3f} px | {r['median']:.3f} px |"
    )
    lines.append(f"| ML bound σ·√(2(1 − (18+3n)/6n)) | — | {ml_residual(sigma_paper, N_POINTS):.3f} px | |")
    ratio = paper_rig["linear"]["mean"] / paper_rig["gold"]["mean"]
    lines += [
        "",
        f"Linear / Gold Standard: paper {PAPER['linear'] / PAPER['gold']:.2f}×, ours {ratio:.2f}×.",
        "",
        f"## 2. Noise sweep: cube scene, n = {N_POINTS}, mean rms_px over {args.trials} trials",
        "",
        "| σ (px) | linear | algebraic | Gold Standard | ML bound | Gold / ML | algebraic / ML | true cameras |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sigma, r in sweep.items():
        ml = ml_residual(sigma, N_POINTS)
        g, a = r["gold"]["mean"], r["algebraic"]["mean"]
        ratios = f"{g / ml:.3f} | {a / ml:.3f}" if sigma > 0 else "— | —"
        lines.append(
            f"| {sigma:.2f} | {r['linear']['mean']:.3f} | {a:.3f} | {g:.3f} | {ml:.3f} | {ratios} "
            f"| {r['true cameras']['mean']:.3f} |"
        )
    lines += ["", f"Wall time {elapsed:.0f} s (one CPU core, float64, jit compiled once per point count)."]
    table = "\n".join(lines) + "\n"
    (args.out / "table.md").write_text(table)
    results = {
        "sigma_paper": sigma_paper,
        "paper": PAPER,
        "paper_rig": paper_rig,
        "sweep": {str(s): r for s, r in sweep.items()},
        "trials": args.trials,
        "n": N_POINTS,
    }
    (args.out / "results.json").write_text(json.dumps(results, indent=2))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sigmas = np.asarray(SIGMAS)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for method, style in (("linear", "o-"), ("algebraic", "s-"), ("gold", "^-"), ("true cameras", "x:")):
        ax.plot(sigmas, [sweep[s][method]["mean"] for s in SIGMAS], style, label=method)
    ax.plot(sigmas, [ml_residual(s, N_POINTS) for s in SIGMAS], "k--", label="ML bound σ√(2(1−(18+3n)/6n))")
    ax.set_xlabel("pixel noise σ per coordinate (px)")
    ax.set_ylabel("rms_px: per-point 2-D RMS over 3 views (px)")
    ax.set_title(f"Trifocal fits, n = {N_POINTS} points, {args.trials} trials per σ")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "noise_sweep.png", dpi=120)
    print(table)
    print(f"wrote {args.out / 'table.md'}, {args.out / 'results.json'}, {args.out / 'noise_sweep.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
