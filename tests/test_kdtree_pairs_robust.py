"""Issue 16 item 10: KDTree.query_pairs when squared distances or radii overflow."""

import itertools

import numpy as np
import pytest

import geom


def brute_pairs(points, r):
    """Oracle: pairs at distance <= r, decided on the data divided by r (no overflow)."""
    scaled = points / r
    out = [(i, j) for i, j in itertools.combinations(range(len(points)), 2)
           if np.linalg.norm(scaled[i] - scaled[j]) <= 1.0]
    return np.array(out, dtype=np.intp).reshape(-1, 2)


@pytest.mark.parametrize("scale", [1e200, 1e300, 1e-200, 1e-300])
def test_data_outside_the_supported_range_is_rejected(scale):
    # beyond 2**100 squared distances overflowed (every pair returned); below a scale of
    # 2**-100 they underflowed: such data is rejected with the range in the message
    points = np.random.default_rng(7).uniform(-1, 1, (20, 3)) * scale
    with pytest.raises(ValueError, match="data"):
        geom.KDTree(points)


@pytest.mark.parametrize("scale", [2.0**90, 1e25, 1e-25, 2.0**-80])
def test_query_pairs_at_the_ends_of_the_range(scale):
    # a jittered line of points one unit apart (times scale), radius 1.5 units: only
    # neighbours pair. With r**2 = inf (r > 1.3e154) every pair was returned
    rng = np.random.default_rng(7)
    units = np.stack([np.arange(60.0), rng.uniform(-0.1, 0.1, 60), rng.uniform(-0.1, 0.1, 60)],
                     axis=1)
    points = units * scale
    tree = geom.KDTree(points)
    r = 1.5 * scale
    pairs = tree.query_pairs(r)
    expected = brute_pairs(points, r)
    assert len(expected) < 2 * len(points)
    np.testing.assert_array_equal(pairs, expected)


def test_query_pairs_with_a_huge_radius_on_ordinary_data():
    points = np.random.default_rng(8).uniform(-1, 1, (50, 3))
    # every pair, computed without overflow
    assert len(geom.KDTree(points).query_pairs(1e300)) == 50 * 49 // 2
    # a radius smaller than the spread of points near the top of the range pairs nobody
    far = np.array([[1e30, 0, 0], [-1e30, 0, 0], [0, 1e30, 0]])
    assert len(geom.KDTree(far).query_pairs(1e29)) == 0
    np.testing.assert_array_equal(geom.KDTree(far).query_pairs(1.5e30), [[0, 2], [1, 2]])


def test_tiny_data_is_rejected():
    # distinct points 1e-170 apart: their squared distance underflows to 0, so a pair at
    # radius 0 could not be told from a duplicate; such data is outside the range
    points = np.array([[0.0, 0, 0], [1e-170, 0, 0], [0.0, 0, 0], [3e-170, 0, 0], [1.0, 0, 0]])
    with pytest.raises(ValueError, match="data holds 1e-170"):
        geom.KDTree(points)
