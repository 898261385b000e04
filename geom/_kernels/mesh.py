"""Numba kernels of :class:`geom.TriangleMesh`: closest points, exact inside test, segments.

All batched kernels take the mesh as ``vertices (v, 3) float64`` and ``faces (m, 3) intp``,
the face tree as one record ``tree`` (:class:`geom._kernels.tree.FlatTree`, layout in
:mod:`geom._kernels.bvh`) and ``n_chunks``: the
outer ``prange`` runs over contiguous chunks of query rows so that every chunk allocates its
traversal stack once.
"""

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from geom._jit import chunk_bounds, njit, pjit, prange
from geom._jit import serial_and_parallel as _serial_and_parallel
from geom._kernels.bvh import (
    box_distance2_row,
    nearest_init,
    nearest_next_leaf,
    stack_size,
)
from geom._kernels.predicates import orient2d, orient3d_xyz
from geom._kernels.prefetch import prefetch
from geom._kernels.results import empty_segment_hits, store_segment_hit
from geom._kernels.slab import WIDTH, lane_axis, segment_direction, slab_entries, slab_entry
from geom._kernels.triangle import (  # noqa: F401  (point_on_*: re-exported)
    closest_point_triangle_xyz,
    point_on_segment,
    point_on_triangle,
    segment_triangle_crossing,
    segment_triangle_t,
)
from geom._kernels.widebvh import CHILD_ROW, NODE_ROWS

__all__ = [
    "point_on_segment",
    "point_on_triangle",
    "closest_points",
    "contains_closed",
    "first_hits",
]



# ----------------------------------------------------------------------------------------
# closest points


@njit
def closest_point_one(p, vertices, faces, tree, stack_nodes, stack_keys, out_q, out_bary,
                      seed_face=-1):
    """Closest point of the mesh to ``p (3,)``; fills ``out_q (3,)``, ``out_bary (3,)``.

    Returns ``(d2, face)``: the squared distance and the face holding the closest point (the
    smallest index among equally near faces). Ordered depth-first search of the face tree
    (:func:`geom._kernels.bvh.nearest_next_leaf`); in a leaf, faces whose box
    (``sorted_lower[j]``, ``sorted_upper[j]``, the boxes in tree order) is farther than the
    best so far are skipped, the others tested by
    :func:`geom._kernels.triangle.closest_point_triangle`. ``seed_face >= 0`` (the answer of
    a nearby query) is measured first: its distance bounds the search from the start.

    The answer is the brute-force minimum over every face of ``(d2, face)`` as computed by
    ``closest_point_triangle_xyz`` (smaller index on equal ``d2``), whatever the tree's shape
    and the seed: boxes are pruned only when farther than ``_prune_limit(best_d2)``, which
    exceeds ``best_d2`` by more than the rounding of a face's computed distance below its
    box's computed distance. So a refitted tree (``TriangleMesh.with_vertices``) gives
    the same bits as a freshly built one.
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, \
        sorted_lower, sorted_upper, _ = tree
    best_d2 = np.inf
    best_face = -1
    # coordinate magnitude of the query and the mesh (the root box holds every vertex)
    magnitude = 0.0
    for a in range(3):
        magnitude = max(magnitude, abs(p[a]), abs(node_lower[0, a]), abs(node_upper[0, a]))
    slack = _DISTANCE_SLACK * magnitude
    limit = np.inf
    if seed_face >= 0:
        best_d2 = _face_distance2(p, vertices, faces, seed_face, out_q, out_bary)
        best_face = seed_face
        limit = _prune_limit(best_d2, slack)
    top = nearest_init(stack_nodes, stack_keys, node_lower, node_upper, p)
    while True:
        leaf, top = nearest_next_leaf(stack_nodes, stack_keys, top, limit, p, node_lower,
                                      node_upper, node_left, node_right)
        if leaf < 0:
            break
        for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
            if box_distance2_row(p, sorted_lower, sorted_upper, j) > limit:
                continue
            f = order[j]
            fa = faces[f, 0]
            fb = faces[f, 1]
            fc = faces[f, 2]
            qx, qy, qz, u, v, w, d2 = closest_point_triangle_xyz(
                p[0], p[1], p[2], vertices[fa, 0], vertices[fa, 1], vertices[fa, 2],
                vertices[fb, 0], vertices[fb, 1], vertices[fb, 2], vertices[fc, 0],
                vertices[fc, 1], vertices[fc, 2])
            if d2 < best_d2 or (d2 == best_d2 and f < best_face):
                best_d2 = d2
                best_face = f
                limit = _prune_limit(best_d2, slack)
                _store_point(out_q, out_bary, qx, qy, qz, u, v, w)
    return best_d2, best_face


# Pruning slack of the closest-point search, relative to the coordinate magnitude. Exactly,
# a face's box is never farther than the face. Computed, a face's squared distance can come
# out below its box's: the closest point is rounded (by a few ulps of the coordinates, and
# it lies within that of the face: closest_point_triangle_xyz clamps its barycentric
# coordinates) and both squared sums round. A box is pruned only when its distance exceeds
# sqrt(best_d2) by this much, orders of magnitude above those few ulps (2**-30 ~ 1e-9 of the
# magnitude; it costs nothing measurable: it only adds boxes within 1e-9 of the best).
_DISTANCE_SLACK = 2.0**-30


@njit(inline="always")
def _prune_limit(best_d2, slack):
    # boxes with squared distance above this cannot hold a face whose computed (d2, index)
    # beats (best_d2, best_face)
    root = np.sqrt(best_d2) + slack
    return root * root * (1.0 + 2.0**-40)


@njit(inline="always")
def _store_point(out_q, out_bary, qx, qy, qz, u, v, w):
    out_q[0] = qx
    out_q[1] = qy
    out_q[2] = qz
    out_bary[0] = u
    out_bary[1] = v
    out_bary[2] = w


@njit
def _face_distance2(p, vertices, faces, f, out_q, out_bary):
    # squared distance from p to face f; its closest point into out_q, out_bary
    fa = faces[f, 0]
    fb = faces[f, 1]
    fc = faces[f, 2]
    qx, qy, qz, u, v, w, d2 = closest_point_triangle_xyz(
        p[0], p[1], p[2], vertices[fa, 0], vertices[fa, 1], vertices[fa, 2], vertices[fb, 0],
        vertices[fb, 1], vertices[fb, 2], vertices[fc, 0], vertices[fc, 1], vertices[fc, 2])
    _store_point(out_q, out_bary, qx, qy, qz, u, v, w)
    return d2


@pjit
def closest_points(points, vertices, faces, tree, n_chunks):
    """Closest mesh point to each query point.

    Parameters
    ----------
    points : (n, 3) float64

    Returns
    -------
    q : (n, 3) float64
        Closest points.
    d2 : (n,) float64
        Squared distances ``|p - q|^2``.
    face : (n,) intp
        Face holding ``q`` (smallest index among ties).
    bary : (n, 3) float64
        Barycentric coordinates of ``q`` in its face (exact zeros on clipped sides).
    """
    n = points.shape[0]
    q = np.empty((n, 3))
    d2 = np.empty(n)
    face = np.empty(n, np.intp)
    bary = np.empty((n, 3))
    bounds = chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        size = stack_size(tree.max_depth)
        stack_nodes = np.empty(size, np.intp)
        stack_keys = np.empty(size)
        seed = -1  # the previous answer of the chunk: queries come in spatial order
        for i in range(bounds[c], bounds[c + 1]):
            d2[i], face[i] = closest_point_one(points[i], vertices, faces, tree, stack_nodes,
                                               stack_keys, q[i], bary[i], seed)
            seed = face[i]
    return q, d2, face, bary


# ----------------------------------------------------------------------------------------
# inside test of closed meshes: exact ray parity


@njit(inline="always")
def _ray_touches_box(p, axis, direction, lower, upper, row):
    # the axis-parallel ray p + s * direction * unit(axis), s >= 0, meets the closed box
    # ``row`` of lower, upper (m, 3) (exact comparisons; scalar indexing, no row views)
    for k in range(3):
        lo = lower[row, k]
        hi = upper[row, k]
        if k == axis:
            if direction > 0:
                if hi < p[k]:
                    return False
            elif lo > p[k]:
                return False
        elif lo > p[k] or hi < p[k]:
            return False
    return True


@njit(inline="always")
def _ray_crossing(p, far, axis, vertices, ia, ib, ic):
    """Crossings (0 or 1) of the axis-parallel segment ``p -> far`` with triangle
    ``ia, ib, ic``, or -1 when ``p`` lies on it; -2 when a tie needs the symbolic kernel.

    Along an axis, ``orient3d(p, far, x, y)`` is a fixed nonzero multiple of the ``orient2d``
    of p, x, y projected along it, so three exact nonzero orient2d signs decide whether the
    line through p meets the triangle (all equal) as the exact orient3d signs would; then
    the exact plane sides of p and far decide the crossing (p on the plane: on the face).
    With every sign nonzero, Simulation of Simplicity changes nothing, so this agrees with
    :func:`geom._kernels.triangle.segment_triangle_crossing`; a zero sign returns -2.
    """
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    pi = p[i]
    pj = p[j]
    ai = vertices[ia, i]
    aj = vertices[ia, j]
    bi = vertices[ib, i]
    bj = vertices[ib, j]
    ci = vertices[ic, i]
    cj = vertices[ic, j]
    o_ab = orient2d(ai, aj, bi, bj, pi, pj)
    if o_ab == 0:
        return -2
    o_bc = orient2d(bi, bj, ci, cj, pi, pj)
    if o_bc == 0:
        return -2
    if o_bc != o_ab:
        return 0
    o_ca = orient2d(ci, cj, ai, aj, pi, pj)
    if o_ca == 0:
        return -2
    if o_ca != o_ab:
        return 0
    a0, a1, a2 = vertices[ia, 0], vertices[ia, 1], vertices[ia, 2]
    b0, b1, b2 = vertices[ib, 0], vertices[ib, 1], vertices[ib, 2]
    c0, c1, c2 = vertices[ic, 0], vertices[ic, 1], vertices[ic, 2]
    side_p = orient3d_xyz(a0, a1, a2, b0, b1, b2, c0, c1, c2, p[0], p[1], p[2])
    if side_p == 0:
        return -1
    side_far = orient3d_xyz(a0, a1, a2, b0, b1, b2, c0, c1, c2, far[0], far[1], far[2])
    return 1 if side_far != side_p else 0


@njit
def contains_one(p, vertices, faces, skip, tree, stack, far):
    """Whether ``p (3,)`` lies strictly inside the closed mesh (exact).

    Counts the crossings of an axis-parallel segment from ``p`` to a point ``far`` beyond
    the mesh's bounds (``far (3,)`` is scratch space), along the axis direction that leaves
    the bounds soonest, with every face whose box the segment touches: by exact orient2d
    and orient3d signs (:func:`_ray_crossing`) where none is zero, else by the symbolic
    (SoS) crossing kernel :func:`geom._kernels.triangle.segment_triangle_crossing`; the
    parity of the count decides (any ray gives the same parity under the symbolic
    perturbation). A point on a face (exact :func:`point_on_triangle`) is on the surface:
    not inside. Faces with ``skip[f]`` (a repeated vertex index) are left out.
    ``tree`` is the face tree (:class:`geom._kernels.tree.FlatTree`).
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, order, \
        sorted_lower, sorted_upper, _ = tree
    axis = 0
    direction = 1
    best = np.inf
    for k in range(3):
        if node_upper[0, k] - p[k] < best:
            best = node_upper[0, k] - p[k]
            axis = k
            direction = 1
        if p[k] - node_lower[0, k] < best:
            best = p[k] - node_lower[0, k]
            axis = k
            direction = -1
    for k in range(3):
        far[k] = p[k]
    # strictly beyond the bounds: adding |x| + 1 to x cannot be absorbed by rounding
    if direction > 0:
        hi = node_upper[0, axis]
        far[axis] = hi + (abs(hi) + 1.0)
    else:
        lo = node_lower[0, axis]
        far[axis] = lo - (abs(lo) + 1.0)
    crossings = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not _ray_touches_box(p, axis, direction, node_lower, node_upper, node):
            continue
        if node_left[node] >= 0:
            stack[top] = node_right[node]
            stack[top + 1] = node_left[node]
            top += 2
            continue
        for j in range(node_start[node], node_start[node] + node_count[node]):
            if not _ray_touches_box(p, axis, direction, sorted_lower, sorted_upper, j):
                continue
            f = order[j]
            if skip[f]:
                continue
            ia = faces[f, 0]
            ib = faces[f, 1]
            ic = faces[f, 2]
            crossing = _ray_crossing(p, far, axis, vertices, ia, ib, ic)
            if crossing == -1:
                return False
            if crossing == -2:  # a zero sign: the on-face test and the symbolic kernel
                a = vertices[ia]
                b = vertices[ib]
                c = vertices[ic]
                if (sorted_lower[j, axis] <= p[axis] <= sorted_upper[j, axis]
                        and point_on_triangle(p, a, b, c)):
                    return False
                crossing = abs(segment_triangle_crossing(p, far, a, b, c, ia, ib, ic))
            crossings += crossing
    return crossings % 2 == 1


def _contains_closed(points, vertices, faces, skip, tree, n_chunks):
    """Exact strict inside test of a closed mesh for each point: ``(n,)`` bool.

    ``skip (m,)`` bool marks faces left out of the count (a repeated vertex index).
    See :func:`contains_one`.
    """
    n = points.shape[0]
    inside = np.zeros(n, np.bool_)
    lo = tree.node_lower[0]
    hi = tree.node_upper[0]
    bounds = chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(stack_size(tree.max_depth), np.intp)
        far = np.empty(3)
        for i in range(bounds[c], bounds[c + 1]):
            p = points[i]
            if (p[0] <= lo[0] or p[0] >= hi[0] or p[1] <= lo[1] or p[1] >= hi[1]
                    or p[2] <= lo[2] or p[2] >= hi[2]):
                continue  # not strictly inside the bounds: not strictly inside the solid
            inside[i] = contains_one(p, vertices, faces, skip, tree, stack, far)
    return inside


# ----------------------------------------------------------------------------------------
# segments: first hit


# Bound on the rounding error of the t that segment_triangle_hit reports for a crossing:
# t = vs / (vs - ve), vs and ve of opposite signs each within 2**-40 relative (orient3d_accurate),
# so t (in [0, 1]) is within about 2**-39 of the exact parameter of the crossing point. A box
# whose exact entry is more than this beyond the best t so far cannot hold a face whose
# reported t is smaller: pruning at best_t + _T_SLACK finds the same face as a brute-force
# minimum over every face (ties by index), also where faces share the vertex or edge hit.
_T_SLACK = 2.0**-36


# cache lines of a packed node (float32 rows of WIDTH values)
_NODE_LINES = NODE_ROWS * WIDTH * 4 // 64


@njit(inline="always")
def _prefetch_lanes(nodes, children, corners, node, mask):
    # ask for the memory of every lane entered (bit k of mask) before the search reads it:
    # the cache misses of the nodes and faces a segment goes on to visit overlap instead of
    # coming one after another (1M segments on 328k faces, 2 threads: 466 -> 333 ns a segment)
    while mask != 0:
        k = trailing_zeros(mask)
        mask &= mask - 1
        c = children[node, CHILD_ROW, k]
        if c >= 0:
            for line in range(_NODE_LINES):
                prefetch(nodes, c, 64 * line)
        else:  # the first and the last byte of the face's nine coordinates
            prefetch(corners, -1 - c, 0)
            prefetch(corners, -1 - c, 71)


# segments one thread searches together, a node step of each in turn, so that the memory
# latency of one (its next node, its faces) overlaps the work of the other (1M segments on
# 328k faces: 214 -> 176 ns a segment, on 20k: 122 -> 119; three or four were no faster)
_INTERLEAVED = 2


@njit(inline="always")
def _search_step(node, top, best_t, t_prune, best_face, s0, s1, s2, e0, e1, e2, axis0, axis1,
                 axis2, corners, order, nodes, children, slot, stack_nodes, stack_keys, lane_t):
    """One step of the front-to-back search of a wide face tree for the first face the
    segment ``s -> e`` meets: node ``node`` is visited; returns ``(node, top, best_t,
    t_prune, best_face)`` for the next step, the node ``-1`` when the search is over.

    The node's lanes are tested together (:func:`geom._kernels.slab.slab_entries`,
    conservative entry parameters; ``axis0, axis1, axis2`` from
    :func:`geom._kernels.slab.lane_axis`) and what the entered lanes hold is prefetched. A
    lane holding a face whose box is entered goes straight to
    :func:`geom._kernels.triangle.segment_triangle_t` (the exact decision and t of
    ``segment_triangle_hit``, scalars only) on the face's corners ``corners[j]`` (copied in
    tree order: no lookups of the face and its vertices); the nearest node entered is
    visited next and the others are pushed on row ``slot`` of the stack with their entry
    parameters (checked against the best hit when popped). Boxes entered after ``t_prune =
    best_t + _T_SLACK`` are pruned. Ties go to the smaller face index (``best_face``, -1
    before a hit). ``lane_t (WIDTH,) float64`` is scratch.
    """
    mask = slab_entries(nodes, node, s0, s1, s2, axis0, axis1, axis2, t_prune, lane_t)
    _prefetch_lanes(nodes, children, corners, node, mask)
    next_node = -1
    next_t = np.inf
    while mask != 0:
        k = trailing_zeros(mask)
        mask &= mask - 1
        t = lane_t[k]
        if t > t_prune:  # a face of an earlier lane was hit before this box
            continue
        c = children[node, CHILD_ROW, k]
        if c < 0:
            j = -1 - c
            t = segment_triangle_t(s0, s1, s2, e0, e1, e2, corners[j, 0], corners[j, 1],
                                   corners[j, 2], corners[j, 3], corners[j, 4], corners[j, 5],
                                   corners[j, 6], corners[j, 7], corners[j, 8])
            if t <= best_t and t < np.inf:
                f = order[j]
                if t < best_t or f < best_face:
                    best_t = t
                    t_prune = t + _T_SLACK
                    best_face = f
        elif t < next_t:  # the nearest node so far is visited next, the former one waits
            if next_node >= 0:
                stack_nodes[slot, top] = next_node
                stack_keys[slot, top] = next_t
                top += 1
            next_node = c
            next_t = t
        else:
            stack_nodes[slot, top] = c
            stack_keys[slot, top] = t
            top += 1
    while next_node < 0 and top > 0:
        top -= 1
        if stack_keys[slot, top] <= t_prune:
            next_node = stack_nodes[slot, top]
    return next_node, top, best_t, t_prune, best_face


@njit(inline="always")
def _start_search(starts, ends, i, root_lower, root_upper, slot, near_row, axis):
    """Whether segment ``i`` enters the box of all faces; if so, its :func:`lane_axis`
    values are written to row ``slot`` of ``near_row (K, 3) intp`` and ``axis (K, 3, 3)``."""
    s0, s1, s2 = starts[i, 0], starts[i, 1], starts[i, 2]
    e0, e1, e2 = ends[i, 0], ends[i, 1], ends[i, 2]
    d0, d1, d2, i0, i1, i2, regular = segment_direction(s0, s1, s2, e0, e1, e2)
    if slab_entry(s0, s1, s2, d0, d1, d2, i0, i1, i2, regular, root_lower[0], root_lower[1],
                  root_lower[2], root_upper[0], root_upper[1], root_upper[2], 1.0) == np.inf:
        return False
    for k, (s, e, d, inv) in enumerate(((s0, e0, d0, i0), (s1, e1, d1, i1), (s2, e2, d2, i2))):
        near_row[slot, k], axis[slot, k, 0], axis[slot, k, 1], axis[slot, k, 2] = lane_axis(
            s, e, d, inv)
    return True


def _first_hits(starts, ends, wide, face_normals, root_lower, root_upper, n_chunks, out):
    """First face each segment meets (see :func:`_search_step`), written to result arrays.

    Each thread searches ``_INTERLEAVED`` segments at a time, a node step of each in turn.

    Parameters
    ----------
    starts, ends : (n, 3) float64
    wide : geom._kernels.tree.WideTree
        The wide face tree (:func:`geom._kernels.widebvh.collapse`, then
        :func:`geom._kernels.widebvh.pack`) with its faces' corners and order.
    face_normals : (m, 3) float64
        The unit normal reported for a hit on each face.
    root_lower, root_upper : (3,) float64
        The box of all faces.
    out : tuple
        The result arrays ``(hit, t_out, point, normal, face)``, filled here
        (:func:`geom._kernels.results.empty_segment_hits`):

        - ``hit (n,) bool``;
        - ``t_out (n,) float64``: smallest segment parameter of a hit (inf on a miss);
        - ``point (n, 3) float64``: ``start + t (end - start)`` (NaN on a miss);
        - ``normal (n, 3) float64``: ``face_normals`` of the face hit (NaN on a miss);
        - ``face (n,) intp``: the face hit there (smallest index among ties; -1 on a miss).
    """
    corners, order, nodes, children, wide_depth = wide
    hit, t_out, point, normal, face = out
    n = starts.shape[0]
    bounds = chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        # a step pushes at most WIDTH - 1 nodes and takes one: the stack never holds more
        # than (WIDTH - 1) per level
        size = (WIDTH - 1) * (wide_depth + 1) + 1
        stack_nodes = np.empty((_INTERLEAVED, size), np.intp)
        stack_keys = np.empty((_INTERLEAVED, size))
        lane_t = np.empty(WIDTH)
        # the search of each slot: its segment (-1: none), next node (-1: done), stack top,
        # best hit so far, and its segment's lane_axis values (near rows apart)
        segment = np.full(_INTERLEAVED, -1, np.intp)
        node = np.full(_INTERLEAVED, -1, np.intp)
        top = np.zeros(_INTERLEAVED, np.intp)
        best_face = np.full(_INTERLEAVED, -1, np.intp)
        best_t = np.full(_INTERLEAVED, np.inf)
        t_prune = np.full(_INTERLEAVED, np.inf)  # best_t + _T_SLACK
        near_row = np.zeros((_INTERLEAVED, 3), np.intp)
        axis = np.zeros((_INTERLEAVED, 3, 3))  # s_near, s_far, inv of each axis
        i = bounds[c]
        busy = True
        while busy:
            busy = False
            for slot in range(_INTERLEAVED):
                if node[slot] < 0:  # write its answer, start the next segment
                    if segment[slot] >= 0:
                        t_out[segment[slot]] = best_t[slot]
                        face[segment[slot]] = best_face[slot]
                        segment[slot] = -1
                    while i < bounds[c + 1] and segment[slot] < 0:
                        if _start_search(starts, ends, i, root_lower, root_upper, slot,
                                         near_row, axis):
                            segment[slot] = i
                            node[slot] = 0
                            top[slot] = 0
                            best_t[slot] = t_prune[slot] = np.inf
                            best_face[slot] = -1
                        else:
                            t_out[i] = np.inf
                            face[i] = -1
                        i += 1
                    if segment[slot] < 0:
                        continue
                busy = True
                j = segment[slot]
                node[slot], top[slot], best_t[slot], t_prune[slot], best_face[slot] = (
                    _search_step(node[slot], top[slot], best_t[slot], t_prune[slot],
                                 best_face[slot], starts[j, 0], starts[j, 1], starts[j, 2],
                                 ends[j, 0], ends[j, 1], ends[j, 2],
                                 (near_row[slot, 0], axis[slot, 0, 0], axis[slot, 0, 1],
                                  axis[slot, 0, 2]),
                                 (near_row[slot, 1], axis[slot, 1, 0], axis[slot, 1, 1],
                                  axis[slot, 1, 2]),
                                 (near_row[slot, 2], axis[slot, 2, 0], axis[slot, 2, 1],
                                  axis[slot, 2, 2]),
                                 corners, order, nodes, children, slot, stack_nodes,
                                 stack_keys, lane_t))
        # the other results in a second pass: written in the search loop they cost registers
        # there, 20-30 ns a segment (measured)
        for i in range(bounds[c], bounds[c + 1]):
            f = face[i]
            g = max(f, 0)
            store_segment_hit(i, i, starts, ends, t_out[i], f, face_normals[g, 0],
                              face_normals[g, 1], face_normals[g, 2], hit, t_out, point, normal,
                              face)


# -----------------------------------------------------------------------------------------
# Construction kernels (helper "mesh-build"): per-face geometry, edge matching, closedness
# and pseudonormals for TriangleMesh._build. Self-contained: they call nothing above.
# -----------------------------------------------------------------------------------------


@njit(inline="always")
def _unit_row(x, y, z):
    """``(x, y, z) / |(x, y, z)|``; the zero vector stays zero (never NaN)."""
    # summed in the order of numpy's einsum("ij,ij->i") (the former NumPy build), so the
    # normals stay bit-identical to it
    length = np.sqrt((x * x + z * z) + y * y)
    if length > 0.0:
        return x / length, y / length, z / length
    return 0.0, 0.0, 0.0


@pjit
def face_geometry(vertices, faces):
    """Per-face boxes, normals, corner angles and signed-volume terms, parallel over faces.

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp

    Returns
    -------
    lower, upper : (m, 3) float64
        Corners of each face's bounding box.
    unit_normals : (m, 3) float64
        ``(b - a) x (c - a)`` scaled to unit length; zero rows for zero-area faces.
    angles : (m, 3) float64
        Corner angles ``atan2(|u x w|, u . w)`` (``u``, ``w`` the edges leaving the corner;
        stable for every angle), the weights of the vertex pseudonormals.
    volume_terms : (m,) float64
        ``a . (b x c)``: six times the signed volume of the tetrahedron (origin, a, b, c).
    repeated : (m,) bool
        The face has a repeated vertex index.
    """
    m = faces.shape[0]
    lower = np.empty((m, 3))
    upper = np.empty((m, 3))
    unit_normals = np.empty((m, 3))
    angles = np.empty((m, 3))
    volume_terms = np.empty(m)
    repeated = np.empty(m, np.bool_)
    for f in prange(m):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        repeated[f] = i0 == i1 or i1 == i2 or i2 == i0
        for d in range(3):
            a, b, c = vertices[i0, d], vertices[i1, d], vertices[i2, d]
            lower[f, d] = min(min(a, b), c)
            upper[f, d] = max(max(a, b), c)
        ax, ay, az = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
        bx, by, bz = vertices[i1, 0], vertices[i1, 1], vertices[i1, 2]
        cx, cy, cz = vertices[i2, 0], vertices[i2, 1], vertices[i2, 2]
        ux, uy, uz = bx - ax, by - ay, bz - az
        wx, wy, wz = cx - ax, cy - ay, cz - az
        nx, ny, nz = _unit_row(uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx)
        unit_normals[f, 0] = nx
        unit_normals[f, 1] = ny
        unit_normals[f, 2] = nz
        volume_terms[f] = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy
                                                                                     - by * cx)
        for k in range(3):
            p = faces[f, k]
            q = faces[f, (k + 1) % 3]
            r = faces[f, (k + 2) % 3]
            ux = vertices[q, 0] - vertices[p, 0]
            uy = vertices[q, 1] - vertices[p, 1]
            uz = vertices[q, 2] - vertices[p, 2]
            wx = vertices[r, 0] - vertices[p, 0]
            wy = vertices[r, 1] - vertices[p, 1]
            wz = vertices[r, 2] - vertices[p, 2]
            sx = uy * wz - uz * wy
            sy = uz * wx - ux * wz
            sz = ux * wy - uy * wx
            # |u x w| as np.linalg.norm sums, u . w as einsum does (see _unit_row)
            angles[f, k] = np.arctan2(np.sqrt(sx * sx + sy * sy + sz * sz),
                                      (ux * wx + uz * wz) + uy * wy)
    return lower, upper, unit_normals, angles, volume_terms, repeated


@pjit
def refit_boxes(vertices, faces, order):
    """The face boxes of :func:`face_geometry` (the same bits), in tree order.

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    order : (m,) intp
        Faces in tree order.

    Returns
    -------
    sorted_lower, sorted_upper : (m, 3) float64
        Row ``j`` holds the box of face ``order[j]`` (written in order: no scattered
        stores).
    """
    m = faces.shape[0]
    sorted_lower = np.empty((m, 3))
    sorted_upper = np.empty((m, 3))
    for j in prange(m):
        f = order[j]
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        for d in range(3):
            a, b, c = vertices[i0, d], vertices[i1, d], vertices[i2, d]
            sorted_lower[j, d] = min(min(a, b), c)
            sorted_upper[j, d] = max(max(a, b), c)
    return sorted_lower, sorted_upper


# buckets of half-edges sharing their lower vertex at most this long are matched by a
# linear scan, longer ones (fans around a hub vertex) by sorting
_SCAN_BUCKET = 32


@njit
def match_edges(faces, n_vertices):
    """Number the undirected edges of a mesh, in linear time (no sort of all edges).

    Half-edge ``h = 3 f + k`` is face ``f``'s edge opposite its corner ``k``:
    ``faces[f, (k + 1) % 3] -> faces[f, (k + 2) % 3]``. The half-edges are bucketed by their
    lower vertex index (a counting sort), and matched on their higher one within a bucket.

    Parameters
    ----------
    faces : (m, 3) intp
    n_vertices : int

    Returns
    -------
    edge_id : (3 m,) intp
        The undirected edge of each half-edge, numbered ``0 .. n_edges - 1`` (in order of
        their lower vertex).
    n_edges : int
    """
    m = faces.shape[0]
    n_half = 3 * m
    low = np.empty(n_half, np.intp)
    high = np.empty(n_half, np.intp)
    start = np.zeros(n_vertices + 1, np.intp)
    for f in range(m):
        for k in range(3):
            tail = faces[f, (k + 1) % 3]
            head = faces[f, (k + 2) % 3]
            h = 3 * f + k
            low[h] = min(tail, head)
            high[h] = max(tail, head)
            start[low[h] + 1] += 1
    for vertex in range(n_vertices):
        start[vertex + 1] += start[vertex]
    fill = start[:-1].copy()
    bucket = np.empty(n_half, np.intp)
    for h in range(n_half):
        bucket[fill[low[h]]] = h
        fill[low[h]] += 1
    edge_id = np.empty(n_half, np.intp)
    n_edges = 0
    for vertex in range(n_vertices):
        s, e = start[vertex], start[vertex + 1]
        if e - s <= _SCAN_BUCKET:
            for i in range(s, e):
                h = bucket[i]
                found = -1
                for j in range(s, i):
                    if high[bucket[j]] == high[h]:
                        found = edge_id[bucket[j]]
                        break
                if found < 0:
                    found = n_edges
                    n_edges += 1
                edge_id[h] = found
        else:
            members = bucket[s:e]
            # mergesort: the one sort construction compiles (orient uses it too); ties
            # (the same edge) get one id whatever their order
            by_high = members[np.argsort(high[members], kind="mergesort")]
            for i in range(by_high.size):
                if i == 0 or high[by_high[i]] != high[by_high[i - 1]]:
                    n_edges += 1
                edge_id[by_high[i]] = n_edges - 1
    return edge_id, n_edges


@njit
def pseudonormals(faces, n_vertices, unit_normals, angles, edge_id, n_edges, fallback_axis):
    """Angle-weighted vertex pseudonormals, edge pseudonormals and last-resort face normals.

    Baerentzen & Aanaes 2005 ("Signed distance computation using the angle weighted
    pseudonormal", eq. 2 for vertices; every face on an edge weighs pi, so an edge's
    pseudonormal is the normalised sum of the unit normals of the faces on it). Sums are
    accumulated in face order (deterministic).

    Parameters
    ----------
    faces : (m, 3) intp
    n_vertices : int
    unit_normals, angles : (m, 3) float64
        From :func:`face_geometry` (normals already flipped for an inside-out mesh).
    edge_id : (3 m,) intp
    n_edges : int
        From :func:`match_edges`.
    fallback_axis : (3,) float64
        Normal of a face whose own normal and vertex pseudonormals all vanish.

    Returns
    -------
    vertex_normals : (v, 3) float64
        Zero rows where undefined.
    edge_normals : (m, 3, 3) float64
        ``edge_normals[f, k]``: pseudonormal of face ``f``'s edge opposite corner ``k``.
    fallback_normals : (m, 3) float64
        The face's unit normal, else the normalised mean of its vertex pseudonormals, else
        ``fallback_axis``.
    """
    m = faces.shape[0]
    vertex_sum = np.zeros((n_vertices, 3))
    edge_sum = np.zeros((n_edges, 3))
    for f in range(m):
        for k in range(3):
            vertex = faces[f, k]
            e = edge_id[3 * f + k]
            for d in range(3):
                vertex_sum[vertex, d] += angles[f, k] * unit_normals[f, d]
                edge_sum[e, d] += unit_normals[f, d]
    vertex_normals = np.empty((n_vertices, 3))
    for i in range(n_vertices):
        x, y, z = _unit_row(vertex_sum[i, 0], vertex_sum[i, 1], vertex_sum[i, 2])
        vertex_normals[i, 0] = x
        vertex_normals[i, 1] = y
        vertex_normals[i, 2] = z
    for e in range(n_edges):
        x, y, z = _unit_row(edge_sum[e, 0], edge_sum[e, 1], edge_sum[e, 2])
        edge_sum[e, 0] = x
        edge_sum[e, 1] = y
        edge_sum[e, 2] = z
    edge_normals = np.empty((m, 3, 3))
    fallback_normals = np.empty((m, 3))
    for f in range(m):
        for k in range(3):
            e = edge_id[3 * f + k]
            for d in range(3):
                edge_normals[f, k, d] = edge_sum[e, d]
        x, y, z = unit_normals[f, 0], unit_normals[f, 1], unit_normals[f, 2]
        if x == 0.0 and y == 0.0 and z == 0.0:
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            x, y, z = _unit_row(
                vertex_normals[a, 0] + vertex_normals[b, 0] + vertex_normals[c, 0],
                vertex_normals[a, 1] + vertex_normals[b, 1] + vertex_normals[c, 1],
                vertex_normals[a, 2] + vertex_normals[b, 2] + vertex_normals[c, 2])
            if x == 0.0 and y == 0.0 and z == 0.0:
                x, y, z = fallback_axis[0], fallback_axis[1], fallback_axis[2]
        fallback_normals[f, 0] = x
        fallback_normals[f, 1] = y
        fallback_normals[f, 2] = z
    return vertex_normals, edge_normals, fallback_normals


# ----------------------------------------------------------------------------------------
# serial and parallel twins of the batched segment and inside kernels

# Below this many rows the serial twin runs: starting numba's thread pool costs more than
# the work of small batches: waking the sleeping OpenMP workers took 10-30 ms per call on
# this loaded 2-core machine, about what 20000 segments or 100000 points cost serially.
PARALLEL_MIN_ROWS = 20000

_CONTAINS_CLOSED = _serial_and_parallel(_contains_closed)
_FIRST_HITS = _serial_and_parallel(_first_hits)


def contains_closed(points, *args):
    """:func:`_contains_closed` (same arguments), serial below ``PARALLEL_MIN_ROWS`` points."""
    serial, parallel = _CONTAINS_CLOSED
    return (serial if points.shape[0] < PARALLEL_MIN_ROWS else parallel)(points, *args)


def first_hits(starts, ends, *args):
    """:func:`_first_hits` (the same arguments but the result arrays, which it allocates
    and returns: ``hit, t, point, normal, face``), serial below ``PARALLEL_MIN_ROWS``
    segments."""
    serial, parallel = _FIRST_HITS
    out = empty_segment_hits(starts.shape[0])
    (serial if starts.shape[0] < PARALLEL_MIN_ROWS else parallel)(starts, ends, *args, out)
    return out
