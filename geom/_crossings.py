"""Assembly of :class:`geom.SegmentCrossings` from unordered crossings (all shapes)."""

import numpy as np

from .results import SegmentCrossings

__all__ = ["assemble", "inside_by_labels", "inside_by_midpoints"]


def _points(starts, ends, segment, t):
    # start + t (end - start), exactly the end at t = 1 (as SegmentHits' points)
    s = starts[segment]
    e = ends[segment]
    point = s + t[:, None] * (e - s)
    at_end = t == 1.0
    point[at_end] = e[at_end]
    return point


def assemble(starts, ends, segment, t, normal, index, entering, alternate=False,  # noqa: PLR0913
             start_inside=None, inside_length=None, shape=None):
    """Sort crossings by segment and ``t``, optionally into alternating order, and fill in
    the points and the inside lengths.

    Parameters
    ----------
    starts, ends : (n, 3) float64
    segment : (m,) intp
        Segment of each crossing, in any order.
    t : (m,) float64
    normal : (m, 3) float64
    index : (m,) intp
    entering : (m,) bool
    alternate : bool
        The surface is closed and the crossings exact (symbolically perturbed): reorder ties
        so that entries and exits alternate (:func:`alternating_order`) and take the inside
        length from the labels. Otherwise the inside length comes from ``inside_length`` or
        from ``shape.contains`` between the crossings.
    start_inside : (n,) bool, optional
        Tie-breaker of :func:`alternating_order` (``contains(starts)``).
    inside_length : (n,) float64, optional
    shape : Shape, optional
        For :func:`inside_by_midpoints`.
    """
    n = starts.shape[0]
    rows = np.lexsort((t, segment))
    segment, t, normal, index, entering = (segment[rows], t[rows], normal[rows], index[rows],
                                           entering[rows])
    offsets = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(np.bincount(segment, minlength=n), out=offsets[1:])
    if alternate and t.size:
        from ._kernels.crossings import alternating_order

        if start_inside is None:
            start_inside = np.zeros(n, dtype=bool)
        order = np.empty(t.size, dtype=np.intp)
        alternating_order(offsets, t, entering, np.ascontiguousarray(start_inside), order)
        # t stays as sorted (a moved crossing's t changes by at most the swap slack)
        normal, index, entering = normal[order], index[order], entering[order]
    t = np.ascontiguousarray(t, dtype=np.float64)
    point = _points(starts, ends, segment, t)
    if inside_length is None:
        if alternate:
            inside_length = inside_by_labels(starts, ends, offsets, t, entering)
            # a segment without crossings lies in one region: ask at its middle
            alone = np.flatnonzero(offsets[1:] == offsets[:-1])
            if alone.size:
                middle = np.ascontiguousarray(0.5 * (starts[alone] + ends[alone]))
                inside_length[alone] = np.where(shape._contains(middle),
                                                _lengths(starts[alone], ends[alone]), 0.0)
        else:
            inside_length = inside_by_midpoints(shape, starts, ends, offsets, t)
    return SegmentCrossings(offsets, t, point, np.ascontiguousarray(normal, dtype=np.float64),
                            np.ascontiguousarray(index, dtype=np.intp),
                            np.ascontiguousarray(entering, dtype=bool), inside_length)


def _lengths(starts, ends):
    d = ends - starts
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def inside_by_labels(starts, ends, offsets, t, entering):
    """``(n,)`` inside length of alternating crossings: the start is inside where the first
    crossing leaves, and each exit closes the interval its entry opened."""
    n = starts.shape[0]
    counts = np.diff(offsets)
    segment = np.repeat(np.arange(n), counts)
    # signed t: + at exits, - at entries; a start inside adds t = 0 as an entry, an end
    # inside adds t = 1 as an exit
    signed = np.where(entering, -t, t)
    total = np.bincount(segment, weights=signed, minlength=n)
    has = counts > 0
    end_inside = np.zeros(n, dtype=bool)
    end_inside[has] = entering[offsets[1:][has] - 1]
    total += end_inside  # the last entry's interval runs to t = 1
    return np.maximum(total, 0.0) * _lengths(starts, ends)


def inside_by_midpoints(shape, starts, ends, offsets, t, samples=1, bisections=40):
    """``(n,)`` length of each segment inside the solid, from ``shape.contains`` on every
    piece between consecutive crossings (and the ends).

    ``samples = 1``: the piece's middle decides for all of it (a piece between crossings of
    a surface that bounds the solid lies in one region). ``samples > 1`` is for inside tests
    that can change away from the surface (an open mesh's winding number changes across
    its holes): the piece is sampled at the middles of ``samples`` equal parts and every
    change between neighbouring samples is located by ``bisections`` bisection steps, so
    only changes that happen and undo themselves between two samples are missed. Pieces
    of zero length count nothing.
    """
    n = starts.shape[0]
    counts = np.diff(offsets)
    pieces = counts + 1
    piece_segment = np.repeat(np.arange(n), pieces)
    # break points per segment: 0, t_1, ..., t_k, 1
    first_piece = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(pieces, out=first_piece[1:])
    lower = np.zeros(piece_segment.size)
    upper = np.ones(piece_segment.size)
    crossing_segment = np.repeat(np.arange(n), counts)
    position = np.arange(t.size) - offsets[crossing_segment]  # crossing's rank in its segment
    upper[first_piece[crossing_segment] + position] = t
    lower[first_piece[crossing_segment] + position + 1] = t
    keep = np.flatnonzero(upper > lower)
    inside_t = np.zeros(piece_segment.size)
    if keep.size:
        seg = piece_segment[keep]
        a, width = lower[keep], upper[keep] - lower[keep]
        s, d = starts[seg], ends[seg] - starts[seg]

        def inside(rows, u):  # contains at parameters u (k,) of the pieces rows (k,)
            p = s[rows] + u[:, None] * d[rows]
            return np.asarray(shape._contains(np.ascontiguousarray(p)), dtype=bool)

        k = samples
        u = a[:, None] + (np.arange(k) + 0.5)[None, :] / k * width[:, None]  # (pieces, k)
        rows = np.repeat(np.arange(keep.size), k)
        state = inside(rows, u.ravel()).reshape(-1, k)
        # the outer halves of the end parts take the state of their sample
        total = 0.5 * width / k * (state[:, 0].astype(float) + state[:, -1])
        if k > 1:
            same = state[:, 1:] == state[:, :-1]
            total += (width / k) * np.sum(same & state[:, 1:], axis=1)
            piece, j = np.nonzero(~same)
            lo, hi = u[piece, j].copy(), u[piece, j + 1].copy()
            at_lo = state[piece, j]
            for _ in range(bisections):
                middle = 0.5 * (lo + hi)
                here = inside(piece, middle)
                moved = here == at_lo
                lo = np.where(moved, middle, lo)
                hi = np.where(moved, hi, middle)
            change = 0.5 * (lo + hi)
            part = np.where(at_lo, change - u[piece, j], u[piece, j + 1] - change)
            np.add.at(total, piece, part)
        inside_t[keep] = total
    return np.bincount(piece_segment, weights=inside_t, minlength=n) * _lengths(starts, ends)
