"""Point-triangle continuous collision detection by inclusion (numba kernels).

Problem. Over ``t in [0, 1]`` the point ``p`` and the triangle's corners ``a, b, c`` move
linearly: ``x(t) = (1 - t) x0 + t x1``. The point touches the closed triangle at ``t``
when ``p(t) = u a(t) + v b(t) + w c(t)`` for some barycentric ``u, v, w >= 0`` summing to 1;
for a non-degenerate triangle that is a root of the cubic coplanarity polynomial
``det(b - a, c - a, p - a)(t)`` at which an inside test passes.

Inclusion. Instead of solving the cubic, the search bounds the image of the difference
``F(t, u, v, w) = p(t) - (u a(t) + v b(t) + w c(t))`` over a time interval, as in the
inclusion-based method of Wang, Ferguson, Schneider, Jiang, Attene & Panozzo 2021 ("A
Large-scale Benchmark and an Inclusion-based Algorithm for Continuous Collision
Detection", Tight Inclusion). ``F = sum_j w_j X_j(t)`` with ``X_j = p - v_j``, each ``X_j``
linear in ``t``, so over ``t in [t0, t1]`` the image lies in the convex hull of the six
points ``X_j(t0), X_j(t1)``: a contact in the interval needs 0 in that hull. An interval is
discarded when some direction ``d`` has ``d . X > 0`` at all six corners (or ``< 0``), with
every value inflated by a rigorous bound on its rounding error, so a discarded interval
never holds a contact. Tight Inclusion subdivides ``(t, u, v)``; the barycentric
coordinates are not subdivided here because, for a point at positive distance from the
triangle, the direction from the triangle's closest point to the point separates every
short enough interval (the triangle is convex), which also covers the degenerate triangles
(segments, points) that defeat subdivision of ``(u, v)``. The directions tried: the three
axes, the triangle's normal and its three in-plane edge normals, and the closest-point
direction, all taken at the interval's middle time.

Search. Intervals are bisected depth first, earlier half first, so they are visited in
time order and every interval before the current one was discarded: the current start
``t0`` is never later than the first contact. The search accepts ``t0`` when the point is
within the acceptance distance of the triangle at ``t0``, and reports a conservative hit at
``t0`` when it runs out of iterations or when an interval can no longer be split.

Rounding (Higham, "Accuracy and Stability of Numerical Algorithms", 2nd ed., ch. 3): a
corner ``X_j(t) = fl(fl(fl(1 - t) p0 + t p1) - fl(fl(1 - t) v0 + t v1))`` is within about
``6 u M_k`` of the exact value on axis ``k`` (u = 2**-53, ``M_k`` the largest
``|coordinate k|`` of the eight input points) plus underflow; :data:`ERROR_FACTOR` uses
``32 eps = 64 u``, a margin of ten. Projections onto a direction ``d`` add
``sum |d_k| err_k`` and the dot product's own error, at most ``gamma_3 sum |d_k X_k|``
(bounded here with ``4 eps``).
"""

import math

import numpy as np

from geom._jit import chunk_bounds, njit, prange, serial_and_parallel
from geom._kernels.triangle import closest_point_triangle_xyz

__all__ = ["point_triangle_ccd_kernel", "ccd_one", "ERROR_FACTOR", "DECIDED", "EXHAUSTED",
           "STACK_ROWS", "PARALLEL_MIN_ROWS"]

ERROR_FACTOR = 32.0 * np.finfo(np.float64).eps
"""Rounding bound of one corner coordinate, relative to the largest input magnitude."""
_TINY = 64.0 * 2.0**-1074  # absolute underflow allowance (a few subnormal ulps per product)
_DOT_FACTOR = 4.0 * np.finfo(np.float64).eps  # >= gamma_3, the error of a 3-term dot product
STACK_ROWS = 2200
"""Rows of the interval stack: bisection from [0, 1] is at most 1075 levels deep (a float
interval can be halved down to the subnormal spacing near 0), one row per level."""

DECIDED = 0
"""Status: the answer came from the search (a miss, or a contact within the tolerance)."""
EXHAUSTED = 1
"""Status: the iteration limit was reached or an interval could not be split further; a
conservative hit was reported."""


@njit(inline="always")
def _at(P, row, t, s, k):
    """Coordinate ``k`` of input point ``row`` (0 p, 1 a, 2 b, 3 c) at time ``t = 1 - s``."""
    return s * P[row, k] + t * P[4 + row, k]


@njit
def _corners(P, t0, t1, X):
    """``X (6, 3)``: ``p - v_j`` at ``t0`` (rows 0-2) and at ``t1`` (rows 3-5), from the
    unscaled input (their rounding is what :data:`ERROR_FACTOR` bounds)."""
    for i in range(2):
        t = t0 if i == 0 else t1
        s = 1.0 - t
        for j in range(3):
            for k in range(3):
                X[3 * i + j, k] = _at(P, 0, t, s, k) - _at(P, 1 + j, t, s, k)


@njit
def _closest(Q, t):
    """Closest point of the triangle to the point at time ``t``, on the scaled input ``Q``:
    ``(dx, dy, dz, d2)`` with ``d = p - q``."""
    s = 1.0 - t
    px, py, pz = _at(Q, 0, t, s, 0), _at(Q, 0, t, s, 1), _at(Q, 0, t, s, 2)
    qx, qy, qz, _, _, _, d2 = closest_point_triangle_xyz(
        px, py, pz,
        _at(Q, 1, t, s, 0), _at(Q, 1, t, s, 1), _at(Q, 1, t, s, 2),
        _at(Q, 2, t, s, 0), _at(Q, 2, t, s, 1), _at(Q, 2, t, s, 2),
        _at(Q, 3, t, s, 0), _at(Q, 3, t, s, 1), _at(Q, 3, t, s, 2))
    return px - qx, py - qy, pz - qz, d2


@njit(inline="always")
def _edge_normal(D, row, n0, n1, n2, e0, e1, e2):
    """Row ``row`` of ``D``: ``n x e``, in the plane and across the edge ``e``."""
    D[row, 0] = n1 * e2 - n2 * e1
    D[row, 1] = n2 * e0 - n0 * e2
    D[row, 2] = n0 * e1 - n1 * e0


@njit
def _directions(Q, tm, D):
    """``D (5, 3)``: the closest-point direction, the triangle's normal and its three
    in-plane edge normals at time ``tm`` (scaled input ``Q``), each scaled to a largest
    component of 1; rows of zeros where a direction does not exist (a degenerate triangle,
    a touching point)."""
    s = 1.0 - tm
    dx, dy, dz, _ = _closest(Q, tm)
    D[0, 0] = dx
    D[0, 1] = dy
    D[0, 2] = dz
    ax, ay, az = _at(Q, 1, tm, s, 0), _at(Q, 1, tm, s, 1), _at(Q, 1, tm, s, 2)
    bx, by, bz = _at(Q, 2, tm, s, 0), _at(Q, 2, tm, s, 1), _at(Q, 2, tm, s, 2)
    cx, cy, cz = _at(Q, 3, tm, s, 0), _at(Q, 3, tm, s, 1), _at(Q, 3, tm, s, 2)
    # n = (b - a) x (c - a)
    n0 = (by - ay) * (cz - az) - (bz - az) * (cy - ay)
    n1 = (bz - az) * (cx - ax) - (bx - ax) * (cz - az)
    n2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    D[1, 0] = n0
    D[1, 1] = n1
    D[1, 2] = n2
    _edge_normal(D, 2, n0, n1, n2, bx - ax, by - ay, bz - az)
    _edge_normal(D, 3, n0, n1, n2, cx - bx, cy - by, cz - bz)
    _edge_normal(D, 4, n0, n1, n2, ax - cx, ay - cy, az - cz)
    for j in range(5):
        scale = max(abs(D[j, 0]), abs(D[j, 1]), abs(D[j, 2]))
        if scale > 0.0 and np.isfinite(scale):
            for k in range(3):
                D[j, k] /= scale
        else:
            for k in range(3):
                D[j, k] = 0.0


@njit
def _separated_on_axes(X, err):
    """True when the corner values, inflated by their rounding bound, lie strictly on one
    side of 0 along an axis (then no contact is in the interval)."""
    for k in range(3):
        lo = X[0, k]
        hi = X[0, k]
        for c in range(1, 6):
            lo = min(lo, X[c, k])
            hi = max(hi, X[c, k])
        if lo > err[k] or hi < -err[k]:
            return True
    return False


@njit
def _separated(X, err, D):
    """The same along the rows of ``D``."""
    for j in range(D.shape[0]):
        if D[j, 0] == 0.0 and D[j, 1] == 0.0 and D[j, 2] == 0.0:
            continue
        # |fl(d . X) - d . X_exact| <= sum |d_k| err_k + gamma_3 sum |d_k X_k| (+ underflow)
        bound = _TINY
        for k in range(3):
            bound += abs(D[j, k]) * err[k]
        lo = np.inf
        hi = -np.inf
        size = 0.0
        for c in range(6):
            d = D[j, 0] * X[c, 0] + D[j, 1] * X[c, 1] + D[j, 2] * X[c, 2]
            lo = min(lo, d)
            hi = max(hi, d)
            size = max(size, abs(D[j, 0] * X[c, 0]) + abs(D[j, 1] * X[c, 1])
                       + abs(D[j, 2] * X[c, 2]))
        bound += _DOT_FACTOR * size
        if lo > bound or hi < -bound:
            return True
    return False


@njit
def ccd_one(P, tolerance, max_iterations, stack, Q, X, D, err):
    """First time of impact of one moving point and triangle.

    Parameters
    ----------
    P : (8, 3) float64
        p, a, b, c at time 0, then p, a, b, c at time 1.
    tolerance : float
        Accept ``t0`` when the point is within ``tolerance * extent + 2 |err|`` of the
        triangle at ``t0`` (``extent``: the largest side of the eight points' bounding box;
        ``err``: the rounding bound of the corner values, per axis).
    max_iterations : int
        Intervals examined before giving up with a conservative hit.
    stack : (STACK_ROWS, 2) float64
        Work space: the pending intervals.
    Q, X, D : (8, 3), (6, 3), (5, 3) float64
        Work space: the input scaled by a power of two, the corner values, the directions.
    err : (3,) float64
        Work space: the rounding bound per axis.

    Returns
    -------
    (hit, t, status) : (bool, float, int)
        ``t`` is ``inf`` on a miss; ``status`` is :data:`DECIDED` or :data:`EXHAUSTED`.
    """
    extent = 0.0
    big = 0.0
    for k in range(3):
        m = 0.0
        lo = P[0, k]
        hi = P[0, k]
        for r in range(8):
            m = max(m, abs(P[r, k]))
            lo = min(lo, P[r, k])
            hi = max(hi, P[r, k])
        err[k] = ERROR_FACTOR * m + _TINY
        extent = max(extent, hi - lo)
        big = max(big, m)
    # The closest points form squares: scale by a power of two (exact but for underflow,
    # which only moves the search's directions and the acceptance test, never a discard).
    scale = 1.0
    if big > 0.0:
        scale = math.ldexp(1.0, -math.frexp(big)[1])
    for r in range(8):
        for k in range(3):
            Q[r, k] = P[r, k] * scale
    accept = (tolerance * extent + 2.0 * math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2))
    accept *= scale
    accept2 = accept * accept
    stack[0, 0] = 0.0
    stack[0, 1] = 1.0
    size = 1
    for _ in range(max_iterations):
        if size == 0:
            return False, np.inf, DECIDED
        size -= 1
        t0 = stack[size, 0]
        t1 = stack[size, 1]
        _corners(P, t0, t1, X)
        if _separated_on_axes(X, err):
            continue  # the cheap test first: most candidate intervals end here
        _directions(Q, 0.5 * (t0 + t1), D)
        if _separated(X, err, D):
            continue
        d2 = _closest(Q, t0)[3]
        if d2 <= accept2:
            return True, t0, DECIDED
        middle = 0.5 * (t0 + t1)
        if not (t0 < middle < t1) or size + 2 > stack.shape[0]:
            return True, t0, EXHAUSTED
        # later half below the earlier one, so the earlier half is examined first
        stack[size, 0] = middle
        stack[size, 1] = t1
        stack[size + 1, 0] = t0
        stack[size + 1, 1] = middle
        size += 2
    if size == 0:
        return False, np.inf, DECIDED
    # Out of iterations: the top interval starts no later than any contact left.
    return True, stack[size - 1, 0], EXHAUSTED


def _ccd_rows(p0, p1, tri0, tri1, tolerance, max_iterations, hit, t, status):
    """Fill ``hit (n,)``, ``t (n,)`` and ``status (n,)`` for rows of moving points and
    triangles (``p0, p1 (n, 3)``, ``tri0, tri1 (n, 3, 3)``); see :func:`ccd_one`."""
    n = p0.shape[0]
    n_chunks = max(1, min(n, 64))
    bounds = chunk_bounds(n, n_chunks)
    for chunk in prange(n_chunks):
        stack = np.empty((STACK_ROWS, 2))
        P = np.empty((8, 3))
        Q = np.empty((8, 3))
        X = np.empty((6, 3))
        D = np.empty((5, 3))
        err = np.empty(3)
        for i in range(bounds[chunk], bounds[chunk + 1]):
            for k in range(3):
                P[0, k] = p0[i, k]
                P[4, k] = p1[i, k]
                for j in range(3):
                    P[1 + j, k] = tri0[i, j, k]
                    P[5 + j, k] = tri1[i, j, k]
            h, ti, st = ccd_one(P, tolerance, max_iterations, stack, Q, X, D, err)
            hit[i] = h
            t[i] = ti
            status[i] = st


# Below this many rows the serial twin runs: waking numba's thread pool costs 10-30 ms on a
# loaded machine (measured for the mesh kernels), the work of several thousand rows here
# (about 2 us a row on random candidates).
PARALLEL_MIN_ROWS = 4096

_CCD_ROWS = serial_and_parallel(_ccd_rows)


def point_triangle_ccd_kernel(p0, p1, tri0, tri1, tolerance, max_iterations, hit, t, status):
    """The batched kernel (arguments of ``_ccd_rows``), serial below ``PARALLEL_MIN_ROWS``
    rows."""
    serial, parallel = _CCD_ROWS
    kernel = serial if p0.shape[0] < PARALLEL_MIN_ROWS else parallel
    kernel(p0, p1, tri0, tri1, tolerance, max_iterations, hit, t, status)
