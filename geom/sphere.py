"""The solid ball: ``Sphere(center, radius)``."""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_positive, as_vector, frozen
from ._primitive import Primitive, pad_bounds

__all__ = ["Sphere"]

_IDENTITY = np.eye(3)


class Sphere(Primitive):
    """The solid ball ``|x - center| < radius``.

    Parameters
    ----------
    center : (3,) array_like
    radius : float
        Positive and finite.

    Attributes
    ----------
    center : (3,) float64
    radius : float

    Notes
    -----
    ``signed_distance`` is ``|x - center| - radius`` (the norm computed without
    overflow), ``contains`` is ``signed_distance < 0``. At the centre itself the
    gradient does not exist: ``normal`` returns ``+x`` (``(1, 0, 0)``) there and
    ``closest_point`` returns ``center + radius * (1, 0, 0)``.

    ``intersect_segments`` solves the quadratic in the stable forms described in
    :func:`geom._kernels.primitives.ball_interval`; a segment starting on the sphere
    hits at ``t = 0``, one starting inside hits where it leaves, and one whose ends
    differ in being inside always hits. A tangent touch is decided by rounding. A
    zero-length segment hits (``t = 0``) exactly when its point is on the sphere.

    Examples
    --------
    >>> import geom
    >>> ball = geom.Sphere(center=[0, 0, 0], radius=1.0)
    >>> ball.signed_distance([[0, 0, 0], [3, 0, 4]])
    array([-1.,  4.])
    >>> ball.closest_point([0, 0, 2]).point
    array([0., 0., 1.])
    >>> ball.normal([0, 0, 0])  # the centre has a fixed normal, never NaN
    array([1., 0., 0.])
    """

    def __init__(self, center: ArrayLike, radius: float) -> None:
        self.center = frozen(as_vector(center, "center"), center)
        self.radius = as_positive(radius, "radius")
        for name in ("center", "radius"):
            self._check_range(getattr(self, name), name)

    # ---- queries: a sphere is a capsule whose axis is a point (identity frame, half
    # length 0), so it runs the capsule kernels of geom/_kernels/primitives.py; the
    # capsule's axis direction v1 is then +x.

    kind = "capsule"

    def _parameters(self):
        return (self.center, _IDENTITY, self.radius, 0.0)


    def bounds(self):
        return pad_bounds(self.center - self.radius, self.center + self.radius)

    def __repr__(self):
        return f"Sphere(center={self.center.tolist()}, radius={self.radius})"
