"""Numba kernels of :class:`geom.TriangleMesh`: closest points, exact inside test, segments.

All batched kernels take the mesh as ``vertices (v, 3) float64`` and ``faces (m, 3) intp``,
the face tree as its flat arrays (layout in :mod:`geom._kernels.bvh`) and ``n_chunks``: the
outer ``prange`` runs over contiguous chunks of query rows so that every chunk allocates its
traversal stack once.
"""

import numpy as np

from geom._jit import njit, pjit, prange
from geom._kernels.bvh import (
    nearest_init,
    nearest_next_leaf,
    segment_init,
    segment_next_leaf,
    stack_size,
)
from geom._kernels.predicates import orient2d, orient3d
from geom._kernels.triangle import (
    closest_point_triangle,
    segment_triangle_crossing,
    segment_triangle_hit,
)

__all__ = [
    "point_on_segment",
    "point_on_triangle",
    "closest_points",
    "contains_closed",
    "first_hits",
]


@njit
def _chunk_bounds(n, n_chunks):
    bounds = np.empty(n_chunks + 1, np.intp)
    for c in range(n_chunks + 1):
        bounds[c] = (n * c) // n_chunks
    return bounds


# ----------------------------------------------------------------------------------------
# exact "on the surface" predicates


@njit
def point_on_segment(p, a, b):
    """Exactly whether point ``p`` lies on the closed segment ``[a, b]`` (each (3,) float64).

    Collinearity is ``(b - a) x (p - a) == 0``, whose three components are exact ``orient2d``
    signs in the three coordinate planes; then ``p`` must lie in the segment's box. A segment
    with ``a == b`` is the point ``a``.
    """
    for k in range(3):
        if p[k] < min(a[k], b[k]) or p[k] > max(a[k], b[k]):
            return False
    if orient2d(a[0], a[1], b[0], b[1], p[0], p[1]) != 0:
        return False
    if orient2d(a[1], a[2], b[1], b[2], p[1], p[2]) != 0:
        return False
    if orient2d(a[2], a[0], b[2], b[0], p[2], p[0]) != 0:
        return False
    return True


@njit
def point_on_triangle(p, a, b, c):
    """Exactly whether point ``p`` lies on the closed triangle ``abc`` (each (3,) float64).

    ``p`` must be coplanar (exact ``orient3d == 0``) and inside the closed triangle in a
    coordinate projection where the triangle does not collapse (exact ``orient2d``; any such
    projection gives the same answer for a coplanar point). A triangle that collapses in every
    projection is a segment or a point: ``p`` must lie on one of its edges.
    """
    if orient3d(a, b, c, p) != 0:
        return False
    for drop in range(3):
        i = (drop + 1) % 3
        j = (drop + 2) % 3
        o = orient2d(a[i], a[j], b[i], b[j], c[i], c[j])
        if o == 0:
            continue
        o1 = orient2d(a[i], a[j], b[i], b[j], p[i], p[j])
        if o1 == -o:
            return False
        o2 = orient2d(b[i], b[j], c[i], c[j], p[i], p[j])
        if o2 == -o:
            return False
        o3 = orient2d(c[i], c[j], a[i], a[j], p[i], p[j])
        return o3 != -o
    return point_on_segment(p, a, b) or point_on_segment(p, b, c) or point_on_segment(p, c, a)


# ----------------------------------------------------------------------------------------
# closest points


@njit
def closest_point_one(p, vertices, faces, node_lower, node_upper, node_left, node_right,
                      node_start, node_count, order, stack_nodes, stack_keys, out_q, out_bary):
    """Closest point of the mesh to ``p (3,)``; fills ``out_q (3,)``, ``out_bary (3,)``.

    Returns ``(d2, face)``: the squared distance and the face holding the closest point (the
    smallest index among equally near faces). Ordered depth-first search of the face tree
    (:func:`geom._kernels.bvh.nearest_next_leaf`), exact leaf test by
    :func:`geom._kernels.triangle.closest_point_triangle`.
    """
    best_d2 = np.inf
    best_face = -1
    top = nearest_init(stack_nodes, stack_keys, node_lower, node_upper, p)
    while True:
        leaf, top = nearest_next_leaf(stack_nodes, stack_keys, top, best_d2, p, node_lower,
                                      node_upper, node_left, node_right)
        if leaf < 0:
            break
        for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
            f = order[j]
            qx, qy, qz, u, v, w, d2 = closest_point_triangle(
                p, vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]]
            )
            if d2 < best_d2 or (d2 == best_d2 and f < best_face):
                best_d2 = d2
                best_face = f
                out_q[0] = qx
                out_q[1] = qy
                out_q[2] = qz
                out_bary[0] = u
                out_bary[1] = v
                out_bary[2] = w
    return best_d2, best_face


@pjit
def closest_points(points, vertices, faces, node_lower, node_upper, node_left, node_right,
                   node_start, node_count, order, max_depth, n_chunks):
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
    bounds = _chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        size = stack_size(max_depth)
        stack_nodes = np.empty(size, np.intp)
        stack_keys = np.empty(size)
        for i in range(bounds[c], bounds[c + 1]):
            d2[i], face[i] = closest_point_one(points[i], vertices, faces, node_lower,
                                               node_upper, node_left, node_right, node_start,
                                               node_count, order, stack_nodes, stack_keys, q[i],
                                               bary[i])
    return q, d2, face, bary


# ----------------------------------------------------------------------------------------
# inside test of closed meshes: exact ray parity


@njit
def _ray_touches_box(p, lo, hi):
    # the ray p + s (1, 0, 0), 0 <= s, meets the closed box [lo, hi] (exact comparisons)
    return hi[0] >= p[0] and lo[1] <= p[1] <= hi[1] and lo[2] <= p[2] <= hi[2]


@njit
def contains_one(p, far_x, vertices, faces, skip, node_lower, node_upper, node_left, node_right,
                 node_start, node_count, order, stack, far):
    """Whether ``p (3,)`` lies strictly inside the closed mesh (exact).

    Counts the crossings of the segment ``p -> far`` (``far = (far_x, p_y, p_z)``, ``far_x``
    beyond the mesh's bounds; ``far (3,)`` is scratch space) with every face whose box the
    ray touches, by the symbolic (SoS) crossing kernel
    :func:`geom._kernels.triangle.segment_triangle_crossing`; the parity of the count decides.
    A point on a face (exact :func:`point_on_triangle`) is on the surface: not inside.
    Faces with ``skip[f]`` (a repeated vertex index) are left out.
    """
    far[0] = far_x
    far[1] = p[1]
    far[2] = p[2]
    crossings = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not _ray_touches_box(p, node_lower[node], node_upper[node]):
            continue
        if node_left[node] >= 0:
            stack[top] = node_right[node]
            stack[top + 1] = node_left[node]
            top += 2
            continue
        for j in range(node_start[node], node_start[node] + node_count[node]):
            f = order[j]
            if skip[f]:
                continue
            ia = faces[f, 0]
            ib = faces[f, 1]
            ic = faces[f, 2]
            a = vertices[ia]
            b = vertices[ib]
            c = vertices[ic]
            # exact box test of the face against the ray, and whether p is in the face's box
            if max(a[0], b[0], c[0]) < p[0]:
                continue
            if min(a[1], b[1], c[1]) > p[1] or max(a[1], b[1], c[1]) < p[1]:
                continue
            if min(a[2], b[2], c[2]) > p[2] or max(a[2], b[2], c[2]) < p[2]:
                continue
            if min(a[0], b[0], c[0]) <= p[0] and point_on_triangle(p, a, b, c):
                return False
            crossings += abs(segment_triangle_crossing(p, far, a, b, c, ia, ib, ic))
    return crossings % 2 == 1


@pjit
def contains_closed(points, vertices, faces, skip, node_lower, node_upper, node_left,
                    node_right, node_start, node_count, order, max_depth, n_chunks):
    """Exact strict inside test of a closed mesh for each point: ``(n,)`` bool.

    ``skip (m,)`` bool marks faces left out of the count (a repeated vertex index).
    See :func:`contains_one`.
    """
    n = points.shape[0]
    inside = np.zeros(n, np.bool_)
    lo = node_lower[0]
    hi = node_upper[0]
    # strictly beyond the bounds: |hi_x| + 1 >= |hi_x| cannot be absorbed when added to hi_x
    far_x = hi[0] + (abs(hi[0]) + 1.0)
    bounds = _chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        stack = np.empty(stack_size(max_depth), np.intp)
        far = np.empty(3)
        for i in range(bounds[c], bounds[c + 1]):
            p = points[i]
            if (p[0] <= lo[0] or p[0] >= hi[0] or p[1] <= lo[1] or p[1] >= hi[1]
                    or p[2] <= lo[2] or p[2] >= hi[2]):
                continue  # not strictly inside the bounds: not strictly inside the solid
            inside[i] = contains_one(p, far_x, vertices, faces, skip, node_lower, node_upper,
                                     node_left, node_right, node_start, node_count, order, stack,
                                     far)
    return inside


# ----------------------------------------------------------------------------------------
# segments: first hit


@pjit
def first_hits(starts, ends, vertices, faces, node_lower, node_upper, node_left, node_right,
               node_start, node_count, order, max_depth, n_chunks):
    """First face each segment meets.

    Parameters
    ----------
    starts, ends : (n, 3) float64

    Returns
    -------
    hit : (n,) bool
    t : (n,) float64
        Smallest segment parameter of a hit (inf on a miss).
    face : (n,) intp
        The face hit there (smallest index among ties; -1 on a miss).

    Notes
    -----
    Tree traversal front to back by conservative box entry parameter
    (:func:`geom._kernels.bvh.segment_next_leaf`), pruning boxes entered after the best hit;
    each face tested by :func:`geom._kernels.triangle.segment_triangle_hit` (closed
    triangles, exact decision; a segment in the face's plane does not hit it).
    """
    n = starts.shape[0]
    hit = np.zeros(n, np.bool_)
    t_out = np.full(n, np.inf)
    face = np.full(n, -1, np.intp)
    bounds = _chunk_bounds(n, n_chunks)
    for c in prange(n_chunks):
        size = stack_size(max_depth)
        stack_nodes = np.empty(size, np.intp)
        stack_keys = np.empty(size)
        for i in range(bounds[c], bounds[c + 1]):
            s = starts[i]
            e = ends[i]
            best_t = np.inf
            best_face = -1
            top = segment_init(stack_nodes, stack_keys, node_lower, node_upper, s, e)
            while True:
                leaf, top = segment_next_leaf(stack_nodes, stack_keys, top, best_t, s, e,
                                              node_lower, node_upper, node_left, node_right)
                if leaf < 0:
                    break
                for j in range(node_start[leaf], node_start[leaf] + node_count[leaf]):
                    f = order[j]
                    h, t, u, v, w = segment_triangle_hit(
                        s, e, vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]]
                    )
                    if h and (t < best_t or (t == best_t and f < best_face)):
                        best_t = t
                        best_face = f
            if best_face >= 0:
                hit[i] = True
                t_out[i] = best_t
                face[i] = best_face
    return hit, t_out, face
