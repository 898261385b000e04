"""The base of the analytic primitives: every query is one closed-form numba kernel."""

import numpy as np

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
    def _segment_crossings(self, starts, ends):
        # Every primitive is convex, so a segment meets the open interior in one interval (or
        # not at all): its entry is the first crossing from the start, its exit the first
        # crossing from the end. A segment whose middle of that interval is not inside only
        # touches or slides along the surface: no crossing.
        from ._crossings import assemble

        n = starts.shape[0]
        forward = self._intersect_segments(starts, ends)
        backward = self._intersect_segments(ends, starts)
        start_in = np.asarray(self._contains(starts), dtype=bool)
        end_in = np.asarray(self._contains(ends), dtype=bool)
        moving = np.any(starts != ends, axis=1)
        t_in = forward.t
        t_out = 1.0 - backward.t
        # leaves: the first crossing from an inside start; enters: from an inside end
        exits_only = moving & start_in & ~end_in & forward.hit
        enters_only = moving & ~start_in & end_in & backward.hit
        through = moving & ~start_in & ~end_in & forward.hit & backward.hit & (t_out > t_in)
        if through.any():
            rows = np.flatnonzero(through)
            middle = 0.5 * (t_in[rows] + t_out[rows])
            points = starts[rows] + middle[:, None] * (ends[rows] - starts[rows])
            through[rows[~np.asarray(self._contains(np.ascontiguousarray(points)))]] = False
        length = np.sqrt(np.einsum("ij,ij->i", ends - starts, ends - starts))
        inside = np.zeros(n)
        inside[start_in & end_in] = length[start_in & end_in]
        inside[exits_only] = forward.t[exits_only] * length[exits_only]
        inside[enters_only] = backward.t[enters_only] * length[enters_only]
        inside[through] = (t_out[through] - t_in[through]) * length[through]
        in_rows = np.flatnonzero(through | enters_only)
        out_rows = np.flatnonzero(through | exits_only)
        in_t = np.where(through, t_in, t_out)[in_rows]  # an inside end: entry from the back
        in_normal = np.where(through[:, None], forward.normal, backward.normal)[in_rows]
        out_t = np.where(through, t_out, t_in)[out_rows]
        out_normal = np.where(through[:, None], backward.normal, forward.normal)[out_rows]
        segment = np.concatenate([in_rows, out_rows])
        t = np.minimum(np.maximum(np.concatenate([in_t, out_t]), 0.0), 1.0)
        normal = np.concatenate([in_normal, out_normal])
        index = np.full(segment.size, -1, dtype=np.intp)
        entering = np.concatenate([np.ones(in_rows.size, bool), np.zeros(out_rows.size, bool)])
        return assemble(starts, ends, segment, t, normal, index, entering, inside_length=inside)
