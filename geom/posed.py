"""A shape moved by a rigid motion, without copying or rebuilding it: :class:`Posed`."""

import numpy as np

from ._array import as_array, as_points, as_vector, frozen, unbatch
from ._primitive import orthonormal_rotation
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Posed", "as_pose"]

# a rotation must be orthonormal to this (|R^T R - I| entrywise), as Box's rotation
_ORTHONORMAL_TOLERANCE = 1e-9


def as_pose(rotation=None, translation=None):
    """Validate a rigid pose.

    Parameters
    ----------
    rotation : (3, 3) or (4, 4) array_like of float, optional
        A proper rotation (orthonormal to 1e-9 entrywise, determinant +1), or one 4x4 rigid
        matrix ``[[R, T], [0, 0, 0, 1]]`` (then ``translation`` must be None). Default:
        identity.
    translation : (3,) array_like of float, optional
        Finite. Default: zero.

    Returns
    -------
    rotation : (3, 3) float64
        The nearest exactly orthonormal matrix (the input itself when it is orthonormal to
        rounding; :func:`geom._kernels.primitives.orthonormal_rotation`), read-only.
    translation : (3,) float64, read-only
    """
    t_source = translation
    if rotation is None:
        matrix = np.eye(3)
    else:
        matrix = as_array(rotation, "rotation")
        if matrix.shape == (4, 4):
            if translation is not None:
                raise ValueError("translation must be None when rotation is a 4x4 matrix")
            if not np.array_equal(matrix[3], [0.0, 0.0, 0.0, 1.0]):
                raise ValueError(
                    f"rotation (a 4x4 rigid matrix) must have last row [0, 0, 0, 1], got "
                    f"{matrix[3].tolist()}")
            translation = t_source = matrix[:3, 3]
            matrix = matrix[:3, :3]
        elif matrix.shape != (3, 3):
            raise ValueError(f"rotation must have shape (3, 3) or (4, 4), got {matrix.shape}")
        error = np.max(np.abs(matrix.T @ matrix - np.eye(3)))
        if not error <= _ORTHONORMAL_TOLERANCE:
            raise ValueError(f"rotation must be orthonormal to 1e-9, |R^T R - I| = {error:.3g}")
        if not np.linalg.det(matrix) > 0:
            raise ValueError("rotation must be a proper rotation (determinant +1), got a "
                             "reflection")
        matrix = orthonormal_rotation(np.ascontiguousarray(matrix), "rotation",
                                      _ORTHONORMAL_TOLERANCE)
    vector = np.zeros(3) if translation is None else as_vector(translation, "translation")
    return frozen(matrix, rotation), frozen(vector, t_source)


def _rotate(matrix, rows):
    """``matrix @ row`` for every row of ``rows (n, 3)``, in one fixed order of operations
    (no BLAS, no fused multiply-add): the same bits for any batch size."""
    return rows[:, 0:1] * matrix[:, 0] + rows[:, 1:2] * matrix[:, 1] + rows[:, 2:3] * matrix[:, 2]


class Posed(Shape):
    """A shape moved by a rigid motion: ``world = rotation @ local + translation``.

    Made by :meth:`geom.Shape.posed`; building one costs O(1): it keeps the original shape
    (:attr:`base`) and shares all its arrays and trees.

    Parameters
    ----------
    base : geom.Shape
        The shape in its own frame. A :class:`Posed` base is composed into one pose of its
        own base.
    rotation, translation
        As :func:`as_pose` (a 3x3 rotation and a translation, or one 4x4 rigid matrix).

    Attributes
    ----------
    base : geom.Shape
        The shape in its own frame (never a :class:`Posed`).
    rotation : (3, 3) float64, read-only
    translation : (3,) float64, read-only
    distance_is_exact : bool
        The base's.

    Notes
    -----
    Every query maps its points into the base's frame, ``local = rotation.T @ (x -
    translation)`` (:meth:`to_local`), asks the base, and maps the results back:
    closest points by :meth:`to_world`, normals rotated, distances, ``t`` and indices
    unchanged. A segment hit's ``point`` is ``start + t (end - start)`` of the world
    segment. Mapping rounds (a few ulps of the coordinates and the translation), so
    **decisions are exact for the query as mapped into the shape's frame in float64**, as
    the base decides them there: ``posed.contains(x) == base.contains(posed.to_local(x))``
    bit for bit, and likewise for every query; relative to a shape built from transformed
    geometry the answers agree to rounding (a point within a few ulps of the surface may
    be decided either way).

    ``bounds`` is the box around the base's bounds moved by the pose (the exact interval
    image, padded by a few ulps; infinite where it must be), so it may be larger than the
    moved shape's own tight box. ``posed`` of a posed shape composes the two poses into
    one (``R2 R1``, ``R2 T1 + T2``, rounded once each). A pickle holds the base and the
    pose.

    Examples
    --------
    A box of half extents (2, 1, 1) turned a quarter turn about z and moved up by 5:

    >>> import numpy as np, geom
    >>> quarter = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    >>> box = geom.Box([0, 0, 0], [2, 1, 1]).posed(quarter, [0, 0, 5])
    >>> box.contains([[0, 1.5, 5], [1.5, 0, 5]])
    array([ True, False])
    >>> box.to_local([0, 1.5, 5])
    array([1.5, 0. , 0. ])
    """

    def __init__(self, base, rotation=None, translation=None):
        if not isinstance(base, Shape):
            raise ValueError(f"base must be a geom.Shape, got {type(base).__name__}")
        r, t = as_pose(rotation, translation)
        if isinstance(base, Posed):  # world = r (R1 local + T1) + t
            r, t = frozen(r @ base.rotation), frozen(_rotate(r, base.translation[None])[0] + t)
            base = base.base
        self._base, self._rotation, self._translation = base, r, t
        self.distance_is_exact = base.distance_is_exact

    base = property(lambda self: self._base, doc="The shape in its own frame.")
    rotation = property(lambda self: self._rotation, doc="(3, 3) float64, read-only.")
    translation = property(lambda self: self._translation, doc="(3,) float64, read-only.")

    def posed(self, rotation=None, translation=None):
        """This shape moved once more (composed into one pose of :attr:`base`).

        Examples
        --------
        >>> import geom
        >>> twice = geom.Sphere([0, 0, 0], 1.0).posed(translation=[1, 0, 0]).posed(
        ...     translation=[0, 2, 0])
        >>> twice.translation, type(twice.base).__name__
        (array([1., 2., 0.]), 'Sphere')
        """
        return Posed(self, rotation, translation)

    @property
    def matrix(self):
        """The pose as a ``(4, 4)`` rigid matrix ``[[R, T], [0, 0, 0, 1]]``.

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).posed(translation=[1, 2, 3]).matrix[:3, 3]
        array([1., 2., 3.])
        """
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self._rotation, self._translation
        return m

    # ---- frames ---------------------------------------------------------------------

    def to_local(self, points):
        """Points in the base's frame: ``rotation.T @ (x - translation)``.

        Parameters
        ----------
        points : (n, 3) or (3,) array_like of float

        Returns
        -------
        (n, 3) or (3,) float64

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).posed(translation=[1, 2, 3]).to_local([1, 2, 4])
        array([0., 0., 1.])
        """
        p, single = as_points(points)
        return unbatch(self._to_local(p), single)

    def to_world(self, points):
        """Points of the base's frame in world coordinates: ``rotation @ x + translation``.

        Parameters
        ----------
        points : (n, 3) or (3,) array_like of float

        Returns
        -------
        (n, 3) or (3,) float64

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).posed(translation=[1, 2, 3]).to_world([0, 0, 1])
        array([1., 2., 4.])
        """
        p, single = as_points(points)
        return unbatch(self._to_world(p), single)

    def _to_local(self, points):
        return _rotate(self._rotation.T, points - self._translation)

    def _to_world(self, points):
        return _rotate(self._rotation, points) + self._translation

    # ---- queries --------------------------------------------------------------------

    def _contains(self, points):
        return self._base.contains(self._to_local(points))

    def _signed_distance(self, points):
        return self._base.signed_distance(self._to_local(points))

    def _closest_point(self, points):
        q, distance, index = self._base.closest_point(self._to_local(points))
        return ClosestPoints(self._to_world(q), distance, index)

    def _normal(self, points):
        return _rotate(self._rotation, self._base.normal(self._to_local(points)))

    def _intersect_segments(self, starts, ends):
        hit, t, _, normal, index = self._base.intersect_segments(self._to_local(starts),
                                                                 self._to_local(ends))
        point = np.full_like(starts, np.nan)
        point[hit] = starts[hit] + t[hit, None] * (ends[hit] - starts[hit])
        return SegmentHits(hit, t, point, _rotate(self._rotation, normal), index)

    def bounds(self):
        """``(2, 3)`` float64: a box around the base's bounds moved by the pose (see Notes).

        Examples
        --------
        >>> import numpy as np, geom
        >>> moved = geom.Sphere([0, 0, 0], 1.0).posed(translation=[5, 0, 0])
        >>> np.round(moved.bounds(), 9)
        array([[ 4., -1., -1.],
               [ 6.,  1.,  1.]])
        """
        lower, upper = self._base.bounds()
        r = self._rotation
        # interval image of the box: per world axis, each term r_ij [lower_j, upper_j]
        # (0 where r_ij is 0, so infinite extents along unused axes do not give NaN)
        with np.errstate(invalid="ignore"):
            low = np.where(r > 0, r * lower, np.where(r < 0, r * upper, 0.0))
            high = np.where(r > 0, r * upper, np.where(r < 0, r * lower, 0.0))
        size = np.maximum(np.abs(low), np.abs(high))
        low = low[:, 0] + low[:, 1] + low[:, 2] + self._translation
        high = high[:, 0] + high[:, 1] + high[:, 2] + self._translation
        if not self._translation.any() and np.all((r == 0.0) | (np.abs(r) == 1.0)):
            return np.array([low, high])  # an axis permutation: exact, nothing to pad
        # a few ulps of the terms summed (infinite bounds need no padding)
        size = np.where(np.isfinite(size), size, 0.0).sum(axis=1) + np.abs(self._translation)
        pad = 8.0 * np.finfo(np.float64).eps * size
        return np.array([low - pad, high + pad])

    def __repr__(self):
        return (f"Posed({self._base!r}, rotation={self._rotation.tolist()}, "
                f"translation={self._translation.tolist()})")
