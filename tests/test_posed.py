"""Posed shapes: ``shape.posed(R, T)`` answers in world coordinates, exactly as its base
answers the mapped query, and like a shape built from moved geometry to rounding."""

import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import geom

EPS = np.finfo(np.float64).eps


def _sdf(points):
    return np.linalg.norm(points, axis=1) - 1.0


def _icosphere():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _bases():
    v, f = _icosphere()
    yield "plane", geom.Plane([0, 0, 0.5], [0, 1, 1])
    yield "sphere", geom.Sphere([0.2, 0, 0], 1.3)
    yield "box", geom.Box([0.1, 0, 0], [1, 0.5, 0.25], Rotation.from_euler("z", 0.3).as_matrix())
    yield "cylinder", geom.Cylinder([0, 0, -1], [0, 0.5, 1], 0.7)
    yield "capsule", geom.Capsule([0, 0, -1], [0, 0.5, 1], 0.7)
    yield "mesh", geom.TriangleMesh(v, f)
    yield "open mesh", geom.TriangleMesh(v, f[: len(f) // 2])
    yield "heightfield", geom.Heightfield(
        np.sin(np.arange(12)[:, None] * 0.5) * np.cos(np.arange(10)[None] * 0.4),
        spacing=(0.25, 0.3), origin=(-1.5, -0.2, -1.4))
    yield "implicit", geom.Implicit(_sdf, lipschitz=1.0, bounds=([-1] * 3, [1] * 3))
    yield "levelset", geom.LevelSet.from_shape(geom.Sphere([0, 0, 0], 1.0),
                                               ([-1.5] * 3, [1.5] * 3), 0.15)
    yield "union", geom.union(geom.Sphere([0, 0, 0], 1), geom.Box([1, 0, 0], [1, 1, 1]))


BASES = dict(_bases())


def _pose(seed):
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3) * 3


def _queries(shape, seed, n=400):
    """Points around the shape's (finite part of the) bounds and segments through them."""
    rng = np.random.default_rng(seed)
    lower, upper = shape.bounds()
    # an unbounded side (a heightfield's walls go down without end): 3 past the other side
    lower, upper = (
        np.where(np.isfinite(lower), lower, np.where(np.isfinite(upper), upper - 3, -3)),
        np.where(np.isfinite(upper), upper, np.where(np.isfinite(lower), lower + 3, 3)),
    )
    points = rng.uniform(lower - 0.5, upper + 0.5, size=(n, 3))
    ends = points + rng.normal(size=(n, 3)) * 1.5
    return points, ends


@pytest.mark.parametrize("name", list(BASES))
def test_every_query_is_the_base_query_of_the_mapped_points(name):
    base = BASES[name]
    rotation, translation = _pose(1)
    posed = base.posed(rotation, translation)
    world, world_ends = _queries(posed, 2)
    local, local_ends = posed.to_local(world), posed.to_local(world_ends)
    # the mapping itself, independently (to rounding) and back
    np.testing.assert_allclose(local, (world - translation) @ rotation, atol=1e-13, rtol=0)
    np.testing.assert_allclose(posed.to_world(local), world, atol=1e-13, rtol=0)

    np.testing.assert_array_equal(posed.contains(world), base.contains(local))
    np.testing.assert_array_equal(posed.signed_distance(world), base.signed_distance(local))
    got, want = posed.closest_point(world), base.closest_point(local)
    np.testing.assert_array_equal(got.distance, want.distance)
    np.testing.assert_array_equal(got.index, want.index)
    np.testing.assert_array_equal(got.point, posed.to_world(want.point))
    normal = posed.normal(world)
    np.testing.assert_allclose(normal, base.normal(local) @ rotation.T, atol=1e-15, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-14)

    got, want = posed.intersect_segments(world, world_ends), base.intersect_segments(local,
                                                                                     local_ends)
    np.testing.assert_array_equal(got.hit, want.hit)
    np.testing.assert_array_equal(got.t, want.t)
    np.testing.assert_array_equal(got.index, want.index)
    assert want.hit.any() and not want.hit.all(), "the segments should hit and miss"
    h = got.hit
    np.testing.assert_array_equal(got.point[h], world[h] + got.t[h, None] * (world_ends[h]
                                                                             - world[h]))
    np.testing.assert_allclose(got.normal[h], want.normal[h] @ rotation.T, atol=1e-15, rtol=0)
    assert np.isnan(got.point[~h]).all() and np.isnan(got.normal[~h]).all()

    # single points keep the scalar shapes
    assert posed.contains(world[0]) == base.contains(local[0])
    assert posed.closest_point(world[0]).point.shape == (3,)
    assert posed.intersect_segments(world[0], world_ends[0]).t == want.t[0]


def _moved(name, rotation, translation):
    """The base rebuilt from moved geometry (where the library can)."""
    def move(x):
        return np.asarray(x, float) @ rotation.T + translation

    if name == "plane":
        return geom.Plane(move([0, 0, 0.5]), np.array([0, 1, 1.0]) @ rotation.T)
    if name == "sphere":
        return geom.Sphere(move([0.2, 0, 0]), 1.3)
    if name == "box":
        base = BASES["box"]
        return geom.Box(move(base.center), base.half_extents, rotation @ base.rotation)
    if name in ("cylinder", "capsule"):
        kind = geom.Cylinder if name == "cylinder" else geom.Capsule
        return kind(move([0, 0, -1]), move([0, 0.5, 1]), 0.7)
    v, f = _icosphere()
    if name == "mesh":
        return geom.TriangleMesh(move(v), f)
    return geom.TriangleMesh(move(v), f[: len(f) // 2])


@pytest.mark.parametrize("name", ["plane", "sphere", "box", "cylinder", "capsule", "mesh",
                                  "open mesh"])
@pytest.mark.parametrize("seed", [3, 4, 5])
def test_agrees_with_a_shape_of_moved_geometry(name, seed):
    rotation, translation = _pose(seed)
    posed = BASES[name].posed(rotation, translation)
    moved = _moved(name, rotation, translation)
    world, ends = _queries(moved, seed + 10, n=600)
    tol = 1e-12
    d_posed, d_moved = posed.signed_distance(world), moved.signed_distance(world)
    np.testing.assert_allclose(d_posed, d_moved, atol=tol, rtol=0)
    clear = np.abs(d_moved) > 1e-9  # generic points: decided alike
    np.testing.assert_array_equal(posed.contains(world)[clear], moved.contains(world)[clear])
    a, b = posed.closest_point(world), moved.closest_point(world)
    np.testing.assert_allclose(a.point, b.point, atol=1e-11, rtol=0)
    if isinstance(moved, geom.TriangleMesh):
        # the face reported by the posed mesh is (to rounding) a nearest face of the moved
        # one: indices may differ only where faces tie (a closest point on a shared edge)
        mine = geom.triangle.closest_points(world, moved.vertices[moved.faces[a.index]])
        np.testing.assert_allclose(mine.distance, b.distance, atol=1e-12, rtol=0)
        assert np.mean(a.index == b.index) > 0.5
    else:
        np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_allclose(posed.normal(world)[clear], moved.normal(world)[clear],
                               atol=1e-9, rtol=0)
    a, b = posed.intersect_segments(world, ends), moved.intersect_segments(world, ends)
    np.testing.assert_array_equal(a.hit, b.hit)
    np.testing.assert_allclose(a.t[a.hit], b.t[b.hit], atol=1e-11, rtol=0)
    np.testing.assert_allclose(a.point[a.hit], b.point[b.hit], atol=1e-10, rtol=0)
    np.testing.assert_allclose(a.normal[a.hit], b.normal[b.hit], atol=1e-9, rtol=0)
    np.testing.assert_array_equal(a.index, b.index)


@pytest.mark.parametrize("name", list(BASES))
def test_bounds_contain_the_moved_shape(name):
    base = BASES[name]
    rotation, translation = _pose(6)
    posed = base.posed(rotation, translation)
    lower, upper = posed.bounds()
    assert np.all(lower <= upper)
    b_lo, b_hi = base.bounds()
    if np.all(np.isfinite([b_lo, b_hi])):
        corners = np.array([[(b_lo, b_hi)[(k >> a) & 1][a] for a in range(3)] for k in range(8)])
        moved = corners @ rotation.T + translation
        assert np.all(lower <= moved.min(axis=0)) and np.all(moved.max(axis=0) <= upper)
        scale = 1.0 + np.abs(moved).max()
        np.testing.assert_allclose(lower, moved.min(axis=0), atol=1e-13 * scale, rtol=0)
        np.testing.assert_allclose(upper, moved.max(axis=0), atol=1e-13 * scale, rtol=0)
    # surface points in the world lie in the bounds
    world, _ = _queries(posed, 7)
    q = posed.closest_point(world).point
    assert np.all((lower <= q) & (q <= upper))


def test_bounds_of_infinite_shapes():
    plane = geom.Plane([0, 0, 0], [0, 0, 1])  # bounds: z <= 0 only
    quarter = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # local z -> world -y
    lower, upper = plane.posed(quarter, [1, 2, 3]).bounds()
    assert lower[0] == lower[2] == -np.inf and np.all(upper == np.inf)
    assert 2.0 - 1e-14 < lower[1] <= 2.0  # the bound y >= 2, padded by a few ulps
    generic = plane.posed(*_pose(8)).bounds()
    assert np.all(np.isinf(generic)) and not np.isnan(generic).any()


def test_identity_pose_is_the_shape():
    base = BASES["mesh"]
    world, ends = _queries(base, 9)
    for posed in (base.posed(), base.posed(np.eye(3), np.zeros(3)), base.posed(np.eye(4))):
        np.testing.assert_array_equal(posed.signed_distance(world), base.signed_distance(world))
        for a, b in zip(posed.closest_point(world), base.closest_point(world), strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(posed.normal(world), base.normal(world))
        for a, b in zip(posed.intersect_segments(world, ends), base.intersect_segments(world, ends),
                        strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(posed.bounds(), base.bounds())


def test_composition_is_one_pose_of_the_base():
    base = BASES["box"]
    (r1, t1), (r2, t2) = _pose(10), _pose(11)
    twice = base.posed(r1, t1).posed(r2, t2)
    assert type(twice) is geom.Posed and twice.base is base
    np.testing.assert_allclose(twice.rotation, r2 @ r1, atol=1e-15)
    np.testing.assert_allclose(twice.translation, r2 @ t1 + t2, atol=1e-14)
    world, ends = _queries(twice, 12)
    once = base.posed(r2 @ r1, r2 @ t1 + t2)
    np.testing.assert_allclose(twice.signed_distance(world), once.signed_distance(world),
                               atol=1e-13)
    # and equal to posing the posed shape by hand
    two_steps = base.posed(r1, t1)
    inner = (world - t2) @ r2
    np.testing.assert_allclose(twice.signed_distance(world), two_steps.signed_distance(inner),
                               atol=1e-13)
    # undoing a pose
    back = base.posed(r1, t1).posed(r1.T, -r1.T @ t1)
    np.testing.assert_allclose(back.rotation, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(back.translation, 0.0, atol=1e-14)


def test_four_by_four_matrix_is_the_same_pose():
    rotation, translation = _pose(13)
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation, translation
    a, b = BASES["sphere"].posed(matrix), BASES["sphere"].posed(rotation, translation)
    np.testing.assert_array_equal(a.rotation, b.rotation)
    np.testing.assert_array_equal(a.translation, b.translation)
    np.testing.assert_array_equal(a.matrix, matrix)


def test_pose_shares_the_base_arrays():
    base = BASES["mesh"]
    posed = base.posed(*_pose(14))
    assert posed.base is base and posed.posed(*_pose(15)).base is base
    assert len(vars(posed)) <= 4  # a base, a rotation, a translation, a flag: nothing else


@pytest.mark.parametrize("bad, message", [
    (np.diag([1.0, 1.0, -1.0]), "determinant"),
    (np.diag([1.0, 1.0, 1.0 + 1e-8]), "orthonormal"),
    (np.full((3, 3), np.nan), "finite"),
    (np.eye(2), "shape"),
    (np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]), "last row"),
    (np.diag([1.0, -1.0, 1.0, 1.0]), "determinant"),
])
def test_bad_rotation_raises(bad, message):
    with pytest.raises(ValueError, match="rotation") as error:
        BASES["sphere"].posed(bad)
    assert message in str(error.value)


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [0, np.inf, 0], [1, 2], "abc"])
def test_bad_translation_raises(bad):
    with pytest.raises(ValueError, match="translation"):
        BASES["sphere"].posed(np.eye(3), bad)
    with pytest.raises(ValueError, match="translation"):
        BASES["sphere"].posed(np.eye(4), [0, 0, 0])


def test_nearly_orthonormal_rotation_is_cleaned():
    rotation, _ = _pose(15)
    noisy = rotation + 1e-11 * np.random.default_rng(0).normal(size=(3, 3))
    posed = BASES["sphere"].posed(noisy)
    np.testing.assert_allclose(posed.rotation.T @ posed.rotation, np.eye(3), atol=4 * EPS)
    np.testing.assert_allclose(posed.rotation, rotation, atol=1e-10)


def test_pose_is_read_only_and_owned():
    rotation, translation = _pose(16)
    posed = BASES["sphere"].posed(rotation, translation)
    rotation[:] = 0.0
    translation[:] = 0.0
    assert np.all(posed.translation != 0.0) and np.any(posed.rotation != 0.0)
    with pytest.raises(ValueError):
        posed.rotation[0, 0] = 1.0
    with pytest.raises(ValueError):
        posed.translation += 1.0
    with pytest.raises(AttributeError):
        posed.rotation = np.eye(3)
    with pytest.raises(AttributeError):
        posed.base = BASES["box"]


def test_pickle_holds_base_and_pose():
    base = BASES["mesh"]
    posed = base.posed(*_pose(17))
    data = pickle.dumps(posed, protocol=pickle.HIGHEST_PROTOCOL)
    assert len(data) < len(pickle.dumps(base, protocol=pickle.HIGHEST_PROTOCOL)) + 1000
    copy = pickle.loads(data)
    world, ends = _queries(posed, 18)
    np.testing.assert_array_equal(copy.signed_distance(world), posed.signed_distance(world))
    for a, b in zip(copy.intersect_segments(world, ends), posed.intersect_segments(world, ends),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    assert not copy.rotation.flags.writeable and not copy.translation.flags.writeable
