"""Kernels of the analytic primitives (Plane, Sphere, Box, Cylinder, Capsule).

Every query of a primitive is a few dozen floating-point operations per point, so the
batched loops are numba kernels (one fused pass, no temporaries; ``prange`` over chunks of
``CHUNK`` points, each chunk with its own small scratch arrays). The scalar ``@njit``
helpers below (``norm3``, ``ball_interval``, ``slab_interval``, ``first_hit``) are the
closed forms shared by all of them. A Sphere is a Capsule whose axis is a point (identity
frame, half length 0), so it runs the capsule kernels.

Conventions
-----------
A *local frame* is a ``(3, 3)`` float64 matrix ``frame`` whose columns are orthonormal
axes in world coordinates: ``world = origin + frame @ local`` and
``local = frame.T @ (world - origin)``.

A *line interval* ``(entry, leave)`` is the range of segment parameters ``t`` (the line
``start + t * (end - start)``, unbounded in ``t``) where the line lies in a closed convex
solid; an empty interval is ``entry = inf, leave = -inf``.

``KERNELS[name]`` holds each batched kernel compiled twice, ``(serial, parallel)``; the
NumPy drivers in ``geom/_primitive.py`` pick the serial one below ``PARALLEL_MIN_ROWS``
rows (the thread pool's start-up costs more than small batches).
The module-level names (``box_points``, ...) are the parallel dispatchers.

The point kernels write ``distances[i]`` always, ``closest[i]`` when ``want_closest`` and
``normals[i]`` when ``want_normal`` (pass ``(0, 3)`` arrays for the unwanted ones). The
segment kernels write ``hit, t, point, normal`` with the miss sentinels (False, inf, NaN).

The small NumPy set-up helpers the classes use in their constructors and the drivers that
allocate the result arrays live in ``geom/_primitive.py``: kernels import no result type.

Notes
-----
Distances use ``norm3``, which rescales, so tiny and huge scenes (1e-300 to 1e300) get
accurate distances. The quadratics of ``ball_interval`` rescale (by a power of two) a scene
whose largest coordinate offset is beyond [2**-64, 2**64]; a single segment mixing
magnitudes more than about 1e150 apart (a 1e-100 long segment 1e100 from the centre) may
lose its crossing to underflow.
"""

import math

import numpy as np

from .._jit import njit, prange
from .._jit import serial_and_parallel as _serial_and_parallel

__all__ = [
    "START",
    "ENTRY",
    "LEAVE",
    "norm3",
    "ball_interval",
    "slab_interval",
    "first_hit",
    "plane_points",
    "plane_segments",
    "box_points",
    "box_segments",
    "cylinder_points",
    "cylinder_segments",
    "capsule_points",
    "capsule_segments",
]

# kinds of first crossing returned by first_hit
START, ENTRY, LEAVE = 0, 1, 2
CHUNK = 2048
INF = np.inf


# ---- scalar closed forms ------------------------------------------------------------


@njit
def norm3(x, y, z):
    """``sqrt(x^2 + y^2 + z^2)``, rescaled when the sum would overflow or underflow."""
    s = x * x + y * y + z * z
    if s >= 1e-290 and s < 1e300:
        return math.sqrt(s)
    scale = max(abs(x), abs(y), abs(z))
    if scale == 0.0:
        return 0.0
    x, y, z = x / scale, y / scale, z / scale
    return scale * math.sqrt(x * x + y * y + z * z)


# ball_interval rescales scenes whose largest offset lies outside [_SCALE_BELOW, _SCALE_ABOVE]
_SCALE_ABOVE = 2.0**64
_SCALE_BELOW = 2.0**-64


@njit
def ball_interval(mx, my, mz, dx, dy, dz, radius):
    """Line interval of the closed ball ``|x| <= radius``; the line is ``m + t d``.

    With ``mz = dz = 0`` on the radial coordinates this is an infinite cylinder.

    The quadratic ``a t^2 + 2 b t + c = 0`` (``a = d.d``, ``b = m.d``,
    ``c = m.m - r^2``) is solved in the cancellation-free forms of Haines, Guenther and
    Akenine-Moeller, "Precision Improvements for Ray/Sphere Intersection" (Ray Tracing
    Gems, 2019, ch. 7): ``c = (|m| - r)(|m| + r)`` and ``b^2 - a c = a (r - |l|)(r + |l|)``
    with ``l = m - (b / a) d`` the line's point nearest the centre. The roots use the
    stable pair ``q = -(b + sign(b) sqrt(disc))``, ``t1 = q / a``, ``t2 = c / q`` (Press et
    al., Numerical Recipes, 3rd ed., section 5.6), so neither root suffers cancellation
    and a start on the sphere (``c = 0``) gives the root 0 exactly.

    Returns
    -------
    entry, leave : float
        ``(-inf, inf)`` for a zero direction whose start is in the ball, ``(inf, -inf)``
        when the line misses.
    """
    # t does not change when the whole problem is scaled: bring huge or tiny scenes to
    # magnitude 1 so that the products below neither overflow nor underflow. ``disc`` is a
    # fourth power of the scale, so anything beyond 2**+-64 is scaled (the former 1e+-100
    # left 1e77 .. 1e100 and 1e-100 .. 1e-77 to overflow and underflow: missed crossings and
    # NaN t); by a power of two, so the scaling itself is exact
    scale = max(max(abs(mx), abs(my)), max(abs(mz), abs(dx)))
    scale = max(max(scale, abs(dy)), max(abs(dz), radius))
    if scale > _SCALE_ABOVE or (0.0 < scale < _SCALE_BELOW):
        factor = math.ldexp(1.0, -math.frexp(scale)[1])
        mx, my, mz = mx * factor, my * factor, mz * factor
        dx, dy, dz = dx * factor, dy * factor, dz * factor
        radius = radius * factor
    a = dx * dx + dy * dy + dz * dz
    b = mx * dx + my * dy + mz * dz
    offset = norm3(mx, my, mz)
    if a == 0.0:
        if offset <= radius:
            return -INF, INF
        return INF, -INF
    c = (offset - radius) * (offset + radius)
    f = b / a
    nearest = norm3(mx - f * dx, my - f * dy, mz - f * dz)
    disc = a * (radius - nearest) * (radius + nearest)
    if disc < 0.0:
        return INF, -INF
    q = -(b + math.copysign(math.sqrt(disc), b))
    t1 = q / a
    t2 = c / q if q != 0.0 else t1
    return min(t1, t2), max(t1, t2)


@njit
def slab_interval(start, direction, half_width):
    """Line interval of the closed slab ``|x| <= half_width`` along one coordinate.

    ``(-inf, inf)`` for a line parallel to the slab inside it (its boundary included),
    ``(inf, -inf)`` for one parallel outside it. The signs are exact: ``half_width -
    start`` and the division keep their true signs in floating point.
    """
    if direction == 0.0:
        if abs(start) <= half_width:
            return -INF, INF
        return INF, -INF
    to_low = (-half_width - start) / direction
    to_high = (half_width - start) / direction
    return min(to_low, to_high), max(to_low, to_high)


@njit
def first_hit(start_distance, end_distance, entry, leave, slides):
    """First crossing of a segment with the surface of a closed convex solid.

    Parameters
    ----------
    start_distance, end_distance : float
        Signed distances of the start and end (negative inside).
    entry, leave : float
        The line interval of the solid.
    slides : bool
        The segment has nonzero length, starts on the surface and lies in the plane of
        every flat face its start touches: it does not hit at ``t = 0`` (docs/contracts.md,
        "Hits") but where it leaves the solid, if within the segment.

    Returns
    -------
    kind : int
        ``START`` (the start lies on the surface: t = 0), ``ENTRY`` or ``LEAVE`` (the
        line's entry into or exit from the solid), -1 on a miss.
    t : float
        In [0, 1] on a hit, inf on a miss.

    Notes
    -----
    End points that differ in being strictly inside always give a hit, and so does a
    segment from outside to an end on the surface: ``t`` is clipped to [0, 1] so that
    rounding in the interval can never turn such a crossing into a miss. Both ends
    strictly inside cannot cross the surface of a convex solid. Segments with both
    ends outside hit when the computed interval meets [0, 1] (tangent touches of curved
    surfaces are decided by rounding).
    """
    if start_distance == 0.0:
        if not slides:
            return START, 0.0
        if entry <= leave and leave <= 1.0:
            return LEAVE, max(leave, 0.0)
        return -1, INF
    if start_distance < 0.0:
        if end_distance >= 0.0:
            return LEAVE, min(max(leave, 0.0), 1.0)
        return -1, INF
    if end_distance <= 0.0 or (entry <= leave and entry <= 1.0 and leave >= 0.0):
        return ENTRY, min(max(entry, 0.0), 1.0)
    return -1, INF


@njit
def _to_local(point, origin, frame, out):
    dx = point[0] - origin[0]
    dy = point[1] - origin[1]
    dz = point[2] - origin[2]
    for k in range(3):
        out[k] = dx * frame[0, k] + dy * frame[1, k] + dz * frame[2, k]


@njit
def _write_world_point(local, frame, origin, out):
    for k in range(3):
        out[k] = origin[k] + (
            local[0] * frame[k, 0] + local[1] * frame[k, 1] + local[2] * frame[k, 2]
        )


@njit
def _write_world_unit(x, y, z, fallback_x, fallback_y, fallback_z, frame, out):
    """Write ``frame @ unit(x, y, z)`` (the fallback, a unit vector, for a zero vector)."""
    length = norm3(x, y, z)
    if length == 0.0:
        x, y, z = fallback_x, fallback_y, fallback_z
    else:
        x, y, z = x / length, y / length, z / length
    for k in range(3):
        out[k] = frame[k, 0] * x + frame[k, 1] * y + frame[k, 2] * z


@njit
def _write_segment_point(start, end, t, out):
    for k in range(3):
        out[k] = start[k] + t * (end[k] - start[k])


@njit
def _write_miss(hit, t, point, normal, i):
    hit[i] = False
    t[i] = INF
    for k in range(3):
        point[i, k] = np.nan
        normal[i, k] = np.nan


@njit
def _sign(x):
    return 1.0 if x >= 0.0 else -1.0


# ---- compiling the batched kernels ----------------------------------------------------

# Below this many rows a kernel runs serially: launching numba's thread pool costs far more
# than the work for small batches (measured 30 ms per call on a loaded 2-core machine).
PARALLEL_MIN_ROWS = 20000


# ---- plane ----------------------------------------------------------------------------


@njit
def _plane_distance(point, origin, normal):
    return ((point[0] - origin[0]) * normal[0] + (point[1] - origin[1]) * normal[1]
            + (point[2] - origin[2]) * normal[2])


def plane_points(points, origin, normal, want_closest, want_normal, distances, closest,
                 normals):
    """Signed distance ``(x - origin) . normal``, projection and normal of a plane."""
    n = points.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            distance = _plane_distance(points[i], origin, normal)
            distances[i] = distance
            for k in range(3):
                if want_closest:
                    closest[i, k] = points[i, k] - distance * normal[k]
                if want_normal:
                    normals[i, k] = normal[k]


def plane_segments(starts, ends, origin, normal, hit, t, point, normal_out):
    """First crossings of segments with a plane: ``t = d0 / (d0 - d1)``.

    A start on the plane hits at t = 0, unless the segment lies in the plane (both ends
    at distance 0, nonzero length); a zero-length segment hits when its point is on it.
    """
    n = starts.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            d0 = _plane_distance(starts[i], origin, normal)
            d1 = _plane_distance(ends[i], origin, normal)
            zero_length = (starts[i, 0] == ends[i, 0] and starts[i, 1] == ends[i, 1]
                           and starts[i, 2] == ends[i, 2])
            if d0 == 0.0 and (d1 != 0.0 or zero_length):
                ti = 0.0
            elif (d0 < 0.0 and d1 >= 0.0) or (d0 > 0.0 and d1 <= 0.0):
                ti = min(max(d0 / (d0 - d1), 0.0), 1.0)
            else:
                _write_miss(hit, t, point, normal_out, i)
                continue
            hit[i] = True
            t[i] = ti
            _write_segment_point(starts[i], ends[i], ti, point[i])
            for k in range(3):
                normal_out[i, k] = normal[k]


# ---- box ------------------------------------------------------------------------------


@njit
def _box_local_distance(local, half):
    e0 = abs(local[0]) - half[0]
    e1 = abs(local[1]) - half[1]
    e2 = abs(local[2]) - half[2]
    largest = max(e0, max(e1, e2))
    if largest > 0.0:
        return norm3(max(e0, 0.0), max(e1, 0.0), max(e2, 0.0))
    return largest


@njit
def _box_nearest_face(local, half):
    """Axis of the face nearest an inside point: first of x, y, z on ties."""
    best = 0
    largest = abs(local[0]) - half[0]
    for k in range(1, 3):
        excess = abs(local[k]) - half[k]
        if excess > largest:
            best, largest = k, excess
    return best


@njit
def _box_local_normal(local, half, weights):
    """Write the unnormalised gradient direction of the box distance at ``local``."""
    largest = _box_local_distance(local, half)
    for k in range(3):
        excess = abs(local[k]) - half[k]
        if largest > 0.0:
            weights[k] = local[k] - min(max(local[k], -half[k]), half[k])
        elif largest == 0.0:
            weights[k] = _sign(local[k]) if excess == 0.0 else 0.0
        else:
            weights[k] = 0.0
    if largest < 0.0:
        k = _box_nearest_face(local, half)
        weights[k] = _sign(local[k])


def box_points(points, center, rotation, half, want_closest, want_normal, distances, closest,
               normals):
    """Signed distance, closest surface point and normal of a box (see :class:`geom.Box`)."""
    n = points.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local = np.empty(3)
        scratch = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(points[i], center, rotation, local)
            distance = _box_local_distance(local, half)
            distances[i] = distance
            if want_closest:
                for k in range(3):
                    scratch[k] = min(max(local[k], -half[k]), half[k])
                if distance < 0.0:
                    k = _box_nearest_face(local, half)
                    scratch[k] = _sign(local[k]) * half[k]
                _write_world_point(scratch, rotation, center, closest[i])
            if want_normal:
                _box_local_normal(local, half, scratch)
                _write_world_unit(scratch[0], scratch[1], scratch[2], 1.0, 0.0, 0.0,
                                  rotation, normals[i])


def box_segments(starts, ends, center, rotation, half, hit, t, point, normal):
    """First crossings of segments with a box (slab test in local coordinates)."""
    n = starts.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local_start = np.empty(3)
        local_end = np.empty(3)
        direction = np.empty(3)
        low = np.empty(3)
        high = np.empty(3)
        weights = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(starts[i], center, rotation, local_start)
            _to_local(ends[i], center, rotation, local_end)
            entry, leave = -INF, INF
            moving = False
            for k in range(3):
                direction[k] = local_end[k] - local_start[k]
                low[k], high[k] = slab_interval(local_start[k], direction[k], half[k])
                entry = max(entry, low[k])
                leave = min(leave, high[k])
                moving = moving or direction[k] != 0.0
            start_distance = _box_local_distance(local_start, half)
            slides = start_distance == 0.0 and moving
            for k in range(3):
                if abs(local_start[k]) - half[k] == 0.0 and direction[k] != 0.0:
                    slides = False  # crosses a face it touches
            kind, ti = first_hit(start_distance, _box_local_distance(local_end, half), entry,
                                 leave, slides)
            if kind < 0:
                _write_miss(hit, t, point, normal, i)
                continue
            # faces touched at the hit: those whose slab boundary is reached at t (entering
            # or leaving the slab: a segment grazing an edge does both), plus the faces whose
            # plane the whole segment lies in; at t = 0, the faces the start touches
            total = 0.0
            for k in range(3):
                touching = abs(local_start[k]) - half[k] == 0.0
                weights[k] = 0.0
                if kind == START or direction[k] == 0.0:
                    if touching:
                        weights[k] = _sign(local_start[k])
                else:
                    toward = 1.0 if direction[k] > 0.0 else -1.0
                    if low[k] == ti:
                        weights[k] -= toward
                    if high[k] == ti:
                        weights[k] += toward
                total += abs(weights[k])
            if total == 0.0:  # rounding moved t off every slab boundary: use the hit point
                for k in range(3):
                    local_end[k] = local_start[k] + ti * direction[k]
                _box_local_normal(local_end, half, weights)
            hit[i] = True
            t[i] = ti
            _write_segment_point(starts[i], ends[i], ti, point[i])
            _write_world_unit(weights[0], weights[1], weights[2], 1.0, 0.0, 0.0, rotation,
                              normal[i])


# ---- cylinder -------------------------------------------------------------------------


@njit
def _cylinder_excess(local, radius, half_length):
    """``(dr, dz)``: radial and axial excess, positive outside, 0 on the surface."""
    return norm3(local[0], local[1], 0.0) - radius, abs(local[2]) - half_length


@njit
def _cylinder_distance(radial, axial):
    largest = max(radial, axial)
    if largest > 0.0:
        return norm3(max(radial, 0.0), max(axial, 0.0), 0.0)
    return largest


@njit
def _radial_unit(local):
    """Unit radial direction ``(ux, uy)`` in local coordinates; ``v1 = (1, 0)`` on the axis."""
    rho = norm3(local[0], local[1], 0.0)
    if rho == 0.0:
        return 1.0, 0.0
    return local[0] / rho, local[1] / rho


@njit
def _cylinder_local_normal(local, radius, half_length):
    """Unnormalised gradient direction of the cylinder distance at ``local``."""
    radial, axial = _cylinder_excess(local, radius, half_length)
    largest = max(radial, axial)
    if largest > 0.0:
        side, cap = max(radial, 0.0), max(axial, 0.0)
    elif largest == 0.0:
        side = 1.0 if radial == 0.0 else 0.0
        cap = 1.0 if axial == 0.0 else 0.0
    elif axial >= radial:  # inside: the cap on ties
        side, cap = 0.0, 1.0
    else:
        side, cap = 1.0, 0.0
    ux, uy = _radial_unit(local)
    return side * ux, side * uy, cap * _sign(local[2])


def cylinder_points(points, middle, frame, radius, half_length, want_closest, want_normal,
                    distances, closest, normals):
    """Signed distance, closest surface point and normal of a capped cylinder."""
    n = points.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local = np.empty(3)
        surface = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(points[i], middle, frame, local)
            radial, axial = _cylinder_excess(local, radius, half_length)
            distance = _cylinder_distance(radial, axial)
            distances[i] = distance
            if want_closest:
                ux, uy = _radial_unit(local)
                surface[0], surface[1] = local[0], local[1]
                surface[2] = min(max(local[2], -half_length), half_length)
                if radial > 0.0 or (distance < 0.0 and axial < radial):
                    surface[0], surface[1] = radius * ux, radius * uy
                elif distance < 0.0:
                    surface[2] = _sign(local[2]) * half_length
                _write_world_point(surface, frame, middle, closest[i])
            if want_normal:
                x, y, z = _cylinder_local_normal(local, radius, half_length)
                _write_world_unit(x, y, z, 0.0, 0.0, 1.0, frame, normals[i])


def cylinder_segments(starts, ends, middle, frame, radius, half_length, hit, t, point, normal):
    """First crossings of segments with a capped cylinder (radial quadratic and cap slab)."""
    n = starts.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local_start = np.empty(3)
        local_end = np.empty(3)
        direction = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(starts[i], middle, frame, local_start)
            _to_local(ends[i], middle, frame, local_end)
            for k in range(3):
                direction[k] = local_end[k] - local_start[k]
            radial_in, radial_out = ball_interval(
                local_start[0], local_start[1], 0.0, direction[0], direction[1], 0.0, radius
            )
            axial_in, axial_out = slab_interval(local_start[2], direction[2], half_length)
            entry, leave = max(radial_in, axial_in), min(radial_out, axial_out)
            radial0, axial0 = _cylinder_excess(local_start, radius, half_length)
            start_distance = _cylinder_distance(radial0, axial0)
            radial1, axial1 = _cylinder_excess(local_end, radius, half_length)
            # a zero radial direction is parallel to the side, a zero axial one to the caps
            along_side = direction[0] == 0.0 and direction[1] == 0.0
            along_caps = direction[2] == 0.0
            on_side, on_cap = radial0 == 0.0, axial0 == 0.0
            slides = (start_distance == 0.0 and not (along_side and along_caps)
                      and (along_side or not on_side) and (along_caps or not on_cap))
            kind, ti = first_hit(start_distance, _cylinder_distance(radial1, axial1), entry,
                                 leave, slides)
            if kind < 0:
                _write_miss(hit, t, point, normal, i)
                continue
            # parts touched at the hit: those whose interval boundary is reached at t (a
            # segment grazing the rim enters one and leaves the other there), plus the parts
            # the whole segment lies in; at t = 0, the parts the start touches
            toward = 1.0 if direction[2] > 0.0 else -1.0
            cap_sign = _sign(local_start[2])
            if kind == START:
                side, cap = on_side, on_cap
            else:
                side = (along_side and on_side) or (
                    not along_side and (radial_in == ti or radial_out == ti))
                entering_cap = not along_caps and axial_in == ti
                leaving_cap = not along_caps and axial_out == ti
                cap = (along_caps and on_cap) or entering_cap or leaving_cap
                if not (along_caps and on_cap):
                    cap_sign = -toward if entering_cap else toward
            for k in range(3):
                local_end[k] = local_start[k] + ti * direction[k]  # the hit, local
            if side or cap:
                ux, uy = _radial_unit(local_end)
                side_weight = 1.0 if side else 0.0
                x, y = side_weight * ux, side_weight * uy
                z = cap_sign if cap else 0.0
            else:  # rounding moved t off every boundary: use the hit point's normal
                x, y, z = _cylinder_local_normal(local_end, radius, half_length)
            hit[i] = True
            t[i] = ti
            _write_segment_point(starts[i], ends[i], ti, point[i])
            _write_world_unit(x, y, z, 0.0, 0.0, 1.0, frame, normal[i])


# ---- capsule (and sphere) -------------------------------------------------------------


@njit
def _capsule_offset(local, half_length):
    """Local offset from the nearest axis point (Ericson, Real-Time Collision Detection,
    5.1.2: clamp the axial coordinate to the segment)."""
    return local[0], local[1], local[2] - min(max(local[2], -half_length), half_length)


def capsule_points(points, middle, frame, radius, half_length, want_closest, want_normal,
                   distances, closest, normals):
    """Signed distance, closest surface point and normal of a capsule (or a sphere)."""
    n = points.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(points[i], middle, frame, local)
            x, y, z = _capsule_offset(local, half_length)
            length = norm3(x, y, z)
            distances[i] = length - radius
            if want_normal or want_closest:
                if length == 0.0:
                    ux, uy, uz = 1.0, 0.0, 0.0  # on the axis: v1
                else:
                    ux, uy, uz = x / length, y / length, z / length
                if want_normal:
                    _write_world_unit(ux, uy, uz, 1.0, 0.0, 0.0, frame, normals[i])
                if want_closest:
                    # closest = point + frame @ (radius * u - offset)
                    dx, dy, dz = radius * ux - x, radius * uy - y, radius * uz - z
                    for k in range(3):
                        closest[i, k] = points[i, k] + (
                            frame[k, 0] * dx + frame[k, 1] * dy + frame[k, 2] * dz)


@njit
def _capsule_distance(local, radius, half_length):
    x, y, z = _capsule_offset(local, half_length)
    return norm3(x, y, z) - radius


def capsule_segments(starts, ends, middle, frame, radius, half_length, hit, t, point, normal):
    """First crossings of segments with a capsule: hull of the finite cylinder's and the
    two end balls' line intervals (the capsule is their convex union)."""
    n = starts.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        local_start = np.empty(3)
        local_end = np.empty(3)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _to_local(starts[i], middle, frame, local_start)
            _to_local(ends[i], middle, frame, local_end)
            dx = local_end[0] - local_start[0]
            dy = local_end[1] - local_start[1]
            dz = local_end[2] - local_start[2]
            sx, sy, sz = local_start[0], local_start[1], local_start[2]
            radial_in, radial_out = ball_interval(sx, sy, 0.0, dx, dy, 0.0, radius)
            axial_in, axial_out = slab_interval(sz, dz, half_length)
            entry, leave = max(radial_in, axial_in), min(radial_out, axial_out)
            if entry > leave:
                entry, leave = INF, -INF
            for cap in (-half_length, half_length):
                ball_in, ball_out = ball_interval(sx, sy, sz - cap, dx, dy, dz, radius)
                entry, leave = min(entry, ball_in), max(leave, ball_out)
            kind, ti = first_hit(
                _capsule_distance(local_start, radius, half_length),
                _capsule_distance(local_end, radius, half_length),
                entry, leave, False,
            )
            if kind < 0:
                _write_miss(hit, t, point, normal, i)
                continue
            hit[i] = True
            t[i] = ti
            _write_segment_point(starts[i], ends[i], ti, point[i])
            # the normal at the hit point (smooth surface)
            _to_local(point[i], middle, frame, local_end)
            x, y, z = _capsule_offset(local_end, half_length)
            _write_world_unit(x, y, z, 1.0, 0.0, 0.0, frame, normal[i])


KERNELS = {
    name: _serial_and_parallel(function)
    for name, function in [
        ("plane_points", plane_points),
        ("plane_segments", plane_segments),
        ("box_points", box_points),
        ("box_segments", box_segments),
        ("cylinder_points", cylinder_points),
        ("cylinder_segments", cylinder_segments),
        ("capsule_points", capsule_points),
        ("capsule_segments", capsule_segments),
    ]
}
# the public names are the parallel dispatchers (``.py_func`` is the plain Python version)
plane_points, plane_segments = KERNELS["plane_points"][1], KERNELS["plane_segments"][1]
box_points, box_segments = KERNELS["box_points"][1], KERNELS["box_segments"][1]
cylinder_points = KERNELS["cylinder_points"][1]
cylinder_segments = KERNELS["cylinder_segments"][1]
capsule_points = KERNELS["capsule_points"][1]
capsule_segments = KERNELS["capsule_segments"][1]
