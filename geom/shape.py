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
from .results import ClosestPoints, SegmentHits

__all__ = ["Shape"]


def _freeze(value):
    """``value`` with every array in it (itself, or the items of a tuple or list) read-only."""
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif isinstance(value, (tuple, list)):
        for item in value:
            _freeze(item)
    return value


class Shape:
    """Base class of every geometric object.

    Attributes
    ----------
    distance_is_exact : bool
        True when ``signed_distance`` is the exact Euclidean distance to the
        surface (to rounding). Where it is False the class documents what the
        value bounds; the sign stays exact wherever it can.
    """

    distance_is_exact = True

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
        return unbatch(self._intersect_segments(s, e), single)

    def bounds(self):
        """Axis-aligned bounds, ``(2, 3)`` float64: lower and upper corner (may be inf)."""
        raise NotImplementedError

    def posed(self, rotation=None, translation=None):
        """This shape moved by a rigid motion: ``world = rotation @ local + translation``.

        O(1): the result (a :class:`geom.Posed`) shares every array and tree with this
        shape. Its queries map points and segments into this shape's frame and the results
        back; decisions are exact for the query as mapped into this frame in float64.

        Parameters
        ----------
        rotation : (3, 3) or (4, 4) array_like of float, optional
            A proper rotation (orthonormal to 1e-9, determinant +1; default identity), or
            one 4x4 rigid matrix ``[[R, T], [0, 0, 0, 1]]`` in place of both arguments.
        translation : (3,) array_like of float, optional
            Finite; default zero.

        Returns
        -------
        geom.Posed
        """
        from .posed import Posed

        return Posed(self, rotation, translation)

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

    def __setattr__(self, name, value):
        # Shapes are immutable (DESIGN.md): every array a shape keeps is read-only, so that
        # writing into one raises NumPy's error instead of leaving stale trees. Constructors
        # pass arrays that may share memory with the caller's through ``_array.frozen`` (a
        # copy); what the shape made itself (trees, normals, lazily built data) is frozen
        # here, in place.
        object.__setattr__(self, name, _freeze(value))

    def __setstate__(self, state):
        # unpickled arrays come back writable: freeze them again
        for name, value in state.items():
            setattr(self, name, value)

    def __repr__(self):
        return f"{type(self).__name__}(bounds={self.bounds().tolist()})"
