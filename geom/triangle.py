"""Point-triangle closest points and segment-triangle crossings, batched over rows.

Each function pairs row i of its point or segment arguments with row i of ``triangles``
(a single point, segment end or triangle is used for every row). The scalar kernels for
use inside other kernels are in :mod:`geom._kernels.triangle`, which documents the methods.
"""

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from geom._array import as_array, as_indices, as_points
from geom._jit import pjit, prange
from geom._kernels.triangle import (
    closest_point_triangle,
    segment_triangle_crossing,
    segment_triangle_hit,
)

__all__ = [
    "TriangleClosestPoints",
    "TriangleHits",
    "closest_points",
    "intersect_segments",
    "segment_crossings",
]


class TriangleClosestPoints(NamedTuple):
    """Closest points on triangles.

    Attributes
    ----------
    point : (n, 3) float64
        The closest point of the closed triangle.
    distance : (n,) float64
        Euclidean distance from the query point to ``point``.
    barycentric : (n, 3) float64
        Weights of the triangle's vertices (a, b, c); exact zeros on clipped sides.
    """

    point: np.ndarray
    distance: np.ndarray
    barycentric: np.ndarray


class TriangleHits(NamedTuple):
    """Where segments meet triangles.

    Attributes
    ----------
    hit : (n,) bool
    t : (n,) float64
        Segment parameter in [0, 1]; ``inf`` on a miss.
    point : (n, 3) float64
        ``start + t * (end - start)``; NaN on a miss.
    barycentric : (n, 3) float64
        Weights of (a, b, c) at the meeting point; NaN on a miss.
    """

    hit: np.ndarray
    t: np.ndarray
    point: np.ndarray
    barycentric: np.ndarray


@pjit
def _closest_rows(points, triangles, out_point, out_distance, out_bary):
    for i in prange(points.shape[0]):
        tri = triangles[i]
        qx, qy, qz, u, v, w, d2 = closest_point_triangle(points[i], tri[0], tri[1], tri[2])
        out_point[i, 0] = qx
        out_point[i, 1] = qy
        out_point[i, 2] = qz
        out_bary[i, 0] = u
        out_bary[i, 1] = v
        out_bary[i, 2] = w
        out_distance[i] = np.sqrt(d2)


@pjit
def _hit_rows(starts, ends, triangles, out_hit, out_t, out_point, out_bary):
    for i in prange(starts.shape[0]):
        tri = triangles[i]
        hit, t, u, v, w = segment_triangle_hit(starts[i], ends[i], tri[0], tri[1], tri[2])
        out_hit[i] = hit
        out_t[i] = t
        out_bary[i, 0] = u
        out_bary[i, 1] = v
        out_bary[i, 2] = w
        for k in range(3):
            if hit:
                out_point[i, k] = starts[i, k] + t * (ends[i, k] - starts[i, k])
            else:
                out_point[i, k] = np.nan


@pjit
def _crossing_rows(starts, ends, triangles, indices, out):
    for i in prange(starts.shape[0]):
        tri = triangles[i]
        out[i] = segment_triangle_crossing(
            starts[i], ends[i], tri[0], tri[1], tri[2], indices[i, 0], indices[i, 1], indices[i, 2]
        )


def _as_triangles(triangles):
    array = as_array(triangles, "triangles")
    if array.shape == (3, 3):
        return array.reshape(1, 3, 3), True
    if array.ndim == 3 and array.shape[1:] == (3, 3):
        return array, False
    if array.size == 0 and array.ndim in (1, 3):
        return np.empty((0, 3, 3)), False
    raise ValueError(f"triangles must have shape (n, 3, 3) or (3, 3), got {array.shape}")


def _rows(named):
    """Broadcast (array, single) pairs to a common row count; returns arrays, n, all single."""
    counts = {a.shape[0] for _, a, single in named if not single}
    if len(counts) > 1:
        detail = ", ".join(f"{name}: {a.shape[0]}" for name, a, _ in named)
        raise ValueError(f"arguments must have the same number of rows ({detail})")
    n = counts.pop() if counts else 1
    out = []
    for _, a, single in named:
        if single and n != 1:
            a = np.ascontiguousarray(np.broadcast_to(a, (n, *a.shape[1:])))
        out.append(a)
    return out, n, all(single for _, _, single in named)


def _unbatch(result, single):
    return type(result)(*(field[0] for field in result)) if single else result


def closest_points(points: ArrayLike, triangles: ArrayLike) -> TriangleClosestPoints:
    """Closest point of each triangle to the point in the same row.

    Parameters
    ----------
    points : array_like, (n, 3) or (3,) float64
    triangles : array_like, (n, 3, 3) or (3, 3) float64
        ``triangles[i, k]`` is vertex k (a, b, c) of triangle i.

    Returns
    -------
    TriangleClosestPoints
        ``point (n, 3)``, ``distance (n,)``, ``barycentric (n, 3)``; unbatched when both
        arguments are single.

    Examples
    --------
    >>> from geom.triangle import closest_points
    >>> triangle = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    >>> result = closest_points([[2, 2, 0], [0.25, 0.25, 1]], [triangle, triangle])
    >>> result.point
    array([[0.5 , 0.5 , 0.  ],
           [0.25, 0.25, 0.  ]])
    >>> result.distance
    array([2.12132034, 1.        ])
    """
    p, single_p = as_points(points)
    tri, single_t = _as_triangles(triangles)
    (p, tri), n, single = _rows([("points", p, single_p), ("triangles", tri, single_t)])
    point = np.empty((n, 3))
    distance = np.empty(n)
    bary = np.empty((n, 3))
    if n:
        _closest_rows(p, tri, point, distance, bary)
    return _unbatch(TriangleClosestPoints(point, distance, bary), single)


def intersect_segments(starts: ArrayLike, ends: ArrayLike, triangles: ArrayLike) -> TriangleHits:
    """Where each segment meets the closed triangle in the same row.

    Parameters
    ----------
    starts, ends : array_like, (n, 3) or (3,) float64
    triangles : array_like, (n, 3, 3) or (3, 3) float64

    Returns
    -------
    TriangleHits
        ``hit (n,)``, ``t (n,)``, ``point (n, 3)``, ``barycentric (n, 3)``. A segment in the
        triangle's plane does not hit; an end point on the triangle does (t = 0 or 1).

    Examples
    --------
    >>> from geom.triangle import intersect_segments
    >>> triangle = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    >>> hits = intersect_segments([0, 0, 1], [0, 0, -1], triangle)  # through a vertex
    >>> bool(hits.hit), float(hits.t)
    (True, 0.5)
    """
    s, single_s = as_points(starts, "starts")
    e, single_e = as_points(ends, "ends")
    tri, single_t = _as_triangles(triangles)
    (s, e, tri), n, single = _rows(
        [("starts", s, single_s), ("ends", e, single_e), ("triangles", tri, single_t)]
    )
    hit = np.empty(n, dtype=bool)
    t = np.empty(n)
    point = np.empty((n, 3))
    bary = np.empty((n, 3))
    if n:
        _hit_rows(s, e, tri, hit, t, point, bary)
    return _unbatch(TriangleHits(hit, t, point, bary), single)


def segment_crossings(
    starts: ArrayLike, ends: ArrayLike, triangles: ArrayLike, indices: ArrayLike
) -> Any:
    """Symbolic crossing count of each segment with the triangle in the same row.

    Parameters
    ----------
    starts, ends : array_like, (n, 3) or (3,) float64
    triangles : array_like, (n, 3, 3) or (3, 3) float64
    indices : array_like, (n, 3) or (3,) intp
        Vertex indices of each triangle (non-negative, below 2**62), used to break ties by
        Simulation of Simplicity; the segment ends get larger indices than every vertex.

    Returns
    -------
    (n,) int8, or an int8 scalar when every argument is single
        +1 when the segment crosses from the side the normal ``(b-a) x (c-a)`` points to,
        to the other side, -1 the other way, 0 for no crossing. Summed over a closed mesh,
        each crossing (through a face, an edge or a vertex) is counted exactly once.

    Examples
    --------
    >>> from geom.triangle import segment_crossings
    >>> triangle = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    >>> segment_crossings([[0.2, 0.2, 1], [0.2, 0.2, -1]], [[0.2, 0.2, -1], [0.2, 0.2, 1]],
    ...                   triangle, [0, 1, 2])
    array([ 1, -1], dtype=int8)
    """
    s, single_s = as_points(starts, "starts")
    e, single_e = as_points(ends, "ends")
    tri, single_t = _as_triangles(triangles)
    idx = as_array(indices, "indices", dtype=np.int64)
    single_i = idx.shape == (3,)
    idx = as_indices(idx.reshape(1, 3) if single_i else idx, "indices", 3, 2**62)
    (s, e, tri, idx), n, single = _rows(
        [
            ("starts", s, single_s),
            ("ends", e, single_e),
            ("triangles", tri, single_t),
            ("indices", idx.astype(np.int64), single_i),
        ]
    )
    out = np.empty(n, dtype=np.int8)
    if n:
        _crossing_rows(s, e, tri, idx, out)
    return out[0] if single else out
