"""Photometric refinement of a knocked projector, end to end on the simulator.

Run: ``.venv/bin/python -m experiments.photometric_refinement [--quick] [--out experiments]``. Writes
``photometric_refinement.md`` and the pictures ``photometric_refinement_error.png`` (the mapping error
over the camera image before and after) and ``photometric_refinement_residual.png`` (a camera image, the
model's prediction and the residual, with the stale and the refined calibration) to the output folder.
``--quick`` runs at half resolution with fewer repeats.

1. **Accuracy and time.** The 640×480 RGB-D camera and 1280×800 projector of
   :func:`~diffprocam.sim.photometric_rig` on :func:`~diffprocam.sim.table_scene`, four frames of 1/f-noise
   content; the projector knocked by 0.6–1° and 5–10 mm with its focal length 1 % off (three knocks).
   Mapping error (camera pixel + true depth → projector pixel, refined vs true rig, every lit pixel)
   before and after :func:`diffprocam.refine`, and the wall time.
2. **Coarse to fine.** The same solver with the pyramid and with the finest level only.
3. **Covariance.** Repeats with new camera noise from the true rig: the spread of the estimates against
   the predicted standard deviations, at the estimated σ and at the simulator's sensor noise.
"""

import argparse
import datetime
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import diffprocam  # noqa: E402
from diffprocam.fit import PhotometricOptions, eliminate_affine, refine_photometric  # noqa: E402
from diffprocam.models import ProcamRig, Projector  # noqa: E402
from diffprocam.pipelines import RefineFrame, static_depth  # noqa: E402
from diffprocam.render import (  # noqa: E402
    blurred_content,
    projector_light,
    projector_mapping_error,
    projector_visibility,
)
from diffprocam.sim import PhotometricScene, bump_projector, ordinary_content, photometric_rig, table_scene  # noqa: E402

KNOCKS = ((0.6, 0.005, 11), (0.8, 0.008, 3), (1.0, 0.010, 5))  # degrees, metres, seed


def stale_rig(rig, degrees, metres, seed):
    p = rig.projector
    projector = Projector(p.fx * 1.01, p.fy * 1.01, p.cx, p.cy, p.width, p.height, dist=p.dist)
    return ProcamRig(rig.camera, projector, bump_projector(rig.T_projector_camera, degrees, metres, seed))


def render(scene, geometry, content, seed):
    key = jax.random.PRNGKey(seed)
    frames = [scene.frame(geometry, c, jax.random.fold_in(key, k)) for k, c in enumerate(content)]
    return [RefineFrame(np.asarray(f.projector), np.asarray(f.camera), np.asarray(f.depth)) for f in frames]


def stats(error):
    return float(np.nanmean(error)), float(np.nanpercentile(error, 95))


def residual_images(rig, gamma, frames, lit, sigma):
    """Camera image 0, its prediction (per-pixel affine fit of the predicted light) and the residual."""
    depth = static_depth(frames)
    h, w = depth.shape
    ok = lit & (depth > 0)
    vs, us = np.nonzero(ok)
    uv = jnp.asarray(np.stack([us, vs], axis=-1).astype(np.float64))
    content = jnp.asarray(blurred_content(np.stack([f.projector for f in frames]), sigma))
    light, _ = jax.jit(projector_light)(rig, gamma, uv, jnp.asarray(depth[vs, us]), content)
    observed = np.stack([f.camera for f in frames]).astype(np.float64)[:, vs, us].T
    r = np.asarray(eliminate_affine(light.T, jnp.asarray(observed)))
    image = np.full((h, w), np.nan)
    predicted, residual = image.copy(), image.copy()
    residual[vs, us] = r[:, 0]
    predicted[vs, us] = observed[:, 0] - r[:, 0]
    image[...] = frames[0].camera
    return image, predicted, residual


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent)
    args = parser.parse_args()
    scale = 0.5 if args.quick else 1.0
    repeats = 6 if args.quick else 20
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rig = photometric_rig(scale)
    scene = PhotometricScene(table_scene(0), rig.camera)
    geometry = scene.geometry(rig)
    content = ordinary_content(rig.projector.size, 4, seed=1)
    frames = render(scene, geometry, content, seed=0)
    lit = projector_visibility(rig, scene.true_depth)
    lines = [
        "# Photometric refinement of a knocked projector",
        "",
        f"Run {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, `python -m experiments.photometric_refinement"
        f"{' --quick' if args.quick else ''}`, camera {rig.camera.width}x{rig.camera.height}, projector "
        f"{rig.projector.width}x{rig.projector.height}, 4 frames of 1/f-noise content on a table with five boxes "
        "(unknown albedo, room light 0.18, projector gamma 2.0, defocus 0.7 px camera + 1.0 px projector, noise "
        f"1.5 grey levels, Kinect depth noise). Machine: {os.cpu_count()} CPU cores shared with other jobs "
        f"(load average {os.getloadavg()[0]:.1f} at the start): times are what it gave.",
        "",
        "## 1. Accuracy and time",
        "",
        "| knock | focal | mapping error before: mean / p95 (px) | after: mean / p95 (px) | time (s) |",
        "|---|---|---|---|---|",
    ]
    shown = None
    for degrees, metres, seed in KNOCKS:
        stale = stale_rig(rig, degrees, metres, seed)
        start = time.perf_counter()
        refined = diffprocam.refine(stale, frames)
        seconds = time.perf_counter() - start
        before = projector_mapping_error(stale, rig, scene.true_depth, lit)
        after = projector_mapping_error(refined, rig, scene.true_depth, lit)
        (b_mean, b_p95), (a_mean, a_p95) = stats(before), stats(after)
        lines.append(f"| {degrees}°, {metres * 1000:.0f} mm | +1 % | {b_mean:.2f} / {b_p95:.2f} | {a_mean:.3f} / "
                     f"{a_p95:.3f} | {seconds:.1f} |")  # fmt: skip
        if shown is None:
            shown = (stale, refined, before, after)
            summary = refined.extra["photometric_refinement"]
    lines += [
        "",
        "Levels of the first refinement (factor, pixels, rms before → after in grey levels, steps):",
        "",
    ]
    lines += [f"- 1/{lv['factor']}: {lv['pixels']} pixels, {lv['rms_before']:.2f} → {lv['rms_after']:.2f}, "
              f"{lv['iterations']} steps" for lv in summary["levels"]]  # fmt: skip

    stale, refined, before, after = shown
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, error, title in ((axes[0], before, "stale"), (axes[1], after, "refined")):
        im = ax.imshow(error, cmap="magma")
        ax.set_title(f"mapping error, {title} (mean {np.nanmean(error):.3g} px)")
        ax.axis("off")
        fig.colorbar(im, ax=ax, fraction=0.035, label="projector px")
    fig.tight_layout()
    fig.savefig(out / "photometric_refinement_error.png", dpi=90)
    plt.close(fig)
    sigma = PhotometricOptions().defocus_px
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    for row, (calibration, gamma, name) in enumerate(
        ((stale, 2.2, "stale"), (refined, summary["gamma"], "refined"))
    ):
        image, predicted, residual = residual_images(calibration.rig if hasattr(calibration, "rig") else calibration,
                                                     gamma, frames, lit, sigma)  # fmt: skip
        for ax, picture, title, kw in (
            (axes[row, 0], image, "camera image (frame 0)", {"cmap": "gray", "vmin": 0, "vmax": 255}),
            (axes[row, 1], predicted, f"prediction, {name}", {"cmap": "gray", "vmin": 0, "vmax": 255}),
            (axes[row, 2], residual, f"residual, {name} (rms {np.sqrt(np.nanmean(residual**2)):.2f})",
             {"cmap": "RdBu", "vmin": -20, "vmax": 20}),
        ):  # fmt: skip
            ax.imshow(picture, **kw)
            ax.set_title(title)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "photometric_refinement_residual.png", dpi=80)
    plt.close(fig)
    lines += ["", "![mapping error](photometric_refinement_error.png)", "",
              "![residuals](photometric_refinement_residual.png)", ""]  # fmt: skip

    camera = np.stack([f.camera for f in frames]).astype(np.float64)
    depth = static_depth(frames)
    stale = stale_rig(rig, *KNOCKS[1])
    single = refine_photometric(stale, content, camera, depth, projector_light, projector_visibility, blurred_content,
                                PhotometricOptions(levels=(1,)))  # fmt: skip
    pyramid = refine_photometric(
        stale, content, camera, depth, projector_light, projector_visibility, blurred_content
    )
    lines += ["## 2. Coarse to fine", "", "| levels | mapping error mean / p95 (px) |", "|---|---|"]
    for name, result in ((f"{PhotometricOptions().factors(rig.camera.size)}", pyramid), ("(1,)", single)):
        mean, p95 = stats(projector_mapping_error(result.rig, rig, scene.true_depth, lit))
        lines.append(f"| {name} | {mean:.3f} / {p95:.3f} |")

    options = PhotometricOptions(levels=(1,), max_pixels=4096, max_steps=10)
    names = ("projector.fx", "projector.fy", "projector.cx", "projector.cy", "T.rx", "T.ry", "T.rz", "T.tx", "T.ty",
             "T.tz", "gamma")  # fmt: skip
    estimates, result = [], None
    for seed in range(repeats):
        noisy = np.stack([f.camera for f in render(scene, geometry, content, 100 + seed)]).astype(np.float64)
        result = refine_photometric(rig, content, noisy, depth, projector_light, projector_visibility,
                                    blurred_content, options)  # fmt: skip
        p, T = result.rig.projector, result.rig.T_projector_camera
        rvec = np.asarray(diffprocam.RigidTransform(T.R, T.t).rvec())
        estimates.append(
            [float(p.fx), float(p.fy), float(p.cx), float(p.cy), *rvec, *np.asarray(T.t), result.gamma]
        )
    spread = np.std(np.asarray(estimates), axis=0, ddof=1)
    noise = float(np.hypot(scene.model.noise_sigma, np.sqrt(1 / 12)))
    lines += ["", f"## 3. Covariance ({repeats} repeats of the camera noise, 4096 pixels, finest level)", "",
              f"Estimated σ {result.sigma:.2f} grey levels; the simulator's sensor noise with 8-bit rounding is "
              f"{noise:.2f} (the rest is model misfit, the same in every repeat).", "",
              "| parameter | Monte-Carlo std | predicted std | ratio | ratio at the sensor noise |", "|---|---|---|---|---|"]  # fmt: skip
    for name, s in zip(names, spread, strict=True):
        predicted = result.std[name]
        lines.append(f"| {name} | {s:.3g} | {predicted:.3g} | {s / predicted:.2f} | "
                     f"{s / (predicted * noise / result.sigma):.2f} |")  # fmt: skip
    (out / "photometric_refinement.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
