"""Calibrating a camera from images of a chessboard or ChArUco board.

Corners are found by the board's detector (:meth:`diffprocam.boards.Board.detect`); the intrinsics,
distortion and every board pose are then fitted by :func:`diffprocam.fit.calibrate_camera` (Zhang's
closed form, then block Levenberg–Marquardt on the reprojection error, the objective of
``cv2.calibrateCamera``).
"""

import dataclasses
import glob
import pathlib
from collections.abc import Callable, Sequence

import cv2
import numpy as np

from ..boards import Board
from ..fit import CameraModelOptions
from ..fit import calibrate_camera as fit_camera
from ..io import Calibration

_SUBPIX_WINDOW = 11
"""cornerSubPix's half-window, OpenCV's calibration tutorial setting: the same corners as a cv2 script."""


class BoardImagesError(ValueError):
    """Board images that cannot calibrate a camera: none found, unreadable, of mixed sizes, too few boards."""


def _image_paths(images) -> list[str]:
    if isinstance(images, str | pathlib.Path):
        paths = sorted(glob.glob(str(images)))
        if not paths:
            raise BoardImagesError(f"--images {str(images)!r} matches no files")
        return paths
    paths = [str(p) for p in images]
    if not paths:
        raise BoardImagesError("no board images given")
    return paths


def calibrate_camera(
    images: str | pathlib.Path | Sequence[str | pathlib.Path],
    board: Board,
    options: CameraModelOptions | None = None,
    *,
    plot: str | pathlib.Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Calibrate a camera from images of a planar board.

    **Arguments:**
    - ``images``: a glob pattern (``"shots/*.jpg"``) or a sequence of image paths.
    - ``board``: the :class:`~diffprocam.boards.Board` (e.g. ``Board.parse("9x6", square_m=0.025)``).
    - ``options``: the distortion model and fixed parameters (OpenCV's ``CALIB_*`` flags as fields;
      default: OpenCV's defaults, 5 coefficients).
    - ``plot``: when given, a PNG of corner coverage and magnified residual vectors is written there.
    - ``progress``: called with one line per image and step.

    **Returns:** the :class:`~diffprocam.io.Calibration` that :func:`diffprocam.save` writes: the camera,
    ``rms_px``, standard deviations (``std``: fx, fy, cx, cy, dist), per-view detail (``views``: image,
    corners, rms_px, outlier: a view whose RMS exceeds 3× the median) and the model and solver state
    (``extra["calibration"]``).
    """
    import jax

    say = progress or (lambda text: None)
    options = CameraModelOptions() if options is None else options
    paths = _image_paths(images)
    image_points, object_points, names, size = [], [], [], None
    for index, path in enumerate(paths, start=1):
        grey = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if grey is None:
            raise BoardImagesError(f"{path}: not a readable image")
        if size is None:
            size = (grey.shape[1], grey.shape[0])
        elif (grey.shape[1], grey.shape[0]) != size:
            raise BoardImagesError(
                f"{path}: image is {grey.shape[1]}x{grey.shape[0]} but earlier images are {size[0]}x{size[1]}"
            )
        found = board.detect(grey, window=_SUBPIX_WINDOW)
        say(
            f"[{index}/{len(paths)}] {path}: "
            + ("board not found, skipped" if found is None else f"{len(found[0])} corners")
        )
        if found is not None:
            image_points.append(found[0])
            object_points.append(found[1])
            names.append(path)
    if len(image_points) < 2:
        raise BoardImagesError(
            f"the board was found in {len(image_points)} of {len(paths)} images; need at least 2 (3+ recommended)"
        )
    jax.config.update("jax_enable_x64", True)
    say(f"calibrating from {len(image_points)} views ...")
    fit = fit_camera(image_points, object_points, size, options)
    views = [
        {"image": name, "corners": len(uv), "rms_px": float(rms), "outlier": i in fit.outlier_views}
        for i, (name, uv, rms) in enumerate(zip(names, image_points, fit.view_rms, strict=True))
    ]
    model = {
        "board": board.to_json(),
        "options": dataclasses.asdict(options),
        "solver": {
            "converged": bool(fit.solver.converged),
            "reason": fit.solver.reason,
            "iterations": int(fit.solver.iterations),
        },
    }
    if plot is not None:
        plot_coverage(plot, fit, image_points, size)
    return Calibration(
        fit.camera, rms_px={"camera": fit.rms}, std=fit.std, views=views, extra={"calibration": model}
    )


def plot_coverage(path: str | pathlib.Path, fit, images, size) -> None:
    """PNG: detected corners of every view over the image (coverage), and the residual vectors magnified."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    width, height = size
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    colours = plt.cm.viridis(np.linspace(0, 1, len(images)))
    for uv, colour in zip(images, colours, strict=True):
        left.plot(uv[:, 0], uv[:, 1], ".", color=colour, markersize=3)
    left.set_title(f"corner coverage, {len(images)} views")
    errors = np.concatenate([fit.residuals[i, : len(uv)] for i, uv in enumerate(images)])
    points = np.concatenate(images)
    scale = 0.05 * max(width, height) / max(float(np.percentile(np.linalg.norm(errors, axis=1), 95)), 1e-9)
    right.quiver(
        points[:, 0],
        points[:, 1],
        errors[:, 0] * scale,
        errors[:, 1] * scale,
        np.linalg.norm(errors, axis=1),
        angles="xy",
        scale_units="xy",
        scale=1,
        cmap="magma",
    )
    right.set_title(f"residuals (projected - detected) x{scale:.0f}, rms {fit.rms:.3f} px")
    for axis in (left, right):
        axis.set_xlim(-0.5, width - 0.5)
        axis.set_ylim(height - 0.5, -0.5)
        axis.set_aspect("equal")
        axis.set_xlabel("u (px)")
        axis.set_ylabel("v (px)")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
