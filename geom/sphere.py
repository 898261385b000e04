"""The solid ball: ``Sphere(center, radius)``."""

import numpy as np

from ._array import as_positive, as_vector
from ._kernels.primitives import (
    ball_interval,
    convex_first_hit,
    pad_bounds,
    row_norms,
    unit_rows,
)
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Sphere"]

# Deterministic direction used at the centre, where the distance has no gradient.
CENTRE_DIRECTION = np.array([1.0, 0.0, 0.0])


class Sphere(Shape):
    """The solid ball ``|x - center| < radius``.

    Parameters
    ----------
    center : (3,) array_like
    radius : float
        Positive and finite.

    Attributes
    ----------
    center : (3,) float64
    radius : float

    Notes
    -----
    ``signed_distance`` is ``|x - center| - radius`` (the norm computed without
    overflow), ``contains`` is ``signed_distance < 0``. At the centre itself the
    gradient does not exist: ``normal`` returns ``+x`` (``(1, 0, 0)``) there and
    ``closest_point`` returns ``center + radius * (1, 0, 0)``.

    ``intersect_segments`` solves the quadratic in the stable forms described in
    :func:`geom._kernels.primitives.ball_interval`; a segment starting on the sphere
    hits at ``t = 0``, one starting inside hits where it leaves, and one whose ends
    differ in being inside always hits. A tangent touch is decided by rounding. A
    zero-length segment hits (``t = 0``) exactly when its point is on the sphere.
    """

    def __init__(self, center, radius):
        self.center = as_vector(center, "center")
        self.radius = as_positive(radius, "radius")

    def _signed_distance(self, points):
        return row_norms(points - self.center) - self.radius

    def _normal(self, points):
        return unit_rows(points - self.center, CENTRE_DIRECTION)

    def _closest_point(self, points):
        offsets = points - self.center
        distances = np.abs(row_norms(offsets) - self.radius)
        surface = self.center + self.radius * unit_rows(offsets, CENTRE_DIRECTION)
        return ClosestPoints(surface, distances, np.full(len(points), -1, np.intp))

    def _intersect_segments(self, starts, ends):
        directions = ends - starts
        entry, leave = ball_interval(starts - self.center, directions, self.radius)
        hit, t, _ = convex_first_hit(
            self._signed_distance(starts),
            self._signed_distance(ends),
            entry,
            leave,
            np.zeros(starts.shape[0], dtype=bool),
        )
        result = SegmentHits.misses(starts.shape[0])
        points = starts[hit] + t[hit, None] * directions[hit]
        result.hit[hit] = True
        result.t[hit] = t[hit]
        result.point[hit] = points
        result.normal[hit] = self._normal(points) if points.shape[0] else points
        return result

    def bounds(self):
        return pad_bounds(self.center - self.radius, self.center + self.radius)

    def __repr__(self):
        return f"Sphere(center={self.center.tolist()}, radius={self.radius})"
