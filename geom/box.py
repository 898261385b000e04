"""The solid oriented box: ``Box(center, half_extents, rotation=None)``."""

import numpy as np

from ._array import as_array, as_vector
from ._kernels.primitives import (
    START,
    convex_first_hit,
    orthonormal_rotation,
    pad_bounds,
    row_max,
    row_min,
    row_norms,
    slab_interval,
    to_local,
    to_world,
    unit_rows,
)
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Box"]


class Box(Shape):
    """The solid box ``|local_k| < half_extents_k`` for k = 0, 1, 2.

    Parameters
    ----------
    center : (3,) array_like
    half_extents : (3,) array_like
        Positive, finite.
    rotation : (3, 3) array_like, optional
        Columns are the box's axes in world coordinates: ``world = center + rotation @
        local``. It must be orthonormal to 1e-9 with determinant +1; the nearest exactly
        orthonormal matrix is stored (see
        :func:`geom._kernels.primitives.orthonormal_rotation`). Default: identity.

    Attributes
    ----------
    center : (3,) float64
    half_extents : (3,) float64
    rotation : (3, 3) float64

    Notes
    -----
    Every query works in local coordinates ``local = rotation.T @ (x - center)`` (one
    rounding per operation); after that the decisions are exact: ``|local_k| -
    half_extents_k`` has the sign of the true difference, and ``contains`` (``all
    |local_k| < half_extents_k``, i.e. ``signed_distance < 0``) is exact for the
    computed local point.

    - ``signed_distance`` outside is the norm of the excess over the half extents,
      inside minus the distance to the nearest face.
    - ``closest_point`` of an inside point is the nearest face point (the surface, not
      the solid).
    - ``normal`` outside is the direction from the closest point, inside the nearest
      face's normal. Ties between faces (the box's centre, the medial planes inside) go
      to the first face in the order +x, -x, +y, -y, +z, -z of the local axes (``+`` for
      a zero coordinate). On an edge or corner the gradient is undefined; the normal
      there is the normalised sum of the normals of the faces that touch the point.
    - ``intersect_segments`` is a slab test in local coordinates (Kay and Kajiya 1986;
      Ericson, Real-Time Collision Detection, 5.3.3) with closed faces: touching an edge
      or a corner hits, a segment that starts on the surface hits at ``t = 0`` unless it
      lies in the plane of every face its start touches (then it hits where it leaves
      the box, if it does within the segment), a segment lying in a face's plane hits
      where it meets a face it is not parallel to, a zero-length segment hits exactly
      when its point is on the surface. The normal at the hit is the normalised sum of
      the faces touched there (one face except at edges and corners).
    """

    def __init__(self, center, half_extents, rotation=None):
        self.center = as_vector(center, "center")
        self.half_extents = as_vector(half_extents, "half_extents")
        if not np.all(self.half_extents > 0):
            raise ValueError(f"half_extents must be positive, got {self.half_extents.tolist()}")
        if rotation is None:
            self.rotation = np.eye(3)
        else:
            matrix = as_array(rotation, "rotation")
            if matrix.shape != (3, 3):
                raise ValueError(f"rotation must have shape (3, 3), got {matrix.shape}")
            self.rotation = orthonormal_rotation(matrix, "rotation")

    # ---- local coordinates --------------------------------------------------------

    def _local(self, points):
        return to_local(points, self.center, self.rotation)

    def _world(self, local):
        return to_world(local, self.rotation, self.center)

    def _excess(self, local):
        """``|local| - half_extents`` (n, 3): positive outside a slab, 0 on its faces."""
        return np.abs(local) - self.half_extents

    def _local_signed_distance(self, local):
        excess = self._excess(local)
        largest = row_max(excess)
        outside = row_norms(np.maximum(excess, 0.0))
        return np.where(largest > 0.0, outside, largest)

    def _local_normal(self, local):
        excess = self._excess(local)
        largest = row_max(excess)
        signs = np.where(local >= 0.0, 1.0, -1.0)
        # inside: the nearest face, first in the order x, y, z on ties
        weights = np.zeros_like(local)
        weights[np.arange(len(local)), np.argmax(excess, axis=1)] = 1.0
        on_surface = largest == 0.0
        weights[on_surface] = excess[on_surface] == 0.0  # every face touching the point
        outside = largest > 0.0
        weights[outside] = np.maximum(excess[outside], 0.0)  # direction from the closest point
        return unit_rows(weights * signs, np.array([1.0, 0.0, 0.0]))

    # ---- queries ------------------------------------------------------------------

    def _signed_distance(self, points):
        return self._local_signed_distance(self._local(points))

    def _normal(self, points):
        return to_world(self._local_normal(self._local(points)), self.rotation)

    def _closest_point(self, points):
        local = self._local(points)
        excess = self._excess(local)
        distances = np.abs(self._local_signed_distance(local))
        surface = np.clip(local, -self.half_extents, self.half_extents)
        inside = row_max(excess) < 0.0
        rows = np.flatnonzero(inside)
        nearest = np.argmax(excess[rows], axis=1)
        signs = np.where(local[rows, nearest] >= 0.0, 1.0, -1.0)
        surface[rows, nearest] = signs * self.half_extents[nearest]
        return ClosestPoints(self._world(surface), distances, np.full(len(points), -1, np.intp))

    def _intersect_segments(self, starts, ends):
        n = starts.shape[0]
        local_starts, local_ends = self._local(starts), self._local(ends)
        directions = local_ends - local_starts
        low = np.empty((n, 3))
        high = np.empty((n, 3))
        for axis in range(3):
            low[:, axis], high[:, axis] = slab_interval(
                local_starts[:, axis], directions[:, axis], self.half_extents[axis]
            )
        entry, leave = row_max(low), row_min(high)
        start_excess = self._excess(local_starts)
        start_distances = self._local_signed_distance(local_starts)
        parallel = directions == 0.0
        touching = start_excess == 0.0  # faces the start lies on (as planes, in its slab)
        moving = ~np.all(parallel, axis=1)
        slides = (start_distances == 0.0) & moving & np.all(parallel | ~touching, axis=1)
        hit, t, kind = convex_first_hit(
            start_distances, self._local_signed_distance(local_ends), entry, leave, slides
        )
        result = SegmentHits.misses(n)
        if not np.any(hit):
            return result
        rows = np.flatnonzero(hit)
        local_points = local_starts[rows] + t[rows, None] * directions[rows]
        # faces touched at the hit: those whose slab boundary is reached at t (entering or
        # leaving the slab: a segment grazing an edge does both), plus the faces whose
        # plane the whole segment lies in
        signs = np.where(directions[rows] > 0.0, 1.0, -1.0)
        lying = parallel[rows] & touching[rows]
        start_signs = np.where(local_starts[rows] >= 0.0, 1.0, -1.0)
        entering = ~parallel[rows] & (low[rows] == t[rows, None])
        leaving = ~parallel[rows] & (high[rows] == t[rows, None])
        weights = -signs * entering + signs * leaving + start_signs * lying
        at_start = kind[rows] == START
        weights[at_start] = start_signs[at_start] * touching[rows][at_start]
        normals = unit_rows(weights, self._local_normal(local_points))
        result.hit[rows] = True
        result.t[rows] = t[rows]
        result.point[rows] = starts[rows] + t[rows, None] * (ends[rows] - starts[rows])
        result.normal[rows] = to_world(normals, self.rotation)
        return result

    def bounds(self):
        extent = np.abs(self.rotation) @ self.half_extents
        return pad_bounds(self.center - extent, self.center + extent)

    def __repr__(self):
        return (
            f"Box(center={self.center.tolist()}, half_extents={self.half_extents.tolist()}, "
            f"rotation={self.rotation.tolist()})"
        )
