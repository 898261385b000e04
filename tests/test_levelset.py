"""LevelSet: affine exactness, second-order convergence, crossings, reinitialisation."""

import functools
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom.levelset import FALLBACK_NORMAL

CENTER = np.array([0.1, 0.05, -0.02])
LOWER, UPPER = np.full(3, -1.5), np.full(3, 1.5)


def sphere_level_set(h, radius=1.0):
    return geom.LevelSet.from_shape(geom.Sphere(CENTER, radius), [LOWER, UPPER], h)


def affine_level_set(a, b, spacing, shape=(7, 5, 9), origin=(-0.3, 0.2, -1.0)):
    origin = np.asarray(origin, dtype=float)
    axes = [origin[i] + spacing[i] * np.arange(shape[i]) for i in range(3)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    return geom.LevelSet(a[0] * x + a[1] * y + a[2] * z + b, origin, spacing)


def interpolant_on_grid_reference(level_set, points):
    """scipy's RegularGridInterpolator (linear = trilinear): an independent oracle."""
    from scipy.interpolate import RegularGridInterpolator

    axes = [level_set.origin[i] + level_set.spacing[i] * np.arange(level_set.shape[i])
            for i in range(3)]
    return RegularGridInterpolator(axes, level_set.values, method="linear")(points)


def test_affine_field_is_reproduced_exactly(rng):
    a, b = np.array([0.3, -1.2, 0.7]), 0.25
    spacing = np.array([0.2, 0.35, 0.15])
    level_set = affine_level_set(a, b, spacing)
    low, high = level_set.bounds()
    points = rng.uniform(low, high, (2000, 3))
    np.testing.assert_allclose(level_set.signed_distance(points), points @ a + b, atol=1e-13)
    np.testing.assert_allclose(level_set.normal(points), np.tile(a / np.linalg.norm(a), (2000, 1)),
                               atol=1e-13)
    # a plane: its closest point is exact, and every crossing is the line-plane point
    closest = level_set.closest_point(points)
    expected = points - ((points @ a + b) / (a @ a))[:, None] * a
    inside_box = np.all((expected >= low) & (expected <= high), axis=1)
    np.testing.assert_allclose(closest.point[inside_box], expected[inside_box], atol=1e-12)
    starts, ends = rng.uniform(low, high, (2000, 3)), rng.uniform(low, high, (2000, 3))
    fs, fe = starts @ a + b, ends @ a + b
    hits = level_set.intersect_segments(starts, ends)
    crossing = (fs > 0) != (fe > 0)
    assert np.array_equal(hits.hit, crossing)
    np.testing.assert_allclose(hits.t[crossing], (fs / (fs - fe))[crossing], atol=1e-12)
    assert np.all(hits.index[crossing] >= 0)
    unit = np.tile(a / np.linalg.norm(a), (crossing.sum(), 1))
    np.testing.assert_allclose(hits.normal[crossing], unit, atol=1e-13)


def test_interpolant_matches_scipy(rng):
    level_set = geom.LevelSet(rng.normal(size=(6, 4, 5)), [0.5, -1.0, 2.0], [0.3, 0.2, 0.5])
    low, high = level_set.bounds()
    points = rng.uniform(low, high, (3000, 3))
    np.testing.assert_allclose(level_set.signed_distance(points),
                               interpolant_on_grid_reference(level_set, points), atol=1e-13)
    # gradient against central differences of the interpolant (away from cell faces)
    normal = level_set.normal(points)
    step = 1e-7
    value = level_set.signed_distance
    grad = np.stack([(value(points + step * e) - value(points - step * e)) / (2 * step)
                     for e in np.eye(3)], axis=1)
    unit = grad / np.linalg.norm(grad, axis=1)[:, None]
    assert np.median(np.abs(normal - unit).max(axis=1)) < 1e-6
    assert np.array_equal(level_set.contains(points), level_set.signed_distance(points) < 0)


def test_sphere_converges_at_second_order(rng):
    sphere = geom.Sphere(CENTER, 1.0)
    points = rng.uniform(-1.4, 1.4, (20000, 3))
    band = np.abs(sphere.signed_distance(points)) < 0.5
    errors = []
    for h in (0.1, 0.05, 0.025):
        level_set = sphere_level_set(h)
        errors.append(np.abs(level_set.signed_distance(points[band])
                             - sphere.signed_distance(points[band])).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.0) & (ratios < 5.0)), (errors, ratios)


def test_crossings_agree_with_the_sphere_to_second_order(rng):
    sphere = geom.Sphere(CENTER, 1.0)
    starts = rng.uniform(-1.4, 1.4, (4000, 3))
    ends = rng.uniform(-1.4, 1.4, (4000, 3))
    reference = sphere.intersect_segments(starts, ends)
    # clear cases: ends away from the surface, crossing at a steep angle
    clear = (np.abs(sphere.signed_distance(starts)) > 0.05) & (
        np.abs(sphere.signed_distance(ends)) > 0.05)
    direction = (ends - starts) / np.linalg.norm(ends - starts, axis=1)[:, None]
    errors = []
    for h in (0.1, 0.05, 0.025):
        hits = sphere_level_set(h).intersect_segments(starts, ends)
        cosine = np.abs(np.einsum("ij,ij->i", direction, np.nan_to_num(reference.normal)))
        steep = clear & reference.hit & (cosine > 0.3)
        assert np.all(hits.hit[steep])
        decided = clear & (cosine > 0.3)
        assert np.array_equal(hits.hit[decided], reference.hit[decided])
        errors.append(np.abs(hits.point[steep] - reference.point[steep]).max())
        # every level-set crossing lies on the sphere to O(h^2)
        radial = np.abs(np.linalg.norm(hits.point[hits.hit] - CENTER, axis=1) - 1.0)
        assert radial.max() < 0.6 * h * h
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0, errors


def test_crossings_of_the_interpolant_are_never_skipped(rng):
    # a rough random field: thin features, several crossings per segment
    level_set = geom.LevelSet(rng.normal(size=(8, 8, 8)) + 0.8, [0, 0, 0], 1.0)
    low, high = level_set.bounds()
    starts = rng.uniform(low, high, (300, 3))
    ends = rng.uniform(low, high, (300, 3))
    hits = level_set.intersect_segments(starts, ends)
    samples = np.linspace(0.0, 1.0, 20001)
    for s, e, hit, t in zip(starts, ends, hits.hit, hits.t, strict=True):
        values = interpolant_on_grid_reference(level_set, s + samples[:, None] * (e - s))
        sign = np.sign(values[0])
        changed = np.nonzero(sign * values <= 0)[0]
        if changed.size:  # a sign change among the samples: the kernel found it, no later
            assert hit and t <= samples[changed[0]] + 1e-12
            assert t >= samples[changed[0] - 1] - 1e-12 or t < samples[changed[0]]
        if hit:
            # on the interpolated surface, and no sample before it has the other sign
            assert abs(level_set.signed_distance(s + t * (e - s))) < 1e-12
            before = samples < t - 1e-9
            assert np.all(sign * values[before] > 0)
    assert hits.hit.sum() > 100


def test_segment_special_cases():
    a, b = np.array([1.0, 0.0, 0.0]), -0.5
    level_set = affine_level_set(a, b, np.array([0.25, 0.25, 0.25]), origin=(0, 0, 0))
    # starting on the surface (a node plane with value 0): t = 0
    hits = level_set.intersect_segments([0.5, 0.3, 0.4], [1.2, 0.3, 0.4])
    assert hits.hit and hits.t == 0.0
    # starting inside: the exit
    hits = level_set.intersect_segments([0.1, 0.3, 0.4], [1.2, 0.3, 0.4])
    assert hits.hit and hits.t == pytest.approx(0.4 / 1.1, abs=1e-15)
    np.testing.assert_allclose(hits.normal, [1, 0, 0], atol=1e-15)
    # along a node plane, along a grid line, zero length, entirely outside the grid
    assert level_set.intersect_segments([0.2, 0.25, 0.5], [0.2, 0.75, 0.5]).hit == np.False_
    hits = level_set.intersect_segments([0.0, 0.25, 0.5], [1.5, 0.25, 0.5])
    assert hits.hit and hits.t == pytest.approx(1 / 3, abs=1e-15)
    assert not level_set.intersect_segments([0.3, 0.3, 0.3], [0.3, 0.3, 0.3]).hit
    assert not level_set.intersect_segments([5.0, 5, 5], [6.0, 7, 5]).hit
    # a segment entering the box from outside crosses inside it
    hits = level_set.intersect_segments([3.0, 0.3, 0.4], [-1.0, 0.3, 0.4])
    assert hits.hit and hits.point[0] == pytest.approx(0.5, abs=1e-14)
    # the solid reaches the box face x = 0: outside, phi(c) + |x - c| = -0.5 + |x| vanishes
    # at x = -0.5, where a segment from outside crosses (index -1: no cell)
    hits = level_set.intersect_segments([-1.0, 0.3, 0.4], [3.0, 0.3, 0.4])
    assert hits.hit and hits.point[0] == pytest.approx(-0.5, abs=1e-14) and hits.index == -1
    np.testing.assert_allclose(hits.normal, [-1, 0, 0], atol=1e-15)
    hits = level_set.intersect_segments([-0.2, 0.3, 0.4], [-1.0, 0.3, 0.4])  # inside: exit
    assert hits.hit and hits.point[0] == pytest.approx(-0.5, abs=1e-14)
    assert not level_set.intersect_segments([-0.2, -3, 0.4], [-0.2, -5, 0.4]).hit  # all outside
    # never entering the box, crossing the extension: sqrt(0.2^2 + y^2) = 0.5
    hits = level_set.intersect_segments([-0.2, -1, 0.4], [-0.2, -0.1, 0.4])
    assert hits.hit and hits.point[1] == pytest.approx(-np.sqrt(0.21), abs=1e-14)


def test_outside_the_grid_value_is_continuous_and_positive(rng):
    level_set = sphere_level_set(0.1)
    low, high = level_set.bounds()
    points = rng.uniform(-4, 4, (5000, 3))
    outside = np.any((points < low) | (points > high), axis=1)
    points = points[outside]
    clamped = np.clip(points, low, high)
    value = level_set.signed_distance(points)
    expected = level_set.signed_distance(clamped) + np.linalg.norm(points - clamped, axis=1)
    np.testing.assert_allclose(value, expected, atol=1e-14)
    assert np.all(value > 0) and not level_set.contains(points).any()
    # an upper bound of the true distance (the boundary values are positive distances)
    true = geom.Sphere(CENTER, 1.0).signed_distance(points)
    assert np.all(value >= true - 1e-12)
    normals = level_set.normal(points)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    # continuity across a face of the box
    face = np.array([[high[0] - 1e-9, 0.2, 0.3], [high[0] + 1e-9, 0.2, 0.3]])
    values = level_set.signed_distance(face)
    assert abs(values[1] - values[0]) < 1e-8


def test_closest_point_and_normal_on_a_sphere(rng):
    h = 0.05
    level_set = sphere_level_set(h)
    points = rng.uniform(-1.3, 1.3, (3000, 3))
    points = points[np.linalg.norm(points - CENTER, axis=1) > 0.3]
    closest = level_set.closest_point(points)
    assert np.all(closest.index >= 0)
    np.testing.assert_allclose(np.abs(level_set.signed_distance(closest.point)), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(closest.point - CENTER, axis=1), 1.0, atol=h * h)
    np.testing.assert_allclose(closest.distance, np.abs(level_set.signed_distance(points)),
                               atol=2 * h * h)
    # index: the cell holding the point
    cells = np.clip(np.floor((closest.point - level_set.origin) / level_set.spacing).astype(int),
                    0, np.array(level_set.shape) - 2)
    nx, ny, nz = level_set.shape
    flat = (cells[:, 0] * (ny - 1) + cells[:, 1]) * (nz - 1) + cells[:, 2]
    assert np.mean(flat == closest.index) > 0.99  # differs only on cell faces
    radial = (points - CENTER) / np.linalg.norm(points - CENTER, axis=1)[:, None]
    assert np.abs(level_set.normal(points) - radial).max() < 3 * h


def test_zero_gradient_and_no_surface():
    flat = geom.LevelSet(np.ones((3, 3, 3)), [0, 0, 0], 1.0)
    np.testing.assert_array_equal(flat.normal([1.0, 1.0, 1.0]), FALLBACK_NORMAL)
    assert not flat.intersect_segments([0, 0, 0], [2, 2, 2]).hit
    closest = flat.closest_point([1.0, 1.0, 1.0])
    assert closest.index == -1 and np.all(np.isfinite(closest.point))
    again = flat.reinitialize()
    assert np.array_equal(again.values, flat.values) and again is not flat


def _radial_crossings(level_set, directions, radius_out=1.45):
    starts = np.tile(CENTER, (len(directions), 1))
    hits = level_set.intersect_segments(starts, CENTER + radius_out * directions)
    assert hits.hit.all()
    return hits.t * radius_out


@pytest.mark.parametrize("distortion", ["linear", "cubic"])
def test_reinitialize_restores_a_distance_and_keeps_the_zero_set(distortion, rng):
    h = 0.05
    exact = sphere_level_set(h)
    x = exact.origin[0] + h * np.arange(exact.shape[0])
    if distortion == "linear":
        values = exact.values * (1 + 0.5 * x)[:, None, None]  # factor in [0.25, 1.75]
    else:
        values = exact.values**3 + 0.1 * exact.values
    distorted = geom.LevelSet(values, exact.origin, h)
    fixed = distorted.reinitialize()
    assert fixed is not distorted and np.array_equal(distorted.values, values)
    # |grad phi| ~ 1 near the interface (central differences of the node values)
    grad = np.stack(np.gradient(fixed.values, h), axis=-1)
    norm = np.linalg.norm(grad, axis=-1)
    band = (np.abs(exact.values) < 0.4) & (np.abs(exact.values) > 2 * h)
    assert np.abs(norm[band] - 1).max() < 0.1
    # first-order accurate distances
    assert np.abs(fixed.values - exact.values)[np.abs(exact.values) < 0.4].max() < 0.6 * h
    # the zero set moves by less than 0.1 cell (measured along rays from the centre)
    directions = rng.normal(size=(500, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    before = _radial_crossings(distorted, directions)
    after = _radial_crossings(fixed, directions)
    assert np.abs(after - before).max() < 0.1 * h
    # the sign never changes
    assert np.array_equal(fixed.values < 0, values < 0)


@pytest.mark.parametrize("solid", ["sphere", "two spheres"])
def test_reinitialize_against_scikit_fmm(solid):
    skfmm = pytest.importorskip("skfmm")
    h = np.array([0.05, 0.04, 0.06])
    shape = geom.Sphere(CENTER, 1.0)
    if solid == "two spheres":  # not convex: the fronts meet at a saddle
        shape = geom.union(geom.Sphere([-0.3, 0, 0], 0.8), geom.Sphere([0.7, 0.1, 0], 0.6))
    exact = geom.LevelSet.from_shape(shape, [LOWER, UPPER], h)
    x = exact.origin[0] + h[0] * np.arange(exact.shape[0])
    values = exact.values * (1 + 0.5 * x)[:, None, None]
    ours = geom.LevelSet(values, exact.origin, h).reinitialize().values
    reference = skfmm.distance(values, dx=h, order=1)
    band = np.abs(exact.values) < 0.5
    # both first order: they agree with each other to a fraction of a cell near the interface
    assert np.abs(ours - reference)[band].max() < 0.5 * h.min()
    ours_error = np.abs(ours - exact.values)[band].max()
    assert ours_error < np.abs(reference - exact.values)[band].max() + h.min()


@pytest.mark.parametrize("name", ["ellipsoid", "torus.STL"])
def test_level_set_of_a_triangle_mesh_agrees_in_sign(name, fixtures_dir, rng):
    import trimesh

    if name == "ellipsoid":
        source = trimesh.creation.icosphere(subdivisions=3, radius=0.8)
        source.vertices[:, 0] *= 1.3
        mesh = geom.TriangleMesh(source.vertices, source.faces)
    else:  # not convex, a hole through it
        mesh = geom.TriangleMesh.load(fixtures_dir / name)
    assert mesh.is_closed
    low, high = mesh.bounds()
    margin = 0.1 * (high - low).max()
    h = (high - low).max() / 40
    level_set = geom.LevelSet.from_shape(mesh, [low - margin, high + margin], h)
    points = rng.uniform(low - margin, high + margin, (5000, 3))
    exact = mesh.signed_distance(points)
    far = np.abs(exact) > 2 * h
    assert far.sum() > 2000
    assert np.array_equal(level_set.contains(points[far]), mesh.contains(points[far]))
    # the interpolated distance is within a cell of the mesh's
    assert np.abs(level_set.signed_distance(points) - exact).max() < h


def test_bad_input():
    with pytest.raises(ValueError, match="2 nodes"):
        geom.LevelSet(np.zeros((1, 4, 4)), [0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="values"):
        geom.LevelSet(np.zeros((4, 4)), [0, 0, 0], 1.0)
    values = np.ones((3, 3, 3))
    values[1, 1, 1] = np.nan
    with pytest.raises(ValueError, match="values must be finite"):
        geom.LevelSet(values, [0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="spacing must be positive"):
        geom.LevelSet(np.ones((3, 3, 3)), [0, 0, 0], 0.0)
    with pytest.raises(ValueError, match="spacing must be positive"):
        geom.LevelSet(np.ones((3, 3, 3)), [0, 0, 0], [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="spacing"):
        geom.LevelSet(np.ones((3, 3, 3)), [0, 0, 0], [1.0, 1.0])
    with pytest.raises(ValueError, match="origin"):
        geom.LevelSet(np.ones((3, 3, 3)), [0, 0], 1.0)
    with pytest.raises(ValueError, match="shape must be a geom.Shape"):
        geom.LevelSet.from_shape("sphere", [LOWER, UPPER], 0.1)
    with pytest.raises(ValueError, match="bounds"):
        geom.LevelSet.from_shape(geom.Sphere(CENTER, 1.0), [UPPER, LOWER], 0.1)


def test_pickles_and_small_batches():
    level_set = sphere_level_set(0.2)
    again = pickle.loads(pickle.dumps(level_set))
    points = np.random.default_rng(3).uniform(-1, 1, (50, 3))
    assert np.array_equal(again.signed_distance(points), level_set.signed_distance(points))
    assert level_set.signed_distance(np.zeros((0, 3))).shape == (0,)
    assert np.ndim(level_set.signed_distance([0.0, 0.0, 0.0])) == 0
    assert level_set.intersect_segments(np.zeros((0, 3)), np.zeros((0, 3))).hit.shape == (0,)
    assert not level_set.distance_is_exact


coordinate = st.floats(-1.45, 1.45, allow_nan=False)
point3 = st.tuples(coordinate, coordinate, coordinate)


@functools.lru_cache(maxsize=2)
def coarse_level_set(cut):
    if cut:  # the grid cuts the sphere: the solid reaches the box faces
        return geom.LevelSet.from_shape(geom.Sphere(CENTER, 1.0), [[-0.6] * 3, [1.0] * 3], 0.15)
    return sphere_level_set(0.15)


@settings(max_examples=80)
@given(point3, point3, st.booleans())
def test_level_set_properties(start, end, cut):
    level_set = coarse_level_set(cut)
    s, e = np.array(start), np.array(end)
    assert level_set.contains(s) == (level_set.signed_distance(s) < 0)
    hits = level_set.intersect_segments(s, e)
    if level_set.contains(s) != level_set.contains(e):
        assert hits.hit
    if hits.hit:
        assert abs(level_set.signed_distance(hits.point)) < 1e-12
        low, high = level_set.bounds()
        in_box = np.all((hits.point >= low - 1e-12) & (hits.point <= high + 1e-12))
        assert (hits.index >= 0) == in_box
        normal = level_set.normal(hits.point)
        assert np.linalg.norm(normal) == pytest.approx(1.0)
    normal = level_set.normal(s)
    assert np.all(np.isfinite(normal)) and np.linalg.norm(normal) == pytest.approx(1.0)


def test_translation_equivariance(rng):
    values = rng.normal(size=(5, 6, 7))
    shift = np.array([10.25, -3.5, 7.0])
    here = geom.LevelSet(values, [0.0, 0.0, 0.0], [0.5, 0.25, 1.0])
    there = geom.LevelSet(values, shift, [0.5, 0.25, 1.0])
    points = rng.uniform(-0.5, 4.0, (500, 3))
    np.testing.assert_allclose(there.signed_distance(points + shift),
                               here.signed_distance(points), atol=1e-12)
    np.testing.assert_allclose(there.normal(points + shift), here.normal(points), atol=1e-9)
    ends = rng.uniform(-0.5, 4.0, (500, 3))
    a = here.intersect_segments(points, ends)
    b = there.intersect_segments(points + shift, ends + shift)
    assert np.array_equal(a.hit, b.hit) and np.array_equal(a.index, b.index)
    np.testing.assert_allclose(b.t[b.hit], a.t[a.hit], atol=1e-9)
