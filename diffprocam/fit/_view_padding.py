"""Board views of different sizes packed into fixed-size arrays, so that calibrations share compiled solvers.

The solver of :mod:`diffprocam.fit._lm` is compiled for the shapes of its inputs. Views are therefore
padded to a bucket size (:data:`VIEW_BUCKETS`: 10 views run as 12, 40 as 48) and the observations of
each view to one count, and masked out: every view count within a bucket, and every corner count,
runs the same program. Padding repeats real observations (of the same view, cyclically; padding views
copy view 0) rather than zeros, so that every padded residual stays finite and its masked-out zero
derivative is a zero, not a NaN.
"""

from typing import NamedTuple

import jax
import numpy as np
from jaxtyping import Float, PyTree

VIEW_BUCKETS = (4, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512)


def view_bucket(m: int) -> int:
    """The padded view count of ``m`` views: the smallest bucket that holds them (``m`` beyond the last)."""
    return next((b for b in VIEW_BUCKETS if b >= m), m)


class PaddedViews(NamedTuple):
    """**Fields:** ``arrays``: per input array, ``(m_pad, n, ...)``; ``point_mask`` ``(m_pad, n)``: 1 for
    a real observation of a real view; ``block_mask`` ``(m_pad,)``: 1 for a real view; ``m``: the
    number of real views."""

    arrays: tuple[np.ndarray, ...]
    point_mask: Float[np.ndarray, "m_pad n"]
    block_mask: Float[np.ndarray, " m_pad"]
    m: int


def pad_views(views: list[tuple[np.ndarray, ...]], n: int | None = None) -> PaddedViews:
    """Stack views of different observation counts into ``(m_pad, n, ...)`` arrays with masks.

    **Arguments:** ``views``: per view, a tuple of arrays with one row per observation (the board
    points and their pixels, say), at least one row; ``n``: observations per padded view (default:
    the most in any view).

    **Returns:** a :class:`PaddedViews` with ``m_pad = view_bucket(len(views))``.
    """
    m = len(views)
    m_pad = view_bucket(m)
    counts = np.array([len(view[0]) for view in views])
    n = int(counts.max()) if n is None else n
    arrays = tuple(np.zeros((m_pad, n, *np.shape(a)[1:])) for a in views[0])
    for i in range(m_pad):
        view = views[i if i < m else 0]
        fill = np.arange(n) % len(view[0])
        for out, a in zip(arrays, view, strict=True):
            out[i] = np.asarray(a)[fill]
    block_mask = (np.arange(m_pad) < m).astype(np.float64)
    point_mask = (np.arange(n)[None, :] < np.pad(counts, (0, m_pad - m))[:, None]).astype(np.float64)
    return PaddedViews(arrays, point_mask, block_mask, m)


def pad_blocks(blocks: PyTree, m_pad: int) -> PyTree:
    """Per-view parameters (every leaf with leading axis ``m``) padded to ``m_pad`` with view 0's."""
    return jax.tree_util.tree_map(
        lambda x: np.concatenate([np.asarray(x), np.repeat(np.asarray(x)[:1], m_pad - len(x), axis=0)]),
        blocks,
    )
