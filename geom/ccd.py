"""Continuous collision detection: points against triangles, all moving linearly.

- :func:`point_triangle_ccd`: the narrow phase, batched over (point, triangle) rows; the
  method is in :mod:`geom._kernels.ccd`.
- :func:`mesh_ccd`: particles against a deforming triangle mesh over one step, with a broad
  phase over swept boxes (:func:`swept_face_boxes`).
"""

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from geom._array import as_array, as_indices, as_positive, as_segments
from geom._kernels.ccd import EXHAUSTED, point_triangle_ccd_kernel

__all__ = ["point_triangle_ccd", "mesh_ccd", "swept_face_boxes", "MAX_COORDINATE"]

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
        _check_magnitude(array, name)
        out.append(np.ascontiguousarray(np.broadcast_to(array, (n,) + array.shape[1:])))
    single = points[0][1] and points[1][1] and np.shape(tri0) == np.shape(tri1) == (3, 3)
    return (*out, single)


def _options(tolerance, max_iterations):
    tolerance = as_positive(tolerance, "tolerance")
    if (isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer))
            or max_iterations < 1):
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    return tolerance, int(max_iterations)


def _check_magnitude(array, name):
    if array.size and np.max(np.abs(array)) > MAX_COORDINATE:
        raise ValueError(f"{name} has a coordinate beyond +-{MAX_COORDINATE:g}")


def _narrow(p0, p1, tri0, tri1, tolerance, max_iterations):
    """The kernel on validated, C-contiguous rows: ``(hit, t, exhausted)``."""
    n = p0.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    t = np.full(n, np.inf)
    status = np.zeros(n, dtype=np.int8)
    if n:
        point_triangle_ccd_kernel(p0, p1, tri0, tri1, tolerance, max_iterations, hit, t,
                                  status)
    return hit, t, status == EXHAUSTED


def point_triangle_ccd(p0: ArrayLike, p1: ArrayLike, tri0: ArrayLike, tri1: ArrayLike, *,
                       tolerance: float = 1e-6, max_iterations: int = 100_000,
                       return_status: bool = False) -> tuple[np.ndarray, ...]:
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
        The acceptance distance relative to the row's extent (see Notes); default 1e-6.
    max_iterations : int, keyword-only
        Time intervals examined per row before a conservative hit is reported.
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
      intervals, which takes a long non-rigid grazing motion within a few
      ``tolerance * extent`` of the triangle, or met an interval too short to split
      that rounding keeps from being decided (see ``return_status``). Such a fallback
      hit is also conservative: ``t`` is no later than a first contact.
    - The reported ``t`` of a true contact is its first time to within the time the point
      needs to come within the acceptance distance.

    Far from the origin compared with their size, configurations are decided to within
    the rounding bound ``r``, not ``tolerance * extent`` (nothing is translated, which
    would round).

    Examples
    --------
    >>> import geom
    >>> triangle = [[[0, 0, 0], [1, 0, 0], [0, 1, 0]]]  # at rest
    >>> hit, t = geom.point_triangle_ccd([[0.2, 0.2, 1.0]], [[0.2, 0.2, -1.0]], triangle, triangle)
    >>> bool(hit[0]), abs(float(t[0]) - 0.5) < 1e-5  # t at most the tolerance early
    (True, True)
    """
    tolerance, max_iterations = _options(tolerance, max_iterations)
    p0, p1, tri0, tri1, single = _validate(p0, p1, tri0, tri1)
    hit, t, exhausted = _narrow(p0, p1, tri0, tri1, tolerance, max_iterations)
    if single:
        hit, t, exhausted = hit[0], t[0], exhausted[0]
    if return_status:
        return hit, t, exhausted
    return hit, t


def swept_face_boxes(vertices0, vertices1, faces):
    """Boxes that hold each face over a step of linear vertex motion.

    Parameters
    ----------
    vertices0, vertices1 : (V, 3) float64
        Vertex positions at the start and the end of the step.
    faces : (F, 3) int
        Vertex indices of the triangles.

    Returns
    -------
    lower, upper : (F, 3) float64
        The bounding box of each face's six corner positions: the union of its boxes at the
        start and at the end. Exact (minima and maxima only); it holds the moving face at
        every time of the step, since each point of the face is a convex combination of
        the six corners.
    """
    v0, v1, faces = _validate_mesh(vertices0, vertices1, faces)
    return _swept(v0, v1, faces)


def _validate_mesh(vertices0, vertices1, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v0 = as_array(vertices0, "vertices0", ndim=2, width=3)
    v1 = as_array(vertices1, "vertices1", ndim=2, width=3)
    if v1.shape != v0.shape:
        raise ValueError(f"vertices1 must have the shape of vertices0 {v0.shape}, got {v1.shape}")
    _check_magnitude(v0, "vertices0")
    _check_magnitude(v1, "vertices1")
    return v0, v1, as_indices(faces, "faces", 3, v0.shape[0])


def _swept(v0, v1, faces):
    lower = np.minimum(v0, v1)[faces].min(axis=1)
    upper = np.maximum(v0, v1)[faces].max(axis=1)
    return lower, upper


def mesh_ccd(  # noqa: PLR0913
    vertices0: ArrayLike, vertices1: ArrayLike, faces: ArrayLike, starts: ArrayLike,
    ends: ArrayLike, *, tolerance: float = 1e-6, max_iterations: int = 100_000,
    tree: Any = None, return_status: bool = False,
) -> tuple[np.ndarray, ...]:
    """First time of impact of each moving particle with a moving triangle mesh.

    Over a step ``t in [0, 1]`` every vertex moves linearly from ``vertices0`` to
    ``vertices1`` and particle ``i`` from ``starts[i]`` to ``ends[i]``.

    Parameters
    ----------
    vertices0, vertices1 : (V, 3) float64
        Vertex positions at the start and the end of the step.
    faces : (F, 3) int
        The triangles (any mesh: open, closed, degenerate faces included).
    starts, ends : (n, 3) or (3,) float64
        Particle positions at the start and the end of the step.
    tolerance, max_iterations : keyword-only
        Passed to :func:`point_triangle_ccd` for every candidate pair.
    tree : geom.AABBTree, keyword-only, optional
        A tree over the ``F`` faces (for example built from :func:`swept_face_boxes` of an
        earlier step); it is refitted in place to this step's swept boxes instead of
        building a new tree. By default a tree is built.
    return_status : bool, keyword-only
        Also return ``exhausted (n,) bool`` (the reported pair's hit is the conservative
        fallback of :func:`point_triangle_ccd`).

    Returns
    -------
    hit : (n,) bool
    t : (n,) float64
        The earliest reported time of impact over all faces, ``inf`` on a miss.
    face : (n,) intp
        The face of that time (the smallest index among faces with the same time), -1 on a
        miss.

    Notes
    -----
    Broad phase: the pairs whose swept face box (:func:`swept_face_boxes`) and particle
    segment box overlap (closed boxes, exact comparisons). A contact needs the two to
    share a point, so no contact is lost; each candidate pair then goes through
    :func:`point_triangle_ccd`, so the guarantees are its guarantees: no false negatives,
    ``t`` no later than the first contact with any face, false positives only near
    contacts. The result equals the minimum of :func:`point_triangle_ccd` over the pairs
    with overlapping boxes.

    Examples
    --------
    A floor of two triangles rising from ``y = 0`` to ``y = 1`` while a particle falls
    from ``y = 2`` to ``y = 0``: they meet at ``t = 2/3``, reported no later (within the
    tolerance).

    >>> import numpy as np, geom
    >>> floor = np.array([[-1.0, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]])
    >>> faces = [[0, 1, 2], [0, 2, 3]]
    >>> hit, t, face = geom.mesh_ccd(floor, floor + [0, 1, 0], faces,
    ...                              [[0.5, 2, -0.5]], [[0.5, 0, -0.5]])
    >>> hit, face, bool(2 / 3 - 1e-6 <= t[0] <= 2 / 3)
    (array([ True]), array([0]), True)
    """
    from geom.bvh import AABBTree

    tolerance, max_iterations = _options(tolerance, max_iterations)
    v0, v1, faces = _validate_mesh(vertices0, vertices1, faces)
    s, e, single = as_segments(starts, ends)
    _check_magnitude(s, "starts")
    _check_magnitude(e, "ends")
    n = s.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    t = np.full(n, np.inf)
    face = np.full(n, -1, dtype=np.intp)
    exhausted = np.zeros(n, dtype=np.bool_)
    if tree is not None:
        if not isinstance(tree, AABBTree):
            raise ValueError(f"tree must be a geom.AABBTree, got {type(tree).__name__}")
        if tree.n != faces.shape[0]:
            raise ValueError(f"tree must have {faces.shape[0]} items (the faces), got {tree.n}")
    if n and faces.shape[0]:
        lower, upper = _swept(v0, v1, faces)
        if tree is None:
            tree = AABBTree(lower, upper)
        else:
            tree.refit(lower, upper)
        pairs = tree.query(np.minimum(s, e), np.maximum(s, e))
        rows, cand = pairs[:, 0], pairs[:, 1]
        tri = faces[cand]
        h, tp, ex = _narrow(s[rows], e[rows], v0[tri], v1[tri], tolerance, max_iterations)
        rows, cand, tp, ex = rows[h], cand[h], tp[h], ex[h]
        # per particle: the earliest time, then the smallest face
        order = np.lexsort((cand, tp, rows))
        rows, cand, tp, ex = rows[order], cand[order], tp[order], ex[order]
        first = np.ones(rows.shape[0], dtype=np.bool_)
        first[1:] = rows[1:] != rows[:-1]
        r = rows[first]
        hit[r] = True
        t[r] = tp[first]
        face[r] = cand[first]
        exhausted[r] = ex[first]
    if single:
        hit, t, face, exhausted = hit[0], t[0], face[0], exhausted[0]
    if return_status:
        return hit, t, face, exhausted
    return hit, t, face
