"""One row of a quad's box of projector pixel centres, z-tested eight centres at a time (for numba code).

The rasteriser (:mod:`~diffprocam.render._mesh_raster`) tests each pixel centre of a small quad's
bounding box against the quad's two triangles. :func:`fill_box_row` does one row of that box as vector
code: the barycentric weights of eight neighbouring centres, the inside tests, depth and camera
coordinate, the z-test against the z-buffer and the stores, all without a branch. Lanes beyond the row's
end are masked: nothing outside ``count`` centres is read or written, so a row may end at the image's
last column.

*Why an intrinsic.* The scalar loop spends most of its time in data-dependent branches and
one-at-a-time loads of the z-buffer. LLVM's loop vectoriser leaves a loop of a few centres scalar, and
numba builds with its straight-line (SLP) vectoriser off, since that miscompiled (numba PR #8852). So the
row is written here in LLVM's vector instructions, through numba's ``@intrinsic``. The arithmetic is the
scalar loop's, in float64 on every lane, so the result is bit-identical, without the branches and the
one-at-a-time loads; the lazily initialised rows of the rasteriser's bands keep the z-buffer rows these
loads read in cache.

*Editing this file:* numba's on-disk cache of the rasteriser (``cache=True``) is keyed on
``_mesh_raster.py`` alone, so delete ``diffprocam/render/__pycache__/_mesh_raster*.nb*`` (or those under
``NUMBA_CACHE_DIR``) after a change here (a fresh install has no cache).
"""

from llvmlite import ir
from numba.core import cgutils, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

LANES = 8  # centres per vector: a Kinect pixel covers about 4 projector columns, a merged block 7
_F64, _F32, _I32, _I64 = ir.DoubleType(), ir.FloatType(), ir.IntType(32), ir.IntType(64)
_VF64, _VF32 = ir.VectorType(_F64, LANES), ir.VectorType(_F32, LANES)
_VI64, _VBOOL = ir.VectorType(_I64, LANES), ir.VectorType(ir.IntType(1), LANES)
_MAP = (types.float32, 2, "C")  # dtype, ndim and layout of the z-buffer and maps


def _splat(builder, value, vector_type):
    """``value`` in every lane."""
    undef = ir.Constant(vector_type, ir.Undefined)
    first = builder.insert_element(undef, value, ir.Constant(_I32, 0))
    return builder.shuffle_vector(first, undef, ir.Constant(ir.VectorType(_I32, LANES), [0] * LANES))


def _float64(context, builder, group, group_type, i):
    """Element ``i`` of a tuple of floats, as float64 (the scalar path's arithmetic)."""
    return context.cast(builder, builder.extract_value(group, i), group_type[i], types.float64)


def _masked(builder, name, returns, arguments):
    """LLVM's masked load or store of eight float32 (lanes off the mask are not touched)."""
    function_type = ir.FunctionType(returns, arguments)
    return cgutils.get_or_insert_function(builder.module, function_type, f"llvm.masked.{name}.v8f32.p0")


@intrinsic
def fill_box_row(typingctx, zbuf, map_u, map_v, start, count, weights, steps, bounds, depth, content):
    """Z-test ``count`` pixel centres from flat index ``start`` of the ``(H, W)`` maps on: the row part
    of :func:`~diffprocam.render._mesh_raster._fill_box` (its names), ``LANES`` centres a vector.

    **Arguments:** ``zbuf``, ``map_u``, ``map_v``: C-contiguous float32 ``(H, W)``; ``start``: flat index
    of the first centre (``row·W + column``), the row's ``count`` centres lying in one image row;
    ``weights``: ``(wb, wc, we, wf)``, the barycentric weights of b and c in triangle ``(a, b, c)`` and of
    c and b in ``(d, c, b)`` at the first centre; ``steps``: their steps from one centre to the next;
    ``bounds``: ``(lo_a, hi_a, lo_d, hi_d)``, a centre is in a triangle where both its weights are at
    least ``lo`` and their sum at most ``hi``; ``depth``: ``(za, dzb, dzc, zd, dzc_d, dzb_d)``, depth at a
    and d and its changes per weight; ``content``: ``(ua, us, va, vs, u_max, v_max)``, the content
    coordinate ``(ua + us·w_b, va + vs·w_c)`` in ``(a, b, c)`` (``w_b = 1 − we``, ``w_c = 1 − wf`` in the
    other), clamped to ``[0, u_max] × [0, v_max]``.

    A centre in neither triangle has infinite depth; where a centre's depth is below the z-buffer's, the
    depth and content coordinate are stored (ties keep what was drawn first).
    """
    for name, array in (("zbuf", zbuf), ("map_u", map_u), ("map_v", map_v)):
        if not (isinstance(array, types.Array) and (array.dtype, array.ndim, array.layout) == _MAP):
            raise TypingError(
                f"fill_box_row: {name} must be a C-contiguous float32 (H, W) array, got {array}"
            )
    for name, group, n in (("weights", weights, 4), ("steps", steps, 4), ("bounds", bounds, 4),
                           ("depth", depth, 6), ("content", content, 6)):  # fmt: skip
        if not (
            isinstance(group, types.BaseTuple)
            and len(group) == n
            and all(isinstance(t, types.Float) for t in group)
        ):
            raise TypingError(f"fill_box_row: {name} must be a tuple of {n} floats, got {group}")
    signature = types.void(
        zbuf, map_u, map_v, types.int64, types.int64, weights, steps, bounds, depth, content
    )

    def codegen(context, builder, sig, args):
        maps = [context.make_array(sig.args[k])(context, builder, args[k]) for k in range(3)]
        start_index = context.cast(builder, args[3], sig.args[3], types.int64)
        n_active = context.cast(builder, args[4], sig.args[4], types.int64)
        groups = [[_splat(builder, _float64(context, builder, args[k], sig.args[k], i), _VF64) for i in range(len(sig.args[k]))]
                  for k in range(5, 10)]  # fmt: skip
        (wb, wc, we, wf), (bx, cx, ex, fx), (lo_a, hi_a, lo_d, hi_d), depth_terms, content_terms = groups
        za, dzb, dzc, zd, dzc_d, dzb_d = depth_terms
        ua, us, va, vs, u_max, v_max = content_terms
        add, mul, sub, select = builder.fadd, builder.fmul, builder.fsub, builder.select

        def at_least(a, b):
            return builder.fcmp_ordered(">=", a, b)

        def clamp(x, hi):  # min(max(x, 0), hi), as the scalar path's Python min and max
            x = select(builder.fcmp_ordered(">", zero, x), zero, x)
            return select(builder.fcmp_ordered("<", hi, x), hi, x)

        lane = ir.Constant(_VF64, [float(i) for i in range(LANES)])
        one, zero = ir.Constant(_VF64, [1.0] * LANES), ir.Constant(_VF64, [0.0] * LANES)
        wb, wc, we, wf = (
            add(wb, mul(bx, lane)),
            add(wc, mul(cx, lane)),
            add(we, mul(ex, lane)),
            add(wf, mul(fx, lane)),
        )
        in_a = builder.and_(builder.and_(at_least(wb, lo_a), at_least(wc, lo_a)), at_least(hi_a, add(wb, wc)))
        in_d = builder.and_(builder.and_(at_least(wf, lo_d), at_least(we, lo_d)), at_least(hi_d, add(we, wf)))
        z_a = add(add(za, mul(wb, dzb)), mul(wc, dzc))
        z_d = add(add(zd, mul(we, dzc_d)), mul(wf, dzb_d))
        z = select(in_a, z_a, select(in_d, z_d, ir.Constant(_VF64, [float("inf")] * LANES)))
        u = clamp(add(ua, mul(us, select(in_a, wb, sub(one, we)))), u_max)
        v = clamp(add(va, mul(vs, select(in_a, wc, sub(one, wf)))), v_max)

        pointers = [builder.gep(m.data, [start_index]) for m in maps]
        active = builder.icmp_signed(
            "<", ir.Constant(_VI64, list(range(LANES))), _splat(builder, n_active, _VI64)
        )
        pointer_type, align = pointers[0].type, ir.Constant(_I32, 4)
        load = _masked(builder, "load", _VF32, [pointer_type, _I32, _VBOOL, _VF32])
        store = _masked(builder, "store", ir.VoidType(), [_VF32, pointer_type, _I32, _VBOOL])
        old_z = builder.call(load, [pointers[0], align, active, ir.Constant(_VF32, [float("inf")] * LANES)])
        closer = builder.and_(builder.fcmp_ordered("<", z, builder.fpext(old_z, _VF64)), active)
        for pointer, value in zip(pointers, (z, u, v), strict=True):
            builder.call(store, [builder.fptrunc(value, _VF32), pointer, align, closer])
        return context.get_dummy_value()

    return signature, codegen
