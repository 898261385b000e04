"""The solid capsule (a segment swept by a ball): ``Capsule(start, end, radius)``."""

import numpy as np

from ._array import as_positive, as_vector
from ._kernels.primitives import (
    ball_interval,
    convex_first_hit,
    pad_bounds,
    row_norms,
    slab_interval,
    to_local,
    to_world,
    unit_rows,
)
from .cylinder import axis_frame
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Capsule"]


class Capsule(Shape):
    """The points closer than ``radius`` to the segment from ``start`` to ``end``.

    Parameters
    ----------
    start, end : (3,) array_like
        The axis' end points (the centres of the two hemispheres). ``start == end`` is
        allowed and gives a sphere (its axis is then taken as +z for the local frame).
    radius : float
        Positive, finite.

    Attributes
    ----------
    start, end, radius
        The parameters as given (float64).
    middle : (3,) float64
        Midpoint of the axis, origin of the local coordinates.
    frame : (3, 3) float64
        Columns ``(v1, v2, axis)``: local ``(y1, y2, z) = frame.T @ (x - middle)``.
    half_length : float

    Notes
    -----
    ``signed_distance`` is ``|x - q| - radius`` with ``q`` the closest point of the axis
    segment (in local coordinates ``q = (0, 0, clip(z, -half_length, half_length))``,
    Ericson, Real-Time Collision Detection, 5.1.2); ``contains`` is
    ``signed_distance < 0``. ``normal`` is ``(x - q) / |x - q|``; on the axis itself,
    where the gradient does not exist, it is ``v1 = frame[:, 0]`` (and ``closest_point``
    is ``q + radius * v1``).

    ``intersect_segments``: the capsule is the union of a finite cylinder (the stable
    quadratic on the radial coordinates, cut by the slab between the axis' ends) and
    the two end balls, and it is convex, so the line's interval is the hull of the
    three intervals. The surface has no flat parts, so a segment starting on it hits at
    ``t = 0``; a zero-length segment hits exactly when its point is on the surface. The
    normal at the hit is the capsule's normal at the hit point.
    """

    def __init__(self, start, end, radius):
        self.start = as_vector(start, "start")
        self.end = as_vector(end, "end")
        self.radius = as_positive(radius, "radius")
        self.middle, self.frame, self.half_length = axis_frame(
            self.start, self.end, allow_point=True
        )

    def _offsets(self, points):
        """Local offsets ``x - q`` (n, 3) from the closest axis point ``q``."""
        local = to_local(points, self.middle, self.frame)
        local[:, 2] -= np.clip(local[:, 2], -self.half_length, self.half_length)
        return local

    def _signed_distance(self, points):
        return row_norms(self._offsets(points)) - self.radius

    def _normal(self, points):
        return to_world(unit_rows(self._offsets(points), np.array([1.0, 0.0, 0.0])), self.frame)

    def _closest_point(self, points):
        offsets = self._offsets(points)
        distances = np.abs(row_norms(offsets) - self.radius)
        directions = unit_rows(offsets, np.array([1.0, 0.0, 0.0]))
        surface = points + to_world(self.radius * directions - offsets, self.frame)
        return ClosestPoints(surface, distances, np.full(len(points), -1, np.intp))

    def _intersect_segments(self, starts, ends):
        n = starts.shape[0]
        local_starts = to_local(starts, self.middle, self.frame)
        directions = to_local(ends, self.middle, self.frame) - local_starts
        radial_in, radial_out = ball_interval(
            local_starts[:, :2], directions[:, :2], self.radius
        )
        axial_in, axial_out = slab_interval(
            local_starts[:, 2], directions[:, 2], self.half_length
        )
        cylinder_in = np.maximum(radial_in, axial_in)
        cylinder_out = np.minimum(radial_out, axial_out)
        empty = cylinder_in > cylinder_out
        cylinder_in[empty], cylinder_out[empty] = np.inf, -np.inf
        entry, leave = cylinder_in, cylinder_out
        for cap in (-self.half_length, self.half_length):
            offsets = local_starts.copy()
            offsets[:, 2] -= cap
            ball_in, ball_out = ball_interval(offsets, directions, self.radius)
            entry, leave = np.minimum(entry, ball_in), np.maximum(leave, ball_out)
        hit, t, _ = convex_first_hit(
            self._signed_distance(starts),
            self._signed_distance(ends),
            entry,
            leave,
            np.zeros(n, dtype=bool),
        )
        result = SegmentHits.misses(n)
        points = starts[hit] + t[hit, None] * (ends[hit] - starts[hit])
        result.hit[hit] = True
        result.t[hit] = t[hit]
        result.point[hit] = points
        if points.shape[0]:
            result.normal[hit] = self._normal(points)
        return result

    def bounds(self):
        lower = np.minimum(self.start, self.end) - self.radius
        upper = np.maximum(self.start, self.end) + self.radius
        return pad_bounds(lower, upper)

    def __repr__(self):
        return (
            f"Capsule(start={self.start.tolist()}, end={self.end.tolist()}, "
            f"radius={self.radius})"
        )
