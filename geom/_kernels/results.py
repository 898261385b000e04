"""Result arrays filled inside kernels (the layout of :class:`geom.results.SegmentHits`).

Batched first-hit kernels write each row's answer straight into these arrays, at the row's
own position, so no NumPy pass gathers, scatters or masks them afterwards.
"""

import numpy as np

from geom._jit import njit, pjit, prange

__all__ = [
    "empty_segment_hits",
    "store_segment_hit",
    "unpermute_segment_hits",
]


def empty_segment_hits(n):
    """Uninitialised ``(hit (n,) bool, t (n,), point (n, 3), normal (n, 3), index (n,) intp)``
    allocated by NumPy, for a kernel to fill with :func:`store_segment_hit`.

    Filling 1M rows of them in parallel took 7.8 ms, against 12-14 ms for the same arrays
    allocated inside the numba kernel (measured; not from huge pages, which this machine
    does not give).
    """
    return (np.empty(n, np.bool_), np.empty(n), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(n, np.intp))


@njit(inline="always")
def store_segment_hit(i, j, starts, ends, t, index, nx, ny, nz, hit, t_out, point, normal,
                      index_out):
    """Write row ``i`` of the result arrays for segment ``j``: its crossing at parameter
    ``t`` of item ``index`` with unit normal ``(nx, ny, nz)``, or a miss when ``index < 0``
    (t inf, NaN point and normal, index -1).

    The point is ``start + t (end - start)``, exactly ``end`` at ``t = 1`` (and exactly
    ``start`` at ``t = 0``).
    """
    if index < 0:
        hit[i] = False
        t_out[i] = np.inf
        index_out[i] = -1
        for k in range(3):
            point[i, k] = np.nan
            normal[i, k] = np.nan
        return
    hit[i] = True
    t_out[i] = t
    index_out[i] = index
    for k in range(3):
        point[i, k] = ends[j, k] if t == 1.0 else starts[j, k] + t * (ends[j, k] - starts[j, k])
    normal[i, 0] = nx
    normal[i, 1] = ny
    normal[i, 2] = nz


def unpermute_segment_hits(rows, hit, t, point, normal, index):
    """The result arrays of segments answered in the order ``rows (n,)`` (row ``r`` of each
    array answers segment ``rows[r]``), put back in the segments' own order (new arrays)."""
    out = empty_segment_hits(rows.shape[0])
    _unpermute(rows, (hit, t, point, normal, index), out)
    return out


@pjit
def _unpermute(rows, answered, out):
    for r in prange(rows.shape[0]):
        j = rows[r]
        out[0][j] = answered[0][r]
        out[1][j] = answered[1][r]
        out[4][j] = answered[4][r]
        for k in range(3):
            out[2][j, k] = answered[2][r, k]
            out[3][j, k] = answered[3][r, k]
