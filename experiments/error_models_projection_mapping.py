"""The projection-mapping report's Fig. 3 (39 points, direct matrix vs affine) and Monte-Carlo sweeps of
the depth-camera → projector error models.

Run: ``.venv/bin/python -m experiments.error_models_projection_mapping [--quick] [--out experiments]``.
Writes ``error_models_projection_mapping.md`` and two PNGs to the output folder.

**The report's experiment** (``realtime_projection_mapping_report``, §5.1, Fig. 3): a Kinect and a
projector, the direct matrix ``M`` (3×4, camera pixel × depth → projector pixel, its §4.3.2) fitted by
DLT to calibration correspondences, against an affine camera-pixel → projector-pixel map that ignores
depth; both scored by the projector-space error at 39 human-annotated correspondences. Here: the
simulator's Kinect-v2-like depth camera (its lens distortion included: the report maps raw depth
pixels) with a 1280×800 projector (:func:`diffprocam.sim.default_rgbd_rig`, 25 cm baseline, the
report's is 15 cm), calibration correspondences on 6 planes at 1–3 m (20 each, depth with the Kinect
axial noise :func:`diffprocam.sim.kinect_depth_sigma`, projector pixels with 0.5 px detection noise),
39 test points on a cluttered scene at 0.8–3.5 m whose camera pixels carry 1 px of annotation error and
whose depth the Kinect noise; the error is against the exact projector pixel of each test point.

**The error models compared**, all on the same noise draws:

- *full rig*: the depth camera's intrinsics and distortion as the device reports them (exact here), the
  projector's intrinsics, radial distortion ``k1, k2`` and pose fitted to the 3-D calibration points
  (OpenCV ``calibrateCamera`` from a DLT start);
- *direct, DLT*: the report's matrix by normalised DLT (algebraic error);
- *direct, two-subset*: Leung's two-subset solution of the same linear system
  (:func:`diffprocam.fit.direct_matrix_two_subset`);
- *direct, LM*: the matrix refined on projector pixels (:func:`diffprocam.fit.fit_direct_matrix`,
  ``model="direct"``);
- *direct + distortion*: plus the projector's radial term (``model="direct+distortion"``);
- *affine*: the report's depth-free baseline.

**The sweeps**: the Kinect depth noise scaled ×0–×4, the projector detection noise, the number of
calibration correspondences, and the lens distortion of both devices scaled ×0–×2. The DLT and affine
fits run ``jax.vmap``-ed over every noise draw; the others, which are not batched (two-subset, the LM
fits with their inlier loop, OpenCV), on the first draws of the same set.
"""

import argparse
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

from diffprocam.fit import direct_matrix_two_subset, fit_direct_matrix, projection_dlt  # noqa: E402
from diffprocam.fit._linear import affine_core, projection_core  # noqa: E402
from diffprocam.sim import default_rgbd_rig, kinect_depth_sigma  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
N_TEST = 39


def _normaliser(x):
    """Hartley normalisation of ``(n, d)`` points as a ``(d + 1, d + 1)`` matrix (jnp, vmappable)."""
    d = x.shape[1]
    centre = jnp.mean(x, axis=0)
    scale = jnp.sqrt(d) / jnp.mean(jnp.linalg.norm(x - centre, axis=1))
    T = jnp.eye(d + 1) * scale
    return T.at[:d, d].set(-scale * centre).at[d, d].set(1.0)


def _homogeneous(T, x):
    return jnp.concatenate([x, jnp.ones((x.shape[0], 1))], axis=1) @ T.T


def direct_dlt(uv_c, depth, uv_p):
    """The direct matrix by normalised DLT: ``q = (u·d, v·d, d)`` → projector pixel (3×4)."""
    q = jnp.concatenate([uv_c * depth[:, None], depth[:, None]], axis=1)
    Tq, Tp = _normaliser(q), _normaliser(uv_p)
    M = projection_core(_homogeneous(Tq, q), _homogeneous(Tp, uv_p))
    return jnp.linalg.solve(Tp, M @ Tq)


def affine(uv_c, uv_p):
    """The depth-free affine map camera pixel → projector pixel (3×3)."""
    Tc, Tp = _normaliser(uv_c), _normaliser(uv_p)
    return jnp.linalg.solve(Tp, affine_core(_homogeneous(Tc, uv_c), _homogeneous(Tp, uv_p)) @ Tc)


def apply_direct(M, uv_c, depth):
    h = jnp.concatenate([uv_c * depth[:, None], depth[:, None], jnp.ones_like(depth)[:, None]], axis=1) @ M.T
    return h[:, :2] / h[:, 2:3]


def apply_affine(A, uv_c):
    h = jnp.concatenate([uv_c, jnp.ones((uv_c.shape[0], 1))], axis=1) @ A.T
    return h[:, :2] / h[:, 2:3]


class Scene:
    """Truth of the simulated rig: calibration planes and the test points, exact; ``distortion`` scales
    the lens distortion of both devices."""

    def __init__(self, n_per_plane: int, seed: int = 0, distortion: float = 1.0):
        rig = default_rgbd_rig()
        scaled = lambda d: eqx.tree_at(lambda c: c.dist, d, d.dist * distortion)  # noqa: E731
        self.camera, self.projector, self.T = (
            scaled(rig.depth_camera),
            scaled(rig.projector),
            rig.T_projector_depth,
        )
        rng = np.random.default_rng(seed)
        self.calibration = self._points(rng, 6 * n_per_plane, (1.0, 3.0), planes=6)
        self.test = self._points(rng, N_TEST, (0.8, 3.5), planes=None)

    def _points(self, rng, n, depths, planes):
        """``(uv_c, depth, uv_p)`` exact, points that both devices see: ``n / planes`` on each of ``planes``
        slightly tilted planes spread over ``depths``, or (``planes=None``) ``n`` at random depths."""
        if planes:
            tilt = lambda uv: 1 + 0.05 * (uv[:, 0] - self.camera.width / 2) / self.camera.width  # noqa: E731
            parts = [
                self._visible(rng, n // planes, lambda uv, d=d: d * tilt(uv))
                for d in np.linspace(*depths, planes)
            ]
        else:
            parts = [self._visible(rng, n, lambda uv: rng.uniform(*depths, len(uv)))]
        return tuple(np.concatenate(a) for a in zip(*parts, strict=True))

    def _visible(self, rng, n, depth_of):
        """``n`` camera pixels, their depths ``depth_of(uv)`` and exact projector pixels, where both
        devices see the point."""
        out = []
        while sum(len(o[0]) for o in out) < n:
            uv = rng.uniform([20, 20], [self.camera.width - 20, self.camera.height - 20], (4 * n, 2))
            z = depth_of(uv)
            p = np.asarray(self.T.apply(self.camera.unproject(jnp.asarray(uv), jnp.asarray(z))))
            uv_p = np.asarray(self.projector.project(jnp.asarray(p)))
            ok = (p[:, 2] > 0) & np.all((uv_p >= 0) & (uv_p <= np.array(self.projector.size) - 1), axis=1)
            out.append((uv[ok], z[ok], uv_p[ok]))
        return tuple(np.concatenate(a)[:n] for a in zip(*out, strict=True))


@jax.jit
def _trial(key, cal, test, depth_scale, pixel_sigma, annotation_sigma, test_depth_scale):
    """One noise draw: the DLT and affine fits to noisy calibration data and their errors at the test
    points (39,) each, with the noisy data that the looped fits reuse."""
    k1, k2, k3, k4 = jax.random.split(key, 4)
    uv_c, z, uv_p = cal
    z_noisy = z + depth_scale * kinect_depth_sigma(z) * jax.random.normal(k1, z.shape)
    uv_p_noisy = uv_p + pixel_sigma * jax.random.normal(k2, uv_p.shape)
    M = direct_dlt(uv_c, z_noisy, uv_p_noisy)
    A = affine(uv_c, uv_p_noisy)
    t_uv, t_z, t_p = test
    t_uv_noisy = t_uv + annotation_sigma * jax.random.normal(k3, t_uv.shape)
    t_z_noisy = t_z + test_depth_scale * kinect_depth_sigma(t_z) * jax.random.normal(k4, t_z.shape)
    e_direct = jnp.linalg.norm(apply_direct(M, t_uv_noisy, t_z_noisy) - t_p, axis=1)
    e_affine = jnp.linalg.norm(apply_affine(A, t_uv_noisy) - t_p, axis=1)
    return e_direct, e_affine, (z_noisy, uv_p_noisy, t_uv_noisy, t_z_noisy)


def _full_rig(scene, uv_c, z, uv_p):
    """The projector calibrated against the depth camera's 3-D points (its intrinsics known): a DLT start
    decomposed into ``K [R | t]``, then OpenCV's ``calibrateCamera`` (``k1, k2`` free). Returns the
    mapping camera pixel + depth → projector pixel."""
    X = np.asarray(scene.camera.unproject(jnp.asarray(uv_c), jnp.asarray(z)))
    P = projection_dlt(X, uv_p)
    P = P if np.linalg.det(P[:, :3]) > 0 else -P
    K, _ = scipy.linalg.rq(P[:, :3])
    K = K @ np.diag(np.sign(np.diag(K)))
    K = K / K[2, 2]
    K[0, 1] = 0.0  # no skew: OpenCV's model has none
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_SKEW
    )
    # The lens-shifted projector's principal point lies below its image, which OpenCV refuses; with an
    # intrinsic guess the image size serves only that check, so it is given twice as tall.
    width, height = scene.projector.size
    _, K, d, rvecs, tvecs = cv2.calibrateCamera(
        [X.astype(np.float32)], [uv_p.astype(np.float32)], (width, 2 * height), K, np.zeros(5), flags=flags
    )

    def mapping(uv, depth):
        points = np.asarray(scene.camera.unproject(jnp.asarray(uv), jnp.asarray(depth)))
        return cv2.projectPoints(points, rvecs[0], tvecs[0], K, d)[0].reshape(-1, 2)

    return mapping


def _looped(scene, draws):
    """The fits that are not batched, on each draw of ``draws`` ``(z, uv_p, test uv, test z)``: errors
    at the test points, ``{method: (r, 39)}``."""
    uv_c, truth = scene.calibration[0], scene.test[2]
    errors = {method: [] for method in LOOPED}
    error = lambda mapped: np.linalg.norm(np.asarray(mapped) - truth, axis=1)  # noqa: E731
    for z, uv_p, t_uv, t_z in zip(*draws, strict=True):
        M = direct_matrix_two_subset(uv_c, z, uv_p)
        errors["direct, two-subset"].append(
            error(apply_direct(jnp.asarray(M), jnp.asarray(t_uv), jnp.asarray(t_z)))
        )
        for name, model in (("direct, LM", "direct"), ("direct + distortion", "direct+distortion")):
            fit = fit_direct_matrix(uv_c, z, uv_p, scene.projector.size, model=model, robust=False)
            errors[name].append(error(fit.model(jnp.asarray(t_uv), jnp.asarray(t_z))))
        errors["full rig"].append(error(_full_rig(scene, uv_c, z, uv_p)(t_uv, t_z)))
    return {method: np.asarray(e) for method, e in errors.items()}


def evaluate(
    scene, repeats, looped, depth_scale=1.0, pixel_sigma=0.5, annotation_sigma=1.0, test_depth=True, seed=0
):
    """Every method on ``repeats`` noise draws (vmapped) and the first ``looped`` of them (the rest):
    ``{method: (draws, 39)}`` errors at the test points. ``annotation_sigma`` and ``test_depth``: the
    noise of the test points' camera pixels and depths (0 and ``False``: exact test inputs, so that the
    error is the calibration's alone). The same ``seed`` draws the same calibration data."""
    keys = jax.random.split(jax.random.key(seed), repeats)
    cal = tuple(jnp.asarray(a) for a in scene.calibration)
    test = tuple(jnp.asarray(a) for a in scene.test)
    run = jax.vmap(_trial, in_axes=(0, None, None, None, None, None, None))
    test_depth_scale = depth_scale if test_depth else 0.0
    e_direct, e_affine, draws = run(
        keys, cal, test, depth_scale, pixel_sigma, annotation_sigma, test_depth_scale
    )
    errors = {"direct, DLT": np.asarray(e_direct), "affine": np.asarray(e_affine)}
    errors.update(_looped(scene, [np.asarray(a[:looped]) for a in draws]))
    return {method: errors[method] for method in METHODS}


METHODS = ("full rig", "direct, DLT", "direct, two-subset", "direct, LM", "direct + distortion", "affine")
LOOPED = ("full rig", "direct, two-subset", "direct, LM", "direct + distortion")


def _sweeps(quick):
    """``(name, label, values, scene settings, noise settings)`` per sweep."""
    return (
        ("depth", "Kinect depth noise ×", (0.0, 1.0, 4.0) if quick else (0.0, 0.5, 1.0, 2.0, 4.0),
         lambda v: {}, lambda v: {"depth_scale": v}),
        ("pixel", "projector detection noise σ (px)", (0.25, 1.0) if quick else (0.1, 0.25, 0.5, 1.0, 2.0),
         lambda v: {}, lambda v: {"pixel_sigma": v}),
        ("count", "calibration correspondences", (36, 120) if quick else (36, 60, 120, 240, 480),
         lambda v: {"n_per_plane": v // 6}, lambda v: {}),
        ("distortion", "lens distortion of both devices ×", (0.0, 1.0) if quick else (0.0, 0.5, 1.0, 2.0),
         lambda v: {"distortion": v}, lambda v: {}),
    )  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sweep points (CI)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    started = time.perf_counter()
    repeats, looped = (64, 8) if args.quick else (500, 32)
    scene = Scene(20)
    errors = evaluate(scene, repeats, looped)
    exact = evaluate(scene, repeats, looped, annotation_sigma=0.0, test_depth=False)
    summary = lambda e: (float(np.mean(e)), float(np.median(e)), float(np.percentile(e, 90)), len(e))  # noqa: E731
    stats = {m: summary(e) for m, e in errors.items()}
    stats_exact = {m: summary(e) for m, e in exact.items()}

    fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
    order = np.argsort(scene.test[1])
    x = np.arange(N_TEST)
    for offset, method in ((-0.27, "full rig"), (0.0, "direct, DLT"), (0.27, "affine")):
        e = errors[method][0][order]
        ax.bar(x + offset, e, 0.27, label=f"{method} (mean {e.mean():.2f} px)")
    ax.set_xlabel("test correspondence (ordered by depth, 0.8 → 3.5 m)")
    ax.set_ylabel("projector-space error, px")
    ax.set_yscale("log")
    ax.set_title("Fig. 3 reproduced: 39 correspondences, one calibration")
    fig.legend(loc="outside lower center", ncols=3)
    fig.savefig(args.out / "error_models_projection_mapping_fig3.png", dpi=90)
    plt.close(fig)

    sweeps = []
    for i, (name, label, values, scene_settings, noise) in enumerate(_sweeps(args.quick)):
        rows = []
        for value in values:
            settings = {"n_per_plane": 20, **scene_settings(value)}
            e = evaluate(
                Scene(**settings),
                repeats // 2,
                looped // 2,
                seed=10 + i,
                annotation_sigma=0.0,
                test_depth=False,
                **noise(value),
            )
            rows.append({m: float(np.mean(v)) for m, v in e.items()})
        sweeps.append((name, label, values, rows))
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), layout="constrained")
    for ax, (_, label, values, rows) in zip(axes.ravel(), sweeps, strict=True):
        for method, style in zip(METHODS, ("o-", "s-", "x--", "^-", "v-", "D-"), strict=True):
            ax.plot(values, [r[method] for r in rows], style, label=method)
        ax.set_xlabel(label)
        ax.set_ylabel("mean error at the 39 points, px")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside upper center", ncols=len(METHODS))
    fig.savefig(args.out / "error_models_projection_mapping_sweeps.png", dpi=90)
    plt.close(fig)
    seconds = time.perf_counter() - started

    head = "| " + " | ".join(METHODS) + " |"
    rule = "|---" * (len(METHODS) + 1) + "|"
    lines = ["# The projection-mapping report's Fig. 3, and sweeps of the depth → projector error models", "",
             f"Recorded run of `python -m experiments.error_models_projection_mapping{' --quick' if args.quick else ''}` "
             f"(shared 2-core CPU under load from other jobs, float64, {seconds:.0f} s). Method and the error "
             "models compared: the script's docstring.", "",
             f"## Fig. 3: 39 test correspondences, {repeats} noise draws ({looped} for the looped fits)", "",
             "Errors at the test points as the report measures them (1 px annotation noise on their camera "
             "pixels, Kinect noise on their depths), and with exact test inputs (the calibration's own error):", "",
             "| fit | mean | median | 90th pct (px) | exact inputs: mean | median | 90th pct (px) | draws |",
             "|---|---|---|---|---|---|---|---|",
             *[f"| {k} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} | {stats_exact[k][0]:.2f} | {stats_exact[k][1]:.2f} | "
               f"{stats_exact[k][2]:.2f} | {v[3]} |" for k, v in stats.items()], "",
             "| | report (Fig. 3) | ours |", "|---|---|---|",
             "| direct matrix vs affine | the matrix far better: \"depth information is imperative ... even "
             "with a baseline as small as 15 cm\" (a plot, no numbers given) | "
             f"{stats['affine'][0] / stats['direct, DLT'][0]:.1f}× lower mean error with the matrix "
             f"({stats['direct, DLT'][0]:.2f} against {stats['affine'][0]:.2f} px) |", "",
             "![Fig. 3](error_models_projection_mapping_fig3.png)", ""]  # fmt: skip
    for _, label, values, rows in sweeps:
        lines += [f"## Sweep: {label} (mean error at the 39 points with exact test inputs, px)", "", f"| {label} " + head, rule,
                  *[f"| {v:g} | " + " | ".join(f"{r[m]:.2f}" for m in METHODS) + " |" for v, r in zip(values, rows, strict=True)],
                  ""]  # fmt: skip
    lines += ["![sweeps](error_models_projection_mapping_sweeps.png)", ""]
    mean = {m: v[0] for m, v in stats_exact.items()}
    pixel, counts, distortion = (dict(zip(sweeps[k][2], sweeps[k][3], strict=True)) for k in (1, 2, 3))
    undistorted, strongest = distortion[min(distortion)], distortion[max(distortion)]
    lines += ["**Reading it.**", "",
              f"- *Fig. 3.* The report's finding holds: ignoring depth costs a factor "
              f"{stats['affine'][0] / stats['direct, DLT'][0]:.0f} in projector error (parallax across the baseline "
              "over 0.8–3.5 m: no sweep's data or noise level brings the affine error down; it changes only with "
              "the scene drawn). "
              f"Measured as the report does, every depth-aware model is at {min(v[0] for k, v in stats.items() if k != 'affine'):.1f}–"
              f"{max(v[0] for k, v in stats.items() if k != 'affine'):.1f} px: the test points' own 1 px annotation "
              "error, magnified by the projector's finer pixels, and their depth noise dominate.",
              f"- *Error models* (exact test inputs): full rig {mean['full rig']:.2f} px, direct + distortion "
              f"{mean['direct + distortion']:.2f}, direct by LM {mean['direct, LM']:.2f}, by DLT {mean['direct, DLT']:.2f}, "
              f"by Leung's two-subset {mean['direct, two-subset']:.2f} px. Without lens distortion the direct matrix "
              f"is the exact model and the DLT matches the full rig ({undistorted['direct, DLT']:.2f} against "
              f"{undistorted['full rig']:.2f} px); its error grows with the distortion ({strongest['direct, DLT']:.2f} px at "
              f"×{max(distortion):g}) while the full rig's stays ({strongest['full rig']:.2f} px): model error. The projector "
              "radial term of direct + distortion removes part of it; the depth camera's own distortion, which acts "
              "on its pixels before the matrix, a radial term about a point of the projector's image can only "
              "partly absorb.",
              "- *Leung's two-subset* is worse than the DLT at every setting: it uses each correspondence for only "
              "one of its two constraints. *LM on projector pixels* is within a few hundredths of a pixel of the "
              f"algebraic DLT except with the fewest correspondences ({counts[min(counts)]['direct, LM']:.2f} against "
              f"{counts[min(counts)]['direct, DLT']:.2f} px at {min(counts)}).",
              "- *Noise*: the full rig's error follows the noise (detection noise "
              f"{min(pixel):g} → {max(pixel):g} px: {pixel[min(pixel)]['full rig']:.2f} → {pixel[max(pixel)]['full rig']:.2f} px; "
              f"{min(counts)} → {max(counts)} correspondences: {counts[min(counts)]['full rig']:.2f} → "
              f"{counts[max(counts)]['full rig']:.2f} px); the direct matrix's barely moves (DLT "
              f"{pixel[min(pixel)]['direct, DLT']:.2f} → {pixel[max(pixel)]['direct, DLT']:.2f} px over the same "
              "detection noise): its error is model error."]  # fmt: skip
    (args.out / "error_models_projection_mapping.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
