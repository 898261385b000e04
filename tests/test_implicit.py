"""Implicit surfaces and CSG: closed forms, tangents, brute-force crossings of sphere CSG."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom.implicit import FALLBACK_NORMAL

RADIUS = 1.3


def squared(points):
    """|x|^2 - r^2: negative inside, not a distance."""
    return np.einsum("ij,ij->i", points, points) - RADIUS**2


def squared_gradient(points):
    return 2.0 * points


def distance(points):
    """|x| - r: a distance function, Lipschitz 1."""
    return np.linalg.norm(points, axis=1) - RADIUS


def thin_shell(points):
    """A spherical shell of thickness 2e-3 around |x| = 1 (Lipschitz 1)."""
    return np.abs(np.linalg.norm(points, axis=1) - 1.0) - 1e-3


def quadratic_first_root(starts, ends, radius):
    """First t in [0, 1] where the segment crosses |x| = radius (stable quadratic formula).

    Numerical Recipes 5.6: q = -(b + sign(b) sqrt(disc)) / 2, roots q/a and c/q.
    Starting inside, the exit root; inf when there is none.
    """
    d = ends - starts
    a = np.einsum("ij,ij->i", d, d)
    b = 2.0 * np.einsum("ij,ij->i", starts, d)
    c = np.einsum("ij,ij->i", starts, starts) - radius**2
    disc = b * b - 4 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * root)
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = q / a, c / q
    lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
    first = np.where(c < 0, hi, np.where(lo >= 0, lo, np.inf))
    first = np.where((disc <= 0) & (c >= 0), np.inf, first)
    return np.where((first >= 0) & (first <= 1), first, np.inf)


def random_segments(rng, n, scale=3.0):
    return rng.uniform(-scale, scale, (n, 3)), rng.uniform(-scale, scale, (n, 3))


@pytest.mark.parametrize(
    "shape",
    [
        geom.Implicit(squared),
        geom.Implicit(squared, gradient=squared_gradient, bounds=[[-2] * 3, [2] * 3]),
        geom.Implicit(distance, lipschitz=1.0),
        geom.Implicit(squared, lipschitz=8.0, bounds=[[-4] * 3, [4] * 3]),  # |2x| <= 8 in the box
    ],
    ids=["squared", "squared-gradient", "distance-lipschitz", "squared-lipschitz"],
)
def test_segments_give_the_quadratic_roots(shape, rng):
    starts, ends = random_segments(rng, 3000)
    expected = quadratic_first_root(starts, ends, RADIUS)
    hits = shape.intersect_segments(starts, ends)
    # grazing segments (the two roots closer than ~1e-6 of the segment) may go either way
    d = ends - starts
    a = np.einsum("ij,ij->i", d, d)
    b = 2 * np.einsum("ij,ij->i", starts, d)
    c = np.einsum("ij,ij->i", starts, starts) - RADIUS**2
    clear = np.abs(b * b - 4 * a * c) > 1e-6 * a
    assert np.array_equal(hits.hit[clear], np.isfinite(expected[clear]))
    both = hits.hit & np.isfinite(expected) & clear
    assert both.sum() > 600
    np.testing.assert_allclose(hits.t[both], expected[both], rtol=0, atol=1e-12)
    points = starts + hits.t[:, None] * d
    np.testing.assert_allclose(hits.point[hits.hit], points[hits.hit], atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(hits.point[both], axis=1), RADIUS, rtol=0, atol=1e-11
    )
    unit = hits.point[both] / np.linalg.norm(hits.point[both], axis=1)[:, None]
    np.testing.assert_allclose(hits.normal[both], unit, atol=1e-6)
    assert np.all(np.isnan(hits.point[~hits.hit])) and np.all(hits.t[~hits.hit] == np.inf)
    assert np.all(hits.index == -1)


@pytest.mark.parametrize("lipschitz", [None, 1.0])
def test_tangent_segments_touch(lipschitz, rng):
    function = squared if lipschitz is None else distance
    shape = geom.Implicit(function, lipschitz=lipschitz)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    # lines at distance r from the centre, the touching point at various t
    before = np.array([[-2.0, RADIUS, 0.0], [-0.3, RADIUS, 0.0], [-1.7, 0.0, RADIUS]])
    after = np.array([[2.1, RADIUS, 0.0], [3.0, RADIUS, 0.0], [0.9, 0.0, RADIUS]])
    starts, ends = before @ rotation.T, after @ rotation.T
    hits = shape.intersect_segments(starts, ends)
    assert hits.hit.all()
    expected = -before[:, 0] / (after[:, 0] - before[:, 0])
    np.testing.assert_allclose(hits.t, expected, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(hits.point, axis=1), RADIUS, atol=1e-9)
    # a clear miss just outside the sphere
    far = shape.intersect_segments(starts * (1 + 1e-3), ends * (1 + 1e-3))
    assert not far.hit.any()
    # the touch in the first or the last sample interval
    starts = np.array([[-0.005, RADIUS, 0.0], [-2.0, RADIUS, 0.0]]) @ rotation.T
    ends = np.array([[2.0, RADIUS, 0.0], [0.005, RADIUS, 0.0]]) @ rotation.T
    hits = shape.intersect_segments(starts, ends)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.t, [0.005 / 2.005, 2.0 / 2.005], atol=1e-6)


def test_tangent_at_a_sample_and_on_the_surface():
    shape = geom.Implicit(squared)
    # the touch point is exactly a sample (t = 1/2): f = 0 there
    hits = shape.intersect_segments([-2.0, RADIUS, 0.0], [2.0, RADIUS, 0.0])
    assert hits.hit and hits.t == 0.5
    # starting on the surface: t = 0, whichever way the segment goes
    for end in ([5.0, 0, 0], [0, 0, 0], [RADIUS, 1.0, 0]):
        hits = shape.intersect_segments([RADIUS, 0, 0], end)
        assert hits.hit and hits.t == 0.0
        np.testing.assert_allclose(hits.normal, [1.0, 0, 0], atol=1e-6)


@pytest.mark.parametrize("lipschitz", [None, 1.0])
def test_segments_starting_inside_exit(lipschitz, rng):
    shape = geom.Implicit(squared if lipschitz is None else distance, lipschitz=lipschitz)
    starts = rng.uniform(-0.7, 0.7, (500, 3))
    directions = rng.normal(size=(500, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    ends = starts + 3.0 * directions
    hits = shape.intersect_segments(starts, ends)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.t, quadratic_first_root(starts, ends, RADIUS), atol=1e-12)
    outward = np.einsum("ij,ij->i", hits.normal, directions)
    assert np.all(outward > 0)
    # a segment inside that never leaves: no hit; a zero-length one: no hit
    inner = shape.intersect_segments(starts * 0.1, starts * 0.2)
    assert not inner.hit.any()
    zero = shape.intersect_segments(starts[:5], starts[:5])
    assert not zero.hit.any()


def test_sphere_tracing_never_skips_a_thin_shell():
    shape = geom.Implicit(thin_shell, lipschitz=1.0)
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    starts = 5.0 * directions + rng.normal(scale=0.2, size=(200, 3))
    ends = -starts
    hits = shape.intersect_segments(starts, ends)
    expected = quadratic_first_root(starts, ends, 1.0 + 1e-3)
    assert np.isfinite(expected).all()
    assert hits.hit.all()
    np.testing.assert_allclose(hits.t, expected, atol=1e-12)


def test_point_queries_closed_form(rng):
    points = rng.uniform(-3, 3, (400, 3))
    points = points[np.linalg.norm(points, axis=1) > 0.05]
    norm = np.linalg.norm(points, axis=1)
    for shape in (geom.Implicit(squared), geom.Implicit(squared, gradient=squared_gradient)):
        assert not shape.distance_is_exact
        assert np.array_equal(shape.contains(points), norm < RADIUS)
        # first-order estimate f / |grad f|
        expected = (norm**2 - RADIUS**2) / (2 * norm)
        np.testing.assert_allclose(shape.signed_distance(points), expected, rtol=1e-8)
        np.testing.assert_allclose(shape.normal(points), points / norm[:, None], atol=1e-8)
        closest = shape.closest_point(points)
        np.testing.assert_allclose(closest.point, RADIUS * points / norm[:, None], atol=1e-12)
        np.testing.assert_allclose(closest.distance, np.abs(norm - RADIUS), atol=1e-12)
        assert np.all(closest.index == -1)
    # with a Lipschitz bound f / L: a lower bound on the distance
    bounded = geom.Implicit(squared, lipschitz=6.0)
    value = bounded.signed_distance(points)
    np.testing.assert_allclose(value, (norm**2 - RADIUS**2) / 6.0)
    inside_box = np.abs(points).max(axis=1) < 3.0 / np.sqrt(3)  # where |grad f| <= 6 holds
    assert np.all(np.abs(value[inside_box]) <= np.abs(norm - RADIUS)[inside_box] + 1e-15)


def test_zero_gradient_gives_the_fallback_normal():
    shape = geom.Implicit(squared)
    np.testing.assert_array_equal(shape.normal([0.0, 0.0, 0.0]), FALLBACK_NORMAL)
    closest = shape.closest_point([0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(closest.point), RADIUS, atol=1e-12)
    assert np.isfinite(shape.signed_distance([0.0, 0.0, 0.0]))
    flat = geom.Implicit(lambda x: np.full(len(x), 1.0))
    assert np.all(np.isfinite(flat.normal(np.zeros((3, 3)))))
    assert not flat.intersect_segments([0, 0, 0], [1, 1, 1]).hit


def test_single_points_and_empty_batches():
    shape = geom.Implicit(squared)
    assert shape.contains([0, 0, 0]) is np.True_ or shape.contains([0, 0, 0]) == True  # noqa: E712
    assert shape.signed_distance(np.zeros((0, 3))).shape == (0,)
    assert shape.intersect_segments(np.zeros((0, 3)), np.zeros((0, 3))).t.shape == (0,)
    assert shape.closest_point(np.zeros((0, 3))).point.shape == (0, 3)
    assert np.ndim(shape.intersect_segments([0, 0, 0], [5, 0, 0]).t) == 0


def test_bad_input():
    with pytest.raises(ValueError, match="callable"):
        geom.Implicit(3.0)
    with pytest.raises(ValueError, match="gradient"):
        geom.Implicit(squared, gradient="no")
    with pytest.raises(ValueError, match="shape"):
        geom.Implicit(lambda x: x)  # (n, 3) instead of (n,)
    with pytest.raises(ValueError, match="shape"):
        geom.Implicit(lambda x: np.zeros(len(x) + 1))
    with pytest.raises(ValueError, match="not finite"):
        geom.Implicit(lambda x: np.full(len(x), np.nan))
    with pytest.raises(ValueError, match="gradient"):
        geom.Implicit(squared, gradient=lambda x: x[:, :2])
    with pytest.raises(ValueError, match="lipschitz"):
        geom.Implicit(squared, lipschitz=-1.0)
    with pytest.raises(ValueError, match="bounds"):
        geom.Implicit(squared, bounds=[[1, 1, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match="samples"):
        geom.Implicit(squared, samples=1)
    # NaN met later, on a call: the problem is named
    shape = geom.Implicit(lambda x: np.where(x[:, 0] > 2, np.nan, squared(x)))
    with pytest.raises(ValueError, match="not finite"):
        shape.signed_distance([[3.0, 0, 0]])
    with pytest.raises(ValueError, match="points"):
        shape.contains([[0.0, np.nan, 0.0]])


def test_pickles():
    shape = geom.Implicit(squared, lipschitz=10.0, bounds=[[-2] * 3, [2] * 3])
    again = pickle.loads(pickle.dumps(shape))
    points = np.random.default_rng(1).uniform(-2, 2, (20, 3))
    assert np.array_equal(again.signed_distance(points), shape.signed_distance(points))
    combined = geom.union(shape, geom.Sphere([1.0, 0, 0], 0.5))
    again = pickle.loads(pickle.dumps(combined))
    assert np.array_equal(again.signed_distance(points), combined.signed_distance(points))


# ---- CSG ----------------------------------------------------------------------------------

CENTERS = np.array([[0.0, 0.0, 0.0], [1.2, 0.3, 0.0], [0.5, -0.5, 0.3]])
RADII = np.array([1.0, 0.8, 0.8])


def spheres(kind="sphere"):
    if kind == "sphere":
        return [geom.Sphere(c, r) for c, r in zip(CENTERS, RADII, strict=True)]

    def make(c, r):
        return geom.Implicit(lambda x: np.linalg.norm(x - c, axis=1) - r, lipschitz=1.0)

    return [make(c, r) for c, r in zip(CENTERS, RADII, strict=True)]


def sphere_states(points, indices):
    return np.stack([np.linalg.norm(points - CENTERS[i], axis=1) < RADII[i] for i in indices])


COMBINE = {
    "union": (geom.union, lambda s: s.any(axis=0), (0, 1, 2)),
    "intersection": (geom.intersection, lambda s: s.all(axis=0), (0, 1, 2)),
    "difference": (geom.difference, lambda s: s[0] & ~s[1], (0, 1)),
}


def brute_first_crossing(start, end, combine, indices):
    """First t where the combined state changes: every sphere root, states between them."""
    d = end - start
    roots = [0.0, 1.0]
    for i in indices:
        a, b = d @ d, 2 * (start - CENTERS[i]) @ d
        c = (start - CENTERS[i]) @ (start - CENTERS[i]) - RADII[i] ** 2
        disc = b * b - 4 * a * c
        if disc > 0:
            roots += [(-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)]
    roots = np.unique(np.clip(roots, 0.0, 1.0))
    middles = 0.5 * (roots[1:] + roots[:-1])
    state = combine(sphere_states(start[None] + middles[:, None] * d, indices))
    first = combine(sphere_states(start[None], indices))[0]
    change = np.nonzero(state != first)[0]
    if change.size == 0:
        return np.inf
    return roots[change[0]]  # the root opening the first interval with the other state


@pytest.mark.parametrize("kind", ["sphere", "implicit"])
@pytest.mark.parametrize("operation", sorted(COMBINE))
def test_csg_crossings_against_brute_force(operation, kind, rng):
    build, combine, indices = COMBINE[operation]
    operands = spheres(kind)
    shape = build(*[operands[i] for i in indices])
    starts, ends = random_segments(rng, 400, scale=2.5)
    ends[:200] = rng.uniform(0.0, 1.0, (200, 3))  # many end near the triple overlap
    hits = shape.intersect_segments(starts, ends)
    expected = np.array([brute_first_crossing(s, e, combine, indices)
                         for s, e in zip(starts, ends, strict=True)])
    assert np.array_equal(hits.hit, np.isfinite(expected))
    assert hits.hit.sum() > 30
    tol = 1e-12 if kind == "sphere" else 1e-10
    np.testing.assert_allclose(hits.t[hits.hit], expected[hits.hit], atol=tol)
    # the normal is outward: the combination's state changes the right way along it
    p, n = hits.point[hits.hit], hits.normal[hits.hit]
    step = 1e-6
    outside = combine(sphere_states(p + step * n, indices))
    inside = combine(sphere_states(p - step * n, indices))
    assert np.mean(~outside & inside) > 0.99


def test_csg_hand_computed_crossings():
    a, b = geom.Sphere([0, 0, 0], 1.0), geom.Sphere([1.5, 0, 0], 1.0)
    x_axis = ([-3.0, 0, 0], [3.0, 0, 0])
    cases = [
        (geom.union(a, b), x_axis, -1.0, [-1, 0, 0]),
        (geom.intersection(a, b), x_axis, 0.5, [-1, 0, 0]),
        (geom.difference(a, b), x_axis, -1.0, [-1, 0, 0]),
        (geom.difference(a, b), ([0.0, 0, 0], [3.0, 0, 0]), 0.5, [1, 0, 0]),  # into the hole
        (geom.difference(b, a), x_axis, 1.0, [-1, 0, 0]),  # a's far side is b-minus-a's face
        (geom.union(a, b), ([0.0, 0, 0], [3.0, 0, 0]), 2.5, [1, 0, 0]),  # exit through b
        (geom.intersection(a, b), ([3.0, 0, 0], [-3.0, 0, 0]), 1.0, [1, 0, 0]),
    ]
    for shape, (start, end), x, normal in cases:
        hits = shape.intersect_segments(start, end)
        assert hits.hit
        np.testing.assert_allclose(hits.point, [x, 0, 0], atol=1e-14)
        np.testing.assert_allclose(hits.normal, normal, atol=1e-14)
    # a segment lying in the hole of the difference misses it
    assert not geom.difference(a, b).intersect_segments([0.7, 0, 0], [1.9, 0, 0]).hit


@settings(max_examples=40)
@given(st.lists(st.floats(-2.5, 2.5), min_size=3, max_size=3))
def test_union_contains_and_distance(point):
    a, b, c = spheres()
    shape = geom.union(a, b, c)
    p = np.array(point)
    states = sphere_states(p[None], (0, 1, 2))[:, 0]
    assert shape.contains(p) == states.any()
    value = shape.signed_distance(p)
    exact = (np.linalg.norm(p - CENTERS, axis=1) - RADII).min()
    assert value == pytest.approx(exact, abs=1e-14)
    closest = shape.closest_point(p)
    # the closest point lies on the union's surface (issue 16): at least |value| away
    # (inside, |min d_i| is a lower bound on the depth), exactly |value| outside
    assert closest.distance >= abs(value) - 1e-14
    assert abs(shape.signed_distance(closest.point)) <= 1e-12 * max(1.0, abs(p).max())
    if not states.any():
        assert closest.distance == pytest.approx(abs(value), abs=1e-14)
        # outside: the closest point is on the union's surface, the distance exact
        assert not shape.contains(closest.point + 1e-9 * shape.normal(p))
        np.testing.assert_allclose(np.linalg.norm(closest.point - p), exact, atol=1e-12)


def test_csg_distances_are_the_documented_bounds(rng):
    from scipy.spatial import cKDTree

    operands = spheres()
    points = rng.uniform(-2.5, 2.5, (3000, 3))
    # the combined boundary, densely sampled: sphere surface points where crossing matters
    directions = rng.normal(size=(60000, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    for operation in ("union", "intersection", "difference"):
        build, combine, indices = COMBINE[operation]
        shape = build(*[operands[i] for i in indices])
        assert not shape.distance_is_exact
        parts = []
        for j, i in enumerate(indices):
            surface = CENTERS[i] + RADII[i] * directions
            states = sphere_states(surface, indices)
            states[j] = True
            inside = combine(states)
            states[j] = False
            parts.append(surface[inside != combine(states)])
        true = cKDTree(np.concatenate(parts)).query(points)[0]
        value = shape.signed_distance(points)
        assert np.array_equal(value < 0, shape.contains(points))
        # |value| never exceeds the true distance (up to the boundary's sampling)
        assert np.all(np.abs(value) <= true + 1e-9)
        inside = shape.contains(points)
        exact_region = ~inside if operation == "union" else inside
        np.testing.assert_allclose(np.abs(value[exact_region]), true[exact_region], atol=0.03)


def test_csg_mixed_and_nested(rng):
    a, b, c = spheres()
    implicit_c = spheres("implicit")[2]
    nested = geom.difference(geom.union(a, b), implicit_c)
    starts, ends = random_segments(rng, 300, scale=2.5)
    hits = nested.intersect_segments(starts, ends)
    expected = np.array([
        brute_first_crossing(s, e, lambda st: (st[0] | st[1]) & ~st[2], (0, 1, 2))
        for s, e in zip(starts, ends, strict=True)
    ])
    assert np.array_equal(hits.hit, np.isfinite(expected))
    np.testing.assert_allclose(hits.t[hits.hit], expected[hits.hit], atol=1e-10)
    points = rng.uniform(-2.5, 2.5, (500, 3))
    states = sphere_states(points, (0, 1, 2))
    assert np.array_equal(nested.contains(points), (states[0] | states[1]) & ~states[2])
    normals = nested.normal(points)
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    np.testing.assert_allclose(nested.bounds(), geom.union(a, b).bounds())


def test_csg_bad_input():
    with pytest.raises(ValueError, match="at least one"):
        geom.union()
    with pytest.raises(ValueError, match="shapes\\[1\\]"):
        geom.intersection(geom.Sphere([0, 0, 0], 1.0), "sphere")
    with pytest.raises(ValueError, match="b must be"):
        geom.difference(geom.Sphere([0, 0, 0], 1.0), 3)


def test_csg_of_mixed_shapes_against_dense_sampling(rng):
    """Box, Sphere, LevelSet and Implicit operands, nested; oracle: contains on dense samples."""
    box = geom.Box([0.2, 0.0, 0.1], [0.9, 0.5, 0.6])
    level_set = geom.LevelSet.from_shape(geom.Sphere([-0.5, 0.3, 0.0], 0.6),
                                         [[-1.3, -0.5, -0.8], [0.3, 1.1, 0.8]], 0.05)
    ball = geom.Sphere([0.6, 0.1, 0.2], 0.5)
    torus = geom.Implicit(
        lambda x: np.hypot(np.hypot(x[:, 0], x[:, 1]) - 0.7, x[:, 2]) - 0.2, lipschitz=1.0)
    shape = geom.difference(geom.union(box, level_set, torus), geom.intersection(ball, box))
    starts, ends = random_segments(rng, 200, scale=1.4)
    hits = shape.intersect_segments(starts, ends)
    samples = np.linspace(0.0, 1.0, 4001)
    dense = starts[:, None] + samples[None, :, None] * (ends - starts)[:, None]
    all_states = shape.contains(dense.reshape(-1, 3)).reshape(len(starts), len(samples))
    for s, e, hit, t, states in zip(starts, ends, hits.hit, hits.t, all_states, strict=True):
        changed = np.nonzero(states != states[0])[0]
        if changed.size:
            k = changed[0]
            assert hit and samples[k - 1] - 1e-9 <= t <= samples[k] + 1e-9
        elif hit:
            # a change between samples only (a touch or a sliver): it must be real
            after = shape.contains(s + min(t + 1e-9, 1.0) * (e - s))
            before = shape.contains(s + max(t - 1e-9, 0.0) * (e - s))
            assert before != after or abs(shape.signed_distance(s + t * (e - s))) < 1e-9
    assert hits.hit.sum() > 50
    normals = hits.normal[hits.hit]
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


def torus(points):
    """Signed distance to a torus (major radius 0.8, minor 0.3) around z: Lipschitz 1."""
    ring = np.hypot(points[:, 0], points[:, 1]) - 0.8
    return np.hypot(ring, points[:, 2]) - 0.3


coordinate = st.floats(-1.5, 1.5, allow_nan=False)
point3 = st.tuples(coordinate, coordinate, coordinate)


@settings(max_examples=60)
@given(point3, point3)
def test_implicit_properties_on_a_distance_function(start, end):
    shape = geom.Implicit(torus, lipschitz=1.0)
    s, e = np.array(start), np.array(end)
    # contains is the sign; the distance of a true distance function is its value
    assert shape.contains(s) == (shape.signed_distance(s) < 0)
    ring = np.hypot(s[0], s[1])
    if ring > 1e-3 and abs(torus(s[None])[0] + 0.3) > 1e-3:  # away from the medial circle/axis
        closest = shape.closest_point(s)
        assert closest.distance == pytest.approx(abs(shape.signed_distance(s)), abs=1e-9)
        assert abs(torus(closest.point[None])[0]) < 1e-12
    hits = shape.intersect_segments(s, e)
    if shape.contains(s) != shape.contains(e):
        assert hits.hit
    if hits.hit:
        assert abs(torus(hits.point[None])[0]) < 1e-12
        np.testing.assert_allclose(hits.point, s + hits.t * (e - s), atol=1e-15)
        # nothing before the hit has the other sign (dense check)
        samples = np.linspace(0.0, hits.t, 200)[:-1]
        values = torus(s + samples[:, None] * (e - s))
        first = torus(s[None])[0]
        if first != 0:
            assert np.all(np.sign(values[values != 0]) == np.sign(first))


def test_large_batches_are_processed_in_blocks(rng):
    shape = geom.Implicit(squared)
    starts, ends = random_segments(rng, 1000)
    whole = shape._intersect_segments(starts, ends)
    blocks = shape._intersect_segments(starts, ends, block=128)
    for a, b in zip(whole, blocks, strict=True):
        np.testing.assert_array_equal(a, b)


def test_csg_with_a_triangle_mesh_against_dense_sampling(rng):
    import trimesh

    source = trimesh.creation.icosphere(subdivisions=2, radius=0.9)
    mesh = geom.TriangleMesh(source.vertices, source.faces)
    box = geom.Box([0.6, 0.0, 0.0], [0.5, 0.4, 0.3])
    for shape in (geom.union(mesh, box), geom.difference(mesh, box),
                  geom.intersection(mesh, geom.Sphere([0.5, 0.2, 0.0], 0.7))):
        starts, ends = random_segments(rng, 150, scale=1.6)
        hits = shape.intersect_segments(starts, ends)
        samples = np.linspace(0.0, 1.0, 2001)
        dense = starts[:, None] + samples[None, :, None] * (ends - starts)[:, None]
        states = shape.contains(dense.reshape(-1, 3)).reshape(len(starts), len(samples))
        for hit, t, state in zip(hits.hit, hits.t, states, strict=True):
            changed = np.nonzero(state != state[0])[0]
            if changed.size:
                assert hit and samples[changed[0] - 1] - 1e-9 <= t <= samples[changed[0]] + 1e-9
        assert hits.hit.sum() > 30
