"""The half-space below a plane: ``Plane(point, normal)``."""

import numpy as np

from ._array import as_vector, frozen
from ._kernels.primitives import unit_vector
from ._primitive import Primitive

__all__ = ["Plane"]


class Plane(Primitive):
    """The solid half-space ``(x - point) . normal < 0``; its surface is the plane.

    Parameters
    ----------
    point : (3,) array_like
        Any point of the plane.
    normal : (3,) array_like
        Outward normal (nonzero; it is normalised).

    Attributes
    ----------
    point : (3,) float64
    unit_normal : (3,) float64
        ``normal`` scaled to unit length.

    Notes
    -----
    ``signed_distance`` is ``(x - point) . unit_normal``, exact up to the rounding of
    that dot product (the normalisation of ``normal`` adds one rounding per
    component). ``contains`` is ``signed_distance < 0``, so points whose computed
    distance is 0 lie on the surface and are outside. ``normal`` is ``unit_normal``
    everywhere. ``bounds`` is infinite except along an axis-aligned normal, where the
    solid ends at the plane.

    ``intersect_segments``: a segment starting on the plane hits at ``t = 0``; one
    lying in the plane (both ends at distance 0, nonzero length) does not hit
    (DESIGN.md, "What counts as a hit"); a zero-length segment hits (``t = 0``)
    exactly when its point is on the plane. Otherwise ``t = d0 / (d0 - d1)`` from the
    end points' signed distances, so a segment whose ends are on different sides
    always hits.
    """

    def __init__(self, point, normal):
        self.point = frozen(as_vector(point, "point"), point)
        self.unit_normal = frozen(unit_vector(as_vector(normal, "normal"), "normal"), normal)

    # ---- queries (kernels in geom/_kernels/primitives.py) ----------------------------

    kind = "plane"

    def _parameters(self):
        return (self.point, self.unit_normal)


    def bounds(self):
        lower = np.full(3, -np.inf)
        upper = np.full(3, np.inf)
        axis = np.flatnonzero(self.unit_normal != 0.0)
        if axis.size == 1:
            k = axis[0]
            if self.unit_normal[k] > 0:
                upper[k] = self.point[k]
            else:
                lower[k] = self.point[k]
        return np.array([lower, upper])

    def __repr__(self):
        return f"Plane(point={self.point.tolist()}, normal={self.unit_normal.tolist()})"
