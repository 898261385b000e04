"""Result arrays filled inside kernels (the layout of :class:`geom.results.SegmentHits`).

Batched first-hit kernels write each row's answer straight into these arrays, at the row's
own position, so no NumPy pass gathers, scatters or masks them afterwards.
"""

import numpy as np

from geom._jit import njit

__all__ = ["segment_hit_arrays", "store_segment_hit"]


@njit
def segment_hit_arrays(n):
    """Uninitialised ``(hit (n,) bool, t (n,), point (n, 3), normal (n, 3), index (n,) intp)``:
    every row must be written by :func:`store_segment_hit`."""
    return (np.empty(n, np.bool_), np.empty(n), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(n, np.intp))


@njit(inline="always")
def store_segment_hit(i, starts, ends, t, index, nx, ny, nz, hit, t_out, point, normal,
                      index_out):
    """Write row ``i``: the crossing at parameter ``t`` of item ``index`` with unit normal
    ``(nx, ny, nz)``, or a miss when ``index < 0`` (t inf, NaN point and normal, index -1).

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
        point[i, k] = ends[i, k] if t == 1.0 else starts[i, k] + t * (ends[i, k] - starts[i, k])
    normal[i, 0] = nx
    normal[i, 1] = ny
    normal[i, 2] = nz
