"""Issue 16 item 3: one boundary rule for union, intersection and difference.

A point on an operand's surface is on the combination's surface where the combination's
boundary passes there (the combination is built from the operands' open interiors; the
subtracted shape's surface belongs to the difference's boundary). ``contains`` agrees
with the sign of ``signed_distance`` everywhere, and closest points lie on the combined
surface. Oracles: the spheres' and boxes' closed forms, and the combined surface sampled
densely (operand surface samples kept where crossing them changes the closed-form state).
"""

import numpy as np
import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import geom

A = geom.Sphere([0.0, 0.0, 0.0], 1.0)
B = geom.Sphere([0.5, 0.0, 0.0], 0.7)
BOX = geom.Box([0.8, 0.2, 0.0], [0.5, 0.4, 0.6])


def sphere_surface(sphere, n, rng):
    u = rng.normal(size=(n, 3))
    return sphere.center + sphere.radius * u / np.linalg.norm(u, axis=1)[:, None]


def box_surface(box, n, rng):
    """Uniform-ish samples of the box's faces (axis-aligned box)."""
    local = rng.uniform(-1, 1, (n, 3))
    axis = rng.integers(0, 3, n)
    local[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    return box.center + local * box.half_extents


def in_sphere(sphere, x):
    return np.linalg.norm(x - sphere.center, axis=1) < sphere.radius


def in_box(box, x):
    return np.all(np.abs(x - box.center) < box.half_extents, axis=1)


CASES = {
    "difference-spheres": (lambda: geom.difference(A, B), lambda s: s[0] & ~s[1],
                           [(A, in_sphere, sphere_surface), (B, in_sphere, sphere_surface)]),
    "difference-sphere-box": (lambda: geom.difference(A, BOX), lambda s: s[0] & ~s[1],
                              [(A, in_sphere, sphere_surface), (BOX, in_box, box_surface)]),
    "union-sphere-box": (lambda: geom.union(A, BOX), lambda s: s[0] | s[1],
                         [(A, in_sphere, sphere_surface), (BOX, in_box, box_surface)]),
    "intersection-sphere-box": (lambda: geom.intersection(A, BOX), lambda s: s[0] & s[1],
                                [(A, in_sphere, sphere_surface), (BOX, in_box, box_surface)]),
    "intersection-spheres": (lambda: geom.intersection(A, B), lambda s: s[0] & s[1],
                             [(A, in_sphere, sphere_surface), (B, in_sphere, sphere_surface)]),
}


def dense_boundary(case, rng, n=300_000):
    _, combine, operands = CASES[case]
    parts = []
    for j, (shape, _, sample) in enumerate(operands):
        x = sample(shape, n, rng)
        states = [inside(s, x) for s, inside, _ in operands]
        states[j] = np.ones(len(x), dtype=bool)
        with_j = combine(states)
        states[j] = np.zeros(len(x), dtype=bool)
        parts.append(x[with_j != combine(states)])
    return np.concatenate(parts)


def test_difference_of_spheres_on_the_subtracted_surface():
    # the reproducer: points on B's surface, inside A
    shape = geom.difference(A, B)
    points = sphere_surface(B, 3600, np.random.default_rng(0))
    value = shape.signed_distance(points)
    assert np.array_equal(shape.contains(points), value < 0)
    # on B's surface inside A is on the difference's boundary: never inside
    exactly_on = (B.signed_distance(points) == 0) & A.contains(points)
    assert exactly_on.sum() > 100
    assert not shape.contains(points[exactly_on]).any()
    assert np.all(value[exactly_on] == 0) and not np.signbit(value[exactly_on]).any()


def test_sphere_minus_box_on_the_box_boundary():
    shape = geom.difference(A, BOX)
    rng = np.random.default_rng(1)
    points = box_surface(BOX, 4000, rng)
    points = points[np.linalg.norm(points, axis=1) < 0.95]  # inside the sphere
    on_box = BOX.signed_distance(points) == 0
    assert on_box.sum() > 100
    assert not shape.contains(points[on_box]).any()
    assert np.array_equal(shape.contains(points), shape.signed_distance(points) < 0)


@pytest.mark.parametrize("case", sorted(CASES))
def test_contains_agrees_with_the_sign_everywhere(case, rng):
    shape = CASES[case][0]()
    _, combine, operands = CASES[case]
    grid = np.linspace(-1.2, 1.4, 27)  # through the box's faces, edges and corners
    lattice = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), -1).reshape(-1, 3)
    surfaces = np.concatenate([sample(s, 3000, rng) for s, _, sample in operands])
    points = np.concatenate([lattice, surfaces, rng.uniform(-1.5, 1.5, (3000, 3))])
    value = shape.signed_distance(points)
    contains = shape.contains(points)
    assert np.array_equal(contains, value < 0)
    assert not np.signbit(value[value == 0]).any()
    # and strict insideness off every operand surface is the closed-form combination
    off = np.all([np.abs(s.signed_distance(points)) > 1e-12 for s, _, _ in operands], axis=0)
    expected = combine([inside(s, points) for s, inside, _ in operands])
    assert np.array_equal(contains[off], expected[off])


@pytest.mark.parametrize("case", sorted(CASES))
def test_closest_points_lie_on_the_combined_surface(case, rng):
    shape = CASES[case][0]()
    points = rng.uniform(-1.6, 1.6, (1000, 3))
    closest = shape.closest_point(points)
    scale = np.maximum(1.0, np.abs(closest.point).max(axis=1))
    assert np.all(np.abs(shape.signed_distance(closest.point)) <= 1e-12 * scale)
    np.testing.assert_allclose(np.linalg.norm(closest.point - points, axis=1),
                               closest.distance, atol=1e-15)
    # against the densely sampled combined surface: never farther than its nearest
    # sample, never nearer than the sampling's resolution allows
    boundary = dense_boundary(case, rng)
    true = cKDTree(boundary).query(points)[0]
    assert np.all(closest.distance <= true + 1e-9)
    assert np.all(closest.distance >= true - 0.02)


primitive = st.one_of(
    st.builds(lambda c, r: geom.Sphere(c, r),
              st.tuples(*[st.floats(-0.6, 0.6)] * 3), st.floats(0.2, 1.0)),
    st.builds(lambda c, h: geom.Box(c, h),
              st.tuples(*[st.floats(-0.6, 0.6)] * 3), st.tuples(*[st.floats(0.1, 0.8)] * 3)),
)
operation = st.sampled_from([geom.union, geom.intersection, geom.difference])


# a box whose remnant outside the subtracted sphere is a sliver (about 3.5 % of the box)
SLIVER = (geom.Box((0.10843252332446784, 1e-12, 0.38595323750385435),
                   (0.24050170720636804, 0.5414168125218757, 0.2214542314920882)),
          geom.Sphere((1e-09, -0.21726910032533925, 0.07090211739163021), 0.8304611373217545))


def test_closest_points_on_a_sliver_that_every_ray_misses():
    # hypothesis found it (seed 163126): from far points all 282 rays miss the sliver and
    # the intersection curves from the operands' closest points do not reach it, so
    # closest_point fell back to the sphere's closest point, off the difference
    box, ball = SLIVER
    shape = geom.difference(box, ball)
    assert shape.contains(np.array([[0.1, 0.5, 0.55]])).all()
    points = np.random.default_rng(163126).uniform(-1.8, 1.8, (60, 3))
    closest = shape.closest_point(points)
    scale = np.maximum(1.0, np.abs(closest.point).max(axis=1))
    assert np.all(np.abs(shape.signed_distance(closest.point)) <= 1e-12 * scale)
    np.testing.assert_allclose(np.linalg.norm(closest.point - points, axis=1),
                               closest.distance, atol=1e-15)
    # against the densely sampled surface: the box's faces outside the sphere and the
    # sphere inside the box (closed forms)
    rng = np.random.default_rng(2)
    faces = box_surface(box, 1_000_000, rng)
    cap = sphere_surface(ball, 1_000_000, rng)
    boundary = np.concatenate([faces[~in_sphere(ball, faces)], cap[in_box(box, cap)]])
    true = cKDTree(boundary).query(points)[0]
    assert np.all(closest.distance <= true + 1e-9)
    assert np.all(closest.distance >= true - 0.01)


@settings(max_examples=15, deadline=None, phases=[Phase.explicit, Phase.generate])
@given(operation, primitive, primitive, st.integers(0, 2**32 - 1))
@example(geom.difference, *SLIVER, 163126)
def test_random_primitive_pairs_keep_the_boundary_rule(build, a, b, seed):
    shape = build(a, b)
    rng = np.random.default_rng(seed)
    # points anywhere, and points exactly on the operands' surfaces
    points = np.concatenate([rng.uniform(-1.8, 1.8, (60, 3)),
                             a.closest_point(rng.uniform(-1.8, 1.8, (30, 3))).point,
                             b.closest_point(rng.uniform(-1.8, 1.8, (30, 3))).point])
    value = shape.signed_distance(points)
    assert np.array_equal(shape.contains(points), value < 0)
    assert not np.signbit(value[value == 0]).any()
    closest = shape.closest_point(points[:40])
    assert np.all(np.isfinite(closest.point))
    scale = np.maximum(1.0, np.abs(closest.point).max(axis=1))
    on = np.abs(shape.signed_distance(closest.point)) <= 1e-12 * scale
    if not on.all():
        # only an empty intersection or difference has no surface to be on
        assert not shape.contains(rng.uniform(-1.8, 1.8, (4000, 3))).any()
        return
    # never nearer than the lower bound |signed_distance| of the point itself
    assert np.all(closest.distance >= np.abs(value[:40]) - 1e-12)
