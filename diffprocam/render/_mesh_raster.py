"""Z-buffered rasterisation of a depth mesh in projector space, on the CPU (compiled with numba).

The depth image is a triangle mesh: each 2×2 block of depth pixels ``a = (u, v)``, ``b = (u+1, v)``,
``c = (u, v+1)``, ``d = (u+1, v+1)`` is a quad split into the triangles ``(a, b, c)`` and ``(d, c, b)``,
whose vertices have been taken to the projector (``pu, pv``: projector pixel, ``pz``: projector depth).
Every projector pixel centre (integer coordinates, DESIGN §1) inside a triangle is lit by the front-most
one (smallest ``pz``, interpolated linearly), and records the camera coordinate that lights it
(barycentric interpolation of the vertices' camera pixels): the result is a *lookup map* for
``cv2.remap``.

What is not rasterised, so that nothing is lit where the camera cannot see (Kinect report §4.4, the
geometry shader): quads with a vertex without depth, quads whose depth range exceeds
``max_depth_jump`` relative (they span an occlusion), and quads seen from behind by the projector
(flipped orientation: the projector cannot light the side the camera sees).

*Half-pixel rule.* Each depth pixel stands for the surface within half a pixel of its centre. Where a
quad is dropped, the mesh would stop at the last pixel centre and leave a band of half a depth pixel
unlit along every occlusion edge and the image border (a visible seam around every object). So each
valid corner of a dropped quad also rasterises its quarter of the quad, the ``½ × ½`` camera square
next to it, through the affine model of its own surface (the finite differences to its continuous
neighbours): surfaces reach halfway across the gap, and at an occlusion the z-test keeps the front one.

*Two ways to fill.* A quad or corner square whose bounding box holds at most 64 pixel centres (a
Kinect pixel covers a few projector pixels) tests each centre against its two triangles, with
barycentric weights stepped along the row; larger polygons are scan-converted row by row. Testing costs
a few operations per centre and no set-up, and is the faster of the two for a Kinect's depth mesh on a
projector: with a quad 3–4 pixels across, edge and span set-up and the mispredicted ends of 2-pixel runs
cost more than the centres a box wastes. Boxes four or more centres wide are tested a row at a time in
vector code (:mod:`~diffprocam.render._box_rows`).

*Merged blocks.* A quad costs its set-up more than its pixels, so where the surface is
smooth a 2×2 block of quads is drawn as one quad through its four corners: when every inner vertex
lies within ``merge_tol`` projector pixels of where the block's quad puts it, which moves no
projector pixel's content by more than that. Where the quads are smaller than a projector pixel or
two (a depth image as sharp as the projector), four merged 2×2 blocks are merged again into a 4×4
block, within the same tolerance, if it spans at most 7 projector pixels (its box then holds at most
8 × 8 centres, a vector each row). The vertices inside merged edges are moved onto the edges, so a
merged block and a neighbouring quad or smaller block share their edge exactly (no T-junction
cracks). On a noise-free or filtered depth image almost every block merges; raw sensor noise (a
millimetre moves a Kinect's mesh by about a tenth of a projector pixel) keeps the quads.

*Why numba, not XLA.* XLA's CPU backend runs scatters serially, an element at a time, and a hole-free
z-buffer needs about three fragments per projector pixel (millions a frame): far over a frame budget.
A compiled loop spends only a few instructions on a fragment. The rows of the projector are split into
bands, one thread each; a band visits only the depth rows whose triangles can reach it, and owns its
pixels, so there are no races and the result does not depend on the number of threads (ties in depth keep
the first triangle in mesh order). On an accelerator, :func:`~diffprocam.render.forward_warp_lookup`
does the same job in JAX.
"""

import math

import numba
import numpy as np

from ._box_rows import LANES, fill_box_row

_EPS = 1e-4  # slack in pixels: pixel centres on a shared edge are taken by both triangles, never neither
_MERGE_Z_TOL = 1e-3  # relative depth error a merged block may make (it only orders surfaces)
_BLOCK4_EXTENT = 7.0  # 4×4 blocks merge only when narrower and shorter (projector pixels): one vector a row
_BOX_MAX = 64  # quads whose box holds at most this many pixel centres test each one (_fill_box)
_ROW_MIN = 4  # boxes at least this many centres wide are tested a row at a time (fill_box_row)
_UNLIT = np.float32(-1e4)  # lookup coordinate of an unlit pixel: far outside, so cv2.remap fills it black
# A polygon record (a triangle, or a convex quad of two triangles): vertex count, the vertices' projector
# x, y in order round the polygon, and two affine models (camera u, v and projector z over the projector
# pixel: f = f0 + fx·x + fy·y) — model A where s0 + sx·x + sy·y ≥ 0 (the split line), else model B.
_N, _XY, _A, _B, _S, _RECORD = 0, 1, 9, 18, 27, 30


@numba.njit(inline="always", error_model="numpy")
def _edge(ax, ay, bx, by):
    """Edge ``a → b`` of a polygon as the bounds it puts on a row's span: ``x ≥ lc + lk·y`` and
    ``x ≤ hc + hk·y`` (one of them vacuous, ``∓inf``; both for a horizontal edge, which bounds only
    the rows — the bounding box does that), widened by the slack.

    The vertices go round so that the inside lies at ``(y − a_y)·e_x − (x − a_x)·e_y ≥ 0``, ``e = b − a``.
    Bounds as coefficients, not a flag, keep the per-row work free of branches (they mispredict).
    """
    ey = by - ay
    if ey == 0.0:
        return -np.inf, 0.0, np.inf, 0.0
    k = (bx - ax) / ey
    c = ax - ay * k
    if ey > 0.0:
        return -np.inf, 0.0, c + _EPS, k
    return c - _EPS, k, np.inf, 0.0


@numba.njit(inline="always", error_model="numpy")
def _put_affine(polys, n, at, x0, y0, ex1, ey1, ex2, ey2, inv, f0, f1, f2):
    """``f0 + fx·x + fy·y`` through three vertices' values (``e1, e2``: edges from vertex 0)."""
    fx = ((f1 - f0) * ey2 - (f2 - f0) * ey1) * inv
    fy = ((f2 - f0) * ex1 - (f1 - f0) * ex2) * inv
    polys[n, at] = f0 - fx * x0 - fy * y0
    polys[n, at + 1] = fx
    polys[n, at + 2] = fy


@numba.njit(inline="always", error_model="numpy")
def _put_model(polys, n, at, x0, y0, u0, v0, z0, x1, y1, u1, v1, z1, x2, y2, u2, v2, z2):
    """The affine model of a triangle's camera ``u, v`` and projector ``z`` (exact on a triangle)."""
    ex1, ey1, ex2, ey2 = x1 - x0, y1 - y0, x2 - x0, y2 - y0
    area = ex1 * ey2 - ex2 * ey1
    inv = 1.0 / area if area != 0.0 else 0.0
    _put_affine(polys, n, at, x0, y0, ex1, ey1, ex2, ey2, inv, u0, u1, u2)
    _put_affine(polys, n, at + 3, x0, y0, ex1, ey1, ex2, ey2, inv, v0, v1, v2)
    _put_affine(polys, n, at + 6, x0, y0, ex1, ey1, ex2, ey2, inv, z0, z1, z2)


@numba.njit(inline="always", error_model="numpy")
def _put_vertices(polys, n, count, x0, y0, x1, y1, x2, y2, x3, y3):
    polys[n, _N] = count
    polys[n, 1], polys[n, 2], polys[n, 3], polys[n, 4] = x0, y0, x1, y1
    polys[n, 5], polys[n, 6], polys[n, 7], polys[n, 8] = x2, y2, x3, y3


@numba.njit(inline="always", error_model="numpy")
def _put_split(polys, n, s0, sx, sy):
    polys[n, _S], polys[n, _S + 1], polys[n, _S + 2] = s0, sx, sy


@numba.njit(inline="always", error_model="numpy")
def _put_triangle(polys, n, x0, y0, u0, v0, z0, x1, y1, u1, v1, z1, x2, y2, u2, v2, z2):
    _put_vertices(polys, n, 3, x0, y0, x1, y1, x2, y2, x2, y2)
    _put_model(polys, n, _A, x0, y0, u0, v0, z0, x1, y1, u1, v1, z1, x2, y2, u2, v2, z2)
    for k in range(9):
        polys[n, _B + k] = polys[n, _A + k]
    _put_split(polys, n, 1.0, 0.0, 0.0)  # model A everywhere


@numba.njit(inline="always", error_model="numpy")
def _put_quad(polys, n, xa, ya, za, xb, yb, zb, xc, yc, zc, xd, yd, zd, u, v, s):
    """Quad ``a = (u, v)``, ``b = (u+s, v)``, ``c = (u, v+s)``, ``d = (u+s, v+s)`` (``s``: 1, or 2 for a
    merged block) as one polygon ``a, b, d, c`` if convex (one record: fewer edge set-ups and rows than
    two triangles), else as its triangles ``(a, b, c)`` and ``(d, c, b)``; returns the records written."""
    e1 = (xb - xa) * (yd - yb) - (yb - ya) * (xd - xb)  # turn at b, d, c, a: one sign when convex
    e2 = (xd - xb) * (yc - yd) - (yd - yb) * (xc - xd)
    e3 = (xc - xd) * (ya - yc) - (yc - yd) * (xa - xc)
    e4 = (xa - xc) * (yb - ya) - (ya - yc) * (xb - xa)
    convex = (e1 > 0 and e2 > 0 and e3 > 0 and e4 > 0) or (e1 < 0 and e2 < 0 and e3 < 0 and e4 < 0)
    if not convex:
        _put_triangle(polys, n, xa, ya, u, v, za, xb, yb, u + s, v, zb, xc, yc, u, v + s, zc)
        _put_triangle(polys, n + 1, xd, yd, u + s, v + s, zd, xc, yc, u, v + s, zc, xb, yb, u + s, v, zb)
        return 2
    _put_vertices(polys, n, 4, xa, ya, xb, yb, xd, yd, xc, yc)
    _put_model(polys, n, _A, xa, ya, u, v, za, xb, yb, u + s, v, zb, xc, yc, u, v + s, zc)
    _put_model(polys, n, _B, xd, yd, u + s, v + s, zd, xc, yc, u, v + s, zc, xb, yb, u + s, v, zb)
    # The diagonal b–c, signed positive on a's side.
    sx, sy = yc - yb, xb - xc
    s0 = -(sx * xb + sy * yb)
    if s0 + sx * xa + sy * ya < 0:
        s0, sx, sy = -s0, -sx, -sy
    _put_split(polys, n, s0, sx, sy)
    return 1


@numba.njit(inline="always", error_model="numpy")
def _continuous(ok, depth, r0, c0, r1, c1, jump):
    """Whether the mesh edge between depth pixels ``(r0, c0)`` and ``(r1, c1)`` lies on one surface."""
    h, w = depth.shape
    if r1 < 0 or r1 >= h or c1 < 0 or c1 >= w or not ok[r1, c1]:
        return False
    a, b = depth[r0, c0], depth[r1, c1]
    return max(a, b) <= min(a, b) * (1.0 + jump)


@numba.njit(error_model="numpy", _nrt=False)  # see _dropped_quad
def _corner_square(
    r, c, sr, sc, pu, pv, pz, merged, merged4, levels, depth, ok, jump, orientation, W, y_lo, y_hi, max_extent, sx, sy,
    u_max, v_max, map_u, map_v, zbuf, tris, n,
):  # fmt: skip
    """The ``½ × ½`` camera square of valid pixel ``(r, c)`` towards ``(r + sr, c + sc)``, on the pixel's
    own surface, in projector rows ``[y_lo, y_hi)``: box-tested here when it holds few pixel centres (the
    usual case: a quarter of a depth pixel), else appended to ``tris`` as two triangles; returns the new
    triangle count.

    The surface's affine model comes from the differences to continuous neighbours, towards the square
    where that edge is continuous, else away from it. Squares seen from behind or stretched wider than
    ``max_extent`` are dropped, as the mesh's triangles are.
    """
    if _continuous(ok, depth, r, c, r, c + sc, jump):
        n1 = c + sc
    elif _continuous(ok, depth, r, c, r, c - sc, jump):
        n1 = c - sc
    else:
        return n
    if _continuous(ok, depth, r, c, r + sr, c, jump):
        n2 = r + sr
    elif _continuous(ok, depth, r, c, r - sr, c, jump):
        n2 = r - sr
    else:
        return n
    # Corners 0 (the pixel), 1 (half a pixel along u, towards the square), 2 (along v) and 3, as the mesh
    # quad's a, b, c, d.
    hu, hv = 0.5 * sc / (n1 - c), 0.5 * sr / (n2 - r)
    x0, y0, z0 = _vertex(pu, pv, pz, merged, merged4, levels, r, c)
    xu, yu, zu = _vertex(pu, pv, pz, merged, merged4, levels, r, n1)
    xv, yv, zv = _vertex(pu, pv, pz, merged, merged4, levels, n2, c)
    x1, y1, z1 = x0 + hu * (xu - x0), y0 + hu * (yu - y0), z0 + hu * (zu - z0)
    bx, by, bz = hv * (xv - x0), hv * (yv - y0), hv * (zv - z0)
    x2, y2, z2, x3, y3, z3 = x0 + bx, y0 + by, z0 + bz, x1 + bx, y1 + by, z1 + bz
    # Same camera-space winding as the mesh's triangles: a parallelogram's two have one orientation.
    if not ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)) * orientation * sc * sr > 0.0:
        return n  # seen from behind, or degenerate
    if (
        max(x0, x1, x2, x3) - min(x0, x1, x2, x3) > max_extent
        or max(y0, y1, y2, y3) - min(y0, y1, y2, y3) > max_extent
    ):
        return n
    left, top, right, bottom, boxed = _box(x0, y0, x1, y1, x2, y2, x3, y3, W, y_lo, y_hi)
    cu, cv = c + 0.5 * sc, r + 0.5 * sr
    if boxed:
        if top <= bottom and left <= right:
            _fill_box(
                left, top, right, bottom, x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3, float(c), float(r),
                0.5 * sc, 0.5 * sr, sx, sy, u_max, v_max, map_u, map_v, zbuf,
            )  # fmt: skip
        return n
    if sc * sr > 0:
        _put_triangle(tris, n, x0, y0, c, r, z0, x1, y1, cu, r, z1, x2, y2, c, cv, z2)
        _put_triangle(tris, n + 1, x3, y3, cu, cv, z3, x2, y2, c, cv, z2, x1, y1, cu, r, z1)
    else:
        _put_triangle(tris, n, x0, y0, c, r, z0, x2, y2, c, cv, z2, x1, y1, cu, r, z1)
        _put_triangle(tris, n + 1, x3, y3, cu, cv, z3, x1, y1, cu, r, z1, x2, y2, c, cv, z2)
    return n + 2


@numba.njit(inline="always", error_model="numpy")
def _kept_row(r, pu, pv, depth, ok, col_lo, col_hi, jump, orientation, kept):
    """Which quads of quad row ``r`` are rasterised (``kept[r]``): every vertex measured, no depth jump,
    both triangles facing the projector. A branch-free pass, which the compiler vectorises; deciding
    per quad inside the rasteriser's loop cost more than the rasterising.

    Only quads next to a near pixel of depth rows ``r − 1`` to ``r + 2`` are looked at (those the quad walk
    and the merge test read; the others are not kept): at 1920×1080, half the depth camera's field lies
    outside the projector's.
    """
    h, w = depth.shape
    lo, hi = w, -1
    for i in range(max(r - 1, 0), min(r + 2, h - 1) + 1):
        lo, hi = min(lo, col_lo[i]), max(hi, col_hi[i])
    lo, hi = max(lo - 2, 0), min(hi + 1, w - 2)
    r0, r1 = np.uint64(r), np.uint64(r + 1)  # unsigned: no wrap-around test per access
    for c in range(lo):
        kept[r0, np.uint64(c)] = False
    for c in range(max(hi + 1, lo), w - 1):
        kept[r0, np.uint64(c)] = False
    for c in range(lo, hi + 1):
        c0, c1 = np.uint64(c), np.uint64(c + 1)
        za, zb, zc, zd = depth[r0, c0], depth[r0, c1], depth[r1, c0], depth[r1, c1]
        x0, y0, x1, y1 = pu[r0, c0], pv[r0, c0], pu[r0, c1], pv[r0, c1]
        x2, y2, x3, y3 = pu[r1, c0], pv[r1, c0], pu[r1, c1], pv[r1, c1]
        lower = ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)) * orientation
        upper = ((x2 - x3) * (y1 - y3) - (x1 - x3) * (y2 - y3)) * orientation
        z_hi = max(max(za, zb), max(zc, zd))
        z_lo = min(min(za, zb), min(zc, zd))
        kept[r0, c0] = (
            ok[r0, c0] & ok[r0, c1] & ok[r1, c0] & ok[r1, c1]
            & (z_hi <= z_lo * (1.0 + jump)) & (lower > 0) & (upper > 0)
        )  # fmt: skip


@numba.njit(inline="always", error_model="numpy")
def _chord_offset(qu, qv, qz, rm, cm, r0, c0, r1, c1, z_scale):
    """How far vertex ``(rm, cm)`` lies from the midpoint of vertices ``(r0, c0)`` and ``(r1, c1)``: the
    larger of its projector pixel offsets, or its depth offset times ``z_scale`` (pixels per unit of
    depth) where that is larger."""
    m, a, b = (np.uint64(rm), np.uint64(cm)), (np.uint64(r0), np.uint64(c0)), (np.uint64(r1), np.uint64(c1))
    du = qu[m] - 0.5 * (qu[a] + qu[b])
    dv = qv[m] - 0.5 * (qv[a] + qv[b])
    dz = qz[m] - 0.5 * (qz[a] + qz[b])
    return max(abs(du), abs(dv), abs(dz) * z_scale)


@numba.njit(inline="always", error_model="numpy")
def _block_offset(pu, pv, pz, r, c, s, tol, z_tol, limit):
    """The largest :func:`_chord_offset` of the five vertices at the midpoints of the ``s × s`` block of
    quads at ``(r, c)`` (its edges' midpoints and its centre, on the diagonal ``(r, c + s)–(r + s, c)``),
    the centre's first: ``inf`` when the centre alone is more than ``limit`` off (on raw sensor depth,
    almost every block). Depth counts relative to the block's first corner: ``z_tol`` of it weighs as
    ``tol`` pixels."""
    h = s >> 1
    z_scale = tol / (z_tol * pz[np.uint64(r), np.uint64(c)])
    centre = _chord_offset(pu, pv, pz, r + h, c + h, r, c + s, r + s, c, z_scale)
    if not centre <= limit:
        return np.inf
    return max(
        centre,
        _chord_offset(pu, pv, pz, r, c + h, r, c, r, c + s, z_scale),
        _chord_offset(pu, pv, pz, r + s, c + h, r + s, c, r + s, c + s, z_scale),
        _chord_offset(pu, pv, pz, r + h, c, r, c, r + s, c, z_scale),
        _chord_offset(pu, pv, pz, r + h, c + s, r, c + s, r + s, c + s, z_scale),
    )


@numba.njit(inline="always", error_model="numpy")
def _merged_row(R, pu, pv, pz, kept, col_lo, col_hi, tol, z_tol, max_extent, merged, offset):
    """Which 2×2 blocks of kept quads in block row ``R`` are drawn as one quad (``merged[R]``), and how far
    that moves their inner vertices (``offset[R]``, projector pixels; only where merged).

    Block ``(R, C)`` holds quads ``2R, 2R + 1`` × ``2C, 2C + 1``. On a smooth surface its five inner
    vertices (the edge midpoints and the centre, on the merged quad's edges and diagonal) lie within
    ``tol`` projector pixels of the midpoints of the corners they sit between: drawn as one quad, no
    pixel's camera coordinate moves by more than that, and a quarter of the quads and fewer, longer
    rows are set up. Only blocks with a near pixel (see :func:`_valid_row`) are looked at, and blocks
    wider or taller than ``max_extent`` are left to their quads.
    """
    r = 2 * R
    c_lo = min(col_lo[r], col_lo[r + 1], col_lo[r + 2]) // 2
    c_hi = min(max(col_hi[r], col_hi[r + 1], col_hi[r + 2]) // 2, merged.shape[1] - 1)
    merged[R] = False
    for C in range(c_lo, c_hi + 1):
        c = 2 * C
        worst = _block_offset(pu, pv, pz, r, c, 2, tol, z_tol, tol)
        if not worst <= tol:
            continue
        offset[R, C] = worst
        merged[R, C] = (
            kept[r, c] & kept[r, c + 1] & kept[r + 1, c] & kept[r + 1, c + 1]
            & (max(abs(pu[r, c] - pu[r + 2, c + 2]), abs(pu[r, c + 2] - pu[r + 2, c])) < max_extent)
            & (max(abs(pv[r, c] - pv[r + 2, c + 2]), abs(pv[r, c + 2] - pv[r + 2, c])) < max_extent)
        )  # fmt: skip


@numba.njit(inline="always", error_model="numpy")
def _merged4_row(R4, pu, pv, pz, merged, offset, col_lo, col_hi, tol, z_tol, extent, merged4):
    """Which 4×4 blocks of quads in row ``R4`` are drawn as one quad (``merged4[R4]``): those whose four
    2×2 blocks are merged, no wider or taller than ``extent`` projector pixels.

    Where the quads are smaller than a projector pixel or two (a depth image as sharp as the projector),
    a 2×2 block still covers only a few pixel centres, and its set-up costs more than they do; a 4×4
    block fills a box of up to 8 × 8 centres a vector row at a time. Its inner vertices' offset from
    its chords is at most the 2×2 blocks' own offset plus that of their corners from the 4×4 block's
    chords (the 2×2 blocks' triangles each lie within one of the 4×4 block's, on which its model is
    affine), so the pair must stay within ``tol``.
    """
    r, R, wb4 = 4 * R4, 2 * R4, merged4.shape[1]
    c_lo = min(col_lo[r], col_lo[r + 1], col_lo[r + 2], col_lo[r + 3], col_lo[r + 4]) // 4
    c_hi = min(max(col_hi[r], col_hi[r + 1], col_hi[r + 2], col_hi[r + 3], col_hi[r + 4]) // 4, wb4 - 1)
    merged4[R4] = False
    for C4 in range(c_lo, c_hi + 1):
        c, C = 4 * C4, 2 * C4
        # Its top edge first, alone: where the quads are a few pixels across, it is already too long.
        if not (abs(pu[r, c + 4] - pu[r, c]) < extent and abs(pv[r, c + 4] - pv[r, c]) < extent):
            continue
        if not (merged[R, C] & merged[R, C + 1] & merged[R + 1, C] & merged[R + 1, C + 1]):
            continue
        xs = (pu[r, c], pu[r, c + 4], pu[r + 4, c], pu[r + 4, c + 4])
        ys = (pv[r, c], pv[r, c + 4], pv[r + 4, c], pv[r + 4, c + 4])
        if not (max(xs) - min(xs) < extent and max(ys) - min(ys) < extent):
            continue
        children = max(offset[R, C], offset[R, C + 1], offset[R + 1, C], offset[R + 1, C + 1])
        merged4[R4, C4] = _block_offset(pu, pv, pz, r, c, 4, tol, z_tol, tol - children) + children <= tol


@numba.njit(inline="always", error_model="numpy")
def _block_edge(merged, s, i, j):
    """Whether vertex ``(i, j)`` lies inside an edge (not at a corner) of a merged ``s × s`` block
    (``merged``: its blocks): 1 on a horizontal edge, 2 on a vertical one, else 0."""
    hb, wb = merged.shape
    m = s - 1
    R, C = i // s, j // s
    if (i & m) == 0 and (j & m) != 0:  # on a horizontal block edge: top of block R, bottom of R − 1
        if C < wb and ((R < hb and merged[R, C]) or (R > 0 and merged[R - 1, C])):
            return 1
    elif (i & m) != 0 and (j & m) == 0:  # on a vertical block edge: left of block C, right of C − 1
        if R < hb and ((C < wb and merged[R, C]) or (C > 0 and merged[R, C - 1])):
            return 2
    return 0


@numba.njit(inline="always", error_model="numpy")
def _on_edge(pu, pv, pz, i0, j0, i1, j1, t):
    """The point a fraction ``t`` of the way from vertex ``(i0, j0)`` to vertex ``(i1, j1)``."""
    return (
        np.float32(pu[i0, j0] + t * (pu[i1, j1] - pu[i0, j0])),
        np.float32(pv[i0, j0] + t * (pv[i1, j1] - pv[i0, j0])),
        np.float32(pz[i0, j0] + t * (pz[i1, j1] - pz[i0, j0])),
    )


@numba.njit(inline="always", error_model="numpy")
def _vertex4(pu, pv, pz, merged4, levels, i, j):
    """Vertex ``(i, j)``, moved onto the edge of a merged 4×4 block it lies inside (``levels == 4``)."""
    edge = _block_edge(merged4, 4, i, j) if levels == 4 else 0
    if edge == 1:
        return _on_edge(pu, pv, pz, i, j & ~3, i, (j & ~3) + 4, 0.25 * (j & 3))
    if edge == 2:
        return _on_edge(pu, pv, pz, i & ~3, j, (i & ~3) + 4, j, 0.25 * (i & 3))
    return pu[i, j], pv[i, j], pz[i, j]


@numba.njit(error_model="numpy", _nrt=False)  # not inlined: at its seven call sites it made compiling slow
def _snapped_vertex(pu, pv, pz, merged, merged4, levels, i, j):
    """Vertex ``(i, j)`` moved onto the edge of the merged block it lies inside (see :func:`_vertex`)."""
    if levels == 4 and _block_edge(merged4, 4, i, j):
        return _vertex4(pu, pv, pz, merged4, levels, i, j)
    edge = _block_edge(merged, 2, i, j)
    i0, j0, i1, j1 = (i, j - 1, i, j + 1) if edge == 1 else (i - 1, j, i + 1, j)
    x0, y0, z0 = _vertex4(pu, pv, pz, merged4, levels, i0, j0)
    x1, y1, z1 = _vertex4(pu, pv, pz, merged4, levels, i1, j1)
    return np.float32(0.5 * (x0 + x1)), np.float32(0.5 * (y0 + y1)), np.float32(0.5 * (z0 + z1))


@numba.njit(inline="always", error_model="numpy")
def _vertex(pu, pv, pz, merged, merged4, levels, i, j):
    """Vertex ``(i, j)`` of the mesh as drawn: where blocks are merged (``levels``: 1 none, 2 some 2×2
    blocks, 4 some 4×4 ones too), a vertex inside a merged block's edge is moved onto that edge (by less
    than the merge tolerance).

    Where a merged block meets a quad or smaller block that is not merged, the vertex between them
    would be a T-junction, and the sliver between the merged edge and the neighbour's two edges a crack
    of unlit pixel centres; on the straight edge, both sides share it exactly. A 4×4 block's corners
    never move; a 2×2 block's may lie inside a 4×4 block's edge, and its edges run between its corners
    as drawn. Worked out per vertex drawn, not in a copy of the mesh: writing and re-reading a copy of
    every vertex costs more than moving the few that lie inside merged edges.
    """
    if levels >= 2 and ((levels == 4 and _block_edge(merged4, 4, i, j)) or _block_edge(merged, 2, i, j)):
        return _snapped_vertex(pu, pv, pz, merged, merged4, levels, i, j)
    return pu[i, j], pv[i, j], pz[i, j]


# Without numba's reference counting (_nrt=False: these functions allocate nothing): a call otherwise
# increments and decrements the count of each of its ten array arguments, atomically, and the two bands'
# threads share those counts, so the updates contend between cores: on sensor depth, where many quads are
# dropped, they would take most of the dropped quads' time.
@numba.njit(error_model="numpy", _nrt=False)
def _dropped_quad(
    r, c, pu, pv, pz, merged, merged4, levels, depth, ok, jump, orientation, W, y_lo, y_hi, max_extent, sx, sy,
    u_max, v_max, map_u, map_v, zbuf, tris,
):  # fmt: skip
    """The corner squares of the valid vertices of dropped quad ``(r, c)`` (−1 and ``h − 1``/``w − 1``:
    the half-pixel border): small ones filled, larger ones written to ``tris``; returns their triangle
    count."""
    h, w = depth.shape
    n = 0
    for dr in range(2):
        for dc in range(2):
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and ok[rr, cc]:
                n = _corner_square(
                    rr, cc, 1 - 2 * dr, 1 - 2 * dc, pu, pv, pz, merged, merged4, levels, depth, ok, jump, orientation, W,
                    y_lo, y_hi, max_extent, sx, sy, u_max, v_max, map_u, map_v, zbuf, tris, n,
                )  # fmt: skip
    return n


@numba.njit(inline="always", error_model="numpy")
def _box(x0, y0, x1, y1, x2, y2, x3, y3, W, y_lo, y_hi):
    """The pixel centres within a quad's vertices, ``left, top, right, bottom`` (image columns, band rows
    ``[y_lo, y_hi)``; empty when ``top > bottom`` or ``left > right``), and whether they are few enough
    to test each one (:func:`_fill_box`) rather than scan-convert: decided on the whole box, unclipped, so
    that every band takes the same path for a quad (the result does not depend on the number of bands)
    and a quad stretched far beyond the image's edge is left to the scan conversion, which drops it.
    """
    top = int(math.ceil(min(y0, y1, y2, y3) - _EPS))
    bottom = int(math.floor(max(y0, y1, y2, y3) + _EPS))
    left = int(math.ceil(min(x0, x1, x2, x3) - _EPS))
    right = int(math.floor(max(x0, x1, x2, x3) + _EPS))
    boxed = (bottom - top + 1) * (right - left + 1) <= _BOX_MAX
    return max(left, 0), max(top, y_lo), min(right, W - 1), min(bottom, y_hi - 1), boxed


@numba.njit(inline="always", error_model="numpy")
def _barycentric(x0, y0, x1, y1, x2, y2):
    """The weights of vertices 1 and 2 of triangle ``(0, 1, 2)`` as affine functions of the pixel,
    ``w = w0 + wx·x + wy·y`` (six coefficients), and the slack that takes pixel centres on an edge."""
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    inv = 1.0 / area
    ax, ay = (y2 - y0) * inv, (x0 - x2) * inv  # weight of vertex 1
    bx, by = (y0 - y1) * inv, (x1 - x0) * inv  # weight of vertex 2
    return -(x0 * ax + y0 * ay), ax, ay, -(x0 * bx + y0 * by), bx, by, _EPS / math.sqrt(abs(area))


@numba.njit(inline="always", error_model="numpy")
def _fill_box(
    left, top, right, bottom, xa, ya, za, xb, yb, zb, xc, yc, zc, xd, yd, zd, u, v, su, sv, sx, sy, u_max, v_max,
    map_u, map_v, zbuf,
):  # fmt: skip
    """The pixel centres of box ``[left, right] × [top, bottom]`` against quad ``a b c d`` (camera
    ``a = (u, v)``, ``b = (u + su, v)``, ``c = (u, v + sv)``, ``d = (u + su, v + sv)``): the barycentric
    coordinates in ``(a, b, c)``, else in ``(d, c, b)``; z-tested where inside either.

    For a quad over only a few pixel centres (a dense depth image, a small projector) this beats scan
    conversion: no edge set-up, no span per row. A box at least ``_ROW_MIN`` centres wide is tested a row
    at a time in vector code (:func:`~diffprocam.render._box_rows.fill_box_row`, the same arithmetic);
    narrower ones, a quad over a pixel or two, one centre at a time.
    """
    b0, bx, by, c0, cx, cy, slack_a = _barycentric(xa, ya, xb, yb, xc, yc)  # in (a, b, c): weights of b, c
    e0, ex, ey, f0, fx, fy, slack_d = _barycentric(xd, yd, xc, yc, xb, yb)  # in (d, c, b): weights of c, b
    # Content coordinates are affine in the weights: (u + su·w + ½)·sx − ½.
    ua, us = (u + 0.5) * sx - 0.5, su * sx
    va, vs = (v + 0.5) * sy - 0.5, sv * sy
    dzb, dzc, dzb_d, dzc_d = zb - za, zc - za, zb - zd, zc - zd
    hi_a, hi_d = 1.0 + slack_a, 1.0 + slack_d
    if right - left + 1 >= _ROW_MIN:
        W = zbuf.shape[1]
        steps, bounds = (bx, cx, ex, fx), (-slack_a, hi_a, -slack_d, hi_d)
        depth, content = (za, dzb, dzc, zd, dzc_d, dzb_d), (ua, us, va, vs, u_max, v_max)
        for y in range(top, bottom + 1):
            for x in range(left, right + 1, LANES):
                px, py = float(x), float(y)
                weights = (
                    b0 + bx * px + by * py,
                    c0 + cx * px + cy * py,
                    e0 + ex * px + ey * py,
                    f0 + fx * px + fy * py,
                )
                fill_box_row(
                    zbuf, map_u, map_v, y * W + x, right + 1 - x, weights, steps, bounds, depth, content
                )
        return
    row0, col0 = np.uint64(top), np.uint64(left)  # unsigned indices: no wrap-around test per access
    x0 = float(left)
    for j in range(bottom - top + 1):
        y = float(top + j)
        row = row0 + np.uint64(j)
        # The weights at the row's first centre, then stepped along the row. The step is a floating-point
        # induction: LLVM then leaves this loop of a few centres scalar (vectorised 8-wide, its per-quad
        # broadcasts and spills cost more than the few centres of a sensor-depth quad gain).
        wb, wc = b0 + bx * x0 + by * y, c0 + cx * x0 + cy * y
        we, wf = e0 + ex * x0 + ey * y, f0 + fx * x0 + fy * y
        for i in range(right - left + 1):
            col = col0 + np.uint64(i)
            if wb >= -slack_a and wc >= -slack_a and wb + wc <= hi_a:
                z, mu, mv = za + wb * dzb + wc * dzc, ua + us * wb, va + vs * wc
            elif wf >= -slack_d and we >= -slack_d and we + wf <= hi_d:  # offsets from a: 1 − we, 1 − wf
                z, mu, mv = zd + we * dzc_d + wf * dzb_d, ua + us * (1.0 - we), va + vs * (1.0 - wf)
            else:
                z, mu, mv = np.inf, 0.0, 0.0
            if z < zbuf[row, col]:
                zbuf[row, col] = z
                map_u[row, col] = min(max(mu, 0.0), u_max)
                map_v[row, col] = min(max(mv, 0.0), v_max)
            wb += bx
            wc += cx
            we += ex
            wf += fx


@numba.njit(inline="always", error_model="numpy")
def _fill_run(y, x0, x1, u0, ux, uy, v0, vx, vy, z0, zx, zy, u_max, v_max, map_u, map_v, zbuf):
    """Pixels ``x0..x1`` of row ``y`` under one affine model, z-tested; the model is stepped along the row."""
    z, u, v = z0 + zx * x0 + zy * y, u0 + ux * x0 + uy * y, v0 + vx * x0 + vy * y
    row = np.uint64(y)  # unsigned indices: no negative-index wrap-around test per access
    for x in range(x0, x1 + 1):
        col = np.uint64(x)
        if z < zbuf[row, col]:
            zbuf[row, col] = z
            map_u[row, col] = min(max(u, 0.0), u_max)
            map_v[row, col] = min(max(v, 0.0), v_max)
        z += zx
        u += ux
        v += vx


@numba.njit(inline="always", error_model="numpy")
def _fill_polygon(polys, t, orientation, y_lo, y_hi, W, max_extent, sx, sy, u_max, v_max, map_u, map_v, zbuf):
    """Scan-convert convex polygon record ``t`` into rows ``[y_lo, y_hi)``, z-buffered.

    Each row's span is cut from the edges' half-planes, so only covered pixel centres are visited
    (small triangles waste most of a bounding box), and split where the quad's diagonal crosses it;
    depth and camera coordinate are affine in the pixel. Content coordinates are written as
    ``(u + ½)·s − ½``, clamped to ``[0, u_max] × [0, v_max]`` (the half pixel beyond the border centres
    samples the border).
    """
    nv = int(polys[t, _N])
    x0, y0, x1, y1, x2, y2 = polys[t, 1], polys[t, 2], polys[t, 3], polys[t, 4], polys[t, 5], polys[t, 6]
    x3, y3 = (polys[t, 7], polys[t, 8]) if nv == 4 else (x2, y2)
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)  # of the first three vertices: the winding
    if not area * orientation > 0.0:  # flipped or degenerate
        return
    lo_y, hi_y = min(y0, y1, y2, y3), max(y0, y1, y2, y3)
    lo_x, hi_x = min(x0, x1, x2, x3), max(x0, x1, x2, x3)
    if hi_x - lo_x > max_extent or hi_y - lo_y > max_extent:
        return  # stretched across the projector: no surface the camera resolves
    iy0, iy1 = max(int(math.ceil(lo_y - _EPS)), y_lo), min(int(math.floor(hi_y + _EPS)), y_hi - 1)
    if iy0 > iy1 or hi_x < -_EPS or lo_x > W - 1 + _EPS:
        return
    if area > 0.0:  # positive area (y down) goes round clockwise on screen: edges in vertex order
        l0, m0, h0, n0 = _edge(x0, y0, x1, y1)
        l1, m1, h1, n1 = _edge(x1, y1, x2, y2)
        l2, m2, h2, n2 = _edge(x2, y2, x3, y3)
        l3, m3, h3, n3 = _edge(x3, y3, x0, y0)
    else:
        l0, m0, h0, n0 = _edge(x1, y1, x0, y0)
        l1, m1, h1, n1 = _edge(x2, y2, x1, y1)
        l2, m2, h2, n2 = _edge(x3, y3, x2, y2)
        l3, m3, h3, n3 = _edge(x0, y0, x3, y3)
    # Element reads, not slices: a slice is an array view, reference-counted each time. The content
    # scale (u + ½)·s − ½ is affine too: folded into the models once.
    ua, uxa, uya = (polys[t, 9] + 0.5) * sx - 0.5, polys[t, 10] * sx, polys[t, 11] * sx
    va, vxa, vya = (polys[t, 12] + 0.5) * sy - 0.5, polys[t, 13] * sy, polys[t, 14] * sy
    za, zxa, zya = polys[t, 15], polys[t, 16], polys[t, 17]
    ub, uxb, uyb = (polys[t, 18] + 0.5) * sx - 0.5, polys[t, 19] * sx, polys[t, 20] * sx
    vb, vxb, vyb = (polys[t, 21] + 0.5) * sy - 0.5, polys[t, 22] * sy, polys[t, 23] * sy
    zb, zxb, zyb = polys[t, 24], polys[t, 25], polys[t, 26]
    q0, qx, qy = polys[t, _S], polys[t, _S + 1], polys[t, _S + 2]
    inv_qx = 1.0 / qx if qx != 0.0 else 0.0
    for y in range(iy0, iy1 + 1):
        lo = max(lo_x - _EPS, l0 + m0 * y, l1 + m1 * y, l2 + m2 * y, l3 + m3 * y)
        hi = min(hi_x + _EPS, h0 + n0 * y, h1 + n1 * y, h2 + n2 * y, h3 + n3 * y)
        ix0, ix1 = max(int(math.ceil(lo)), 0), min(int(math.floor(hi)), W - 1)
        if ix0 > ix1:
            continue
        # The split line cuts the row once: model A on one side (q ≥ 0), model B on the other.
        if qx == 0.0:
            a0, a1, b0, b1 = (ix0, ix1, 1, 0) if q0 + qy * y >= 0.0 else (1, 0, ix0, ix1)
        elif qx > 0.0:
            xs = int(math.ceil(-(q0 + qy * y) * inv_qx))
            a0, a1, b0, b1 = max(ix0, xs), ix1, ix0, min(ix1, xs - 1)
        else:
            xs = int(math.floor(-(q0 + qy * y) * inv_qx))
            a0, a1, b0, b1 = ix0, min(ix1, xs), max(ix0, xs + 1), ix1
        _fill_run(y, a0, a1, ua, uxa, uya, va, vxa, vya, za, zxa, zya, u_max, v_max, map_u, map_v, zbuf)
        _fill_run(y, b0, b1, ub, uxb, uyb, vb, vxb, vyb, zb, zxb, zyb, u_max, v_max, map_u, map_v, zbuf)


@numba.njit(inline="always", error_model="numpy")
def _valid_row(r, pu, pv, pz, depth, W, H, margin, ok, row_lo, row_hi, col_lo, col_hi):
    """Which depth pixels of row ``r`` are mapped (``ok[r]``), and where the row can reach the projector
    image.

    A polygon no wider or taller than ``margin`` (larger ones are dropped) that lights a pixel has
    every vertex within ``margin`` of it, so only *near* pixels — mapped to within ``margin`` of the
    image — matter: per depth row, the first and last near column and the projector rows the near
    pixels reach (rounded out to whole rows). Culling the rest skips most of a depth camera's wider field.
    """
    w = depth.shape[1]
    # Branch-free with 32-bit integer reductions, which the compiler vectorises (float min/max with
    # branches stays scalar): the near pixels' rows are rounded out to whole rows.
    big, none = np.int32(1 << 30), np.int32(-1)
    lo, hi, first, last = big, -big, np.int32(w), none
    row = np.uint64(r)  # unsigned: no wrap-around test per access
    for c in range(w):
        col = np.uint64(c)
        d, x, y, z = depth[row, col], pu[row, col], pv[row, col], pz[row, col]
        # Finite: t − t is 0 (NaN for ±inf and NaN). Plain float compares, where abs(t) < inf compiles to
        # bit tests of the float's class, slow in a loop over every depth pixel of every frame.
        good = (d > 0.0) & (d - d == 0.0) & (z > 0.0) & (x - x == 0.0) & (y - y == 0.0)
        ok[row, col] = good
        near = good & (x >= -margin) & (x <= W - 1 + margin) & (y >= -margin) & (y <= H - 1 + margin)
        y_row = np.int32(math.floor(y if near else np.float32(0.0)))  # exact for a near pixel's y
        lo = min(lo, y_row if near else big)
        hi = max(hi, y_row + np.int32(1) if near else -big)
        first = min(first, np.int32(c) if near else np.int32(w))
        last = max(last, np.int32(c) if near else none)
    row_lo[r], row_hi[r] = lo, hi
    col_lo[r], col_hi[r] = first, last


@numba.njit(inline="always", error_model="numpy")
def _unlit_row(y, map_u, map_v, zbuf):
    """Projector row ``y`` before anything is drawn: infinitely far, lookup coordinates off the content."""
    row = np.uint64(y)  # unsigned: no wrap-around test per access
    for x in range(zbuf.shape[1]):
        col = np.uint64(x)
        zbuf[row, col] = np.inf
        map_u[row, col] = _UNLIT
        map_v[row, col] = _UNLIT


@numba.njit(inline="always", error_model="numpy")
def _is_merged(merged, R, C):
    """Whether block ``(R, C)`` (non-negative) exists and is merged."""
    return R < merged.shape[0] and C < merged.shape[1] and merged[np.uint64(R), np.uint64(C)]


@numba.njit(error_model="numpy")
def _rasterize_band(
    pu, pv, pz, depth, ok, kept, merged, merged4, levels, row_lo, row_hi, col_lo, col_hi, jump, orientation, W,
    y_lo, y_hi, max_extent, sx, sy, u_max, v_max, map_u, map_v, zbuf,
):  # fmt: skip
    """Every quad, merged block (drawn at its first quad) or half-pixel corner square of the mesh that
    reaches projector rows ``[y_lo, y_hi)``, z-buffered, in mesh order (ties in depth keep the first);
    ``levels``: the largest merged blocks (see :func:`_vertex`)."""
    h, w = depth.shape
    polys = np.empty((8, _RECORD))
    # Rows are initialised just before the first quad row that can reach them, not all at the start: a
    # band's 6 MB of z-buffer and maps would leave the core's L2 cache before they are drawn, and every
    # first touch would wait on memory.
    ready = np.zeros(y_hi - y_lo, np.bool_)
    for r in range(-1, h):  # quad row r: depth rows r and r + 1; −1 and h − 1: the border's half pixel
        # A quad that lights a pixel spans at most max_extent, so its vertices are near pixels: it lies
        # within their rows, and a merged block (drawn at quad row r) within those of rows r to r + levels.
        # (Corner squares reach up to max_extent beyond.)
        lo, hi = np.inf, -np.inf
        for i in range(max(r, 0), min(r + max(levels, 2), h - 1) + 1):
            lo, hi = min(lo, row_lo[i]), max(hi, row_hi[i])
        if lo - max_extent > y_hi or hi + max_extent < y_lo:
            continue  # no quad or corner square of these rows reaches the band
        quads = lo <= y_hi and hi >= y_lo
        for y in range(max(int(lo - max_extent), y_lo), min(int(hi + max_extent) + 1, y_hi)):
            if not ready[y - y_lo]:
                _unlit_row(y, map_u, map_v, zbuf)
                ready[y - y_lo] = True
        # Quads c − 1 and c share the pixels of column c: those holding a near pixel.
        ra, rb = max(r, 0), min(r + 1, h - 1)
        c, c_end = max(min(col_lo[ra], col_lo[rb]) - 1, -1), min(max(col_hi[ra], col_hi[rb]), w - 1) + 1
        while c < c_end:
            # Unsigned indices where they cannot be negative: no wrap-around test per access.
            if 0 <= r < h - 1 and 0 <= c < w - 1 and kept[np.uint64(r), np.uint64(c)]:
                if not quads:
                    c += 1
                    continue
                s = 1
                if levels == 4 and _is_merged(merged4, r >> 2, c >> 2):
                    if (r | c) & 3:
                        c = (c | 3) + 1  # drawn with its block, as are the block's next quads in this row
                        continue
                    s = 4
                elif levels >= 2 and _is_merged(merged, r >> 1, c >> 1):
                    if (r | c) & 1:
                        c = (c | 1) + 1  # drawn with its block
                        continue
                    s = 2
                if s < levels:  # a quad or 2×2 block may share vertices with a larger block's edges
                    x0, y0, z0 = _vertex(pu, pv, pz, merged, merged4, levels, r, c)
                    x1, y1, z1 = _vertex(pu, pv, pz, merged, merged4, levels, r, c + s)
                    x2, y2, z2 = _vertex(pu, pv, pz, merged, merged4, levels, r + s, c)
                    x3, y3, z3 = _vertex(pu, pv, pz, merged, merged4, levels, r + s, c + s)
                else:  # the largest blocks' corners are never moved
                    r0, c0, r1, c1 = np.uint64(r), np.uint64(c), np.uint64(r + s), np.uint64(c + s)
                    x0, y0, z0 = pu[r0, c0], pv[r0, c0], pz[r0, c0]
                    x1, y1, z1 = pu[r0, c1], pv[r0, c1], pz[r0, c1]
                    x2, y2, z2 = pu[r1, c0], pv[r1, c0], pz[r1, c0]
                    x3, y3, z3 = pu[r1, c1], pv[r1, c1], pz[r1, c1]
                # A kept quad lies within its vertices: skipped when they hold no pixel centre of this band
                # (another band's, outside the projector, or smaller than a pixel between centres).
                left, top, right, bottom, boxed = _box(x0, y0, x1, y1, x2, y2, x3, y3, W, y_lo, y_hi)
                if top > bottom or left > right:
                    c += 1
                    continue
                if boxed:  # not many centres: no scan set-up
                    _fill_box(
                        left, top, right, bottom, x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3, float(c), float(r),
                        float(s), float(s), sx, sy, u_max, v_max, map_u, map_v, zbuf,
                    )  # fmt: skip
                    c += 1
                    continue
                n = _put_quad(
                    polys, 0, x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3, float(c), float(r), float(s),
                )  # fmt: skip
            else:  # a dropped quad (a vertex without depth, a depth jump, seen from behind)
                n = _dropped_quad(
                    r, c, pu, pv, pz, merged, merged4, levels, depth, ok, jump, orientation, W, y_lo, y_hi, max_extent,
                    sx, sy, u_max, v_max, map_u, map_v, zbuf, polys,
                )  # fmt: skip
            for t in range(n):
                _fill_polygon(
                    polys, np.uint64(t), orientation, y_lo, y_hi, W, max_extent, sx, sy, u_max, v_max, map_u, map_v,
                    zbuf,
                )  # fmt: skip
            c += 1
    for y in range(y_lo, y_hi):
        if not ready[y - y_lo]:
            _unlit_row(y, map_u, map_v, zbuf)


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _rasterize(
    pu, pv, pz, depth, jump, orientation, W, H, n_bands, max_extent, merge_tol, sx, sy, u_max, v_max, map_u,
    map_v, zbuf,
):  # fmt: skip
    h, w = depth.shape
    ok = np.empty((h, w), np.bool_)
    row_lo, row_hi = np.empty(h, np.float64), np.empty(h, np.float64)
    col_lo, col_hi = np.empty(h, np.int64), np.empty(h, np.int64)
    for r in numba.prange(h):
        _valid_row(r, pu, pv, pz, depth, W, H, max_extent, ok, row_lo, row_hi, col_lo, col_hi)
    kept = np.empty((h - 1, w - 1), np.bool_)
    merged = np.zeros(((h - 1) // 2, (w - 1) // 2), np.bool_)
    offset = np.empty(merged.shape, np.float32)
    merged4 = np.zeros(((h - 1) // 4, (w - 1) // 4), np.bool_)
    extent4 = min(_BLOCK4_EXTENT, max_extent)
    for R4 in numba.prange((h + 2) // 4):  # quad rows 4R4 to 4R4 + 3, block rows 2R4 and 2R4 + 1, then R4
        for r in range(4 * R4, min(4 * R4 + 4, h - 1)):
            _kept_row(r, pu, pv, depth, ok, col_lo, col_hi, jump, orientation, kept)
        if merge_tol > 0.0:
            for R in range(2 * R4, min(2 * R4 + 2, merged.shape[0])):
                _merged_row(
                    R, pu, pv, pz, kept, col_lo, col_hi, merge_tol, _MERGE_Z_TOL, max_extent, merged, offset
                )  # fmt: skip
            if R4 < merged4.shape[0]:
                _merged4_row(
                    R4, pu, pv, pz, merged, offset, col_lo, col_hi, merge_tol, _MERGE_Z_TOL, extent4, merged4
                )  # fmt: skip
    # Raw sensor depth: no block is smooth enough, the mesh is drawn as measured.
    levels = 4 if merged4.any() else 2 if merged.any() else 1
    for band in numba.prange(n_bands):
        _rasterize_band(
            pu, pv, pz, depth, ok, kept, merged, merged4, levels, row_lo, row_hi, col_lo, col_hi, jump, orientation,
            W, band * H // n_bands, (band + 1) * H // n_bands, max_extent, sx, sy, u_max, v_max, map_u, map_v, zbuf,
        )  # fmt: skip


def rasterize_depth_mesh(
    projector_u: np.ndarray, projector_v: np.ndarray, projector_z: np.ndarray, depth: np.ndarray,
    projector_size: tuple[int, int], max_depth_jump: float, orientation: float = 1.0,
    content_size: tuple[int, int] | None = None, max_extent: float = 64.0, merge_tol: float = 0.01,
    bands: int | None = None,
    out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Lookup maps of the projector pixels into the camera, from a depth mesh taken to the projector.

    **Arguments:** ``projector_u``, ``projector_v``, ``projector_z``: projector pixel and depth of every
    depth pixel, float32 ``(h, w)`` each (NaN/inf or ``z ≤ 0``: not mapped); ``depth``: the camera's
    z-depth, float32 ``(h, w)``, metres (0, NaN, inf: no measurement) — it decides which quads span an
    occlusion; ``projector_size``: ``(W, H)``; ``max_depth_jump``: relative depth range above which a
    quad is dropped; ``orientation``: ``+1``, or ``−1`` where the rig mirrors the mesh (rear projection);
    ``content_size``: ``(W_c, H_c)`` of content with another resolution than the depth but the same field
    of view (default ``(w, h)``; coordinates scale about pixel edges: ``(u + ½)·W_c/w − ½``); ``max_extent``: triangles wider or
    taller than this many projector pixels are dropped as stretched; ``merge_tol``: how far (projector
    pixels) a merged block of quads may move the content (0 or negative: never merge); ``bands``: projector row bands, one
    per thread (default: numba's thread count); ``out``: three float32 ``(H, W)`` C-contiguous arrays to
    write into (a real-time caller reuses them: fresh 4 MB buffers cost page faults every frame).

    **Returns:** ``(map_u, map_v, z)``, ``(H, W)`` float32 each: the content coordinate each projector
    pixel lights, inside ``[0, W_c − 1] × [0, H_c − 1]`` (−10⁴ where unlit: ``cv2.remap`` with a constant
    border makes it black), and its
    projector depth (``inf`` where unlit).
    """
    W, H = (int(s) for s in projector_size)
    arrays = [np.ascontiguousarray(a, np.float32) for a in (projector_u, projector_v, projector_z, depth)]
    if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 2:
        raise ValueError(
            f"projector_u, projector_v, projector_z, depth: expected four (h, w) arrays of one shape, "
            f"got {[a.shape for a in arrays]}"
        )
    if out is None:
        out = tuple(np.empty((H, W), np.float32) for _ in range(3))
    elif any(a.shape != (H, W) or a.dtype != np.float32 or not a.flags.c_contiguous for a in out):
        raise ValueError(f"out: expected three C-contiguous float32 arrays of shape (H, W) = ({H}, {W})")
    map_u, map_v, zbuf = out
    h, w = arrays[0].shape
    Wc, Hc = (int(s) for s in (content_size or (w, h)))
    n_bands = max(1, min(H, int(bands or numba.get_num_threads())))
    _rasterize(
        *arrays, float(max_depth_jump), float(orientation), W, H, n_bands, float(max_extent), float(merge_tol),
        Wc / w, Hc / h,
        float(Wc - 1), float(Hc - 1), map_u, map_v, zbuf,
    )  # fmt: skip
    return map_u, map_v, zbuf
