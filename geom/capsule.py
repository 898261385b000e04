"""The solid capsule (a segment swept by a ball): ``Capsule(start, end, radius)``."""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_positive, as_vector, frozen
from ._primitive import Primitive, pad_bounds
from .cylinder import axis_frame

__all__ = ["Capsule"]


class Capsule(Primitive):
    """The points closer than ``radius`` to the segment from ``start`` to ``end``.

    Parameters
    ----------
    start, end : (3,) array_like
        The axis' end points (the centres of the two hemispheres). ``start == end`` is
        allowed and gives a sphere (its axis is then taken as +z for the local frame).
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
    ``signed_distance`` is ``|x - q| - radius`` with ``q`` the closest point of the axis
    segment (in local coordinates ``q = (0, 0, clip(z, -half_length, half_length))``,
    Ericson, Real-Time Collision Detection, 5.1.2); ``contains`` is
    ``signed_distance < 0``. ``normal`` is ``(x - q) / |x - q|``; on the axis itself,
    where the gradient does not exist, it is ``v1 = frame[:, 0]`` (and ``closest_point``
    is ``q + radius * v1``).

    ``intersect_segments``: the capsule is the union of a finite cylinder (the stable
    quadratic on the radial coordinates, cut by the slab between the axis' ends) and
    the two end balls, and it is convex, so the line's interval is the hull of the
    three intervals. The surface has no flat parts, so a segment starting on it hits at
    ``t = 0``; a zero-length segment hits exactly when its point is on the surface. The
    normal at the hit is the capsule's normal at the hit point.

    Examples
    --------
    >>> import geom
    >>> pill = geom.Capsule(start=[0, 0, 0], end=[0, 0, 2], radius=0.5)
    >>> pill.signed_distance([[0, 0, 3], [1, 0, 1]])
    array([0.5, 0.5])
    >>> hits = pill.intersect_segments([0, 0, 5], [0, 0, 0])
    >>> bool(hits.hit), float(hits.t)
    (True, 0.5)
    """

    def __init__(self, start: ArrayLike, end: ArrayLike, radius: float) -> None:
        self.start = frozen(as_vector(start, "start"), start)
        self.end = frozen(as_vector(end, "end"), end)
        self.radius = as_positive(radius, "radius")
        for name in ("start", "end", "radius"):
            self._check_range(getattr(self, name), name)
        self.middle, self.frame, self.half_length = axis_frame(
            self.start, self.end, allow_point=True
        )

    # ---- queries (kernels in geom/_kernels/primitives.py) ----------------------------

    kind = "capsule"

    def _parameters(self):
        return (self.middle, self.frame, self.radius, self.half_length)


    def bounds(self):
        lower = np.minimum(self.start, self.end) - self.radius
        upper = np.maximum(self.start, self.end) + self.radius
        return pad_bounds(lower, upper)

    def __repr__(self):
        return (
            f"Capsule(start={self.start.tolist()}, end={self.end.tolist()}, "
            f"radius={self.radius})"
        )
