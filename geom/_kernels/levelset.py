"""Numba kernels of :mod:`geom.levelset`: trilinear interpolation on a node grid.

Grid conventions: ``values (nx, ny, nz) float64`` C-contiguous, node ``(i, j, k)``
at ``origin + spacing * (i, j, k)``; ``origin (3,)`` and ``spacing (3,)`` float64.
Cell ``(i, j, k)`` spans nodes ``i..i+1``, ``j..j+1``, ``k..k+1``; its flat index is
``(i * (ny - 1) + j) * (nz - 1) + k``.

Outside the grid box the value is the interpolant at the nearest point of the
box plus the distance to the box (continuous, and its gradient is that of the
sum).
"""

import numpy as np

from geom._jit import njit, prange, serial_and_parallel

# Direction used where the gradient vanishes (must match geom.levelset).
FALLBACK = (0.0, 0.0, 1.0)


@njit(inline="always")
def _axis(coordinate, origin, spacing, count):
    """Cell, fraction in [0, 1] and excess (world units beyond the box) along one axis."""
    u = (coordinate - origin) / spacing
    last = count - 1.0
    clamped = min(max(u, 0.0), last)
    cell = min(int(clamped), count - 2)  # clamped >= 0: int() is floor
    excess = 0.0
    if u != clamped:
        excess = coordinate - (origin + clamped * spacing)
    return cell, clamped - cell, excess


@njit(inline="always")
def _trilinear(values, i, j, k, fx, fy, fz):
    c00 = values[i, j, k] * (1.0 - fx) + values[i + 1, j, k] * fx
    c01 = values[i, j, k + 1] * (1.0 - fx) + values[i + 1, j, k + 1] * fx
    c10 = values[i, j + 1, k] * (1.0 - fx) + values[i + 1, j + 1, k] * fx
    c11 = values[i, j + 1, k + 1] * (1.0 - fx) + values[i + 1, j + 1, k + 1] * fx
    c0 = c00 * (1.0 - fy) + c10 * fy
    c1 = c01 * (1.0 - fy) + c11 * fy
    return c0 * (1.0 - fz) + c1 * fz


@njit(inline="always")
def _cell_gradient(values, i, j, k, fx, fy, fz, hx, hy, hz):
    """Gradient of the trilinear interpolant of cell (i, j, k), world units."""
    v000 = values[i, j, k]
    v100 = values[i + 1, j, k]
    v010 = values[i, j + 1, k]
    v110 = values[i + 1, j + 1, k]
    v001 = values[i, j, k + 1]
    v101 = values[i + 1, j, k + 1]
    v011 = values[i, j + 1, k + 1]
    v111 = values[i + 1, j + 1, k + 1]
    gx = ((v100 - v000) * (1 - fy) * (1 - fz) + (v110 - v010) * fy * (1 - fz)
          + (v101 - v001) * (1 - fy) * fz + (v111 - v011) * fy * fz) / hx
    gy = ((v010 - v000) * (1 - fx) * (1 - fz) + (v110 - v100) * fx * (1 - fz)
          + (v011 - v001) * (1 - fx) * fz + (v111 - v101) * fx * fz) / hy
    gz = ((v001 - v000) * (1 - fx) * (1 - fy) + (v101 - v100) * fx * (1 - fy)
          + (v011 - v010) * (1 - fx) * fy + (v111 - v110) * fx * fy) / hz
    return gx, gy, gz


@njit(inline="always")
def value_gradient(values, origin, spacing, x, y, z, want_gradient):
    """Value and gradient of the extended interpolant at one point.

    Returns ``(value, gx, gy, gz, cell)``; ``cell`` is the flat index of the cell
    used, -1 when the point is outside the grid box. The gradient is zero when
    ``want_gradient`` is False.
    """
    nx, ny, nz = values.shape
    i, fx, ex = _axis(x, origin[0], spacing[0], nx)
    j, fy, ey = _axis(y, origin[1], spacing[1], ny)
    k, fz, ez = _axis(z, origin[2], spacing[2], nz)
    value = _trilinear(values, i, j, k, fx, fy, fz)
    outside = ex * ex + ey * ey + ez * ez
    cell = (i * (ny - 1) + j) * (nz - 1) + k
    excess = 0.0
    if outside > 0.0:
        excess = np.sqrt(outside)
        value += excess
        cell = -1
    gx = gy = gz = 0.0
    if want_gradient:
        gx, gy, gz = _cell_gradient(values, i, j, k, fx, fy, fz, spacing[0], spacing[1],
                                    spacing[2])
        if excess > 0.0:
            # a clamped axis does not move the clamped point: only the distance term
            if ex != 0.0:
                gx = ex / excess
            if ey != 0.0:
                gy = ey / excess
            if ez != 0.0:
                gz = ez / excess
    return value, gx, gy, gz, cell


@njit(inline="always")
def value(values, origin, spacing, x, y, z):
    """The extended interpolant at one point (the value of :func:`value_gradient`)."""
    nx, ny, nz = values.shape
    i, fx, ex = _axis(x, origin[0], spacing[0], nx)
    j, fy, ey = _axis(y, origin[1], spacing[1], ny)
    k, fz, ez = _axis(z, origin[2], spacing[2], nz)
    result = _trilinear(values, i, j, k, fx, fy, fz)
    outside = ex * ex + ey * ey + ez * ez
    if outside > 0.0:
        result += np.sqrt(outside)
    return result


def _evaluate(values, origin, spacing, points, out):
    """``out[p]`` = extended interpolant at ``points[p]``; ``points (n, 3)``, ``out (n,)``."""
    for p in prange(points.shape[0]):
        out[p] = value(values, origin, spacing, points[p, 0], points[p, 1], points[p, 2])



def _evaluate_contains(values, origin, spacing, points, out):
    """``out[p]`` = interpolant < 0 at ``points[p]``; ``out (n,)`` bool."""
    for p in prange(points.shape[0]):
        out[p] = value(values, origin, spacing, points[p, 0], points[p, 1], points[p, 2]) < 0.0



@njit(inline="always")
def _normalise(gx, gy, gz):
    scale = max(abs(gx), abs(gy), abs(gz))
    if scale == 0.0:
        return FALLBACK
    gx, gy, gz = gx / scale, gy / scale, gz / scale
    norm = np.sqrt(gx * gx + gy * gy + gz * gz)
    return gx / norm, gy / norm, gz / norm


@njit
def _normal_one(values, origin, spacing, points, p, out):
    _, gx, gy, gz, _ = value_gradient(values, origin, spacing, points[p, 0], points[p, 1],
                                      points[p, 2], True)
    out[p, 0], out[p, 1], out[p, 2] = _normalise(gx, gy, gz)


def _evaluate_normal(values, origin, spacing, points, out):
    """``out[p]`` = unit gradient of the extended interpolant; ``out (n, 3)``."""
    for p in prange(points.shape[0]):
        _normal_one(values, origin, spacing, points, p, out)



@njit
def _closest_one(values, origin, spacing, points, p, max_iterations, out_points, out_cells):
    h = min(spacing[0], min(spacing[1], spacing[2]))
    qx, qy, qz = points[p, 0], points[p, 1], points[p, 2]
    cell = -1
    phi = 0.0
    for _ in range(max_iterations):
        phi, gx, gy, gz, cell = value_gradient(values, origin, spacing, qx, qy, qz, True)
        if phi == 0.0:
            break
        g2 = gx * gx + gy * gy + gz * gz
        if g2 == 0.0:
            qz += 1e-3 * h  # flat spot: move along FALLBACK and try again
            continue
        sx, sy, sz = phi * gx / g2, phi * gy / g2, phi * gz / g2
        qx, qy, qz = qx - sx, qy - sy, qz - sz
        if sx * sx + sy * sy + sz * sz <= (1e-12 * h) ** 2:
            phi, gx, gy, gz, cell = value_gradient(values, origin, spacing, qx, qy, qz, False)
            break
    if abs(phi) > 1e-9 * h:
        cell = -1
    out_points[p, 0], out_points[p, 1], out_points[p, 2] = qx, qy, qz
    out_cells[p] = cell


def _closest_points(values, origin, spacing, points, max_iterations, out_points, out_cells):
    """Newton projection ``q <- q - phi grad phi / |grad phi|^2`` onto the zero set.

    Stops when a step is below 1e-12 of the smallest spacing or after
    ``max_iterations``. ``out_cells[p]`` is the cell holding the result, -1 when
    it is outside the grid box or Newton did not reach ``|phi| <= 1e-9 h``.
    """
    for p in prange(points.shape[0]):
        _closest_one(values, origin, spacing, points, p, max_iterations, out_points, out_cells)



@njit
def _cubic(c0, c1, c2, c3, s):
    return ((c3 * s + c2) * s + c1) * s + c0


@njit
def _first_root_in_cell(c0, c1, c2, c3):
    """First s in [0, 1] with cubic(s) <= 0, given the cubic's coefficients; -1 if none.

    The derivative's roots (a quadratic, Numerical Recipes 5.6 stable form) split
    [0, 1] into monotone pieces; the first piece whose far end is <= 0 holds
    the root, found by bisection to the last bit.
    """
    if c0 <= 0.0:
        return 0.0
    # critical points of c0 + c1 s + c2 s^2 + c3 s^3: 3 c3 s^2 + 2 c2 s + c1 = 0
    a, b, c = 3.0 * c3, 2.0 * c2, c1
    r1 = 2.0
    r2 = 2.0
    if a != 0.0:
        disc = b * b - 4.0 * a * c
        if disc >= 0.0:
            q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
            if q != 0.0:
                r1 = q / a
                r2 = c / q
            else:
                r1 = 0.0
                r2 = 0.0
    elif b != 0.0:
        r1 = -c / b
    if r1 > r2:
        r1, r2 = r2, r1
    ends = (r1, r2, 1.0)
    lo = 0.0
    for piece in range(3):
        hi = ends[piece]
        if hi <= lo or hi > 1.0:
            if piece < 2:
                continue
            hi = 1.0
        if _cubic(c0, c1, c2, c3, hi) <= 0.0:
            # bisect on [lo, hi]: positive at lo, <= 0 at hi
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if mid <= lo or mid >= hi:
                    break
                if _cubic(c0, c1, c2, c3, mid) <= 0.0:
                    hi = mid
                else:
                    lo = mid
            return hi
        lo = hi
    return -1.0


@njit
def _bisect_outside(values, origin, spacing, sigma, sx, sy, sz, dx, dy, dz, lo, hi):
    """Bisection for ``sigma * value <= 0``: positive at ``lo``, <= 0 at ``hi``; returns hi."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if sigma * value(values, origin, spacing, sx + mid * dx, sy + mid * dy,
                         sz + mid * dz) <= 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@njit
def _trace_outside(values, origin, spacing, lipschitz, sigma, sx, sy, sz, dx, dy, dz, ta, tb):
    """First t in [ta, tb] where ``sigma *`` the extended value is <= 0, or -1.

    Sphere tracing (Hart 1996, "Sphere tracing", The Visual Computer 12): the
    extended value is ``lipschitz``-Lipschitz, so a step of ``g / (L |d|)`` cannot
    pass a root. Near a simple root the steps shrink geometrically, so each step
    also tries a secant probe 1.25 times the secant estimate ahead, accepted only
    when that is within 8 safe steps; a probe (or step) that lands on the other
    side is refined by bisection. A safe step below the ulp of t means the zero
    set is reached to rounding: a hit there. At most 10000 steps: a segment
    grazing the zero set that long counts as a miss.
    """
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    t = ta
    g = sigma * value(values, origin, spacing, sx + t * dx, sy + t * dy, sz + t * dz)
    if g <= 0.0:
        return t
    if length == 0.0:
        return -1.0
    for _ in range(10000):
        safe = g / (lipschitz * length)
        t_new = min(t + safe, tb)
        g_new = sigma * value(values, origin, spacing, sx + t_new * dx, sy + t_new * dy,
                              sz + t_new * dz)
        if g_new <= 0.0:
            return _bisect_outside(values, origin, spacing, sigma, sx, sy, sz, dx, dy, dz, t,
                                   t_new)
        if t_new == t:
            return t  # the safe step is below t's ulp: on the zero set to rounding
        if t_new >= tb:
            return -1.0
        if g_new < g:
            secant = g_new * (t_new - t) / (g - g_new)
            if secant <= 8.0 * g_new / (lipschitz * length):
                t_probe = min(t_new + 1.25 * secant, tb)
                g_probe = sigma * value(values, origin, spacing, sx + t_probe * dx,
                                        sy + t_probe * dy, sz + t_probe * dz)
                if g_probe <= 0.0:
                    return _bisect_outside(values, origin, spacing, sigma, sx, sy, sz, dx, dy,
                                           dz, t_new, t_probe)
        t, g = t_new, g_new
    return -1.0


@njit
def _outside_hit(values, origin, spacing, sx, sy, sz, dx, dy, dz, t):
    """``(t, -1, gradient)`` for a crossing found outside the grid box."""
    _, gx, gy, gz, _ = value_gradient(values, origin, spacing, sx + t * dx, sy + t * dy,
                                      sz + t * dz, True)
    return t, -1, gx, gy, gz


@njit
def _segment_first_crossing(values, origin, spacing, lipschitz, sx, sy, sz, dx, dy, dz):
    """First crossing of one segment: ``(t, cell, gx, gy, gz)``; ``t = inf`` on a miss.

    ``lipschitz > 0`` (a bound of the extended value's Lipschitz constant, given
    when some boundary node is <= 0, so the extension outside the box can
    vanish) also searches the parts of the segment outside the grid box, by
    :func:`_trace_outside`; with 0 they are skipped (the extension is positive).

    Cells are walked in order along the segment (Amanatides & Woo 1987, "A fast
    voxel traversal algorithm", Eurographics), each boundary parameter computed
    afresh from its integer index (no accumulated error). In each cell the
    interpolant along the segment is a cubic in the local parameter, solved by
    :func:`_first_root_in_cell`; cells whose eight node values all have the
    start's sign strictly are skipped (the interpolant is a convex combination).
    """
    shape = values.shape
    start_value, gx, gy, gz, cell = value_gradient(values, origin, spacing, sx, sy, sz, True)
    if start_value == 0.0:
        return 0.0, cell, gx, gy, gz
    sigma = 1.0 if start_value > 0.0 else -1.0
    # segment in grid units: u(t) = u0 + t du
    u0 = np.empty(3)
    du = np.empty(3)
    u0[0] = (sx - origin[0]) / spacing[0]
    u0[1] = (sy - origin[1]) / spacing[1]
    u0[2] = (sz - origin[2]) / spacing[2]
    du[0] = dx / spacing[0]
    du[1] = dy / spacing[1]
    du[2] = dz / spacing[2]
    t_in, t_out = 0.0, 1.0
    missed = False
    for a in range(3):
        last = shape[a] - 1.0
        if du[a] == 0.0:
            if u0[a] < 0.0 or u0[a] > last:
                missed = True
        else:
            ta = (0.0 - u0[a]) / du[a]
            tb = (last - u0[a]) / du[a]
            if ta > tb:
                ta, tb = tb, ta
            t_in = max(t_in, ta)
            t_out = min(t_out, tb)
    missed = missed or t_in > t_out
    if lipschitz > 0.0:
        before = 1.0 if missed else t_in
        if before > 0.0:
            t = _trace_outside(values, origin, spacing, lipschitz, sigma, sx, sy, sz, dx, dy, dz,
                               0.0, before)
            if t >= 0.0:
                return _outside_hit(values, origin, spacing, sx, sy, sz, dx, dy, dz, t)
    if missed:
        return np.inf, -1, 0.0, 0.0, 0.0
    index = np.empty(3, dtype=np.int64)
    step = np.empty(3, dtype=np.int64)
    for a in range(3):
        u = u0[a] + t_in * du[a]
        cell_a = int(np.floor(u))
        if du[a] < 0.0 and u == cell_a:
            cell_a -= 1  # on a node plane going down: the lower cell
        index[a] = min(max(cell_a, 0), shape[a] - 2)
        step[a] = 1 if du[a] > 0.0 else (-1 if du[a] < 0.0 else 0)
    t_cur = t_in
    for _ in range(shape[0] + shape[1] + shape[2] + 3):
        # parameter where the segment leaves the current cell along each axis
        t_next = t_out
        leave = -1
        for a in range(3):
            if step[a] != 0:
                boundary = index[a] + (1 if step[a] > 0 else 0)
                ta = (boundary - u0[a]) / du[a]
                if ta < t_next:
                    t_next = ta
                    leave = a
        t_end = max(t_next, t_cur)
        i, j, k = index[0], index[1], index[2]
        skip = True
        for di in range(2):
            for dj in range(2):
                for dk in range(2):
                    if sigma * values[i + di, j + dj, k + dk] <= 0.0:
                        skip = False
        if not skip:
            # local coordinates at both ends of the piece, the cubic in s in [0, 1]
            xa = u0[0] + t_cur * du[0] - i
            ya = u0[1] + t_cur * du[1] - j
            za = u0[2] + t_cur * du[2] - k
            ex = (u0[0] + t_end * du[0] - i) - xa
            ey = (u0[1] + t_end * du[1] - j) - ya
            ez = (u0[2] + t_end * du[2] - k) - za
            v000 = values[i, j, k]
            v100 = values[i + 1, j, k]
            v010 = values[i, j + 1, k]
            v110 = values[i + 1, j + 1, k]
            v001 = values[i, j, k + 1]
            v101 = values[i + 1, j, k + 1]
            v011 = values[i, j + 1, k + 1]
            v111 = values[i + 1, j + 1, k + 1]
            # phi = a0 + a1 x + a2 y + a3 z + a4 xy + a5 xz + a6 yz + a7 xyz
            a0 = v000
            a1 = v100 - v000
            a2 = v010 - v000
            a3 = v001 - v000
            a4 = v110 - v100 - v010 + v000
            a5 = v101 - v100 - v001 + v000
            a6 = v011 - v010 - v001 + v000
            a7 = v111 - v110 - v101 - v011 + v100 + v010 + v001 - v000
            # substitute x = xa + s ex, y = ya + s ey, z = za + s ez
            c0 = (a0 + a1 * xa + a2 * ya + a3 * za + a4 * xa * ya + a5 * xa * za
                  + a6 * ya * za + a7 * xa * ya * za)
            c1 = (a1 * ex + a2 * ey + a3 * ez + a4 * (xa * ey + ex * ya)
                  + a5 * (xa * ez + ex * za) + a6 * (ya * ez + ey * za)
                  + a7 * (ex * ya * za + xa * ey * za + xa * ya * ez))
            c2 = (a4 * ex * ey + a5 * ex * ez + a6 * ey * ez
                  + a7 * (ex * ey * za + ex * ya * ez + xa * ey * ez))
            c3 = a7 * ex * ey * ez
            s = _first_root_in_cell(sigma * c0, sigma * c1, sigma * c2, sigma * c3)
            if s >= 0.0:
                t = t_cur + s * (t_end - t_cur)
                fx = min(max(xa + s * ex, 0.0), 1.0)
                fy = min(max(ya + s * ey, 0.0), 1.0)
                fz = min(max(za + s * ez, 0.0), 1.0)
                gx, gy, gz = _cell_gradient(values, i, j, k, fx, fy, fz, spacing[0],
                                            spacing[1], spacing[2])
                cell = (i * (shape[1] - 1) + j) * (shape[2] - 1) + k
                return t, cell, gx, gy, gz
        if leave < 0 or t_next >= t_out:
            break
        index[leave] += step[leave]
        if index[leave] < 0 or index[leave] > shape[leave] - 2:
            break
        t_cur = t_end
    if lipschitz > 0.0 and t_out < 1.0:
        t = _trace_outside(values, origin, spacing, lipschitz, sigma, sx, sy, sz, dx, dy, dz,
                           t_out, 1.0)
        if t >= 0.0:
            return _outside_hit(values, origin, spacing, sx, sy, sz, dx, dy, dz, t)
    return np.inf, -1, 0.0, 0.0, 0.0


@njit
def _crossing_one(values, origin, spacing, lipschitz, starts, ends, p, out_t, out_cell,
                  out_normal):
    t, cell, gx, gy, gz = _segment_first_crossing(
        values, origin, spacing, lipschitz, starts[p, 0], starts[p, 1], starts[p, 2],
        ends[p, 0] - starts[p, 0], ends[p, 1] - starts[p, 1], ends[p, 2] - starts[p, 2])
    out_t[p] = t
    out_cell[p] = cell
    nx, ny, nz = _normalise(gx, gy, gz)
    out_normal[p, 0], out_normal[p, 1], out_normal[p, 2] = nx, ny, nz


def _first_crossings(values, origin, spacing, lipschitz, starts, ends, out_t, out_cell,
                    out_normal):
    """First crossing of each segment with the interpolated zero set.

    ``starts, ends (n, 3)``; ``out_t (n,)`` (inf on a miss), ``out_cell (n,)`` intp
    (-1 for a crossing outside the box), ``out_normal (n, 3)`` (unit gradient of the
    extended interpolant at the crossing). ``lipschitz``: see
    :func:`_segment_first_crossing`.
    """
    for p in prange(starts.shape[0]):
        _crossing_one(values, origin, spacing, lipschitz, starts, ends, p, out_t, out_cell,
                      out_normal)



@njit
def _eikonal_update(a, ha, b, hb, c, hc):
    """Upwind solution of |grad u| = 1 from neighbour values a, b, c with spacings.

    Zhao 2005, "A fast sweeping method for Eikonal equations", Math. Comp. 74,
    eq. (2.3)-(2.4), with a per-axis spacing: sort the neighbours, take the
    one-sided solution u = a1 + h1, and add dimensions while u exceeds the next
    neighbour: sum_m ((u - a_m) / h_m)^2 = 1.
    """
    # sort the three (value, spacing) pairs by value
    if a > b:
        a, b, ha, hb = b, a, hb, ha
    if b > c:
        b, c, hb, hc = c, b, hc, hb
    if a > b:
        a, b, ha, hb = b, a, hb, ha
    u = a + ha
    if u <= b:
        return u
    # two dimensions
    wa, wb = 1.0 / (ha * ha), 1.0 / (hb * hb)
    qa = wa + wb
    qb = a * wa + b * wb
    qc = a * a * wa + b * b * wb - 1.0
    u = (qb + np.sqrt(max(qb * qb - qa * qc, 0.0))) / qa
    if u <= c:
        return u
    wc = 1.0 / (hc * hc)
    qa += wc
    qb += c * wc
    qc += c * c * wc
    return (qb + np.sqrt(max(qb * qb - qa * qc, 0.0))) / qa


@njit
def reinitialize(phi, hx, hy, hz, max_rounds, tolerance):
    """Unsigned distance to the zero set of ``phi (nx, ny, nz)`` by fast sweeping.

    Nodes with value 0 get 0; nodes with a neighbour of strictly the other sign
    keep the distance to the interface located linearly along the grid edges
    (per axis ``h phi_i / (phi_i - phi_j)``, the nearest on each side, combined
    as the distance to the plane through those points:
    ``1 / sqrt(sum_axes 1 / d_a^2)``); they are never changed. Every
    other node is swept in the 8 orders of Zhao 2005 until no value changes by
    more than ``tolerance`` in a round of sweeps (or ``max_rounds`` rounds),
    skipping nodes none of whose neighbours changed (locking, Bak et al. 2010).
    Returns ``(distance (nx, ny, nz), rounds)``; distances stay inf when phi
    has no sign change.
    """
    nx, ny, nz = phi.shape
    distance = np.full((nx, ny, nz), np.inf)
    fixed = np.zeros((nx, ny, nz), dtype=np.bool_)
    spacing = (hx, hy, hz)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                value = phi[i, j, k]
                if value == 0.0:
                    distance[i, j, k] = 0.0
                    fixed[i, j, k] = True
                    continue
                inverse = 0.0
                for a in range(3):
                    best = np.inf
                    for side in (-1, 1):
                        ii, jj, kk = i, j, k
                        if a == 0:
                            ii += side
                        elif a == 1:
                            jj += side
                        else:
                            kk += side
                        if ii < 0 or jj < 0 or kk < 0 or ii >= nx or jj >= ny or kk >= nz:
                            continue
                        other = phi[ii, jj, kk]
                        # a strict sign change; a zero neighbour is itself fixed at 0,
                        # and the sweep gives this node a better value than h
                        if (value > 0.0) != (other > 0.0) and other != 0.0:
                            best = min(best, spacing[a] * value / (value - other))
                    if best < np.inf:
                        inverse += 1.0 / (best * best)
                if inverse > 0.0:
                    distance[i, j, k] = 1.0 / np.sqrt(inverse)
                    fixed[i, j, k] = True
    # locking (Bak, McLaughlin & Renzi 2010, "Some improvements for the fast sweeping
    # method", SIAM J. Sci. Comput. 32): a node is updated only when a neighbour changed
    # by more than the tolerance since its last update
    active = ~fixed
    rounds = 0
    for _ in range(max_rounds):
        rounds += 1
        change = 0.0
        for order in range(8):
            i0, i1, di = (0, nx, 1) if order & 1 == 0 else (nx - 1, -1, -1)
            j0, j1, dj = (0, ny, 1) if order & 2 == 0 else (ny - 1, -1, -1)
            k0, k1, dk = (0, nz, 1) if order & 4 == 0 else (nz - 1, -1, -1)
            for i in range(i0, i1, di):
                for j in range(j0, j1, dj):
                    for k in range(k0, k1, dk):
                        if not active[i, j, k]:
                            continue
                        active[i, j, k] = False
                        a = np.inf
                        if i > 0:
                            a = distance[i - 1, j, k]
                        if i < nx - 1:
                            a = min(a, distance[i + 1, j, k])
                        b = np.inf
                        if j > 0:
                            b = distance[i, j - 1, k]
                        if j < ny - 1:
                            b = min(b, distance[i, j + 1, k])
                        c = np.inf
                        if k > 0:
                            c = distance[i, j, k - 1]
                        if k < nz - 1:
                            c = min(c, distance[i, j, k + 1])
                        if a == np.inf and b == np.inf and c == np.inf:
                            continue
                        u = _eikonal_update(a, hx, b, hy, c, hz)
                        old = distance[i, j, k]
                        if u < old:
                            distance[i, j, k] = u
                            decrease = old - u  # inf when old was inf
                            change = max(change, decrease)
                            if decrease > tolerance:
                                if i > 0:
                                    active[i - 1, j, k] = not fixed[i - 1, j, k]
                                if i < nx - 1:
                                    active[i + 1, j, k] = not fixed[i + 1, j, k]
                                if j > 0:
                                    active[i, j - 1, k] = not fixed[i, j - 1, k]
                                if j < ny - 1:
                                    active[i, j + 1, k] = not fixed[i, j + 1, k]
                                if k > 0:
                                    active[i, j, k - 1] = not fixed[i, j, k - 1]
                                if k < nz - 1:
                                    active[i, j, k + 1] = not fixed[i, j, k + 1]
        if change <= tolerance:
            break
    return distance, rounds


# Each batched kernel twice, on one thread (``<name>_serial``, for small batches: no thread
# start-up) and in parallel (``<name>``), from one source.
evaluate_serial, evaluate = serial_and_parallel(_evaluate)
evaluate_contains_serial, evaluate_contains = serial_and_parallel(_evaluate_contains)
evaluate_normal_serial, evaluate_normal = serial_and_parallel(_evaluate_normal)
closest_points_serial, closest_points = serial_and_parallel(_closest_points)
first_crossings_serial, first_crossings = serial_and_parallel(_first_crossings)
