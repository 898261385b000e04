"""Brute-force twins of the mesh queries, used only by tests.

Every function here looks at every triangle, uses no tree and a different algorithm from the
kernels it checks, in plain NumPy (or exact rationals):

- :func:`closest_point_triangles`: Ericson's Voronoi-region method (Real-Time Collision
  Detection, 2005, section 5.1.5), vectorised over triangles, instead of the kernels'
  barycentric least-squares clipping.
- :func:`segment_hits_float`: Moller & Trumbore 1997 ("Fast, minimum storage ray-triangle
  intersection") in floating point: right away from edges and grazing angles only.
- :func:`segment_triangle_exact`: the same segment-triangle intersection in exact rational
  arithmetic (``fractions.Fraction``) by Cramer's rule on the floats as given.
- :func:`winding_numbers`: the generalized winding number as a plain sum of solid angles
  (Van Oosterom & Strackee 1983), and :func:`contains_by_winding` its parity for closed
  meshes (exact for points not within rounding of the surface).
"""

from fractions import Fraction

import numpy as np

__all__ = [
    "closest_point_triangles",
    "closest_point_mesh",
    "segment_hits_float",
    "segment_triangle_exact",
    "first_hit_exact",
    "winding_numbers",
    "contains_by_winding",
]


def _closest_on_segments(p, a, b):
    # closest point of each segment [a, b] (k, 3) to p (k, 3); zero-length segments are points
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", p - a, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(denom > 0, t / np.where(denom > 0, denom, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return a + t[:, None] * ab


def closest_point_triangles(p, a, b, c):
    """Closest point of triangles ``abc`` to points ``p`` (all ``(k, 3)`` float64), row-wise.

    Ericson, Real-Time Collision Detection (2005), 5.1.5 ``ClosestPtPointTriangle``: test the
    vertex regions, then the edge regions, else project onto the face. Triangles with zero
    area (where the face-region denominator vanishes) fall back to the nearest of their three
    edge segments.

    Returns
    -------
    (k, 3) float64
    """
    p, a, b, c = (np.asarray(x, dtype=np.float64) for x in (p, a, b, c))
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    out = np.empty_like(p)
    done = np.zeros(p.shape[0], dtype=bool)

    def assign(mask, value):
        mask = mask & ~done
        out[mask] = value[mask] if value.ndim == 2 else value
        done[mask] = True

    with np.errstate(invalid="ignore", divide="ignore"):
        assign((d1 <= 0) & (d2 <= 0), a)  # vertex region A
        assign((d3 >= 0) & (d4 <= d3), b)  # vertex region B
        assign((d6 >= 0) & (d5 <= d6), c)  # vertex region C
        v = d1 / (d1 - d3)
        assign((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + v[:, None] * ab)  # edge AB
        w = d2 / (d2 - d6)
        assign((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + w[:, None] * ac)  # edge AC
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        assign((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + w[:, None] * (c - b))  # edge BC
        denom = va + vb + vc
        face = ~done & (denom != 0)
        scale = 1.0 / np.where(face, denom, 1.0)
        q = a + (vb * scale)[:, None] * ab + (vc * scale)[:, None] * ac
        assign(face, q)
    rest = ~done | ~np.all(np.isfinite(out), axis=1)
    if rest.any():
        # degenerate triangle: nearest of its edge segments
        pr, ar, br, cr = p[rest], a[rest], b[rest], c[rest]
        candidates = np.stack([_closest_on_segments(pr, ar, br), _closest_on_segments(pr, br, cr),
                               _closest_on_segments(pr, cr, ar)])
        d = np.sum((candidates - pr[None]) ** 2, axis=2)
        out[rest] = candidates[np.argmin(d, axis=0), np.arange(pr.shape[0])]
    return out


def closest_point_mesh(points, vertices, faces, chunk=2_000_000):
    """Brute-force closest point over every face.

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (m, 3) int

    Returns
    -------
    q : (n, 3) float64
    distance : (n,) float64
    face : (n,) intp
        Nearest face (the first among exact ties).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    m = tri.shape[0]
    n = points.shape[0]
    q_out = np.empty((n, 3))
    d_out = np.empty(n)
    f_out = np.empty(n, dtype=np.intp)
    rows = max(1, chunk // max(m, 1))
    for start in range(0, n, rows):
        p = points[start:start + rows]
        k = p.shape[0]
        pp = np.repeat(p, m, axis=0)
        q = closest_point_triangles(pp, np.tile(tri[:, 0], (k, 1)), np.tile(tri[:, 1], (k, 1)),
                                    np.tile(tri[:, 2], (k, 1)))
        d2 = np.sum((q - pp) ** 2, axis=1).reshape(k, m)
        best = np.argmin(d2, axis=1)
        q_out[start:start + k] = q.reshape(k, m, 3)[np.arange(k), best]
        d_out[start:start + k] = np.sqrt(d2[np.arange(k), best])
        f_out[start:start + k] = best
    return q_out, d_out, f_out


def segment_hits_float(starts, ends, vertices, faces):
    """First hit along each segment by Moller-Trumbore over every face (floating point).

    Returns
    -------
    hit : (n,) bool
    t : (n,) float64 (inf on a miss)
    face : (n,) intp (-1 on a miss)
    """
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = starts.shape[0]
    t_out = np.full(n, np.inf)
    f_out = np.full(n, -1, dtype=np.intp)
    for i in range(n):
        d = ends[i] - starts[i]
        pvec = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = det != 0
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tvec = starts[i] - a
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, e1)
        v = (qvec @ d) * inv
        t = np.einsum("ij,ij->i", e2, qvec) * inv
        good = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
        if good.any():
            j = np.flatnonzero(good)[np.argmin(t[good])]
            t_out[i], f_out[i] = t[j], j
    return np.isfinite(t_out), t_out, f_out


def _det3(u, v, w):
    return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))


def segment_triangle_exact(s, e, a, b, c):
    """Exact first parameter where segment ``s -> e`` meets closed triangle ``abc``.

    Exact rational arithmetic on the given floats: solve ``s + t (e - s) = a + u (b - a) +
    v (c - a)`` by Cramer's rule. A segment parallel to the face's plane (including one lying
    in it) does not hit. Returns a ``Fraction`` t in [0, 1], or None.
    """
    s, e, a, b, c = ([Fraction(float(x)) for x in point] for point in (s, e, a, b, c))
    d = [e[k] - s[k] for k in range(3)]
    e1 = [b[k] - a[k] for k in range(3)]
    e2 = [c[k] - a[k] for k in range(3)]
    r = [s[k] - a[k] for k in range(3)]
    # [e1 e2 -d] (u, v, t) = r
    nd = [-x for x in d]
    det = _det3(e1, e2, nd)
    if det == 0:
        return None
    u = _det3(r, e2, nd) / det
    v = _det3(e1, r, nd) / det
    t = _det3(e1, e2, r) / det
    if u >= 0 and v >= 0 and u + v <= 1 and 0 <= t <= 1:
        return t
    return None


def first_hit_exact(s, e, vertices, faces):
    """Exact smallest t over every face (``Fraction``) and the first face attaining it.

    Returns ``(None, -1)`` on a miss.
    """
    best, best_face = None, -1
    for f, (i, j, k) in enumerate(np.asarray(faces)):
        t = segment_triangle_exact(s, e, vertices[i], vertices[j], vertices[k])
        if t is not None and (best is None or t < best):
            best, best_face = t, f
    return best, best_face


def winding_numbers(points, vertices, faces):
    """Generalized winding number by a plain sum of solid angles over every face.

    ``Omega = 2 atan2(det[a, b, c], |a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)``
    (Van Oosterom & Strackee 1983), summed and divided by ``4 pi``.

    Returns
    -------
    (n,) float64
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    out = np.empty(points.shape[0])
    for i, p in enumerate(points):
        a, b, c = tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
               + np.einsum("ij,ij->i", b, c) * la)
        out[i] = np.sum(2.0 * np.arctan2(det, den)) / (4.0 * np.pi)
    return out


def contains_by_winding(points, vertices, faces):
    """Inside test of a closed mesh by the parity of its rounded winding number.

    Right for points farther from the surface than rounding (the winding number of a closed
    surface is an integer off the surface). Returns ``(n,)`` bool.
    """
    w = winding_numbers(points, vertices, faces)
    return np.abs(np.rint(w)).astype(np.int64) % 2 == 1
