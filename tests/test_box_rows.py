"""The vector row of the rasteriser's box test against the same arithmetic one centre at a time."""

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba.core.errors import TypingError

from diffprocam.render._box_rows import LANES, fill_box_row


@numba.njit
def _row(zbuf, map_u, map_v, start, count, weights, steps, bounds, depth, content):
    fill_box_row(zbuf, map_u, map_v, start, count, weights, steps, bounds, depth, content)


def _reference(zbuf, map_u, map_v, start, count, weights, steps, bounds, depth, content):
    """The scalar path of ``mesh_raster._fill_box`` for the centres of one call, in Python floats (float64)."""
    (wb0, wc0, we0, wf0), (bx, cx, ex, fx), (lo_a, hi_a, lo_d, hi_d) = weights, steps, bounds
    za, dzb, dzc, zd, dzc_d, dzb_d = depth
    ua, us, va, vs, u_max, v_max = content
    z_flat, u_flat, v_flat = zbuf.reshape(-1), map_u.reshape(-1), map_v.reshape(-1)
    for i in range(min(count, LANES)):  # one call: at most LANES centres
        wb, wc, we, wf = wb0 + bx * i, wc0 + cx * i, we0 + ex * i, wf0 + fx * i
        if wb >= lo_a and wc >= lo_a and wb + wc <= hi_a:
            z, mu, mv = za + wb * dzb + wc * dzc, ua + us * wb, va + vs * wc
        elif wf >= lo_d and we >= lo_d and we + wf <= hi_d:
            z, mu, mv = zd + we * dzc_d + wf * dzb_d, ua + us * (1.0 - we), va + vs * (1.0 - wf)
        else:
            z, mu, mv = np.inf, 0.0, 0.0
        if z < float(z_flat[start + i]):
            z_flat[start + i] = z
            u_flat[start + i] = min(max(mu, 0.0), u_max)
            v_flat[start + i] = min(max(mv, 0.0), v_max)


def _quad_row(rng, count):
    """A row through a random quad (``mesh_raster._fill_box``'s coefficients), centres spanning it."""
    step = rng.uniform(0.15, 0.4, 4) * rng.choice([-1, 1], 4)
    start_weights = rng.uniform(-0.5, 1.0, 4) - step * count / 3
    slack_a, slack_d = rng.uniform(0.0, 0.1, 2)  # exaggerated, and different: a mixed-up bound shows
    bounds = (float(-slack_a), float(1.0 + slack_a), float(-slack_d), float(1.0 + slack_d))
    za, zd = rng.uniform(1.0, 3.0, 2)
    depth = (za, *rng.uniform(-0.05, 0.05, 2), zd, *rng.uniform(-0.05, 0.05, 2))
    # Content coordinates near both borders too, where the clamps act.
    ua = rng.choice([-1.0, 200.0, 511.0]) + rng.uniform(-1, 1)
    va = rng.choice([-1.0, 200.0, 423.0]) + rng.uniform(-1, 1)
    content = (float(ua), rng.uniform(0.5, 2), float(va), rng.uniform(0.5, 2), 511.0, 423.0)
    return tuple(float(w) for w in start_weights), tuple(float(s) for s in step), bounds, depth, content


@settings(deadline=None)  # the first example compiles
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 2 * LANES), column=st.integers(0, 40))
def test_a_vector_row_equals_the_scalar_test_bit_for_bit(seed, count, column):
    rng = np.random.default_rng(seed)
    H, W = 3, 48
    zbuf = rng.uniform(1.0, 3.0, (H, W)).astype(np.float32)
    zbuf[rng.random((H, W)) < 0.3] = np.inf  # some centres not drawn yet
    map_u = rng.uniform(0, 500, (H, W)).astype(np.float32)
    map_v = rng.uniform(0, 400, (H, W)).astype(np.float32)
    count = min(count, W - column)  # the row stays inside image row 1
    start = 1 * W + column
    row = _quad_row(rng, count)
    expected = [a.copy() for a in (zbuf, map_u, map_v)]
    got = [a.copy() for a in (zbuf, map_u, map_v)]
    for x in range(0, count, LANES):  # as the rasteriser calls it: LANES centres a call
        weights = tuple(w + s * x for w, s in zip(row[0], row[1], strict=True))
        _reference(*expected, start + x, count - x, weights, *row[1:])
        _row(*got, start + x, count - x, weights, *row[1:])
    for g, e, name in zip(got, expected, ("zbuf", "map_u", "map_v"), strict=True):
        np.testing.assert_array_equal(g, e, err_msg=name)


def test_lanes_past_the_row_are_neither_read_nor_written():
    # The row ends at the buffer's last element: lanes past it would be out of bounds, and must be masked.
    H, W = 2, 5
    zbuf = np.full((H, W), np.inf, np.float32)
    map_u = np.full((H, W), -1.0, np.float32)
    map_v = np.full((H, W), -1.0, np.float32)
    everywhere = ((0.25, 0.25, 0.25, 0.25), (0.0,) * 4, (-1e9, 1e9, -1e9, 1e9))
    _row(
        zbuf,
        map_u,
        map_v,
        H * W - 3,
        3,
        *everywhere,
        (1.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        (7.0, 0.0, 8.0, 0.0, 9.0, 9.0),
    )
    assert np.isinf(zbuf.reshape(-1)[:-3]).all() and (zbuf.reshape(-1)[-3:] == 1.0).all()
    assert (map_u.reshape(-1)[-3:] == 7.0).all() and (map_u.reshape(-1)[:-3] == -1.0).all()
    assert (map_v.reshape(-1)[-3:] == 8.0).all() and (map_v.reshape(-1)[:-3] == -1.0).all()


def test_ties_keep_what_was_drawn_first():
    zbuf = np.full((1, LANES), 2.0, np.float32)
    map_u = np.zeros((1, LANES), np.float32)
    map_v = np.zeros((1, LANES), np.float32)
    everywhere = ((0.25, 0.25, 0.25, 0.25), (0.0,) * 4, (-1e9, 1e9, -1e9, 1e9))
    _row(
        zbuf,
        map_u,
        map_v,
        0,
        LANES,
        *everywhere,
        (2.0, 0.0, 0.0, 2.0, 0.0, 0.0),
        (7.0, 0.0, 8.0, 0.0, 9.0, 9.0),
    )
    assert (map_u == 0.0).all() and (map_v == 0.0).all()


def test_wrong_arrays_or_tuples_are_typing_errors():
    row = ((0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 6, (0.0,) * 6)
    good = np.zeros((2, 8), np.float32)
    with pytest.raises(TypingError, match="zbuf must be a C-contiguous float32"):
        _row(np.zeros((2, 8)), good, good, 0, 1, *row)
    with pytest.raises(TypingError, match="map_u must be a C-contiguous float32"):
        _row(good, np.zeros((2, 16), np.float32)[:, ::2], good, 0, 1, *row)
    with pytest.raises(TypingError, match="depth must be a tuple of 6 floats"):
        _row(good, good, good, 0, 1, *row[:3], (0.0,) * 5, row[4])
