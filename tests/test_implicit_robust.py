"""Issue 16: Implicit at kinks (torus core circle, cone apex and axis, box SDF edges and
corners, CSG of exact SDFs), bounded memory of point queries, the bounds' NaN message.

Oracle: the functions are exact signed distance functions (closed forms), so the true
signed distance of a point is the function's value and a true closest point ``q`` lies
on the zero set at distance ``|f(p)|``.
"""

import tracemalloc

import numpy as np
import pytest

import geom


def torus(p):
    """Exact SDF of the torus of the issue: major radius 1 around y, minor radius 0.3."""
    return np.hypot(np.hypot(p[:, 0], p[:, 2]) - 1.0, p[:, 1]) - 0.3


CONE_ANGLE = np.pi / 6


def cone(p):
    """Exact SDF of the infinite solid cone around +y with apex 0 and half-angle 30 deg.

    In the meridian half-plane (rho, y) the surface is the ray t (sin a, cos a), t >= 0;
    the nearest point of a surface of revolution lies in the point's meridian plane.
    """
    rho, y = np.hypot(p[:, 0], p[:, 2]), p[:, 1]
    s, c = np.sin(CONE_ANGLE), np.cos(CONE_ANGLE)
    t = np.maximum(0.0, rho * s + y * c)
    distance = np.hypot(rho - t * s, y - t * c)
    return np.where(rho * c - y * s < 0, -distance, distance)


HALF = np.array([0.8, 0.5, 0.3])


def box(p):
    """Exact SDF of the box |x_k| < HALF_k (Quilez's closed form)."""
    q = np.abs(p) - HALF
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def ball(p):
    return np.linalg.norm(p - [0.6, 0.0, 0.0], axis=1) - 0.5


def union_box_ball(p):
    """min of exact SDFs: exact outside the union."""
    return np.minimum(box(p), ball(p))


def lattice(values):
    return np.stack(np.meshgrid(values, values, values, indexing="ij"), -1).reshape(-1, 3)


def check_exact(shape, function, points, atol=1e-9):
    """signed_distance and closest_point of an exact SDF against the function itself."""
    exact = function(points)
    np.testing.assert_allclose(shape.signed_distance(points), exact, atol=atol)
    closest = shape.closest_point(points)
    np.testing.assert_allclose(closest.distance, np.abs(exact), atol=atol)
    # on the zero set (verified by evaluating f there) and at the reported distance
    assert np.all(np.abs(function(closest.point)) <= 1e-12 * np.maximum(1, np.abs(points).max()))
    np.testing.assert_allclose(np.linalg.norm(closest.point - points, axis=1), closest.distance)
    assert np.array_equal(shape.contains(points), exact < 0)


def no_crossing_before(function, points, closest, samples=400):
    """Nothing on the way from p to its closest point has the other sign (no jump across)."""
    t = np.linspace(0.0, 1.0, samples)[1:-1]
    path = points[:, None] + t[None, :, None] * (closest - points)[:, None]
    values = function(path.reshape(-1, 3)).reshape(len(points), -1)
    start = function(points)[:, None]
    assert np.all((values * start > 0) | (start == 0))


def test_torus_signed_distance_and_closest_point_on_the_issue_grid():
    # the issue's reproducer: default settings, 7^3 grid through the core circle and the axis
    shape = geom.Implicit(torus)
    assert shape.signed_distance([1.0, 0.0, 0.0]) == pytest.approx(-0.3, abs=1e-12)
    points = lattice(np.linspace(-1.5, 1.5, 7))
    check_exact(shape, torus, points)
    off = np.abs(torus(points)) > 0
    no_crossing_before(torus, points[off], shape.closest_point(points[off]).point)


def test_torus_at_random_points_near_the_core_circle_and_the_axis(rng):
    angle = rng.uniform(0, 2 * np.pi, 150)
    radius = 1.0 + rng.normal(scale=1e-3, size=150)
    core = np.stack([radius * np.cos(angle), rng.normal(scale=1e-3, size=150),
                     radius * np.sin(angle)], axis=1)
    axis = np.stack([rng.normal(scale=1e-4, size=150), rng.uniform(-2, 2, 150),
                     rng.normal(scale=1e-4, size=150)], axis=1)
    shape = geom.Implicit(torus, bounds=[[-1.3, -0.3, -1.3], [1.3, 0.3, 1.3]])
    for points in (core, axis):
        check_exact(shape, torus, points, atol=1e-6)  # finite differences near a kink


def test_the_simulator_pushes_out_of_the_torus_core_by_the_tube_radius():
    # the issue: a particle on the core circle was teleported 2.3 across the hole
    import sim

    shape = geom.Implicit(torus)
    start = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [-0.6, 0.0, 0.8]])
    state = sim.step(sim.SecondOrder([]), sim.State(start), 0.01,
                     colliders=[sim.Collider(shape)])
    moved = np.linalg.norm(state.x - start, axis=1)
    assert np.all(moved <= 0.3 + 1e-6)
    assert np.all(shape.signed_distance(state.x) > 0)


def test_cone_apex_and_axis():
    shape = geom.Implicit(cone)
    s = np.sin(CONE_ANGLE)
    y = np.array([-2.0, -1.0, -1e-3, 0.0, 1e-3, 0.5, 1.0, 3.0])
    axis = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    # on the axis inside: depth y sin(a); below the apex: the distance to the apex
    expected = np.where(y > 0, -y * s, -y)
    np.testing.assert_allclose(cone(axis), expected, atol=1e-15)  # the oracle itself
    check_exact(shape, cone, axis)
    check_exact(shape, cone, lattice(np.linspace(-1.0, 1.0, 9)))


def test_box_sdf_at_edges_corners_and_medial_planes():
    shape = geom.Implicit(box, bounds=[-HALF - 1.0, HALF + 1.0])
    # every combination of -h, -h/2, 0, h/2, h and beyond on each axis: corners, edges,
    # face centres, the centre, the medial planes inside, the edge and corner regions outside
    per_axis = [np.array([-1.5, -1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 1.5]) * h for h in HALF]
    points = np.stack(np.meshgrid(*per_axis, indexing="ij"), -1).reshape(-1, 3)
    check_exact(shape, box, points)
    # the medial planes |x| - 0.8 = |y| - 0.5 inside, off the lattice
    t = np.linspace(0.05, 0.45, 9)
    medial = np.stack([0.3 + t, t, np.zeros_like(t)], axis=1)
    check_exact(shape, box, medial)


def test_union_of_exact_sdfs_outside_and_bounds_everywhere(rng):
    shape = geom.Implicit(union_box_ball)
    points = rng.uniform(-1.5, 1.5, (600, 3))
    values = union_box_ball(points)
    outside = values > 0
    check_exact(shape, union_box_ball, points[outside])
    # inside, min of SDFs is a lower bound of the depth (1-Lipschitz): the closest point
    # is on the zero set and no nearer than |f|, the distance no larger than it
    closest = shape.closest_point(points[~outside])
    assert np.all(np.abs(union_box_ball(closest.point)) <= 1e-12)
    assert np.all(closest.distance >= np.abs(values[~outside]) - 1e-12)
    # (the first-order value carries the central differences' relative error, ~1e-10)
    assert np.all(np.abs(shape.signed_distance(points[~outside]))
                  <= closest.distance * (1 + 1e-8) + 1e-12)
    no_crossing_before(union_box_ball, points, shape.closest_point(points).point)


def test_signed_distance_never_beyond_a_verified_bound_where_the_gradient_vanishes():
    # |x|^2 - 1 has a zero gradient at the centre: the value is the true depth 1 (the
    # closest point's distance), not f itself or f / 0
    shape = geom.Implicit(lambda p: np.einsum("ij,ij->i", p, p) - 1.0)
    assert shape.signed_distance([0.0, 0.0, 0.0]) == pytest.approx(-1.0, abs=1e-12)
    flat_inside = geom.Implicit(lambda p: np.maximum(np.abs(p).max(axis=1) - 1.0, -0.5))
    # f is constant -0.5 around the centre (zero gradient), the true depth is 1
    value = flat_inside.signed_distance([0.0, 0.0, 0.0])
    assert -1.0 - 1e-12 <= value < 0
    assert flat_inside.closest_point([0.0, 0.0, 0.0]).distance == pytest.approx(1.0, abs=1e-9)


def test_signs_agree_with_contains_for_tiny_values():
    # f = +-1e-320 at every point: the distance may round to zero but its sign may not
    shape = geom.Implicit(lambda p: np.where(p[:, 0] < 0, -1e-320, 1e-320))
    points = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    value = shape.signed_distance(points)
    assert np.array_equal(value < 0, shape.contains(points))
    assert value[1] > 0


def test_point_queries_use_memory_bounded_by_the_output():
    # 2e6 points: before, the stencil alone held 6 copies of the batch (about 22x the input)
    shape = geom.Implicit(torus)
    points = np.random.default_rng(3).uniform(-1.5, 1.5, (2_000_000, 3))
    for query, output_bytes in ((shape.signed_distance, 8), (shape.contains, 1),
                                (shape.normal, 24)):
        tracemalloc.start()
        try:
            result = query(points)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        output = len(points) * output_bytes
        assert result.nbytes == output
        # the output plus a constant per block (about 32 MB of work arrays at most)
        assert peak <= output + 40e6, (query.__name__, peak / 1e6)


def closest_point_peak(shape, n):
    points = np.random.default_rng(4).uniform(-1.5, 1.5, (n, 3))
    tracemalloc.start()
    try:
        closest = shape.closest_point(points)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, sum(a.nbytes for a in closest)


def test_closest_points_working_memory_does_not_grow_with_the_batch():
    # closest points are slower (rays at kinks): compare two batch sizes instead of one
    # huge one. Unblocked, the peak grew by about 22x the input between them (~40 MB)
    shape = geom.Implicit(torus)
    small_peak, small_output = closest_point_peak(shape, 25_000)
    large_peak, large_output = closest_point_peak(shape, 100_000)
    assert large_peak - small_peak <= 2 * (large_output - small_output) + 8e6, (
        small_peak / 1e6, large_peak / 1e6)


def test_nan_in_bounds_names_the_bounds():
    with pytest.raises(ValueError, match="bounds must not hold NaN"):
        geom.Implicit(torus, bounds=[[-1.0, np.nan, -1.0], [1.0, 1.0, 1.0]])
    # infinite corners stay legal
    assert np.isinf(geom.Implicit(torus, bounds=[[-np.inf] * 3, [np.inf] * 3]).bounds()).all()
