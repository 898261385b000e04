"""Result types shared by every shape."""

from typing import NamedTuple

import numpy as np

__all__ = ["ClosestPoints", "SegmentHits"]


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
    """

    hit: np.ndarray
    t: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    index: np.ndarray  # type: ignore[assignment]  # shadows tuple.index on purpose

    @classmethod
    def misses(cls, n):
        """``n`` misses: hit False, t inf, NaN point and normal, index -1."""
        return cls(
            np.zeros(n, dtype=bool),
            np.full(n, np.inf),
            np.full((n, 3), np.nan),
            np.full((n, 3), np.nan),
            np.full(n, -1, dtype=np.intp),
        )
