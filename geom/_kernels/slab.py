"""Conservative segment-box tests (slab method) for the first-hit searches.

:func:`slab_entry` tests one box with scalars; :func:`slab_entries` tests the ``WIDTH``
boxes of one node of a wide tree (:mod:`geom._kernels.widebvh`) at once, as LLVM vector
operations (on regular segments with the same arithmetic lane by lane: bit-identical
results). Both return entry parameters that are never larger than the exact ones and never
miss a box the segment touches (Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2)).
"""

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from geom._jit import njit

__all__ = ["WIDTH", "segment_direction", "slab_entry", "lane_axis", "slab_entries"]

# lanes of a wide node: eight float64 boxes are one AVX-512 register (two AVX2 registers)
WIDTH = 8

# unit roundoff, and the outward widening of slab parameters: t = fl(fl(lo - s) * fl(1 / fl(e
# - s))) carries four roundings, |error| <= gamma_4 |t| (Higham, Accuracy and Stability of
# Numerical Algorithms, 3.1; Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2)); widened by
# twice that for margin, plus an absolute term for parameters that underflow
_U = 2.0**-53
_SLAB_WIDEN = 2.0 * (4.0 * _U / (1.0 - 4.0 * _U))
_SLAB_TINY = 1e-300


@njit(inline="always")
def _slab_axis(s, d, inv, lo, hi, t0, t1):
    # clip [t0, t1] by the slab lo <= s + t d <= hi of one axis (general case: d may be 0, or
    # so small that inv = 1 / d overflowed); t0 > t1 when empty
    if d == 0.0:
        if s < lo or s > hi:
            return 1.0, 0.0
        return t0, t1
    if inv == np.inf or inv == -np.inf:  # 1 / d overflows: divide instead
        ta = (lo - s) / d
        tb = (hi - s) / d
    else:
        ta = (lo - s) * inv
        tb = (hi - s) * inv
    return max(t0, min(ta, tb)), min(t1, max(ta, tb))


@njit(inline="always")
def segment_direction(s0, s1, s2, e0, e1, e2):
    """``(d0, d1, d2, i0, i1, i2, regular)`` of the segment s -> e for :func:`slab_entry`:
    ``d = e - s``, ``i = 1 / d`` per axis (inf where d is 0), ``regular`` when all three
    inverses are finite."""
    d0 = e0 - s0
    d1 = e1 - s1
    d2 = e2 - s2
    i0 = 1.0 / d0 if d0 != 0.0 else np.inf
    i1 = 1.0 / d1 if d1 != 0.0 else np.inf
    i2 = 1.0 / d2 if d2 != 0.0 else np.inf
    regular = abs(i0) < np.inf and abs(i1) < np.inf and abs(i2) < np.inf
    return d0, d1, d2, i0, i1, i2, regular


@njit(inline="always")
def slab_entry(s0, s1, s2, d0, d1, d2, i0, i1, i2, regular, lo0, lo1, lo2, hi0, hi1, hi2,
               t_max):
    """Conservative entry parameter of the segment ``s + t d``, t in [0, min(t_max, 1)],
    into the closed box ``[lo, hi]``; scalars only, inlined.

    The slab method (Kay & Kajiya 1986) with ``i0, i1, i2 = 1 / d`` computed once per
    segment; ``regular`` says that all three are finite (then the slab parameters are
    products, free of branches). Returns a value never larger than the exact entry
    parameter, or inf when the segment certainly misses the box or enters it after
    ``t_max``: the parameters are widened outward by their rounding bound before they are
    compared (Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2); the widening is monotone, so
    widening the max / min is the same as widening every slab).
    """
    t_cap = min(t_max, 1.0)
    if regular:
        a0 = (lo0 - s0) * i0
        b0 = (hi0 - s0) * i0
        a1 = (lo1 - s1) * i1
        b1 = (hi1 - s1) * i1
        a2 = (lo2 - s2) * i2
        b2 = (hi2 - s2) * i2
        t0 = max(max(min(a0, b0), min(a1, b1)), max(min(a2, b2), 0.0))
        t1 = min(min(max(a0, b0), max(a1, b1)), min(max(a2, b2), t_cap))
    else:
        t0, t1 = _slab_axis(s0, d0, i0, lo0, hi0, 0.0, t_cap)
        t0, t1 = _slab_axis(s1, d1, i1, lo1, hi1, t0, t1)
        t0, t1 = _slab_axis(s2, d2, i2, lo2, hi2, t0, t1)
    t0 = t0 - abs(t0) * _SLAB_WIDEN - _SLAB_TINY
    t1 = t1 + abs(t1) * _SLAB_WIDEN + _SLAB_TINY
    return t0 if t0 <= t1 else np.inf


def _lanes_codegen(width):
    """LLVM IR of :func:`_slab_lanes` for ``width`` lanes (see :func:`slab_entries`)."""

    def codegen(context, builder, signature, args):
        (boxes, node, near0, near1, near2, sn0, sn1, sn2, sf0, sf1, sf2, i0, i1, i2, t_cap,
         out) = args
        vec = ir.VectorType(ir.DoubleType(), width)
        index = node.type

        def splat(x):
            v = ir.Constant(vec, ir.Undefined)
            for k in range(width):
                v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), k))
            return v

        array = context.make_array(signature.args[0])(context, builder, boxes)
        data = array.data
        rows = cgutils.unpack_tuple(builder, array.shape, 3)[1]  # 6, or more rows per node
        base = builder.mul(node, builder.mul(rows, ir.Constant(index, width)))
        single = signature.args[0].dtype == types.float32
        stored = ir.VectorType(ir.FloatType() if single else ir.DoubleType(), width)

        def load(row):  # row 0-2: lower x, y, z; 3-5: upper x, y, z (one value per lane)
            at = builder.add(base, builder.mul(row, ir.Constant(index, width)))
            lanes = builder.load(builder.bitcast(builder.gep(data, [at]), stored.as_pointer()),
                                 align=4 if single else 8)
            return builder.fpext(lanes, vec) if single else lanes  # float32 -> 64: exact

        # a < b ? a : b and a > b ? a : b: a NaN in `a` gives `b`, so a NaN parameter (0 * inf
        # on a degenerate axis) drops out of the running max / min below
        def vmin(a, b):
            return builder.select(builder.fcmp_ordered("<", a, b), a, b)

        def vmax(a, b):
            return builder.select(builder.fcmp_ordered(">", a, b), a, b)

        near, far = [], []
        axes = zip((near0, near1, near2), (sn0, sn1, sn2), (sf0, sf1, sf2), (i0, i1, i2),
                   strict=True)
        for axis, (row, s_near, s_far, inv) in enumerate(axes):
            near_row = builder.add(row, ir.Constant(index, axis))
            far_row = builder.sub(ir.Constant(index, 3 + 2 * axis), near_row)
            inv = splat(inv)
            near.append(builder.fmul(builder.fsub(load(near_row), splat(s_near)), inv))
            far.append(builder.fmul(builder.fsub(load(far_row), splat(s_far)), inv))
        t0 = vmax(near[0], vmax(near[1], vmax(near[2], ir.Constant(vec, [0.0] * width))))
        t1 = vmin(far[0], vmin(far[1], vmin(far[2], splat(t_cap))))
        fabs = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vec, [vec]),
                                              f"llvm.fabs.v{width}f64")
        widen = ir.Constant(vec, [_SLAB_WIDEN] * width)
        tiny = ir.Constant(vec, [_SLAB_TINY] * width)
        t0 = builder.fsub(builder.fsub(t0, builder.fmul(builder.call(fabs, [t0]), widen)), tiny)
        t1 = builder.fadd(builder.fadd(t1, builder.fmul(builder.call(fabs, [t1]), widen)), tiny)
        # t0 = +inf or t1 = -inf (a certain miss) widen to NaN: the ordered compare is false
        entered = builder.fcmp_ordered("<=", t0, t1)
        result = builder.select(entered, t0, ir.Constant(vec, [np.inf] * width))
        target = context.make_array(signature.args[15])(context, builder, out).data
        builder.store(result, builder.bitcast(target, vec.as_pointer()), align=8)
        return builder.zext(builder.bitcast(entered, ir.IntType(width)), ir.IntType(64))

    return codegen


@intrinsic
def _slab_lanes(typingctx, boxes, node, near0, near1, near2, sn0, sn1, sn2, sf0, sf1, sf2, i0,
                i1, i2, t_cap, out):
    # the WIDTH lanes of node `node` of boxes (k, 6, WIDTH) float32 or float64, C-contiguous,
    # as vector instructions: see slab_entries and lane_axis
    signature = types.int64(boxes, node, near0, near1, near2, sn0, sn1, sn2, sf0, sf1, sf2, i0,
                            i1, i2, t_cap, out)
    return signature, _lanes_codegen(WIDTH)


@njit(inline="always")
def lane_axis(s, e, d, inv):
    """``(near_row, s_near, s_far, inv)`` of one axis of the segment ``s -> e`` (``d = e - s``,
    ``inv`` = its inverse from :func:`segment_direction`) for :func:`slab_entries`.

    ``near_row`` is 0 when the segment enters the slab through its lower plane (row 0-2 of
    the node) and 3 when through its upper plane. On a degenerate axis (``d`` is 0 or so
    small that ``1 / d`` overflowed) the segment's coordinate stays within ``[min(s, e),
    max(s, e)]``: the box's slab is kept exactly when it meets that interval (``inv = +inf``;
    the near plane measured from ``max(s, e)``, the far one from ``min(s, e)``), so the test
    there is conservative instead of exact.
    """
    if abs(inv) < np.inf:
        return (0 if inv > 0.0 else 3), s, s, inv
    return 0, max(s, e), min(s, e), np.inf


@njit(inline="always")
def slab_entries(boxes, node, s0, s1, s2, axis0, axis1, axis2, t_max, out):
    """Entry parameters of a segment into the ``WIDTH`` lane boxes of node ``node`` of a
    wide tree, written to ``out (WIDTH,) float64``; returns the bit mask of the lanes entered
    (bit ``k`` set exactly when ``out[k] < inf``).

    ``boxes (k, 6, WIDTH)`` float32 or float64 (C-contiguous) holds lower x, y, z and upper
    x, y, z of every lane in rows 0-5 (float32 values are widened exactly to float64); an
    unused lane holds the empty box (lower +inf, upper -inf), which is never entered.
    ``axis0, axis1, axis2`` are :func:`lane_axis` of the segment's three axes, ``s`` its
    start; only ``t <= min(t_max, 1)`` is searched.

    The lanes are computed together, as LLVM vector operations (numba's loop vectoriser leaves
    such code scalar, and its SLP pass is off by default because of miscompilations, numba PR
    #8852). Where every axis is regular the arithmetic is that of :func:`slab_entry` lane by
    lane, so the results are the same bit for bit (the near and far planes are picked by the
    sign of the direction instead of by a min and a max: the same values, since ``(lo - s) i
    <= (hi - s) i`` for ``i > 0`` by monotone rounding; max and min of values that are not
    NaN do not depend on their order). On a degenerate axis see :func:`lane_axis`: a NaN
    parameter there (``0 * inf``, the segment's coordinate on the plane) drops out.
    """
    return _slab_lanes(boxes, node, axis0[0], axis1[0], axis2[0], axis0[1], axis1[1],
                       axis2[1], axis0[2], axis1[2], axis2[2], axis0[3], axis1[3], axis2[3],
                       min(t_max, 1.0), out)
