"""The half-space below a plane: ``Plane(point, normal)``."""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_vector, frozen
from ._primitive import Primitive, unit_vector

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
    (the documentation's Contracts page, "Hits"); a zero-length segment hits (``t = 0``)
    exactly when its point is on the plane. Otherwise ``t = d0 / (d0 - d1)`` from the
    end points' signed distances, so a segment whose ends are on different sides
    always hits.

    Examples
    --------
    >>> import geom
    >>> floor = geom.Plane(point=[0, 0, 0], normal=[0, 2, 0])
    >>> floor.contains([[0, -1, 0], [0, 1, 0]])
    array([ True, False])
    >>> floor.signed_distance([3.0, 0.5, 7.0])
    np.float64(0.5)
    >>> float(floor.intersect_segments([0, 1, 0], [0, -1, 0]).t)
    0.5
    """

    def __init__(self, point: ArrayLike, normal: ArrayLike) -> None:
        self.point = frozen(as_vector(point, "point"), point)
        self.unit_normal = frozen(unit_vector(as_vector(normal, "normal"), "normal"), normal)

    # ---- queries (kernels in geom/_kernels/primitives.py) ----------------------------

    kind = "plane"

    def _parameters(self):
        return (self.point, self.unit_normal)


    def _ray_reach(self, origins, unit):
        # the plane is unbounded: the ray meets it at -d / (u . n) (d the origin's signed
        # distance) when it heads toward it; else it can only touch it at its origin
        distance = (origins - self.point) @ self.unit_normal
        cosine = unit @ self.unit_normal
        with np.errstate(divide="ignore", invalid="ignore"):
            toward = np.where(distance * cosine < 0.0, -distance / cosine, 0.0)
        scale = float(np.abs(origins).max()) + float(np.abs(self.point).max()) + 1.0
        return np.exp2(np.ceil(np.log2(toward * (1.0 + 2.0**-20) + 2.0**-20 * scale + 1.0)))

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
