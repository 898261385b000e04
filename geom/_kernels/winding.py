"""Generalized winding numbers of triangle meshes, exact and hierarchical.

The generalized winding number of a triangle mesh at a point ``p`` is the sum
over its faces of the signed solid angle each face subtends at ``p``, divided
by 4 pi (Jacobson, Kavan & Sorkine-Hornung 2013, "Robust inside-outside
segmentation using generalized winding numbers"). It is 1 inside and 0 outside
a closed, outward oriented surface, and varies smoothly (jumping by 1 across
the surface) for open meshes, soups and meshes with holes.

How the mesh module calls it (plain Python, validated float64 / intp arrays)::

    from geom._kernels.winding import build_winding_data, evaluate_winding

    data = build_winding_data(vertices, faces, tree)   # once per mesh; a WindingData
    w = evaluate_winding(points, vertices, faces, tree, data, beta=2.0)      # (n,) float64
    w, bound = evaluate_winding(points, vertices, faces, tree, data, beta=2.0,
                                return_bound=True)     # plus (n,) float64 error bounds
    w = evaluate_winding(points, vertices, faces, None, None, beta=None)   # exact, no tree
    w = evaluate_winding(points, vertices, faces, tree, data, beta=None)   # exact, fast
    inside = winding_at_least(points, vertices, faces, tree, data)  # (n,) bool, w >= 1/2

where ``vertices`` is (v, 3) float64, ``faces`` (m, 3) intp, ``points`` (n, 3)
float64 and ``tree`` the :class:`geom.AABBTree` of the faces' bounding boxes or its
record :class:`geom._kernels.tree.FlatTree` (item ``i`` of the tree is face ``i``; the
kernels take the record; ``data`` must come from the same tree).
``data`` (:class:`geom._kernels.tree.WindingData`) holds only numpy arrays and an
int, so it pickles cheaply; ``beta=None`` (or inf) is exact: with a tree, by the
hierarchical exact method below; with ``tree`` and ``data`` None, by brute force.

Exact and fast (``beta=None``, with a tree): the hierarchical exact evaluation of
Jacobson et al. 2013, section 3.3. Every tree node stores the boundary of its patch
of faces (edges with their net multiplicity). For a point outside the node's box,
the patch and the cap made of the triangles (anchor, v, u) over its boundary edges
u -> v (anchor: one of the patch's vertices) form a closed chain inside the box, so
the winding numbers of patch and cap cancel exactly and the patch term is the sum of
the cap's terms with the sign flipped: used whenever the cap has fewer triangles than
the patch has faces (a closed mesh's root has none: 0 outside its box at once). This
is exact in exact arithmetic (only the rounding of each face term remains, 1e-13
at worst in the tests and benchmarks), also for meshes with holes, non-manifold
edges and soups (where caps are rarely smaller than patches, so it falls back to
the faces).

Which mode (measured by ``benchmarks/bench_winding.py`` on an 80k-face icosphere,
100k points in its bounding cube, 2 cores shared with other jobs, so +-50%):
``beta=2`` 2e5 to 4e5 queries/s, largest error 5e-3 (mean 4e-4, largest next to the
surface), on par with libigl's ``fast_winding_number`` (0.96x to 1.6x its speed in
three runs, similar errors); ``beta=None`` with a tree 1.2e4 to 3.4e4 queries/s,
exact (1e-13), 4x to 13x libigl's exact ``winding_number`` and 100x to 160x the brute
force. For an inside/outside decision (``w >= 1/2``) use :func:`winding_at_least`:
the approximate mode's error is largest exactly where ``w`` is near 1/2, so it
decides with the certified bound where it can and evaluates the rest exactly.

Kernels (numba, callable from other kernels):

- :func:`triangle_half_solid_angle` -- one face, exact formula.
- :func:`winding_precompute` -- per tree node: area-weighted normal sum,
  area-weighted centroid, radius, total area, first and second moments.
- :func:`winding_boundaries` -- per tree node: the boundary edges of its patch.
- :func:`winding_numbers` -- hierarchical evaluation, parallel over points.
- :func:`winding_numbers_exact` -- brute force over every face, parallel over points.

Notes
-----
Exact face term. The solid angle of triangle (A, B, C) seen from ``p`` is
``2 atan2(det[a, b, c], |a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)`` with
``a = A - p`` etc. (Van Oosterom & Strackee 1983, "The solid angle of a plane
triangle", IEEE Trans. Biomed. Eng. 30(2)); it is positive when ``p`` lies on
the side opposite to the face normal ``(B-A) x (C-A)`` (inside an outward
oriented solid). The sign of the determinant is exact wherever it matters: when
its rounded value is too small to be sure of (below ``1e-14 |a||b||c|``, a
conservative bound on its rounding error) and the denominator is below
``|a||b||c|``, :func:`geom._kernels.predicates.orient3d_xyz` decides it (with a
larger denominator, as for every far point, the term is below 2e-14 whatever the
sign). A face whose exact determinant is 0 with ``p`` in the closed face (on it, on
its edges, at a corner), and every zero-area face (collinear or repeated corners)
whenever ``p`` is not far from it, contributes exactly 0: that is the principal value
on the face (the mean of the two one-sided limits), so a point on a closed surface
gets the fraction of the sphere of directions pointing into the solid (1/2 on a
face, 1/4 on a cube's edge, 1/8 at its corner, up to rounding of the other faces'
terms), and degenerate faces never give NaN (at most 2e-14 of noise from far away).
Away from the surface the error of each face term is a few ulps times the
conditioning of the determinant (near a face, its relative error grows like
1/distance).

Far field (Barill, Dickson, Schmidt, Levin & Jacobson 2018, "Fast winding
numbers for soups and clouds", ACM TOG 37(4), section 3). The exact term of a
cluster of faces is the integral of ``K(x - p) . n dA`` over its surface, with
``K(y) = y / (4 pi |y|^3) = -grad G(y)``, ``G(y) = 1 / (4 pi |y|)``. A tree node
with centroid ``c`` (area-weighted), radius ``r`` (every vertex of its faces lies
within ``r`` of ``c``) and distance ``d = |c - p| > beta r`` is replaced by the
Taylor expansion of ``K(x - p)`` about ``x = c`` integrated term by term:

1. the dipole ``K(c - p) . N`` with ``N = sum_f area_f n_f``;
2. plus ``DK(c - p) : M`` with ``M = integral n (x - c)^T dA``;
3. plus ``D^2 K(c - p) : S / 2`` with ``S = integral n (x - c)(x - c)^T dA``

(``expansion`` = 1, 2 or 3; 3 is the default and is what Barill et al. and
libigl call "order 2"; the moments are exact for flat triangles). Error bound:
the Taylor remainder after ``t`` terms at a point ``x`` of the cluster is at most
``|x - c|^t / t! * max |D^(t+1) G|`` on the ball, and ``|D^q (1/|y|)| <= q! / |y|^(q+1)``
(the directional derivatives of ``1/|y|`` are ``q! P_q(cos theta) / |y|^(q+1)`` and
Legendre polynomials are bounded by 1), so each approximated cluster is off by at most

    ``area * (t + 1) r^t / (4 pi (d - r)^(t + 2))``

(``area r / (2 pi (d - r)^3)`` for the dipole), ``area`` being the cluster's total
unsigned area. :func:`winding_numbers` sums this over the clusters it
approximates and returns it per point: a certified bound in exact arithmetic on
``|hierarchical - exact|`` (floating-point rounding, of order 1e-15 per term,
comes on top). It is a worst case (no cancellation between faces, every point at
distance ``r``): on a smooth sphere at ``beta = 2`` it is about 1000 times the
observed error, which is then 4e-4 on average (0.005 at worst, right next to the
surface). ``beta`` must exceed 1 (the query point must lie outside the cluster's
ball); larger is more accurate and slower; ``beta = inf`` is exact.
"""

import math

import numpy as np

from geom._jit import njit, pjit, prange
from geom._kernels.predicates import orient3d_xyz
from geom._kernels.tree import WindingData

__all__ = [
    "triangle_half_solid_angle",
    "winding_precompute",
    "winding_numbers",
    "winding_numbers_exact",
    "tree_depth",
    "build_winding_data",
    "evaluate_winding",
    "winding_at_least",
]

_FOUR_PI = 4.0 * math.pi
_TWO_PI = 2.0 * math.pi
_CHUNK = 64  # points per parallel work item
# Rounding error of a.(b x c) from the rounded differences a = A - p, ...: at most about
# 8 eps (|a_x| (|b_y c_z| + |b_z c_y|) + ...) (as Shewchuk's o3derrboundA = 7 eps + O(eps^2)
# for the same kind of expression), and each bracket is at most |b||c| (Cauchy-Schwarz), so
# below 24 eps |a||b||c| ~ 2.7e-15 |a||b||c| the rounded sign may be wrong; 1e-14 leaves a margin
# and the exact predicate decides there.
_DET_FILTER = 1e-14
_TINY = 1e-300  # a nonzero stand-in when the rounded determinant is 0 but the exact one is not
# caps used by the approximate mode: none. Measured on a 20k-face sphere at beta = 2: a limit
# of 16 edges costs 2.6x the time for 6% less error; no limit 7x the time for 80x less mean
# error (about the speed of the exact mode, which needs no beta at all).
_APPROXIMATE_CAP_LIMIT = 0


@njit
def triangle_half_solid_angle(px, py, pz, vertices, ia, ib, ic):
    """Half the signed solid angle of triangle (ia, ib, ic) seen from p.

    Van Oosterom & Strackee 1983: ``tan(Omega / 2) = det[a, b, c] / (|a||b||c|
    + (a.b)|c| + (a.c)|b| + (b.c)|a|)`` with ``a = A - p``, ``b = B - p``,
    ``c = C - p``; ``atan2`` picks the right branch. Returns ``Omega / 2`` in
    (-pi, pi]; divide the sum over faces by ``2 pi`` for the winding number.

    Parameters
    ----------
    px, py, pz : float
        The query point.
    vertices : (v, 3) float64
    ia, ib, ic : int
        Rows of ``vertices`` (the face, in its orientation).

    Returns
    -------
    float
        0.0 exactly when the exact determinant is 0 and the denominator is below
        ``|a||b||c|`` (``p`` on the closed face, a zero-area face seen from nearby);
        at most 2e-14 otherwise when the exact determinant is 0; never NaN.
    """
    ax = vertices[ia, 0] - px
    ay = vertices[ia, 1] - py
    az = vertices[ia, 2] - pz
    bx = vertices[ib, 0] - px
    by = vertices[ib, 1] - py
    bz = vertices[ib, 2] - pz
    cx = vertices[ic, 0] - px
    cy = vertices[ic, 1] - py
    cz = vertices[ic, 2] - pz
    return _half_angle(
        ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az),
        bx, by, bz, math.sqrt(bx * bx + by * by + bz * bz),
        cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz),
        px, py, pz, vertices, ia, ib, ic,
    )


@njit(inline="always")
def _half_angle(ax, ay, az, la, bx, by, bz, lb, cx, cy, cz, lc, px, py, pz, vertices, ia, ib,
                ic):
    """:func:`triangle_half_solid_angle` from the corners' offsets from p and their lengths."""
    det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    lengths = la * lb * lc
    denom = (
        lengths
        + (ax * bx + ay * by + az * bz) * lc
        + (ax * cx + ay * cy + az * cz) * lb
        + (bx * cx + by * cy + bz * cz) * la
    )
    if abs(det) <= _DET_FILTER * lengths and denom < lengths:
        # the rounded sign may be wrong and matters (with denom >= |a||b||c|, as for every
        # far point, a wrong sign moves atan2 by at most 2 |det| / denom <= 2e-14): take the
        # exact one (Shewchuk's orient3d of the corners and p is the sign of this very
        # determinant)
        sign = orient3d_xyz(
            vertices[ia, 0], vertices[ia, 1], vertices[ia, 2],
            vertices[ib, 0], vertices[ib, 1], vertices[ib, 2],
            vertices[ic, 0], vertices[ic, 1], vertices[ic, 2],
            px, py, pz,
        )
        if sign == 0:
            return 0.0  # p in the face's plane, at a corner, or a zero-area face
        det = sign * max(abs(det), _TINY)
    elif det == 0.0:
        return 0.0  # atan2(0, -0) would be pi
    return math.atan2(det, denom)


@njit
def tree_depth(node_left, node_right):
    """Number of levels of a flat binary tree (1 for a lone root leaf, 0 if empty).

    Parameters
    ----------
    node_left, node_right : (k,) intp
        Children of each node, -1 for a leaf; node 0 is the root.
    """
    if node_left.shape[0] == 0:
        return 0
    stack = np.empty(node_left.shape[0], dtype=np.intp)
    depth = np.empty(node_left.shape[0], dtype=np.intp)
    stack[0] = 0
    depth[0] = 1
    top = 1
    deepest = 1
    while top > 0:
        top -= 1
        node = stack[top]
        level = depth[node]
        if level > deepest:
            deepest = level
        if node_left[node] >= 0:
            depth[node_left[node]] = level + 1
            depth[node_right[node]] = level + 1
            stack[top] = node_left[node]
            stack[top + 1] = node_right[node]
            top += 2
    return deepest


@njit
def _preorder(node_left, node_right):
    """Nodes reachable from the root, every parent before its children: (k,) intp."""
    count = node_left.shape[0]
    result = np.empty(count, dtype=np.intp)
    stack = np.empty(count, dtype=np.intp)
    stack[0] = 0
    top = 1
    visited = 0
    while top > 0:
        top -= 1
        node = stack[top]
        result[visited] = node
        visited += 1
        if node_left[node] >= 0:
            stack[top] = node_right[node]
            stack[top + 1] = node_left[node]
            top += 2
    return result[:visited]


@pjit
def _face_moments(vertices, faces):
    """Per face: area vector 0.5 (B-A) x (C-A) (m,3), area (m,), centroid (m,3)."""
    m = faces.shape[0]
    area_vectors = np.empty((m, 3))
    areas = np.empty(m)
    centroids = np.empty((m, 3))
    for f in prange(m):
        ia, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
        ux = vertices[ib, 0] - vertices[ia, 0]
        uy = vertices[ib, 1] - vertices[ia, 1]
        uz = vertices[ib, 2] - vertices[ia, 2]
        vx = vertices[ic, 0] - vertices[ia, 0]
        vy = vertices[ic, 1] - vertices[ia, 1]
        vz = vertices[ic, 2] - vertices[ia, 2]
        nx = 0.5 * (uy * vz - uz * vy)
        ny = 0.5 * (uz * vx - ux * vz)
        nz = 0.5 * (ux * vy - uy * vx)
        area_vectors[f, 0] = nx
        area_vectors[f, 1] = ny
        area_vectors[f, 2] = nz
        areas[f] = math.sqrt(nx * nx + ny * ny + nz * nz)
        for k in range(3):
            centroids[f, k] = (vertices[ia, k] + vertices[ib, k] + vertices[ic, k]) / 3.0
    return area_vectors, areas, centroids


@pjit
def _node_radii(vertices, faces, node_left, node_right, node_start, node_count, order,
                node_centroids, max_depth):
    """Per node: the largest distance from its centroid to a vertex of its faces."""
    k = node_left.shape[0]
    radii = np.zeros(k)
    for node in prange(k):
        cx = node_centroids[node, 0]
        cy = node_centroids[node, 1]
        cz = node_centroids[node, 2]
        stack = np.empty(max_depth + 1, dtype=np.intp)
        stack[0] = node
        top = 1
        r2 = 0.0
        while top > 0:
            top -= 1
            current = stack[top]
            if node_left[current] >= 0:
                stack[top] = node_left[current]
                stack[top + 1] = node_right[current]
                top += 2
                continue
            for slot in range(node_start[current], node_start[current] + node_count[current]):
                face = order[slot]
                for corner in range(3):
                    v = faces[face, corner]
                    dx = vertices[v, 0] - cx
                    dy = vertices[v, 1] - cy
                    dz = vertices[v, 2] - cz
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 > r2:
                        r2 = d2
        radii[node] = math.sqrt(r2)
    return radii


@njit
def winding_precompute(vertices, faces, node_left, node_right, node_start, node_count, order):
    """Cluster moments of every tree node, bottom-up (Barill et al. 2018, section 3.2).

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    node_left, node_right : (k,) intp
        Children of each node, -1 for a leaf; node 0 is the root.
    node_start, node_count : (k,) intp
        A leaf's faces are ``order[node_start:node_start + node_count]``.
    order : (m,) intp
        Face indices in leaf order.

    Returns
    -------
    normal_sums : (k, 3) float64
        ``sum_f N_f`` over the node's faces, ``N_f = 0.5 (B-A) x (C-A)`` (area times
        unit normal).
    centroids : (k, 3) float64
        ``c``: area-weighted mean of the faces' centroids (the plain mean when the
        node's total area is 0).
    radii : (k,) float64
        Largest distance from ``c`` to a vertex of the node's faces.
    areas : (k,) float64
        Total (unsigned) area of the node's faces.
    first_moments : (k, 3, 3) float64
        ``M[i, j] = integral over the faces of n_i (x - c)_j dA``.
    second_moments : (k, 3, 3, 3) float64
        ``S[i, j, l] = integral over the faces of n_i (x - c)_j (x - c)_l dA``.
    max_depth : int
        Number of levels of the tree (sizes traversal stacks).

    Notes
    -----
    Over one flat triangle with corners ``v_0, v_1, v_2`` relative to ``c`` and
    ``s = v_0 + v_1 + v_2``: ``integral (x - c) dA = area s / 3`` and
    ``integral (x - c)(x - c)^T dA = area (sum_q v_q v_q^T + s s^T) / 12`` (the
    second moment of a triangle, e.g. Eberly, "Polyhedral mass properties", 2002).
    A parent shifts its children's moments by ``delta = c_child - c``:
    ``M = M' + N' delta^T`` and ``S_ijl = S'_ijl + M'_ij delta_l + M'_il delta_j
    + N'_i delta_j delta_l``.
    """
    k = node_left.shape[0]
    normal_sums = np.zeros((k, 3))
    centroids = np.zeros((k, 3))
    areas = np.zeros(k)
    first_moments = np.zeros((k, 3, 3))
    second_moments = np.zeros((k, 3, 3, 3))
    if k == 0:
        return normal_sums, centroids, np.zeros(0), areas, first_moments, second_moments, 0
    area_vectors, face_areas, face_centroids = _face_moments(vertices, faces)
    weighted_sums = np.zeros((k, 3))  # sum of area * face centroid
    plain_sums = np.zeros((k, 3))  # sum of face centroids (fallback for zero area)
    face_counts = np.zeros(k, dtype=np.intp)
    nodes = _preorder(node_left, node_right)
    for position in range(nodes.shape[0] - 1, -1, -1):  # children before parents
        node = nodes[position]
        left = node_left[node]
        if left >= 0:
            right = node_right[node]
            areas[node] = areas[left] + areas[right]
            face_counts[node] = face_counts[left] + face_counts[right]
            for axis in range(3):
                normal_sums[node, axis] = normal_sums[left, axis] + normal_sums[right, axis]
                weighted_sums[node, axis] = weighted_sums[left, axis] + weighted_sums[right, axis]
                plain_sums[node, axis] = plain_sums[left, axis] + plain_sums[right, axis]
        else:
            for slot in range(node_start[node], node_start[node] + node_count[node]):
                face = order[slot]
                areas[node] += face_areas[face]
                face_counts[node] += 1
                for axis in range(3):
                    normal_sums[node, axis] += area_vectors[face, axis]
                    weighted_sums[node, axis] += face_areas[face] * face_centroids[face, axis]
                    plain_sums[node, axis] += face_centroids[face, axis]
    for node in range(k):
        for axis in range(3):
            if areas[node] > 0.0:
                centroids[node, axis] = weighted_sums[node, axis] / areas[node]
            elif face_counts[node] > 0:
                centroids[node, axis] = plain_sums[node, axis] / face_counts[node]
    corners = np.empty((3, 3))
    total = np.empty(3)
    delta = np.empty(3)
    for position in range(nodes.shape[0] - 1, -1, -1):
        node = nodes[position]
        left = node_left[node]
        if left >= 0:
            for child in (left, node_right[node]):
                for j in range(3):
                    delta[j] = centroids[child, j] - centroids[node, j]
                for i in range(3):
                    for j in range(3):
                        first_moments[node, i, j] += (
                            first_moments[child, i, j] + normal_sums[child, i] * delta[j]
                        )
                        for q in range(3):
                            second_moments[node, i, j, q] += (
                                second_moments[child, i, j, q]
                                + first_moments[child, i, j] * delta[q]
                                + first_moments[child, i, q] * delta[j]
                                + normal_sums[child, i] * delta[j] * delta[q]
                            )
        else:
            for slot in range(node_start[node], node_start[node] + node_count[node]):
                face = order[slot]
                for corner in range(3):
                    for j in range(3):
                        corners[corner, j] = vertices[faces[face, corner], j] - centroids[node, j]
                for j in range(3):
                    total[j] = corners[0, j] + corners[1, j] + corners[2, j]
                for i in range(3):
                    normal = area_vectors[face, i]  # = area * n_i
                    for j in range(3):
                        first_moments[node, i, j] += normal * total[j] / 3.0
                        for q in range(3):
                            spread = total[j] * total[q]
                            for corner in range(3):
                                spread += corners[corner, j] * corners[corner, q]
                            second_moments[node, i, j, q] += normal * spread / 12.0
    max_depth = tree_depth(node_left, node_right)
    radii = _node_radii(vertices, faces, node_left, node_right, node_start, node_count, order,
                        centroids, max_depth)
    return normal_sums, centroids, radii, areas, first_moments, second_moments, max_depth


@njit
def _net_edges(keys, nets):
    """Sum ``nets`` over equal ``keys``; keep the keys whose sum is not 0 (sorted)."""
    order = np.argsort(keys)
    out_keys = np.empty(keys.shape[0], dtype=np.int64)
    out_nets = np.empty(keys.shape[0], dtype=np.int64)
    count = 0
    position = 0
    while position < order.shape[0]:
        key = keys[order[position]]
        net = 0
        while position < order.shape[0] and keys[order[position]] == key:
            net += nets[order[position]]
            position += 1
        if net != 0:
            out_keys[count] = key
            out_nets[count] = net
            count += 1
    return out_keys[:count], out_nets[:count]


@njit
def _merge_net_edges(keys_a, nets_a, keys_b, nets_b):
    """:func:`_net_edges` of two key-sorted lists without repeated keys, by merging."""
    out_keys = np.empty(keys_a.shape[0] + keys_b.shape[0], dtype=np.int64)
    out_nets = np.empty(keys_a.shape[0] + keys_b.shape[0], dtype=np.int64)
    i = 0
    j = 0
    count = 0
    while i < keys_a.shape[0] or j < keys_b.shape[0]:
        if j == keys_b.shape[0] or (i < keys_a.shape[0] and keys_a[i] < keys_b[j]):
            key, net = keys_a[i], nets_a[i]
            i += 1
        elif i == keys_a.shape[0] or keys_b[j] < keys_a[i]:
            key, net = keys_b[j], nets_b[j]
            j += 1
        else:
            key, net = keys_a[i], nets_a[i] + nets_b[j]
            i += 1
            j += 1
        if net != 0:
            out_keys[count] = key
            out_nets[count] = net
            count += 1
    return out_keys[:count], out_nets[:count]


@njit
def winding_boundaries(faces, n_vertices, node_left, node_right, node_start, node_count, order):
    """Boundary of every tree node's patch of faces, bottom-up (Jacobson et al. 2013, 3.3).

    Parameters
    ----------
    faces : (m, 3) intp
    n_vertices : int
    node_left, node_right, node_start, node_count, order
        The tree's flat layout (see :func:`winding_precompute`).

    Returns
    -------
    edge_offsets : (k + 1,) intp
        Node ``i``'s boundary edges are rows ``edge_offsets[i]:edge_offsets[i + 1]``.
    edge_pairs : (e, 2) int32
        Vertex indices ``(lo, hi)``, ``lo < hi``.
    edge_nets : (e,) int32
        Net multiplicity of the directed edge ``lo -> hi`` in the boundary chain (the
        number of the node's faces using it from lo to hi minus those using it from hi
        to lo); never 0.
    anchors : (k,) intp
        A vertex of one of the node's faces (-1 for a node without faces): the apex of
        the cap triangles.
    """
    k = node_left.shape[0]
    node_keys = [np.empty(0, dtype=np.int64) for _ in range(k)]
    node_nets = [np.empty(0, dtype=np.int64) for _ in range(k)]
    anchors = np.full(k, -1, dtype=np.intp)
    nodes = _preorder(node_left, node_right)
    for position in range(nodes.shape[0] - 1, -1, -1):  # children before parents
        node = nodes[position]
        left = node_left[node]
        if left >= 0:
            right = node_right[node]
            anchors[node] = anchors[left] if anchors[left] >= 0 else anchors[right]
            node_keys[node], node_nets[node] = _merge_net_edges(
                node_keys[left], node_nets[left], node_keys[right], node_nets[right]
            )
        else:
            count = node_count[node]
            keys = np.empty(3 * count, dtype=np.int64)
            nets = np.empty(3 * count, dtype=np.int64)
            used = 0
            for slot in range(node_start[node], node_start[node] + count):
                face = order[slot]
                anchors[node] = faces[face, 0]
                for corner in range(3):
                    u = faces[face, corner]
                    v = faces[face, (corner + 1) % 3]
                    if u == v:
                        continue  # a degenerate edge bounds nothing
                    lo, hi = min(u, v), max(u, v)
                    keys[used] = np.int64(lo) * n_vertices + hi
                    nets[used] = 1 if u < v else -1
                    used += 1
            node_keys[node], node_nets[node] = _net_edges(keys[:used], nets[:used])
    edge_offsets = np.zeros(k + 1, dtype=np.intp)
    for node in range(k):
        edge_offsets[node + 1] = edge_offsets[node] + node_keys[node].shape[0]
    edge_pairs = np.empty((edge_offsets[k], 2), dtype=np.int32)  # 12 bytes per edge
    edge_nets = np.empty(edge_offsets[k], dtype=np.int32)
    for node in range(k):
        for row in range(node_keys[node].shape[0]):
            key = node_keys[node][row]
            edge_pairs[edge_offsets[node] + row, 0] = key // n_vertices
            edge_pairs[edge_offsets[node] + row, 1] = key % n_vertices
            edge_nets[edge_offsets[node] + row] = node_nets[node][row]
    return edge_offsets, edge_pairs, edge_nets, anchors


@njit
def _outside_box(px, py, pz, node_lower, node_upper, node):
    """Whether p lies outside the closed box of ``node`` (exact comparisons)."""
    return (
        px < node_lower[node, 0] or px > node_upper[node, 0]
        or py < node_lower[node, 1] or py > node_upper[node, 1]
        or pz < node_lower[node, 2] or pz > node_upper[node, 2]
    )


# Columns of the packed far-field table (one row per node, see _pack_far_field)
_C, _R, _A, _N, _TRACE, _QUAD, _LINEAR, _CUBIC, _WIDTH = 0, 3, 4, 5, 8, 9, 15, 18, 28


@njit
def _pack_far_field(normal_sums, centroids, radii, areas, first_moments, second_moments):
    """One row of 28 float64 per node with all the far-field evaluation reads.

    Columns: centroid (0:3), radius (3), area (4), N (5:8), trace M (8), the quadratic form
    y^T M y as coefficients of xx, yy, zz, xy, xz, yz (9:15), the vector
    ``t_j = 2 sum_i S_iij + sum_i S_jii`` (15:18, so that the trace part of term 3 is t . y),
    and the cubic form ``sum S_ijl y_i y_j y_l`` as coefficients of xxx, yyy, zzz, xxy, xxz,
    yyx, yyz, zzx, zzy, xyz (18:28).
    """
    k = normal_sums.shape[0]
    table = np.zeros((k, _WIDTH))
    # monomial slot of each index triple (i, j, l), by the multiset {i, j, l}
    cubic_slot = np.empty((3, 3, 3), dtype=np.intp)
    for i in range(3):
        for j in range(3):
            for q in range(3):
                counts = [0, 0, 0]
                counts[i] += 1
                counts[j] += 1
                counts[q] += 1
                if counts[0] == 3 or counts[1] == 3 or counts[2] == 3:
                    slot = 0 if counts[0] == 3 else (1 if counts[1] == 3 else 2)
                elif counts[0] == 2:
                    slot = 3 if counts[1] == 1 else 4
                elif counts[1] == 2:
                    slot = 5 if counts[0] == 1 else 6
                elif counts[2] == 2:
                    slot = 7 if counts[0] == 1 else 8
                else:
                    slot = 9
                cubic_slot[i, j, q] = slot
    quad_slot = np.array([[0, 3, 4], [3, 1, 5], [4, 5, 2]])
    for node in range(k):
        for axis in range(3):
            table[node, _C + axis] = centroids[node, axis]
            table[node, _N + axis] = normal_sums[node, axis]
        table[node, _R] = radii[node]
        table[node, _A] = areas[node]
        for i in range(3):
            table[node, _TRACE] += first_moments[node, i, i]
            for j in range(3):
                table[node, _QUAD + quad_slot[i, j]] += first_moments[node, i, j]
                table[node, _LINEAR + j] += (2.0 * second_moments[node, i, i, j]
                                             + second_moments[node, j, i, i])
                for q in range(3):
                    table[node, _CUBIC + cubic_slot[i, j, q]] += second_moments[node, i, j, q]
    return table


@njit
def _far_field(row, yx, yy, yz, d2, distance, expansion):
    """4 pi times the far-field terms of one cluster (``row`` of the packed table)."""
    # Barill et al. 2018, eq. (7)-(9): Taylor expansion about the centroid c of
    # K(x - p) = (x - p) / |x - p|^3 = K(y + h), y = c - p, h = x - c, integrated
    # against n dA. Term 1 (dipole): K(y) . N.
    d3 = d2 * distance
    total = (yx * row[_N] + yy * row[_N + 1] + yz * row[_N + 2]) / d3
    if expansion == 1:
        return total
    # Term 2: sum_ij dK_i/dy_j M_ij, dK_i/dy_j = (delta_ij - 3 y_i y_j / |y|^2) / |y|^3
    quad = (row[_QUAD] * yx * yx + row[_QUAD + 1] * yy * yy + row[_QUAD + 2] * yz * yz
            + row[_QUAD + 3] * yx * yy + row[_QUAD + 4] * yx * yz + row[_QUAD + 5] * yy * yz)
    total += (row[_TRACE] - 3.0 * quad / d2) / d3
    if expansion == 2:
        return total
    # Term 3: 1/2 sum_ijl d2K_i/dy_j dy_l S_ijl with d2K_i/dy_j dy_l =
    # 15 y_i y_j y_l / |y|^7 - 3 (delta_ij y_l + delta_il y_j + delta_jl y_i) / |y|^5
    cubic = (row[_CUBIC] * yx * yx * yx + row[_CUBIC + 1] * yy * yy * yy
             + row[_CUBIC + 2] * yz * yz * yz + row[_CUBIC + 3] * yx * yx * yy
             + row[_CUBIC + 4] * yx * yx * yz + row[_CUBIC + 5] * yy * yy * yx
             + row[_CUBIC + 6] * yy * yy * yz + row[_CUBIC + 7] * yz * yz * yx
             + row[_CUBIC + 8] * yz * yz * yy + row[_CUBIC + 9] * yx * yy * yz)
    linear = row[_LINEAR] * yx + row[_LINEAR + 1] * yy + row[_LINEAR + 2] * yz
    return total + 0.5 * (15.0 * cubic / d2 - 3.0 * linear) / (d3 * d2)


@njit
def _far_field_bound(area, radius, gap, expansion):
    """2 pi times the bound on the error of :func:`_far_field` (module Notes)."""
    # Remainder after t terms: area * r^t / t! * |D^(t+1) G| with
    # |D^q (1/|y|)| <= q! / |y|^(q+1) (Legendre polynomials are bounded by 1):
    # area (t + 1) r^t / (4 pi gap^(t + 2)), times 2 pi
    ratio = radius / gap
    if expansion == 1:
        return area * ratio / (gap * gap)
    if expansion == 2:
        return 1.5 * area * ratio * ratio / (gap * gap)
    return 2.0 * area * ratio * ratio * ratio / (gap * gap)


@njit
def _winding_one(px, py, pz, vertices, faces, tree, data, mode, stack):
    """Hierarchical winding number and its far-field error bound at one point.

    ``tree`` the face tree, ``data`` its :class:`geom._kernels.tree.WindingData`, ``mode``
    the ``(beta, expansion, cap_limit)`` of :func:`winding_numbers`.
    """
    node_lower, node_upper, node_left, node_right, node_start, node_count, order = tree[:7]
    table, _, edge_offsets, edge_pairs, edge_nets, anchors = data
    beta, expansion, cap_limit = mode
    half_angles = 0.0  # sum of Omega / 2 over exactly evaluated faces and caps
    far = 0.0  # 4 pi times the far-field terms
    bound = 0.0  # 2 pi times the error bound
    beta2 = beta * beta
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        row = table[node]
        yx = row[_C] - px
        yy = row[_C + 1] - py
        yz = row[_C + 2] - pz
        d2 = yx * yx + yy * yy + yz * yz
        radius = row[_R]
        if d2 > beta2 * (radius * radius):
            distance = math.sqrt(d2)
            far += _far_field(row, yx, yy, yz, d2, distance, expansion)
            bound += _far_field_bound(row[_A], radius, distance - radius, expansion)
        elif (edge_offsets[node + 1] - edge_offsets[node] < node_count[node]
              and edge_offsets[node + 1] - edge_offsets[node] <= cap_limit
              and _outside_box(px, py, pz, node_lower, node_upper, node)):
            # Jacobson et al. 2013, section 3.3: the patch S and the cap C (the fan from the
            # anchor over its boundary edges, reversed) form a closed chain inside the node's
            # box, whose winding number at p outside the box is 0: w(S) = -w(C) exactly
            apex = anchors[node]
            cx = vertices[apex, 0] - px
            cy = vertices[apex, 1] - py
            cz = vertices[apex, 2] - pz
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            for edge in range(edge_offsets[node], edge_offsets[node + 1]):
                u = edge_pairs[edge, 0]
                v = edge_pairs[edge, 1]
                ax = vertices[u, 0] - px
                ay = vertices[u, 1] - py
                az = vertices[u, 2] - pz
                bx = vertices[v, 0] - px
                by = vertices[v, 1] - py
                bz = vertices[v, 2] - pz
                half_angles += edge_nets[edge] * _half_angle(
                    ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az),
                    bx, by, bz, math.sqrt(bx * bx + by * by + bz * bz),
                    cx, cy, cz, lc, px, py, pz, vertices, u, v, apex,
                )
        elif node_left[node] >= 0:
            stack[top] = node_left[node]
            stack[top + 1] = node_right[node]
            top += 2
        else:
            for slot in range(node_start[node], node_start[node] + node_count[node]):
                face = order[slot]
                half_angles += triangle_half_solid_angle(
                    px, py, pz, vertices, faces[face, 0], faces[face, 1], faces[face, 2]
                )
    return half_angles / _TWO_PI + far / _FOUR_PI, bound / _TWO_PI


@pjit
def winding_numbers(points, vertices, faces, tree, data, beta, expansion, cap_limit):
    """Hierarchical generalized winding numbers, parallel over points.

    Every node is, in this order of preference: replaced by its far-field expansion when
    ``|centroid - p| > beta * radius`` (Barill et al. 2018); evaluated exactly through
    its cap when the point lies outside the node's box and the cap has fewer triangles
    than the node has faces (Jacobson et al. 2013); opened (a leaf: its faces summed
    exactly).

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (m, 3) intp
    tree : geom._kernels.tree.FlatTree
        The face tree (item ``i`` is face ``i``; its node boxes contain the node's faces).
    data : geom._kernels.tree.WindingData
        Built from this tree by :func:`build_winding_data`.
    beta : float
        Accuracy: a cluster is approximated when ``|centroid - p| > beta * radius``;
        must exceed 1; ``inf`` never approximates (the result is exact).
    expansion : int
        Terms of the far-field Taylor expansion: 1 the dipole alone, 2 plus the
        first-moment term, 3 plus the second-moment term (Barill et al.'s and
        libigl's "order 2").
    cap_limit : int
        Caps with more boundary edges than this are not used.

    Returns
    -------
    winding : (n,) float64
    bound : (n,) float64
        Upper bound on ``|winding - exact winding|`` from the far-field
        approximations (see the module Notes); 0 where nothing was approximated.
    """
    n = points.shape[0]
    winding = np.zeros(n)
    bound = np.zeros(n)
    if tree.node_left.shape[0] == 0:
        return winding, bound
    mode = (beta, expansion, cap_limit)
    chunks = (n + _CHUNK - 1) // _CHUNK
    for chunk in prange(chunks):
        stack = np.empty(data.max_depth + 1, dtype=np.intp)
        for i in range(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK)):
            winding[i], bound[i] = _winding_one(
                points[i, 0], points[i, 1], points[i, 2], vertices, faces, tree, data, mode,
                stack,
            )
    return winding, bound


@pjit
def winding_numbers_exact(points, vertices, faces):
    """Generalized winding numbers summed over every face (Jacobson et al. 2013).

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (m, 3) intp

    Returns
    -------
    (n,) float64
        ``sum_f Omega_f(p) / (4 pi)``; the brute-force reference.
    """
    n = points.shape[0]
    winding = np.zeros(n)
    for i in prange(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        total = 0.0
        for f in range(faces.shape[0]):
            total += triangle_half_solid_angle(
                px, py, pz, vertices, faces[f, 0], faces[f, 1], faces[f, 2]
            )
        winding[i] = total / _TWO_PI
    return winding


def _flat(tree):
    # the record of an AABBTree, or the record itself
    return getattr(tree, "flat", tree)


def build_winding_data(vertices, faces, tree):
    """Cluster moments and patch boundaries for :func:`evaluate_winding` (once per mesh).

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    tree : geom.AABBTree or geom._kernels.tree.FlatTree
        Built over the faces' boxes (item i = face i); only its flat node arrays are read.

    Returns
    -------
    geom._kernels.tree.WindingData
        ``(table (k,28), max_depth int, edge_offsets (k+1,), edge_pairs (e,2),
        edge_nets (e,), anchors (k,))``: the packed far-field data (from
        :func:`winding_precompute`), and the output of :func:`winding_boundaries`; plain
        numpy arrays and an int (pickles cheaply; 224 bytes per node plus 12 per boundary
        edge: about 220 bytes per face with the default leaf size of 4).
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.intp)
    if vertices.shape[0] >= 2**31:
        raise ValueError(f"vertices: at most 2**31 - 1 rows supported, got {vertices.shape[0]}")
    flat = _flat(tree)
    arrays = (flat.node_left, flat.node_right, flat.node_start, flat.node_count, flat.order)
    *moments, max_depth = winding_precompute(vertices, faces, *arrays)
    boundaries = winding_boundaries(faces, vertices.shape[0], *arrays)
    return WindingData(_pack_far_field(*moments), max_depth, *boundaries)


def _cap_limit(beta):
    return np.iinfo(np.intp).max if math.isinf(beta) else _APPROXIMATE_CAP_LIMIT


def evaluate_winding(points, vertices, faces, tree, data, beta=2.0, return_bound=False,
                     expansion=3, cap_limit=None):
    """Generalized winding numbers of a triangle mesh at many points.

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (m, 3) intp
    tree : geom.AABBTree, geom._kernels.tree.FlatTree or None
        The tree ``data`` was built from.
    data : geom._kernels.tree.WindingData or None
        The output of :func:`build_winding_data`.
    beta : float or None
        Accuracy parameter (Barill et al. 2018 use 2): clusters farther than
        ``beta`` times their radius are replaced by their far-field expansion. Must
        be > 1. None or inf: exact (every cluster by its cap or its faces; with
        ``tree`` None, brute force over every face).
    return_bound : bool
        Also return the per-point bound on the far-field error.
    expansion : int
        Terms of the far-field expansion: 3 (default) dipole, first- and second-moment
        terms; 2 the first two; 1 the dipole alone.
    cap_limit : int or None
        Largest cap (boundary edges) evaluated in place of a node's faces; None: no
        limit when exact, 0 (pure Barill et al.; caps make the approximate mode more
        accurate but several times slower) otherwise.

    Returns
    -------
    winding : (n,) float64
    bound : (n,) float64, only if ``return_bound``
        ``|winding - exact| <= bound`` up to floating-point rounding (0 when exact).

    Raises
    ------
    ValueError
        If ``beta`` is not None, inf or a number greater than 1, or ``expansion`` is not
        1, 2 or 3.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.intp)
    if beta is None:
        beta = math.inf
    beta = float(beta)
    if not beta > 1.0:
        raise ValueError(f"beta must be greater than 1 (or None/inf for exact), got {beta}")
    if expansion not in (1, 2, 3):
        raise ValueError(f"expansion must be 1, 2 or 3, got {expansion!r}")
    if (tree is None) != (data is None):
        raise ValueError("tree and data go together: pass both, or neither for brute force")
    if tree is None:
        if not math.isinf(beta):
            raise ValueError("tree and data are needed unless beta is None or inf")
        winding = winding_numbers_exact(points, vertices, faces)
        bound = np.zeros(points.shape[0])
    else:
        if cap_limit is None:
            cap_limit = _cap_limit(beta)
        winding, bound = winding_numbers(points, vertices, faces, _flat(tree),
                                         WindingData(*data), beta,
                                         int(expansion), int(cap_limit))
    if return_bound:
        return winding, bound
    return winding


def winding_at_least(points, vertices, faces, tree, data, threshold=0.5, beta=4.0):
    """Whether the winding number reaches ``threshold``, decided as if it were exact.

    A first hierarchical pass at ``beta`` with its certified bound decides every point
    whose value is farther than the bound from ``threshold``; the rest are evaluated
    exactly (``beta=None``, patch caps). The answer is the exact mode's, at a fraction of
    its cost.

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (m, 3) intp
    tree, data
        As for :func:`evaluate_winding` (both required).
    threshold : float
        Usually 1/2 (inside of an open or non-manifold mesh, Jacobson et al. 2013).
    beta : float
        Accuracy of the first pass. Measured on the open Stanford bunny (16k faces,
        points in its enlarged box): beta = 2 decides no point (its bound is that
        pessimistic), 3 decides 61%, 4 decides 99.9% and is the fastest overall
        (1.8x the exact mode alone), 8 decides 99.996% but is slower.

    Returns
    -------
    (n,) bool
        ``winding >= threshold`` (to the rounding of the exact mode, about 1e-13: a
        point on a flat part of a surface, where the value is 1/2 up to rounding, may
        go either way).
    """
    winding, bound = evaluate_winding(points, vertices, faces, tree, data, beta=beta,
                                      return_bound=True)
    unsure = np.abs(winding - threshold) <= bound + 1e-12
    if unsure.any():
        winding[unsure] = evaluate_winding(np.ascontiguousarray(points[unsure]), vertices,
                                           faces, tree, data, beta=None)
    return winding >= threshold
