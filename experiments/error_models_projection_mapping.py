"""The projection-mapping report's Fig. 3 (39 points, direct matrix vs affine) and Monte-Carlo sweeps of
the depth-camera → projector fits.

Run: ``.venv/bin/python -m experiments.error_models_projection_mapping [--quick] [--out experiments]``.
Writes ``error_models_projection_mapping.md`` and two PNGs to the output folder.

**The report's experiment** (``realtime_projection_mapping_report``, §5.1, Fig. 3): a Kinect and a
projector, the direct matrix ``M`` (3×4, camera pixel × depth → projector pixel, its §4.3.2) fitted by
DLT to calibration correspondences, against an affine camera-pixel → projector-pixel map that ignores
depth; both scored by the projector-space error at 39 human-annotated correspondences. Here: the
simulator's Kinect-v2-like depth camera with a 1280×800 projector (:func:`diffprocam.sim.default_rgbd_rig`,
25 cm baseline, the report's is 15 cm), calibration correspondences on 6 planes at 1–3 m (20 each,
depth with the Kinect axial noise :func:`diffprocam.sim.kinect_depth_sigma`, projector pixels with
0.5 px detection noise), 39 test points on a cluttered scene at 0.8–3.5 m whose camera pixels carry
1 px of annotation error and whose depth the Kinect noise; the error is against the exact projector
pixel of each test point.

**The sweeps** (all fits ``jax.vmap``-ed over noise draws): the Kinect depth noise scaled ×0–×4, and the
number of calibration correspondences, for the direct matrix by normalised DLT, by Leung's two-subset
method (:func:`diffprocam.fit.direct_matrix_two_subset`, looped: it is not batched), and the affine map.
"""

import argparse
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.fit import direct_matrix_two_subset  # noqa: E402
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
    """Truth of the simulated rig: calibration planes and the test points, exact."""

    def __init__(self, n_per_plane: int, seed: int = 0):
        rig = default_rgbd_rig()
        self.camera, self.projector, self.T = rig.depth_camera, rig.projector, rig.T_projector_depth
        rng = np.random.default_rng(seed)
        self.calibration = self._points(rng, 6 * n_per_plane, (1.0, 3.0), planes=6)
        self.test = self._points(rng, N_TEST, (0.8, 3.5), planes=None)

    def _points(self, rng, n, depths, planes):
        """``(uv_c, depth, uv_p)`` exact, points that both devices see."""
        out = []
        while sum(len(o[0]) for o in out) < n:
            uv = rng.uniform([20, 20], [self.camera.width - 20, self.camera.height - 20], (4 * n, 2))
            if planes:  # points on fronto-parallel-ish planes at `planes` depths
                z = np.repeat(np.linspace(*depths, planes), -(-4 * n // planes))[: 4 * n]
                z = z * (1 + 0.05 * (uv[:, 0] - self.camera.width / 2) / self.camera.width)
            else:
                z = rng.uniform(*depths, 4 * n)
            p = np.asarray(self.T.apply(self.camera.unproject(jnp.asarray(uv), jnp.asarray(z))))
            uv_p = np.asarray(self.projector.project(jnp.asarray(p)))
            ok = (p[:, 2] > 0) & np.all((uv_p >= 0) & (uv_p <= np.array(self.projector.size) - 1), axis=1)
            out.append((uv[ok], z[ok], uv_p[ok]))
        uv, z, uv_p = (np.concatenate(a)[:n] for a in zip(*out, strict=True))
        return uv, z, uv_p


@jax.jit
def _trial(key, cal, test, depth_scale, pixel_sigma, annotation_sigma):
    """One noise draw: fit both models to noisy calibration data, errors at the test points (39,) each."""
    k1, k2, k3, k4 = jax.random.split(key, 4)
    uv_c, z, uv_p = cal
    z_noisy = z + depth_scale * kinect_depth_sigma(z) * jax.random.normal(k1, z.shape)
    uv_p_noisy = uv_p + pixel_sigma * jax.random.normal(k2, uv_p.shape)
    M = direct_dlt(uv_c, z_noisy, uv_p_noisy)
    A = affine(uv_c, uv_p_noisy)
    t_uv, t_z, t_p = test
    t_uv_noisy = t_uv + annotation_sigma * jax.random.normal(k3, t_uv.shape)
    t_z_noisy = t_z + depth_scale * kinect_depth_sigma(t_z) * jax.random.normal(k4, t_z.shape)
    e_direct = jnp.linalg.norm(apply_direct(M, t_uv_noisy, t_z_noisy) - t_p, axis=1)
    e_affine = jnp.linalg.norm(apply_affine(A, t_uv_noisy) - t_p, axis=1)
    return e_direct, e_affine, z_noisy, uv_p_noisy


def _trials(scene, repeats, depth_scale=1.0, pixel_sigma=0.5, annotation_sigma=1.0, seed=0):
    keys = jax.random.split(jax.random.key(seed), repeats)
    cal = tuple(jnp.asarray(a) for a in scene.calibration)
    test = tuple(jnp.asarray(a) for a in scene.test)
    run = jax.vmap(_trial, in_axes=(0, None, None, None, None, None))
    return [np.asarray(a) for a in run(keys, cal, test, depth_scale, pixel_sigma, annotation_sigma)]


def _two_subset(scene, z_noisy, uv_p_noisy, annotation_sigma=1.0, depth_scale=1.0, seed=1):
    """Leung's two-subset direct matrix on the same noisy calibration data (a loop over repeats)."""
    rng = np.random.default_rng(seed)
    t_uv, t_z, t_p = scene.test
    errors = []
    for z, uv_p in zip(z_noisy, uv_p_noisy, strict=True):
        M = direct_matrix_two_subset(scene.calibration[0], z, uv_p)
        uv = t_uv + annotation_sigma * rng.normal(size=t_uv.shape)
        tz = t_z + depth_scale * np.asarray(kinect_depth_sigma(jnp.asarray(t_z))) * rng.normal(size=t_z.shape)
        errors.append(
            np.linalg.norm(
                np.asarray(apply_direct(jnp.asarray(M), jnp.asarray(uv), jnp.asarray(tz))) - t_p, axis=1
            )
        )
    return np.asarray(errors)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sweep points (CI)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    started = time.perf_counter()
    repeats = 64 if args.quick else 500
    scene = Scene(20)
    e_direct, e_affine, z_noisy, uv_p_noisy = _trials(scene, repeats)
    e_two = _two_subset(scene, z_noisy[:32], uv_p_noisy[:32])
    stats = lambda e: (float(np.mean(e)), float(np.median(e)), float(np.percentile(e, 90)))  # noqa: E731
    rows = {"direct matrix, DLT": stats(e_direct), "direct matrix, two-subset (32 draws)": stats(e_two),
            "affine (no depth)": stats(e_affine)}  # fmt: skip

    fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
    order = np.argsort(scene.test[1])
    x = np.arange(N_TEST)
    ax.bar(x - 0.2, e_direct[0][order], 0.4, label=f"direct matrix (mean {e_direct[0].mean():.2f} px)")
    ax.bar(x + 0.2, e_affine[0][order], 0.4, label=f"affine, no depth (mean {e_affine[0].mean():.2f} px)")
    ax.set_xlabel("test correspondence (ordered by depth, 0.8 → 3.5 m)")
    ax.set_ylabel("projector-space error, px")
    ax.set_yscale("log")
    ax.set_title("Fig. 3 reproduced: 39 correspondences, one calibration")
    ax.legend()
    fig.savefig(args.out / "error_models_projection_mapping_fig3.png", dpi=90)
    plt.close(fig)

    scales = (0.0, 1.0, 2.0, 4.0) if not args.quick else (0.0, 1.0, 4.0)
    counts = (6, 10, 20, 40) if not args.quick else (6, 20)
    sweep_depth = [
        [float(np.mean(e)) for e in _trials(scene, repeats // 2, depth_scale=s, seed=2)[:2]] for s in scales
    ]
    sweep_count = []
    for n in counts:
        sized = Scene(n)
        sweep_count.append([float(np.mean(e)) for e in _trials(sized, repeats // 2, seed=3)[:2]])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    for ax, xs, ys, label in ((axes[0], scales, sweep_depth, "Kinect depth noise ×"),
                              (axes[1], [6 * n for n in counts], sweep_count, "calibration correspondences")):  # fmt: skip
        ys = np.asarray(ys)
        ax.plot(xs, ys[:, 0], "o-", label="direct matrix (DLT)")
        ax.plot(xs, ys[:, 1], "s-", label="affine (no depth)")
        ax.set_xlabel(label)
        ax.set_ylabel("mean error at the 39 points, px")
        ax.set_yscale("log")
        ax.legend()
    fig.savefig(args.out / "error_models_projection_mapping_sweeps.png", dpi=90)
    plt.close(fig)
    seconds = time.perf_counter() - started

    lines = ["# The projection-mapping report's Fig. 3, and sweeps of the depth → projector fits", "",
             f"Recorded run of `python -m experiments.error_models_projection_mapping{' --quick' if args.quick else ''}` "
             f"(shared 2-core CPU, float64, {seconds:.0f} s). Method: the script's docstring.", "",
             f"## Fig. 3: 39 test correspondences, {repeats} noise draws", "",
             "| fit | mean | median | 90th pct (px) |", "|---|---|---|---|",
             *[f"| {k} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} |" for k, v in rows.items()], "",
             "| | report (Fig. 3) | ours |", "|---|---|---|",
             "| full direct matrix vs affine | the matrix far better: \"depth information is imperative ... even "
             "with a baseline as small as 15 cm\" (a plot, no numbers given) | "
             f"{rows['affine (no depth)'][0] / rows['direct matrix, DLT'][0]:.0f}× lower mean error with the matrix |", "",
             "![Fig. 3](error_models_projection_mapping_fig3.png)", "",
             "The report gives its Fig. 3 as a plot without a table, so the comparison is of its finding: the "
             "affine map fits the calibration data's dominant depth and is wrong by tens of projector pixels "
             "elsewhere (parallax across a 25 cm baseline over 0.8–3.5 m), the direct matrix is within the "
             "annotation and depth noise everywhere. Leung's two-subset solution and the DLT agree to a few "
             "hundredths of a pixel: with Hartley normalisation the DLT is already well conditioned.", "",
             "## Sweeps (mean error at the 39 points)", "",
             "| Kinect depth noise × | direct matrix | affine |", "|---|---|---|",
             *[f"| {s:g} | {d:.2f} | {a:.2f} |" for s, (d, a) in zip(scales, sweep_depth, strict=True)], "",
             "| calibration correspondences | direct matrix | affine |", "|---|---|---|",
             *[f"| {6 * n} | {d:.2f} | {a:.2f} |" for n, (d, a) in zip(counts, sweep_count, strict=True)], "",
             "![sweeps](error_models_projection_mapping_sweeps.png)", "",
             "The affine map's error is model error: no amount of data or depth precision removes it. The direct "
             "matrix's error falls with more correspondences and rises with depth noise, which enters through "
             "the test points' depth as much as through the fit."]  # fmt: skip
    (args.out / "error_models_projection_mapping.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
