"""The pictures of a procam calibration: mapping uncertainty over the projector image per depth (and,
with cross-validation, the disjoint-view calibrations' mapping difference against it), residuals, and
where to hold the board next."""

import pathlib

import numpy as np


def procam_figure_paths(prefix: str | pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """``(<prefix>.uncertainty.png, <prefix>.residuals.png)``."""
    prefix = pathlib.Path(prefix)
    return pathlib.Path(f"{prefix}.uncertainty.png"), pathlib.Path(f"{prefix}.residuals.png")


def next_pose_figure_path(prefix: str | pathlib.Path) -> pathlib.Path:
    """``<prefix>.next_pose.png``."""
    return pathlib.Path(f"{prefix}.next_pose.png")


def write_procam_figures(prefix, fit, maps, difference=None, next_pose=None) -> tuple[pathlib.Path, ...]:
    """Write, for a :class:`~diffprocam.fit.ProcamCalibration` ``fit``: the predicted 1σ error of the
    camera pixel + depth → projector pixel mapping over the projector image, one panel per depth of
    ``maps`` (:class:`~diffprocam.fit.UncertaintyMaps`), with a second row of ``|Δ| / σ`` when a
    :class:`~diffprocam.fit.CrossValidationDifference` is given; both devices' corner residuals; and
    with a :class:`~diffprocam.fit.NextBestPose`, the camera image with the boards so far and the
    suggested one. **Returns** the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    uncertainty, residuals_png = procam_figure_paths(prefix)
    rows = 1 if difference is None else 2
    depths = len(maps.depths_m)
    fig, axes = plt.subplots(rows, depths, figsize=(5 * depths, 3.6 * rows + 0.6), layout="constrained",
                             squeeze=False)  # fmt: skip
    extent = (0, fit.projector.width, fit.projector.height, 0)
    vmax = float(np.nanpercentile(maps.sigma_px, 98)) if np.isfinite(maps.sigma_px).any() else 1.0
    for j, depth in enumerate(maps.depths_m):
        ax = axes[0, j]
        im = ax.imshow(maps.sigma_px[j], extent=extent, cmap="viridis", vmin=0.0, vmax=vmax)
        ax.set_title(f"1σ at projector depth {depth:.2f} m (median {np.nanmedian(maps.sigma_px[j]):.3f} px)")
        ax.set_xlabel("projector u")
        ax.set_ylabel("projector v")
    fig.colorbar(im, ax=axes[0, :].tolist(), label="1σ mapping error, projector px")
    if difference is not None:
        ratio = difference.difference_px / difference.sigma_px
        for j, depth in enumerate(difference.depths_m):
            ax = axes[1, j]
            im = ax.imshow(ratio[j], extent=extent, cmap="magma", vmin=0.0, vmax=3.0)
            ax.set_title(f"disjoint halves: |Δ| / σ at {depth:.2f} m (median {np.nanmedian(ratio[j]):.2f})")
            ax.set_xlabel("projector u")
            ax.set_ylabel("projector v")
        fig.colorbar(im, ax=axes[1, :].tolist(), label="|Δ| / σ (about 0.8 when the models are right)")
    fig.suptitle("camera pixel + depth → projector pixel: predicted uncertainty")
    fig.savefig(uncertainty, dpi=80)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), layout="constrained")
    for ax, residuals, name, size in (
        (axes[0], fit.residuals_camera, "camera", fit.camera.size),
        (axes[1], fit.residuals_projector, "projector", fit.projector.size),
    ):
        flat = residuals.reshape(-1, 2)
        ok = np.all(np.isfinite(flat), axis=1)
        ax.scatter(flat[ok, 0], flat[ok, 1], s=4, alpha=0.6)
        r = max(float(np.nanmax(np.abs(flat))) if ok.any() else 1.0, 1e-3)
        ax.set_xlim(-r, r)
        ax.set_ylim(r, -r)
        ax.set_aspect("equal")
        for axis in (ax.xaxis, ax.yaxis):  # few ticks: labels such as -0.0005 must not run together
            axis.set_major_locator(MaxNLocator(nbins=4, symmetric=True))
        ax.set_xlabel("u residual, px")
        ax.set_ylabel("v residual, px")
        ax.set_title(f"{name} residuals (RMS {fit.rms_px[name]:.3g} px, {size[0]}x{size[1]})")
    fig.savefig(residuals_png, dpi=100)
    plt.close(fig)
    if next_pose is None:
        return uncertainty, residuals_png
    path = next_pose_figure_path(prefix)
    _next_pose_figure(plt, path, fit, next_pose)
    return uncertainty, residuals_png, path


def _outline(uv: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.convexHull(np.asarray(uv, np.float32)).reshape(-1, 2)


def _next_pose_figure(plt, path, fit, advice) -> None:
    """The camera image with the board outlines so far (grey) and the suggested pose (red)."""
    import jax.numpy as jnp

    from ..fit import PoseParameters

    fig, ax = plt.subplots(figsize=(8, 6.4), layout="constrained")
    for pose in fit.T_camera_board:
        seen = np.asarray(
            fit.camera.project(PoseParameters.from_vector(pose).transform().apply(jnp.asarray(advice.board)))
        )
        outline = _outline(seen)
        ax.fill(outline[:, 0], outline[:, 1], color="0.6", alpha=0.25, lw=1, ec="0.4")
    hull = _outline(advice.corners_camera)
    ax.fill(hull[:, 0], hull[:, 1], color="tab:red", alpha=0.35, ec="tab:red", lw=2, label="next pose")
    ax.set_xlim(0, fit.camera.width)
    ax.set_ylim(fit.camera.height, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("camera u")
    ax.set_ylabel("camera v")
    now, after = advice.rms_sigma_px
    ax.set_title(
        f"where to hold the board next (grey: views so far)\nRMS mapping 1σ {now:.3f} → {after:.3f} px"
    )
    ax.legend(loc="lower right")
    fig.savefig(path, dpi=80)
    plt.close(fig)
