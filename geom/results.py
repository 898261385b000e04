"""Result types shared by every shape."""

from typing import NamedTuple

import numpy as np

__all__ = ["ClosestPoints", "SegmentHits", "SegmentCrossings"]


class ClosestPoints(NamedTuple):
    """Closest points on a surface.

    Attributes
    ----------
    point : (n, 3) float64
        The closest point on the surface.
    distance : (n,) float64
        Unsigned Euclidean distance from the query point to ``point``.
    index : (n,) intp
        Triangle or cell holding ``point``; -1 where an index means nothing
        (analytic primitives, implicit functions).

    Examples
    --------
    A NamedTuple: unpack it or use the fields.

    >>> import geom
    >>> point, distance, index = geom.Sphere([0, 0, 0], 1.0).closest_point([[0, 0, 3.0]])
    >>> point, distance, index
    (array([[0., 0., 1.]]), array([2.]), array([-1]))
    """

    point: np.ndarray
    distance: np.ndarray
    index: np.ndarray  # type: ignore[assignment]  # shadows tuple.index on purpose


class SegmentHits(NamedTuple):
    """First crossings of segments with a surface.

    Attributes
    ----------
    hit : (n,) bool
        Whether the segment meets the surface.
    t : (n,) float64
        Segment parameter of the first crossing in [0, 1]; ``inf`` on a miss.
    point : (n, 3) float64
        ``start + t * (end - start)``; NaN on a miss.
    normal : (n, 3) float64
        Unit outward surface normal at the crossing; NaN on a miss.
    index : (n,) intp
        Triangle or cell crossed; -1 on a miss or where an index means nothing.

    Examples
    --------
    >>> import geom
    >>> hits = geom.Plane([0, 0, 0], [0, 0, 1]).intersect_segments([[0, 0, 1.0]], [[0, 0, -3.0]])
    >>> hits.hit, hits.t, hits.point
    (array([ True]), array([0.25]), array([[0., 0., 0.]]))
    """

    hit: np.ndarray
    t: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    index: np.ndarray  # type: ignore[assignment]  # shadows tuple.index on purpose

    @classmethod
    def misses(cls, n):
        """``n`` misses: hit False, t inf, NaN point and normal, index -1.

        Examples
        --------
        >>> import geom
        >>> misses = geom.SegmentHits.misses(1)
        >>> misses.hit, misses.t, misses.point, misses.index
        (array([False]), array([inf]), array([[nan, nan, nan]]), array([-1]))
        """
        return cls(
            np.zeros(n, dtype=bool),
            np.full(n, np.inf),
            np.full((n, 3), np.nan),
            np.full((n, 3), np.nan),
            np.full(n, -1, dtype=np.intp),
        )


class SegmentCrossings(NamedTuple):
    """Every crossing of segments with a surface, in order along each segment.

    The crossings of segment ``i`` are the rows ``offsets[i]:offsets[i + 1]`` of the
    per-crossing arrays (compressed sparse rows, as in ``scipy.sparse.csr_matrix``), sorted
    by ``t``.

    Attributes
    ----------
    offsets : (n + 1,) intp
        ``offsets[0] == 0``, non-decreasing, ``offsets[n] == m`` (the number of crossings).
    t : (m,) float64
        Segment parameter of each crossing in [0, 1].
    point : (m, 3) float64
        ``start + t * (end - start)`` (exactly ``end`` at ``t = 1``).
    normal : (m, 3) float64
        Unit outward surface normal at the crossing.
    index : (m,) intp
        Triangle or cell crossed; -1 where an index means nothing.
    entering : (m,) bool
        True where the segment goes from outside to inside the solid there.
    inside_length : (n,) float64
        Length of each segment that lies inside the solid.

    Examples
    --------
    A segment through a sphere enters and leaves; one beside it crosses nothing:

    >>> import geom
    >>> c = geom.Sphere([0, 0, 0], 1.0).segment_crossings([[-2, 0, 0], [-2, 5, 0]],
    ...                                                   [[2, 0, 0], [2, 5, 0]])
    >>> c.offsets, c.t, c.entering, c.inside_length
    (array([0, 2, 2]), array([0.25, 0.75]), array([ True, False]), array([2., 0.]))
    """

    offsets: np.ndarray
    t: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    index: np.ndarray  # type: ignore[assignment]  # shadows tuple.index on purpose
    entering: np.ndarray
    inside_length: np.ndarray

    @property
    def segment(self):
        """``(m,) intp``: the segment each crossing belongs to."""
        counts = np.diff(self.offsets)
        return np.repeat(np.arange(counts.shape[0], dtype=np.intp), counts)

    @classmethod
    def empty(cls, n):
        """``n`` segments without crossings (``inside_length`` 0).

        Examples
        --------
        >>> import geom
        >>> empty = geom.SegmentCrossings.empty(2)
        >>> empty.offsets, empty.t.shape, empty.inside_length
        (array([0, 0, 0]), (0,), array([0., 0.]))
        """
        return cls(np.zeros(n + 1, dtype=np.intp), np.zeros(0), np.zeros((0, 3)),
                   np.zeros((0, 3)), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool),
                   np.zeros(n))
