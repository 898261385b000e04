"""The base of the analytic primitives: every query is one closed-form numba kernel."""

from . import _hessian
from ._kernels.primitives import point_query, segment_query
from .shape import Shape

__all__ = ["Primitive"]


class Primitive(Shape):
    """A shape answered by the kernels ``<kind>_points`` and ``<kind>_segments`` of
    :mod:`geom._kernels.primitives`.

    Subclasses set the class attribute ``kind`` and implement ``_parameters()``, the tuple
    of arrays and numbers the kernels take after the query rows.
    """

    kind: str | None = None
    has_distance_hessian = True

    def _parameters(self):
        raise NotImplementedError

    def _signed_distance(self, points):
        return point_query(f"{self.kind}_points", points, self._parameters(), "distance")

    def _closest_point(self, points):
        return point_query(f"{self.kind}_points", points, self._parameters(), "closest")

    def _normal(self, points):
        return point_query(f"{self.kind}_points", points, self._parameters(), "normal")

    def _intersect_segments(self, starts, ends):
        return segment_query(f"{self.kind}_segments", starts, ends, self._parameters())

    def _signed_distance_hessian(self, points):
        # closed forms in geom/_hessian.py, one per kernel kind (a sphere is a capsule)
        return getattr(_hessian, f"{self.kind}_hessian")(points, *self._parameters())
