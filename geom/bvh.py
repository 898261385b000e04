"""Axis-aligned bounding-box tree (bounding-volume hierarchy) over many boxes.

The tree is one record of flat NumPy arrays, :class:`geom._kernels.tree.FlatTree` (layout in
:mod:`geom._kernels.bvh`, which also documents how other kernels traverse it). Build and
queries are numba kernels; batched queries run in parallel over the query rows.
"""

import numba
import numpy as np
from numpy.typing import ArrayLike

from geom import _array
from geom._jit import n_chunks
from geom._kernels import bvh as _k
from geom._kernels.kdtree import spatial_order
from geom._kernels.tree import FlatTree, frozen
from geom.kdtree import distance_bound

# query batches at least this large are processed in Morton order (measured 3x faster
# traversals on 100k random boxes: neighbouring queries share cached nodes)
_SORT_QUERIES_FROM = 1024

__all__ = ["AABBTree"]


def _as_boxes(lower, upper, lower_name="lower", upper_name="upper"):
    lo = _array.as_array(lower, lower_name)
    hi = _array.as_array(upper, upper_name)
    if lo.ndim == 1 and lo.shape == (3,):
        lo = lo.reshape(1, 3)
    if hi.ndim == 1 and hi.shape == (3,):
        hi = hi.reshape(1, 3)
    if lo.size == 0 and lo.ndim in (1, 2):
        lo = np.empty((0, 3))
    if hi.size == 0 and hi.ndim in (1, 2):
        hi = np.empty((0, 3))
    if lo.ndim != 2 or lo.shape[1] != 3:
        raise ValueError(f"{lower_name} must have shape (n, 3), got {lo.shape}")
    if hi.ndim != 2 or hi.shape[1] != 3:
        raise ValueError(f"{upper_name} must have shape (n, 3), got {hi.shape}")
    if lo.shape != hi.shape:
        raise ValueError(
            f"{lower_name} and {upper_name} must have the same shape, got {lo.shape} and "
            f"{hi.shape}"
        )
    bad = np.nonzero(np.any(lo > hi, axis=1))[0]
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{lower_name} must be <= {upper_name} in every coordinate, row {i}: "
            f"{lo[i].tolist()} > {hi[i].tolist()}"
        )
    return lo, hi



class AABBTree:
    """Bounding-volume hierarchy over ``n`` closed axis-aligned boxes.

    Parameters
    ----------
    lower, upper : (n, 3) array_like of float
        Lower and upper corners of the item boxes; ``lower <= upper`` (flat and point boxes
        are fine). Finite values only.
    leaf_size : int, optional
        Maximum number of items per leaf (default 4).

    Attributes
    ----------
    lower, upper : (n, 3) float64
        The item boxes (as given; :meth:`refit` replaces them).
    flat : geom._kernels.tree.FlatTree
        The tree itself, one record of the arrays below (what kernels take); the other
        attributes read it.
    node_lower, node_upper : (m, 3) float64
        Node boxes; root is node 0.
    node_left, node_right : (m,) intp
        Children of each node, -1 for leaves.
    node_start, node_count : (m,) intp
        A node's items are ``order[node_start : node_start + node_count]``.
    order : (n,) intp
        Item indices in tree order.
    sorted_lower, sorted_upper : (n, 3) float64
        ``lower[order]``, ``upper[order]``: item boxes in tree order (contiguous leaf scans).
    max_depth : int
        Edges on the longest root-to-leaf path; a traversal stack needs ``max_depth + 2``
        entries (:attr:`stack_size`).

    Notes
    -----
    Built by the binned surface-area heuristic (Wald 2007) in numba: the top of the tree
    serially, then its subtrees in parallel on numba's threads (the tree does not depend on
    the number of threads). All box tests are closed (touching boxes overlap) and exact
    (comparisons only); segment tests are conservative (see :meth:`query_segments`).
    Large query batches (>= 1024 rows) are processed in Morton order for cache locality; the
    results are the same as for any order.
    Pickles as its arrays; nothing is rebuilt on unpickling.

    Other kernels traverse the tree through its record :attr:`flat`: see
    :mod:`geom._kernels.bvh` for the layout, the leaf-iterator API (nearest primitive,
    segments, boxes) and a kernel template.

    Examples
    --------
    >>> import geom
    >>> lower = [[0, 0, 0], [2, 0, 0]]
    >>> upper = [[1, 1, 1], [3, 1, 1]]
    >>> tree = geom.AABBTree(lower, upper)
    >>> tree.query([[0.5, 0.5, 0.5]], [[2.5, 0.6, 0.6]])  # (query, item) pairs
    array([[0, 0],
           [0, 1]])
    """

    def __init__(self, lower: ArrayLike, upper: ArrayLike, leaf_size: int = 4) -> None:
        if isinstance(leaf_size, bool) or not isinstance(leaf_size, (int, np.integer)):
            raise ValueError(f"leaf_size must be an integer, got {leaf_size!r}")
        if leaf_size < 1:
            raise ValueError(f"leaf_size must be >= 1, got {leaf_size}")
        lo, hi = _as_boxes(lower, upper)
        # read-only, and copies where the caller's arrays could change later
        self.lower, self.upper = _array.frozen(lo, lower), _array.frozen(hi, upper)
        self.leaf_size = int(leaf_size)
        flat = _k.build_sah(self.lower, self.upper, self.leaf_size, numba.get_num_threads())
        self.flat = frozen(flat._replace(max_depth=int(flat.max_depth)))
        _array.freeze_attributes(self)

    def __setstate__(self, state):
        # unpickled arrays come back writable: read-only again (one numba type per kernel)
        self.__dict__.update(state)
        self.flat = frozen(self.flat)
        _array.freeze_attributes(self)

    @classmethod
    def from_flat(cls, flat: FlatTree, leaf_size: int = 4) -> "AABBTree":
        """The tree of a record ``flat`` (built by this class), without rebuilding anything.

        Its item boxes in item order, :attr:`lower` and :attr:`upper`, are made from the
        record's ``sorted_lower`` and ``sorted_upper``.

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)
        >>> same = geom.AABBTree.from_flat(tree.flat)
        >>> bool((same.lower == tree.lower).all()), same.query_point([[2.5, 0.5, 0.5]]).tolist()
        (True, [[0, 1]])
        """
        tree = cls.__new__(cls)
        lower = np.empty_like(flat.sorted_lower)
        upper = np.empty_like(flat.sorted_upper)
        lower[flat.order] = flat.sorted_lower
        upper[flat.order] = flat.sorted_upper
        tree.lower, tree.upper, tree.leaf_size, tree.flat = lower, upper, int(leaf_size), flat
        _array.freeze_attributes(tree)
        return tree

    # -- the record's arrays ------------------------------------------------------------

    node_lower = property(lambda self: self.flat.node_lower)
    node_upper = property(lambda self: self.flat.node_upper)
    node_left = property(lambda self: self.flat.node_left)
    node_right = property(lambda self: self.flat.node_right)
    node_start = property(lambda self: self.flat.node_start)
    node_count = property(lambda self: self.flat.node_count)
    order = property(lambda self: self.flat.order)
    sorted_lower = property(lambda self: self.flat.sorted_lower)
    sorted_upper = property(lambda self: self.flat.sorted_upper)
    max_depth = property(lambda self: self.flat.max_depth)

    # -- basic properties ---------------------------------------------------------------

    @property
    def n(self):
        """Number of items."""
        return self.lower.shape[0]

    @property
    def n_nodes(self):
        """Number of nodes."""
        return self.node_left.shape[0]

    @property
    def stack_size(self):
        """Entries a depth-first traversal stack needs (``max_depth + 2``)."""
        return self.max_depth + 2

    def __len__(self):
        return self.n

    def __repr__(self):
        return f"AABBTree(n={self.n}, nodes={self.n_nodes}, max_depth={self.max_depth})"

    def bounds(self):
        """``(2, 3)`` float64: lower and upper corner of all items (inf, -inf when empty).

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.bounds()
        array([[0., 0., 0.],
               [5., 1., 1.]])
        """
        return np.stack([self.node_lower[0], self.node_upper[0]])

    # -- queries ------------------------------------------------------------------------

    def query(self, lower, upper):
        """All (query, item) pairs of overlapping closed boxes.

        Parameters
        ----------
        lower, upper : (q, 3) or (3,) array_like of float
            Query boxes, ``lower <= upper``.

        Returns
        -------
        (m, 2) intp
            Rows ``(query index, item index)``, grouped by query in increasing query order;
            within a query, items come in tree order (not sorted). Touching boxes count.

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.query([[0.5, 0, 0]], [[2.5, 1, 1]])  # meets boxes 0 and 1
        array([[0, 0],
               [0, 1]])
        """
        qlo, qhi = _as_boxes(lower, upper)
        return self._pairs(_k.KIND_BOX, qlo, qhi)

    def _pairs(self, kind, a, b):
        # single pass: each chunk of query rows fills its own block of a pool; chunks that run
        # out of room continue in another round with larger blocks (usually one round)
        q = a.shape[0]
        if q == 0 or self.n == 0:
            return np.empty((0, 2), np.intp)
        perm = self._spatial_order(0.5 * a + 0.5 * b)
        if perm is not None:
            a, b = a[perm], b[perm]
        bounds = np.linspace(0, q, n_chunks(q) + 1).astype(np.intp)
        begin, end = bounds[:-1].copy(), bounds[1:].copy()
        counts = np.zeros(q, np.intp)
        # generous: untouched pages of the pool are never committed by the OS
        capacity = int(32 * (end - begin).max()) + 4096
        pieces = [[] for _ in range(len(begin))]  # per chunk: row blocks in query order
        chunk_ids = np.arange(len(begin))
        while len(begin):
            pool, used, stop, counts = _k.pairs_round(kind, a, b, self.flat, begin, end,
                                                      capacity, counts)
            for r, chunk in enumerate(chunk_ids):
                pieces[chunk].append(pool[r * capacity:r * capacity + used[r]])
            left = stop < end
            if not left.any():
                break
            done_rows = max(int((stop - begin).sum()), 1)
            rate = int(used.sum()) / done_rows
            begin, end, chunk_ids = stop[left], end[left], chunk_ids[left]
            capacity = max(2 * capacity, int(1.5 * rate * (end - begin).max()) + 1024)
        pairs = np.concatenate([block for chunk in pieces for block in chunk])
        if perm is not None:
            return _k.unpermute_pairs(np.ascontiguousarray(pairs[:, 1]), counts, perm)
        pairs[:, 0] = np.repeat(np.arange(q, dtype=np.intp), counts)
        return pairs

    def _spatial_order(self, points):
        """A Morton-curve order of large query batches (cache-friendly traversals), or None."""
        if points.shape[0] < _SORT_QUERIES_FROM:
            return None
        return spatial_order(points, self.node_lower[0], self.node_upper[0])

    def query_segments(self, starts, ends):
        """All (segment, item) pairs where the segment may touch the item box.

        Parameters
        ----------
        starts, ends : (q, 3) or (3,) array_like of float

        Returns
        -------
        (m, 2) intp
            Rows ``(segment index, item index)``, grouped by segment. Conservative: every box
            a segment touches (faces, edges and corners included) is reported; a box missed
            by a few ulps may be reported too (robust slab test, Ize 2013).

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.query_segments([[-1, 0.5, 0.5]], [[3, 0.5, 0.5]])
        array([[0, 0],
               [0, 1]])
        """
        s, e, _ = _array.as_segments(starts, ends)
        return self._pairs(_k.KIND_SEGMENT, s, e)

    def query_point(self, points):
        """All (point, item) pairs where an item box contains the point (closed).

        Parameters
        ----------
        points : (q, 3) or (3,) array_like of float

        Returns
        -------
        (m, 2) intp
            Rows ``(point index, item index)``, grouped by point (see :meth:`query`).

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.query_point([[1.0, 0.5, 0.5], [1.5, 0.5, 0.5]])  # on box 0's face; in a gap
        array([[0, 0]])
        """
        p, _ = _array.as_points(points, "points")
        return self.query(p, p)

    def nearest(self, points, distance_upper_bound=np.inf):
        """Nearest item box to each point (distance 0 inside a box).

        Parameters
        ----------
        points : (q, 3) or (3,) array_like of float
        distance_upper_bound : float, optional
            Items farther than this are not reported.

        Returns
        -------
        distance : (q,) float64
            Euclidean distance to the nearest box; inf where none is within the bound.
        index : (q,) intp
            Its item index (the smallest among equally near boxes); -1 where none.
            A single (3,) point gives scalars.

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.nearest([[6.0, 0.5, 0.5], [2.5, 0.5, 0.5]])
        (array([1., 0.]), array([2, 1]))
        """
        p, single = _array.as_points(points, "points")
        bound = distance_bound(distance_upper_bound)
        q = p.shape[0]
        if q == 0 or self.n == 0:
            d, i = np.full(q, np.inf), np.full(q, -1, np.intp)
        else:
            perm = self._spatial_order(p)
            if perm is not None:
                p = p[perm]
            d2, i = _k.nearest_boxes(p, self.flat, bound * bound, n_chunks(q))
            if perm is not None:
                d2[perm], i[perm] = d2.copy(), i.copy()
            d = np.sqrt(d2)
            # the squared bound may round; enforce the bound on the distance itself
            far = d > bound
            d[far] = np.inf
            i[far] = -1
        if single:
            return d[0], i[0]
        return d, i

    def first_hit(self, starts, ends):
        """First item box touched along each segment (conservative, see Notes).

        Parameters
        ----------
        starts, ends : (q, 3) or (3,) array_like of float

        Returns
        -------
        t : (q,) float64
            Entry parameter in [0, 1] of the first box (inf where none).
        index : (q,) intp
            Item index (smallest among equal t); -1 where none.

        Notes
        -----
        Box tests are the robust slab test of :func:`geom._kernels.bvh.segment_box_entry`:
        never misses a box the segment touches; may report a box missed by a few ulps, and
        ``t`` may be a few ulps before the exact entry.

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> tree.first_hit([[-1.0, 0.5, 0.5]], [[9.0, 0.5, 0.5]])  # enters box 0 at x = 0
        (array([0.1]), array([0]))
        """
        s, e, single = _array.as_segments(starts, ends)
        q = s.shape[0]
        if q == 0 or self.n == 0:
            t, i = np.full(q, np.inf), np.full(q, -1, np.intp)
        else:
            perm = self._spatial_order(0.5 * s + 0.5 * e)
            if perm is not None:
                s, e = s[perm], e[perm]
            t, i = _k.segments_boxes_first(s, e, self.flat, n_chunks(q))
            if perm is not None:
                t[perm], i[perm] = t.copy(), i.copy()
        if single:
            return t[0], i[0]
        return t, i

    # -- updates ------------------------------------------------------------------------

    def refit(self, lower, upper):
        """Replace the item boxes (same number, same item order) and refit the node boxes.

        The topology is kept (no rebuild): queries stay exact, but the tree may become less
        efficient when items move far. Replaces the tree's arrays by new (read-only) ones
        and returns the tree.

        Examples
        --------
        >>> import numpy as np, geom
        >>> lower = np.array([[0.0, 0, 0], [2, 0, 0], [4, 0, 0]])
        >>> tree = geom.AABBTree(lower, lower + 1)  # three unit boxes along x
        >>> _ = tree.refit(lower + [0, 5, 0], lower + [1, 6, 1])  # every box up by 5
        >>> tree.query_point([[0.5, 5.5, 0.5]])
        array([[0, 0]])
        """
        lo, hi = _as_boxes(lower, upper)
        if lo.shape[0] != self.n:
            raise ValueError(f"lower must have {self.n} rows (the tree's items), got {lo.shape[0]}")
        self.lower, self.upper = _array.frozen(lo, lower), _array.frozen(hi, upper)
        self.flat = _k.refitted(self.flat, lo[self.order], hi[self.order])
        return self
