"""k-d tree for nearest-neighbour and fixed-radius queries, with scipy's conventions.

:class:`KDTree` follows ``scipy.spatial.cKDTree`` (argument names, output shapes, sentinels)
so that code can switch between them; the build and every query are numba kernels
(:mod:`geom._kernels.kdtree`), queries run in parallel over the query points.
"""

import numbers

import numpy as np
from numpy.typing import ArrayLike

from geom import _array
from geom._jit import n_chunks
from geom._kernels import kdtree as _k
from geom._kernels.tree import frozen

__all__ = ["KDTree"]


# query batches at least this large are processed in Morton order (neighbouring queries share
# cached nodes; measured 1.5-2x faster on 1M random queries)
_SORT_QUERIES_FROM = 1024

# query_pairs' first round gives each chunk room for _PAIR_ROWS pairs per point plus _PAIR_SLACK
# (the pool is never touched beyond the rows written, so room costs only address space)
_PAIR_ROWS = 32
_PAIR_SLACK = 4096
# ... and scans nodes of at most this many points pairwise instead of splitting them further
_PAIR_NODE_POINTS = 40



def distance_bound(value, name="distance_upper_bound"):
    """A scalar float >= 0, inf allowed (a search radius): ValueError naming ``name``."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (numbers.Real, np.ndarray)):
        raise ValueError(f"{name} must be a non-negative number, got {value!r}")
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 0 or np.isnan(array) or array < 0:
        raise ValueError(f"{name} must be a non-negative scalar (inf allowed), got {value!r}")
    return float(array)


def _check_p_eps(p, eps):
    if p != 2:
        raise ValueError(f"p must be 2 (only the Euclidean distance is supported), got {p!r}")
    if eps != 0:
        raise ValueError(f"eps must be 0 (approximate search is not supported), got {eps!r}")


class KDTree:
    """k-d tree over ``n`` points in ``m`` dimensions (any ``m >= 1``).

    Parameters
    ----------
    data : (n, m) array_like of float
        The points (finite). A 1-D array is taken as ``n`` points in one dimension, like scipy.
    leafsize : int, optional
        Nodes with at most this many points are leaves (default 16, as scipy).

    Attributes
    ----------
    data : (n, m) float64
        The points, as given.
    n, m : int
        Number of points and dimension.
    leafsize : int
    maxes, mins : (m,) float64
        Bounding box of the points.
    flat : geom._kernels.tree.FlatKDTree
        The tree itself, one record of the arrays below (what kernels take); the other
        attributes read it.
    node_lower, node_upper : (k, m) float64
        Tight box of every node; root is node 0.
    node_left, node_right, node_start, node_count : (k,) intp
        Children (-1 for leaves) and the node's range in ``order``.
    order : (n,) intp
        Point indices in tree order (scipy's ``indices``).
    sorted_data : (n, m) float64
        ``data[order]``.
    max_depth : int

    Notes
    -----
    Median splits along the widest side of each node's tight box. Distances are Euclidean
    (``p = 2``) and computed as ``sqrt(sum((x - y)**2))`` like scipy, so results agree to the
    last bits apart from ties, which may pick a different (equally near) index.
    Pickles as its arrays; nothing is rebuilt on unpickling.

    *Range.* Every coordinate of ``data`` and of query points must be 0 or of magnitude
    within ``[2**-100, 2**100]`` (about 7.9e-31 to 1.3e30, the range of
    :class:`geom.TriangleMesh`); others raise ``ValueError`` naming the argument. Squared
    distances are then normal floats (nonzero ones from 2**-304, all below 2**204 times
    ``m``): beyond about 1e154 they overflowed to inf and gave wrong neighbours.

    Examples
    --------
    >>> import numpy as np, geom
    >>> tree = geom.KDTree(np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0]]))
    >>> distance, index = tree.query([[0.9, 0, 0], [0, 1.5, 0]])
    >>> distance, index
    (array([0.1, 0.5]), array([1, 2]))
    >>> tree.query_pairs(1.5)
    array([[0, 1]])
    """

    def __init__(self, data: ArrayLike, leafsize: int = 16) -> None:
        if isinstance(leafsize, bool) or not isinstance(leafsize, numbers.Integral):
            raise ValueError(f"leafsize must be an integer, got {leafsize!r}")
        if leafsize < 1:
            raise ValueError(f"leafsize must be >= 1, got {leafsize}")
        array = _array.as_array(data, "data")
        if array.ndim == 1:
            array = array.reshape(-1, 1)
        if array.ndim != 2:
            raise ValueError(f"data must have shape (n, m), got {array.shape}")
        if array.shape[1] < 1:
            raise ValueError(f"data must have at least one column, got shape {array.shape}")
        _array.check_magnitudes(array, "data", entrywise=True)
        self.data = _array.frozen(array, data)
        self.leafsize = int(leafsize)
        flat = _k.build_kdtree(self.data, self.leafsize)
        self.flat = frozen(flat._replace(max_depth=int(flat.max_depth)))
        _array.freeze_attributes(self)

    def __setstate__(self, state):
        # unpickled arrays come back writable: read-only again (one numba type per kernel)
        self.__dict__.update(state)
        self.flat = frozen(self.flat)
        _array.freeze_attributes(self)

    # the record's arrays (kernels take the record, self.flat)
    node_lower = property(lambda self: self.flat.node_lower)
    node_upper = property(lambda self: self.flat.node_upper)
    node_left = property(lambda self: self.flat.node_left)
    node_right = property(lambda self: self.flat.node_right)
    node_start = property(lambda self: self.flat.node_start)
    node_count = property(lambda self: self.flat.node_count)
    order = property(lambda self: self.flat.order)
    sorted_data = property(lambda self: self.flat.sorted_data)
    max_depth = property(lambda self: self.flat.max_depth)

    @property
    def n(self):
        return self.data.shape[0]

    @property
    def m(self):
        return self.data.shape[1]

    @property
    def n_nodes(self):
        return self.node_left.shape[0]

    @property
    def maxes(self):
        return self.node_upper[0].copy()

    @property
    def mins(self):
        return self.node_lower[0].copy()

    @property
    def indices(self):
        return self.order

    def __len__(self):
        return self.n

    def __repr__(self):
        return f"KDTree(n={self.n}, m={self.m}, leafsize={self.leafsize})"

    def _spatial_order(self, queries):
        """A Morton-curve order of large query batches (cache-friendly traversals), or None."""
        if queries.shape[0] < _SORT_QUERIES_FROM:
            return None
        return _k.spatial_order(queries, self.node_lower[0], self.node_upper[0])

    def _queries(self, x, name="x"):
        """(q, m) float64 queries and the leading shape of the input (``()`` for one point)."""
        array = _array.as_array(x, name)
        _array.check_magnitudes(array, name, entrywise=True)
        m = self.m
        if array.ndim == 0 or array.shape[-1] != m:
            if array.size == 0 and array.ndim >= 1:
                lead = array.shape[:-1] if array.ndim > 1 else (0,)
                return np.empty((0, m)), lead
            raise ValueError(f"{name} must have shape (..., {m}), got {array.shape}")
        lead = array.shape[:-1]
        return np.ascontiguousarray(array.reshape(-1, m)), lead

    # -- k nearest neighbours -----------------------------------------------------------

    def query(self, x, k=1, eps=0, p=2, distance_upper_bound=np.inf, workers=None):  # noqa: PLR0912
        """The ``k`` nearest points to each query point.

        Parameters
        ----------
        x : (..., m) array_like of float
            Query points; a single ``(m,)`` point gives unbatched results.
        k : int or sequence of int
            Number of neighbours (>= 1); a sequence (e.g. ``[1, 3]``) returns just those
            neighbour ranks (1-based), as scipy does.
        eps, p : must be 0 and 2 (accepted for scipy compatibility).
        distance_upper_bound : float
            Only neighbours strictly closer than this are returned (as scipy).
        workers : ignored
            Queries always run on numba's threads (``numba.set_num_threads``).

        Returns
        -------
        d : float64, shape ``(...)`` for ``k == 1``, ``(..., k)`` otherwise
            Distances, ascending; ``inf`` for missing neighbours.
        i : intp, same shape
            Indices into ``data``; ``n`` for missing neighbours.

        Examples
        --------
        >>> import geom
        >>> tree = geom.KDTree([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]])
        >>> tree.query([[0.9, 0, 0]], k=2)
        (array([[0.1, 0.9]]), array([[1, 0]]))
        """
        _check_p_eps(p, eps)
        if isinstance(k, (numbers.Integral, np.integer)) and not isinstance(k, bool):
            if k < 1:
                raise ValueError(f"k must be >= 1, got {k}")
            ranks = None
            kmax = int(k)
        else:
            try:
                ranks = np.asarray(k)
            except (TypeError, ValueError):
                raise ValueError(
                    f"k must be an integer or a sequence of integers, got {k!r}"
                ) from None
            if ranks.ndim != 1 or ranks.size == 0 or ranks.dtype.kind not in "iu":
                raise ValueError(f"k must be an integer or a sequence of integers, got {k!r}")
            if ranks.min() < 1:
                raise ValueError(f"k must hold ranks >= 1, got {k!r}")
            kmax = int(ranks.max())
        bound = distance_bound(distance_upper_bound)
        queries, lead = self._queries(x)
        q = queries.shape[0]
        if q == 0 or self.n == 0:
            d2 = np.full((q, kmax), np.inf)
            idx = np.full((q, kmax), self.n, np.intp)
        else:
            bound2 = bound * bound
            if bound > 0.0 and bound2 == 0.0:
                # bound**2 underflowed: keep "strictly closer" true for exact duplicates (d2 =
                # 0); every other squared distance is at least 2**-304 (supported range)
                bound2 = 5e-324
            perm = self._spatial_order(queries)
            if perm is not None:
                queries = queries[perm]
            d2, idx = _k.knn(queries, kmax, bound2, self.flat,
                             n_chunks(q))
            if perm is not None:
                d2[perm], idx[perm] = d2.copy(), idx.copy()
        d = np.sqrt(d2)
        if ranks is not None:
            d = d[:, ranks - 1]
            idx = idx[:, ranks - 1]
            return d.reshape(*lead, ranks.size), idx.reshape(*lead, ranks.size)
        if kmax == 1:
            return d.reshape(lead)[()], idx.reshape(lead)[()]
        return d.reshape(*lead, kmax), idx.reshape(*lead, kmax)

    # -- fixed radius -------------------------------------------------------------------

    def _pair_scale(self, radius):
        """The power of two ``2**k`` that brings ``r`` (or, for ``r = 0``, the data) near 1.

        ``k = 0`` when nothing can overflow or underflow: ``r**2`` and the squared
        distances that decide against it are normal floats. Otherwise a squared
        radius of inf would admit every pair (distances overflow to inf, inf <= inf:
        all n^2 pairs), and one that underflows to 0 pairs distinct points. Scaling by
        a power of two is exact and keeps the tree's splits, so the scaled search is
        the exact search; the data are kept below 2**1000 (no overflow of coordinates).
        """
        big = float(np.max(np.abs(self.node_upper[0]), initial=0.0))
        big = max(big, float(np.max(np.abs(self.node_lower[0]), initial=0.0)))
        reference = radius if radius > 0 else big
        if reference == 0 or 2.0**-400 <= reference <= 2.0**400:
            return 0
        k = -int(np.frexp(reference)[1])
        if big > 0:
            k = min(k, 1000 - int(np.frexp(big)[1]))
        return k

    def _pairs(self, r2, scale_exponent=0):
        # dual-tree traversal (each unordered leaf pair once) split into tasks, chunks of tasks
        # in parallel, each into its own block of a pool; chunks that run out of room continue
        # in another round with larger blocks (usually one round); then a counting sort by i
        chunks = n_chunks(self.n)
        max_points = max(self.leafsize, self.n // (8 * chunks))
        tree = self.flat
        if scale_exponent:
            # exact rescaling (see _pair_scale): positions and boxes times 2**k
            tree = frozen(tree._replace(sorted_data=np.ldexp(tree.sorted_data, scale_exponent),
                                        node_lower=np.ldexp(tree.node_lower, scale_exponent),
                                        node_upper=np.ldexp(tree.node_upper, scale_exponent)))
        tasks = _k.pair_tasks(r2, tree.node_lower, tree.node_upper, tree.node_left,
                              tree.node_right, tree.node_count, max_points)
        # tasks come breadth first (big self pairs together): deal them out round-robin so
        # that every chunk gets a similar mix
        tasks = tasks[np.argsort(np.arange(len(tasks)) % chunks, kind="stable")]
        bounds = np.linspace(0, len(tasks), min(chunks, len(tasks)) + 1).astype(np.intp)
        begin, end = bounds[:-1].copy(), bounds[1:].copy()
        capacity = int(_PAIR_ROWS * self.n / max(1, len(begin))) + _PAIR_SLACK
        rounds = []  # (pool_i, pool_j, starts, used) of each round
        while len(begin):
            pool_i, pool_j, used, stop = _k.pairs_round(r2, tree, tasks, begin, end, capacity,
                                                        _PAIR_NODE_POINTS)
            rounds.append((pool_i, pool_j, np.arange(len(used)) * capacity, used))
            left = stop < end
            begin, end = stop[left], end[left]
            capacity *= 2
        if len(rounds) > 1:  # rare: gather the rows of all rounds into one pool
            gathered = [np.concatenate([pool[s:s + u] for pools in rounds
                                        for pool in pools[k:k + 1]
                                        for s, u in zip(pools[2], pools[3], strict=True)])
                        for k in (0, 1)]
            rounds = [(*gathered, np.zeros(1, np.intp), np.array([len(gathered[0])]))]
        pool_i, pool_j, starts, used = rounds[0]
        return _k.group_pairs(pool_i, pool_j, starts, used, self.n, chunks)

    def _radius2(self, r, q):
        radius = _array.as_array(r, "r").reshape(np.shape(r))
        if radius.ndim == 0:
            radius = np.full(q, float(radius))
        else:
            radius = radius.reshape(-1)
            if radius.shape[0] != q:
                raise ValueError(f"r must be a scalar or have one value per query point, got "
                                 f"shape {np.shape(r)} for {q} points")
        if radius.size and radius.min() < 0:
            raise ValueError(f"r must be non-negative, got {radius.min()}")
        return radius * radius

    def _ball(self, x, r):
        queries, lead = self._queries(x)
        q = queries.shape[0]
        r2 = self._radius2(r, q)
        offsets = np.zeros(q + 1, np.intp)
        if q == 0 or self.n == 0:
            return np.empty(0, np.intp), offsets, lead
        min_index = np.full(q, -1, np.intp)
        chunks = n_chunks(q)
        counts = _k.count_ball(queries, r2, min_index, self.flat, chunks)
        np.cumsum(counts, out=offsets[1:])
        flat = _k.fill_ball(queries, r2, min_index, self.flat, offsets, chunks)
        return flat, offsets, lead

    def query_ball_point(self, x, r, p=2, eps=0, workers=None, return_sorted=None,
                         return_length=False):
        """All points within distance ``r`` (closed ball) of each query point.

        Parameters
        ----------
        x : (..., m) array_like of float
        r : float or array_like of shape ``(...)``
            Radius (>= 0), one for all or one per query point.
        p, eps, workers : as scipy (p must be 2, eps 0; workers ignored).
        return_sorted : ignored; indices are always sorted ascending.
        return_length : bool
            Return only the number of neighbours of each point.

        Returns
        -------
        A list of indices for a single ``(m,)`` point, else an object array of shape ``(...)``
        holding lists (scipy's convention); with ``return_length``, intp counts instead.
        See :meth:`query_ball_point_flat` for the same result as flat arrays (faster).

        Examples
        --------
        >>> import geom
        >>> tree = geom.KDTree([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]])
        >>> tree.query_ball_point([[0.5, 0, 0], [5, 0, 0]], r=0.5)  # scipy's object array
        array([list([0, 1]), list([])], dtype=object)
        """
        _check_p_eps(p, eps)
        flat, offsets, lead = self._ball(x, r)
        if return_length:
            return np.diff(offsets).reshape(lead)[()]
        if lead == ():
            return flat.tolist()
        result = np.empty(len(offsets) - 1, dtype=object)
        lists = flat.tolist()
        bounds = offsets.tolist()
        for i in range(len(result)):
            result[i] = lists[bounds[i]:bounds[i + 1]]
        return result.reshape(lead)

    def query_ball_point_flat(self, x, r):
        """Like :meth:`query_ball_point`, as flat arrays (no Python lists).

        Returns
        -------
        indices : (total,) intp
            Neighbour indices, query i's sorted ascending at ``offsets[i]:offsets[i+1]``.
        offsets : (q + 1,) intp
            Over the flattened query points.

        Examples
        --------
        >>> import geom
        >>> tree = geom.KDTree([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]])
        >>> tree.query_ball_point_flat([[0.5, 0, 0], [5, 0, 0]], r=0.5)
        (array([0, 1]), array([0, 2, 2]))
        """
        flat, offsets, _ = self._ball(x, r)
        return flat, offsets

    def query_pairs(self, r, p=2, eps=0, output_type="ndarray"):
        """All pairs ``(i, j)``, ``i < j``, of points at distance ``<= r``.

        Parameters
        ----------
        r : float
            Distance (>= 0).
        p, eps : as scipy (p must be 2, eps 0).
        output_type : {"ndarray", "set"}
            ``"ndarray"`` (the default here; scipy's default is ``"set"``) gives an
            ``(k, 2)`` intp array with rows sorted lexicographically; ``"set"`` a set of tuples.

        Returns
        -------
        (k, 2) intp ndarray, or set of (int, int)

        Notes
        -----
        Radii beyond ``2**400`` or below ``2**-400`` (and, for ``r = 0``, such data) are
        searched on data scaled exactly by a power of two, so that ``r**2`` neither
        overflows (which would pair every point with every other) nor underflows.

        Examples
        --------
        >>> import geom
        >>> geom.KDTree([[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [3, 1, 0]]).query_pairs(1.0)
        array([[0, 1],
               [2, 3]])
        """
        _check_p_eps(p, eps)
        if output_type not in ("ndarray", "set"):
            raise ValueError(f"output_type must be 'ndarray' or 'set', got {output_type!r}")
        radius = _array.as_nonnegative(r, "r")
        n = self.n
        if n < 2:
            pairs = np.empty((0, 2), np.intp)
        else:
            k = self._pair_scale(radius)
            scaled = float(np.ldexp(radius, k))
            pairs = self._pairs(scaled * scaled, k)
        if output_type == "set":
            return set(map(tuple, pairs.tolist()))
        return pairs
