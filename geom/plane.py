"""The half-space below a plane: ``Plane(point, normal)``."""

import numpy as np

from ._array import as_vector
from ._kernels.primitives import row_dots, unit_vector
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Plane"]


class Plane(Shape):
    """The solid half-space ``(x - point) . normal < 0``; its surface is the plane.

    Parameters
    ----------
    point : (3,) array_like
        Any point of the plane.
    normal : (3,) array_like
        Outward normal (nonzero; it is normalised).

    Attributes
    ----------
    point : (3,) float64
    unit_normal : (3,) float64
        ``normal`` scaled to unit length.

    Notes
    -----
    ``signed_distance`` is ``(x - point) . unit_normal``, exact up to the rounding of
    that dot product (the normalisation of ``normal`` adds one rounding per
    component). ``contains`` is ``signed_distance < 0``, so points whose computed
    distance is 0 lie on the surface and are outside. ``normal`` is ``unit_normal``
    everywhere. ``bounds`` is infinite except along an axis-aligned normal, where the
    solid ends at the plane.

    ``intersect_segments``: a segment starting on the plane hits at ``t = 0``; one
    lying in the plane (both ends at distance 0, nonzero length) does not hit
    (DESIGN.md, "What counts as a hit"); a zero-length segment hits (``t = 0``)
    exactly when its point is on the plane. Otherwise ``t = d0 / (d0 - d1)`` from the
    end points' signed distances, so a segment whose ends are on different sides
    always hits.
    """

    def __init__(self, point, normal):
        self.point = as_vector(point, "point")
        self.unit_normal = unit_vector(as_vector(normal, "normal"), "normal")

    def _signed_distance(self, points):
        return row_dots(points - self.point, self.unit_normal[None, :])

    def _closest_point(self, points):
        distances = self._signed_distance(points)
        projected = points - distances[:, None] * self.unit_normal
        return ClosestPoints(projected, np.abs(distances), np.full(len(points), -1, np.intp))

    def _normal(self, points):
        return np.tile(self.unit_normal, (points.shape[0], 1))

    def _intersect_segments(self, starts, ends):
        d0 = self._signed_distance(starts)
        d1 = self._signed_distance(ends)
        zero_length = np.all(starts == ends, axis=1)
        at_start = (d0 == 0.0) & ((d1 != 0.0) | zero_length)
        crossing = ((d0 < 0.0) & (d1 >= 0.0)) | ((d0 > 0.0) & (d1 <= 0.0))
        result = SegmentHits.misses(starts.shape[0])
        hit = at_start | crossing
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crossing, d0 / np.where(crossing, d0 - d1, 1.0), 0.0)
        t = np.clip(t, 0.0, 1.0)
        result.hit[hit] = True
        result.t[hit] = t[hit]
        result.point[hit] = starts[hit] + t[hit, None] * (ends[hit] - starts[hit])
        result.normal[hit] = self.unit_normal
        return result

    def bounds(self):
        lower = np.full(3, -np.inf)
        upper = np.full(3, np.inf)
        axis = np.flatnonzero(self.unit_normal != 0.0)
        if axis.size == 1:
            k = axis[0]
            if self.unit_normal[k] > 0:
                upper[k] = self.point[k]
            else:
                lower[k] = self.point[k]
        return np.array([lower, upper])

    def __repr__(self):
        return f"Plane(point={self.point.tolist()}, normal={self.unit_normal.tolist()})"
