"""The contract every ``geom.Shape`` keeps, checked on every shape of tests/shapes.py.

Modelled on scipy's ``ConsistencyTests`` for its k-d trees: one set of checks, run on every
registered instance. What the checks compare are the shapes' own answers against each other
(sign against ``contains``, closest-point distance against the signed distance, hit points
against the signed distance, single points against batches, pickled copies against the
original), so they hold for any kind of shape; the accuracy of each kind against its
oracles is in its own test module.

Shapes whose ``distance_is_exact`` is False (implicit functions, CSG, level sets) get the
checks that hold for a distance estimate: its sign, normals, hits on the surface, and
closest points that lie on the surface at the distance they report.
"""

import pickle

import numpy as np
import pytest
from shapes import CASES, Case, build

import geom

N = 48  # points and segments per query batch: modest, the machine's CPU is shared

# (test name, case id) -> reason, for checks a shape fails because of a known bug; strict,
# so the mark goes once the bug is fixed.
# (test, case id) -> reason, for contract breaks that are known bugs: each is marked as a
# strict xfail, so that its fix shows up as an unexpected pass. None are open now (the
# CSG closest points, the heightfield's walls and the empty batches of the wrong width
# were fixed in issue 16).
KNOWN_FAILURES: dict[tuple[str, str], str] = {}


def _cases(test):
    params = []
    for case in CASES:
        reason = KNOWN_FAILURES.get((test, case.id))
        marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
        params.append(pytest.param(case, id=case.id, marks=marks))
    return params


def _lowest_index(shape):
    """The smallest valid ``index``: -1 (nothing) everywhere, and a heightfield's walls are
    -2 to -5."""
    return -5 if isinstance(shape, geom.Heightfield) else -1


def _scale(case):
    """Coordinate scale of the case: the tolerances are relative to it."""
    lower, upper = np.array(case.region)
    return float(np.max(np.abs(np.concatenate([lower, upper]))))


def _points(case, n=N, seed=0):
    lower, upper = np.array(case.region)
    rng = np.random.default_rng(seed)
    return lower + (upper - lower) * rng.random((n, 3))


def _segments(case, n=N, seed=1):
    """Random segments of the region plus short ones around random points (near misses and
    grazing hits), and a zero-length one."""
    starts = _points(case, n, seed)
    ends = _points(case, n, seed + 1)
    short = n // 4
    ends[:short] = starts[:short] + 0.1 * (ends[:short] - starts[:short])
    ends[short] = starts[short]
    return starts, ends


def _tolerance(case, shape):
    # Exact distances are accurate to rounding of the coordinates; estimates (Newton's
    # projection, root refinement of a sampled function) to their stopping rules.
    return (1e-9 if shape.distance_is_exact else 1e-6) * _scale(case)


def _away(shape, points, margin):
    """Rows of ``points`` farther than ``margin`` from the surface (by the shape's distance)."""
    return np.abs(shape.signed_distance(points)) > margin


# ---- shapes and dtypes ------------------------------------------------------------------


def _check_batch(result, n, kind):
    if kind == "contains":
        assert isinstance(result, np.ndarray) and result.dtype == np.bool_
        assert result.shape == (n,)
    elif kind == "signed_distance":
        assert isinstance(result, np.ndarray) and result.dtype == np.float64
        assert result.shape == (n,)
    elif kind == "normal":
        assert isinstance(result, np.ndarray) and result.dtype == np.float64
        assert result.shape == (n, 3)
    elif kind == "closest_point":
        assert isinstance(result, geom.ClosestPoints)
        assert result.point.shape == (n, 3) and result.point.dtype == np.float64
        assert result.distance.shape == (n,) and result.distance.dtype == np.float64
        assert result.index.shape == (n,) and result.index.dtype == np.intp
    elif kind == "intersect_segments":
        assert isinstance(result, geom.SegmentHits)
        assert result.hit.shape == (n,) and result.hit.dtype == np.bool_
        assert result.t.shape == (n,) and result.t.dtype == np.float64
        assert result.point.shape == (n, 3) and result.point.dtype == np.float64
        assert result.normal.shape == (n, 3) and result.normal.dtype == np.float64
        assert result.index.shape == (n,) and result.index.dtype == np.intp


@pytest.mark.parametrize("case", _cases("test_result_shapes_and_dtypes"))
def test_result_shapes_and_dtypes(case):
    shape = build(case)
    points = _points(case)
    starts, ends = _segments(case)
    for n in (N, 1, 0):
        for kind in ("contains", "signed_distance", "normal", "closest_point"):
            _check_batch(getattr(shape, kind)(points[:n]), n, kind)
        _check_batch(shape.intersect_segments(starts[:n], ends[:n]), n, "intersect_segments")
    bounds = shape.bounds()
    assert bounds.shape == (2, 3) and bounds.dtype == np.float64
    assert not np.isnan(bounds).any() and np.all(bounds[0] <= bounds[1])


@pytest.mark.parametrize("case", _cases("test_single_point_matches_batch"))
def test_single_point_matches_batch(case):
    # a (3,) point gives the batch's row with the batch axis dropped (scalars for the
    # per-point values), for every query
    shape = build(case)
    points = _points(case, 4, seed=5)
    starts, ends = _segments(case, 4, seed=6)
    contains = shape.contains(points)
    distances = shape.signed_distance(points)
    normals = shape.normal(points)
    closest = shape.closest_point(points)
    hits = shape.intersect_segments(starts, ends)
    for i in range(4):
        value = shape.contains(points[i])
        assert np.ndim(value) == 0 and np.asarray(value).dtype == np.bool_
        assert value == contains[i]
        value = shape.signed_distance(points[i])
        assert np.ndim(value) == 0 and np.asarray(value).dtype == np.float64
        np.testing.assert_allclose(value, distances[i], rtol=1e-12, atol=1e-300)
        value = shape.normal(points[i])
        assert value.shape == (3,) and value.dtype == np.float64
        np.testing.assert_allclose(value, normals[i], rtol=1e-9, atol=1e-12)
        one = shape.closest_point(points[i])
        assert one.point.shape == (3,) and np.ndim(one.distance) == 0 and np.ndim(one.index) == 0
        np.testing.assert_allclose(one.distance, closest.distance[i], rtol=1e-12, atol=1e-300)
        one = shape.intersect_segments(starts[i], ends[i])
        assert np.ndim(one.hit) == 0 and np.ndim(one.t) == 0 and one.point.shape == (3,)
        assert one.normal.shape == (3,) and np.ndim(one.index) == 0
        assert one.hit == hits.hit[i]
        np.testing.assert_allclose(one.t, hits.t[i], rtol=1e-12, atol=1e-300)
        # a single start broadcasts against many ends and the other way round
        fan = shape.intersect_segments(starts[i], ends)
        assert fan.hit.shape == (4,) and fan.hit[i] == hits.hit[i]
        fan = shape.intersect_segments(starts, ends[i])
        assert fan.hit.shape == (4,) and fan.hit[i] == hits.hit[i]


@pytest.mark.parametrize("case", _cases("test_empty_batches"))
def test_empty_batches(case):
    shape = build(case)
    empty = np.zeros((0, 3))
    assert shape.contains(empty).shape == (0,)
    assert shape.signed_distance(empty).shape == (0,)
    assert shape.normal(empty).shape == (0, 3)
    closest = shape.closest_point(empty)
    assert closest.point.shape == (0, 3) and closest.index.dtype == np.intp
    hits = shape.intersect_segments(empty, empty)
    assert hits.hit.shape == (0,) and hits.point.shape == (0, 3) and hits.index.dtype == np.intp
    # an empty list is an empty batch too
    assert shape.signed_distance([]).shape == (0,)


# ---- signs, distances, normals ------------------------------------------------------------


@pytest.mark.parametrize("case", _cases("test_sign_agrees_with_contains"))
def test_sign_agrees_with_contains(case):
    shape = build(case)
    points = _points(case, 2 * N, seed=2)
    distances = shape.signed_distance(points)
    inside = shape.contains(points)
    away = np.abs(distances) > _tolerance(case, shape)
    assert away.sum() >= N  # the check below must look at most of the points
    np.testing.assert_array_equal(distances[away] < 0, inside[away])


@pytest.mark.parametrize("case", _cases("test_closest_point_distance"))
def test_closest_point_distance(case):
    shape = build(case)
    points = _points(case, seed=3)
    closest = shape.closest_point(points)
    tolerance = _tolerance(case, shape)
    assert np.all(closest.distance >= 0)
    # the distance reported is the distance to the point reported ...
    np.testing.assert_allclose(closest.distance, np.linalg.norm(points - closest.point, axis=1),
                               rtol=1e-9, atol=tolerance)
    # ... which lies on the surface
    assert np.all(np.abs(shape.signed_distance(closest.point)) <= tolerance)
    assert np.all(closest.index >= _lowest_index(shape))
    if shape.distance_is_exact:
        np.testing.assert_allclose(closest.distance, np.abs(shape.signed_distance(points)),
                                   rtol=1e-12, atol=tolerance * 1e-3)


@pytest.mark.parametrize("case", _cases("test_normals_are_unit"))
def test_normals_are_unit(case):
    shape = build(case)
    points = _points(case, seed=4)
    normals = shape.normal(points)
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-12)
    # on the surface as well (the closest points)
    normals = shape.normal(shape.closest_point(points).point)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-12)


# ---- segments -------------------------------------------------------------------------------


@pytest.mark.parametrize("case", _cases("test_segment_hits_and_misses"))
def test_segment_hits_and_misses(case):
    shape = build(case)
    starts, ends = _segments(case)
    hits = shape.intersect_segments(starts, ends)
    miss = ~hits.hit
    assert hits.hit.any()
    # the miss sentinels
    assert np.all(np.isinf(hits.t[miss])) and np.all(hits.t[miss] > 0)
    assert np.all(np.isnan(hits.point[miss])) and np.all(np.isnan(hits.normal[miss]))
    assert np.all(hits.index[miss] == -1)
    # the hits: t in [0, 1], the point on the segment at t and on the surface, a unit normal
    t = hits.t[hits.hit]
    assert np.all((t >= 0) & (t <= 1))
    on_segment = starts[hits.hit] + t[:, None] * (ends[hits.hit] - starts[hits.hit])
    tolerance = _tolerance(case, shape)
    np.testing.assert_allclose(hits.point[hits.hit], on_segment, rtol=0, atol=tolerance)
    assert np.all(np.abs(shape.signed_distance(hits.point[hits.hit])) <= tolerance)
    np.testing.assert_allclose(np.linalg.norm(hits.normal[hits.hit], axis=1), 1.0, atol=1e-9)
    assert np.all(hits.index >= _lowest_index(shape))


@pytest.mark.parametrize("case", [c for c in _cases("test_segment_between_inside_and_outside_hits")
                                  if c.values[0].closed])
def test_segment_between_inside_and_outside_hits(case):
    shape = build(case)
    # points of the region and of the shape's bounds (so that some are inside), away from
    # the surface, paired inside with outside
    lower, upper = np.array(case.region)
    box = np.clip(shape.bounds(), lower, upper)
    rng = np.random.default_rng(7)
    points = np.concatenate([_points(case, 2 * N, seed=8),
                             box[0] + (box[1] - box[0]) * rng.random((2 * N, 3))])
    points = points[_away(shape, points, _tolerance(case, shape))]
    inside = shape.contains(points)
    count = min(inside.sum(), (~inside).sum(), N)
    assert count >= 4  # the check must see some
    starts, ends = points[inside][:count], points[~inside][:count]
    hits = shape.intersect_segments(starts, ends)
    assert hits.hit.all(), np.flatnonzero(~hits.hit)
    # and the same segments walked the other way round
    back = shape.intersect_segments(ends, starts)
    assert back.hit.all(), np.flatnonzero(~back.hit)


# ---- inputs, pickling, bad input ----------------------------------------------------------


@pytest.mark.parametrize("case", _cases("test_inputs_are_not_modified"))
def test_inputs_are_not_modified(case):
    shape = build(case)
    points = _points(case, 8, seed=8)
    starts, ends = _segments(case, 8, seed=9)
    copies = [points.copy(), starts.copy(), ends.copy()]
    for method in ("contains", "signed_distance", "normal", "closest_point"):
        getattr(shape, method)(points)
    shape.intersect_segments(starts, ends)
    for array, copy in zip((points, starts, ends), copies, strict=True):
        np.testing.assert_array_equal(array, copy)
    # read-only inputs are accepted (nothing writes into them)
    for array in (points, starts, ends):
        array.flags.writeable = False
    for method in ("contains", "signed_distance", "normal", "closest_point"):
        getattr(shape, method)(points)
    shape.intersect_segments(starts, ends)


def _answers(shape, case):
    points = _points(case, 16, seed=10)
    starts, ends = _segments(case, 16, seed=11)
    return [shape.contains(points), shape.signed_distance(points), shape.normal(points),
            *shape.closest_point(points), *shape.intersect_segments(starts, ends),
            shape.bounds()]


@pytest.mark.parametrize("case", _cases("test_pickle_round_trip"))
def test_pickle_round_trip(case):
    shape = build(case)
    copy = pickle.loads(pickle.dumps(shape))
    assert type(copy) is type(shape)
    for ours, theirs in zip(_answers(shape, case), _answers(copy, case), strict=True):
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
        # bit-identical, NaN where NaN
        assert ours.tobytes() == theirs.tobytes()


@pytest.mark.parametrize("case", _cases("test_bad_input_raises"))
def test_bad_input_raises(case):
    shape = build(case)
    good = _points(case, 4, seed=12)
    nan = good.copy()
    nan[2, 1] = np.nan
    inf = good.copy()
    inf[1, 0] = np.inf
    for method in ("contains", "signed_distance", "normal", "closest_point"):
        query = getattr(shape, method)
        for bad in (nan, inf, good[:, :2], good[None], np.zeros(2), [["a", "b", "c"]]):
            with pytest.raises(ValueError, match="points"):
                query(bad)
    for bad in (nan, inf, good[:, :2]):
        with pytest.raises(ValueError, match="starts"):
            shape.intersect_segments(bad, good)
        with pytest.raises(ValueError, match="ends"):
            shape.intersect_segments(good, bad)
    with pytest.raises(ValueError, match="same number of rows"):
        shape.intersect_segments(good, good[:3])


@pytest.mark.parametrize("case", _cases("test_empty_batch_of_wrong_width_raises"))
def test_empty_batch_of_wrong_width_raises(case):
    shape = build(case)
    with pytest.raises(ValueError, match="points"):
        shape.signed_distance(np.zeros((0, 2)))


def test_registry_covers_every_kind_of_shape():
    # every public Shape class of geom is in the registry (a new kind must add a line)
    kinds = {type(build(case)).__name__ for case in CASES}
    public = {name for name in geom.__all__
              if isinstance(getattr(geom, name), type) and issubclass(getattr(geom, name),
                                                                      geom.Shape)
              and getattr(geom, name) is not geom.Shape}
    assert public <= kinds, public - kinds
    assert {"Union", "Intersection", "Difference"} <= kinds
    ids = [case.id for case in CASES]
    assert len(ids) == len(set(ids))


# ---- the checks can fail ----------------------------------------------------------------


class _WrongSign(geom.Sphere):
    def _contains(self, points):
        return self._signed_distance(points) > 0.0


class _LongNormals(geom.Sphere):
    def _normal(self, points):
        return 2.0 * super()._normal(points)


class _HitsOffTheSurface(geom.Sphere):
    def _intersect_segments(self, starts, ends):
        hits = super()._intersect_segments(starts, ends)
        hits.point[hits.hit] += 1e-3
        return hits


class _WritesIntoInput(geom.Sphere):
    def _signed_distance(self, points):
        points[:, 0] += 1e-9
        return super()._signed_distance(points)


@pytest.mark.parametrize("broken, check", [
    (_WrongSign, test_sign_agrees_with_contains),
    (_LongNormals, test_normals_are_unit),
    (_HitsOffTheSurface, test_segment_hits_and_misses),
    (_WritesIntoInput, test_inputs_are_not_modified),
])
def test_the_checks_catch_a_broken_shape(broken, check):
    region = ((-2.0,) * 3, (2.0,) * 3)
    # the intact sphere passes ...
    check(Case(f"intact-for-{broken.__name__}", lambda: geom.Sphere([0.1, 0, 0], 1.0), region))
    # ... the broken one does not
    with pytest.raises(AssertionError):
        check(Case(f"broken-{broken.__name__}", lambda: broken([0.1, 0, 0], 1.0), region))
