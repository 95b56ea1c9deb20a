"""Fitting the direct depth-camera → projector matrix to correspondences, from a CSV file or arrays.

The CSV has a header row naming the columns ``x_c,y_c,d_c,x_p,y_p`` (depth-camera pixel, its z-depth in
metres, the projector pixel lighting that point; other columns are ignored) and one correspondence per
row. A depth of 0, a negative one, NaN or inf means "no measurement" (DESIGN §1): such rows are left out
and counted, whereas a non-finite pixel is an error, since no sensor reports one.
"""

import pathlib

import jax
import numpy as np
from jaxtyping import ArrayLike, Float

from ..fit import NonFiniteInputError, ShapeMismatchError, TooFewPointsError, fit_direct_matrix
from ..io import DirectCalibration, FileFormatError
from ..io._csv_columns import read_csv_columns
from ._errors import SettingError

_COLUMNS = ("x_c", "y_c", "d_c", "x_p", "y_p")

DirectCorrespondences = tuple[Float[ArrayLike, "n 2"], Float[ArrayLike, " n"], Float[ArrayLike, "n 2"]]


def _table(correspondences: str | pathlib.Path | DirectCorrespondences) -> tuple[np.ndarray, list[str]]:
    """The correspondences as one ``(n, 5)`` float64 table ``x_c, y_c, d_c, x_p, y_p`` and the
    name of each row: ``"line 7"`` of a file, ``"row 5"`` of arrays."""
    if isinstance(correspondences, str | pathlib.Path):
        data, lines = read_csv_columns(correspondences, _COLUMNS)
        return data, [f"line {line}" for line in lines]
    uv_c, depth, uv_p = (np.asarray(a, dtype=np.float64) for a in correspondences)
    if uv_c.ndim != 2 or uv_c.shape[1] != 2 or uv_p.shape != uv_c.shape or depth.shape != uv_c.shape[:1]:
        raise ShapeMismatchError(
            "correspondences: expected (uv_camera (n, 2), depth (n,), uv_projector (n, 2)), got shapes "
            f"{uv_c.shape}, {depth.shape}, {uv_p.shape}"
        )
    return np.column_stack([uv_c, depth, uv_p]), [f"row {i}" for i in range(len(depth))]


def fit_direct(
    correspondences: str | pathlib.Path | DirectCorrespondences,
    projector_size: tuple[int, int],
    *,
    model: str = "direct",
    threshold_px: float = 4.0,
    robust: bool = True,
    seed: int = 0,
) -> DirectCalibration:
    """Fit the direct depth-camera → projector matrix and return it as a ``diffprocam.direct/1`` record.

    RANSAC on 6-point samples (3 for the affine baseline) rejects gross outliers, then Levenberg–Marquardt
    minimises the error in projector pixels over the inliers (:func:`diffprocam.fit.fit_direct_matrix`,
    the solver on arrays that this pipeline wraps).

    **Arguments:**
    - ``correspondences``: a CSV path (columns ``x_c,y_c,d_c,x_p,y_p``, any order, a header row), or a
      tuple ``(uv_camera (n, 2), depth (n,), uv_projector (n, 2))``; rows without a depth are left out.
    - ``projector_size``: ``(width, height)`` in pixels.
    - ``model``: ``"direct"`` (the 3×4 matrix of the Kinect report), ``"direct+distortion"`` (plus a
      projector-side radial term) or ``"affine"`` (the report's depth-free baseline; give it a
      ``threshold_px`` of its own error, tens of pixels).
    - ``threshold_px``: the largest projector-pixel error of an inlier.
    - ``robust``: run RANSAC (else every correspondence is an inlier).
    - ``seed``: RANSAC's sampler seed.

    **Returns:** a :class:`~diffprocam.io.DirectCalibration`: ``M`` (``‖M‖_F = 1``, positive projector
    depth), ``rms_px`` over the inliers, ``inliers``, ``n`` (the rows with a depth), the distortion, and in
    ``extra`` ``mean_px``, ``threshold_px``, ``ransac``, ``ransac_iterations``, ``lm_iterations``,
    ``converged`` and ``rows_without_depth``.

    **Warns:** the fit's :class:`~diffprocam.fit.IllConditionedWarning` when the data determine the
    matrix only weakly.

    **Raises:** :class:`SettingError` for a threshold that is not positive;
    :class:`~diffprocam.io.FileFormatError` naming the file and line for a bad CSV (a missing column, a
    non-finite pixel, no row with a depth); for arrays, :class:`~diffprocam.fit.ShapeMismatchError`,
    :class:`~diffprocam.fit.NonFiniteInputError` or :class:`~diffprocam.fit.TooFewPointsError` naming
    the row; the fit's own :class:`~diffprocam.fit.FitInputError` subclasses for degenerate data.
    """
    jax.config.update("jax_enable_x64", True)
    if not threshold_px > 0:
        raise SettingError("threshold_px", f"expected a positive number of pixels, got {threshold_px}")
    from_file = isinstance(correspondences, str | pathlib.Path)
    data, rows = _table(correspondences)
    bad_pixel = np.flatnonzero(~np.all(np.isfinite(data[:, [0, 1, 3, 4]]), axis=1))
    if bad_pixel.size and from_file:
        raise FileFormatError(correspondences, rows[bad_pixel[0]], "non-finite pixel coordinate")
    if bad_pixel.size:
        raise NonFiniteInputError(f"correspondences: {rows[bad_pixel[0]]}: non-finite pixel coordinate")
    has_depth = np.isfinite(data[:, 2]) & (data[:, 2] > 0)
    skipped = int(np.sum(~has_depth))
    no_depth = f"no correspondences with a valid depth ({skipped} rows without one)"
    if not has_depth.any() and from_file:
        raise FileFormatError(correspondences, "", no_depth)
    if not has_depth.any():
        raise TooFewPointsError(f"correspondences: {no_depth}")
    data = data[has_depth]
    fit = fit_direct_matrix(
        data[:, 0:2], data[:, 2], data[:, 3:5], projector_size, model=model, threshold_px=threshold_px,
        robust=robust, seed=seed,
    )  # fmt: skip
    extra = {
        "mean_px": fit.mean_px,
        "threshold_px": fit.threshold_px,
        "ransac": bool(robust),
        "ransac_iterations": fit.ransac_iterations,
        "lm_iterations": fit.lm_iterations,
        "converged": fit.converged,
        "rows_without_depth": skipped,
    }
    width, height = projector_size
    return DirectCalibration(
        np.asarray(fit.model.M),
        width,
        height,
        fit.rms_px,
        int(fit.inliers.sum()),
        len(data),
        model,
        fit.model.distortion_dict(),
        extra,
    )
