"""KDTree against scipy.spatial.cKDTree and brute force."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import geom


def brute_d2(x, data):
    """Squared distances computed as the kernels do: sum over axes of squared differences."""
    diff = x[:, None, :] - data[None, :, :]
    d2 = np.zeros(diff.shape[:2])
    for a in range(data.shape[1]):
        d2 += diff[..., a] * diff[..., a]
    return d2


def check_knn(tree, data, x, k, bound=np.inf):
    """Distances equal cKDTree's; every returned index has the returned distance."""
    d, i = tree.query(x, k=k, distance_upper_bound=bound)
    ds, is_ = cKDTree(data).query(x, k=k, distance_upper_bound=bound)
    assert d.shape == np.shape(ds) and i.shape == np.shape(is_)
    assert i.dtype == np.intp
    np.testing.assert_allclose(d, ds, rtol=1e-15, atol=0)
    n = len(data)
    missing = i == n
    assert np.array_equal(missing, np.isinf(d))
    assert np.array_equal(missing, is_ == n)
    xs = np.asarray(x).reshape(-1, data.shape[1])
    width = k if np.ndim(k) == 0 else len(k)
    dd = np.asarray(d).reshape(len(xs), width)
    ii = np.asarray(i).reshape(len(xs), width)
    for row in range(len(xs)):
        found = ii[row][ii[row] < n]
        assert len(set(found.tolist())) == len(found), "an index returned twice"
        exact = np.sqrt(brute_d2(xs[row:row + 1], data[found]))[0]
        np.testing.assert_allclose(exact, dd[row][: len(found)], rtol=1e-15, atol=0)
    return d, i


def clustered(rng, n, dim=3):
    centers = rng.random((5, dim)) * 10
    labels = rng.integers(0, 5, n)
    return centers[labels] + rng.normal(scale=0.01, size=(n, dim))


@pytest.mark.parametrize("k", [1, 8, 32])
def test_query_matches_ckdtree(rng, k):
    data = rng.random((3000, 3))
    tree = geom.KDTree(data)
    x = rng.random((400, 3)) * 1.2 - 0.1
    check_knn(tree, data, x, k)
    check_knn(tree, data, x, k, bound=0.05)
    check_knn(tree, data, x[0], k)


def test_query_shapes_like_scipy(rng):
    data = rng.random((50, 3))
    tree, ref = geom.KDTree(data), cKDTree(data)
    for x in (data[0], data[:7], data[:6].reshape(2, 3, 3), np.empty((0, 3))):
        for k in (1, 4, [1, 3]):
            d, i = tree.query(x, k=k)
            ds, is_ = ref.query(x, k=k)
            assert np.shape(d) == np.shape(ds) and np.shape(i) == np.shape(is_)
            np.testing.assert_allclose(d, ds, rtol=1e-15)
    d, i = tree.query(data[3])
    assert np.ndim(d) == 0 and d == 0 and i == 3


def test_k_larger_than_n_and_single_point(rng):
    data = rng.random((5, 3))
    tree = geom.KDTree(data)
    d, i = check_knn(tree, data, rng.random((10, 3)), 8)
    assert np.all(np.isinf(d[:, 5:])) and np.all(i[:, 5:] == 5)
    one = geom.KDTree([[1.0, 2.0, 3.0]])
    d, i = one.query([[1.0, 2.0, 4.0], [1.0, 2.0, 3.0]], k=2)
    assert d.tolist() == [[1.0, np.inf], [0.0, np.inf]] and i.tolist() == [[0, 1], [0, 1]]


def test_all_points_equal_and_duplicates(rng):
    data = np.tile([0.5, -1.0, 2.0], (1000, 1))
    tree = geom.KDTree(data, leafsize=4)
    d, i = tree.query([[0.5, -1.0, 2.0], [0.0, 0.0, 0.0]], k=10)
    assert np.all(d[0] == 0)
    assert len(set(i[0].tolist())) == 10
    check_knn(tree, data, rng.random((20, 3)), 3)
    assert len(tree.query_pairs(0.0)) == 1000 * 999 // 2
    dup = np.repeat(rng.random((100, 3)), 3, axis=0)
    tree = geom.KDTree(dup)
    check_knn(tree, dup, rng.random((50, 3)), 8)
    check_knn(tree, dup, dup[:30], 4)


def test_ball_point_matches_ckdtree(rng):
    data = clustered(rng, 2000)
    x = data[rng.integers(0, 2000, 100)] + 0.005
    tree, ref = geom.KDTree(data), cKDTree(data)
    for r in (0.0, 0.01, 0.03):
        got = tree.query_ball_point(x, r)
        expected = ref.query_ball_point(x, r)
        assert got.dtype == object and got.shape == (100,)
        for a, b in zip(got, expected, strict=True):
            assert a == sorted(b)
        counts = tree.query_ball_point(x, r, return_length=True)
        assert np.array_equal(counts, ref.query_ball_point(x, r, return_length=True))
    radii = rng.random(100) * 0.05
    for a, b in zip(tree.query_ball_point(x, radii), ref.query_ball_point(x, radii),
                    strict=True):
        assert a == sorted(b)
    assert tree.query_ball_point(data[0], 0.02) == sorted(ref.query_ball_point(data[0], 0.02))
    flat, offsets = tree.query_ball_point_flat(x, 0.02)
    assert offsets.shape == (101,) and offsets[-1] == len(flat)
    assert np.array_equal(np.split(flat, offsets[1:-1])[7], tree.query_ball_point(x[7], 0.02))


def test_ball_point_is_closed():
    data = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 3.0, 4.0]])
    tree = geom.KDTree(data)
    assert tree.query_ball_point([0.0, 0, 0], 1.0) == [0, 1]
    assert tree.query_ball_point([0.0, 0, 0], 5.0) == [0, 1, 2]
    assert tree.query_ball_point([0.0, 0, 0], 4.999) == [0, 1]
    # distance_upper_bound is strict, like scipy
    d, i = tree.query([0.0, 0, 0], k=3, distance_upper_bound=1.0)
    assert d.tolist() == [0.0, np.inf, np.inf] and i.tolist() == [0, 3, 3]


def test_query_pairs_matches_ckdtree(rng):
    data = clustered(rng, 1500)
    tree, ref = geom.KDTree(data), cKDTree(data)
    for r in (0.0, 0.005, 0.02):
        pairs = tree.query_pairs(r)
        assert pairs.dtype == np.intp and pairs.shape[1] == 2
        assert np.all(pairs[:, 0] < pairs[:, 1])
        expected = ref.query_pairs(r, output_type="ndarray")
        expected = expected[np.lexsort((expected[:, 1], expected[:, 0]))]
        assert np.array_equal(pairs, expected)  # rows sorted lexicographically
        assert tree.query_pairs(r, output_type="set") == ref.query_pairs(r)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 200),
    st.integers(0, 20),
    st.integers(1, 40),
    st.integers(1, 16),
    st.sampled_from(["uniform", "clustered", "grid", "equal"]),
    st.integers(1, 4),
    st.integers(0, 2**32 - 1),
)
def test_property_against_ckdtree(n, q, k, leafsize, kind, dim, seed):
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        data = rng.random((n, dim))
    elif kind == "clustered":
        data = clustered(rng, n, dim)
    elif kind == "grid":
        data = rng.integers(0, 4, (n, dim)).astype(float)  # many duplicates and ties
    else:
        data = np.full((n, dim), 0.25)
    x = np.vstack([rng.random((q, dim)) * 4, data[: q // 2]])
    tree = geom.KDTree(data, leafsize=leafsize)
    check_knn(tree, data, x, k)
    check_knn(tree, data, x, k, bound=1.0)
    ref = cKDTree(data)
    r = float(rng.choice([0.0, 0.5, 1.0, 2.0]))
    for a, b in zip(tree.query_ball_point(x, r), ref.query_ball_point(x, r), strict=True):
        assert a == sorted(b)
    assert tree.query_pairs(r, output_type="set") == ref.query_pairs(r)


def test_one_dimensional_data(rng):
    data = rng.random(300)
    tree = geom.KDTree(data)
    assert tree.m == 1
    check_knn(tree, data.reshape(-1, 1), rng.random((40, 1)), 5)


def test_empty_tree_and_empty_batches(rng):
    tree = geom.KDTree(np.empty((0, 3)))
    d, i = tree.query(np.zeros((2, 3)), k=2)
    assert np.all(np.isinf(d)) and np.all(i == 0)
    assert tree.query_pairs(1.0).shape == (0, 2)
    full = geom.KDTree(rng.random((10, 3)))
    d, i = full.query(np.empty((0, 3)), k=3)
    assert d.shape == (0, 3) and i.shape == (0, 3)
    d, i = full.query(np.empty((0, 3)))
    assert d.shape == (0,) and i.shape == (0,)
    assert full.query_ball_point(np.empty((0, 3)), 1.0).shape == (0,)


def test_pickle(rng):
    data = rng.random((500, 3))
    tree = geom.KDTree(data)
    copy = pickle.loads(pickle.dumps(tree))
    for name, value in vars(tree).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, vars(copy)[name])
    x = rng.random((20, 3))
    assert np.array_equal(tree.query(x, k=4)[1], copy.query(x, k=4)[1])


def test_bad_input(rng):
    with pytest.raises(ValueError, match="data"):
        geom.KDTree([[0.0, np.nan, 1.0]])
    with pytest.raises(ValueError, match="data"):
        geom.KDTree(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="leafsize"):
        geom.KDTree(np.zeros((3, 3)), leafsize=0)
    tree = geom.KDTree(rng.random((20, 3)))
    with pytest.raises(ValueError, match="k"):
        tree.query([0.0, 0, 0], k=0)
    with pytest.raises(ValueError, match="k"):
        tree.query([0.0, 0, 0], k=1.5)
    with pytest.raises(ValueError, match="x"):
        tree.query([[0.0, 0]])
    with pytest.raises(ValueError, match="x"):
        tree.query([[0.0, 0, np.inf]])
    with pytest.raises(ValueError, match="distance_upper_bound"):
        tree.query([0.0, 0, 0], distance_upper_bound=-1)
    with pytest.raises(ValueError, match="r"):
        tree.query_ball_point([0.0, 0, 0], -0.1)
    with pytest.raises(ValueError, match="r"):
        tree.query_pairs(-1.0)
    with pytest.raises(ValueError, match="p"):
        tree.query([0.0, 0, 0], p=1)


def test_large_batches_in_spatial_order(rng):
    """Batches of >= 1024 queries are processed in Morton order; results keep query order."""
    data = clustered(rng, 5000)
    tree = geom.KDTree(data)
    x = np.vstack([rng.random((3000, 3)) * 10, data[:500]])
    check_knn(tree, data, x, 1)
    d, i = check_knn(tree, data, x, 6, bound=0.5)
    d_small, i_small = tree.query(x[:800], k=6, distance_upper_bound=0.5)
    assert np.array_equal(d[:800], d_small) and np.array_equal(i[:800], i_small)


@pytest.mark.parametrize("rows, slack", [(0.01, 1), (0.5, 3)])
def test_query_pairs_overflow_rounds_give_the_same_rows(monkeypatch, rows, slack):
    """Pool blocks too small for their pairs are rerun with more room: same rows as cKDTree."""
    import geom.kdtree

    monkeypatch.setattr(geom.kdtree, "_PAIR_ROWS", rows)
    monkeypatch.setattr(geom.kdtree, "_PAIR_SLACK", slack)
    rng = np.random.default_rng(11)
    data = np.vstack([rng.uniform(0, 1, (3000, 3)), np.repeat(rng.uniform(0, 1, (5, 3)), 40, 0)])
    expected = cKDTree(data).query_pairs(0.08, output_type="ndarray")
    expected = expected[np.lexsort((expected[:, 1], expected[:, 0]))]
    np.testing.assert_array_equal(geom.KDTree(data).query_pairs(0.08), expected)
