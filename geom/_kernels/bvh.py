"""Numba kernels of the axis-aligned bounding-box tree (:class:`geom.AABBTree`).

Flat node layout
----------------
A tree over ``n`` item boxes is a set of flat arrays (``m`` nodes, root is node 0):

- ``node_lower (m, 3)``, ``node_upper (m, 3)`` float64: the node's box (closed; it contains
  every item box below it exactly, no padding);
- ``node_left (m,)``, ``node_right (m,)`` intp: children, ``-1`` for a leaf (both);
- ``node_start (m,)``, ``node_count (m,)`` intp: a leaf's items are
  ``order[node_start[k] : node_start[k] + node_count[k]]`` (for an inner node they are the
  items of its whole subtree: subtrees own contiguous ranges of ``order``);
- ``order (n,)`` intp: item indices, permuted so that every node's items are contiguous.

An empty tree (n = 0) has one leaf node with ``node_count[0] == 0`` and an empty box
(lower = +inf, upper = -inf), so every traversal below finds nothing without a special case.
``max_depth`` (an attribute of :class:`geom.AABBTree`) is the number of edges on the longest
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
        if not wanted(node_lower[node], node_upper[node]):
            continue
        if node_left[node] < 0:              # leaf
            for j in range(node_start[node], node_start[node] + node_count[node]):
                item = order[j]
                ...                          # exact test of item
        else:
            stack[top] = node_left[node]
            stack[top + 1] = node_right[node]
            top += 2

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
(remember to clear caches when this module changes: see /work/notes/common.md).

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

Boxes ``[qlo, qhi]`` (closed: touching counts; no ordering): ``box_init(stack_nodes)`` and
``box_next_leaf(stack_nodes, top, qlo, qhi, node_lower, node_upper, node_left, node_right)``.

Leaves are returned only when their own box passes the test, so the caller's exact test of the
items is the only other work.
"""

import numpy as np

from geom._jit import njit, pjit, prange

__all__ = [
    "EPS",
    "stack_size",
    "box_distance2",
    "boxes_overlap",
    "segment_box",
    "segment_box_entry",
    "build_sah",
    "refit_nodes",
    "box_init",
    "box_next_leaf",
    "nearest_init",
    "nearest_next_leaf",
    "segment_init",
    "segment_next_leaf",
    "KIND_BOX",
    "KIND_SEGMENT",
    "count_pairs",
    "fill_pairs",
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


@njit
def box_distance2(p, lo, hi):
    """Squared Euclidean distance from point ``p (3,)`` to the closed box ``[lo, hi]`` (0 inside).

    An empty box (lo = +inf, hi = -inf) gives inf.
    """
    d2 = 0.0
    for a in range(3):
        if p[a] < lo[a]:
            d = lo[a] - p[a]
            d2 += d * d
        elif p[a] > hi[a]:
            d = p[a] - hi[a]
            d2 += d * d
    return d2


@njit
def boxes_overlap(alo, ahi, blo, bhi):
    """True when closed boxes ``[alo, ahi]`` and ``[blo, bhi]`` (each (3,)) share a point."""
    return (
        alo[0] <= bhi[0]
        and blo[0] <= ahi[0]
        and alo[1] <= bhi[1]
        and blo[1] <= ahi[1]
        and alo[2] <= bhi[2]
        and blo[2] <= ahi[2]
    )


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
    t0 = 0.0
    t1 = 1.0
    for a in range(3):
        d = e[a] - s[a]
        if d == 0.0:
            if s[a] < lo[a] or s[a] > hi[a]:
                return np.inf
            continue
        ta = (lo[a] - s[a]) / d
        tb = (hi[a] - s[a]) / d
        if ta > tb:
            ta, tb = tb, ta
        ta = ta - abs(ta) * _WIDEN - _TINY
        tb = tb + abs(tb) * _WIDEN + _TINY
        if ta > t0:
            t0 = ta
        if tb < t1:
            t1 = tb
        if t0 > t1:
            return np.inf
    return t0


@njit
def segment_box(s, e, lo, hi):
    """True unless the segment ``s -> e`` (each (3,)) certainly misses the closed box.

    Conservative (see :func:`segment_box_entry`): never False for a box the segment touches;
    may be True for a box it misses by a few ulps.
    """
    return segment_box_entry(s, e, lo, hi) < np.inf


# ----------------------------------------------------------------------------------------
# build


@njit
def _half_area(dx, dy, dz, scale):
    # half surface area, plus a small perimeter term so that trees over points or segments
    # (zero area) still prefer balanced splits: the metric stays monotone under inclusion
    return dx * dy + dy * dz + dz * dx + 1e-3 * scale * (dx + dy + dz)


@njit
def _node_bounds(lower, upper, centroid, order, start, count, lo, hi, clo, chi):
    for a in range(3):
        lo[a] = np.inf
        hi[a] = -np.inf
        clo[a] = np.inf
        chi[a] = -np.inf
    for j in range(start, start + count):
        item = order[j]
        for a in range(3):
            if lower[item, a] < lo[a]:
                lo[a] = lower[item, a]
            if upper[item, a] > hi[a]:
                hi[a] = upper[item, a]
            c = centroid[item, a]
            if c < clo[a]:
                clo[a] = c
            if c > chi[a]:
                chi[a] = c


@njit
def _bin_of(c, cmin, scale):
    b = int((c - cmin) * scale)
    if b >= _BINS:
        b = _BINS - 1
    if b < 0:
        b = 0
    return b


@njit
def build_sah(lower, upper, leaf_size):
    """Build a tree by the binned surface-area heuristic.

    Parameters
    ----------
    lower, upper : (n, 3) float64
        Item boxes, ``lower <= upper`` (validated by the caller).
    leaf_size : int
        Maximum number of items in a leaf (>= 1).

    Returns
    -------
    node_lower, node_upper : (m, 3) float64
    node_left, node_right, node_start, node_count : (m,) intp
    order : (n,) intp
    max_depth : int

    Notes
    -----
    Top-down binned SAH (Wald 2007, "On fast construction of SAH-based bounding volume
    hierarchies"): centroids are binned along each axis into ``_BINS`` bins and the plane with
    the smallest ``area(left) * count(left) + area(right) * count(right)`` is taken. Nodes of at
    most ``leaf_size`` items become leaves. When all centroids of a node coincide (identical
    boxes) the node is split at the middle of its range, so depth stays logarithmic.
    """
    n = lower.shape[0]
    max_nodes = max(2 * n - 1, 1)
    node_lower = np.empty((max_nodes, 3))
    node_upper = np.empty((max_nodes, 3))
    node_left = np.full(max_nodes, -1, np.intp)
    node_right = np.full(max_nodes, -1, np.intp)
    node_start = np.zeros(max_nodes, np.intp)
    node_count = np.zeros(max_nodes, np.intp)
    order = np.arange(n).astype(np.intp)
    centroid = np.empty((n, 3))
    for i in range(n):
        for a in range(3):
            centroid[i, a] = 0.5 * lower[i, a] + 0.5 * upper[i, a]

    # work stack of pending nodes: node id, start, count, depth
    cap = max(n, 1) + 1
    st_node = np.empty(cap, np.intp)
    st_start = np.empty(cap, np.intp)
    st_count = np.empty(cap, np.intp)
    st_depth = np.empty(cap, np.intp)
    st_node[0] = 0
    st_start[0] = 0
    st_count[0] = n
    st_depth[0] = 0
    top = 1
    n_nodes = 1
    max_depth = 0

    lo = np.empty(3)
    hi = np.empty(3)
    clo = np.empty(3)
    chi = np.empty(3)
    bin_count = np.empty((3, _BINS), np.intp)
    bin_lo = np.empty((3, _BINS, 3))
    bin_hi = np.empty((3, _BINS, 3))
    right_area = np.empty(_BINS)
    right_count = np.empty(_BINS, np.intp)
    scales = np.empty(3)

    while top > 0:
        top -= 1
        node = st_node[top]
        start = st_start[top]
        count = st_count[top]
        depth = st_depth[top]
        if depth > max_depth:
            max_depth = depth
        _node_bounds(lower, upper, centroid, order, start, count, lo, hi, clo, chi)
        for a in range(3):
            node_lower[node, a] = lo[a]
            node_upper[node, a] = hi[a]
        node_start[node] = start
        node_count[node] = count
        if count <= leaf_size:
            continue

        size_scale = (hi[0] - lo[0]) + (hi[1] - lo[1]) + (hi[2] - lo[2])
        # bin centroids along every axis with a positive centroid extent
        for a in range(3):
            extent = chi[a] - clo[a]
            scales[a] = _BINS / extent if extent > 0.0 else 0.0
            for b in range(_BINS):
                bin_count[a, b] = 0
                for k in range(3):
                    bin_lo[a, b, k] = np.inf
                    bin_hi[a, b, k] = -np.inf
        for j in range(start, start + count):
            item = order[j]
            for a in range(3):
                if scales[a] == 0.0:
                    continue
                b = _bin_of(centroid[item, a], clo[a], scales[a])
                bin_count[a, b] += 1
                for k in range(3):
                    if lower[item, k] < bin_lo[a, b, k]:
                        bin_lo[a, b, k] = lower[item, k]
                    if upper[item, k] > bin_hi[a, b, k]:
                        bin_hi[a, b, k] = upper[item, k]

        best_cost = np.inf
        best_axis = -1
        best_bin = -1
        for a in range(3):
            if scales[a] == 0.0:
                continue
            # sweep from the right: area and count of bins b.._BINS-1
            rlo0 = np.inf
            rlo1 = np.inf
            rlo2 = np.inf
            rhi0 = -np.inf
            rhi1 = -np.inf
            rhi2 = -np.inf
            rc = 0
            for b in range(_BINS - 1, 0, -1):
                rc += bin_count[a, b]
                rlo0 = min(rlo0, bin_lo[a, b, 0])
                rlo1 = min(rlo1, bin_lo[a, b, 1])
                rlo2 = min(rlo2, bin_lo[a, b, 2])
                rhi0 = max(rhi0, bin_hi[a, b, 0])
                rhi1 = max(rhi1, bin_hi[a, b, 1])
                rhi2 = max(rhi2, bin_hi[a, b, 2])
                right_count[b] = rc
                if rc > 0:
                    right_area[b] = _half_area(rhi0 - rlo0, rhi1 - rlo1, rhi2 - rlo2, size_scale)
                else:
                    right_area[b] = 0.0
            llo0 = np.inf
            llo1 = np.inf
            llo2 = np.inf
            lhi0 = -np.inf
            lhi1 = -np.inf
            lhi2 = -np.inf
            lc = 0
            for b in range(_BINS - 1):
                lc += bin_count[a, b]
                llo0 = min(llo0, bin_lo[a, b, 0])
                llo1 = min(llo1, bin_lo[a, b, 1])
                llo2 = min(llo2, bin_lo[a, b, 2])
                lhi0 = max(lhi0, bin_hi[a, b, 0])
                lhi1 = max(lhi1, bin_hi[a, b, 1])
                lhi2 = max(lhi2, bin_hi[a, b, 2])
                rc = right_count[b + 1]
                if lc == 0 or rc == 0:
                    continue
                cost = (
                    _half_area(lhi0 - llo0, lhi1 - llo1, lhi2 - llo2, size_scale) * lc
                    + right_area[b + 1] * rc
                )
                if cost < best_cost:
                    best_cost = cost
                    best_axis = a
                    best_bin = b

        if best_axis < 0:
            # all centroids coincide: split the range in the middle
            n_left = count // 2
        else:
            # partition order[start:start+count]: bin <= best_bin goes left
            i = start
            j = start + count - 1
            cmin = clo[best_axis]
            scale = scales[best_axis]
            while i <= j:
                if _bin_of(centroid[order[i], best_axis], cmin, scale) <= best_bin:
                    i += 1
                else:
                    tmp = order[i]
                    order[i] = order[j]
                    order[j] = tmp
                    j -= 1
            n_left = i - start

        left = n_nodes
        right = n_nodes + 1
        n_nodes += 2
        node_left[node] = left
        node_right[node] = right
        # push right first so that the left subtree is built (and numbered) first
        st_node[top] = right
        st_start[top] = start + n_left
        st_count[top] = count - n_left
        st_depth[top] = depth + 1
        st_node[top + 1] = left
        st_start[top + 1] = start
        st_count[top + 1] = n_left
        st_depth[top + 1] = depth + 1
        top += 2

    return (
        node_lower[:n_nodes].copy(),
        node_upper[:n_nodes].copy(),
        node_left[:n_nodes].copy(),
        node_right[:n_nodes].copy(),
        node_start[:n_nodes].copy(),
        node_count[:n_nodes].copy(),
        order,
        max_depth,
    )


@njit
def refit_nodes(lower, upper, node_lower, node_upper, node_left, node_right, node_start,
                node_count, order):
    """Recompute every node box from new item boxes, same topology (in place).

    Children always have larger indices than their parent (build order), so one pass from the
    last node to the root sees both children of a node before the node itself.
    """
    m = node_left.shape[0]
    for node in range(m - 1, -1, -1):
        left = node_left[node]
        if left < 0:
            for a in range(3):
                node_lower[node, a] = np.inf
                node_upper[node, a] = -np.inf
            for j in range(node_start[node], node_start[node] + node_count[node]):
                item = order[j]
                for a in range(3):
                    if lower[item, a] < node_lower[node, a]:
                        node_lower[node, a] = lower[item, a]
                    if upper[item, a] > node_upper[node, a]:
                        node_upper[node, a] = upper[item, a]
        else:
            right = node_right[node]
            for a in range(3):
                node_lower[node, a] = min(node_lower[left, a], node_lower[right, a])
                node_upper[node, a] = max(node_upper[left, a], node_upper[right, a])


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
        if not boxes_overlap(node_lower[node], node_upper[node], qlo, qhi):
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
    stack_keys[0] = box_distance2(p, node_lower[0], node_upper[0])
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
        dl = box_distance2(p, node_lower[left], node_upper[left])
        dr = box_distance2(p, node_lower[right], node_upper[right])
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
    t = segment_box_entry(s, e, node_lower[0], node_upper[0])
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
        tl = segment_box_entry(s, e, node_lower[left], node_upper[left])
        tr = segment_box_entry(s, e, node_lower[right], node_upper[right])
        if tl <= tr:
            near, far, tn, tf = left, right, tl, tr
        else:
            near, far, tn, tf = right, left, tr, tl
        if tf <= t_best:
            stack_nodes[top] = far
            stack_keys[top] = tf
            top += 1
        if tn <= t_best:
            stack_nodes[top] = near
            stack_keys[top] = tn
            top += 1
    return -1, 0


# ----------------------------------------------------------------------------------------
# batched queries of AABBTree


# kinds of batched pair queries: rows of (a, b) are query boxes (lower, upper) or segments
# (starts, ends)
KIND_BOX = 0
KIND_SEGMENT = 1


@njit
def _pairs_one(kind, a, b, lower, upper, node_lower, node_upper, node_left, node_right,
               node_start, node_count, order, stack_nodes, stack_keys, out, offset):
    # count (offset < 0) or write (from out[offset]) the items one query box / segment meets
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
            item = order[j]
            if kind == KIND_BOX:
                meets = boxes_overlap(lower[item], upper[item], a, b)
            else:
                meets = segment_box(a, b, lower[item], upper[item])
            if meets:
                if offset >= 0:
                    out[offset + found, 1] = item
                found += 1
    return found


@njit
def _chunks(n, n_chunks):
    bounds = np.empty(n_chunks + 1, np.intp)
    for c in range(n_chunks + 1):
        bounds[c] = (n * c) // n_chunks
    return bounds


@pjit
def count_pairs(kind, a, b, lower, upper, node_lower, node_upper, node_left, node_right,
                node_start, node_count, order, max_depth, n_chunks):
    """Number of items each query meets: ``(q,)`` intp.

    ``kind`` is ``KIND_BOX`` (rows of ``a, b (q, 3)`` are closed query boxes lower, upper) or
    ``KIND_SEGMENT`` (segment starts, ends; conservative :func:`segment_box` test).
    """
    q = a.shape[0]
    counts = np.zeros(q, np.intp)
    dummy = np.empty((0, 2), np.intp)
    bounds = _chunks(q, n_chunks)
    for c in prange(n_chunks):
        stack_nodes = np.empty(stack_size(max_depth), np.intp)
        stack_keys = np.empty(stack_size(max_depth))
        for i in range(bounds[c], bounds[c + 1]):
            counts[i] = _pairs_one(kind, a[i], b[i], lower, upper, node_lower, node_upper,
                                   node_left, node_right, node_start, node_count, order,
                                   stack_nodes, stack_keys, dummy, -1)
    return counts


@pjit
def fill_pairs(kind, a, b, lower, upper, node_lower, node_upper, node_left, node_right,
               node_start, node_count, order, max_depth, offsets, n_chunks):
    """(query, item) pairs counted by :func:`count_pairs`, query i's rows at
    ``offsets[i]:offsets[i+1]`` (items in traversal order): ``(m, 2)`` intp."""
    q = a.shape[0]
    out = np.empty((offsets[q], 2), np.intp)
    bounds = _chunks(q, n_chunks)
    for c in prange(n_chunks):
        stack_nodes = np.empty(stack_size(max_depth), np.intp)
        stack_keys = np.empty(stack_size(max_depth))
        for i in range(bounds[c], bounds[c + 1]):
            found = _pairs_one(kind, a[i], b[i], lower, upper, node_lower, node_upper,
                               node_left, node_right, node_start, node_count, order,
                               stack_nodes, stack_keys, out, offsets[i])
            for r in range(offsets[i], offsets[i] + found):
                out[r, 0] = i
    return out


@njit
def _box_distance2_rows(p, lower, upper, item):
    # squared distance from p to item box `item`
    d2 = 0.0
    for a in range(3):
        if p[a] < lower[item, a]:
            d = lower[item, a] - p[a]
            d2 += d * d
        elif p[a] > upper[item, a]:
            d = p[a] - upper[item, a]
            d2 += d * d
    return d2


@pjit
def nearest_boxes(points, lower, upper, node_lower, node_upper, node_left, node_right,
                  node_start, node_count, order, max_depth, max_d2, n_chunks):
    """Nearest item box to each point: ``(d2 (q,), item (q,))``; smallest index among ties.

    Items farther than ``sqrt(max_d2)`` are not reported (d2 inf, item -1).
    """
    q = points.shape[0]
    best_d2 = np.full(q, np.inf)
    best_item = np.full(q, -1, np.intp)
    bounds = _chunks(q, n_chunks)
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
                    d2 = _box_distance2_rows(p, lower, upper, item)
                    if d2 < bd2 or (d2 == bd2 and (bi < 0 or item < bi)):
                        bd2 = d2
                        bi = item
            if bi >= 0:
                best_d2[i] = bd2
                best_item[i] = bi
    return best_d2, best_item


@pjit
def segments_boxes_first(starts, ends, lower, upper, node_lower, node_upper, node_left,
                         node_right, node_start, node_count, order, max_depth, n_chunks):
    """First item box each segment touches (conservative entry parameter), ``(t (q,), item)``.

    ``t`` is :func:`segment_box_entry` of the item box (inf and -1 for none); ties by index.
    """
    q = starts.shape[0]
    best_t = np.full(q, np.inf)
    best_item = np.full(q, -1, np.intp)
    bounds = _chunks(q, n_chunks)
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
                    t = segment_box_entry(s, e, lower[item], upper[item])
                    if t < bt or (t == bt and t < np.inf and item < bi):
                        bt = t
                        bi = item
            best_t[i] = bt
            best_item[i] = bi
    return best_t, best_item
