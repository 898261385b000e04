"""Exact and brute-force answers to geom's queries, independent of geom's fast code.

Slow by design: every function here looks at every triangle (pruned only by exact
comparisons), uses no tree, and decides inside/outside, hits and ties in exact rational
arithmetic (:class:`fractions.Fraction`) on the floats as given. Use them on small meshes
and a few hundred queries, to test fast code (geom's own, trimesh, Open3D, yours).

What each oracle decides exactly, and where it rounds:

- :func:`contains`: exact for closed meshes (ray parity with symbolic tie-breaking),
  heightfields and every primitive (the inequality in rationals); for open meshes the
  generalized winding number ``>= 1/2`` in floating point (a point within rounding of
  ``w = 1/2`` may go either way).
- :func:`closest_point` and :func:`signed_distance`: the distance is computed in floating
  point (Ericson's Voronoi-region method for triangles, closed forms for primitives), so it
  is right to rounding; the sign is the exact :func:`contains`, and 0 exactly on the surface.
- :func:`first_hit`, :func:`segment_crossings`: which faces a segment meets and its
  parameter ``t`` are exact (``Fraction``) for meshes and axis-aligned or rotated boxes; a
  sphere's hit is decided exactly and its ``t`` rounded.

Algorithms (each different from the kernels it checks):

- :func:`closest_point_triangles`: Ericson's Voronoi-region method (Real-Time Collision
  Detection, 2005, section 5.1.5), vectorised over triangles, instead of the kernels'
  barycentric least-squares clipping.
- :func:`segment_hits_float`: Moller & Trumbore 1997 ("Fast, minimum storage ray-triangle
  intersection") in floating point: right away from edges and grazing angles only.
- :func:`segment_triangle_exact`: segment-triangle intersection in exact rational
  arithmetic by Cramer's rule.
- :func:`contains_by_parity`: a ray along +x from the point perturbed symbolically to
  ``p + (0, eps, eps**2)`` (Edelsbrunner & Muecke's Simulation of Simplicity applied to the
  ray), so a ray through an edge or a vertex is counted by exactly one of its faces.
- :func:`winding_numbers`: the generalized winding number as a plain sum of solid angles
  (Van Oosterom & Strackee 1983), and :func:`contains_by_winding` its parity.
- :func:`orient3d`, :func:`orient2d`: a floating-point filter with Shewchuk's a priori error
  bound (1997, "Adaptive precision floating-point arithmetic", ``o3derrboundA`` and
  ``ccwerrboundA`` with a safety factor of two) and ``Fraction`` wherever it cannot decide.
"""

from fractions import Fraction

import numpy as np

__all__ = [
    "orient2d",
    "orient3d",
    "contains",
    "contains_ambiguous",
    "contains_by_parity",
    "contains_by_winding",
    "winding_numbers",
    "closest_point",
    "signed_distance",
    "first_hit",
    "segment_crossings",
    "closest_point_triangles",
    "closest_point_mesh",
    "segment_hits_float",
    "segment_triangle_exact",
    "first_hit_exact",
    "point_on_triangle_exact",
    "box_first_hit_exact",
    "heightfield_height_exact",
    "heightfield_contains_exact",
    "supported",
]

_EPS = 2.0**-53
_TINY = 2.0**-900  # below this, products may underflow and the filter's bound is void


# ---------------------------------------------------------------------------------------
# exact predicates: float filter, Fraction fallback


def _fractions(rows):
    return [[Fraction(float(x)) for x in row] for row in rows]


def _exact_orient3d(a, b, c, d):
    ad = [a[k] - d[k] for k in range(3)]
    bd = [b[k] - d[k] for k in range(3)]
    cd = [c[k] - d[k] for k in range(3)]
    return _det3(ad, bd, cd)


def orient3d(a, b, c, d):
    """Exact sign of ``det[a - d, b - d, c - d]`` (Shewchuk's orient3d convention).

    Parameters
    ----------
    a, b, c, d : (n, 3) or (3,) array_like of float64
        Broadcast against each other.

    Returns
    -------
    (n,) int8 in {-1, 0, 1}
    """
    a, b, c, d = np.broadcast_arrays(*(np.atleast_2d(np.asarray(x, np.float64)) for x in
                                       (a, b, c, d)))
    ad, bd, cd = a - d, b - d, c - d
    m1 = bd[:, 1] * cd[:, 2]
    m2 = bd[:, 2] * cd[:, 1]
    m3 = cd[:, 1] * ad[:, 2]
    m4 = cd[:, 2] * ad[:, 1]
    m5 = ad[:, 1] * bd[:, 2]
    m6 = ad[:, 2] * bd[:, 1]
    with np.errstate(over="ignore", invalid="ignore"):
        det = ad[:, 0] * (m1 - m2) + bd[:, 0] * (m3 - m4) + cd[:, 0] * (m5 - m6)
        permanent = (np.abs(ad[:, 0]) * (np.abs(m1) + np.abs(m2))
                     + np.abs(bd[:, 0]) * (np.abs(m3) + np.abs(m4))
                     + np.abs(cd[:, 0]) * (np.abs(m5) + np.abs(m6)))
        bound = 2 * (7 + 56 * _EPS) * _EPS * permanent
        sure = np.isfinite(permanent) & (np.abs(det) > bound) & (np.abs(det) > _TINY)
    out = np.where(sure, np.sign(det), 0).astype(np.int8)
    for i in np.flatnonzero(~sure):
        value = _exact_orient3d(*_fractions((a[i], b[i], c[i], d[i])))
        out[i] = (value > 0) - (value < 0)
    return out


def orient2d(a, b, c):
    """Exact sign of ``det[a - c, b - c]`` for 2D points: +1 when a, b, c turn left.

    Parameters
    ----------
    a, b, c : (n, 2) or (2,) array_like of float64

    Returns
    -------
    (n,) int8 in {-1, 0, 1}
    """
    a, b, c = np.broadcast_arrays(*(np.atleast_2d(np.asarray(x, np.float64)) for x in (a, b, c)))
    left = (a[:, 0] - c[:, 0]) * (b[:, 1] - c[:, 1])
    right = (a[:, 1] - c[:, 1]) * (b[:, 0] - c[:, 0])
    with np.errstate(over="ignore", invalid="ignore"):
        det = left - right
        bound = 2 * (3 + 16 * _EPS) * _EPS * (np.abs(left) + np.abs(right))
        sure = np.isfinite(bound) & (np.abs(det) > bound) & (np.abs(det) > _TINY)
    out = np.where(sure, np.sign(det), 0).astype(np.int8)
    for i in np.flatnonzero(~sure):
        (ax, ay), (bx, by), (cx, cy) = _fractions((a[i], b[i], c[i]))
        value = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
        out[i] = (value > 0) - (value < 0)
    return out


def _det3(u, v, w):
    return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))


def _sub(u, v):
    return [u[i] - v[i] for i in range(3)]


def _cross(u, v):
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _dot(u, v):
    return sum(u[i] * v[i] for i in range(3))


def point_on_triangle_exact(p, a, b, c):
    """True when ``p`` lies on the closed triangle ``abc``, in exact rationals.

    A triangle of zero area is its edges (a segment or a point).
    """
    p, a, b, c = _fractions((p, a, b, c))
    n = _cross(_sub(b, a), _sub(c, a))
    if any(n):
        return _dot(n, _sub(p, a)) == 0 and all(
            _dot(_cross(_sub(y, x), _sub(p, x)), n) >= 0 for x, y in ((a, b), (b, c), (c, a)))
    return any(
        not any(_cross(_sub(y, x), _sub(p, x)))
        and all(min(x[i], y[i]) <= p[i] <= max(x[i], y[i]) for i in range(3))
        for x, y in ((a, b), (b, c), (c, a)))


# ---------------------------------------------------------------------------------------
# meshes: inside


def _mesh_arrays(vertices, faces):
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.intp)
    return vertices, faces, vertices[faces]


def _on_surface(p, tri):
    """p lies on one of the triangles ``tri (m, 3, 3)``, exactly."""
    box = np.all((tri.min(axis=1) <= p) & (p <= tri.max(axis=1)), axis=1)
    candidates = np.flatnonzero(box)
    if candidates.size == 0:
        return False
    t = tri[candidates]
    on_plane = orient3d(t[:, 0], t[:, 1], t[:, 2], p) == 0
    return any(point_on_triangle_exact(p, *t[j]) for j in np.flatnonzero(on_plane))


def _perturbed_side(u, v, q):
    # orient2d(u, v, q + (eps, eps**2)) in the (y, z) plane, the leading nonzero term of
    # exact + eps (u_z - v_z) + eps**2 (v_y - u_y)
    side = orient2d(u, v, q).astype(np.int64)
    side = np.where(side != 0, side, np.sign(u[:, 1] - v[:, 1]).astype(np.int64))
    return np.where(side != 0, side, np.sign(v[:, 0] - u[:, 0]).astype(np.int64))


def contains_by_parity(points, vertices, faces):
    """Exact inside test of a closed mesh by the parity of crossings of a symbolic ray.

    The ray goes along +x from each point; ties (the ray through an edge or a vertex) are
    broken by moving the point symbolically to ``p + (0, eps, eps**2)``, so a crossing at a
    shared edge or vertex is counted by exactly one face. A point on the surface (exactly, in
    rationals) is not inside. Slow: a Python loop over the points.

    Parameters
    ----------
    points : (n, 3) array_like of float64
    vertices : (v, 3) array_like of float64
    faces : (m, 3) array_like of int
        A closed, consistently oriented mesh (otherwise the parity depends on the ray).

    Returns
    -------
    (n,) bool
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    _, _, tri = _mesh_arrays(vertices, faces)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    out = np.zeros(points.shape[0], dtype=bool)
    for i, p in enumerate(points):
        if _on_surface(p, tri):
            continue
        # the perturbed ray can only meet faces whose (y, z) box holds p and that reach x > p_x
        near = np.flatnonzero((lo[:, 1] <= p[1]) & (p[1] <= hi[:, 1]) & (lo[:, 2] <= p[2])
                              & (p[2] <= hi[:, 2]) & (hi[:, 0] > p[0]))
        if near.size == 0:
            continue
        t = tri[near]
        yz = t[:, :, 1:]
        q = p[1:]
        sides = np.stack([_perturbed_side(yz[:, k], yz[:, (k + 1) % 3], q) for k in range(3)])
        inside = np.all(sides == sides[0], axis=0) & (sides[0] != 0)
        if not inside.any():
            continue
        t = t[inside]
        # the ray meets the plane at x > p_x exactly when orient3d(a, b, c, p) has the sign of
        # the face normal's x component (the projected triangle's orientation, sides[0])
        side = orient3d(t[:, 0], t[:, 1], t[:, 2], p)
        out[i] = np.count_nonzero(side == sides[0][inside]) % 2 == 1
    return out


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


# ---------------------------------------------------------------------------------------
# meshes: distance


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


# ---------------------------------------------------------------------------------------
# meshes: segments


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


def segment_triangle_exact(s, e, a, b, c):
    """Exact parameter where segment ``s -> e`` meets the closed triangle ``abc``.

    Exact rational arithmetic on the given floats: solve ``s + t (e - s) = a + u (b - a) +
    v (c - a)`` by Cramer's rule. A segment parallel to the face's plane (including one lying
    in it) does not hit; a zero-length segment hits at t = 0 where its point lies on the
    closed triangle. Returns a ``Fraction`` t in [0, 1], or None.
    """
    if np.array_equal(s, e):
        return Fraction(0) if point_on_triangle_exact(s, a, b, c) else None
    s, e, a, b, c = _fractions((s, e, a, b, c))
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


def _segment_candidates(s, e, tri):
    """Faces the segment can meet: box overlap and exact orientation signs (never a false miss)."""
    lo, hi = np.minimum(s, e), np.maximum(s, e)
    near = np.flatnonzero(np.all((tri.min(axis=1) <= hi) & (lo <= tri.max(axis=1)), axis=1))
    if near.size == 0 or np.array_equal(s, e):
        return near
    t = tri[near]
    os_ = orient3d(t[:, 0], t[:, 1], t[:, 2], s)
    oe = orient3d(t[:, 0], t[:, 1], t[:, 2], e)
    keep = os_ * oe <= 0
    keep &= (os_ != 0) | (oe != 0)  # a segment in the face's plane does not hit it
    near, t = near[keep], t[keep]
    edges = np.stack([orient3d(s, e, t[:, k], t[:, (k + 1) % 3]) for k in range(3)])
    mixed = np.any(edges > 0, axis=0) & np.any(edges < 0, axis=0)
    return near[~mixed]


def _hits_along(s, e, tri):
    found = []
    for f in _segment_candidates(s, e, tri):
        t = segment_triangle_exact(s, e, *tri[f])
        if t is not None:
            found.append((t, int(f)))
    return sorted(found)


def first_hit_exact(s, e, vertices, faces):
    """Exact smallest t over every face (``Fraction``) and the first face attaining it.

    Returns ``(None, -1)`` on a miss.
    """
    _, _, tri = _mesh_arrays(vertices, faces)
    found = _hits_along(np.asarray(s, np.float64), np.asarray(e, np.float64), tri)
    return found[0] if found else (None, -1)


def _rational(x):
    return x if isinstance(x, Fraction) else Fraction(float(x))


def box_first_hit_exact(start, end, half):
    """First crossing of the box ``|x_k| <= half_k`` (centred at 0), in exact rationals.

    ``start``, ``end``, ``half``: three floats or ``Fraction`` each (the box's own frame).

    The line is clipped by each slab exactly; a start inside the box gives the exit, a start
    on the surface t = 0 (unless the segment lies in a face's plane and stays on it: the
    contract's sliding case). Returns a ``Fraction`` t in [0, 1] or None.
    """
    s = [_rational(x) for x in start]
    d = [_rational(e) - x for x, e in zip(s, end, strict=True)]
    h = [_rational(x) for x in half]
    low, high = None, None
    for k in range(3):
        if d[k] == 0:
            if abs(s[k]) > h[k]:
                return None
            continue
        a, b = (-h[k] - s[k]) / d[k], (h[k] - s[k]) / d[k]
        a, b = min(a, b), max(a, b)
        low = a if low is None else max(low, a)
        high = b if high is None else min(high, b)
    inside = all(abs(s[k]) < h[k] for k in range(3))
    on_surface = not inside and all(abs(s[k]) <= h[k] for k in range(3))
    if low is None:  # zero-length segment
        return Fraction(0) if on_surface else None
    if on_surface:
        # sliding within a face's plane: the start lies on faces whose axes all keep d_k = 0
        faces_on = [k for k in range(3) if abs(s[k]) == h[k]]
        if all(d[k] == 0 for k in faces_on) and low < high and low <= 0 <= high:
            # it slides along; it hits where it leaves the faces it slides in (or never)
            return high if high <= 1 else None
        return Fraction(0)
    if low > high:
        return None
    if inside:
        return high if high <= 1 else None
    return low if 0 <= low <= 1 else None


# ---------------------------------------------------------------------------------------
# heightfields


def heightfield_height_exact(field, x, z):
    """Height of a heightfield's triangulated surface over (x, z) in rationals, None off it."""
    xs, zs, ys = field.xs, field.zs, field.ys
    x, z = Fraction(float(x)), Fraction(float(z))
    if not (xs[0] <= x <= xs[-1] and zs[0] <= z <= zs[-1]):
        return None
    i = min(int(np.searchsorted(xs, float(x), side="right")) - 1, len(xs) - 2)
    k = min(int(np.searchsorted(zs, float(z), side="right")) - 1, len(zs) - 2)
    i, k = max(i, 0), max(k, 0)
    while Fraction(xs[i]) > x:
        i -= 1
    while Fraction(xs[i + 1]) < x:
        i += 1
    while Fraction(zs[k]) > z:
        k -= 1
    while Fraction(zs[k + 1]) < z:
        k += 1
    fx = (x - Fraction(xs[i])) / (Fraction(xs[i + 1]) - Fraction(xs[i]))
    fz = (z - Fraction(zs[k])) / (Fraction(zs[k + 1]) - Fraction(zs[k]))
    y00, y11 = Fraction(ys[i, k]), Fraction(ys[i + 1, k + 1])
    if fx >= fz:
        y10 = Fraction(ys[i + 1, k])
        return y00 + fx * (y10 - y00) + fz * (y11 - y10)
    y01 = Fraction(ys[i, k + 1])
    return y00 + fz * (y01 - y00) + fx * (y11 - y01)


def heightfield_contains_exact(field, points, walls=True):
    """Strictly below the surface over the footprint (exact); ``(n,)`` bool.

    Parameters
    ----------
    field : geom.Heightfield
    points : (n, 3) array_like of float64
    walls : bool
        True (the default, as :class:`geom.Heightfield` documents it): the footprint's
        border carries vertical walls that are surface, so only the open footprint holds
        inside points. False: the footprint is closed (a point over its border, below the
        surface, is inside), for heightfield codes without walls.
    """
    xs, zs = field.xs, field.zs
    out = []
    for x, y, z in np.asarray(points, dtype=np.float64).reshape(-1, 3):
        interior = not walls or (xs[0] < x < xs[-1] and zs[0] < z < zs[-1])
        h = heightfield_height_exact(field, x, z) if interior else None
        out.append(h is not None and Fraction(float(y)) < h)
    return np.array(out, dtype=bool)


# ---------------------------------------------------------------------------------------
# primitives in rationals


def _primitive_contains(shape, p):
    """Exact strict inside test of one point for the analytic primitives."""
    import geom

    x = [Fraction(float(v)) for v in p]
    if isinstance(shape, geom.Sphere):
        c = [Fraction(float(v)) for v in shape.center]
        return _dot(_sub(x, c), _sub(x, c)) < Fraction(shape.radius) ** 2
    if isinstance(shape, geom.Plane):
        q = [Fraction(float(v)) for v in shape.point]
        n = [Fraction(float(v)) for v in shape.unit_normal]
        return _dot(_sub(x, q), n) < 0
    if isinstance(shape, geom.Box):
        c = [Fraction(float(v)) for v in shape.center]
        r = [[Fraction(float(v)) for v in row] for row in shape.rotation]
        local = [sum(r[i][k] * (x[i] - c[i]) for i in range(3)) for k in range(3)]
        return all(abs(local[k]) < Fraction(float(shape.half_extents[k])) for k in range(3))
    a = [Fraction(float(v)) for v in shape.start]
    d = _sub([Fraction(float(v)) for v in shape.end], a)
    r2 = Fraction(float(shape.radius)) ** 2
    w = _sub(x, a)
    length2, along = _dot(d, d), _dot(w, d)
    if isinstance(shape, geom.Cylinder):
        if not 0 < along < length2:
            return False
        # radial^2 = |w|^2 - along^2 / |d|^2
        return (_dot(w, w) - r2) * length2 < along * along
    t = min(max(along / length2, Fraction(0)), Fraction(1))  # capsule
    q = [w[k] - t * d[k] for k in range(3)]
    return _dot(q, q) < r2


def _primitive_closest(shape, points):
    """Closed-form closest points and unsigned distances (float64) for the primitives."""
    import geom

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if isinstance(shape, geom.Sphere):
        v = p - shape.center
        r = np.linalg.norm(v, axis=1)
        u = np.where(r[:, None] > 0, v / np.where(r > 0, r, 1.0)[:, None], [1.0, 0.0, 0.0])
        return shape.center + shape.radius * u, np.abs(r - shape.radius)
    if isinstance(shape, geom.Plane):
        n = shape.unit_normal
        h = (p - shape.point) @ n
        return p - h[:, None] * n, np.abs(h)
    if isinstance(shape, geom.Box):
        local = (p - shape.center) @ shape.rotation
        half = shape.half_extents
        q = np.clip(local, -half, half)
        inside = np.all(np.abs(local) <= half, axis=1)
        # inside: push to the nearest face (the first axis among ties)
        gap = half - np.abs(local)
        k = np.argmin(gap, axis=1)
        rows = np.flatnonzero(inside)
        q[rows, k[rows]] = np.copysign(half[k[rows]], local[rows, k[rows]])
        world = shape.center + q @ shape.rotation.T
        return world, np.linalg.norm(world - p, axis=1)
    if isinstance(shape, geom.Capsule):
        a, d = shape.start, shape.end - shape.start
        t = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
        axis = a + t[:, None] * d
        q, dist = _primitive_closest(geom.Sphere([0.0, 0.0, 0.0], shape.radius), p - axis)
        return axis + q, dist
    raise NotImplementedError(f"no closest-point oracle for {type(shape).__name__}")


# ---------------------------------------------------------------------------------------
# dispatch on the shape


def supported(shape):
    """The query names this module answers for ``shape``: a tuple of str."""
    import geom

    if isinstance(shape, geom.TriangleMesh):
        return ("contains", "signed_distance", "distance", "closest_point", "first_hit",
                "segment_crossings")
    if isinstance(shape, geom.Heightfield):
        return ("contains",)
    if isinstance(shape, (geom.Sphere, geom.Box)):
        return ("contains", "signed_distance", "distance", "closest_point", "first_hit")
    if isinstance(shape, (geom.Plane, geom.Capsule)):
        return ("contains", "signed_distance", "distance", "closest_point")
    if isinstance(shape, geom.Cylinder):
        return ("contains",)
    return ()


def _require(shape, query):
    if query not in supported(shape):
        raise ValueError(f"query {query!r} has no oracle for {type(shape).__name__} "
                         f"(supported: {', '.join(supported(shape)) or 'none'})")


def contains(shape, points):
    """Exact ``shape.contains(points)``: strictly inside the solid.

    Parameters
    ----------
    shape : geom.TriangleMesh, geom.Heightfield or an analytic primitive
    points : (n, 3) array_like of float64

    Returns
    -------
    (n,) bool
        Closed meshes: :func:`contains_by_parity`; open meshes: the winding number
        ``>= 1/2`` (floating point) off the surface, False exactly on it; heightfields and
        primitives: the defining inequality in exact rationals. :func:`contains_ambiguous`
        marks the points where an open mesh's answer is a convention, not a fact.
    """
    import geom

    _require(shape, "contains")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if isinstance(shape, geom.TriangleMesh):
        if shape.is_closed:
            return contains_by_parity(points, shape.vertices, shape.faces)
        tri = shape.vertices[shape.faces]
        on = np.array([_on_surface(p, tri) for p in points], dtype=bool)
        return ~on & (winding_numbers(points, shape.vertices, shape.faces) >= 0.5)
    if isinstance(shape, geom.Heightfield):
        return heightfield_contains_exact(shape, points)
    return np.array([_primitive_contains(shape, p) for p in points], dtype=bool)


WINDING_MARGIN = 1e-9
"""Half-width of the band ``|w - 1/2| <= WINDING_MARGIN`` where :func:`contains_ambiguous`
calls an open mesh's inside test undecided (the floating-point sum of solid angles is far
more accurate than this on the small meshes the oracles are meant for)."""


def contains_ambiguous(shape, points):
    """Where ``contains`` is a matter of convention rather than of fact: ``(n,)`` bool.

    For an open mesh (or a soup), a point on the surface has winding number about 1/2 and
    geom's contract lets it go either way; so does a point within rounding of the surface
    (closer than ``64 eps`` times the mesh's largest coordinate, where the solid angle of the
    nearest face is not decided by floating point, in geom or here) and one whose winding
    number is within :data:`WINDING_MARGIN` of 1/2. Closed meshes, heightfields and
    primitives have an exact answer everywhere: all False. :func:`geom.testing.crosscheck`
    does not count disagreements at ambiguous points (it reports them in ``report.ignored``).
    """
    import geom

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not isinstance(shape, geom.TriangleMesh) or shape.is_closed:
        return np.zeros(points.shape[0], dtype=bool)
    tri = shape.vertices[shape.faces]
    on = np.array([_on_surface(p, tri) for p in points], dtype=bool)
    scale = max(float(np.max(np.abs(shape.vertices), initial=0.0)), 1.0)
    near = closest_point_mesh(points, shape.vertices, shape.faces)[1] <= 64 * _EPS * scale
    w = winding_numbers(points, shape.vertices, shape.faces)
    return on | near | (np.abs(w - 0.5) <= WINDING_MARGIN)


def closest_point(shape, points):
    """Closest point on the surface and the unsigned distance, by brute force or closed form.

    Returns
    -------
    point : (n, 3) float64
    distance : (n,) float64
    index : (n,) intp
        Nearest face of a mesh (the first among ties), -1 for primitives.
    """
    import geom

    _require(shape, "closest_point")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if isinstance(shape, geom.TriangleMesh):
        return closest_point_mesh(points, shape.vertices, shape.faces)
    q, d = _primitive_closest(shape, points)
    return q, d, np.full(points.shape[0], -1, dtype=np.intp)


def signed_distance(shape, points):
    """Signed distance, negative inside: the distance of :func:`closest_point` with the sign
    of the exact :func:`contains`; exactly 0 for points exactly on a mesh's surface.

    Returns
    -------
    (n,) float64
    """
    import geom

    _require(shape, "signed_distance")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = closest_point(shape, points)[1]
    if isinstance(shape, geom.TriangleMesh):
        tri = shape.vertices[shape.faces]
        d = np.where([_on_surface(p, tri) for p in points], 0.0, d)
    return np.where(contains(shape, points), -d, d)


def _sphere_first_hit(shape, s, e):
    # |s + t d - c|^2 = r^2: a t^2 + 2 b t + c0 = 0, decided in rationals, t rounded at the end
    c = [Fraction(float(v)) for v in shape.center]
    s_, e_ = _fractions((s, e))
    d, m = _sub(e_, s_), _sub(s_, c)
    a, b = _dot(d, d), _dot(m, d)
    c0 = _dot(m, m) - Fraction(float(shape.radius)) ** 2
    if c0 == 0:
        return Fraction(0)
    if a == 0:
        return None
    disc = b * b - a * c0
    if disc < 0:
        return None
    # roots (-b -+ sqrt(disc)) / a; compare them with 0 and 1 by squaring
    if c0 < 0:  # inside: the larger root, in (0, 1] when sqrt(disc) <= a + b
        return _root(b, disc, a, +1) if a + b >= 0 and disc <= (a + b) ** 2 else None
    # outside: the smaller root, in [0, 1] when b <= 0 (it is past 0) and sqrt(disc) >= -(a+b)
    if b > 0 or (a + b < 0 and disc < (a + b) ** 2):
        return None
    return _root(b, disc, a, -1)


def _root(b, disc, a, sign):
    root = (-float(b) + sign * float(disc) ** 0.5) / float(a)
    return Fraction(min(max(root, 0.0), 1.0))


def first_hit(shape, starts, ends):
    """The first crossing of each segment with the surface, exact where it decides.

    Parameters
    ----------
    shape : geom.TriangleMesh, geom.Sphere or geom.Box
    starts, ends : (n, 3) array_like of float64

    Returns
    -------
    t : list of n ``Fraction`` or None
        The exact smallest parameter (a sphere's rounded to float64), None on a miss.
    index : (n,) intp
        The first face attaining it for a mesh (-1 on a miss and for primitives).
    """
    import geom

    _require(shape, "first_hit")
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    index = np.full(starts.shape[0], -1, dtype=np.intp)
    ts = []
    if isinstance(shape, geom.TriangleMesh):
        tri = shape.vertices[shape.faces]
        for i, (s, e) in enumerate(zip(starts, ends, strict=True)):
            found = _hits_along(s, e, tri)
            ts.append(found[0][0] if found else None)
            index[i] = found[0][1] if found else -1
        return ts, index
    if isinstance(shape, geom.Sphere):
        return [_sphere_first_hit(shape, s, e) for s, e in zip(starts, ends, strict=True)], index
    # box: in its own frame, the frame change in rationals
    c = [Fraction(float(v)) for v in shape.center]
    r = _fractions(shape.rotation)

    def local(p):
        x = _sub([Fraction(float(v)) for v in p], c)
        return [sum(r[i][k] * x[i] for i in range(3)) for k in range(3)]

    return [box_first_hit_exact(local(s), local(e), shape.half_extents)
            for s, e in zip(starts, ends, strict=True)], index


def segment_crossings(shape, starts, ends):
    """Every point where each segment meets a mesh's surface, in order, exactly.

    Returns
    -------
    list of n lists of ``(t, faces)``
        ``t`` a ``Fraction`` in [0, 1], ``faces`` the tuple of every face met at that ``t``
        (several at an edge or a vertex), sorted by ``t``.
    """
    _require(shape, "segment_crossings")
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    tri = shape.vertices[shape.faces]
    out = []
    for s, e in zip(starts, ends, strict=True):
        groups = {}
        for t, f in _hits_along(s, e, tri):
            groups.setdefault(t, []).append(f)
        out.append([(t, tuple(groups[t])) for t in sorted(groups)])
    return out
