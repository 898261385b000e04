"""Closed forms shared by the analytic primitives (Plane, Sphere, Box, Cylinder, Capsule).

These are vectorised NumPy functions over ``(n, k)`` float64 arrays rather than numba
kernels: every query of a primitive is a handful of arithmetic operations per point, so
NumPy's whole-array operations are already memory bound and a compiled loop would only
add compile time (measured: see the primitives report). Nothing here validates input; the
public classes do that once.

Conventions
-----------
A *local frame* is a ``(3, 3)`` float64 matrix ``frame`` whose columns are orthonormal
axes in world coordinates: ``world = origin + frame @ local``, so a batch converts as
``local = (points - origin) @ frame`` and ``world = origin + local @ frame.T``.

A *line interval* ``(entry, leave)`` is the range of segment parameters ``t`` (the line
``start + t * (end - start)``, unbounded in ``t``) where the line lies in a closed convex
solid; an empty interval is ``entry = inf, leave = -inf``.
"""

import numpy as np

__all__ = [
    "row_norms",
    "row_dots",
    "row_max",
    "row_min",
    "to_local",
    "to_world",
    "unit_rows",
    "unit_vector",
    "perpendicular_frame",
    "orthonormal_rotation",
    "ball_interval",
    "slab_interval",
    "convex_first_hit",
    "pad_bounds",
    "START",
    "ENTRY",
    "LEAVE",
]

# kinds of first crossing returned by convex_first_hit
START, ENTRY, LEAVE = 0, 1, 2


def row_norms(vectors):
    """Euclidean norms of the rows of ``vectors (n, k)`` without overflow or underflow.

    ``sqrt(sum(v**2))`` for most rows; rows whose sum of squares overflows or falls
    below the normal range (coordinates beyond about 1e154 or below 1e-154) are redone
    with ``numpy.hypot``, which scales internally.

    Returns
    -------
    (n,) float64
    """
    with np.errstate(over="ignore", under="ignore"):
        squares = row_dots(vectors, vectors)
    norms = np.sqrt(squares)
    tiny = np.flatnonzero(squares < 1e-290)
    unsafe = np.concatenate(
        [np.flatnonzero(~(squares < 1e300)), tiny[np.any(vectors[tiny] != 0.0, axis=1)]]
    )
    if unsafe.size:
        rows = vectors[unsafe]
        exact = np.abs(rows[:, 0])
        for column in range(1, vectors.shape[1]):
            exact = np.hypot(exact, rows[:, column])
        norms[unsafe] = exact
    return norms


def row_dots(a, b):
    """Row-wise dot products of ``a`` and ``b`` (n, k), written out column by column."""
    dots = a[:, 0] * b[:, 0]
    for column in range(1, a.shape[1]):
        dots += a[:, column] * b[:, column]
    return dots


def row_max(values):
    """Row maxima of ``values (n, k)`` for small ``k`` (faster than ``max(axis=1)``)."""
    largest = values[:, 0].copy()
    for column in range(1, values.shape[1]):
        np.maximum(largest, values[:, column], out=largest)
    return largest


def row_min(values):
    """Row minima of ``values (n, k)`` for small ``k``."""
    smallest = values[:, 0].copy()
    for column in range(1, values.shape[1]):
        np.minimum(smallest, values[:, column], out=smallest)
    return smallest


def to_local(points, origin, frame):
    """``(points - origin) @ frame`` (n, 3) as three column sums.

    Written out instead of a matrix product so that it never goes through a
    multi-threaded BLAS (slow on a loaded machine) and rounds the same way for every
    query of a shape.
    """
    offsets = points - origin
    return (
        offsets[:, 0:1] * frame[0] + offsets[:, 1:2] * frame[1] + offsets[:, 2:3] * frame[2]
    )


def to_world(local, frame, origin=None):
    """``origin + local @ frame.T`` (n, 3) (directions when ``origin`` is None)."""
    world = local[:, 0:1] * frame[:, 0] + local[:, 1:2] * frame[:, 1] + local[:, 2:3] * frame[:, 2]
    if origin is not None:
        world += origin
    return world


def unit_rows(vectors, fallback):
    """Rows of ``vectors (n, 3)`` scaled to unit length; zero rows become ``fallback``.

    Parameters
    ----------
    vectors : (n, 3) float64
    fallback : (3,) or (n, 3) float64
        Unit vector(s) used where a row is exactly zero.

    Returns
    -------
    (n, 3) float64, never NaN for finite input.
    """
    norms = row_norms(vectors)
    zero = norms == 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        units = vectors / np.where(zero, 1.0, norms)[:, None]
    if np.any(zero):
        units[zero] = np.broadcast_to(fallback, vectors.shape)[zero]
    return units


def unit_vector(vector, name):
    """A ``(3,)`` vector scaled to unit length; ``ValueError`` naming ``name`` if it is zero."""
    scale = np.max(np.abs(vector))
    if not scale > 0:
        raise ValueError(f"{name} must be a nonzero vector, got {vector.tolist()}")
    scaled = vector / scale  # scaling first avoids underflow of tiny vectors
    return scaled / np.sqrt(scaled @ scaled)


def perpendicular_frame(axis):
    """A deterministic right-handed orthonormal frame whose third column is ``axis``.

    The first column is ``axis x e_k`` normalised, with ``e_k`` the coordinate axis least
    aligned with ``axis`` (the first such one on ties), the second completes the frame.

    Parameters
    ----------
    axis : (3,) float64, unit length

    Returns
    -------
    (3, 3) float64: columns ``(v1, v2, axis)``.
    """
    least = int(np.argmin(np.abs(axis)))
    basis = np.zeros(3)
    basis[least] = 1.0
    first = np.cross(axis, basis)
    first /= np.sqrt(first @ first)
    second = np.cross(axis, first)
    second /= np.sqrt(second @ second)
    return np.column_stack([first, second, axis])


def orthonormal_rotation(rotation, name, tolerance=1e-9):
    """Validate a rotation matrix and return the nearest exactly orthonormal one.

    Parameters
    ----------
    rotation : (3, 3) float64
        Checked to be orthonormal (``|R^T R - I| <= tolerance`` entrywise) with
        determinant +1.

    Returns
    -------
    (3, 3) float64
        The orthogonal polar factor ``U V^T`` of the SVD ``R = U S V^T`` (the closest
        rotation in the Frobenius norm; Higham, Accuracy and Stability of Numerical
        Algorithms, 2nd ed., section 8.1), which differs from the input by at most about
        ``tolerance`` and is orthonormal to rounding.
    """
    error = np.max(np.abs(rotation.T @ rotation - np.eye(3)))
    if not error <= tolerance:
        raise ValueError(
            f"{name} must be orthonormal (columns are the box's axes), |R^T R - I| = {error:.3g}"
        )
    if not np.linalg.det(rotation) > 0:
        raise ValueError(f"{name} must be a proper rotation (determinant +1), got a reflection")
    u, _, vt = np.linalg.svd(rotation)
    return np.ascontiguousarray(u @ vt)


def ball_interval(offsets, directions, radius):
    """Line interval of a closed ball ``|x| <= radius`` (in any dimension ``k``).

    The line is ``offsets + t * directions`` (the start relative to the centre). For
    ``k = 2`` applied to the radial coordinates this is an infinite cylinder.

    The quadratic ``a t^2 + 2 b t + c = 0`` with ``a = d.d``, ``b = m.d``,
    ``c = m.m - r^2`` is solved in the cancellation-free forms of Haines, Guenther and
    Akenine-Moeller, "Precision Improvements for Ray/Sphere Intersection" (Ray Tracing
    Gems, 2019, ch. 7): ``c = (|m| - r)(|m| + r)`` and the discriminant
    ``b^2 - a c = a (r - |l|)(r + |l|)`` with ``l = m - (b / a) d`` the offset of the
    line's point nearest the centre. The roots then use the stable pair
    ``q = -(b + sign(b) sqrt(disc))``, ``t1 = q / a``, ``t2 = c / q`` (Press et al.,
    Numerical Recipes, 3rd ed., section 5.6), so neither root suffers cancellation and a
    start on the sphere (``c = 0``) gives the root 0 exactly.

    Parameters
    ----------
    offsets : (n, k) float64
        Line starts minus the centre.
    directions : (n, k) float64
        ``end - start`` (not normalised; may be zero).
    radius : float

    Returns
    -------
    entry, leave : (n,) float64
        The interval; ``(-inf, inf)`` for a zero direction whose start is in the ball,
        ``(inf, -inf)`` when the line misses.
    """
    a = row_dots(directions, directions)
    b = row_dots(offsets, directions)
    offset_norms = row_norms(offsets)
    c = (offset_norms - radius) * (offset_norms + radius)
    moving = a > 0.0
    safe_a = np.where(moving, a, 1.0)
    nearest = offsets - (b / safe_a)[:, None] * directions
    nearest_norms = row_norms(nearest)
    disc = a * (radius - nearest_norms) * (radius + nearest_norms)
    crosses = moving & (disc >= 0.0)
    root = np.sqrt(np.where(crosses, disc, 0.0))
    q = -(b + np.copysign(root, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = q / safe_a
        t2 = np.where(q != 0.0, c / np.where(q != 0.0, q, 1.0), t1)
    entry = np.where(crosses, np.minimum(t1, t2), np.inf)
    leave = np.where(crosses, np.maximum(t1, t2), -np.inf)
    still_inside = ~moving & (offset_norms <= radius)
    entry[still_inside] = -np.inf
    leave[still_inside] = np.inf
    return entry, leave


def slab_interval(starts, directions, half_width):
    """Line interval of the closed slab ``|x| <= half_width`` along one coordinate.

    Parameters
    ----------
    starts, directions : (n,) float64
        The coordinate of the start and of ``end - start``.
    half_width : float or (n,) float64

    Returns
    -------
    low, high : (n,) float64
        Parameters where the line enters and leaves the slab; ``(-inf, inf)`` for a
        line parallel to the slab inside it (its boundary included), ``(inf, -inf)``
        for one parallel outside it. The signs are exact: ``half_width - start`` and
        the division keep their true signs in floating point.
    """
    moving = directions != 0.0
    safe = np.where(moving, directions, 1.0)
    to_low = (-half_width - starts) / safe
    to_high = (half_width - starts) / safe
    low = np.where(moving, np.minimum(to_low, to_high), np.inf)
    high = np.where(moving, np.maximum(to_low, to_high), -np.inf)
    parallel_inside = ~moving & (np.abs(starts) <= half_width)
    low[parallel_inside] = -np.inf
    high[parallel_inside] = np.inf
    return low, high


def convex_first_hit(start_distances, end_distances, entry, leave, slides):
    """First crossing of a segment with the surface of a closed convex solid.

    Parameters
    ----------
    start_distances, end_distances : (n,) float64
        Signed distances of the starts and ends (negative inside).
    entry, leave : (n,) float64
        The line interval of the solid (see the module docstring).
    slides : (n,) bool
        Segments of nonzero length that start on the surface and lie in the plane of
        every flat face the start touches: they do not hit at ``t = 0`` (DESIGN.md,
        "What counts as a hit") and hit where they leave the solid, if they do so
        within the segment.

    Returns
    -------
    hit : (n,) bool
    t : (n,) float64, in [0, 1] on a hit, inf on a miss
    kind : (n,) int8
        ``START`` (the start lies on the surface, t = 0), ``ENTRY`` or ``LEAVE``
        (the crossing is the line's entry into or exit from the solid), -1 on a miss.

    Notes
    -----
    A segment whose end points differ in being strictly inside always hits, and so
    does one from outside to an end on the surface: there ``t`` is clipped to [0, 1]
    so that rounding in the interval can never turn such a crossing into a miss. A
    segment with both ends strictly inside cannot cross the surface of a convex solid.
    Grazing segments with both ends outside hit when the computed interval meets
    [0, 1]; tangent touches of curved surfaces are decided by rounding.
    """
    n = start_distances.shape[0]
    t = np.full(n, np.inf)
    kind = np.full(n, -1, dtype=np.int8)

    on_surface = start_distances == 0.0
    at_start = on_surface & ~slides
    t[at_start] = 0.0
    kind[at_start] = START

    slide_hits = on_surface & slides & (entry <= leave) & (leave <= 1.0)
    t[slide_hits] = np.maximum(leave[slide_hits], 0.0)
    kind[slide_hits] = LEAVE

    leaves = (start_distances < 0.0) & (end_distances >= 0.0)
    t[leaves] = np.clip(leave[leaves], 0.0, 1.0)
    kind[leaves] = LEAVE

    outside = start_distances > 0.0
    forced = outside & (end_distances <= 0.0)
    enters = outside & ~forced & (entry <= leave) & (entry <= 1.0) & (leave >= 0.0)
    entering = forced | enters
    t[entering] = np.clip(entry[entering], 0.0, 1.0)
    kind[entering] = ENTRY
    return kind >= 0, t, kind


def pad_bounds(lower, upper):
    """Widen ``(3,)`` bounds by a few ulps of their magnitude so rounding stays inside.

    Returns
    -------
    (2, 3) float64
    """
    scale = np.maximum(np.abs(lower), np.abs(upper))
    pad = 8.0 * np.finfo(np.float64).eps * scale
    return np.array([lower - pad, upper + pad])
