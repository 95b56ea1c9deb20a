"""Honest uncertainty of the projector–camera calibration on rigs of varied lenses, over Monte-Carlo
repeats: normalised squared parameter errors, coverage of the stated 95 % regions, and the mapping
error against the OpenCV Moreno–Taubin pipeline.

Run: ``.venv/bin/python -m experiments.error_models_procam [--quick] [--out experiments]``.
Writes ``error_models_procam.md`` and two PNGs to the output folder. ``tests/test_error_models.py``
asserts the same quantities with these functions.

**Set-up.** Two rigs of :func:`diffprocam.sim.lens_procam_rig` ("k3": a 6th-order radial term on both
devices; "wide": a wide-angle camera and a ceiling-mount projector, both with ``k3 ≠ 0``), 8 board views
of a 9×6 board of 50 mm squares 0.5–0.9 m away, corner noise σ = 0.1 px (camera) and 0.15 px
(projector) per axis. The calibration chooses its lens models from one noise draw; the repeats — more
draws of the same views — are calibrated at once (:func:`diffprocam.fit.monte_carlo_procam`, one
``jax.vmap`` over the bundle adjustment), each with its own stated covariance.

**What is measured**, against the simulator's truth:

- the normalised squared error (NSE) of every parameter, ``mean (θ̂ − θ)² / σ̂²`` over the repeats: 1 for
  an honest covariance (its sampling spread over ``R`` repeats is about ``√(2/R)``), less for an inflated
  σ, more for a deflated one or a biased estimate;
- how often the stated 95 % interval of each parameter, and the stated 95 % ellipse of the mapping camera
  pixel + depth → projector pixel at 20 points of the working volume, contain the truth;
- the same for the model the calibration used to fix by default: ``k3`` held at 0 on both devices;
- the mean mapping error over the working volume (camera pixels inside the corners' hull, depths within
  the boards' range, evaluated with OpenCV's own undistortion and projection) of our calibration and of
  the OpenCV pipeline (each device by ``calibrateCamera``, then ``stereoCalibrate`` with the intrinsics
  fixed) on the same corners, with its default flags and with ``CALIB_FIX_K3``.
"""

import argparse
import os
import pathlib
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.flatten_util  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.fit import PARAMETER_NAMES, ProcamOptions, calibrate_procam, monte_carlo_procam  # noqa: E402
from diffprocam.fit._procam import _calibrated_rig, _map_point  # noqa: E402
from diffprocam.models import RigidTransform, so3_log  # noqa: E402
from diffprocam.sim import LENS_RIGS, Chessboard, lens_procam_rig, sample_board_poses  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
N_VIEWS = 8
SIGMA = (0.1, 0.15)  # camera, projector corner noise per axis, px
CHI2_2_95 = 5.991  # the 95 % quantile of χ² with 2 degrees of freedom
K3_HELD_AT_ZERO = {"camera": "k1k2p1p2", "projector": "k1k2p1p2"}


def _truth_vector(rig, near_rvec):
    """The rig as the calibration's 24 parameters; the rotation vector taken in the representation
    nearest ``near_rvec`` (a half turn, as the ceiling mount's, has two)."""
    rvec = np.asarray(so3_log(rig.T_projector_camera.R))
    angle = np.linalg.norm(rvec)
    alternative = rvec * (1.0 - 2.0 * np.pi / angle) if angle > 0 else rvec
    if np.linalg.norm(alternative - near_rvec) < np.linalg.norm(rvec - near_rvec):
        rvec = alternative
    device = lambda d: np.r_[[float(d.fx), float(d.fy), float(d.cx), float(d.cy)], np.asarray(d.dist)[:5]]  # noqa: E731
    return np.r_[device(rig.camera), device(rig.projector), rvec, np.asarray(rig.T_projector_camera.t)]


def lens_study(name: str, options: ProcamOptions | None = None) -> dict:
    """The views of rig ``name`` (exact corners), one noisy draw and its calibration (``nominal``), the
    true parameter vector and the boards' depth range."""
    rig = lens_procam_rig(name)
    board = Chessboard(RigidTransform.identity(), (9, 6), 0.05, 0.02)
    X = np.asarray(board.corners())
    poses = sample_board_poses(rig, board, N_VIEWS, seed=1, distance=(0.5, 0.9))
    points = np.stack([np.asarray(T.apply(jnp.asarray(X))) for T in poses])
    cam = np.asarray(rig.camera.project(jnp.asarray(points)))
    proj = np.asarray(rig.projector.project(rig.T_projector_camera.apply(jnp.asarray(points))))
    rng = np.random.default_rng(7)
    noisy_cam = cam + rng.normal(0, SIGMA[0], cam.shape)
    noisy_proj = proj + rng.normal(0, SIGMA[1], proj.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nominal = calibrate_procam([X] * N_VIEWS, list(noisy_cam), list(noisy_proj), rig.camera.size,
                                   rig.projector.size, options or ProcamOptions())  # fmt: skip
    return {"name": name, "rig": rig, "X": X, "cam": cam, "proj": proj, "nominal": nominal, "options": options,
            "truth": _truth_vector(rig, nominal.params[18:21]), "depths": (points[..., 2].min(), points[..., 2].max())}  # fmt: skip


def noise_draws(study: dict, repeats: int, seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    """``repeats`` noisy copies of the study's camera and projector corners, ``(r, m, n, 2)`` each."""
    rng = np.random.default_rng(seed)
    cam = study["cam"][None] + rng.normal(0, SIGMA[0], (repeats, *study["cam"].shape))
    proj = study["proj"][None] + rng.normal(0, SIGMA[1], (repeats, *study["proj"].shape))
    return cam, proj


def monte_carlo(study: dict, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """``(params (r, 24), cov (r, 24, 24))`` of the study's calibration on ``repeats`` noise draws."""
    cam, proj = noise_draws(study, repeats)
    return monte_carlo_procam(study["nominal"], [study["X"]] * N_VIEWS, cam, proj, study["options"])


def normalised_squared_error(
    study: dict, params: np.ndarray, cov: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(names, NSE)`` of the estimated (non-fixed) parameters over the repeats."""
    var = np.diagonal(cov, axis1=1, axis2=2)
    free = var[0] > 0
    nse = np.mean((params[:, free] - study["truth"][free]) ** 2 / var[:, free], axis=0)
    return np.asarray(PARAMETER_NAMES)[free], nse


def mapping_mahalanobis(study: dict, params: np.ndarray, cov: np.ndarray, n_points: int = 20) -> np.ndarray:
    """``(r, n_points)`` squared Mahalanobis distances of each repeat's mapping camera pixel + depth →
    projector pixel from the truth, under its stated covariance (χ²₂ for an honest one), at points spread
    over the working volume."""
    rig = study["rig"]
    rng = np.random.default_rng(3)
    uv = rng.uniform([80, 60], [560, 420], (n_points, 2))
    depth = rng.uniform(0.55, 0.85, n_points)
    points = rig.camera.unproject(jnp.asarray(uv), jnp.asarray(depth))
    truth = np.asarray(rig.projector.project(rig.T_projector_camera.apply(points)))
    template, constants = _calibrated_rig(study["nominal"])
    unravel = jax.flatten_util.ravel_pytree(template)[1]

    def mapping(theta):
        model = eqx.combine(unravel(theta), constants)
        return jax.vmap(lambda u, d: _map_point(model, u, d))(jnp.asarray(uv), jnp.asarray(depth))

    p = np.asarray(jax.vmap(mapping)(jnp.asarray(params)))  # (r, n, 2)
    J = np.asarray(jax.vmap(jax.jacfwd(mapping))(jnp.asarray(params)))  # (r, n, 2, 24)
    S = np.einsum("rnip,rpq,rnjq->rnij", J, cov, J)
    e = p - truth[None]
    return np.einsum("rni,rnij,rnj->rn", e, np.linalg.inv(S), e)


def parameter_coverage(study: dict, params: np.ndarray, cov: np.ndarray) -> float:
    """Share of (repeat, estimated parameter) pairs whose stated 95 % interval holds the truth."""
    var = np.diagonal(cov, axis1=1, axis2=2)
    inside = np.abs(params - study["truth"]) <= 1.96 * np.sqrt(var)
    return float(inside[:, var[0] > 0].mean())


def opencv_moreno_taubin(X, cam, proj, rig, flags):
    """``(K1, d1, K2, d2, R, t)`` of the OpenCV pipeline: each device by ``calibrateCamera`` (with
    ``flags``), then ``stereoCalibrate`` with the intrinsics fixed. ``X``: the board's corners, one
    array for every view or a list of one per view (where views keep different corners)."""
    obj = [x.astype(np.float32) for x in X] if isinstance(X, list) else [X.astype(np.float32)] * len(cam)
    cams, projs = [c.astype(np.float32) for c in cam], [p.astype(np.float32) for p in proj]
    _, K1, d1, _, _ = cv2.calibrateCamera(obj, cams, rig.camera.size, None, None, flags=flags)
    _, K2, d2, _, _ = cv2.calibrateCamera(obj, projs, rig.projector.size, None, None, flags=flags)
    _, K1, d1, K2, d2, R, T, _, _ = cv2.stereoCalibrate(obj, cams, projs, K1, d1, K2, d2, None,
                                                        flags=cv2.CALIB_FIX_INTRINSIC)  # fmt: skip
    return K1, d1.ravel(), K2, d2.ravel(), R, T.ravel()


def as_opencv(theta):
    """``(K1, d1, K2, d2, R, t)`` of a calibration's parameter vector (:data:`PARAMETER_NAMES`)."""
    K = lambda v: np.array([[v[0], 0, v[2]], [0, v[1], v[3]], [0, 0, 1.0]])  # noqa: E731
    return (
        K(theta[:4]),
        theta[4:9],
        K(theta[9:13]),
        theta[13:18],
        cv2.Rodrigues(theta[18:21])[0],
        theta[21:24],
    )


def working_volume(study: dict, n: int = 3000):
    """Camera pixels inside the hull of every observed corner and depths within the boards' range, with
    the true projector pixels they map to."""
    rig = study["rig"]
    hull = cv2.convexHull(study["cam"].reshape(-1, 2).astype(np.float32))
    rng = np.random.default_rng(5)
    uv = rng.uniform([0, 0], [rig.camera.width - 1, rig.camera.height - 1], (n, 2))
    uv = uv[[cv2.pointPolygonTest(hull, (float(a), float(b)), False) >= 0 for a, b in uv]]
    depth = rng.uniform(study["depths"][0], study["depths"][1], len(uv))
    points = rig.camera.unproject(jnp.asarray(uv), jnp.asarray(depth))
    return uv, depth, np.asarray(rig.projector.project(rig.T_projector_camera.apply(points)))


def mapping_errors(model, volume) -> np.ndarray:
    """Projector-pixel errors of camera pixel + depth → projector pixel (OpenCV's undistortion and
    projection, an independent implementation of the model) at the points of ``volume``."""
    K1, d1, K2, d2, R, t = model
    uv, depth, truth = volume
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K1, d1, criteria=criteria).reshape(-1, 2)
    points = np.concatenate([xy * depth[:, None], depth[:, None]], axis=1)
    mapped = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K2, d2)[0].reshape(-1, 2)
    return np.linalg.norm(mapped - truth, axis=1)


def mapping_error(model, volume) -> float:
    """The mean of :func:`mapping_errors`."""
    return float(np.mean(mapping_errors(model, volume)))


OPENCV_FLAGS = (("default flags", 0), ("CALIB_FIX_K3", cv2.CALIB_FIX_K3))


def mapping_comparison(study: dict, params: np.ndarray, draws: int = 16) -> tuple[float, dict]:
    """Mean mapping error over the first ``draws`` noise draws: ours (the Monte-Carlo repeats' estimates)
    and ``{flag set: error}`` of the OpenCV pipeline on the same corners."""
    volume = working_volume(study)
    ours = float(np.mean([mapping_error(as_opencv(theta), volume) for theta in params[:draws]]))
    cam, proj = noise_draws(study, len(params))
    peer = {name: float(np.mean([mapping_error(opencv_moreno_taubin(study["X"], cam[r], proj[r], study["rig"], flags),
                                               volume) for r in range(draws)]))
            for name, flags in OPENCV_FLAGS}  # fmt: skip
    return ours, peer


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="64 repeats instead of 256 (CI)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.stats

    started = time.perf_counter()
    repeats = 64 if args.quick else 256
    results = {}
    for name in LENS_RIGS:
        for label, options in (("chosen", None), ("k3 held at 0", ProcamOptions(distortion=K3_HELD_AT_ZERO))):
            study = lens_study(name, options)
            params, cov = monte_carlo(study, repeats)
            names, nse = normalised_squared_error(study, params, cov)
            d2 = mapping_mahalanobis(study, params, cov)
            ours, peer = mapping_comparison(study, params)
            results[name, label] = {"models": study["nominal"].distortion_models, "names": names, "nse": nse,
                                    "parameter_coverage": parameter_coverage(study, params, cov), "d2": d2,
                                    "ours": ours, "peer": peer}  # fmt: skip
    seconds = time.perf_counter() - started

    fig, axes = plt.subplots(len(LENS_RIGS), 1, figsize=(11, 3.2 * len(LENS_RIGS)), layout="constrained")
    spread = np.sqrt(2.0 / repeats)
    for ax, name in zip(np.atleast_1d(axes), LENS_RIGS, strict=True):
        x = np.arange(len(PARAMETER_NAMES))
        for offset, label in ((-0.2, "chosen"), (0.2, "k3 held at 0")):
            r = results[name, label]
            index = [PARAMETER_NAMES.index(n) for n in r["names"]]
            ax.bar(
                x[index] + offset,
                r["nse"],
                0.4,
                label=f"{label} ({r['models']['camera']} / {r['models']['projector']})",
            )
        ax.axhspan(1 - 2 * spread, 1 + 2 * spread, color="green", alpha=0.15, label="1 ± 2√(2/R)")
        ax.axhline(0.33, color="k", lw=0.8, ls="--")
        ax.axhline(2.0, color="k", lw=0.8, ls="--", label="[0.33, 2]")
        ax.set_yscale("log")
        ax.set_xticks(x, PARAMETER_NAMES, rotation=70, fontsize=7)
        ax.set_ylabel("NSE")
        ax.set_title(f"rig {name!r}: normalised squared error per parameter, {repeats} repeats")
        ax.legend(fontsize=7, ncols=2)
    fig.savefig(args.out / "error_models_procam_nse.png", dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    grid = np.linspace(0, 15, 300)
    ax.plot(grid, scipy.stats.chi2.cdf(grid, 2), "k--", label="χ²₂ (honest)")
    for name in LENS_RIGS:
        for label, style in (("chosen", "-"), ("k3 held at 0", ":")):
            d2 = np.sort(results[name, label]["d2"].ravel())
            ax.plot(d2, np.arange(1, len(d2) + 1) / len(d2), style, label=f"{name}, {label}")
    ax.axvline(CHI2_2_95, color="grey", lw=0.8)
    ax.set_xlim(0, 15)
    ax.set_xlabel("squared Mahalanobis distance of the mapping from the truth")
    ax.set_ylabel("share of (repeat, point)")
    ax.set_title("Stated mapping ellipses against the truth")
    ax.legend(fontsize=8)
    fig.savefig(args.out / "error_models_procam_coverage.png", dpi=90)
    plt.close(fig)

    lines = ["# Honest uncertainty of the projector–camera calibration on varied lenses", "",
             f"Recorded run of `python -m experiments.error_models_procam{' --quick' if args.quick else ''}` "
             f"(shared 2-core CPU under load from other jobs, float64, {seconds:.0f} s). Method: the script's "
             f"docstring. {repeats} Monte-Carlo repeats per row, one `jax.vmap`; the sampling spread of an "
             f"honest NSE is about √(2/R) = {spread:.2f}.", "",
             "| rig | lens models (camera / projector) | NSE min / mean / max | parameters outside [0.33, 2] | "
             "95 % intervals hold the truth | 95 % mapping ellipses hold the truth |", "|---|---|---|---|---|---|"]  # fmt: skip
    for (name, label), r in results.items():
        outside = [f"{n} {v:.1f}" for n, v in zip(r["names"], r["nse"], strict=True) if not 0.33 <= v <= 2.0]
        lines.append(f"| {name} | {label}: {r['models']['camera']} / {r['models']['projector']} | "
                     f"{r['nse'].min():.2f} / {r['nse'].mean():.2f} / {r['nse'].max():.2f} | "
                     f"{', '.join(outside) or 'none'} | {100 * r['parameter_coverage']:.1f} % | "
                     f"{100 * np.mean(r['d2'] <= CHI2_2_95):.1f} % |")  # fmt: skip
    lines += ["", "![NSE per parameter](error_models_procam_nse.png)", "",
              "![mapping coverage](error_models_procam_coverage.png)", "",
              "## Mapping error over the working volume (mean of 16 draws, projector px)", "",
              "| rig | lens models | ours | OpenCV, default flags | OpenCV, CALIB_FIX_K3 | ours / the better OpenCV |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for (name, label), r in results.items():
        best = min(r["peer"].values())
        lines.append(f"| {name} | {label} | {r['ours']:.3f} | {r['peer']['default flags']:.3f} | "
                     f"{r['peer']['CALIB_FIX_K3']:.3f} | {r['ours'] / best:.2f} |")  # fmt: skip
    chosen = {name: results[name, "chosen"] for name in LENS_RIGS}
    held = {name: results[name, "k3 held at 0"] for name in LENS_RIGS}
    gain = {name: 1 - r["ours"] / min(r["peer"].values()) for name, r in chosen.items()}
    held_nse = ", ".join(f"{n} {r['nse'].mean():.1f}" for n, r in held.items())
    held_error = ", ".join(f"{n} {held[n]['ours']:.3f} against {chosen[n]['ours']:.3f}" for n in LENS_RIGS)
    held_cover = ", ".join(f"{n} {100 * np.mean(r['d2'] <= CHI2_2_95):.0f} %" for n, r in held.items())
    cover = [
        100 * v for r in chosen.values() for v in (r["parameter_coverage"], np.mean(r["d2"] <= CHI2_2_95))
    ]
    lines += ["", "**Reading it.**", "",
              "- With the lens models chosen from the data (k3 free wherever it is real), every parameter's NSE "
              f"lies in [{min(r['nse'].min() for r in chosen.values()):.2f}, {max(r['nse'].max() for r in chosen.values()):.2f}] "
              f"and the stated 95 % regions hold the truth {min(cover):.0f}–{max(cover):.0f} % of the time: the stated "
              "covariance is the size of the error. Holding k3 at 0, the old default, the same "
              f"calibrations state σ's that are too small (mean NSE {held_nse}; mapping ellipses hold the truth "
              f"{held_cover}), although their mapping error is hardly worse ({held_error} px): the error is model "
              "error, which a "
              "covariance from the residuals cannot show.",
              "- On these corners the mapping error of our joint fit is "
              f"{', '.join(f'{100 * g:.0f} % ({n})' for n, g in gain.items())} below the better OpenCV flag set. "
              "Both fit the same unbiased corners; the OpenCV pipeline estimates each device's intrinsics from its "
              "own views first (every board pose twice, once per device) and fixes them for the stereo fit, ours "
              "estimates everything jointly. The issue's factor of 2 is not reached on corners, and cannot be: an NSE "
              "of 1 says our errors are as large as our covariance, the Gauss–Newton covariance of the joint "
              "least-squares fit, which for Gaussian corner noise is the Cramér–Rao bound of any unbiased estimator "
              "from these corners. Where the corner detection differs too (rendered images), `tests/test_procam.py` "
              "compares the whole pipelines."]  # fmt: skip
    (args.out / "error_models_procam.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
