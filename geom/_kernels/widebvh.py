"""An eight-wide tree collapsed from a binary box tree, for first-hit segment searches.

Layout (``k`` wide nodes, root is node 0; ``WIDTH`` = :data:`geom._kernels.slab.WIDTH`):

- ``wide_boxes (k, 6, WIDTH)`` float32: the box of each lane of each node, rows lower x,
  y, z, upper x, y, z (so one row of a node is one vector register; see
  :func:`geom._kernels.slab.slab_entries`), rounded outward from the float64 boxes (each
  contains its float64 box: half the memory and cache of float64, as in Embree; the exact
  triangle tests decide, so the answers do not change); an unused lane holds the empty box
  (lower +inf, upper -inf);
- ``wide_child (k, WIDTH)`` intp: what a lane holds: a wide node ``c >= 0``, or the single
  item ``order[j]`` of the binary tree, encoded ``-1 - j`` (``j`` is the item's position in
  tree order, so the lane's box is ``sorted_lower[j], sorted_upper[j]``);
- ``wide_count (k,)`` intp: lanes in use, 1 to ``WIDTH``.

:func:`pack` puts the boxes and children of each node side by side for the search: one
node is 256 bytes, four whole cache lines (Embree lays out its nodes the same way).

A segment search visits a node and tests all its lanes at once, as vector operations. Collapsing
(Wald et al. 2008, "Getting rid of packets: efficient SIMD single-ray traversal using
multi-branching BVHs"): starting from a node's two children, the child of largest surface
area is replaced by its own children (a leaf by its items) while they fit in ``WIDTH``
lanes; every lane left holding a binary inner node or a leaf of several items becomes a wide
node of its own. A leaf of more than ``WIDTH`` items (all centroids equal) is split into
``WIDTH`` runs. Every wide box is a binary node's box or the exact union of item boxes
(rounded outward), so a search that skips lanes only by conservative slab tests finds what
the binary tree finds. :class:`geom.TriangleMesh` collapses a tree with leaves of up to
``WIDTH`` faces built for the purpose (see ``TriangleMesh._first_hit_arrays``) and keeps it
as a :class:`geom._kernels.tree.WideTree` (the packed nodes with the faces' corners and
order).
"""

import numpy as np

from geom._jit import njit
from geom._kernels.slab import WIDTH

__all__ = ["WIDTH", "NODE_ROWS", "CHILD_ROW", "collapse", "pack", "refit_packed", "aligned_nodes"]

# rows of a packed node: lower x, y, z, upper x, y, z, children (int32), unused
NODE_ROWS = 8
CHILD_ROW = 6


@njit(inline="always")
def _area(lower, upper, row):
    dx = upper[row, 0] - lower[row, 0]
    dy = upper[row, 1] - lower[row, 1]
    dz = upper[row, 2] - lower[row, 2]
    return dx * dy + dy * dz + dz * dx


@njit(inline="always")
def _round_down(x):
    # the largest float32 <= x (-inf below the float32 range)
    y = np.float32(x)
    return np.nextafter(y, np.float32(-np.inf)) if y > x else y


@njit(inline="always")
def _round_up(x):
    y = np.float32(x)
    return np.nextafter(y, np.float32(np.inf)) if y < x else y


@njit
def _empty_boxes(n):
    boxes = np.empty((n, 6, WIDTH), np.float32)
    boxes[:, :3] = np.inf  # unused lanes hold the empty box
    boxes[:, 3:] = -np.inf
    return boxes


@njit
def _grown(boxes, child, count):
    # element loops: an array-to-array slice assignment compiles numba's shape-mismatch
    # error message (string formatting) once per dimensionality, seconds each
    n = boxes.shape[0]
    new_boxes = _empty_boxes(2 * n)
    new_child = np.zeros((2 * n, WIDTH), np.intp)
    new_count = np.zeros(2 * n, np.intp)
    for i in range(n):
        for row in range(6):
            for lane in range(WIDTH):
                new_boxes[i, row, lane] = boxes[i, row, lane]
        for lane in range(WIDTH):
            new_child[i, lane] = child[i, lane]
        new_count[i] = count[i]
    return new_boxes, new_child, new_count


@njit
def collapse(tree):
    """The wide tree (layout above) of a binary tree ``tree``
    (:class:`geom._kernels.tree.FlatTree`, layout in :mod:`geom._kernels.bvh`; its item boxes
    ``sorted_lower, sorted_upper (n, 3)`` in tree order give the items' lanes).

    Returns
    -------
    wide_boxes : (k, 6, WIDTH) float32
        Rounded outward: every float32 box contains the float64 box (infinite where a bound
        exceeds the float32 range).
    wide_child : (k, WIDTH) intp
    wide_count : (k,) intp
    wide_depth : int
        Edges on the longest root-to-node path of the wide tree.
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, _, sorted_lower, \
        sorted_upper, _ = tree
    n_items = sorted_lower.shape[0]
    # each wide node but the root is one lane holding a binary node or a run of items: at
    # most (binary nodes) + (items) / 7 of them; arrays grow by doubling from a guess
    cap = node_left.shape[0] // 2 + 2
    boxes = _empty_boxes(cap)
    child = np.zeros((cap, WIDTH), np.intp)
    count = np.zeros(cap, np.intp)
    # pending wide nodes: (kind, a, n, node, depth); kind 0: binary node a, kind 1: the run
    # of n items from tree position a
    work = np.empty((node_left.shape[0] + n_items // 7 + 2, 5), np.intp)
    work[0] = 0  # the root: binary node 0, wide node 0, depth 0
    top = 1
    n_wide = 1
    depth_max = 0
    # the lanes of the node being made: kind 0 binary node, 1 run of items, 2 one item
    lane_kind = np.empty(WIDTH, np.intp)
    lane_a = np.empty(WIDTH, np.intp)
    lane_n = np.empty(WIDTH, np.intp)
    while top > 0:
        top -= 1
        kind, a, n, w, depth = work[top, 0], work[top, 1], work[top, 2], work[top, 3], work[top, 4]
        depth_max = max(depth_max, depth)
        lanes = 0
        if kind == 0 and node_left[a] >= 0:
            lane_kind[0], lane_a[0] = 0, node_left[a]
            lane_kind[1], lane_a[1] = 0, node_right[a]
            lanes = 2
            while True:  # open the largest lane that still fits
                best, best_area = -1, -1.0
                for k in range(lanes):
                    x = lane_a[k]
                    if lane_kind[k] != 0:
                        continue
                    extra = 1 if node_left[x] >= 0 else node_count[x] - 1
                    if extra > 0 and lanes + extra <= WIDTH:
                        area = _area(node_lower, node_upper, x)
                        if area > best_area:
                            best, best_area = k, area
                if best < 0:
                    break
                x = lane_a[best]
                if node_left[x] >= 0:
                    lane_a[best] = node_left[x]
                    lane_kind[lanes], lane_a[lanes] = 0, node_right[x]
                    lanes += 1
                else:  # a leaf: its first item takes the lane, the others are appended
                    start = node_start[x]
                    lane_kind[best], lane_a[best] = 2, start
                    for j in range(start + 1, start + node_count[x]):
                        lane_kind[lanes], lane_a[lanes] = 2, j
                        lanes += 1
        else:
            if kind == 0:
                a, n = node_start[a], node_count[a]
            if n <= WIDTH:
                for j in range(a, a + n):
                    lane_kind[lanes], lane_a[lanes] = 2, j
                    lanes += 1
            else:
                for part in range(WIDTH):
                    lo = a + (n * part) // WIDTH
                    lane_kind[lanes], lane_a[lanes] = 1, lo
                    lane_n[lanes] = a + (n * (part + 1)) // WIDTH - lo
                    lanes += 1
        for k in range(lanes):
            kind_k, x = lane_kind[k], lane_a[k]
            if kind_k == 0 and node_left[x] < 0 and node_count[x] == 1:
                kind_k, x = 2, node_start[x]
            for axis in range(3):
                if kind_k == 2:
                    lo, hi = sorted_lower[x, axis], sorted_upper[x, axis]
                elif kind_k == 0:
                    lo, hi = node_lower[x, axis], node_upper[x, axis]
                else:
                    lo, hi = np.inf, -np.inf
                    for j in range(x, x + lane_n[k]):
                        lo = min(lo, sorted_lower[j, axis])
                        hi = max(hi, sorted_upper[j, axis])
                boxes[w, axis, k] = _round_down(lo)
                boxes[w, 3 + axis, k] = _round_up(hi)
            if kind_k == 2:
                child[w, k] = -1 - x
                continue
            if n_wide == boxes.shape[0]:
                boxes, child, count = _grown(boxes, child, count)
            child[w, k] = n_wide
            work[top, 0], work[top, 1], work[top, 2] = kind_k, x, lane_n[k]
            work[top, 3], work[top, 4] = n_wide, depth + 1
            top += 1
            n_wide += 1
        count[w] = lanes
    return boxes[:n_wide].copy(), child[:n_wide].copy(), count[:n_wide].copy(), depth_max



def aligned_nodes(k):
    """Zeroed ``(k, NODE_ROWS, WIDTH)`` float32 starting on a 64-byte boundary."""
    size = k * NODE_ROWS * WIDTH
    memory = np.zeros(size + 16, np.float32)  # 16 more floats: room to align to 64 bytes
    first = (-memory.ctypes.data % 64) // 4
    return memory[first:first + size].reshape(k, NODE_ROWS, WIDTH)


def pack(wide_boxes, wide_child):
    """The nodes of a wide tree as one array, each node four whole cache lines.

    Parameters
    ----------
    wide_boxes : (k, 6, WIDTH) float32
    wide_child : (k, WIDTH) intp
        As returned by :func:`collapse`.

    Returns
    -------
    nodes : (k, NODE_ROWS, WIDTH) float32
        Rows 0-5 are ``wide_boxes``, row ``CHILD_ROW`` (6) holds ``wide_child`` as int32
        bit patterns, row 7 is zero; the array starts on a 64-byte boundary, so node ``i``
        is the four cache lines from byte ``256 i``.
    children : (k, NODE_ROWS, WIDTH) int32
        The same memory viewed as int32: ``children[i, CHILD_ROW, lane]`` is
        ``wide_child[i, lane]``.
    """
    if wide_child.size and not (-2**31 <= wide_child.min() and wide_child.max() < 2**31):
        raise ValueError("wide_child: the tree is too large for int32 child indices")
    nodes = aligned_nodes(wide_boxes.shape[0])
    nodes[:, :6] = wide_boxes
    children = nodes.view(np.int32)
    children[:, CHILD_ROW] = wide_child
    return nodes, children


@njit
def refit_packed(nodes, children, corners):
    """Recompute the lane boxes of packed wide nodes from new item corners, in place.

    Parameters
    ----------
    nodes : (k, NODE_ROWS, WIDTH) float32
        As returned by :func:`pack`; rows 0-5 are overwritten.
    children : (k, NODE_ROWS, WIDTH) int32
        The same memory viewed as int32 (only row ``CHILD_ROW`` is read).
    corners : (n, 9) float64
        The three corners (x, y, z each) of every item in the wide tree's order: a lane
        holding ``-1 - j`` holds item ``j``, whose box is the min and max of its corners.

    Notes
    -----
    A child wide node always has a larger index than its parent (:func:`collapse` appends
    children), so one pass from the last node to the root sees a node's children first. A
    lane holding a wide node gets the union of that node's lanes; a lane holding an item,
    the item's box rounded outward to float32. Rounding outward is monotone, so the union of
    rounded boxes is the rounded union: the boxes come out as :func:`collapse` would make
    them for the same topology. Unused lanes (child 0: the root is nobody's child) keep the
    empty box.
    """
    for w in range(nodes.shape[0] - 1, -1, -1):
        for lane in range(WIDTH):
            c = children[w, CHILD_ROW, lane]
            if c == 0:
                continue
            if c > 0:
                for r in range(3):
                    lo = nodes[c, r, 0]
                    hi = nodes[c, 3 + r, 0]
                    for k in range(1, WIDTH):
                        lo = min(lo, nodes[c, r, k])
                        hi = max(hi, nodes[c, 3 + r, k])
                    nodes[w, r, lane] = lo
                    nodes[w, 3 + r, lane] = hi
            else:
                j = -1 - c
                for r in range(3):
                    a, b, d = corners[j, r], corners[j, 3 + r], corners[j, 6 + r]
                    nodes[w, r, lane] = _round_down(min(min(a, b), d))
                    nodes[w, 3 + r, lane] = _round_up(max(max(a, b), d))
