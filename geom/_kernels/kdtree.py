"""Numba kernels of the k-d tree (:class:`geom.KDTree`), any dimension ``dim >= 1``.

Flat node layout (``m`` nodes, root is node 0), like :mod:`geom._kernels.bvh`:

- ``node_lower (m, dim)``, ``node_upper (m, dim)`` float64: tight bounding box of the node's
  points (used for pruning: squared distance from the query to the box);
- ``node_left (m,)``, ``node_right (m,)`` intp: children, -1 for a leaf;
- ``node_start (m,)``, ``node_count (m,)`` intp: the node's points are
  ``sorted_data[node_start : node_start + node_count]`` with original indices
  ``order[node_start : node_start + node_count]``.

Every query is an ordered depth-first traversal with an explicit stack of ``max_depth + 2``
entries (nearer child first, nodes whose box is not closer than the current bound pruned),
parallel over query points in chunks (one stack per chunk).
"""

import numpy as np

from geom._jit import njit, pjit, prange

__all__ = [
    "build_kdtree",
    "knn",
    "count_ball",
    "fill_ball",
    "pairs_round",
    "morton_codes",
    "spatial_order",
]


@njit
def _swap(points, order, i, j):
    for a in range(points.shape[1]):
        t = points[i, a]
        points[i, a] = points[j, a]
        points[j, a] = t
    k = order[i]
    order[i] = order[j]
    order[j] = k


@njit
def _select(points, order, axis, lo, hi, kth):
    """Reorder rows ``lo:hi`` of ``points`` (and ``order`` alongside) so that row ``kth`` holds
    the row of that rank by coordinate ``axis``, smaller-or-equal ones before it and
    larger-or-equal after it.

    Hoare's selection (quickselect) with a median-of-three pivot; rows move physically so
    that later passes read memory in sequence.
    """
    hi -= 1
    while hi > lo:
        mid = (lo + hi) // 2
        # median of three into row mid
        if points[mid, axis] < points[lo, axis]:
            _swap(points, order, mid, lo)
        if points[hi, axis] < points[lo, axis]:
            _swap(points, order, hi, lo)
        if points[hi, axis] < points[mid, axis]:
            _swap(points, order, hi, mid)
        pivot = points[mid, axis]
        i = lo
        j = hi
        while i <= j:
            while points[i, axis] < pivot:
                i += 1
            while points[j, axis] > pivot:
                j -= 1
            if i <= j:
                _swap(points, order, i, j)
                i += 1
                j -= 1
        # now rows lo..j are <= pivot <= rows i..hi, and j < i
        if kth <= j:
            hi = j
        elif kth >= i:
            lo = i
        else:
            return


@njit
def build_kdtree(data, leafsize):
    """Build a median-split k-d tree.

    Parameters
    ----------
    data : (n, dim) float64
        Points (finite).
    leafsize : int
        Nodes of at most this many points are leaves (>= 1).

    Returns
    -------
    node_lower, node_upper : (m, dim) float64
    node_left, node_right, node_start, node_count : (m,) intp
    order : (n,) intp
        Point indices in tree order.
    sorted_data : (n, dim) float64
        ``data[order]``, so that leaf scans read contiguous memory.
    max_depth : int

    Notes
    -----
    Each inner node splits its points at the median along the axis of largest extent of its
    tight bounding box (like scipy's cKDTree with ``balanced_tree=True, compact_nodes=True``).
    A node whose points all coincide becomes a leaf whatever its size.
    """
    n, dim = data.shape
    half = max(1, (leafsize + 1) // 2)
    max_nodes = 2 * (n // half + 1) + 1
    node_lower = np.empty((max_nodes, dim))
    node_upper = np.empty((max_nodes, dim))
    node_left = np.full(max_nodes, -1, np.intp)
    node_right = np.full(max_nodes, -1, np.intp)
    node_start = np.zeros(max_nodes, np.intp)
    node_count = np.zeros(max_nodes, np.intp)
    order = np.arange(n).astype(np.intp)
    points = data.copy()  # rows permuted along with order; ends as sorted_data

    cap = 2 * 64 + max_nodes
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
    while top > 0:
        top -= 1
        node = st_node[top]
        start = st_start[top]
        count = st_count[top]
        depth = st_depth[top]
        if depth > max_depth:
            max_depth = depth
        for a in range(dim):
            node_lower[node, a] = np.inf
            node_upper[node, a] = -np.inf
        for j in range(start, start + count):
            for a in range(dim):
                v = points[j, a]
                if v < node_lower[node, a]:
                    node_lower[node, a] = v
                if v > node_upper[node, a]:
                    node_upper[node, a] = v
        node_start[node] = start
        node_count[node] = count
        if count <= leafsize:
            continue
        axis = 0
        extent = -1.0
        for a in range(dim):
            ext = node_upper[node, a] - node_lower[node, a]
            if ext > extent:
                extent = ext
                axis = a
        if not extent > 0.0:
            continue  # all points of the node coincide
        mid = start + count // 2
        _select(points, order, axis, start, start + count, mid)
        n_left = mid - start
        left = n_nodes
        right = n_nodes + 1
        n_nodes += 2
        node_left[node] = left
        node_right[node] = right
        st_node[top] = right
        st_start[top] = start + n_left
        st_count[top] = count - n_left
        st_depth[top] = depth + 1
        st_node[top + 1] = left
        st_start[top + 1] = start
        st_count[top + 1] = n_left
        st_depth[top + 1] = depth + 1
        top += 2

    sorted_data = points
    return (
        node_lower[:n_nodes].copy(),
        node_upper[:n_nodes].copy(),
        node_left[:n_nodes].copy(),
        node_right[:n_nodes].copy(),
        node_start[:n_nodes].copy(),
        node_count[:n_nodes].copy(),
        order,
        sorted_data,
        max_depth,
    )


@njit
def _box_d2(x, node_lower, node_upper, node):
    d2 = 0.0
    for a in range(x.shape[0]):
        v = x[a]
        lo = node_lower[node, a]
        if v < lo:
            d = lo - v
            d2 += d * d
        else:
            hi = node_upper[node, a]
            if v > hi:
                d = v - hi
                d2 += d * d
    return d2


@njit
def _point_d2(x, sorted_data, j):
    d2 = 0.0
    for a in range(x.shape[0]):
        d = x[a] - sorted_data[j, a]
        d2 += d * d
    return d2


@njit
def _chunks(n, n_chunks):
    bounds = np.empty(n_chunks + 1, np.intp)
    for c in range(n_chunks + 1):
        bounds[c] = (n * c) // n_chunks
    return bounds


@njit
def _knn_one(x, k, best_d2, best_i, sorted_data, order, node_lower, node_upper, node_left,
             node_right, node_start, node_count, stack_nodes, stack_keys):
    # best_d2[:k] holds the bound (sorted ascending, the last entry is the current bound);
    # a point is taken when strictly closer than the bound
    stack_nodes[0] = 0
    stack_keys[0] = _box_d2(x, node_lower, node_upper, 0)
    top = 1
    while top > 0:
        top -= 1
        if stack_keys[top] >= best_d2[k - 1]:
            continue
        node = stack_nodes[top]
        left = node_left[node]
        if left < 0:
            for j in range(node_start[node], node_start[node] + node_count[node]):
                d2 = _point_d2(x, sorted_data, j)
                if d2 < best_d2[k - 1]:
                    pos = k - 1
                    while pos > 0 and best_d2[pos - 1] > d2:
                        best_d2[pos] = best_d2[pos - 1]
                        best_i[pos] = best_i[pos - 1]
                        pos -= 1
                    best_d2[pos] = d2
                    best_i[pos] = order[j]
            continue
        right = node_right[node]
        dl = _box_d2(x, node_lower, node_upper, left)
        dr = _box_d2(x, node_lower, node_upper, right)
        if dl <= dr:
            near, far, dn, df = left, right, dl, dr
        else:
            near, far, dn, df = right, left, dr, dl
        bound = best_d2[k - 1]
        if df < bound:
            stack_nodes[top] = far
            stack_keys[top] = df
            top += 1
        if dn < bound:
            stack_nodes[top] = near
            stack_keys[top] = dn
            top += 1


@pjit
def knn(queries, k, bound2, sorted_data, order, node_lower, node_upper, node_left, node_right,
        node_start, node_count, max_depth, n_chunks):
    """k nearest neighbours of each query strictly within squared distance ``bound2``.

    Returns ``(d2 (q, k) float64, index (q, k) intp)``, sorted by distance; missing
    neighbours have d2 = inf and index n.
    """
    q = queries.shape[0]
    n = sorted_data.shape[0]
    out_d2 = np.empty((q, k))
    out_i = np.empty((q, k), np.intp)
    bounds = _chunks(q, n_chunks)
    for c in prange(n_chunks):
        stack_nodes = np.empty(max_depth + 2, np.intp)
        stack_keys = np.empty(max_depth + 2)
        for i in range(bounds[c], bounds[c + 1]):
            best_d2 = out_d2[i]
            best_i = out_i[i]
            for j in range(k):
                best_d2[j] = bound2
                best_i[j] = n
            _knn_one(queries[i], k, best_d2, best_i, sorted_data, order, node_lower,
                     node_upper, node_left, node_right, node_start, node_count, stack_nodes,
                     stack_keys)
            for j in range(k):
                if best_i[j] == n:
                    best_d2[j] = np.inf
    return out_d2, out_i


@njit
def _ball_one(x, r2, min_index, sorted_data, order, node_lower, node_upper, node_left,
              node_right, node_start, node_count, stack, out, offset):
    # count (offset < 0) or write the indices > min_index of points with |p - x|^2 <= r2
    found = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if _box_d2(x, node_lower, node_upper, node) > r2:
            continue
        left = node_left[node]
        if left < 0:
            for j in range(node_start[node], node_start[node] + node_count[node]):
                item = order[j]
                if item > min_index and _point_d2(x, sorted_data, j) <= r2:
                    if offset >= 0:
                        out[offset + found] = item
                    found += 1
            continue
        stack[top] = node_right[node]
        stack[top + 1] = left
        top += 2
    return found


@pjit
def count_ball(queries, r2, min_index, sorted_data, order, node_lower, node_upper, node_left,
               node_right, node_start, node_count, max_depth, n_chunks):
    """Points within squared distance ``r2[i]`` (closed) of each query, with index greater
    than ``min_index[i]``: counts ``(q,)`` intp."""
    q = queries.shape[0]
    counts = np.zeros(q, np.intp)
    dummy = np.empty(0, np.intp)
    bounds = _chunks(q, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(max_depth + 2, np.intp)
        for i in range(bounds[c], bounds[c + 1]):
            counts[i] = _ball_one(queries[i], r2[i], min_index[i], sorted_data, order,
                                  node_lower, node_upper, node_left, node_right, node_start,
                                  node_count, stack, dummy, -1)
    return counts


@pjit
def fill_ball(queries, r2, min_index, sorted_data, order, node_lower, node_upper, node_left,
              node_right, node_start, node_count, max_depth, offsets, n_chunks):
    """The indices counted by :func:`count_ball`, query i's sorted ascending at
    ``offsets[i]:offsets[i+1]``: ``(m,)`` intp."""
    q = queries.shape[0]
    out = np.empty(offsets[q], np.intp)
    bounds = _chunks(q, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(max_depth + 2, np.intp)
        for i in range(bounds[c], bounds[c + 1]):
            _ball_one(queries[i], r2[i], min_index[i], sorted_data, order, node_lower,
                      node_upper, node_left, node_right, node_start, node_count, stack, out,
                      offsets[i])
            out[offsets[i]:offsets[i + 1]].sort()
    return out


@njit
def _boxes_d2(node_lower, node_upper, a, b):
    # squared distance between the boxes of nodes a and b
    d2 = 0.0
    for k in range(node_lower.shape[1]):
        gap = max(node_lower[a, k] - node_upper[b, k], node_lower[b, k] - node_upper[a, k])
        if gap > 0.0:
            d2 += gap * gap
    return d2


@njit
def _leaf_pairs(leaf, r2, sorted_data, order, node_lower, node_upper, node_left, node_right,
                node_start, node_count, stack, near, pool, row, limit, counts):
    # For every point p of `leaf` (tree position p, index i = order[p]): its partners j > i with
    # |p_i - p_j|^2 <= r2, sorted, written to pool from `row` on while below `limit`;
    # counts[p] = their number. Returns the rows the leaf needs (written only if they fit).
    n_near = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if _boxes_d2(node_lower, node_upper, node, leaf) > r2:
            continue
        if node_left[node] < 0:
            near[n_near] = node
            n_near += 1
            continue
        stack[top] = node_right[node]
        stack[top + 1] = node_left[node]
        top += 2
    total = 0
    for p in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
        i = order[p]
        x = sorted_data[p]
        first = row + total
        found = 0
        for b in range(n_near):
            other = near[b]
            if _box_d2(x, node_lower, node_upper, other) > r2:
                continue
            for q in range(node_start[other], node_start[other] + node_count[other]):
                j = order[q]
                if j > i and _point_d2(x, sorted_data, q) <= r2:
                    if first + found < limit:
                        pool[first + found] = j
                    found += 1
        if first + found <= limit:
            pool[first:first + found].sort()
        counts[p] = found
        total += found
    return total


@pjit
def pairs_round(r2, sorted_data, order, node_lower, node_upper, node_left, node_right,
                node_start, node_count, max_depth, leaves, begin, end, capacity, counts):
    """One round of the single-pass pair search, leaf by leaf.

    Chunk ``c`` handles ``leaves[begin[c]:end[c]]`` (leaves in tree-position order) and writes
    the partners of their points, point by point in tree position order, into its own block
    of ``capacity`` entries of the returned pool; it stops before the first leaf whose rows do
    not fit. Each leaf finds the leaves within ``r`` of its box once, then tests its points
    against theirs (pruned by point-to-box distance).

    Returns
    -------
    pool : (len(begin) * capacity,) intp
    used : (len(begin),) intp
    stop : (len(begin),) intp
        First leaf (index into ``leaves``) of each chunk not done.
    counts : the argument (n,) intp, partners of the point at each tree position set for
        every finished leaf
    """
    n_chunks = begin.shape[0]
    n_leaves = leaves.shape[0]
    pool = np.empty(n_chunks * capacity, np.intp)
    used = np.zeros(n_chunks, np.intp)
    stop = end.copy()
    for c in prange(n_chunks):
        stack = np.empty(max_depth + 2, np.intp)
        near = np.empty(n_leaves, np.intp)
        base = c * capacity
        limit = base + capacity
        row = base
        for r in range(begin[c], end[c]):
            total = _leaf_pairs(leaves[r], r2, sorted_data, order, node_lower, node_upper,
                                node_left, node_right, node_start, node_count, stack, near,
                                pool, row, limit, counts)
            if row + total > limit:
                stop[c] = r
                break
            row += total
        used[c] = row - base
    return pool, used, stop, counts


@njit
def morton_codes(points, lower, upper):
    """Z-order (Morton) keys of points ``(q, dim)`` in the box ``[lower, upper]`` (each (dim,)).

    Each coordinate is quantized to ``b = min(21, 63 // dim)`` bits and the bits are
    interleaved (Morton 1966), so that sorting by the key visits space cell by cell. Used to
    process query batches in a cache-friendly order; any order gives the same results.
    Returns ``(q,)`` int64.
    """
    q, dim = points.shape
    bits = min(21, 63 // dim)
    cells = (1 << bits) - 1
    scale = np.empty(dim)
    for a in range(dim):
        extent = upper[a] - lower[a]
        scale[a] = cells / extent if extent > 0.0 else 0.0
    quantized = np.empty((q, dim), np.int64)
    codes = np.empty(q, np.int64)
    for i in range(q):
        for a in range(dim):
            cell = (points[i, a] - lower[a]) * scale[a]
            c = 0
            if cell >= cells:
                c = cells
            elif cell > 0.0:
                c = int(cell)
            quantized[i, a] = c
        code = 0
        for bit in range(bits - 1, -1, -1):
            for a in range(dim):
                code = (code << 1) | ((quantized[i, a] >> bit) & 1)
        codes[i] = code
    return codes


def spatial_order(points, lower, upper):
    """Permutation ``(q,)`` intp sorting ``points (q, dim)`` along the Morton curve."""
    return np.argsort(morton_codes(points, lower, upper)).astype(np.intp)
