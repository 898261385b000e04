"""Continuous collision detection: a point against a triangle, both moving linearly.

See :func:`point_triangle_ccd`; the method is in :mod:`geom._kernels.ccd`.
"""

import numpy as np

from geom._array import as_array, as_positive
from geom._kernels.ccd import EXHAUSTED, point_triangle_ccd_kernel

__all__ = ["point_triangle_ccd", "MAX_COORDINATE"]

MAX_COORDINATE = 1e300
"""Largest accepted ``|coordinate|`` (the corner sums stay finite below it)."""

def _validate(p0, p1, tri0, tri1):
    points = []
    for value, name in ((p0, "p0"), (p1, "p1")):
        array = as_array(value, name)
        if array.ndim == 1 and array.shape == (3,):
            array = array.reshape(1, 3)
            single = True
        elif array.ndim == 2 and array.shape[1] == 3:
            single = False
        else:
            raise ValueError(f"{name} must have shape (n, 3) or (3,), got {array.shape}")
        points.append((array, single))
    triangles = []
    for value, name in ((tri0, "tri0"), (tri1, "tri1")):
        array = as_array(value, name)
        if array.shape == (3, 3):
            array = array.reshape(1, 3, 3)
        elif array.ndim != 3 or array.shape[1:] != (3, 3):
            raise ValueError(f"{name} must have shape (n, 3, 3) or (3, 3), got {array.shape}")
        triangles.append(array)
    arrays = [points[0][0], points[1][0], *triangles]
    # the first batch larger than one row sets n; a later one that disagrees is named
    n = next((a.shape[0] for a in arrays if a.shape[0] != 1), 1)
    names = ("p0", "p1", "tri0", "tri1")
    out = []
    for array, name in zip(arrays, names, strict=True):
        if array.shape[0] not in (1, n):
            raise ValueError(f"{name} has {array.shape[0]} rows, expected {n} (or 1)")
        if array.size and np.max(np.abs(array)) > MAX_COORDINATE:
            raise ValueError(f"{name} has a coordinate beyond +-{MAX_COORDINATE:g}")
        out.append(np.ascontiguousarray(np.broadcast_to(array, (n,) + array.shape[1:])))
    single = points[0][1] and points[1][1] and np.shape(tri0) == np.shape(tri1) == (3, 3)
    return (*out, single)


def point_triangle_ccd(p0, p1, tri0, tri1, *, tolerance=1e-6, max_iterations=100_000,
                       return_status=False):
    """First time at which moving points touch moving triangles.

    Over ``t in [0, 1]`` each point moves linearly from ``p0`` to ``p1`` and each triangle
    vertex from ``tri0`` to ``tri1``; the closed triangle (edges and vertices included) is
    touched at ``t`` when the point lies in it at that time.

    Parameters
    ----------
    p0, p1 : (n, 3) or (3,) float64
        The points at the start and the end of the step.
    tri0, tri1 : (n, 3, 3) or (3, 3) float64
        The triangles' vertices ``(a, b, c)`` at the start and the end (rows of 1 are
        broadcast against the others).
    tolerance : float, keyword-only
        Relative size of an accepted box (see Notes); default 1e-6.
    max_iterations : int, keyword-only
        Boxes examined per row before a conservative hit is reported.
    return_status : bool, keyword-only
        Also return ``exhausted (n,) bool``: rows whose hit is the conservative fallback.

    Returns
    -------
    hit : (n,) bool
    t : (n,) float64
        Time of impact in [0, 1] (no later than the first true one), ``inf`` on a miss.

    Notes
    -----
    Method (after Tight Inclusion, Wang et al. 2021, "A Large-scale Benchmark and an
    Inclusion-based Algorithm for Continuous Collision Detection"): over a time interval
    the differences ``p - q`` between the point and the points ``q`` of the triangle lie in
    the convex hull of the six values ``p - a``, ``p - b``, ``p - c`` at the interval's
    ends; an interval is discarded only when a direction separates that hull from 0 with a
    rigorous bound on the rounding errors of its evaluation. Intervals are bisected in time
    order; details in :mod:`geom._kernels.ccd`.

    Guarantees, for finite inputs with ``|coordinate| <= MAX_COORDINATE``:

    - **No false negatives**: whenever the point is in the closed triangle at some time in
      ``[0, 1]`` (coplanar motion, an edge or vertex touch, zero motion and collapsed
      triangles included), ``hit`` is True and ``t`` is no later than the first such time.
    - **False positives are near contacts**: ``hit`` is True only when, at the reported
      ``t``, the point is within ``tolerance * extent + 2 sqrt(3) r`` of the triangle
      (``extent`` the largest side of the bounding box of the row's eight points,
      ``r = 32 eps max|coordinate|`` the rounding bound of the corner values), up to the
      rounding of that distance; or when the search ran out of ``max_iterations``
      intervals (see ``return_status``), which takes a long non-rigid grazing motion
      within a few ``tolerance * extent`` of the triangle. Such a fallback hit is also
      conservative: ``t`` is no later than a first contact.
    - The reported ``t`` of a true contact is its first time to within the time the point
      needs to come within the acceptance distance.

    Far from the origin compared with their size, configurations are decided to within
    the rounding bound ``r``, not ``tolerance * extent`` (nothing is translated, which
    would round).
    """
    tolerance = as_positive(tolerance, "tolerance")
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    p0, p1, tri0, tri1, single = _validate(p0, p1, tri0, tri1)
    n = p0.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    t = np.full(n, np.inf)
    status = np.zeros(n, dtype=np.int8)
    if n:
        point_triangle_ccd_kernel(p0, p1, tri0, tri1, tolerance, int(max_iterations),
                                  hit, t, status)
    exhausted = status == EXHAUSTED
    if single:
        hit, t, exhausted = hit[0], t[0], exhausted[0]
    if return_status:
        return hit, t, exhausted
    return hit, t
