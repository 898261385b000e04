"""The ``Shape`` protocol: the same queries for every kind of object.

Subclasses implement the underscore methods on validated input: ``points`` is
a C-contiguous ``(n, 3)`` float64 array with ``n >= 1`` (the public methods
validate, answer empty batches themselves and drop the batch axis for a single
``(3,)`` point). A subclass implements ``_signed_distance`` or ``_contains``
(or both), ``_closest_point``, ``_normal``, ``_intersect_segments`` and
``bounds``; the defaults below derive the rest.

Shapes hold only plain attributes (NumPy arrays and numbers), so they pickle
cheaply and exactly: built trees travel with them and nothing is rebuilt.
"""

import numpy as np

from ._array import as_points, as_segments, unbatch
from ._notice import compile_notice
from .results import ClosestPoints, SegmentHits

__all__ = ["Shape"]


class Shape:
    """Base class of every geometric object.

    Attributes
    ----------
    distance_is_exact : bool
        True when ``signed_distance`` is the exact Euclidean distance to the
        surface (to rounding). Where it is False the class documents what the
        value bounds; the sign stays exact wherever it can.
    has_distance_hessian : bool
        True when :meth:`signed_distance_hessian` is available (a closed form or,
        for level sets, differences of the grid).
    """

    distance_is_exact = True
    has_distance_hessian = False

    # ---- public API -----------------------------------------------------------------

    def contains(self, points):
        """Whether points lie strictly inside the solid.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n,) bool (a bool scalar for one point)
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        with compile_notice(f"{type(self).__name__}.contains"):
            return unbatch(np.asarray(self._contains(p), dtype=bool), single)

    def signed_distance(self, points):
        """Euclidean distance to the surface, negative inside.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n,) float64 (a float for one point)
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros(0)
        with compile_notice(f"{type(self).__name__}.signed_distance"):
            return unbatch(np.asarray(self._signed_distance(p), dtype=np.float64), single)

    def closest_point(self, points):
        """Closest point on the surface.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        ClosestPoints
            ``point (n, 3) float64``, unsigned ``distance (n,) float64``,
            ``index (n,) intp`` (triangle or cell, -1 where it means nothing).
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return ClosestPoints(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.intp))
        with compile_notice(f"{type(self).__name__}.closest_point"):
            return unbatch(self._closest_point(p), single)

    def normal(self, points):
        """Unit outward normal: the gradient of the signed distance.

        On the surface it is the surface normal (the pseudonormal at mesh edges
        and vertices). Never NaN: where the gradient is undefined (a sphere's
        centre, a box's centre) the class documents a deterministic choice.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n, 3) float64
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros((0, 3))
        with compile_notice(f"{type(self).__name__}.normal"):
            return unbatch(np.asarray(self._normal(p), dtype=np.float64), single)

    def intersect_segments(self, starts, ends):
        """First crossing of the surface going from each start to its end.

        The surface is closed (faces include their edges and vertices): a segment
        through an edge or vertex, one that touches a corner, and one that starts
        on the surface (t = 0) all hit; a segment lying in a flat face's plane
        does not hit that face.

        Parameters
        ----------
        starts, ends : array_like, (n, 3) or (3,) float64
            One of them may be a single point, broadcast against the other.

        Returns
        -------
        SegmentHits
            ``hit (n,) bool``, ``t (n,) float64`` in [0, 1] or inf,
            ``point (n, 3)``, ``normal (n, 3)`` (NaN on a miss),
            ``index (n,) intp`` (-1 on a miss or where it means nothing).
        """
        s, e, single = as_segments(starts, ends)
        if s.shape[0] == 0:
            return SegmentHits.misses(0)
        with compile_notice(f"{type(self).__name__}.intersect_segments"):
            return unbatch(self._intersect_segments(s, e), single)

    def signed_distance_hessian(self, points):
        """Hessian of the signed distance: the derivative of :meth:`normal`.

        Only for shapes with ``has_distance_hessian`` (the primitives, triangle
        meshes, level sets); the others raise ``NotImplementedError``.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n, 3, 3) float64 (a (3, 3) array for one point)
            Symmetric; ``H u = 0`` along the normal ``u`` where the distance is
            exact. Where the Hessian does not exist (on a feature the distance
            is measured to, such as a sphere's centre or a mesh edge, and on the
            kinks between feature regions) the class's documented value, never NaN.
        """
        if not self.has_distance_hessian:
            raise NotImplementedError(
                f"{type(self).__name__} has no Hessian of its signed distance")
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros((0, 3, 3))
        return unbatch(np.asarray(self._signed_distance_hessian(p), dtype=np.float64), single)

    def bounds(self):
        """Axis-aligned bounds, ``(2, 3)`` float64: lower and upper corner (may be inf)."""
        raise NotImplementedError

    # ---- defaults derived from the protocol ---------------------------------------

    def _contains(self, points):
        # Exact wherever the signed distance's sign is exact.
        return self._signed_distance(points) < 0.0

    def _signed_distance(self, points):
        distance = self._closest_point(points).distance
        return np.where(self._contains(points), -distance, distance)

    def _closest_point(self, points):
        raise NotImplementedError

    def _normal(self, points):
        raise NotImplementedError

    def _intersect_segments(self, starts, ends):
        raise NotImplementedError

    def _signed_distance_hessian(self, points):
        raise NotImplementedError

    def __repr__(self):
        return f"{type(self).__name__}(bounds={self.bounds().tolist()})"
