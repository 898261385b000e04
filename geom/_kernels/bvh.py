"""Numba kernels of the axis-aligned bounding-box tree (:class:`geom.AABBTree`).

Flat node layout
----------------
A tree over ``n`` item boxes is one record of flat arrays, a
:class:`geom._kernels.tree.FlatTree` (``m`` nodes, root is node 0), built by
:func:`build_sah` and passed to kernels as one argument ``tree`` (numba types a NamedTuple of
arrays as one argument; a kernel unpacks the fields it reads):

- ``node_lower (m, 3)``, ``node_upper (m, 3)`` float64: the node's box (closed; it contains
  every item box below it exactly, no padding);
- ``node_left (m,)``, ``node_right (m,)`` intp: children, ``-1`` for a leaf (both);
- ``node_start (m,)``, ``node_count (m,)`` intp: a leaf's items are
  ``order[node_start[k] : node_start[k] + node_count[k]]`` (for an inner node they are the
  items of its whole subtree: subtrees own contiguous ranges of ``order``);
- ``order (n,)`` intp: item indices, permuted so that every node's items are contiguous;
- ``sorted_lower (n, 3)``, ``sorted_upper (n, 3)`` float64: the item boxes in tree order
  (``sorted_lower[j]`` is the box of item ``order[j]``: leaf scans read memory in sequence);
- ``max_depth`` int (below).

An empty tree (n = 0) has one leaf node with ``node_count[0] == 0`` and an empty box
(lower = +inf, upper = -inf), so every traversal below finds nothing without a special case.
``max_depth`` (also an attribute of :class:`geom.AABBTree`) is the number of edges on the longest
root-to-leaf path; a depth-first stack never holds more than ``max_depth + 1`` entries, so
``stack_size(max_depth)`` entries are always enough.

How to traverse (write your own loop)
-------------------------------------
The plain pattern, for any test ``wanted(box)``::

    stack = np.empty(stack_size, np.intp)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not wanted(node):                 # e.g. boxes_overlap_row(qlo, qhi, node_lower,
            continue                         #                        node_upper, node)
        if node_left[node] < 0:              # leaf
            for j in range(node_start[node], node_start[node] + node_count[node]):
                item = order[j]
                ...                          # exact test of item
        else:
            stack[top] = node_left[node]
            stack[top + 1] = node_right[node]
            top += 2

Performance (measured on these traversals): taking row views such as ``node_lower[node]`` in
the loop, or calling a small njit helper that takes whole arrays and is not inlined by LLVM,
was 5-10x slower than indexing scalars (``node_lower[node, 0]``). The ``*_row(..., lower,
upper, row)`` helpers here (``box_distance2_row``, ``boxes_overlap_row``,
``segment_box_entry_row``, ``segment_box_row``) only forward scalars to a scalar function
(``*_scalar``) and inline; use them on the node arrays or on your own item arrays. The ``(3,)``
versions (``box_distance2(p, lo, hi)``, ``segment_box(s, e, lo, hi)``) are for one-off tests.
Allocate stacks once per chunk of queries, not once per query (see the template below).

Generic traversals without passing functions (the "leaf iterator" API)
----------------------------------------------------------------------
numba cannot cleanly cache a kernel that receives another jitted function as an argument or
closes over one made in a factory: see numba issues #2956 and #4534 (caching fails), #6251 /
PR #6373 (dispatcher arguments made cacheable, one cache entry per callee), and #6972 (the callee
is inlined into the cached caller, so the on-disk cache goes stale silently when the callee
changes, and "dynamic globals" warnings appear when a function object is held in a closure).
So no kernel here takes a function. Instead each traversal is a small *leaf iterator*: the
caller owns the stack arrays and the loop over the items of each leaf, and calls
``*_next_leaf`` to get the next leaf worth looking at. Everything is a plain global njit
function, so a caller's kernel module caches cleanly and only depends on this module by name
(clear numba's cache when this module changes: see CONTRIBUTING.md, "numba's cache caveat").

Nearest primitive to a point ``p (3,)`` (ordered depth-first: the nearer child is visited first,
nodes whose box is farther than the best distance found so far are pruned)::

    from geom._kernels.bvh import nearest_init, nearest_next_leaf

    stack_nodes = np.empty(stack_size, np.intp)
    stack_keys = np.empty(stack_size, np.float64)
    best_d2, best_item = np.inf, -1
    top = nearest_init(stack_nodes, stack_keys, node_lower, node_upper, p)
    while True:
        leaf, top = nearest_next_leaf(stack_nodes, stack_keys, top, best_d2, p,
                                      node_lower, node_upper, node_left, node_right)
        if leaf < 0:
            break
        for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
            item = order[j]
            d2 = my_point_primitive_distance2(p, item)     # the caller's own kernel
            if d2 < best_d2 or (d2 == best_d2 and item < best_item):
                best_d2, best_item = d2, item

A node is pruned only when its box distance is *strictly* greater than ``best_d2``, so the
``(d2 == best_d2 and item < best_item)`` rule above finds the smallest index among the nearest
items (a deterministic tie-break). Start ``best_d2`` at a finite bound to search a ball only.

Segments ``s -> e`` (ordered by the parameter ``t`` at which the segment enters a node's box;
nodes entered after ``t_best`` are pruned; pass ``t_best = np.inf`` to visit every leaf the
segment touches, e.g. to count crossings)::

    from geom._kernels.bvh import segment_init, segment_next_leaf

    top = segment_init(stack_nodes, stack_keys, node_lower, node_upper, s, e)
    while True:
        leaf, top = segment_next_leaf(stack_nodes, stack_keys, top, t_best, s, e,
                                      node_lower, node_upper, node_left, node_right)
        if leaf < 0:
            break
        for j in ...:                       # exact segment-primitive test, update t_best

A whole batched kernel in another module (template; ``my_distance2`` is the caller's own njit
function taking scalars or row indices)::

    from geom._jit import njit, pjit, prange
    from geom._kernels.bvh import nearest_init, nearest_next_leaf, stack_size

    @pjit
    def closest_items(points, my_data, tree, n_chunks):
        node_lower, node_upper, node_left, node_right, node_start, node_count, order, \
            sorted_lower, sorted_upper, max_depth = tree
        q = points.shape[0]
        best = np.full(q, -1, np.intp)
        for c in prange(n_chunks):                          # chunks of query rows
            stack_nodes = np.empty(stack_size(max_depth), np.intp)
            stack_keys = np.empty(stack_size(max_depth))
            for i in range(c * q // n_chunks, (c + 1) * q // n_chunks):
                p = points[i]
                ...                                         # the loop above
        return best

called with the tree's record (``geom.AABBTree(...).flat``, ``TriangleMesh.face_tree``) and e.g.
``n_chunks = min(q, 8 * numba.get_num_threads())`` (at least 1).

Boxes ``[qlo, qhi]`` (closed: touching counts; no ordering): ``box_init(stack_nodes)`` and
``box_next_leaf(stack_nodes, top, qlo, qhi, node_lower, node_upper, node_left, node_right)``.

Leaves are returned only when their own box passes the test, so the caller's exact test of the
items is the only other work.
"""

import numpy as np

from geom._jit import chunk_bounds, njit, pjit, prange
from geom._kernels.tree import FlatTree, frozen

__all__ = [
    "EPS",
    "stack_size",
    "box_distance2",
    "box_distance2_row",
    "box_distance2_scalar",
    "boxes_overlap_scalar",
    "segment_box_entry_scalar",
    "boxes_overlap",
    "boxes_overlap_row",
    "segment_box",
    "segment_box_row",
    "segment_box_entry",
    "segment_box_entry_row",
    "build_sah",
    "refit_nodes_sorted",
    "refitted",
    "box_init",
    "box_next_leaf",
    "nearest_init",
    "nearest_next_leaf",
    "segment_init",
    "segment_next_leaf",
    "KIND_BOX",
    "KIND_SEGMENT",
    "pairs_round",
    "unpermute_pairs",
    "nearest_boxes",
    "segments_boxes_first",
]

# unit roundoff of float64 (2**-53)
EPS = 2.0**-53
# Relative widening of slab parameters: t = fl(fl(lo - s) / fl(e - s)) carries at most three
# roundings, |error| <= gamma_3 |t| with gamma_3 = 3u / (1 - 3u) (Higham, Accuracy and Stability
# of Numerical Algorithms, 3.1). Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2), widens the
# far parameter by 1 + 2 gamma_3; we widen both ends outward by 4 gamma_3 to have margin.
_WIDEN = 4.0 * (3.0 * EPS / (1.0 - 3.0 * EPS))
# absolute widening for parameters that underflow (relative bounds fail for subnormal results)
_TINY = 1e-300
# number of bins of the binned SAH build (Wald 2007, "On fast construction of SAH-based
# bounding volume hierarchies": 8 to 32 bins give nearly full SAH quality)
_BINS = 16


@njit
def stack_size(max_depth):
    """Entries a depth-first traversal stack needs for a tree of depth ``max_depth``."""
    return max_depth + 2


# The hot helpers take scalars only: a small njit function that takes arrays is often not
# inlined by LLVM, and then every call passes whole array structs (and reference counts); that
# measured 5-10x slower on tree traversals. The array-taking wrappers below are one call each,
# so they inline.


@njit(inline="always")
def _gap2(v, lo, hi):
    # squared distance from coordinate v to the interval [lo, hi]
    if v < lo:
        return (lo - v) * (lo - v)
    if v > hi:
        return (v - hi) * (v - hi)
    return 0.0


@njit(inline="always")
def box_distance2_scalar(p0, p1, p2, lo0, lo1, lo2, hi0, hi1, hi2):
    """Squared distance from point ``(p0, p1, p2)`` to the box ``[lo, hi]``, scalars only."""
    return _gap2(p0, lo0, hi0) + _gap2(p1, lo1, hi1) + _gap2(p2, lo2, hi2)


@njit
def box_distance2(p, lo, hi):
    """Squared Euclidean distance from point ``p (3,)`` to the closed box ``[lo, hi]`` (0 inside).

    An empty box (lo = +inf, hi = -inf) gives inf.
    """
    return box_distance2_scalar(p[0], p[1], p[2], lo[0], lo[1], lo[2], hi[0], hi[1], hi[2])


@njit(inline="always")
def box_distance2_row(p, lower, upper, row):
    """:func:`box_distance2` to box ``row`` of ``lower, upper (m, 3)`` (no array views)."""
    return box_distance2_scalar(p[0], p[1], p[2], lower[row, 0], lower[row, 1], lower[row, 2],
                                upper[row, 0], upper[row, 1], upper[row, 2])


@njit
def boxes_overlap_scalar(alo0, alo1, alo2, ahi0, ahi1, ahi2, blo0, blo1, blo2, bhi0, bhi1,
                         bhi2):
    """True when closed boxes ``[alo, ahi]`` and ``[blo, bhi]`` share a point, scalars only."""
    return (
        alo0 <= bhi0
        and blo0 <= ahi0
        and alo1 <= bhi1
        and blo1 <= ahi1
        and alo2 <= bhi2
        and blo2 <= ahi2
    )


@njit
def boxes_overlap(alo, ahi, blo, bhi):
    """True when closed boxes ``[alo, ahi]`` and ``[blo, bhi]`` (each (3,)) share a point."""
    return boxes_overlap_scalar(alo[0], alo[1], alo[2], ahi[0], ahi[1], ahi[2], blo[0], blo[1],
                                blo[2], bhi[0], bhi[1], bhi[2])


@njit
def boxes_overlap_row(qlo, qhi, lower, upper, row):
    """:func:`boxes_overlap` of ``[qlo, qhi]`` (each (3,)) and box ``row`` of ``lower, upper``."""
    return boxes_overlap_scalar(qlo[0], qlo[1], qlo[2], qhi[0], qhi[1], qhi[2], lower[row, 0],
                                lower[row, 1], lower[row, 2], upper[row, 0], upper[row, 1],
                                upper[row, 2])


@njit
def _slab(s, d, lo, hi, t0, t1):
    # clip [t0, t1] by one slab of the box: coordinate s + t d in [lo, hi]; t0 > t1 when empty
    if d == 0.0:
        if s < lo or s > hi:
            return 1.0, 0.0
        return t0, t1
    ta = (lo - s) / d
    tb = (hi - s) / d
    if ta > tb:
        ta, tb = tb, ta
    ta = ta - abs(ta) * _WIDEN - _TINY
    tb = tb + abs(tb) * _WIDEN + _TINY
    return max(t0, ta), min(t1, tb)


@njit
def segment_box_entry_scalar(s0, s1, s2, e0, e1, e2, lo0, lo1, lo2, hi0, hi1, hi2):
    """:func:`segment_box_entry` with scalar arguments."""
    t0, t1 = _slab(s0, e0 - s0, lo0, hi0, 0.0, 1.0)
    if t0 > t1:
        return np.inf
    t0, t1 = _slab(s1, e1 - s1, lo1, hi1, t0, t1)
    if t0 > t1:
        return np.inf
    t0, t1 = _slab(s2, e2 - s2, lo2, hi2, t0, t1)
    if t0 > t1:
        return np.inf
    return t0


@njit
def segment_box_entry(s, e, lo, hi):
    """Conservative entry parameter of the segment ``s + t (e - s)``, t in [0, 1], into a box.

    Returns a ``t_enter`` in [0, 1] that is never larger than the exact entry parameter (up to
    the widening), or ``inf`` when the segment certainly misses the closed box ``[lo, hi]``.
    Never returns inf for a box the exact segment touches (faces, edges, corners included).

    Notes
    -----
    Slab method (Kay & Kajiya 1986) made robust as in Ize 2013, "Robust BVH Ray Traversal",
    JCGT 2(2): every slab parameter is widened outward by a bound on its rounding error.
    A zero direction component (``e[a] == s[a]``, which in floating point is exactly when
    ``e[a] - s[a] == 0``) is decided exactly by ``lo[a] <= s[a] <= hi[a]``, so no 0 * inf NaN
    arises. Overflow of ``e - s`` (coordinates near 1e308) is not handled.
    """
    return segment_box_entry_scalar(s[0], s[1], s[2], e[0], e[1], e[2], lo[0], lo[1], lo[2],
                                    hi[0], hi[1], hi[2])


@njit
def segment_box_entry_row(s, e, lower, upper, row):
    """:func:`segment_box_entry` into box ``row`` of ``lower, upper (m, 3)`` (no array views)."""
    return segment_box_entry_scalar(s[0], s[1], s[2], e[0], e[1], e[2], lower[row, 0],
                                    lower[row, 1], lower[row, 2], upper[row, 0],
                                    upper[row, 1], upper[row, 2])


@njit
def segment_box(s, e, lo, hi):
    """True unless the segment ``s -> e`` (each (3,)) certainly misses the closed box.

    Conservative (see :func:`segment_box_entry`): never False for a box the segment touches;
    may be True for a box it misses by a few ulps.
    """
    return segment_box_entry(s, e, lo, hi) < np.inf


@njit
def segment_box_row(s, e, lower, upper, row):
    """:func:`segment_box` for box ``row`` of ``lower, upper (m, 3)`` (no array views)."""
    return segment_box_entry_row(s, e, lower, upper, row) < np.inf


# ----------------------------------------------------------------------------------------
# build


@njit
def _half_area(dx, dy, dz, scale):
    # half surface area, plus a small perimeter term so that trees over points or segments
    # (zero area) still prefer balanced splits: the metric stays monotone under inclusion
    return dx * dy + dy * dz + dz * dx + 1e-3 * scale * (dx + dy + dz)


@njit
def _range_bounds(lower, upper, centroid, start, count, box, cbox):
    # box (6,) = lower corner, upper corner of rows start..start+count; cbox the same for
    # their centroids
    for a in range(3):
        box[a] = np.inf
        box[3 + a] = -np.inf
        cbox[a] = np.inf
        cbox[3 + a] = -np.inf
    for j in range(start, start + count):
        for a in range(3):
            if lower[j, a] < box[a]:
                box[a] = lower[j, a]
            if upper[j, a] > box[3 + a]:
                box[3 + a] = upper[j, a]
            c = centroid[j, a]
            if c < cbox[a]:
                cbox[a] = c
            if c > cbox[3 + a]:
                cbox[3 + a] = c


@njit
def _bin_of(c, cmin, scale):
    b = int((c - cmin) * scale)
    if b >= _BINS:
        b = _BINS - 1
    if b < 0:
        b = 0
    return b


@njit
def _swap_rows(lower, upper, centroid, order, i, j):
    for a in range(3):
        t = lower[i, a]
        lower[i, a] = lower[j, a]
        lower[j, a] = t
        t = upper[i, a]
        upper[i, a] = upper[j, a]
        upper[j, a] = t
        t = centroid[i, a]
        centroid[i, a] = centroid[j, a]
        centroid[j, a] = t
    k = order[i]
    order[i] = order[j]
    order[j] = k


@njit
def _grow(cbox, centroid, j):
    for a in range(3):
        c = centroid[j, a]
        if c < cbox[a]:
            cbox[a] = c
        if c > cbox[3 + a]:
            cbox[3 + a] = c


@njit
def _build_range(root, root_depth, root_cbox, lower, upper, centroid, order, node_lower,
                 node_upper, node_left, node_right, node_start, node_count, next_node,
                 leaf_size, defer_size, task_node, task_depth, task_cbox, n_tasks):
    """Build the subtree below ``root`` (its box, start and count already set).

    Rows ``node_start[root] : + node_count[root]`` of ``lower, upper, centroid, order`` are
    permuted in place; new nodes are numbered from ``next_node`` on. Nodes of more than
    ``leaf_size`` and at most ``defer_size`` items are not split but appended to the task
    arrays (from index ``n_tasks``) for a later, parallel pass. Returns
    ``(next_node, max_depth, n_tasks)``.
    """
    cap = node_count[root] + 2
    st_node = np.empty(cap, np.intp)
    st_depth = np.empty(cap, np.intp)
    st_cbox = np.empty((cap, 6))
    st_node[0] = root
    st_depth[0] = root_depth
    for k in range(6):
        st_cbox[0, k] = root_cbox[k]
    top = 1
    max_depth = root_depth
    bin_count = np.empty((3, _BINS), np.intp)
    bin_box = np.empty((3, _BINS, 6))
    right_area = np.empty(_BINS)
    right_count = np.empty(_BINS, np.intp)
    scales = np.empty(3)
    cbox = np.empty(6)
    left_cbox = np.empty(6)
    right_cbox = np.empty(6)
    left_box = np.empty(6)
    right_box = np.empty(6)
    while top > 0:
        top -= 1
        node = st_node[top]
        depth = st_depth[top]
        for k in range(6):
            cbox[k] = st_cbox[top, k]
        if depth > max_depth:
            max_depth = depth
        start = node_start[node]
        count = node_count[node]
        if count <= leaf_size:
            continue
        if count <= defer_size:
            task_node[n_tasks] = node
            task_depth[n_tasks] = depth
            for k in range(6):
                task_cbox[n_tasks, k] = cbox[k]
            n_tasks += 1
            continue

        size_scale = 0.0
        for a in range(3):
            size_scale += node_upper[node, a] - node_lower[node, a]
        # bin the centroids along the widest centroid axis
        # (Wald 2007, "On fast construction of SAH-based bounding volume hierarchies")
        widest = 0
        for a in range(3):
            if cbox[3 + a] - cbox[a] > cbox[3 + widest] - cbox[widest]:
                widest = a
        for a in range(3):
            extent = cbox[3 + a] - cbox[a]
            scales[a] = _BINS / extent if extent > 0.0 else 0.0
            if a != widest:
                # Binning only the widest centroid axis builds faster than all three,
                # at nearly the same SAH cost (benchmarks/README.md, trees).
                scales[a] = 0.0
            for b in range(_BINS):
                bin_count[a, b] = 0
                for k in range(3):
                    bin_box[a, b, k] = np.inf
                    bin_box[a, b, 3 + k] = -np.inf
        for j in range(start, start + count):
            for a in range(3):
                if scales[a] == 0.0:
                    continue
                b = _bin_of(centroid[j, a], cbox[a], scales[a])
                bin_count[a, b] += 1
                for k in range(3):
                    if lower[j, k] < bin_box[a, b, k]:
                        bin_box[a, b, k] = lower[j, k]
                    if upper[j, k] > bin_box[a, b, 3 + k]:
                        bin_box[a, b, 3 + k] = upper[j, k]

        best_cost = np.inf
        best_axis = -1
        best_bin = -1
        for a in range(3):
            if scales[a] == 0.0:
                continue
            for k in range(3):
                right_box[k] = np.inf
                right_box[3 + k] = -np.inf
            rc = 0
            for b in range(_BINS - 1, 0, -1):
                rc += bin_count[a, b]
                for k in range(3):
                    right_box[k] = min(right_box[k], bin_box[a, b, k])
                    right_box[3 + k] = max(right_box[3 + k], bin_box[a, b, 3 + k])
                right_count[b] = rc
                right_area[b] = 0.0
                if rc > 0:
                    right_area[b] = _half_area(right_box[3] - right_box[0],
                                               right_box[4] - right_box[1],
                                               right_box[5] - right_box[2], size_scale)
            for k in range(3):
                left_box[k] = np.inf
                left_box[3 + k] = -np.inf
            lc = 0
            for b in range(_BINS - 1):
                lc += bin_count[a, b]
                for k in range(3):
                    left_box[k] = min(left_box[k], bin_box[a, b, k])
                    left_box[3 + k] = max(left_box[3 + k], bin_box[a, b, 3 + k])
                rc = right_count[b + 1]
                if lc == 0 or rc == 0:
                    continue
                cost = (
                    _half_area(left_box[3] - left_box[0], left_box[4] - left_box[1],
                               left_box[5] - left_box[2], size_scale) * lc
                    + right_area[b + 1] * rc
                )
                if cost < best_cost:
                    best_cost = cost
                    best_axis = a
                    best_bin = b

        if best_axis < 0:
            # all centroids coincide (e.g. identical boxes): split the range in the middle
            n_left = count // 2
            _range_bounds(lower, upper, centroid, start, n_left, left_box, left_cbox)
            _range_bounds(lower, upper, centroid, start + n_left, count - n_left, right_box,
                          right_cbox)
        else:
            # children's boxes from the bins, centroid boxes accumulated while partitioning
            for k in range(3):
                left_box[k] = np.inf
                left_box[3 + k] = -np.inf
                right_box[k] = np.inf
                right_box[3 + k] = -np.inf
                left_cbox[k] = np.inf
                left_cbox[3 + k] = -np.inf
                right_cbox[k] = np.inf
                right_cbox[3 + k] = -np.inf
            for b in range(_BINS):
                side = left_box if b <= best_bin else right_box
                for k in range(3):
                    side[k] = min(side[k], bin_box[best_axis, b, k])
                    side[3 + k] = max(side[3 + k], bin_box[best_axis, b, 3 + k])
            # partition rows start..start+count: bin <= best_bin goes left; every row is
            # classified exactly once
            i = start
            j = start + count - 1
            cmin = cbox[best_axis]
            scale = scales[best_axis]
            while i <= j:
                if _bin_of(centroid[i, best_axis], cmin, scale) <= best_bin:
                    _grow(left_cbox, centroid, i)
                    i += 1
                else:
                    _swap_rows(lower, upper, centroid, order, i, j)
                    _grow(right_cbox, centroid, j)
                    j -= 1
            n_left = i - start

        left = next_node
        right = next_node + 1
        next_node += 2
        node_left[node] = left
        node_right[node] = right
        node_start[left] = start
        node_count[left] = n_left
        node_start[right] = start + n_left
        node_count[right] = count - n_left
        for k in range(3):
            node_lower[left, k] = left_box[k]
            node_upper[left, k] = left_box[3 + k]
            node_lower[right, k] = right_box[k]
            node_upper[right, k] = right_box[3 + k]
        # push right first so that the left subtree is built (and numbered) first
        st_node[top] = right
        st_depth[top] = depth + 1
        st_node[top + 1] = left
        st_depth[top + 1] = depth + 1
        for k in range(6):
            st_cbox[top, k] = right_cbox[k]
            st_cbox[top + 1, k] = left_cbox[k]
        top += 2
    return next_node, max_depth, n_tasks


@njit
def _build_top(lower, upper, leaf_size, n_threads):
    # the tree serially down to nodes of at most defer_size items (all of it when
    # defer_size < 0), those nodes listed as tasks for _build_subtrees
    n = lower.shape[0]
    max_nodes = max(2 * n - 1, 1)
    node_lower = np.empty((max_nodes, 3))
    node_upper = np.empty((max_nodes, 3))
    node_left = np.full(max_nodes, -1, np.intp)
    node_right = np.full(max_nodes, -1, np.intp)
    node_start = np.zeros(max_nodes, np.intp)
    node_count = np.zeros(max_nodes, np.intp)
    order = np.arange(n).astype(np.intp)
    lo = lower.copy()
    hi = upper.copy()
    centroid = np.empty((n, 3))
    for i in range(n):
        for a in range(3):
            centroid[i, a] = 0.5 * lo[i, a] + 0.5 * hi[i, a]
    box = np.empty(6)
    cbox = np.empty(6)
    _range_bounds(lo, hi, centroid, 0, n, box, cbox)
    for a in range(3):
        node_lower[0, a] = box[a]
        node_upper[0, a] = box[3 + a]
    node_start[0] = 0
    node_count[0] = n

    defer_size = -1
    if n_threads > 1 and n >= 4096:
        defer_size = max(leaf_size, n // (8 * n_threads))
    max_tasks = n // (leaf_size + 1) + 1
    task_node = np.empty(max_tasks, np.intp)
    task_depth = np.empty(max_tasks, np.intp)
    task_cbox = np.empty((max_tasks, 6))
    n_top, max_depth, n_tasks = _build_range(0, 0, cbox, lo, hi, centroid, order, node_lower,
                                             node_upper, node_left, node_right, node_start,
                                             node_count, 1, leaf_size, defer_size, task_node,
                                             task_depth, task_cbox, 0)
    return (node_lower, node_upper, node_left, node_right, node_start, node_count, order, lo,
            hi, centroid, n_top, max_depth, task_node[:n_tasks], task_depth[:n_tasks],
            task_cbox[:n_tasks])


@pjit
def _build_subtrees(node_lower, node_upper, node_left, node_right, node_start, node_count,
                    order, lo, hi, centroid, n_top, max_depth, task_node, task_depth,
                    task_cbox, leaf_size, n_threads):
    # the deferred subtrees of _build_top in parallel, then the nodes compacted
    n_tasks = task_node.size
    # reserve node ranges: a subtree of c >= 1 items has at most 2c - 2 nodes below its root
    task_base = np.empty(n_tasks, np.intp)
    base = n_top
    for t in range(n_tasks):
        task_base[t] = base
        base += 2 * node_count[task_node[t]] - 2
    # largest tasks first, each to the least loaded thread (LPT scheduling)
    by_size = np.argsort(-node_count[task_node])
    thread_of = np.empty(n_tasks, np.intp)
    load = np.zeros(n_threads, np.intp)
    for r in range(n_tasks):
        t = by_size[r]
        g = np.argmin(load)
        thread_of[t] = g
        load[g] += node_count[task_node[t]]
    task_end = np.empty(n_tasks, np.intp)
    task_max_depth = np.zeros(n_tasks, np.intp)
    dummy_node = np.empty(0, np.intp)
    dummy_cbox = np.empty((0, 6))
    for g in prange(n_threads):
        for r in range(n_tasks):
            t = by_size[r]
            if thread_of[t] != g:
                continue
            end, depth, _ = _build_range(task_node[t], task_depth[t], task_cbox[t], lo, hi,
                                         centroid, order, node_lower, node_upper, node_left,
                                         node_right, node_start, node_count, task_base[t],
                                         leaf_size, -1, dummy_node, dummy_node, dummy_cbox, 0)
            task_end[t] = end
            task_max_depth[t] = depth
    for t in range(n_tasks):
        if task_max_depth[t] > max_depth:
            max_depth = task_max_depth[t]

    # compact: top nodes keep their ids, each task's range follows in task order
    remap = np.full(base, -1, np.intp)
    m = n_top
    for k in range(n_top):
        remap[k] = k
    for t in range(n_tasks):
        for k in range(task_base[t], task_end[t]):
            remap[k] = m
            m += 1
    out_lower = np.empty((m, 3))
    out_upper = np.empty((m, 3))
    out_left = np.empty(m, np.intp)
    out_right = np.empty(m, np.intp)
    out_start = np.empty(m, np.intp)
    out_count = np.empty(m, np.intp)
    for k in prange(base):
        new = remap[k]
        if new < 0:
            continue
        for a in range(3):
            out_lower[new, a] = node_lower[k, a]
            out_upper[new, a] = node_upper[k, a]
        out_left[new] = remap[node_left[k]] if node_left[k] >= 0 else -1
        out_right[new] = remap[node_right[k]] if node_right[k] >= 0 else -1
        out_start[new] = node_start[k]
        out_count[new] = node_count[k]
    return out_lower, out_upper, out_left, out_right, out_start, out_count, max_depth


def build_sah(lower, upper, leaf_size, n_threads):
    """Build a tree by the binned surface-area heuristic.

    Parameters
    ----------
    lower, upper : (n, 3) float64
        Item boxes, ``lower <= upper`` (validated by the caller).
    leaf_size : int
        Maximum number of items in a leaf (>= 1).
    n_threads : int
        Subtrees are built in parallel on this many threads (1: serial).

    Returns
    -------
    geom._kernels.tree.FlatTree
        Its arrays writable (the caller freezes them: :func:`geom._kernels.tree.frozen`);
        ``sorted_lower, sorted_upper`` are ``lower[order]``, ``upper[order]``.

    Notes
    -----
    Top-down binned SAH (Wald 2007, "On fast construction of SAH-based bounding volume
    hierarchies"): centroids are binned along each axis into ``_BINS`` bins and the plane with
    the smallest ``area(left) * count(left) + area(right) * count(right)`` is taken. Nodes of at
    most ``leaf_size`` items become leaves. When all centroids of a node coincide (identical
    boxes) the node is split at the middle of its range, so depth stays logarithmic.
    Item rows are permuted physically along with ``order`` so that every pass reads memory
    in sequence. The top of the tree is built serially until nodes have at most
    ``n / (8 n_threads)`` items; those subtrees are then built in parallel (largest first,
    greedily balanced over the threads) into reserved node ranges, which are compacted at the
    end, keeping every child's index larger than its parent's. The serial top
    (:func:`_build_top`) and the parallel subtrees (:func:`_build_subtrees`) are separate
    kernels, so a tree small enough to be built serially never compiles the parallel one.
    """
    top = _build_top(lower, upper, leaf_size, n_threads)
    (node_lower, node_upper, node_left, node_right, node_start, node_count, order, lo, hi,
     centroid, n_top, max_depth, task_node, task_depth, task_cbox) = top
    if task_node.size == 0:
        nodes = [a[:n_top].copy() for a in top[:6]]
    else:
        *nodes, max_depth = _build_subtrees(*top, leaf_size, n_threads)
    return FlatTree(*nodes, order, lo, hi, max_depth)


@njit
def refit_nodes_sorted(sorted_lower, sorted_upper, node_lower, node_upper, node_left,
                       node_right, node_start, node_count):
    """Recompute every node box from new item boxes, same topology (in place).

    The item boxes come in tree order (``sorted_lower[j]`` is the box of item ``order[j]``),
    so a leaf reads its contiguous rows, with no lookups through ``order``. Children always
    have larger indices than their parent (build order), so one pass from the last node to
    the root sees both children of a node before the node itself.
    """
    m = node_left.shape[0]
    for node in range(m - 1, -1, -1):
        left = node_left[node]
        if left < 0:
            for a in range(3):
                node_lower[node, a] = np.inf
                node_upper[node, a] = -np.inf
            for j in range(node_start[node], node_start[node] + node_count[node]):
                for a in range(3):
                    if sorted_lower[j, a] < node_lower[node, a]:
                        node_lower[node, a] = sorted_lower[j, a]
                    if sorted_upper[j, a] > node_upper[node, a]:
                        node_upper[node, a] = sorted_upper[j, a]
        else:
            right = node_right[node]
            for a in range(3):
                node_lower[node, a] = min(node_lower[left, a], node_lower[right, a])
                node_upper[node, a] = max(node_upper[left, a], node_upper[right, a])


def refitted(tree, sorted_lower, sorted_upper):
    """``tree`` over new item boxes, same topology, node boxes refitted (a new record).

    Parameters
    ----------
    tree : geom._kernels.tree.FlatTree
    sorted_lower, sorted_upper : (n, 3) float64
        The new item boxes in tree order (``sorted_lower[j]`` is item ``order[j]``'s), as
        many as the tree's items; kept, made read-only.

    Returns
    -------
    geom._kernels.tree.FlatTree
        The topology arrays shared with ``tree``, every array read-only.
    """
    node_lower = np.empty_like(tree.node_lower)
    node_upper = np.empty_like(tree.node_upper)
    refit_nodes_sorted(sorted_lower, sorted_upper, node_lower, node_upper, tree.node_left,
                       tree.node_right, tree.node_start, tree.node_count)
    return frozen(tree._replace(node_lower=node_lower, node_upper=node_upper,
                                sorted_lower=sorted_lower, sorted_upper=sorted_upper))


# ----------------------------------------------------------------------------------------
# leaf iterators


@njit
def box_init(stack_nodes):
    """Start a box traversal: push the root; returns the stack top (1)."""
    stack_nodes[0] = 0
    return 1


@njit
def box_next_leaf(stack_nodes, top, qlo, qhi, node_lower, node_upper, node_left, node_right):
    """Next leaf whose box meets the closed box ``[qlo, qhi]``; returns ``(leaf, top)``.

    ``leaf`` is -1 when the traversal is over.
    """
    while top > 0:
        top -= 1
        node = stack_nodes[top]
        if not boxes_overlap_row(qlo, qhi, node_lower, node_upper, node):
            continue
        if node_left[node] < 0:
            return node, top
        stack_nodes[top] = node_right[node]
        stack_nodes[top + 1] = node_left[node]
        top += 2
    return -1, 0


@njit
def nearest_init(stack_nodes, stack_keys, node_lower, node_upper, p):
    """Start a nearest search from point ``p (3,)``: push the root; returns the stack top."""
    stack_nodes[0] = 0
    stack_keys[0] = box_distance2_row(p, node_lower, node_upper, 0)
    return 1


@njit
def nearest_next_leaf(stack_nodes, stack_keys, top, best_d2, p, node_lower, node_upper,
                      node_left, node_right):
    """Next leaf whose box is within squared distance ``best_d2`` of ``p``; ``(leaf, top)``.

    Ordered depth-first: of two children the nearer is visited first; a node is skipped when
    its box distance is strictly greater than ``best_d2`` (pass the current best each call).
    ``leaf`` is -1 when the search is over.
    """
    while top > 0:
        top -= 1
        node = stack_nodes[top]
        if stack_keys[top] > best_d2:
            continue
        left = node_left[node]
        if left < 0:
            return node, top
        right = node_right[node]
        dl = box_distance2_row(p, node_lower, node_upper, left)
        dr = box_distance2_row(p, node_lower, node_upper, right)
        if dl <= dr:
            near, far, dn, df = left, right, dl, dr
        else:
            near, far, dn, df = right, left, dr, dl
        if df <= best_d2:
            stack_nodes[top] = far
            stack_keys[top] = df
            top += 1
        if dn <= best_d2:
            stack_nodes[top] = near
            stack_keys[top] = dn
            top += 1
    return -1, 0


@njit
def segment_init(stack_nodes, stack_keys, node_lower, node_upper, s, e):
    """Start a segment traversal ``s -> e``: push the root if touched; returns the stack top."""
    t = segment_box_entry_row(s, e, node_lower, node_upper, 0)
    if t == np.inf:
        return 0
    stack_nodes[0] = 0
    stack_keys[0] = t
    return 1


@njit
def segment_next_leaf(stack_nodes, stack_keys, top, t_best, s, e, node_lower, node_upper,
                      node_left, node_right):
    """Next leaf whose box the segment enters at a ``t <= t_best``; returns ``(leaf, top)``.

    Ordered by entry parameter among siblings (front to back); boxes are tested with the
    conservative :func:`segment_box_entry`, so no leaf the segment touches is skipped.
    ``leaf`` is -1 when the traversal is over.
    """
    while top > 0:
        top -= 1
        node = stack_nodes[top]
        if stack_keys[top] > t_best:
            continue
        left = node_left[node]
        if left < 0:
            return node, top
        right = node_right[node]
        tl = segment_box_entry_row(s, e, node_lower, node_upper, left)
        tr = segment_box_entry_row(s, e, node_lower, node_upper, right)
        if tl <= tr:
            near, far, tn, tf = left, right, tl, tr
        else:
            near, far, tn, tf = right, left, tr, tl
        # a missed box has t = inf: never pushed, even when t_best is inf
        if tf <= t_best and tf < np.inf:
            stack_nodes[top] = far
            stack_keys[top] = tf
            top += 1
        if tn <= t_best and tn < np.inf:
            stack_nodes[top] = near
            stack_keys[top] = tn
            top += 1
    return -1, 0


# ----------------------------------------------------------------------------------------
# batched queries of AABBTree: their ``lower, upper (n, 3)`` arguments are the item boxes in
# tree order (``lower[j]`` is the box of item ``order[j]``), so that leaf scans read memory
# contiguously


# kinds of batched pair queries: rows of (a, b) are query boxes (lower, upper) or segments
# (starts, ends)
KIND_BOX = 0
KIND_SEGMENT = 1


@njit
def _pairs_one(kind, a, b, tree, stack_nodes, stack_keys, out, offset, limit):
    # the items one query box / segment meets, written to out[offset:, 1] while the row is
    # below `limit`; returns how many there are (also those not written)
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, lower, \
        upper, _ = tree
    found = 0
    if kind == KIND_BOX:
        top = box_init(stack_nodes)
    else:
        top = segment_init(stack_nodes, stack_keys, node_lower, node_upper, a, b)
    while True:
        if kind == KIND_BOX:
            leaf, top = box_next_leaf(stack_nodes, top, a, b, node_lower, node_upper, node_left,
                                      node_right)
        else:
            leaf, top = segment_next_leaf(stack_nodes, stack_keys, top, np.inf, a, b,
                                          node_lower, node_upper, node_left, node_right)
        if leaf < 0:
            break
        for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
            if kind == KIND_BOX:
                meets = boxes_overlap_row(a, b, lower, upper, j)
            else:
                meets = segment_box_row(a, b, lower, upper, j)
            if meets:
                if offset + found < limit:
                    out[offset + found, 1] = order[j]
                found += 1
    return found



@pjit
def pairs_round(kind, a, b, tree, begin, end, capacity, counts):
    """One round of a single-pass pair query over chunks of query rows.

    Chunk ``c`` handles query rows ``begin[c]:end[c]`` and writes its items into its own
    block of ``capacity`` rows of the returned pool (column 1; column 0 is left for the
    caller). It stops before the first query whose items do not fit, so a chunk's block holds
    the complete results of rows ``begin[c]:stop[c]``, in order. ``kind`` is ``KIND_BOX``
    (rows of ``a, b (q, 3)`` are closed query boxes lower, upper) or ``KIND_SEGMENT``
    (segment starts, ends; conservative :func:`segment_box` test); ``tree`` is a
    :class:`geom._kernels.tree.FlatTree`.

    Returns
    -------
    pool : (len(begin) * capacity, 2) intp
    used : (len(begin),) intp
        Rows of each block in use.
    stop : (len(begin),) intp
        First query row of each chunk not done (``end[c]`` when the chunk is finished).
    counts : the argument, with the item count of every finished query row set
    """
    n_chunks = begin.shape[0]
    max_depth = tree.max_depth
    pool = np.empty((n_chunks * capacity, 2), np.intp)
    used = np.zeros(n_chunks, np.intp)
    stop = end.copy()
    for c in prange(n_chunks):
        stack_nodes = np.empty(stack_size(max_depth), np.intp)
        stack_keys = np.empty(stack_size(max_depth))
        base = c * capacity
        limit = base + capacity
        row = base
        for i in range(begin[c], end[c]):
            found = _pairs_one(kind, a[i], b[i], tree, stack_nodes, stack_keys, pool, row,
                               limit)
            if row + found > limit:
                stop[c] = i
                break
            counts[i] = found
            row += found
        used[c] = row - base
    return pool, used, stop, counts


@pjit
def nearest_boxes(points, tree, max_d2, n_chunks):
    """Nearest item box to each point: ``(d2 (q,), item (q,))``; smallest index among ties.

    Items farther than ``sqrt(max_d2)`` are not reported (d2 inf, item -1). ``tree`` is a
    :class:`geom._kernels.tree.FlatTree`.
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, lower, \
        upper, max_depth = tree
    q = points.shape[0]
    best_d2 = np.full(q, np.inf)
    best_item = np.full(q, -1, np.intp)
    bounds = chunk_bounds(q, n_chunks)
    for c in prange(n_chunks):
        size = stack_size(max_depth)
        stack_nodes = np.empty(size, np.intp)
        stack_keys = np.empty(size)
        for i in range(bounds[c], bounds[c + 1]):
            p = points[i]
            bd2 = max_d2
            bi = -1
            top = nearest_init(stack_nodes, stack_keys, node_lower, node_upper, p)
            while True:
                leaf, top = nearest_next_leaf(stack_nodes, stack_keys, top, bd2, p, node_lower,
                                              node_upper, node_left, node_right)
                if leaf < 0:
                    break
                for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
                    item = order[j]
                    d2 = box_distance2_row(p, lower, upper, j)
                    if d2 < bd2 or (d2 == bd2 and (bi < 0 or item < bi)):
                        bd2 = d2
                        bi = item
            if bi >= 0:
                best_d2[i] = bd2
                best_item[i] = bi
    return best_d2, best_item


@pjit
def segments_boxes_first(starts, ends, tree, n_chunks):
    """First item box each segment touches (conservative entry parameter), ``(t (q,), item)``.

    ``t`` is :func:`segment_box_entry` of the item box (inf and -1 for none); ties by index.
    ``tree`` is a :class:`geom._kernels.tree.FlatTree`.
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, lower, \
        upper, max_depth = tree
    q = starts.shape[0]
    best_t = np.full(q, np.inf)
    best_item = np.full(q, -1, np.intp)
    bounds = chunk_bounds(q, n_chunks)
    for c in prange(n_chunks):
        size = stack_size(max_depth)
        stack_nodes = np.empty(size, np.intp)
        stack_keys = np.empty(size)
        for i in range(bounds[c], bounds[c + 1]):
            s = starts[i]
            e = ends[i]
            bt = np.inf
            bi = -1
            top = segment_init(stack_nodes, stack_keys, node_lower, node_upper, s, e)
            while True:
                leaf, top = segment_next_leaf(stack_nodes, stack_keys, top, bt, s, e,
                                              node_lower, node_upper, node_left, node_right)
                if leaf < 0:
                    break
                for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
                    item = order[j]
                    t = segment_box_entry_row(s, e, lower, upper, j)
                    if t < bt or (t == bt and t < np.inf and item < bi):
                        bt = t
                        bi = item
            best_t[i] = bt
            best_item[i] = bi
    return best_t, best_item


@njit
def unpermute_pairs(items, counts, perm):
    """Regroup pair rows computed for permuted queries by original query index.

    Parameters
    ----------
    items : (m,) intp
        Items of the permuted queries, query ``r``'s rows contiguous and in order of ``r``.
    counts : (q,) intp
        Rows of each permuted query.
    perm : (q,) intp
        Permuted query ``r`` is original query ``perm[r]``.

    Returns
    -------
    (m, 2) intp rows ``(original query, item)``, grouped by original query in increasing order.
    """
    q = counts.shape[0]
    src = np.zeros(q + 1, np.intp)
    original_counts = np.empty(q, np.intp)
    for r in range(q):
        src[r + 1] = src[r] + counts[r]
        original_counts[perm[r]] = counts[r]
    dst = np.zeros(q + 1, np.intp)
    for i in range(q):
        dst[i + 1] = dst[i] + original_counts[i]
    # serial: a memory-bound copy, and a parallel region costs more than it saves on a
    # loaded machine
    out = np.empty((src[q], 2), np.intp)
    for r in range(q):
        i = perm[r]
        base = dst[i]
        for k in range(counts[r]):
            out[base + k, 0] = i
            out[base + k, 1] = items[src[r] + k]
    return out
