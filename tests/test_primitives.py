"""Analytic primitives: Plane, Sphere, Box, Cylinder, Capsule.

Closed forms derived by hand for every query, then hypothesis properties from DESIGN.md
(|signed_distance| = closest distance, contains = signed_distance < 0, closest point on
the surface, normal = finite-difference gradient, rigid-motion equivariance, first-crossing
properties of intersect_segments checked against dense sampling of contains).
"""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom.results import ClosestPoints, SegmentHits

SQRT2 = np.sqrt(2.0)
SQRT3 = np.sqrt(3.0)


def assert_hits(hits, hit, t=None, point=None, normal=None):
    hits = SegmentHits(*(np.atleast_1d(np.asarray(f)) for f in hits))
    np.testing.assert_array_equal(hits.hit, hit)
    assert np.all(hits.index == -1)
    assert np.all(np.isinf(hits.t[~hits.hit]))
    assert np.all(np.isnan(hits.point[~hits.hit])) and np.all(np.isnan(hits.normal[~hits.hit]))
    if t is not None:
        np.testing.assert_allclose(hits.t[hits.hit], t, rtol=0, atol=1e-15)
    if point is not None:
        np.testing.assert_allclose(hits.point[hits.hit], point, rtol=0, atol=1e-15)
    if normal is not None:
        np.testing.assert_allclose(hits.normal[hits.hit], normal, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# Plane
# ---------------------------------------------------------------------------------------


def test_plane_closed_forms():
    plane = geom.Plane([0, 0, 1], [0, 0, 2])
    points = np.array([[3, 4, 3], [0, 0, -1], [5, -2, 1], [1, 1, 1 - 2**-53]])
    np.testing.assert_array_equal(plane.signed_distance(points), [2, -2, 0, -(2**-53)])
    np.testing.assert_array_equal(plane.contains(points), [False, True, False, True])
    closest = plane.closest_point(points)
    np.testing.assert_array_equal(closest.point, [[3, 4, 1], [0, 0, 1], [5, -2, 1], [1, 1, 1]])
    np.testing.assert_array_equal(closest.distance, [2, 2, 0, 2**-53])
    np.testing.assert_array_equal(closest.index, -1)
    np.testing.assert_array_equal(plane.normal(points), np.tile([0, 0, 1.0], (4, 1)))
    np.testing.assert_array_equal(plane.bounds(), [[-np.inf] * 3, [np.inf, np.inf, 1]])
    flipped = geom.Plane([0, 2, 0], [0, -1, 0])
    np.testing.assert_array_equal(flipped.bounds(), [[-np.inf, 2, -np.inf], [np.inf] * 3])
    assert np.all(np.isinf(geom.Plane([0, 0, 0], [1, 1, 0]).bounds()))
    tilted = geom.Plane([1, 1, 1], [1, 1, 1])
    np.testing.assert_allclose(tilted.signed_distance([0, 0, 0]), -SQRT3, rtol=1e-15)
    np.testing.assert_allclose(tilted.normal([5, 6, 7]), np.ones(3) / SQRT3, rtol=1e-15)


def test_plane_segments():
    plane = geom.Plane([0, 0, 1], [0, 0, 1])
    starts = [[0, 0, 3], [0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [2, 2, 1], [0, 0, 2],
              [0, 0, 0], [0, 0, 2]]
    ends = [[0, 0, -1], [4, 0, 2], [0, 0, 5], [0, 0, -5], [3, 0, 1], [2, 2, 1], [0, 0, 3],
            [0, 0, -1], [0, 0, 1]]
    hits = plane.intersect_segments(starts, ends)
    assert_hits(
        hits,
        [True, True, True, True, False, True, False, False, True],
        t=[0.5, 0.5, 0, 0, 0, 1],
        point=[[0, 0, 1], [2, 0, 1], [0, 0, 1], [0, 0, 1], [2, 2, 1], [0, 0, 1]],
        normal=np.tile([0, 0, 1.0], (6, 1)),
    )


# ---------------------------------------------------------------------------------------
# Sphere
# ---------------------------------------------------------------------------------------


def test_sphere_closed_forms():
    sphere = geom.Sphere([1, 2, 3], 2)
    points = np.array([[1, 2, 9], [1, 2, 3], [1, 3, 3], [3, 2, 3], [4, 6, 3]])
    np.testing.assert_array_equal(sphere.signed_distance(points), [4, -2, -1, 0, 3])
    np.testing.assert_array_equal(sphere.contains(points), [False, True, True, False, False])
    closest = sphere.closest_point(points)
    # the centre has the documented direction +x
    np.testing.assert_allclose(
        closest.point, [[1, 2, 5], [3, 2, 3], [1, 4, 3], [3, 2, 3], [1 + 1.2, 2 + 1.6, 3]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_array_equal(closest.distance, [4, 2, 1, 0, 3])
    np.testing.assert_allclose(
        sphere.normal(points), [[0, 0, 1], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0.6, 0.8, 0]],
        rtol=0, atol=1e-16,
    )
    np.testing.assert_allclose(sphere.bounds(), [[-1, 0, 1], [3, 4, 5]], rtol=0, atol=1e-13)
    lower, upper = sphere.bounds()
    assert np.all(lower <= [-1, 0, 1]) and np.all(upper >= [3, 4, 5])


def test_sphere_segments():
    sphere = geom.Sphere([0, 0, 0], 1)
    starts = [[-3, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [0.5, 0, 0], [2, 2, 2], [0, 1, -1],
              [0, 1, 0], [0, 0.2, 0], [-2, 0, 0], [3, 0, 0]]
    ends = [[3, 0, 0], [0, 0, 2], [2, 0, 0], [0, 0, 0], [0.5, 0.1, 0], [3, 3, 3], [0, 1, 1],
            [0, 1, 0], [0, 0.2, 0.1], [-1, 0, 0], [2, 0, 0]]
    hits = sphere.intersect_segments(starts, ends)
    assert_hits(
        hits,
        [True, True, True, True, False, False, True, True, False, True, False],
        t=[1 / 3, 0.5, 0, 0, 0.5, 0, 1],
        point=[[-1, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [-1, 0, 0]],
        normal=[[-1, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [-1, 0, 0]],
    )


def test_sphere_far_and_tiny():
    sphere = geom.Sphere([1e6, -1e6, 1e6], 1e-3)
    p = np.array([1e6 + 3e-3, -1e6, 1e6])
    assert sphere.signed_distance(p) == pytest.approx((p[0] - 1e6) - 1e-3, rel=1e-12)
    tiny = geom.Sphere([0, 0, 0], 1e-200)
    assert tiny.signed_distance([3e-200, 4e-200, 0]) == pytest.approx(4e-200, rel=1e-14)
    assert np.all(np.isfinite(tiny.normal([3e-200, 4e-200, 0])))
    huge = geom.Sphere([0, 0, 0], 1e200)
    assert huge.signed_distance([3e200, 4e200, 0]) == pytest.approx(4e200, rel=1e-14)


# ---------------------------------------------------------------------------------------
# Properties shared by every primitive (DESIGN.md, "Correctness")
# ---------------------------------------------------------------------------------------


def random_rotation(rng):
    """A uniformly random proper rotation (QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_axis(rng, length_range=(0.3, 3.0)):
    start = rng.uniform(-2, 2, 3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    return start, start + rng.uniform(*length_range) * direction


def make_shape(kind, rng):
    if kind == "plane":
        return geom.Plane(rng.uniform(-2, 2, 3), rng.normal(size=3))
    if kind == "sphere":
        return geom.Sphere(rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0))
    if kind == "box":
        return geom.Box(rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0, 3), random_rotation(rng))
    if kind == "cylinder":
        return geom.Cylinder(*random_axis(rng), rng.uniform(0.2, 1.5))
    if kind == "capsule":
        return geom.Capsule(*random_axis(rng), rng.uniform(0.2, 1.5))
    raise AssertionError(kind)


def move(shape, rotation, translation):
    """The same shape after the rigid motion ``x -> rotation @ x + translation``."""
    def image(p):
        return rotation @ p + translation

    if isinstance(shape, geom.Plane):
        return geom.Plane(image(shape.point), rotation @ shape.unit_normal)
    if isinstance(shape, geom.Sphere):
        return geom.Sphere(image(shape.center), shape.radius)
    if isinstance(shape, geom.Box):
        return geom.Box(image(shape.center), shape.half_extents, rotation @ shape.rotation)
    return type(shape)(image(shape.start), image(shape.end), shape.radius)


def sample_points(shape, rng, n=200):
    """Random points plus points near and on the surface (offsets from 1e-12 to 0.1)."""
    spread = rng.uniform(-5, 5, size=(n, 3))
    on_surface = shape.closest_point(spread).point
    normals = shape.normal(on_surface)
    offsets = rng.choice([-0.1, -1e-3, -1e-7, -1e-12, 1e-12, 1e-7, 1e-3, 0.1], size=n)
    near = on_surface + offsets[:, None] * normals
    return np.concatenate([spread, near, on_surface])


KINDS = ["plane", "sphere", "box", "cylinder", "capsule"]
SEEDS = st.integers(0, 2**32 - 1)
TOL = 1e-12  # absolute: shapes and points have coordinates of order 1 to 10


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_distance_properties(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    points = sample_points(shape, rng)
    distances = shape.signed_distance(points)
    closest = shape.closest_point(points)
    np.testing.assert_array_equal(shape.contains(points), distances < 0)
    np.testing.assert_allclose(np.abs(distances), closest.distance, rtol=0, atol=TOL)
    np.testing.assert_allclose(
        np.linalg.norm(points - closest.point, axis=1), closest.distance, rtol=0, atol=10 * TOL
    )
    np.testing.assert_allclose(shape.signed_distance(closest.point), 0.0, rtol=0, atol=10 * TOL)
    np.testing.assert_array_equal(closest.index, -1)
    normals = shape.normal(points)
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-14)
    lower, upper = shape.bounds()
    assert np.all(closest.point >= lower) and np.all(closest.point <= upper)


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_normal_is_distance_gradient(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    points = sample_points(shape, rng, n=100)
    points = points[np.abs(shape.signed_distance(points)) > 1e-4]
    step = 1e-6
    normals = shape.normal(points)
    gradient = np.empty_like(points)
    change = np.zeros(len(points))  # how much the normal turns within one step
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        forward, backward = points + offset, points - offset
        gradient[:, axis] = (
            shape.signed_distance(forward) - shape.signed_distance(backward)
        ) / (2 * step)
        for neighbour in (forward, backward):
            turn = np.linalg.norm(shape.normal(neighbour) - normals, axis=1)
            change = np.maximum(change, turn)
    # away from the medial axis the normal barely turns over one step; where the distance
    # is C1 but not C2 (the boundary of an edge's region) the central difference errs by
    # about a quarter of that turn, elsewhere by O(step^2)
    smooth = change < 1e-4
    assert smooth.mean() > 0.5
    error = np.linalg.norm(gradient - normals, axis=1)
    assert np.all(error[smooth] <= 1e-7 + change[smooth]), np.max(error[smooth])


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_rigid_motion_equivariance(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    rotation, translation = random_rotation(rng), rng.uniform(-10, 10, 3)
    moved = move(shape, rotation, translation)
    points = rng.uniform(-5, 5, size=(200, 3))
    images = points @ rotation.T + translation
    np.testing.assert_allclose(
        moved.signed_distance(images), shape.signed_distance(points), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        moved.closest_point(images).point,
        shape.closest_point(points).point @ rotation.T + translation,
        rtol=0,
        atol=1e-11,
    )
    np.testing.assert_allclose(
        moved.normal(images), shape.normal(points) @ rotation.T, rtol=0, atol=1e-9
    )
    ends = rng.uniform(-5, 5, size=(200, 3))
    before = shape.intersect_segments(points, ends)
    after = moved.intersect_segments(images, ends @ rotation.T + translation)
    np.testing.assert_array_equal(after.hit, before.hit)
    np.testing.assert_allclose(after.t[after.hit], before.t[before.hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        after.normal[after.hit], before.normal[before.hit] @ rotation.T, rtol=0, atol=1e-9
    )


def sample_segments(shape, rng, n=150):
    """Random segments, segments from/to the surface, from inside, and zero-length ones."""
    starts = rng.uniform(-5, 5, size=(n, 3))
    ends = rng.uniform(-5, 5, size=(n, 3))
    surface = shape.closest_point(starts).point
    inward = surface - 0.05 * shape.normal(surface)
    k = n // 5
    starts[:k] = surface[:k]  # start on the surface
    ends[k : 2 * k] = surface[k : 2 * k]  # end on the surface
    starts[2 * k : 3 * k] = inward[2 * k : 3 * k]  # start inside (for curved or deep shapes)
    ends[3 * k : 3 * k + 5] = starts[3 * k : 3 * k + 5]  # zero length
    return starts, ends


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_segments_first_crossing(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    starts, ends = sample_segments(shape, rng)
    hits = shape.intersect_segments(starts, ends)
    assert np.all(hits.index == -1)
    assert np.all((hits.t[hits.hit] >= 0) & (hits.t[hits.hit] <= 1))
    assert np.all(np.isinf(hits.t[~hits.hit])) and np.all(np.isnan(hits.point[~hits.hit]))
    # the hit point lies on the surface, at start + t (end - start), with an outward normal
    hit = hits.hit
    np.testing.assert_allclose(
        hits.point[hit], starts[hit] + hits.t[hit, None] * (ends[hit] - starts[hit]), atol=1e-15
    )
    np.testing.assert_allclose(shape.signed_distance(hits.point[hit]), 0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(hits.normal[hit], axis=1), 1, rtol=0, atol=1e-14)
    # an outward normal of a convex solid: a small step along it leaves the solid by that step
    # (at edges and rims any normal of the normal cone passes)
    stepped = shape.signed_distance(hits.point[hit] + 1e-6 * hits.normal[hit])
    assert np.all(stepped > 0.999e-6)
    # end points that differ in being inside always give a hit
    inside_start, inside_end = shape.contains(starts), shape.contains(ends)
    assert np.all(hits.hit[inside_start != inside_end])
    # dense samples: the state of contains never changes before t, and a change means a hit
    # no later than where it is seen (samples within 1e-9 of the surface are undecided)
    u = np.linspace(0.0, 1.0, 129)
    samples = starts[:, None, :] + u[None, :, None] * (ends - starts)[:, None, :]
    flat = samples.reshape(-1, 3)
    states = shape.contains(flat).reshape(len(starts), -1)
    decided = (np.abs(shape.signed_distance(flat)) > 1e-9).reshape(len(starts), -1)
    changed = decided & (states != inside_start[:, None])
    first_change = np.where(changed.any(axis=1), u[np.argmax(changed, axis=1)], np.inf)
    assert np.all(hits.t <= first_change + 1e-9)
    assert np.all(hits.hit[np.isfinite(first_change)])


@pytest.mark.parametrize("kind", KINDS)
def test_batch_shapes_and_pickle(kind, rng):
    shape = make_shape(kind, rng)
    assert isinstance(shape.contains([0.1, 0.2, 0.3]), (bool, np.bool_))
    assert np.ndim(shape.signed_distance([0.1, 0.2, 0.3])) == 0
    single = shape.closest_point([0.1, 0.2, 0.3])
    assert single.point.shape == (3,) and np.ndim(single.distance) == 0
    assert np.ndim(single.index) == 0
    assert shape.normal([0.1, 0.2, 0.3]).shape == (3,)
    one_hit = shape.intersect_segments([-9.0, 0.1, 0.2], [9.0, 0.3, 0.1])
    assert np.ndim(one_hit.hit) == 0 and one_hit.point.shape == (3,)
    empty = np.zeros((0, 3))
    assert shape.contains(empty).shape == (0,)
    assert shape.signed_distance(empty).shape == (0,)
    assert shape.closest_point(empty).point.shape == (0, 3)
    assert shape.normal(empty).shape == (0, 3)
    assert shape.intersect_segments(empty, empty).hit.shape == (0,)
    assert isinstance(shape.closest_point(np.ones((2, 3))), ClosestPoints)
    assert shape.bounds().shape == (2, 3)
    copy = pickle.loads(pickle.dumps(shape))
    points = rng.uniform(-3, 3, size=(50, 3))
    np.testing.assert_array_equal(copy.signed_distance(points), shape.signed_distance(points))
    assert all(
        isinstance(value, (np.ndarray, float, int)) for value in vars(shape).values()
    ), vars(shape)
    # one broadcast end point against many starts
    many = shape.intersect_segments(points, [9.0, 9.0, 9.0])
    assert many.hit.shape == (50,)
