"""Fitting the trifocal tensor of two cameras and a projector to pixel triplets, from a CSV file or arrays.

The CSV has a header row naming the columns ``x1,y1,x2,y2,x3,y3`` (the pixels of one point in views 1, 2
and 3; other columns are ignored) and one matched point per row. View 3 is usually the projector.
"""

import pathlib

import jax
import numpy as np
from jaxtyping import ArrayLike, Float

from ..fit import NonFiniteInputError
from ..fit import fit_trifocal as fit_trifocal_tensor
from ..io import FileFormatError, TrifocalCalibration
from ..io._csv_columns import read_csv_columns
from ._errors import SettingError

_COLUMNS = ("x1", "y1", "x2", "y2", "x3", "y3")
_MIN_TRIPLETS = 7  # the linear solver's 26 unknowns, four equations per triplet

PixelTriplets = tuple[Float[ArrayLike, "n 2"], Float[ArrayLike, "n 2"], Float[ArrayLike, "n 2"]]


def _read_triplets(path: str | pathlib.Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns ``x1 … y3`` of a CSV file as three ``(n, 2)`` arrays; errors name the file and line."""
    data, lines = read_csv_columns(path, _COLUMNS)
    non_finite = np.flatnonzero(~np.all(np.isfinite(data), axis=1))
    if non_finite.size:
        raise FileFormatError(path, f"line {lines[non_finite[0]]}", "non-finite value")
    if len(data) < _MIN_TRIPLETS:
        raise FileFormatError(
            path, "", f"the trifocal tensor needs at least {_MIN_TRIPLETS} correspondences, got {len(data)}"
        )
    return data[:, 0:2], data[:, 2:4], data[:, 4:6]


def fit_trifocal(
    correspondences: str | pathlib.Path | PixelTriplets,
    *,
    method: str = "gold",
    robust: bool | None = None,
    threshold_px: float = 3.0,
    seed: int = 0,
) -> TrifocalCalibration:
    """Fit the trifocal tensor of three views and return it as a ``diffprocam.trifocal/1`` record.

    This is the workflow (``diffprocam.fit_trifocal``, ``diffprocam.pipelines.fit_trifocal``): it reads
    the triplets and returns the record :func:`diffprocam.save` writes. The solver on arrays that it
    wraps, returning the tensor, cameras, points and residuals, is :func:`diffprocam.fit.fit_trifocal`.

    **Arguments:**
    - ``correspondences``: a CSV path (columns ``x1,y1,x2,y2,x3,y3``, any order, a header row), or a
      tuple of matched pixels ``(x1 (n, 2), x2 (n, 2), x3 (n, 2))``; at least 7 triplets.
    - ``method``: ``"linear"`` (Hartley & Zisserman alg. 16.1), ``"algebraic"`` (16.2) or ``"gold"``
      (16.3, maximum likelihood).
    - ``robust``: ``True`` always runs RANSAC, ``False`` uses every triplet, ``None`` switches to RANSAC
      when a first non-robust fit shows gross outliers.
    - ``threshold_px``: the inlier threshold on a triplet's 2-D RMS reprojection error, in pixels (about
      3σ of the matching noise).
    - ``seed``: RANSAC's seed.

    **Returns:** a :class:`~diffprocam.io.TrifocalCalibration`: ``T`` (``T[i][j][k] = T_i^jk``), the
    cameras ``P`` (``P[0] = [I | 0]``, a projective frame), ``rms_px`` (per-point 2-D RMS over the three
    views and the inliers), ``inliers``, ``n``, and in ``extra`` the ``method`` and whether it was
    ``robust``.

    **Raises:** :class:`SettingError` for a threshold that is not positive;
    :class:`~diffprocam.io.FileFormatError` naming the file and line for a bad CSV (a missing column, a
    non-finite value, fewer than 7 rows); for arrays, :class:`~diffprocam.fit.NonFiniteInputError`
    naming the view and row, and ``ValueError`` for wrong shapes or too few triplets.
    """
    jax.config.update("jax_enable_x64", True)
    if not threshold_px > 0:
        raise SettingError("threshold_px", f"expected a positive number of pixels, got {threshold_px}")
    if isinstance(correspondences, str | pathlib.Path):
        x1, x2, x3 = _read_triplets(correspondences)
    else:
        x1, x2, x3 = (np.asarray(x, dtype=np.float64) for x in correspondences)
        for name, x in (("x1", x1), ("x2", x2), ("x3", x3)):
            if x.ndim == 2 and not np.isfinite(x).all():  # other shapes are refused by the solver
                row = np.flatnonzero(~np.isfinite(x).all(axis=1))[0]
                raise NonFiniteInputError(f"{name}: row {row}: non-finite value")
    fit = fit_trifocal_tensor(x1, x2, x3, method=method, robust=robust, threshold_px=threshold_px, seed=seed)
    return TrifocalCalibration(
        np.asarray(fit.T),
        np.asarray(fit.P),
        float(fit.rms_px),
        int(np.sum(np.asarray(fit.inliers))),
        len(x1),
        {"method": method, "robust": fit.robust},
    )
