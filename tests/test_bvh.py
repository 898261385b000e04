"""AABBTree against brute force, exact rational slab tests and rtree."""

import pickle
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom._kernels import bvh as kernels

# ---------------------------------------------------------------------------------------
# oracles


def brute_pairs(qlo, qhi, lo, hi):
    """Set of (query, item) pairs of overlapping closed boxes, by comparing every pair."""
    meets = np.all((lo[None] <= qhi[:, None]) & (qlo[:, None] <= hi[None]), axis=2)
    return set(map(tuple, np.argwhere(meets).tolist()))


def as_set(pairs):
    assert pairs.dtype == np.intp and pairs.ndim == 2 and pairs.shape[1] == 2
    result = set(map(tuple, pairs.tolist()))
    assert len(result) == len(pairs), "duplicate pairs"
    return result


def exact_entry(s, e, lo, hi):
    """Exact entry parameter (Fraction) of segment s -> e into the closed box, None if it
    misses; every coordinate converted exactly from float."""
    t0, t1 = Fraction(0), Fraction(1)
    for a in range(3):
        sa, ea = Fraction(float(s[a])), Fraction(float(e[a]))
        la, ha = Fraction(float(lo[a])), Fraction(float(hi[a]))
        d = ea - sa
        if d == 0:
            if sa < la or sa > ha:
                return None
            continue
        ta, tb = (la - sa) / d, (ha - sa) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return t0


def brute_box_distance(points, lo, hi):
    gap = np.maximum(np.maximum(lo[None] - points[:, None], points[:, None] - hi[None]), 0.0)
    return np.sqrt(np.sum(gap * gap, axis=2))


def random_boxes(rng, n, scale=0.05, flat_fraction=0.2):
    centers = rng.random((n, 3))
    half = rng.random((n, 3)) * scale
    flat = rng.random((n, 3)) < flat_fraction
    half[flat] = 0.0
    return centers - half, centers + half


def grid_boxes(rng, n, size=6):
    """Boxes with small-integer corners: touching, flat and identical boxes are common."""
    a = rng.integers(0, size, (n, 3)).astype(float)
    b = rng.integers(0, size, (n, 3)).astype(float)
    return np.minimum(a, b), np.maximum(a, b)


def check_structure(tree):
    """Node boxes contain their children's and items' boxes; leaves partition the items."""
    n = tree.n
    assert np.array_equal(np.sort(tree.order), np.arange(n))
    leaves = np.nonzero(tree.node_left < 0)[0]
    assert np.all(tree.node_right[leaves] < 0)
    covered = np.zeros(n, int)
    for leaf in leaves:
        start, count = tree.node_start[leaf], tree.node_count[leaf]
        assert count <= tree.leaf_size or n == 0
        items = tree.order[start:start + count]
        covered[items] += 1
        if count:
            assert np.all(tree.node_lower[leaf] <= tree.lower[items])
            assert np.all(tree.upper[items] <= tree.node_upper[leaf])
            assert np.array_equal(tree.node_lower[leaf], tree.lower[items].min(axis=0))
            assert np.array_equal(tree.node_upper[leaf], tree.upper[items].max(axis=0))
    assert np.all(covered == 1)
    inner = np.nonzero(tree.node_left >= 0)[0]
    for node in inner:
        for child in (tree.node_left[node], tree.node_right[node]):
            assert child > node
            assert np.all(tree.node_lower[node] <= tree.node_lower[child])
            assert np.all(tree.node_upper[child] <= tree.node_upper[node])
        left, right = tree.node_left[node], tree.node_right[node]
        assert tree.node_start[left] == tree.node_start[node]
        assert tree.node_start[right] == tree.node_start[left] + tree.node_count[left]
        assert tree.node_count[node] == tree.node_count[left] + tree.node_count[right]


# ---------------------------------------------------------------------------------------
# box queries


@pytest.mark.parametrize("leaf_size", [1, 4, 16])
def test_query_random_boxes_matches_brute_force(rng, leaf_size):
    lo, hi = random_boxes(rng, 2000)
    tree = geom.AABBTree(lo, hi, leaf_size=leaf_size)
    check_structure(tree)
    qlo, qhi = random_boxes(rng, 300, scale=0.1)
    pairs = tree.query(qlo, qhi)
    assert as_set(pairs) == brute_pairs(qlo, qhi, lo, hi)
    # grouped by query, increasing
    assert np.all(np.diff(pairs[:, 0]) >= 0)


def test_query_grid_boxes_touching_and_flat(rng):
    lo, hi = grid_boxes(rng, 800)
    assert np.any(lo == hi)  # flat and point boxes present
    tree = geom.AABBTree(lo, hi)
    check_structure(tree)
    qlo, qhi = grid_boxes(rng, 400)
    expected = brute_pairs(qlo, qhi, lo, hi)
    touching = [
        (i, j) for i, j in expected
        if np.any((qhi[i] == lo[j]) | (hi[j] == qlo[i]))
    ]
    assert touching, "the case must contain touching boxes"
    assert as_set(tree.query(qlo, qhi)) == expected


def test_query_matches_rtree(rng):
    rtree_index = pytest.importorskip("rtree.index")
    lo, hi = grid_boxes(rng, 600, size=8)
    lo2, hi2 = random_boxes(rng, 600, scale=2.0)
    lo = np.vstack([lo, lo2 * 8])
    hi = np.vstack([hi, hi2 * 8])
    properties = rtree_index.Property()
    properties.dimension = 3
    index = rtree_index.Index(properties=properties, interleaved=True)
    for i in range(len(lo)):
        index.insert(i, (*lo[i], *hi[i]))
    qlo, qhi = grid_boxes(rng, 200, size=8)
    expected = set()
    for i in range(len(qlo)):
        expected.update((i, j) for j in index.intersection((*qlo[i], *qhi[i])))
    tree = geom.AABBTree(lo, hi)
    assert as_set(tree.query(qlo, qhi)) == expected


def test_identical_boxes_stay_shallow():
    n = 5000
    lo = np.tile([1.0, 2.0, 3.0], (n, 1))
    hi = lo + 0.5
    tree = geom.AABBTree(lo, hi)
    check_structure(tree)
    assert tree.max_depth <= 2 * np.log2(n) + 2
    pairs = tree.query([1.5, 2.5, 3.5], [2.0, 3.0, 4.0])  # touches at a corner
    assert as_set(pairs) == {(0, j) for j in range(n)}
    assert len(tree.query([0.0, 0, 0], [0.99, 5, 5])) == 0


def test_points_as_boxes_and_coplanar_flat_boxes(rng):
    points = rng.integers(0, 20, (3000, 3)).astype(float)
    points[:, 2] = 7.0  # all in one plane: zero-area boxes
    tree = geom.AABBTree(points, points)
    check_structure(tree)
    assert tree.max_depth <= 40
    qlo, qhi = grid_boxes(rng, 100, size=20)
    assert as_set(tree.query(qlo, qhi)) == brute_pairs(qlo, qhi, points, points)
    assert as_set(tree.query_point(points[:50])) == brute_pairs(
        points[:50], points[:50], points, points)


def test_single_and_empty():
    tree = geom.AABBTree([[0.0, 0, 0]], [[1.0, 1, 1]])
    assert tree.n == 1 and tree.n_nodes == 1
    assert tree.query([1.0, 1, 1], [2.0, 2, 2]).tolist() == [[0, 0]]
    assert tree.query(np.empty((0, 3)), np.empty((0, 3))).shape == (0, 2)
    empty = geom.AABBTree(np.empty((0, 3)), np.empty((0, 3)))
    assert empty.n == 0
    assert empty.query([0.0, 0, 0], [1.0, 1, 1]).shape == (0, 2)
    d, i = empty.nearest([[0.0, 0, 0]])
    assert d.tolist() == [np.inf] and i.tolist() == [-1]
    t, i = empty.first_hit([0.0, 0, 0], [1.0, 1, 1])
    assert t == np.inf and i == -1
    assert empty.query_segments([0.0, 0, 0], [1.0, 1, 1]).shape == (0, 2)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 60),
    st.integers(1, 30),
    st.integers(1, 6),
    st.integers(0, 2**32 - 1),
)
def test_query_property_grid(n, q, leaf_size, seed):
    rng = np.random.default_rng(seed)
    lo, hi = grid_boxes(rng, n, size=4)
    qlo, qhi = grid_boxes(rng, q, size=4)
    tree = geom.AABBTree(lo, hi, leaf_size=leaf_size)
    check_structure(tree)
    assert as_set(tree.query(qlo, qhi)) == brute_pairs(qlo, qhi, lo, hi)


# ---------------------------------------------------------------------------------------
# nearest


def test_nearest_matches_brute_force(rng):
    lo, hi = random_boxes(rng, 1500)
    tree = geom.AABBTree(lo, hi)
    points = rng.random((500, 3)) * 1.4 - 0.2
    points[:20] = (lo[:20] + hi[:20]) / 2  # inside boxes: distance 0
    d, i = tree.nearest(points)
    full = brute_box_distance(points, lo, hi)
    assert np.allclose(d, full.min(axis=1), rtol=0, atol=1e-15)
    # the index is the smallest among the nearest (exact box distances from the kernel)
    d2_kernel = np.array([[kernels.box_distance2(p, lo[j], hi[j]) for j in range(len(lo))]
                          for p in points[:60]])
    assert np.array_equal(i[:60], np.argmin(d2_kernel, axis=1))
    assert np.all(d[:20] == 0)
    d1, i1 = tree.nearest(points[5])
    assert np.ndim(d1) == 0 and d1 == d[5] and i1 == i[5]


def test_nearest_ties_and_bound(rng):
    lo, hi = grid_boxes(rng, 300, size=5)
    tree = geom.AABBTree(lo, hi, leaf_size=2)
    points = rng.integers(-2, 8, (300, 3)).astype(float)
    d, i = tree.nearest(points)
    full = brute_box_distance(points, lo, hi)
    best = full.min(axis=1)
    assert np.array_equal(d, best)
    assert np.array_equal(i, np.argmin(full, axis=1))  # smallest index among ties
    d, i = tree.nearest(points, distance_upper_bound=1.0)
    assert np.array_equal(d, np.where(best <= 1.0, best, np.inf))
    assert np.array_equal(i >= 0, best <= 1.0)


# ---------------------------------------------------------------------------------------
# segments


def grid_segments(rng, q, size=6):
    """Segments between points of a half-integer grid: along faces, through edges/corners."""
    s = rng.integers(-2, 2 * size + 2, (q, 3)) / 2.0
    e = rng.integers(-2, 2 * size + 2, (q, 3)) / 2.0
    # some segments with constant coordinates (zero direction components)
    flat = rng.random((q, 3)) < 0.3
    e[flat] = s[flat]
    return s, e


def exact_segment_pairs(s, e, lo, hi):
    return {
        (i, j)
        for i in range(len(s))
        for j in range(len(lo))
        if exact_entry(s[i], e[i], lo[j], hi[j]) is not None
    }


def test_segments_exact_on_grid(rng):
    lo, hi = grid_boxes(rng, 120)
    s, e = grid_segments(rng, 150)
    tree = geom.AABBTree(lo, hi, leaf_size=3)
    expected = exact_segment_pairs(s, e, lo, hi)
    # on a coarse grid, misses are far from touches, so the conservative test is exact
    assert as_set(tree.query_segments(s, e)) == expected
    # face-, edge- and corner-touching cases are in the set
    assert len(expected) > 100


def test_segments_through_corners_and_along_faces():
    lo = np.array([[0.0, 0, 0], [1.0, 1, 1], [2.0, 0, 0], [0.0, 0, 5]])
    hi = np.array([[1.0, 1, 1], [2.0, 2, 2], [3.0, 1, 1], [0.0, 0, 5]])  # last: a point box
    tree = geom.AABBTree(lo, hi, leaf_size=1)
    cases = [
        ([-1.0, -1, -1], [3.0, 3, 3], {0, 1}),  # through the shared corner (1,1,1)
        ([0.0, 1, -1], [0.0, 1, 2], {0}),  # along an edge of box 0
        ([0.5, 1, 0.5], [2.5, 1, 0.5], {0, 2}),  # along the top faces y = 1
        ([0.5, 1, 1], [2.5, 1, 1], {0, 1, 2}),  # along edges of all three
        ([1.0, 2, 1], [1.0, 3, 1], {1}),  # starts on a corner of box 1
        ([0.0, 0, 5], [0.0, 0, 5], {3}),  # zero-length segment on a point box
        ([0.0, 0, 4], [0.0, 0, 6], {3}),
        ([0.0, 0.1, 4], [0.0, 0.1, 6], set()),
        ([3.0, 1.0, 0.0], [3.5, 1.5, 0.0], {2}),  # touches the edge x = 3, y = 1
        ([3.0 + 2**-40, 1.0, 0.0], [3.5, 1.5, 0.0], set()),
    ]
    for s, e, items in cases:
        got = {j for _, j in tree.query_segments(s, e).tolist()}
        exact = {j for j in range(4) if exact_entry(s, e, lo[j], hi[j]) is not None}
        assert exact == items
        assert got == items, (s, e)
        assert kernels.segment_box(np.array(s), np.array(e), lo[0], hi[0]) == (0 in items)


def test_segments_random_never_miss(rng):
    lo, hi = random_boxes(rng, 400, scale=0.1)
    s = rng.random((300, 3))
    e = rng.random((300, 3))
    # segments ending exactly on box corners and faces
    s[:100] = lo[:100]
    e[100:200, 0] = hi[100:200, 0]
    tree = geom.AABBTree(lo, hi)
    got = as_set(tree.query_segments(s, e))
    expected = exact_segment_pairs(s, e, lo, hi)
    assert expected <= got
    # extras are only boxes missed by a hair
    for i, j in got - expected:
        gap = brute_box_distance(np.linspace(s[i], e[i], 2001), lo[j:j + 1], hi[j:j + 1])
        assert gap.min() < 1e-3


def test_first_hit_is_nearest_entry(rng):
    lo, hi = grid_boxes(rng, 150)
    s, e = grid_segments(rng, 200)
    tree = geom.AABBTree(lo, hi)
    t, idx = tree.first_hit(s, e)
    for i in range(len(s)):
        entries = [exact_entry(s[i], e[i], lo[j], hi[j]) for j in range(len(lo))]
        hits = [(float(x), j) for j, x in enumerate(entries) if x is not None]
        if not hits:
            assert t[i] == np.inf and idx[i] == -1
            continue
        best = min(x for x, _ in hits)
        assert abs(t[i] - best) <= 1e-14
        assert abs(float(entries[idx[i]]) - best) <= 1e-14


def test_scalar_helpers():
    lo, hi = np.zeros(3), np.ones(3)
    assert kernels.box_distance2(np.array([2.0, 0.5, -1.0]), lo, hi) == 2.0
    assert kernels.box_distance2(np.array([0.5, 0.5, 0.5]), lo, hi) == 0.0
    assert kernels.segment_box(np.array([1.0, 1, 1]), np.array([2.0, 2, 2]), lo, hi)
    assert not kernels.segment_box(np.array([1.0, 1, 1.5]), np.array([2.0, 2, 2]), lo, hi)
    assert kernels.segment_box_entry(np.array([-1.0, 0.5, 0.5]), np.array([1.0, 0.5, 0.5]),
                                     lo, hi) == pytest.approx(0.5, abs=1e-15)


# ---------------------------------------------------------------------------------------
# refit, pickling, validation


def test_refit_equals_rebuild(rng):
    lo, hi = random_boxes(rng, 1000)
    tree = geom.AABBTree(lo, hi)
    shift = rng.normal(scale=0.2, size=lo.shape)
    lo2, hi2 = lo + shift, hi + shift + rng.random(lo.shape) * 0.05
    tree.refit(lo2, hi2)
    check_structure(tree)
    rebuilt = geom.AABBTree(lo2, hi2)
    qlo, qhi = random_boxes(rng, 200, scale=0.2)
    assert as_set(tree.query(qlo, qhi)) == as_set(rebuilt.query(qlo, qhi))
    assert as_set(tree.query(qlo, qhi)) == brute_pairs(qlo, qhi, lo2, hi2)
    points = rng.random((100, 3))
    assert np.array_equal(tree.nearest(points)[0], rebuilt.nearest(points)[0])
    with pytest.raises(ValueError, match="lower"):
        tree.refit(lo2[:-1], hi2[:-1])


def test_pickle_round_trip(rng):
    lo, hi = random_boxes(rng, 500)
    tree = geom.AABBTree(lo, hi)
    blob = pickle.dumps(tree)
    assert len(blob) < 20 * tree.node_lower.nbytes + 20 * lo.nbytes
    copy = pickle.loads(blob)
    for name, value in vars(tree).items():
        other = vars(copy)[name]
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, other) and value.dtype == other.dtype
        else:
            assert value == other
    qlo, qhi = random_boxes(rng, 50)
    assert np.array_equal(tree.query(qlo, qhi), copy.query(qlo, qhi))


@pytest.mark.parametrize(
    "lower, upper, match",
    [
        ([[1.0, 0, 0]], [[0.0, 1, 1]], "lower must be <= upper"),
        ([[np.nan, 0, 0]], [[1.0, 1, 1]], "lower"),
        ([[0.0, 0, 0]], [[np.inf, 1, 1]], "upper"),
        ([[0.0, 0]], [[1.0, 1]], "lower"),
        ([[0.0, 0, 0]], [[1.0, 1, 1], [2.0, 2, 2]], "same shape"),
        ("abc", [[1.0, 1, 1]], "lower"),
    ],
)
def test_bad_input(lower, upper, match):
    with pytest.raises(ValueError, match=match):
        geom.AABBTree(lower, upper)
    tree = geom.AABBTree([[0.0, 0, 0]], [[1.0, 1, 1]])
    with pytest.raises(ValueError, match=match):
        tree.query(lower, upper)


def test_bad_parameters():
    with pytest.raises(ValueError, match="leaf_size"):
        geom.AABBTree([[0.0, 0, 0]], [[1.0, 1, 1]], leaf_size=0)
    tree = geom.AABBTree([[0.0, 0, 0]], [[1.0, 1, 1]])
    with pytest.raises(ValueError, match="distance_upper_bound"):
        tree.nearest([0.0, 0, 0], distance_upper_bound=-1.0)
    with pytest.raises(ValueError, match="points"):
        tree.nearest([[0.0, np.nan, 0]])
    with pytest.raises(ValueError, match="starts"):
        tree.query_segments([[0.0, 0]], [[1.0, 1]])


def test_leaf_iterators_return_exactly_the_touched_leaves(rng):
    """The leaf iterators visit every leaf whose box passes the test, and no other leaf."""
    lo, hi = random_boxes(rng, 3000)
    tree = geom.AABBTree(lo, hi)
    leaves = np.nonzero(tree.node_left < 0)[0]
    arrays = (tree.node_lower, tree.node_upper, tree.node_left, tree.node_right)
    stack_nodes = np.empty(tree.stack_size, np.intp)
    stack_keys = np.empty(tree.stack_size)
    for _ in range(30):
        s, e = rng.random(3), rng.random(3)
        s[rng.random(3) < 0.3] = e[0]
        top = kernels.segment_init(stack_nodes, stack_keys, tree.node_lower, tree.node_upper,
                                   s, e)
        visited = []
        while True:
            leaf, top = kernels.segment_next_leaf(stack_nodes, stack_keys, top, np.inf, s, e,
                                                  *arrays)
            if leaf < 0:
                break
            visited.append(leaf)
        expected = [k for k in leaves
                    if kernels.segment_box(s, e, tree.node_lower[k], tree.node_upper[k])]
        assert sorted(visited) == sorted(expected)
        qlo = rng.random(3)
        qhi = qlo + rng.random(3) * 0.1
        top = kernels.box_init(stack_nodes)
        visited = []
        while True:
            leaf, top = kernels.box_next_leaf(stack_nodes, top, qlo, qhi, *arrays)
            if leaf < 0:
                break
            visited.append(leaf)
        expected = [k for k in leaves
                    if kernels.boxes_overlap(qlo, qhi, tree.node_lower[k], tree.node_upper[k])]
        assert sorted(visited) == sorted(expected)


def test_parallel_build_equals_serial_build(rng):
    """Large inputs are built as parallel subtrees; the tree is the same as the serial one."""
    lo, hi = random_boxes(rng, 30000)
    serial = kernels.build_sah(lo, hi, 4, 1)
    parallel = kernels.build_sah(lo, hi, 4, 4)
    for tree_arrays in (serial, parallel):
        node_lower, node_upper, left, right, start, count, order, slo, shi, depth = tree_arrays
        inner = left >= 0
        assert np.all(left[inner] > np.nonzero(inner)[0])
        assert np.all(right[inner] > np.nonzero(inner)[0])
        assert np.all(node_lower[left[inner]] >= node_lower[inner])
        assert np.all(node_upper[right[inner]] <= node_upper[inner])
        assert np.array_equal(count[inner], count[left[inner]] + count[right[inner]])
        assert np.array_equal(slo, lo[order]) and np.array_equal(shi, hi[order])

    def leaf_sets(tree_arrays):
        left, start, count, order = tree_arrays[2], tree_arrays[4], tree_arrays[5], tree_arrays[6]
        leaves = left < 0
        return sorted(
            tuple(sorted(order[s:s + c])) for s, c in zip(start[leaves], count[leaves], strict=True)
        )

    assert leaf_sets(serial) == leaf_sets(parallel)
    assert serial[-1] == parallel[-1]  # same depth
    tree = geom.AABBTree(lo, hi)
    check_structure(tree)
    qlo, qhi = random_boxes(rng, 300, scale=0.1)
    assert as_set(tree.query(qlo, qhi)) == brute_pairs(qlo, qhi, lo, hi)


def test_query_with_many_results_per_query(rng):
    """Far more pairs than the first round's buffers hold: later rounds complete them."""
    lo, hi = random_boxes(rng, 3000)
    tree = geom.AABBTree(lo, hi)
    qlo = np.vstack([np.full((40, 3), -1.0), rng.random((40, 3)) * 0.5])
    qhi = np.vstack([np.full((40, 3), 2.0), qlo[40:] + 0.5])
    pairs = tree.query(qlo, qhi)
    assert as_set(pairs) == brute_pairs(qlo, qhi, lo, hi)
    assert np.all(np.diff(pairs[:, 0]) >= 0)
    assert np.array_equal(np.bincount(pairs[:, 0], minlength=80)[:40], np.full(40, 3000))


def test_large_batches_in_spatial_order_give_the_same_results(rng):
    """Batches of >= 1024 queries are processed in Morton order; results keep query order."""
    lo, hi = grid_boxes(rng, 500, size=10)
    tree = geom.AABBTree(lo, hi)
    qlo, qhi = grid_boxes(rng, 3000, size=10)
    pairs = tree.query(qlo, qhi)
    assert as_set(pairs) == brute_pairs(qlo, qhi, lo, hi)
    assert np.all(np.diff(pairs[:, 0]) >= 0)
    small = np.vstack([tree.query(qlo[k:k + 500], qhi[k:k + 500]) + [k, 0]
                       for k in range(0, 3000, 500)])
    assert np.array_equal(pairs, small)  # same rows, same order as unsorted batches
    points = rng.random((2000, 3)) * 12 - 1
    d, i = tree.nearest(points)
    full = brute_box_distance(points, lo, hi)
    assert np.array_equal(d, full.min(axis=1)) and np.array_equal(i, np.argmin(full, axis=1))
    s, e = grid_segments(rng, 1500, size=10)
    t, idx = tree.first_hit(s, e)
    t_small, idx_small = tree.first_hit(s[:700], e[:700])
    assert np.array_equal(t[:700], t_small) and np.array_equal(idx[:700], idx_small)
    got = tree.query_segments(s, e)
    assert np.all(np.diff(got[:, 0]) >= 0)
    assert as_set(got) == exact_segment_pairs(s[:200], e[:200], lo, hi) | as_set(
        got[got[:, 0] >= 200])
