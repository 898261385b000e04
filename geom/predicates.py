"""Exact orientation predicates, batched.

``orient2d`` and ``orient3d`` return the exact sign of the orientation determinant of
every row: a floating-point evaluation with Shewchuk's (1997) static error bound decides
almost every case, and an exact expansion-arithmetic evaluation decides the rest (see
:mod:`geom._kernels.predicates` for the method and its limits). ``orient3d_sos`` breaks
the ties (zero determinants) by Simulation of Simplicity on integer point indices.

The scalar kernels for use inside other numba kernels live in
:mod:`geom._kernels.predicates`.
"""

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from geom._array import as_array, as_points
from geom._jit import pjit, prange
from geom._kernels.predicates import orient2d as _orient2d
from geom._kernels.predicates import orient3d as _orient3d
from geom._kernels.predicates import orient3d_sos as _orient3d_sos

__all__ = ["orient2d", "orient3d", "orient3d_sos"]


@pjit
def _orient2d_rows(a, b, c, out):
    for i in prange(out.shape[0]):
        out[i] = _orient2d(a[i, 0], a[i, 1], b[i, 0], b[i, 1], c[i, 0], c[i, 1])


@pjit
def _orient3d_rows(a, b, c, d, out):
    for i in prange(out.shape[0]):
        out[i] = _orient3d(a[i], b[i], c[i], d[i])


@pjit
def _orient3d_sos_rows(a, b, c, d, indices, out):
    for i in prange(out.shape[0]):
        out[i] = _orient3d_sos(
            a[i], indices[i, 0], b[i], indices[i, 1], c[i], indices[i, 2], d[i], indices[i, 3]
        )


def _broadcast_rows(arrays, names, dim):
    """Validate point arguments and broadcast single points to the common row count."""
    rows = []
    singles = []
    for value, name in zip(arrays, names, strict=True):
        points, single = as_points(value, name, dim)
        rows.append(points)
        singles.append(single)
    counts = {p.shape[0] for p, single in zip(rows, singles, strict=True) if not single}
    if len(counts) > 1:
        detail = ", ".join(f"{name}: {p.shape[0]}" for p, name in zip(rows, names, strict=True))
        raise ValueError(f"arguments must have the same number of rows ({detail})")
    n = counts.pop() if counts else 1
    rows = [
        np.ascontiguousarray(np.broadcast_to(p, (n, dim))) if single else p
        for p, single in zip(rows, singles, strict=True)
    ]
    return rows, n, all(singles)


def orient2d(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> Any:
    """Exact sign of ``(a-c) x (b-c)`` for each row.

    Parameters
    ----------
    a, b, c : array_like, (n, 2) or (2,) float64
        Points; a single ``(2,)`` point is used for every row.

    Returns
    -------
    (n,) int8, or an int8 scalar when every argument is a single point
        1 when a, b, c turn counter-clockwise, -1 clockwise, 0 when collinear.

    Examples
    --------
    >>> from geom.predicates import orient2d
    >>> orient2d([0, 0], [1, 0], [0, 1]), orient2d([0, 0], [1, 0], [2, 0])
    (np.int8(1), np.int8(0))
    >>> # Exact where floating point is not: the three points are collinear.
    >>> orient2d([0.1, 0.1], [0.3, 0.3], [1e-17 + 0.2, 0.2])
    np.int8(0)
    """
    (a, b, c), n, single = _broadcast_rows((a, b, c), ("a", "b", "c"), 2)
    out = np.empty(n, dtype=np.int8)
    if n:
        _orient2d_rows(a, b, c, out)
    return out[0] if single else out


def orient3d(a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike) -> Any:
    """Exact sign of ``det[a-d, b-d, c-d]`` for each row.

    Parameters
    ----------
    a, b, c, d : array_like, (n, 3) or (3,) float64
        Points; a single ``(3,)`` point is used for every row.

    Returns
    -------
    (n,) int8, or an int8 scalar when every argument is a single point
        1 when d lies below the plane of a, b, c (which appear counter-clockwise seen from
        above), -1 above, 0 when the four points are coplanar (Shewchuk's convention).

    Examples
    --------
    >>> from geom.predicates import orient3d
    >>> a, b, c = [0, 0, 0], [1, 0, 0], [0, 1, 0]
    >>> orient3d(a, b, c, [[0, 0, -1], [0, 0, 1], [5, 5, 0]])
    array([ 1, -1,  0], dtype=int8)
    """
    (a, b, c, d), n, single = _broadcast_rows((a, b, c, d), ("a", "b", "c", "d"), 3)
    out = np.empty(n, dtype=np.int8)
    if n:
        _orient3d_rows(a, b, c, d, out)
    return out[0] if single else out


def orient3d_sos(
    a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike, indices: ArrayLike
) -> Any:
    """:func:`orient3d` with ties broken by Simulation of Simplicity.

    Parameters
    ----------
    a, b, c, d : array_like, (n, 3) or (3,) float64
        Points; a single ``(3,)`` point is used for every row.
    indices : array_like, (n, 4) or (4,) intp
        Distinct symbolic indices of a, b, c, d in each row (e.g. vertex numbers).

    Returns
    -------
    (n,) int8 in {-1, 1}, or an int8 scalar for single-point input
        Equal to :func:`orient3d` wherever that is nonzero.

    Examples
    --------
    >>> from geom.predicates import orient3d_sos
    >>> int(orient3d_sos([0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 0], [0, 1, 2, 3])) in (-1, 1)
    True
    """
    (a, b, c, d), n, single = _broadcast_rows((a, b, c, d), ("a", "b", "c", "d"), 3)
    idx = as_array(indices, "indices", dtype=np.int64)
    if idx.ndim == 1 and idx.shape == (4,):
        idx = np.ascontiguousarray(np.broadcast_to(idx, (n, 4)))
    if idx.shape != (n, 4):
        raise ValueError(f"indices must have shape ({n}, 4) or (4,), got {idx.shape}")
    if n and np.any(np.diff(np.sort(idx, axis=1), axis=1) == 0):
        raise ValueError("indices must be distinct within each row")
    out = np.empty(n, dtype=np.int8)
    if n:
        _orient3d_sos_rows(a, b, c, d, idx, out)
    return out[0] if single else out
