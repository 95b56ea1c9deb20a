"""The pictures of a procam calibration: mapping uncertainty over the projector image, and residuals."""

import pathlib

import numpy as np


def procam_figure_paths(prefix: str | pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """``(<prefix>.uncertainty.png, <prefix>.residuals.png)``."""
    prefix = pathlib.Path(prefix)
    return pathlib.Path(f"{prefix}.uncertainty.png"), pathlib.Path(f"{prefix}.residuals.png")


def write_procam_figures(prefix, fit, uncertainty_map) -> tuple[pathlib.Path, pathlib.Path]:
    """Write the predicted 1σ error of the camera pixel + depth → projector pixel mapping over the
    projector image, and both devices' corner residuals, for a
    :class:`~diffprocam.fit.ProcamCalibration` ``fit``. **Returns** the two paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    uncertainty, residuals_png = procam_figure_paths(prefix)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    extent = (0, fit.projector.width, fit.projector.height, 0)
    im = ax.imshow(uncertainty_map, extent=extent, cmap="viridis")
    fig.colorbar(im, ax=ax, label="1σ mapping error, projector px")
    ax.set_title("camera pixel + depth → projector pixel: predicted uncertainty")
    ax.set_xlabel("projector u")
    ax.set_ylabel("projector v")
    fig.savefig(uncertainty, dpi=100)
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
    return uncertainty, residuals_png
