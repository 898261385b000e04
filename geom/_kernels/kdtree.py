"""Numba kernels of the k-d tree (:class:`geom.KDTree`), any dimension ``dim >= 1``.

Flat node layout (``m`` nodes, root is node 0), like :mod:`geom._kernels.bvh`, kept in one
record :class:`geom._kernels.tree.FlatKDTree` (``tree``: what the kernels take):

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

from geom._jit import chunk_bounds, njit, pjit, prange
from geom._kernels.tree import FlatKDTree

__all__ = [
    "build_kdtree",
    "knn",
    "count_ball",
    "fill_ball",
    "pair_tasks",
    "pairs_round",
    "group_pairs",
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
    return FlatKDTree(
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
def _knn_one(x, k, best_d2, best_i, tree, stack_nodes, stack_keys):
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, \
        sorted_data, _ = tree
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
def knn(queries, k, bound2, tree, n_chunks):
    """k nearest neighbours of each query strictly within squared distance ``bound2``.

    Returns ``(d2 (q, k) float64, index (q, k) intp)``, sorted by distance; missing
    neighbours have d2 = inf and index n.
    """
    max_depth = tree.max_depth
    q = queries.shape[0]
    n = tree.sorted_data.shape[0]
    out_d2 = np.empty((q, k))
    out_i = np.empty((q, k), np.intp)
    bounds = chunk_bounds(q, n_chunks)
    for c in prange(n_chunks):
        stack_nodes = np.empty(max_depth + 2, np.intp)
        stack_keys = np.empty(max_depth + 2)
        for i in range(bounds[c], bounds[c + 1]):
            best_d2 = out_d2[i]
            best_i = out_i[i]
            for j in range(k):
                best_d2[j] = bound2
                best_i[j] = n
            _knn_one(queries[i], k, best_d2, best_i, tree, stack_nodes, stack_keys)
            for j in range(k):
                if best_i[j] == n:
                    best_d2[j] = np.inf
    return out_d2, out_i


@njit
def _ball_one(x, r2, min_index, tree, stack, out, offset):
    # count (offset < 0) or write the indices > min_index of points with |p - x|^2 <= r2
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, \
        sorted_data, _ = tree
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
def count_ball(queries, r2, min_index, tree, n_chunks):
    """Points within squared distance ``r2[i]`` (closed) of each query, with index greater
    than ``min_index[i]``: counts ``(q,)`` intp."""
    max_depth = tree.max_depth
    q = queries.shape[0]
    counts = np.zeros(q, np.intp)
    dummy = np.empty(0, np.intp)
    bounds = chunk_bounds(q, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(max_depth + 2, np.intp)
        for i in range(bounds[c], bounds[c + 1]):
            counts[i] = _ball_one(queries[i], r2[i], min_index[i], tree, stack, dummy, -1)
    return counts


@pjit
def fill_ball(queries, r2, min_index, tree, offsets, n_chunks):
    """The indices counted by :func:`count_ball`, query i's sorted ascending at
    ``offsets[i]:offsets[i+1]``: ``(m,)`` intp."""
    max_depth = tree.max_depth
    q = queries.shape[0]
    out = np.empty(offsets[q], np.intp)
    bounds = chunk_bounds(q, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(max_depth + 2, np.intp)
        for i in range(bounds[c], bounds[c + 1]):
            _ball_one(queries[i], r2[i], min_index[i], tree, stack, out, offsets[i])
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
def _emit_leaf_pair(a, b, r2, tree, pool_i, pool_j, row, limit):
    # pairs (min, max) of original indices of points p in leaf a and q in leaf b (q after p
    # when a == b) with |p - q|^2 <= r2, written from `row` on while below `limit`; returns
    # the new row (past `limit` when they did not all fit)
    node_lower, node_upper, _, _, node_start, node_count, order, sorted_data, _ = tree
    a_end = node_start[a] + node_count[a]
    b_start = node_start[b]
    b_end = b_start + node_count[b]
    dim3 = sorted_data.shape[1] == 3
    for p in range(node_start[a], a_end):
        x = sorted_data[p]
        first = b_start
        if a == b:
            first = p + 1
        elif _box_d2(x, node_lower, node_upper, b) > r2:
            continue
        i = order[p]
        if dim3:  # the common case, coordinates in registers
            x0, x1, x2 = x[0], x[1], x[2]
        for q in range(first, b_end):
            if dim3:
                d0 = x0 - sorted_data[q, 0]
                d1 = x1 - sorted_data[q, 1]
                d2 = x2 - sorted_data[q, 2]
                dist2 = d0 * d0 + d1 * d1 + d2 * d2
            else:
                dist2 = _point_d2(x, sorted_data, q)
            if dist2 <= r2:
                if row < limit:
                    j = order[q]
                    pool_i[row] = min(i, j)
                    pool_j[row] = max(i, j)
                row += 1
    return row


@njit
def _terminal(node, node_left, node_count, leaf_points):
    # a node the pair search does not split: a leaf, or at most leaf_points points (its
    # points are contiguous in tree order like a leaf's)
    return node_left[node] < 0 or node_count[node] <= leaf_points


@njit
def _split_pair(a, b, node_left, node_right, node_count, leaf_points, stack_a, stack_b, top):
    # push the children pairs of node pair (a, b) (each unordered pair of leaves below them
    # reached once): a with itself gives (left, left), (right, right), (left, right); else the
    # inner node with more points (either if both are) is split
    if a == b:
        left = node_left[a]
        right = node_right[a]
        stack_a[top], stack_b[top] = left, right
        stack_a[top + 1], stack_b[top + 1] = right, right
        stack_a[top + 2], stack_b[top + 2] = left, left
        return top + 3
    if not _terminal(b, node_left, node_count, leaf_points) and (
            _terminal(a, node_left, node_count, leaf_points) or node_count[b] > node_count[a]):
        a, b = b, a
    stack_a[top], stack_b[top] = node_right[a], b
    stack_a[top + 1], stack_b[top + 1] = node_left[a], b
    return top + 2


@njit
def pair_tasks(r2, node_lower, node_upper, node_left, node_right, node_count, max_points):
    """Node pairs ``(k, 2)`` intp whose leaf pairs together are exactly the unordered leaf pairs
    (a leaf with itself included) within ``sqrt(r2)`` of each other, split (breadth first,
    by :func:`_split_pair`) until neither node of a pair has more than ``max_points`` points
    or both are leaves: independent tasks for :func:`pairs_round`."""
    m = node_left.shape[0]
    cap = 8 * m + 8
    todo_a = np.empty(cap, np.intp)
    todo_b = np.empty(cap, np.intp)
    tasks = np.empty((cap, 2), np.intp)
    todo_a[0] = 0
    todo_b[0] = 0
    head = 0
    tail = 1
    n_tasks = 0
    while head < tail:
        a = todo_a[head]
        b = todo_b[head]
        head += 1
        if a != b and _boxes_d2(node_lower, node_upper, a, b) > r2:
            continue
        big = max(node_count[a], node_count[b])
        if big <= max_points or (node_left[a] < 0 and node_left[b] < 0):
            tasks[n_tasks, 0] = a
            tasks[n_tasks, 1] = b
            n_tasks += 1
            continue
        if tail + 3 > cap:  # cannot happen for cap > 3 * number of node pairs visited
            tasks[n_tasks, 0] = a
            tasks[n_tasks, 1] = b
            n_tasks += 1
            continue
        tail = _split_pair(a, b, node_left, node_right, node_count, 0, todo_a, todo_b,
                           tail)
    return tasks[:n_tasks].copy()


@pjit
def pairs_round(r2, tree, tasks, begin, end, capacity, leaf_points):
    """One round of the dual-tree pair search (each unordered node pair visited once).

    Chunk ``c`` handles the node pairs ``tasks[begin[c]:end[c]]`` (from :func:`pair_tasks`)
    by a depth-first dual traversal (pairs of nodes whose boxes are farther apart than ``r``
    pruned; nodes of at most ``leaf_points`` points are not split but scanned point by point,
    which measured 10-15% faster with 40 than stopping at the leaves) and writes the pairs
    ``(i, j)``, ``i < j``, it finds into its own block of ``capacity`` rows of the returned
    pools, in no particular order; it stops before the first task whose pairs do not fit.

    Returns
    -------
    pool_i, pool_j : (len(begin) * capacity,) intp
    used : (len(begin),) intp
    stop : (len(begin),) intp
        First task of each chunk not done.
    """
    node_lower, node_upper, node_left, node_right, _, node_count, _, _, max_depth = tree
    n_chunks = begin.shape[0]
    pool_i = np.empty(n_chunks * capacity, np.intp)
    pool_j = np.empty(n_chunks * capacity, np.intp)
    used = np.zeros(n_chunks, np.intp)
    stop = end.copy()
    for c in prange(n_chunks):
        # depth-first: at most 3 entries pushed per level of either node
        stack_a = np.empty(4 * max_depth + 8, np.intp)
        stack_b = np.empty(4 * max_depth + 8, np.intp)
        base = c * capacity
        limit = base + capacity
        row = base
        for t in range(begin[c], end[c]):
            task_row = row
            stack_a[0] = tasks[t, 0]
            stack_b[0] = tasks[t, 1]
            top = 1
            while top > 0 and row <= limit:
                top -= 1
                a = stack_a[top]
                b = stack_b[top]
                if a != b and _boxes_d2(node_lower, node_upper, a, b) > r2:
                    continue
                if (_terminal(a, node_left, node_count, leaf_points)
                        and _terminal(b, node_left, node_count, leaf_points)):
                    row = _emit_leaf_pair(a, b, r2, tree, pool_i, pool_j, row, limit)
                else:
                    top = _split_pair(a, b, node_left, node_right, node_count, leaf_points,
                                      stack_a,
                                      stack_b, top)
            if row > limit:
                row = task_row
                stop[c] = t
                break
        used[c] = row - base
    return pool_i, pool_j, used, stop


@njit
def group_pairs(pool_i, pool_j, starts, lengths, n, n_chunks):
    """Sort the pair rows ``(pool_i[k], pool_j[k])`` for ``k`` in the segments
    ``starts[s] : starts[s] + lengths[s]`` (pools ``(p,)`` intp, indices in ``[0, n)``)
    lexicographically: a counting sort by ``i`` (prefix sum of the counts), then each ``i``'s
    few ``j`` sorted in place (in parallel). Returns ``(sum(lengths), 2)`` intp."""
    offsets = np.zeros(n + 1, np.intp)
    for s in range(starts.shape[0]):
        for k in range(starts[s], starts[s] + lengths[s]):
            offsets[pool_i[k] + 1] += 1
    for i in range(n):
        offsets[i + 1] += offsets[i]
    fill = offsets[:n].copy()
    out = np.empty((offsets[n], 2), np.intp)
    for s in range(starts.shape[0]):
        for k in range(starts[s], starts[s] + lengths[s]):
            i = pool_i[k]
            out[fill[i], 0] = i
            out[fill[i], 1] = pool_j[k]
            fill[i] += 1
    _sort_rows(out, offsets, chunk_bounds(n, n_chunks))
    return out


@pjit
def _sort_rows(out, offsets, bounds):
    # sort out[offsets[i]:offsets[i+1], 1] for every i, chunks of i in parallel
    for c in prange(bounds.shape[0] - 1):
        for i in range(bounds[c], bounds[c + 1]):
            lo = offsets[i]
            hi = offsets[i + 1]
            if hi - lo > 32:
                out[lo:hi, 1].sort()
                continue
            for k in range(lo + 1, hi):  # insertion sort: rows of i are few
                v = out[k, 1]
                pos = k
                while pos > lo and out[pos - 1, 1] > v:
                    out[pos, 1] = out[pos - 1, 1]
                    pos -= 1
                out[pos, 1] = v


# Buckets of the query order: 2**18 (64 cells per axis in 3-D, 512 in 2-D), fine enough
# that the queries of one bucket share cached tree nodes, few enough for one counting pass
_ORDER_BITS = 18


@njit
def morton_codes(points, lower, upper, bits):
    """Z-order (Morton) keys of points ``(q, dim)`` in the box ``[lower, upper]`` (each (dim,)).

    Each coordinate is quantized to ``bits`` bits (values outside the box clamp; NaN goes
    to cell 0) and the bits are interleaved (Morton 1966), so that sorting by the key visits
    space cell by cell. Returns ``(q,)`` int64 (needs ``bits * dim <= 63``).
    """
    q, dim = points.shape
    cells = (1 << bits) - 1
    scale = np.empty(dim)
    for a in range(dim):
        extent = upper[a] - lower[a]
        scale[a] = cells / extent if extent > 0.0 else 0.0
    quantized = np.empty(dim, np.int64)
    codes = np.empty(q, np.int64)
    for i in range(q):
        for a in range(dim):
            cell = (points[i, a] - lower[a]) * scale[a]
            c = 0
            if cell >= cells:
                c = cells
            elif cell > 0.0:
                c = int(cell)
            quantized[a] = c
        code = 0
        for bit in range(bits - 1, -1, -1):
            for a in range(dim):
                code = (code << 1) | ((quantized[a] >> bit) & 1)
        codes[i] = code
    return codes


@njit
def spatial_order(points, lower, upper):
    """Permutation ``(q,)`` intp putting ``points (q, dim)`` in Morton order of a grid of
    about 2**18 cells over ``[lower, upper]``.

    Used to process query batches in a cache-friendly order (neighbouring queries share
    cached tree nodes); any order gives the same results. One stable counting-sort pass,
    O(q + 2**18) (an argsort of full-precision keys cost more than the order saved).
    """
    q, dim = points.shape
    bits = max(1, _ORDER_BITS // max(dim, 1))
    codes = morton_codes(points, lower, upper, bits)
    buckets = 1 << (bits * dim)
    start = np.zeros(buckets + 1, np.int64)
    for i in range(q):
        start[codes[i] + 1] += 1
    for b in range(buckets):
        start[b + 1] += start[b]
    order = np.empty(q, np.intp)
    for i in range(q):
        order[start[codes[i]]] = i
        start[codes[i]] += 1
    return order
