"""The solid oriented box: ``Box(center, half_extents, rotation=None)``."""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_array, as_vector, frozen
from ._primitive import Primitive, orthonormal_rotation, pad_bounds

__all__ = ["Box"]


class Box(Primitive):
    """The solid box ``|local_k| < half_extents_k`` for k = 0, 1, 2.

    Parameters
    ----------
    center : (3,) array_like
    half_extents : (3,) array_like
        Positive, finite.
    rotation : (3, 3) array_like, optional
        Columns are the box's axes in world coordinates: ``world = center + rotation @
        local``. It must be orthonormal to 1e-9 with determinant +1; the nearest exactly
        orthonormal matrix is stored (see
        :func:`geom._primitive.orthonormal_rotation`). Default: identity.

    Attributes
    ----------
    center : (3,) float64
    half_extents : (3,) float64
    rotation : (3, 3) float64

    Notes
    -----
    Every query works in local coordinates ``local = rotation.T @ (x - center)`` (one
    rounding per operation); after that the decisions are exact: ``|local_k| -
    half_extents_k`` has the sign of the true difference, and ``contains`` (``all
    |local_k| < half_extents_k``, i.e. ``signed_distance < 0``) is exact for the
    computed local point.

    - ``signed_distance`` outside is the norm of the excess over the half extents,
      inside minus the distance to the nearest face.
    - ``closest_point`` of an inside point is the nearest face point (the surface, not
      the solid).
    - ``normal`` outside is the direction from the closest point, inside the nearest
      face's normal. Ties between faces (the box's centre, the medial planes inside) go
      to the first face in the order +x, -x, +y, -y, +z, -z of the local axes (``+`` for
      a zero coordinate). On an edge or corner the gradient is undefined; the normal
      there is the normalised sum of the normals of the faces that touch the point.
    - ``intersect_segments`` is a slab test in local coordinates (Kay and Kajiya 1986;
      Ericson, Real-Time Collision Detection, 5.3.3) with closed faces: touching an edge
      or a corner hits, a segment that starts on the surface hits at ``t = 0`` unless it
      lies in the plane of every face its start touches (then it hits where it leaves
      the box, if it does within the segment), a segment lying in a face's plane hits
      where it meets a face it is not parallel to, a zero-length segment hits exactly
      when its point is on the surface. The normal at the hit is the normalised sum of
      the faces touched there (one face except at edges and corners).

    Examples
    --------
    >>> import geom
    >>> box = geom.Box(center=[0, 0, 0], half_extents=[1, 2, 3])
    >>> box.contains([[0.5, 1.5, 2.5], [1.5, 0, 0]])
    array([ True, False])
    >>> box.signed_distance([0, 0, 0])
    np.float64(-1.0)
    >>> box.bounds()
    array([[-1., -2., -3.],
           [ 1.,  2.,  3.]])
    """

    def __init__(self, center: ArrayLike, half_extents: ArrayLike,
                 rotation: ArrayLike | None = None) -> None:
        self.center = frozen(as_vector(center, "center"), center)
        self.half_extents = frozen(as_vector(half_extents, "half_extents"), half_extents)
        for name in ("center", "half_extents"):
            self._check_range(getattr(self, name), name)
        if not np.all(self.half_extents > 0):
            raise ValueError(f"half_extents must be positive, got {self.half_extents.tolist()}")
        if rotation is None:
            self.rotation = np.eye(3)
        else:
            matrix = as_array(rotation, "rotation")
            if matrix.shape != (3, 3):
                raise ValueError(f"rotation must have shape (3, 3), got {matrix.shape}")
            self.rotation = frozen(orthonormal_rotation(matrix, "rotation"), rotation)

    # ---- queries (kernels in geom/_kernels/primitives.py) ----------------------------

    kind = "box"

    def _parameters(self):
        return (self.center, self.rotation, self.half_extents)


    def bounds(self):
        extent = np.abs(self.rotation) @ self.half_extents
        return pad_bounds(self.center - extent, self.center + extent)

    def __repr__(self):
        return (
            f"Box(center={self.center.tolist()}, half_extents={self.half_extents.tolist()}, "
            f"rotation={self.rotation.tolist()})"
        )
