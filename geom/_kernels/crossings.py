"""Kernels of ``segment_crossings``: every crossing of segments with a triangle surface.

- ``pair_crossings(segment, face, starts, ends, vertices, faces, sign, t)``: for each
  (segment, face) pair of a conservative box search, the symbolic crossing sign of
  :func:`geom._kernels.triangle.segment_triangle_crossing` and its ``t``.
- ``alternating_order(offsets, t, entering, start_inside, order)``: the order of each
  segment's crossings in which entries and exits alternate, for closed surfaces.
"""

import math

import numpy as np

from geom._jit import njit
from geom._kernels.triangle import segment_triangle_crossing, segment_triangle_t

__all__ = ["pair_crossings", "alternating_order"]

# crossings whose rounded t differ by at most this (relative to 1, the segment's length in
# t) may be reordered to restore alternation: the t of a crossing is within about 2**-39 of
# the exact one (geom._kernels.triangle._ratio_t), so two exactly ordered crossings can
# appear swapped only if their rounded t are this close
_SWAP_SLACK = 2.0**-36


@njit
def _coplanar_t(s, e, a, b, c):
    """``t`` of a crossing of a segment lying in the plane of ``abc`` (decided symbolically):
    the middle of the part of the segment inside the closed triangle, computed in the
    projection that drops the normal's largest component (rounded; the segment is in the
    face there, so any t in that part is a point of the surface)."""
    n0 = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1])
    n1 = (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2])
    n2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    u, v = 0, 1
    if abs(n0) >= abs(n1) and abs(n0) >= abs(n2):
        u, v = 1, 2
    elif abs(n1) >= abs(n2):
        u, v = 0, 2
    lo, hi = 0.0, 1.0
    corners = (a, b, c)
    for k in range(3):
        p = corners[k]
        q = corners[(k + 1) % 3]
        r = corners[(k + 2) % 3]
        # side of x relative to the edge p -> q, scaled to be >= 0 on r's side
        ref = (q[u] - p[u]) * (r[v] - p[v]) - (q[v] - p[v]) * (r[u] - p[u])
        if ref == 0.0:
            continue
        f0 = ((q[u] - p[u]) * (s[v] - p[v]) - (q[v] - p[v]) * (s[u] - p[u])) * ref
        f1 = ((q[u] - p[u]) * (e[v] - p[v]) - (q[v] - p[v]) * (e[u] - p[u])) * ref
        if f0 < 0.0 and f1 < 0.0:
            continue  # rounding says outside; keep the interval (the decision was exact)
        if f0 < 0.0:
            lo = max(lo, f0 / (f0 - f1))
        elif f1 < 0.0:
            hi = min(hi, f0 / (f0 - f1))
    return 0.5 * (lo + hi)  # lo > hi only by rounding: then a t between the two


@njit
def pair_crossings(segment, face, starts, ends, vertices, faces, sign, t):
    """Symbolic crossings of (segment, face) pairs.

    Parameters
    ----------
    segment, face : (m,) intp
        The pairs.
    starts, ends : (n, 3) float64
    vertices : (v, 3) float64
    faces : (f, 3) intp
    sign : (m,) int8, out
        0: the perturbed segment misses the face; +1: it goes from the side the face normal
        ``(b - a) x (c - a)`` points to, to the other; -1 the other way. Zero-length
        segments never cross.
    t : (m,) float64, out
        Segment parameter of the crossing (``inf`` where ``sign`` is 0).
    """
    for k in range(segment.shape[0]):
        i = segment[k]
        f = face[k]
        s = starts[i]
        e = ends[i]
        sign[k] = 0
        t[k] = math.inf
        if s[0] == e[0] and s[1] == e[1] and s[2] == e[2]:
            continue
        ia = faces[f, 0]
        ib = faces[f, 1]
        ic = faces[f, 2]
        a = vertices[ia]
        b = vertices[ib]
        c = vertices[ic]
        crossing = segment_triangle_crossing(s, e, a, b, c, ia, ib, ic)
        if crossing == 0:
            continue
        sign[k] = crossing
        # the perturbed crossing is a limit of points of the closed triangle and segment, so
        # the unperturbed segment meets the closed triangle: the exact test gives its t
        # unless the segment lies in the triangle's plane
        value = segment_triangle_t(s[0], s[1], s[2], e[0], e[1], e[2], a[0], a[1], a[2],
                                   b[0], b[1], b[2], c[0], c[1], c[2])
        if not value <= 1.0:
            value = _coplanar_t(s, e, a, b, c)
        t[k] = value


@njit
def alternating_order(offsets, t, entering, start_inside, order):
    """Reorder each segment's crossings (sorted by rounded ``t``) so that entries and exits
    alternate, moving a crossing only past others within ``_SWAP_SLACK`` in ``t``.

    Parameters
    ----------
    offsets : (n + 1,) intp
    t : (m,) float64
        Sorted within each segment.
    entering : (m,) bool
    start_inside : (n,) bool
        Used only where the counts of entries and exits are equal and the first crossings
        (equal ``t``) disagree: whether the start lies inside.
    order : (m,) intp, out
        Positions into the input arrays, per segment in the alternating order.
    """
    for i in range(offsets.shape[0] - 1):
        lo = offsets[i]
        hi = offsets[i + 1]
        n_enter = 0
        for k in range(lo, hi):
            order[k] = k
            if entering[k]:
                n_enter += 1
        if hi == lo:
            continue
        n_exit = (hi - lo) - n_enter
        if n_enter > n_exit:
            inside = False
        elif n_exit > n_enter:
            inside = True
        else:
            mixed = False
            k = lo + 1
            while k < hi and t[k] == t[lo]:
                if entering[k] != entering[lo]:
                    mixed = True
                k += 1
            inside = start_inside[i] if mixed else not entering[lo]
        for k in range(lo, hi):
            want = not inside
            if entering[order[k]] != want:
                j = k + 1
                while j < hi and t[order[j]] <= t[order[k]] + _SWAP_SLACK:
                    if entering[order[j]] == want:
                        break
                    j += 1
                if j < hi and entering[order[j]] == want and \
                        t[order[j]] <= t[order[k]] + _SWAP_SLACK:
                    # move j to position k, keeping the others' order
                    moved = order[j]
                    for q in range(j, k, -1):
                        order[q] = order[q - 1]
                    order[k] = moved
            inside = entering[order[k]]


def crossing_arrays(m):
    """Zeroed output arrays for :func:`pair_crossings`."""
    return np.zeros(m, dtype=np.int8), np.full(m, np.inf)
