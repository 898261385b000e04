"""The base of the analytic primitives: every query is one closed-form numba kernel."""

from ._array import MAX_PRIMITIVE_COORDINATE, check_magnitudes
from ._kernels.primitives import point_query, segment_query
from .shape import Shape

__all__ = ["Primitive"]


class Primitive(Shape):
    """A shape answered by the kernels ``<kind>_points`` and ``<kind>_segments`` of
    :mod:`geom._kernels.primitives`.

    Subclasses set the class attribute ``kind`` and implement ``_parameters()``, the tuple
    of arrays and numbers the kernels take after the query rows, and check their own
    parameters with :meth:`_check_range`.

    *Range.* Every coordinate and length (parameters, query points, segment ends) must have
    ``|x| <= 2**1022`` (about 4.5e307, ``geom._array.MAX_PRIMITIVE_COORDINATE``), so that
    differences and sums of two stay finite; larger ones raise ``ValueError`` naming the
    argument (a cylinder from -1e308 to 1e308 answered NaN). Tiny magnitudes are exact.
    """

    kind = None

    def _parameters(self):
        raise NotImplementedError

    @staticmethod
    def _check_range(value, name):
        """``value`` unchanged, or ``ValueError`` naming ``name`` outside the range."""
        return check_magnitudes(value, name, high=MAX_PRIMITIVE_COORDINATE, low=0.0)

    def _signed_distance(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "distance")

    def _closest_point(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "closest")

    def _normal(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "normal")

    def _intersect_segments(self, starts, ends):
        self._check_range(starts, "starts")
        self._check_range(ends, "ends")
        return segment_query(f"{self.kind}_segments", starts, ends, self._parameters())
