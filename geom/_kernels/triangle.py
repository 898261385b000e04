"""Point-triangle and segment-triangle kernels (scalar, for use inside other kernels).

- ``closest_point_triangle(p, a, b, c) -> (qx, qy, qz, u, v, w, d2)``
- ``segment_triangle_hit(s, e, a, b, c) -> (hit, t, u, v, w)``
- ``segment_triangle_t(s0, s1, s2, e0, e1, e2, a0, ..., c2) -> t`` (the same, scalars only)
- ``segment_triangle_crossing(s, e, a, b, c, ia, ib, ic) -> int``

All points are float64 arrays of shape (3,). Barycentric coordinates ``(u, v, w)`` weigh
``(a, b, c)``: ``q = u*a + v*b + w*c``. None of them allocates (the exact predicate fallback,
taken only for near-degenerate input, uses a small scratch buffer).

Symbolic indices: ``segment_triangle_crossing`` gives the segment's start the index
``START_INDEX = 2**62`` and its end ``END_INDEX = 2**62 + 1``, larger than any vertex index,
so in Simulation of Simplicity the end points move less than any vertex.
"""

import math

import numpy as np

from geom._jit import njit
from geom._kernels.predicates import (
    _ACCURATE,
    _O3D_ERRBOUND_A,
    _UNDERFLOW_SLACK,
    orient2d,
    orient3d,
    orient3d_accurate,
    orient3d_accurate_xyz,
    orient3d_sos,
    orient3d_xyz,
)

__all__ = [
    "closest_point_triangle",
    "closest_point_triangle_xyz",
    "closest_point_segment",
    "segment_triangle_hit",
    "segment_triangle_t",
    "point_on_segment",
    "point_on_triangle",
    "segment_triangle_crossing",
    "START_INDEX",
    "END_INDEX",
]

START_INDEX = 2**62
END_INDEX = 2**62 + 1

# Below this value of sin^2 of the triangle's sharpest-angle measure |n|^2 / (|e0|^2 |e1|^2),
# the plane solve is too ill-conditioned to trust alone and the edges are compared as well.
_WELL_CONDITIONED = 1e-8


@njit(inline="always")
def closest_point_segment(px, py, pz, xx, xy, xz, yx, yy, yz):
    """Closest point of the segment x-y to p: ``(t, qx, qy, qz, d2)``, q = x + t (y - x).

    ``t`` is clamped to [0, 1]; at the clamped ends ``q`` is exactly ``x`` or ``y``. A
    zero-length segment gives ``t = 0``.
    """
    dx = yx - xx
    dy = yy - xy
    dz = yz - xz
    length2 = dx * dx + dy * dy + dz * dz
    t = 0.0
    if length2 > 0.0:
        t = ((px - xx) * dx + (py - xy) * dy + (pz - xz) * dz) / length2
    if t <= 0.0:
        t = 0.0
        qx, qy, qz = xx, xy, xz
    elif t >= 1.0:
        t = 1.0
        qx, qy, qz = yx, yy, yz
    else:
        qx = xx + t * dx
        qy = xy + t * dy
        qz = xz + t * dz
    rx = px - qx
    ry = py - qy
    rz = pz - qz
    return t, qx, qy, qz, rx * rx + ry * ry + rz * rz


@njit
def closest_point_triangle(p, a, b, c):
    """Closest point of the closed triangle a, b, c to p.

    See :func:`closest_point_triangle_xyz` (the same on twelve scalars).
    """
    return closest_point_triangle_xyz(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2],
                                      c[0], c[1], c[2])


@njit(inline="always")
def closest_point_triangle_xyz(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of the closed triangle a, b, c to the point (px, py, pz).

    Scalars in and out, inlined where it is called: in the search loops of the mesh and
    heightfield this is about five times cheaper than passing row views (measured: 27 ns
    against 138 ns per triangle).

    Parameters
    ----------
    px, py, pz : float
    ax, ay, az, bx, by, bz, cx, cy, cz : float
        The corners a, b, c.

    Returns
    -------
    qx, qy, qz : float
        The closest point q.
    u, v, w : float
        Its barycentric coordinates (q = u a + v b + w c); exactly 0 on the sides the point
        was clipped to (u = 0 on edge bc, v = 0 on edge ca, w = 0 on edge ab).
    d2 : float
        ``|p - q|**2``.

    Notes
    -----
    Method: the barycentric coordinates (v, w) of p's projection onto the plane solve the
    2x2 least-squares normal equations ``[e0.e0 e0.e1; e0.e1 e1.e1] (v, w) = (e0.r, e1.r)``
    with e0 = b - a, e1 = c - a, r = p - a. They are solved by Cramer's rule, evaluating the
    determinant as ``|e0 x e1|**2`` and the numerators as ``(r x e1).n`` and ``(e0 x r).n``
    (Lagrange's identity), which avoids the cancellation of ``(e0.e0)(e1.e1) - (e0.e1)**2``.
    If the projection is inside the triangle it is the answer; otherwise the closest point
    lies on the boundary and is the best of the three clamped edge projections. A zero-area
    triangle (a segment or a point) goes straight to the edges, so nothing is ever NaN.

    For a sliver (``|e0 x e1|**2 < 1e-8 |e0|**2 |e1|**2``) the plane solve is
    ill-conditioned; its point is still inside the triangle up to rounding, and the edges are
    compared too. Every candidate is a point of the triangle, so the distance is never below
    the true one by more than rounding; for slivers thinner than about 1e-8 of their length
    it can exceed it by up to about 1e-8 of the triangle's size.
    Squared lengths are formed, so coordinates (and differences) must stay below about
    1e150 in magnitude.
    """
    e0x, e0y, e0z = bx - ax, by - ay, bz - az
    e1x, e1y, e1z = cx - ax, cy - ay, cz - az
    rx, ry, rz = px - ax, py - ay, pz - az
    nx = e0y * e1z - e0z * e1y
    ny = e0z * e1x - e0x * e1z
    nz = e0x * e1y - e0y * e1x
    nn = nx * nx + ny * ny + nz * nz

    best_d2 = math.inf
    bqx = bqy = bqz = 0.0
    bu = bv = bw = 0.0
    if nn > 0.0:
        # (r x e1) . n and (e0 x r) . n
        v = (
            (ry * e1z - rz * e1y) * nx + (rz * e1x - rx * e1z) * ny + (rx * e1y - ry * e1x) * nz
        ) / nn
        w = (
            (e0y * rz - e0z * ry) * nx + (e0z * rx - e0x * rz) * ny + (e0x * ry - e0y * rx) * nz
        ) / nn
        if v >= 0.0 and w >= 0.0 and v + w <= 1.0:
            u = max(1.0 - v - w, 0.0)
            bqx = ax + v * e0x + w * e1x
            bqy = ay + v * e0y + w * e1y
            bqz = az + v * e0z + w * e1z
            dx, dy, dz = px - bqx, py - bqy, pz - bqz
            best_d2 = dx * dx + dy * dy + dz * dz
            bu, bv, bw = u, v, w
            e0e0 = e0x * e0x + e0y * e0y + e0z * e0z
            e1e1 = e1x * e1x + e1y * e1y + e1z * e1z
            if nn >= _WELL_CONDITIONED * e0e0 * e1e1:
                return bqx, bqy, bqz, bu, bv, bw, best_d2

    # boundary: edges ab (w = 0), bc (u = 0), ca (v = 0)
    t, qx, qy, qz, d2 = closest_point_segment(px, py, pz, ax, ay, az, bx, by, bz)
    if d2 < best_d2:
        best_d2, bqx, bqy, bqz, bu, bv, bw = d2, qx, qy, qz, 1.0 - t, t, 0.0
    t, qx, qy, qz, d2 = closest_point_segment(px, py, pz, bx, by, bz, cx, cy, cz)
    if d2 < best_d2:
        best_d2, bqx, bqy, bqz, bu, bv, bw = d2, qx, qy, qz, 0.0, 1.0 - t, t
    t, qx, qy, qz, d2 = closest_point_segment(px, py, pz, cx, cy, cz, ax, ay, az)
    if d2 < best_d2:
        best_d2, bqx, bqy, bqz, bu, bv, bw = d2, qx, qy, qz, t, 0.0, 1.0 - t
    return bqx, bqy, bqz, bu, bv, bw, best_d2


@njit(inline="always")
def _weight(sign, value):
    """A float volume made consistent with its exact sign (0 when the sign is 0)."""
    if sign == 0:
        return 0.0
    if sign > 0:
        return max(value, 0.0)
    return min(value, 0.0)


@njit(inline="always")
def _same_point(s, e):
    return s[0] == e[0] and s[1] == e[1] and s[2] == e[2]


@njit
def _point_hit(p0, p1, p2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    # t of a zero-length segment at p: 0 on the closed triangle, inf off it (rare: p exactly
    # in the triangle's plane, so the arrays are allocated here only)
    p = np.array([p0, p1, p2])
    a = np.array([a0, a1, a2])
    b = np.array([b0, b1, b2])
    c = np.array([c0, c1, c2])
    return 0.0 if point_on_triangle(p, a, b, c) else math.inf


@njit
def segment_triangle_hit(s, e, a, b, c):
    """Where the segment s-e meets the closed triangle a, b, c.

    Parameters
    ----------
    s, e, a, b, c : (3,) float64

    Returns
    -------
    hit : bool
        True when the segment meets the closed triangle (edges, vertices and the end points
        count), decided exactly from orient3d signs; a segment of nonzero length lying in
        the triangle's plane (and any such segment for a zero-area triangle) does not hit.
        A zero-length segment hits (t = 0) exactly when its point lies on the closed
        triangle, as for every other shape.
    t : float
        Segment parameter in [0, 1] of the meeting point (exactly 0 when s lies on the
        triangle, exactly 1 when e does); ``inf`` on a miss.
    u, v, w : float
        Barycentric coordinates of the meeting point (exact zeros on edges and vertices the
        segment passes through); NaN on a miss.

    Notes
    -----
    Two orient3d signs of s and e against the plane of a, b, c decide that the segment
    reaches the plane; the three signs of orient3d(s, e, x, y) over the edges x-y decide that
    its line passes through the closed triangle (all >= 0 or all <= 0). The value of t is
    ``Vs / (Vs - Ve)`` from the signed volumes of s and e (:func:`_crossing_t`), clamped to
    [0, 1], and the barycentric coordinates are the three edge volumes normalised. The
    volumes have a relative error of about 2**-40 or better (``orient3d_accurate``'s exact
    expansion where the float value is not that sure, as for slivers, whose plane is
    ill-conditioned), so t and the coordinates are accurate while the hit decision itself
    is exact. Through an edge or
    a vertex (exact zero signs) the coordinates are exact zeros there and the position along
    the edge comes from projecting the meeting point onto it.
    """
    side_s = orient3d(a, b, c, s)
    side_e = orient3d(a, b, c, e)
    if side_s == side_e:  # same side, or both in the plane
        if side_s == 0 and _same_point(s, e) and point_on_triangle(s, a, b, c):
            u, v, w = closest_point_triangle(s, a, b, c)[3:6]
            return True, 0.0, u, v, w  # a zero-length segment on the triangle
        return False, math.inf, math.nan, math.nan, math.nan
    sab = orient3d(s, e, a, b)
    sbc = orient3d(s, e, b, c)
    sca = orient3d(s, e, c, a)
    if not ((sab >= 0 and sbc >= 0 and sca >= 0) or (sab <= 0 and sbc <= 0 and sca <= 0)):
        return False, math.inf, math.nan, math.nan, math.nan
    if side_s == 0:
        t = 0.0
    elif side_e == 0:
        t = 1.0
    else:
        t = _crossing_t(s[0], s[1], s[2], e[0], e[1], e[2], a[0], a[1], a[2], b[0], b[1], b[2],
                        c[0], c[1], c[2])
    x = s[0] + t * (e[0] - s[0])
    y = s[1] + t * (e[1] - s[1])
    z = s[2] + t * (e[2] - s[2])
    if sab == 0 and sbc == 0:  # through a vertex: two edge lines meet only there
        wa, wb, wc = 0.0, 1.0, 0.0
    elif sbc == 0 and sca == 0:
        wa, wb, wc = 0.0, 0.0, 1.0
    elif sca == 0 and sab == 0:
        wa, wb, wc = 1.0, 0.0, 0.0
    elif sab == 0:  # through an edge: the position along it
        te = closest_point_segment(x, y, z, a[0], a[1], a[2], b[0], b[1], b[2])[0]
        wa, wb, wc = 1.0 - te, te, 0.0
    elif sbc == 0:
        te = closest_point_segment(x, y, z, b[0], b[1], b[2], c[0], c[1], c[2])[0]
        wa, wb, wc = 0.0, 1.0 - te, te
    elif sca == 0:
        te = closest_point_segment(x, y, z, c[0], c[1], c[2], a[0], a[1], a[2])[0]
        wa, wb, wc = te, 0.0, 1.0 - te
    else:
        # the volumes over the opposite edges (Pluecker coordinates of the line)
        wa = _weight(sbc, orient3d_accurate(s, e, b, c))
        wb = _weight(sca, orient3d_accurate(s, e, c, a))
        wc = _weight(sab, orient3d_accurate(s, e, a, b))
    total = wa + wb + wc
    if total == 0.0:  # every weight below float resolution: share among the nonzero signs
        wa, wb, wc = abs(sbc) * 1.0, abs(sca) * 1.0, abs(sab) * 1.0
        total = wa + wb + wc
    return True, t, wa / total, wb / total, wc / total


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


@njit(inline="always")
def _plane_volume(nx, ny, nz, px, py, pz, ax, ay, az, qx, qy, qz):
    """``n . (q - a)`` and its error bound, for ``n = (b - a) x (c - a)`` computed from
    rounded differences and ``p`` the sums of absolute products of each component of n.

    The expansion of det[b - a, c - a, q - a] along its last row: the evaluation of
    Shewchuk's orient3d filter (a sum of three ``x (y z - w v)`` of rounded differences),
    so its bound ``(7 + 56 eps) eps`` times the permanent holds (Shewchuk 1997, 4.3), plus
    the same margin for subnormal products.
    """
    dx = qx - ax
    dy = qy - ay
    dz = qz - az
    volume = nx * dx + ny * dy + nz * dz
    permanent = px * abs(dx) + py * abs(dy) + pz * abs(dz)
    bound = _O3D_ERRBOUND_A * permanent + _UNDERFLOW_SLACK * (1.0 + abs(dx) + abs(dy) + abs(dz))
    return volume, bound


@njit(inline="always")
def _plane_volumes(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """``(vs, bound_s, ve, bound_e)``: the signed volumes ``((b - a) x (c - a)) . (q - a)`` of
    ``q = s`` and ``q = e`` over the triangle and their error bounds (:func:`_plane_volume`).

    Measured from the triangle's own small edges, they stay accurate when the segment is
    long against the triangle (where ``orient3d(a, b, c, q)``, measured from q, loses its
    digits to cancellation). A volume larger than its bound has the sign of
    ``-orient3d(a, b, c, q)``.
    """
    bax = b0 - a0
    bay = b1 - a1
    baz = b2 - a2
    cax = c0 - a0
    cay = c1 - a1
    caz = c2 - a2
    nx = bay * caz - baz * cay
    ny = baz * cax - bax * caz
    nz = bax * cay - bay * cax
    px = abs(bay * caz) + abs(baz * cay)
    py = abs(baz * cax) + abs(bax * caz)
    pz = abs(bax * cay) + abs(bay * cax)
    vs, bound_s = _plane_volume(nx, ny, nz, px, py, pz, a0, a1, a2, s0, s1, s2)
    ve, bound_e = _plane_volume(nx, ny, nz, px, py, pz, a0, a1, a2, e0, e1, e2)
    return vs, bound_s, ve, bound_e


@njit(inline="always")
def _ratio_t(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2, vs, bound_s, ve,
             bound_e):
    """``t = Vs / (Vs - Ve)`` in [0, 1] from the volumes of :func:`_plane_volumes`, for a
    segment whose ends lie strictly on opposite sides of the plane of ``abc``.

    Where a volume's error bound is above 2**-40 of its value (q nearly in the plane), the
    exact ``orient3d_accurate`` takes over, so either way each volume has a relative error of
    about 2**-40 or better and t is within about 2**-39 of the exact crossing.
    """
    # n . (q - a) = det[b - a, c - a, q - a] = -orient3d(a, b, c, q); t needs only the ratio
    if not bound_s <= _ACCURATE * abs(vs):
        vs = -orient3d_accurate_xyz(a0, a1, a2, b0, b1, b2, c0, c1, c2, s0, s1, s2)
    if not bound_e <= _ACCURATE * abs(ve):
        ve = -orient3d_accurate_xyz(a0, a1, a2, b0, b1, b2, c0, c1, c2, e0, e1, e2)
    denominator = vs - ve
    t = vs / denominator if denominator != 0.0 else 0.5
    return min(max(t, 0.0), 1.0)


@njit(inline="always")
def _crossing_t(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """``t = Vs / (Vs - Ve)`` in [0, 1] for a segment whose ends lie strictly on opposite
    sides of the plane of ``abc`` (:func:`_plane_volumes`, :func:`_ratio_t`)."""
    vs, bound_s, ve, bound_e = _plane_volumes(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2,
                                              c0, c1, c2)
    return _ratio_t(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2, vs, bound_s,
                    ve, bound_e)


@njit(inline="always")
def _volume_sign(volume, bound, a0, a1, a2, b0, b1, b2, c0, c1, c2, q0, q1, q2):
    # the exact sign of -orient3d(a, b, c, q) from its volume over the triangle (filter)
    if volume > bound:
        return 1
    if -volume > bound:
        return -1
    return -orient3d_xyz(a0, a1, a2, b0, b1, b2, c0, c1, c2, q0, q1, q2)


@njit(inline="always")
def _edge_sign(pz, qz, dz, m_qd, m_pd, p_qd, p_pd, pxqy, qxpy, s0, s1, s2, e0, e1, e2, x0, x1,
               x2, y0, y1, y2):
    # the exact sign of orient3d(s, e, x, y) = -det[P, Q, D] (P = x - s, Q = y - s, D = e -
    # s), evaluated as Shewchuk's orient3d with pivot s, Pz m(Q, D) + Qz m(D, P) + Dz m(P, Q)
    # from the minors m and the sums p of their absolute products, with its bound (Shewchuk
    # 1997, 4.3); the exact orient3d where the bound does not decide
    det = pz * m_qd - qz * m_pd + dz * (pxqy - qxpy)
    permanent = abs(pz) * p_qd + abs(qz) * p_pd + abs(dz) * (abs(pxqy) + abs(qxpy))
    bound = _O3D_ERRBOUND_A * permanent + _UNDERFLOW_SLACK * (1.0 + abs(pz) + abs(qz) + abs(dz))
    if det > bound:
        return -1
    if -det > bound:
        return 1
    return orient3d_xyz(s0, s1, s2, e0, e1, e2, x0, x1, x2, y0, y1, y2)


@njit(inline="always")
def segment_triangle_t(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """Segment parameter where ``s -> e`` meets the closed triangle ``abc``; ``inf`` if not.

    The decision and the ``t`` of :func:`segment_triangle_hit`, bit for bit (the same exact
    orient3d signs, the same :func:`_crossing_t`), without its barycentric coordinates, for
    first-hit searches over many triangles: scalars only, and the floating-point filters
    share their work (the adaptive and exact stages run only when a filter is unsure):

    - the sides of s and e come from the volumes over the triangle's edges that t is made
      of (:func:`_plane_volumes`), so a hit reuses them;
    - the three edge signs ``orient3d(s, e, x, y)`` are evaluated as Shewchuk's orient3d
      with s as the pivot: the differences ``a - s``, ``b - s``, ``c - s``, ``e - s`` and
      the six 2x2 minors of their x and y components are computed once for all three.
    """
    vs, bound_s, ve, bound_e = _plane_volumes(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2,
                                              c0, c1, c2)
    side_s = _volume_sign(vs, bound_s, a0, a1, a2, b0, b1, b2, c0, c1, c2, s0, s1, s2)
    side_e = _volume_sign(ve, bound_e, a0, a1, a2, b0, b1, b2, c0, c1, c2, e0, e1, e2)
    if side_s == side_e:  # same side, or both in the plane
        if side_s == 0 and s0 == e0 and s1 == e1 and s2 == e2:
            return _point_hit(s0, s1, s2, a0, a1, a2, b0, b1, b2, c0, c1, c2)
        return math.inf
    ax = a0 - s0
    ay = a1 - s1
    az = a2 - s2
    bx = b0 - s0
    by = b1 - s1
    bz = b2 - s2
    cx = c0 - s0
    cy = c1 - s1
    cz = c2 - s2
    dx = e0 - s0
    dy = e1 - s1
    dz = e2 - s2
    # minors m(P, Q) = Px Qy - Qx Py and the sums of their absolute products
    axdy = ax * dy
    dxay = dx * ay
    bxdy = bx * dy
    dxby = dx * by
    cxdy = cx * dy
    dxcy = dx * cy
    m_ad = axdy - dxay
    m_bd = bxdy - dxby
    m_cd = cxdy - dxcy
    p_ad = abs(axdy) + abs(dxay)
    p_bd = abs(bxdy) + abs(dxby)
    p_cd = abs(cxdy) + abs(dxcy)
    sab = _edge_sign(az, bz, dz, m_bd, m_ad, p_bd, p_ad, ax * by, bx * ay,
                     s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2)
    sbc = _edge_sign(bz, cz, dz, m_cd, m_bd, p_cd, p_bd, bx * cy, cx * by,
                     s0, s1, s2, e0, e1, e2, b0, b1, b2, c0, c1, c2)
    if sab * sbc < 0:
        return math.inf
    sca = _edge_sign(cz, az, dz, m_ad, m_cd, p_ad, p_cd, cx * ay, ax * cy,
                     s0, s1, s2, e0, e1, e2, c0, c1, c2, a0, a1, a2)
    if sab * sca < 0 or sbc * sca < 0:
        return math.inf
    if side_s == 0:
        return 0.0
    if side_e == 0:
        return 1.0
    return _ratio_t(s0, s1, s2, e0, e1, e2, a0, a1, a2, b0, b1, b2, c0, c1, c2, vs, bound_s,
                    ve, bound_e)


@njit
def segment_triangle_crossing(s, e, a, b, c, ia, ib, ic):
    """Symbolic (Simulation of Simplicity) crossing of the segment s-e with triangle a, b, c.

    Parameters
    ----------
    s, e, a, b, c : (3,) float64
    ia, ib, ic : int
        Vertex indices of a, b, c (below ``START_INDEX``). A triangle with a repeated index
        has zero area even symbolically and is never crossed.

    Returns
    -------
    int
        0 when the perturbed segment misses the perturbed triangle; +1 when it goes from the
        side the normal (b-a) x (c-a) points to, to the other side; -1 the other way.

    Notes
    -----
    s and e carry the indices ``START_INDEX`` and ``END_INDEX`` (larger than every vertex
    index). Every decision is an orient3d_sos sign of points with fixed indices, and
    orient3d_sos is antisymmetric, so two faces sharing an edge or a vertex see one
    consistent perturbed configuration: summed over a closed, consistently oriented mesh,
    the crossings count every passage exactly once, including through shared edges and
    vertices, and the sum is the difference of winding numbers of s and e.
    """
    if ia == ib or ib == ic or ic == ia:
        return 0
    side_s = orient3d_sos(a, ia, b, ib, c, ic, s, START_INDEX)
    side_e = orient3d_sos(a, ia, b, ib, c, ic, e, END_INDEX)
    if side_s == side_e:
        return 0
    sab = orient3d_sos(s, START_INDEX, e, END_INDEX, a, ia, b, ib)
    sbc = orient3d_sos(s, START_INDEX, e, END_INDEX, b, ib, c, ic)
    if sab != sbc:
        return 0
    sca = orient3d_sos(s, START_INDEX, e, END_INDEX, c, ic, a, ia)
    if sca != sab:
        return 0
    # orient3d(a, b, c, p) = -(p - a) . n: negative on the side n points to
    return side_e
