"""The solid capped cylinder: ``Cylinder(start, end, radius)``."""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_positive, as_vector, frozen
from ._primitive import Primitive, pad_bounds, perpendicular_frame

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
        and ``v2`` from :func:`geom._primitive.perpendicular_frame`.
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


class Cylinder(Primitive):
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
    ``contains`` is ``signed_distance < 0``. ``closest_point`` of an inside point is the
    nearest point of the surface (of a cap or of the side), not of the solid.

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

    Examples
    --------
    >>> import geom
    >>> can = geom.Cylinder(start=[0, 0, 0], end=[0, 0, 2], radius=0.5)
    >>> can.signed_distance([[0, 0, 1], [2, 0, 1], [0, 0, 3]])
    array([-0.5,  1.5,  1. ])
    >>> can.normal([0, 0, 2.5])
    array([0., 0., 1.])
    """

    def __init__(self, start: ArrayLike, end: ArrayLike, radius: float) -> None:
        self.start = frozen(as_vector(start, "start"), start)
        self.end = frozen(as_vector(end, "end"), end)
        self.radius = as_positive(radius, "radius")
        for name in ("start", "end", "radius"):
            self._check_range(getattr(self, name), name)
        self.middle, self.frame, self.half_length = axis_frame(self.start, self.end)

    # ---- queries (kernels in geom/_kernels/primitives.py) ----------------------------

    kind = "cylinder"

    def _parameters(self):
        return (self.middle, self.frame, self.radius, self.half_length)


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
