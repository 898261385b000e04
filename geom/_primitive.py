"""The base of the analytic primitives: every query is one closed-form numba kernel.

Also here, in plain NumPy, the set-up helpers the primitives' constructors share and the
drivers that allocate the result arrays and run the kernels of
:mod:`geom._kernels.primitives` (the kernels themselves import no result type).
"""

import numpy as np

from . import _hessian
from ._array import MAX_PRIMITIVE_COORDINATE, check_magnitudes
from ._kernels.primitives import KERNELS, PARALLEL_MIN_ROWS
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = [
    "Primitive",
    "unit_vector",
    "perpendicular_frame",
    "orthonormal_rotation",
    "pad_bounds",
    "point_query",
    "segment_query",
]


# ---- NumPy set-up helpers used by the classes -----------------------------------------


def unit_vector(vector, name):
    """A ``(3,)`` vector scaled to unit length; ``ValueError`` naming ``name`` if it is zero."""
    scale = np.max(np.abs(vector))
    if not scale > 0:
        raise ValueError(f"{name} must be a nonzero vector, got {vector.tolist()}")
    scaled = vector / scale  # scaling first avoids underflow of tiny vectors
    return scaled / np.sqrt(scaled @ scaled)


def perpendicular_frame(axis):
    """A deterministic right-handed orthonormal frame whose third column is ``axis``.

    The first column is ``axis x e_k`` normalised, with ``e_k`` the coordinate axis least
    aligned with ``axis`` (the first such one on ties), the second completes the frame.

    Parameters
    ----------
    axis : (3,) float64, unit length

    Returns
    -------
    (3, 3) float64: columns ``(v1, v2, axis)``.
    """
    least = int(np.argmin(np.abs(axis)))
    basis = np.zeros(3)
    basis[least] = 1.0
    first = np.cross(axis, basis)
    first /= np.sqrt(first @ first)
    second = np.cross(axis, first)
    second /= np.sqrt(second @ second)
    return np.ascontiguousarray(np.column_stack([first, second, axis]))


def orthonormal_rotation(rotation, name, tolerance=1e-9):
    """Validate a rotation matrix and return the nearest exactly orthonormal one.

    Parameters
    ----------
    rotation : (3, 3) float64
        Checked to be orthonormal (``|R^T R - I| <= tolerance`` entrywise) with
        determinant +1.

    Returns
    -------
    (3, 3) float64
        The input itself when it is orthonormal to rounding (``|R^T R - I| <= 8 eps``),
        else the orthogonal polar factor ``U V^T`` of the SVD ``R = U S V^T`` (the closest
        rotation in the Frobenius norm; Higham, Accuracy and Stability of Numerical
        Algorithms, 2nd ed., section 8.1), which differs from the input by at most about
        ``tolerance`` and is orthonormal to rounding.
    """
    error = np.max(np.abs(rotation.T @ rotation - np.eye(3)))
    if not error <= tolerance:
        raise ValueError(
            f"{name} must be orthonormal (columns are the box's axes), |R^T R - I| = {error:.3g}"
        )
    if not np.linalg.det(rotation) > 0:
        raise ValueError(f"{name} must be a proper rotation (determinant +1), got a reflection")
    if error <= 8 * np.finfo(np.float64).eps:
        return np.ascontiguousarray(rotation)  # orthonormal to rounding already: keep it
    u, _, vt = np.linalg.svd(rotation)
    return np.ascontiguousarray(u @ vt)


def pad_bounds(lower, upper):
    """Widen ``(3,)`` bounds by a few ulps of their magnitude so rounding stays inside.

    Returns
    -------
    (2, 3) float64
    """
    scale = np.maximum(np.abs(lower), np.abs(upper))
    pad = 8.0 * np.finfo(np.float64).eps * scale
    return np.array([lower - pad, upper + pad])


# ---- NumPy drivers of the kernels -----------------------------------------------------

_NO_ROWS = np.empty((0, 3))


def point_query(kernel, points, parameters, what):
    """Run a point kernel for one query.

    Parameters
    ----------
    kernel : {"plane_points", "box_points", "cylinder_points", "capsule_points"}
        Name of the kernel (serial below ``PARALLEL_MIN_ROWS`` rows, else parallel).
    points : (n, 3) float64, C-contiguous
    parameters : tuple
        The shape's arguments of ``kernel`` between ``points`` and the flags.
    what : {"distance", "closest", "normal"}

    Returns
    -------
    (n,) float64 signed distances, a ``ClosestPoints`` (distance ``|signed distance|``,
    index -1) or ``(n, 3)`` float64 unit normals.
    """
    n = points.shape[0]
    distances = np.empty(n)
    closest = np.empty((n, 3)) if what == "closest" else _NO_ROWS
    normals = np.empty((n, 3)) if what == "normal" else _NO_ROWS
    serial, parallel = KERNELS[kernel]
    run = serial if n < PARALLEL_MIN_ROWS else parallel
    run(points, *parameters, what == "closest", what == "normal", distances, closest, normals)
    if what == "closest":
        return ClosestPoints(closest, np.abs(distances), np.full(n, -1, dtype=np.intp))
    if what == "normal":
        return normals
    return distances


def segment_query(kernel, starts, ends, parameters):
    """Run the segment kernel named ``kernel``; returns ``SegmentHits`` (index -1)."""
    n = starts.shape[0]
    hits = SegmentHits(
        np.empty(n, dtype=np.bool_),
        np.empty(n),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.full(n, -1, dtype=np.intp),
    )
    serial, parallel = KERNELS[kernel]
    run = serial if n < PARALLEL_MIN_ROWS else parallel
    run(starts, ends, *parameters, hits.hit, hits.t, hits.point, hits.normal)
    return hits


class Primitive(Shape):
    """A shape answered by the kernels ``<kind>_points`` and ``<kind>_segments`` of
    :mod:`geom._kernels.primitives`.

    Subclasses set the class attribute ``kind`` and implement ``_parameters()``, the tuple
    of arrays and numbers the kernels take after the query rows, and check their own
    parameters with :meth:`_check_range`.

    *Range.* Every coordinate and length (parameters, query points, segment ends) must have
    ``|x| <= 2**1022`` (about 4.5e307, ``geom._array.MAX_PRIMITIVE_COORDINATE``), so that
    differences and sums of two stay finite; larger ones raise ``ValueError`` naming the
    argument (a cylinder from -1e308 to 1e308 answered NaN). Tiny magnitudes are exact.
    """

    kind: str | None = None
    has_distance_hessian = True

    def _parameters(self):
        raise NotImplementedError

    @staticmethod
    def _check_range(value, name):
        """``value`` unchanged, or ``ValueError`` naming ``name`` outside the range."""
        return check_magnitudes(value, name, high=MAX_PRIMITIVE_COORDINATE, low=0.0)

    def _signed_distance(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "distance")

    def _closest_point(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "closest")

    def _normal(self, points):
        self._check_range(points, "points")
        return point_query(f"{self.kind}_points", points, self._parameters(), "normal")

    def _intersect_segments(self, starts, ends):
        self._check_range(starts, "starts")
        self._check_range(ends, "ends")
        return segment_query(f"{self.kind}_segments", starts, ends, self._parameters())

    def _signed_distance_hessian(self, points):
        # closed forms in geom/_hessian.py, one per kernel kind (a sphere is a capsule)
        return getattr(_hessian, f"{self.kind}_hessian")(points, *self._parameters())
    def _segment_crossings(self, starts, ends):
        # Every primitive is convex, so a segment meets the open interior in one interval (or
        # not at all): its entry is the first crossing from the start, its exit the first
        # crossing from the end. A segment whose middle of that interval is not inside only
        # touches or slides along the surface: no crossing.
        from ._crossings import assemble

        n = starts.shape[0]
        forward = self._intersect_segments(starts, ends)
        backward = self._intersect_segments(ends, starts)
        start_in = np.asarray(self._contains(starts), dtype=bool)
        end_in = np.asarray(self._contains(ends), dtype=bool)
        moving = np.any(starts != ends, axis=1)
        t_in = forward.t
        t_out = 1.0 - backward.t
        # leaves: the first crossing from an inside start; enters: from an inside end
        exits_only = moving & start_in & ~end_in & forward.hit
        enters_only = moving & ~start_in & end_in & backward.hit
        through = moving & ~start_in & ~end_in & forward.hit & backward.hit & (t_out > t_in)
        if through.any():
            rows = np.flatnonzero(through)
            middle = 0.5 * (t_in[rows] + t_out[rows])
            points = starts[rows] + middle[:, None] * (ends[rows] - starts[rows])
            through[rows[~np.asarray(self._contains(np.ascontiguousarray(points)))]] = False
        length = np.sqrt(np.einsum("ij,ij->i", ends - starts, ends - starts))
        inside = np.zeros(n)
        inside[start_in & end_in] = length[start_in & end_in]
        inside[exits_only] = forward.t[exits_only] * length[exits_only]
        inside[enters_only] = backward.t[enters_only] * length[enters_only]
        inside[through] = (t_out[through] - t_in[through]) * length[through]
        in_rows = np.flatnonzero(through | enters_only)
        out_rows = np.flatnonzero(through | exits_only)
        in_t = np.where(through, t_in, t_out)[in_rows]  # an inside end: entry from the back
        in_normal = np.where(through[:, None], forward.normal, backward.normal)[in_rows]
        out_t = np.where(through, t_out, t_in)[out_rows]
        out_normal = np.where(through[:, None], backward.normal, forward.normal)[out_rows]
        segment = np.concatenate([in_rows, out_rows])
        t = np.minimum(np.maximum(np.concatenate([in_t, out_t]), 0.0), 1.0)
        normal = np.concatenate([in_normal, out_normal])
        index = np.full(segment.size, -1, dtype=np.intp)
        entering = np.concatenate([np.ones(in_rows.size, bool), np.zeros(out_rows.size, bool)])
        return assemble(starts, ends, segment, t, normal, index, entering, inside_length=inside)
