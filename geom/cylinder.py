"""The solid capped cylinder: ``Cylinder(start, end, radius)``."""

import numpy as np

from ._array import as_positive, as_vector
from ._kernels.primitives import (
    START,
    ball_interval,
    convex_first_hit,
    pad_bounds,
    perpendicular_frame,
    row_max,
    row_norms,
    slab_interval,
    to_local,
    to_world,
    unit_rows,
)
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Cylinder", "axis_frame"]


def axis_frame(start, end, allow_point=False):
    """Centre, local frame and half length of the axis from ``start`` to ``end``.

    Parameters
    ----------
    start, end : (3,) float64
    allow_point : bool
        Accept ``start == end`` (a capsule that is a sphere): the axis is then +z.

    Returns
    -------
    middle : (3,) float64
        The axis' midpoint, the origin of the local coordinates.
    frame : (3, 3) float64
        Columns ``(v1, v2, axis)``: ``axis`` the unit direction start -> end, ``v1``
        and ``v2`` from :func:`geom._kernels.primitives.perpendicular_frame`.
    half_length : float
        Half the distance from start to end.
    """
    offset = end - start
    scale = np.max(np.abs(offset))
    if scale == 0.0:
        if not allow_point:
            raise ValueError(f"start and end must differ, both are {start.tolist()}")
        return start.copy(), np.eye(3), 0.0
    scaled = offset / scale  # scaling first avoids underflow of a tiny axis
    length = scale * np.sqrt(scaled @ scaled)
    axis = scaled / np.sqrt(scaled @ scaled)
    return 0.5 * (start + end), perpendicular_frame(axis), 0.5 * length


class Cylinder(Shape):
    """The solid capped circular cylinder of ``radius`` around the axis start -> end.

    Parameters
    ----------
    start, end : (3,) array_like
        The centres of the two caps; they must differ.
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
    In local coordinates the solid is ``hypot(y1, y2) < radius`` and ``|z| <
    half_length``; with ``dr = hypot(y1, y2) - radius`` and ``dz = |z| - half_length``
    the signed distance is ``hypot(max(dr, 0), max(dz, 0))`` outside and ``max(dr, dz)``
    inside (the two-slab form of a box distance in the (radial, axial) half plane).
    ``contains`` is ``signed_distance < 0``.

    Deterministic choices where the gradient is undefined:

    - inside, equidistant from a cap and the side: the cap; ``z = 0``: the end cap (+axis);
    - on the axis (``y1 = y2 = 0``), the radial direction is ``v1 = frame[:, 0]``;
    - on the rim (on both a cap and the side) the normal is the normalised sum of the
      cap's and the side's normals; outside near the rim it is the direction from the
      rim (the true gradient).

    ``intersect_segments`` intersects the line with the infinite cylinder (the stable
    quadratic of :func:`geom._kernels.primitives.ball_interval` on the radial
    coordinates) and with the slab between the caps. A segment starting on the
    surface hits at ``t = 0`` unless it lies in the surface there: in a cap's plane, or
    along the side parallel to the axis (like a segment sliding in a face of a box);
    then it hits where it leaves the cylinder (at the rim), if within the segment. A
    zero-length segment hits exactly when its point is on the surface. The normal at
    a hit on the rim is the normalised sum of the side's and the cap's normals.
    """

    def __init__(self, start, end, radius):
        self.start = as_vector(start, "start")
        self.end = as_vector(end, "end")
        self.radius = as_positive(radius, "radius")
        self.middle, self.frame, self.half_length = axis_frame(self.start, self.end)

    # ---- local coordinates --------------------------------------------------------

    def _local(self, points):
        return to_local(points, self.middle, self.frame)

    def _excess(self, local):
        """``(dr, dz)`` (n, 2): radial and axial excess, positive outside, 0 on the surface."""
        radial = row_norms(local[:, :2]) - self.radius
        axial = np.abs(local[:, 2]) - self.half_length
        return np.column_stack([radial, axial])

    @staticmethod
    def _signed_from_excess(excess):
        largest = row_max(excess)
        return np.where(largest > 0.0, row_norms(np.maximum(excess, 0.0)), largest)

    def _radial_units(self, local):
        """Unit radial directions (n, 3) in local coordinates; ``v1`` on the axis."""
        radial = np.column_stack([local[:, 0], local[:, 1], np.zeros(len(local))])
        return unit_rows(radial, np.array([1.0, 0.0, 0.0]))

    def _local_normal(self, local, excess):
        largest = row_max(excess)
        # inside: the nearest of side (column 0) and cap (column 1), the cap on ties
        weights = np.zeros_like(excess)
        weights[np.arange(len(local)), np.where(excess[:, 1] >= excess[:, 0], 1, 0)] = 1.0
        on_surface = largest == 0.0
        weights[on_surface] = excess[on_surface] == 0.0
        outside = largest > 0.0
        weights[outside] = np.maximum(excess[outside], 0.0)
        return self._combine(local, weights[:, 0], weights[:, 1] * self._cap_signs(local))

    def _combine(self, local, side_weight, axial_weight):
        """Unit ``side_weight * radial + axial_weight * axis`` in local coordinates."""
        direction = side_weight[:, None] * self._radial_units(local)
        direction[:, 2] += axial_weight
        return unit_rows(direction, np.array([0.0, 0.0, 1.0]))

    @staticmethod
    def _cap_signs(local):
        return np.where(local[:, 2] >= 0.0, 1.0, -1.0)

    # ---- queries ------------------------------------------------------------------

    def _signed_distance(self, points):
        return self._signed_from_excess(self._excess(self._local(points)))

    def _normal(self, points):
        local = self._local(points)
        return to_world(self._local_normal(local, self._excess(local)), self.frame)

    def _closest_point(self, points):
        local = self._local(points)
        excess = self._excess(local)
        distances = np.abs(self._signed_from_excess(excess))
        radial = self._radial_units(local)
        surface = local.copy()
        beyond_side = excess[:, 0] > 0.0
        surface[beyond_side, :2] = self.radius * radial[beyond_side, :2]
        surface[:, 2] = np.clip(local[:, 2], -self.half_length, self.half_length)
        inside = row_max(excess) < 0.0
        to_cap = inside & (excess[:, 1] >= excess[:, 0])
        to_side = inside & ~to_cap
        surface[to_cap, 2] = self._cap_signs(local[to_cap]) * self.half_length
        surface[to_side, :2] = self.radius * radial[to_side, :2]
        world = to_world(surface, self.frame, self.middle)
        return ClosestPoints(world, distances, np.full(len(points), -1, np.intp))

    def _intersect_segments(self, starts, ends):
        n = starts.shape[0]
        local_starts, local_ends = self._local(starts), self._local(ends)
        directions = local_ends - local_starts
        radial_in, radial_out = ball_interval(
            local_starts[:, :2], directions[:, :2], self.radius
        )
        axial_in, axial_out = slab_interval(
            local_starts[:, 2], directions[:, 2], self.half_length
        )
        entry = np.maximum(radial_in, axial_in)
        leave = np.minimum(radial_out, axial_out)
        start_excess = self._excess(local_starts)
        start_distances = self._signed_from_excess(start_excess)
        # a zero radial direction is parallel to the side, a zero axial one to the caps
        parallel = np.column_stack(
            [np.all(directions[:, :2] == 0.0, axis=1), directions[:, 2] == 0.0]
        )
        touching = start_excess == 0.0
        moving = ~np.all(parallel, axis=1)
        slides = (start_distances == 0.0) & moving & np.all(parallel | ~touching, axis=1)
        end_distances = self._signed_from_excess(self._excess(local_ends))
        hit, t, kind = convex_first_hit(start_distances, end_distances, entry, leave, slides)
        result = SegmentHits.misses(n)
        if not np.any(hit):
            return result
        rows = np.flatnonzero(hit)
        th = t[rows]
        local_points = local_starts[rows] + th[:, None] * directions[rows]
        lying = parallel[rows] & touching[rows]
        # parts touched at the hit: those whose interval boundary is reached at t (a
        # segment grazing the rim enters one and leaves the other there), plus the parts
        # the whole segment lies in
        side = lying[:, 0] | ~parallel[rows, 0] & (
            (radial_in[rows] == th) | (radial_out[rows] == th)
        )
        entering_cap = ~parallel[rows, 1] & (axial_in[rows] == th)
        leaving_cap = ~parallel[rows, 1] & (axial_out[rows] == th)
        cap = lying[:, 1] | entering_cap | leaving_cap
        at_start = kind[rows] == START
        side[at_start] = touching[rows, 0][at_start]
        cap[at_start] = touching[rows, 1][at_start]
        # which cap: the one the segment crosses into or out of, or, for a segment lying in
        # a cap's plane or starting on a cap, the start's
        crossing_sign = np.where(directions[rows, 2] > 0.0, 1.0, -1.0)
        cap_signs = np.where(
            lying[:, 1] | at_start,
            self._cap_signs(local_starts[rows]),
            np.where(entering_cap, -crossing_sign, crossing_sign),
        )
        normals = self._combine(local_points, side.astype(float), cap * cap_signs)
        fallback = ~(side | cap)
        if np.any(fallback):
            fallback_points = local_points[fallback]
            normals[fallback] = self._local_normal(
                fallback_points, self._excess(fallback_points)
            )
        result.hit[rows] = True
        result.t[rows] = th
        result.point[rows] = starts[rows] + th[:, None] * (ends[rows] - starts[rows])
        result.normal[rows] = to_world(normals, self.frame)
        return result

    def bounds(self):
        axis = self.frame[:, 2]
        # a disk of radius r perpendicular to the unit axis spans r sqrt(1 - axis_k^2)
        # along coordinate k
        extent = self.radius * np.sqrt(np.maximum(1.0 - axis * axis, 0.0))
        lower = np.minimum(self.start, self.end) - extent
        upper = np.maximum(self.start, self.end) + extent
        return pad_bounds(lower, upper)

    def __repr__(self):
        return (
            f"Cylinder(start={self.start.tolist()}, end={self.end.tolist()}, "
            f"radius={self.radius})"
        )
