"""TriangleMesh: exact inside tests, closest points, normals and segment hits.

Oracles: closed forms on integer-grid meshes, exact rationals (geom.testing.oracles), brute
force over every triangle by a different algorithm (geom.testing.oracles), winding-number
parity. Test meshes from geom.testing.meshes.
Peers (trimesh, python-fcl, libigl) are in tests/crosscheck/test_mesh_peers.py.
"""

import pickle
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom.mesh import TriangleMesh
from geom.testing import oracles as ref
from geom.testing.meshes import cone, grid_cube, manifold_solid, random_rotation

# closed: every edge on an even number of faces (the last three have edges on four: a
# double-sided chair, two solids sharing an edge, a tetrahedron in a cube's corner)
CLOSED = ["unit_cube.STL", "unit_sphere.STL", "featuretype.STL", "fandisk.obj", "torus.STL",
          "capsule.obj", "origin_inside.STL", "tet.ply", "large_block.STL", "chair_model.obj",
          "shared.STL", "two_objects.obj"]
OPEN = ["soup.stl", "bunny.ply"]


@pytest.fixture(scope="module")
def fixtures_module():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent / "fixtures"


@pytest.fixture(scope="module")
def meshes(fixtures_module):
    return {name: TriangleMesh.load(fixtures_module / name) for name in CLOSED + OPEN}


# ---------------------------------------------------------------------------------------
# construction and validation


@pytest.mark.parametrize(
    "vertices, faces, message",
    [
        (np.zeros((3, 3)), [[0, 1, 3]], "out of range"),
        (np.zeros((3, 3)), [[0, -1, 2]], "negative"),
        (np.zeros((4, 3)), [[0, 1, 2, 3]], "faces"),
        (np.zeros((3, 3)), [[0, 1.5, 2]], "faces"),
        (np.zeros((3, 3)), np.zeros((0, 3), int), "empty"),
        ([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]], [[0, 1, 2]], "vertices"),
        ([[0, 0, 0], [1, np.inf, 0], [0, 1, 0]], [[0, 1, 2]], "vertices"),
        (np.zeros((3, 2)), [[0, 1, 2]], "vertices"),
        ("abc", [[0, 1, 2]], "vertices"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(vertices, faces, message):
    with pytest.raises(ValueError, match=message):
        TriangleMesh(vertices, faces)


def test_is_closed_on_fixtures(meshes):
    for name in CLOSED:
        assert meshes[name].is_closed, name
    for name in OPEN:
        assert not meshes[name].is_closed, name


def test_is_closed_needs_an_even_number_of_faces_per_edge():
    v, f = grid_cube()
    assert TriangleMesh(v, f).is_closed
    assert not TriangleMesh(v, f[1:]).is_closed  # a hole
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    # inconsistent orientation: still closed (parity needs no orientation), and repaired
    mesh = TriangleMesh(v, flipped)
    assert mesh.is_closed and not mesh.is_consistently_oriented
    assert mesh.face_orientation[0] == -1 and np.all(mesh.face_orientation[1:] == 1)
    assert not TriangleMesh(v, np.vstack([f, f[:1]])).is_closed  # an edge on three faces
    # a face with a repeated vertex index is left out of the count
    assert TriangleMesh(v, np.vstack([f, [[0, 0, 1]]])).is_closed


def test_inside_out_closed_mesh_reports_outward_normals():
    v, f = grid_cube()
    outward = TriangleMesh(v, f)
    inverted = TriangleMesh(v, f[:, ::-1])
    assert outward.orientation == 1 and inverted.orientation == -1
    np.testing.assert_array_equal(outward.face_normals, inverted.face_normals)
    p = np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0], [1.0, 0.5, 0.25]])
    np.testing.assert_array_equal(outward.contains(p), inverted.contains(p))
    np.testing.assert_array_equal(outward.normal(p), inverted.normal(p))


def test_load_merges_coincident_vertices(fixtures_module):
    mesh = TriangleMesh.load(fixtures_module / "unit_cube.STL")
    assert mesh.vertices.shape == (8, 3) and mesh.faces.shape == (12, 3)
    # featuretype.STL writes -2.7e-16 for some zeros: closed only with the default tolerance
    assert TriangleMesh.load(fixtures_module / "featuretype.STL").is_closed
    assert not TriangleMesh.load(fixtures_module / "featuretype.STL", merge_tolerance=0).is_closed
    unmerged = TriangleMesh.load(fixtures_module / "unit_cube.STL", merge_vertices=False)
    assert unmerged.vertices.shape == (36, 3) and not unmerged.is_closed
    import trimesh

    box = trimesh.creation.box()
    from_tm = TriangleMesh.from_trimesh(box)
    assert from_tm.is_closed and from_tm.faces.shape == (12, 3)
    assert geom.TriangleMesh is TriangleMesh


def test_pickle_keeps_plain_attributes_and_answers(meshes):
    mesh = meshes["fandisk.obj"]
    for record in vars(mesh).values():  # the trees are records (NamedTuples) of arrays
        for value in record if isinstance(record, tuple) else (record,):
            assert isinstance(value, (np.ndarray, int, float, bool)), value
    copy = pickle.loads(pickle.dumps(mesh))
    p = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    np.testing.assert_array_equal(mesh.signed_distance(p), copy.signed_distance(p))


def test_bounds_and_empty_and_single_queries(meshes):
    mesh = meshes["unit_cube.STL"]
    np.testing.assert_array_equal(mesh.bounds(), [[-0.5] * 3, [0.5] * 3])
    assert mesh.contains(np.zeros((0, 3))).shape == (0,)
    assert mesh.contains([0.0, 0.0, 0.0]) is np.True_ or mesh.contains([0.0, 0.0, 0.0]) == True  # noqa: E712
    assert mesh.signed_distance([0.0, 0.0, 0.0]) == -0.5
    cp = mesh.closest_point([2.0, 0.0, 0.0])
    np.testing.assert_array_equal(cp.point, [0.5, 0.0, 0.0])
    assert cp.distance == 1.5 and 0 <= cp.index < 12
    hits = mesh.intersect_segments([2.0, 0.0, 0.0], [-2.0, 0.0, 0.0])
    assert hits.hit and hits.t == 0.375
    np.testing.assert_array_equal(hits.normal, [1.0, 0.0, 0.0])


# ---------------------------------------------------------------------------------------
# exact constructions: the integer-grid cube


def test_grid_cube_contains_every_grid_point_exactly():
    v, f = grid_cube(2)
    mesh = TriangleMesh(v, f)
    g = np.arange(-1, 6) * 0.5
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    expected = np.all((p > 0) & (p < 2), axis=1)
    np.testing.assert_array_equal(mesh.contains(p), expected)
    on_surface = np.all((p >= 0) & (p <= 2), axis=1) & ~expected
    sd = mesh.signed_distance(p)
    assert np.all(sd[on_surface] == 0.0)
    assert np.all(sd[expected] < 0) and np.all(sd[~expected & ~on_surface] > 0)


def test_grid_cube_segments_along_grid_lines_through_vertices_and_edges():
    v, f = grid_cube(2)
    mesh = TriangleMesh(v, f)
    starts, ends, t_expected, points = [], [], [], []
    for axis in range(3):
        for a in (0, 1, 2):  # lines through face vertices, face edges and cube edges/corners
            for b in (0, 1, 2):
                for direction in (1, -1):
                    s = np.zeros(3)
                    u, w = (axis + 1) % 3, (axis + 2) % 3
                    s[u], s[w] = a, b
                    e = s.copy()
                    s[axis], e[axis] = (-2.0, 6.0) if direction == 1 else (4.0, -4.0)
                    starts.append(s)
                    ends.append(e)
                    t_expected.append(0.25)
                    hit = s.copy()
                    hit[axis] = 0.0 if direction == 1 else 2.0
                    points.append(hit)
    starts, ends = np.array(starts), np.array(ends)
    hits = mesh.intersect_segments(starts, ends)
    assert hits.hit.all()
    np.testing.assert_array_equal(hits.t, t_expected)
    np.testing.assert_array_equal(hits.point, points)
    assert np.all(np.isfinite(hits.normal))
    np.testing.assert_allclose(np.linalg.norm(hits.normal, axis=1), 1.0)
    # the reported face contains the hit point (exact rational check)
    for i in range(len(starts)):
        tri = v[f[hits.index[i]]]
        t = ref.segment_triangle_exact(starts[i], ends[i], *tri)
        assert t == Fraction(1, 4)
    # diagonals through the corners
    s = np.array([[-1.0, -1.0, -1.0], [3.0, 3.0, 3.0], [-1.0, 3.0, -1.0]])
    e = np.array([[3.0, 3.0, 3.0], [-1.0, -1.0, -1.0], [3.0, -1.0, 3.0]])
    hits = mesh.intersect_segments(s, e)
    assert hits.hit.all()
    np.testing.assert_array_equal(hits.t, [0.25, 0.25, 0.25])
    np.testing.assert_array_equal(hits.point, [[0, 0, 0], [2, 2, 2], [0, 2, 0]])


def test_segments_that_start_or_end_on_the_surface():
    v, f = grid_cube(2)
    mesh = TriangleMesh(v, f)
    s = np.array([[0.0, 1.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.5, 0.5], [0.5, 0.5, 2.0],
                  [1.0, 1.0, 1.0]])
    e = np.array([[-1.0, 1.0, 1.0], [-1.0, -1.0, -1.0], [0.0, 0.5, 0.5], [0.5, 0.5, 3.0],
                  [1.0, 1.0, 2.0]])
    hits = mesh.intersect_segments(s, e)
    assert hits.hit.all()
    np.testing.assert_array_equal(hits.t, [0.0, 0.0, 1.0, 0.0, 1.0])
    np.testing.assert_array_equal(hits.point[[0, 1, 3]], s[[0, 1, 3]])
    np.testing.assert_array_equal(hits.point[[2, 4]], e[[2, 4]])
    # sliding within a face's plane does not hit that face; it hits the edge it reaches
    hits = mesh.intersect_segments([[-1.0, 1.0, 0.0]], [[1.0, 1.0, 0.0]])
    assert hits.hit[0] and hits.t[0] == 0.5
    # a zero-length segment off the surface misses
    hits = mesh.intersect_segments([[3.0, 3.0, 3.0]], [[3.0, 3.0, 3.0]])
    assert not hits.hit[0] and hits.t[0] == np.inf and hits.index[0] == -1
    assert np.isnan(hits.point[0]).all()
    # one on the surface (face, edge, vertex) hits at t = 0, like every other shape
    on = np.array([[0.0, 0.5, 0.25], [2.0, 1.0, 2.0], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]])
    hits = mesh.intersect_segments(on, on)
    np.testing.assert_array_equal(hits.hit, [True, True, True, False])
    np.testing.assert_array_equal(hits.t[:3], 0.0)
    np.testing.assert_array_equal(hits.point[:3], on[:3])


def test_grid_cube_normals_and_pseudonormals():
    v, f = grid_cube(2)
    mesh = TriangleMesh(v, f)
    p = np.array([[0.0, 0.5, 0.5], [2.0, 1.0, 1.0], [0.0, 0.0, 1.0], [2.0, 2.0, 2.0],
                  [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    s3, s2 = 1 / np.sqrt(3), 1 / np.sqrt(2)
    expected = [[-1, 0, 0], [1, 0, 0], [-s2, -s2, 0], [s3, s3, s3], [-s3, -s3, -s3], [0, 0, -1]]
    np.testing.assert_allclose(mesh.normal(p), expected, atol=1e-15)
    # off the surface: the gradient of the signed distance
    q = np.array([[3.0, 1.0, 1.0], [1.0, 1.0, 0.25], [3.0, 3.0, 1.0], [-1.0, -1.0, -1.0]])
    expected = [[1, 0, 0], [0, 0, -1], [s2, s2, 0], [-s3, -s3, -s3]]
    np.testing.assert_allclose(mesh.normal(q), expected, atol=1e-15)


# ---------------------------------------------------------------------------------------
# cones: many faces on one apex


@pytest.mark.parametrize("k", [3, 4, 5, 7, 8, 12, 16, 31, 32])
def test_cone_apex_segments_and_parity(k):
    v, f = cone(k)
    mesh = TriangleMesh(v, f)
    assert mesh.is_closed
    z = np.linspace(0.05, 0.95, 19)
    axis_points = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    assert mesh.contains(axis_points).all()  # +x rays go exactly through a lateral edge
    assert not mesh.contains(v).any()  # vertices are on the surface
    assert not mesh.contains([[0.0, 0.0, 1.5], [0.0, 0.0, -0.5], [2.0, 0.0, 0.5]]).any()
    # segments through the apex from many directions: always a hit, at the apex
    rng = np.random.default_rng(k)
    d = rng.normal(size=(64, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.2
    d /= np.linalg.norm(d, axis=1)[:, None]
    apex = v[k]
    starts = apex + d
    ends = apex - 0.5 * d
    hits = mesh.intersect_segments(starts, ends)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.point, np.broadcast_to(apex, hits.point.shape), atol=1e-12)
    # a segment exactly through the apex, along the axis
    hits = mesh.intersect_segments([0.0, 0.0, 2.0], [0.0, 0.0, 0.0])
    assert hits.hit and hits.t == 0.5
    np.testing.assert_array_equal(hits.point, apex)
    np.testing.assert_allclose(mesh.normal(apex), [0, 0, 1], atol=1e-12)


# ---------------------------------------------------------------------------------------
# brute force over every triangle


@pytest.mark.parametrize("name", ["unit_cube.STL", "tet.ply", "fandisk.obj", "capsule.obj",
                                  "soup.stl", "bunny.ply", "chair_model.obj", "torus.STL"])
def test_closest_point_matches_brute_force(meshes, name):
    mesh = meshes[name]
    rng = np.random.default_rng(1)
    lo, hi = mesh.bounds()
    pad = 0.3 * (hi - lo)
    p = rng.uniform(lo - pad, hi + pad, (150, 3))
    cp = mesh.closest_point(p)
    q, d, face = ref.closest_point_mesh(p, mesh.vertices, mesh.faces)
    np.testing.assert_allclose(cp.distance, d, rtol=1e-12, atol=1e-14 * mesh.scale)
    np.testing.assert_allclose(cp.point, q, atol=1e-10 * mesh.scale)
    np.testing.assert_allclose(np.linalg.norm(cp.point - p, axis=1), cp.distance, rtol=1e-12)
    # the reported face is (one of) the nearest
    q_face = ref.closest_point_triangles(p, *(mesh.vertices[mesh.faces[cp.index, k]]
                                              for k in range(3)))
    np.testing.assert_allclose(np.linalg.norm(q_face - p, axis=1), d, rtol=1e-12,
                               atol=1e-14 * mesh.scale)


@pytest.mark.parametrize("name", ["unit_cube.STL", "tet.ply", "fandisk.obj", "torus.STL",
                                  "capsule.obj", "featuretype.STL", "origin_inside.STL",
                                  "unit_sphere.STL", "large_block.STL"])
def test_contains_matches_winding_parity_on_closed_fixtures(meshes, name):
    mesh = meshes[name]
    rng = np.random.default_rng(2)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (300, 3))
    expected = ref.contains_by_winding(p, mesh.vertices, mesh.faces)
    got = mesh.contains(p)
    np.testing.assert_array_equal(got, expected)
    sd = mesh.signed_distance(p)
    np.testing.assert_array_equal(sd < 0, got)
    np.testing.assert_array_equal(np.abs(sd), mesh.closest_point(p).distance)


def test_origin_inside_is_inside(meshes):
    # trimesh's test: the origin is coplanar with the nearest face yet inside
    mesh = meshes["origin_inside.STL"]
    assert mesh.contains([0.0, 0.0, 0.0])
    assert mesh.signed_distance([0.0, 0.0, 0.0]) < 0


@pytest.mark.parametrize("name", ["unit_cube.STL", "fandisk.obj", "capsule.obj", "soup.stl",
                                  "bunny.ply"])
def test_segments_match_brute_force(meshes, name):
    mesh = meshes[name]
    rng = np.random.default_rng(4)
    lo, hi = mesh.bounds()
    s = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), (120, 3))
    e = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), (120, 3))
    hits = mesh.intersect_segments(s, e)
    hit, t, face = ref.segment_hits_float(s, e, mesh.vertices, mesh.faces)
    # generic segments: Moller-Trumbore agrees except within rounding of an edge
    assert np.mean(hits.hit == hit) > 0.97
    both = hits.hit & hit
    np.testing.assert_allclose(hits.t[both], t[both], atol=1e-9)
    # exact rational check of every reported hit and of the first few misses
    for i in np.flatnonzero(hits.hit)[:25]:
        t_exact = ref.segment_triangle_exact(s[i], e[i], *mesh.vertices[mesh.faces[hits.index[i]]])
        assert t_exact is not None and abs(float(t_exact) - hits.t[i]) <= 1e-12
    if mesh.n_faces <= 6000:
        for i in np.flatnonzero(~hits.hit)[:2]:
            assert ref.first_hit_exact(s[i], e[i], mesh.vertices, mesh.faces)[0] is None
    np.testing.assert_allclose(hits.point[hits.hit], s[hits.hit] + hits.t[hits.hit, None]
                               * (e[hits.hit] - s[hits.hit]))
    assert np.all(np.isnan(hits.point[~hits.hit])) and np.all(hits.index[~hits.hit] == -1)


# ---------------------------------------------------------------------------------------
# degenerate faces and points near the surface


def test_zero_area_faces_count_as_segments_and_points_never_nan():
    # a triangle, a collinear sliver, a point-triangle, a repeated-index face
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 2], [0, 0, 3],
                  [2, 2, 2]], dtype=float)
    f = np.array([[0, 1, 2], [3, 4, 5], [6, 6, 6], [3, 3, 4]])
    mesh = TriangleMesh(v, f)
    p = np.array([[0.5, 0.0, 2.5], [2.0, 2.0, 3.0], [0.0, 0.0, 2.5], [2.0, 2.0, 2.0],
                  [0.2, 0.2, 0.0]])
    cp = mesh.closest_point(p)
    np.testing.assert_allclose(cp.distance, [0.5, 1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(cp.point[1], [2.0, 2.0, 2.0])
    for method in ("signed_distance", "normal"):
        assert np.all(np.isfinite(getattr(mesh, method)(p)))
    n = mesh.normal(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    hits = mesh.intersect_segments(p + [0.1, 0.1, 0.1], p - [0.1, 0.1, 0.1])
    assert np.all(np.isfinite(hits.normal[hits.hit]))


def test_capsule_with_zero_area_faces(meshes):
    mesh = meshes["capsule.obj"]
    assert mesh.repeated_index.sum() == 200
    poles = np.array([[0.0, 0.0, 1.5], [0.0, 0.0, -1.5], [0.0, 0.0, 1.6], [0.0, 0.0, 1.4]])
    for method in ("signed_distance", "normal", "contains"):
        assert np.all(np.isfinite(np.asarray(getattr(mesh, method)(poles), dtype=float)))
    np.testing.assert_array_equal(mesh.contains(poles), [False, False, False, True])
    hits = mesh.intersect_segments([0.0, 0.0, 3.0], [0.0, 0.0, -3.0])
    assert hits.hit and abs(hits.point[2] - 1.5) < 1e-6


def test_points_1e9_from_the_surface(meshes):
    mesh = meshes["unit_sphere.STL"]
    tri = mesh.vertices[mesh.faces]
    centroid = tri.mean(axis=1)
    n = mesh.face_normals
    outside = centroid + 1e-9 * n
    inside = centroid - 1e-9 * n
    assert not mesh.contains(outside).any()
    assert mesh.contains(inside).all()
    np.testing.assert_allclose(mesh.signed_distance(outside), 1e-9, rtol=1e-5)
    np.testing.assert_allclose(mesh.signed_distance(inside), -1e-9, rtol=1e-5)
    np.testing.assert_allclose(mesh.normal(outside), n, atol=1e-6)
    np.testing.assert_allclose(mesh.normal(inside), n, atol=1e-6)
    # and 1e-9 along segments crossing the surface there
    hits = mesh.intersect_segments(outside, inside)
    assert hits.hit.all()
    np.testing.assert_array_equal(hits.index, np.arange(len(n)))


def test_normal_matches_finite_differences(meshes):
    mesh = meshes["fandisk.obj"]
    rng = np.random.default_rng(5)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.2, hi + 0.2, (200, 3))
    d = mesh.signed_distance(p)
    p, d = p[np.abs(d) > 0.01], d[np.abs(d) > 0.01]
    n = mesh.normal(p)
    h = 1e-6
    grad = np.stack([(mesh.signed_distance(p + h * e) - mesh.signed_distance(p - h * e)) / (2 * h)
                     for e in np.eye(3)], axis=1)
    # the distance is smooth except on the medial axis: nearly every point agrees
    good = np.linalg.norm(grad - n, axis=1) < 1e-4
    assert good.mean() > 0.95
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)


# ---------------------------------------------------------------------------------------
# random watertight CSG solids under random rigid motions


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_csg_solids_contains_and_segment_parity(seed):
    rng = np.random.default_rng(seed)
    v, f = manifold_solid(seed)
    rotation = random_rotation(rng)
    shift = rng.uniform(-5, 5, 3)
    v = v @ rotation.T + shift
    mesh = TriangleMesh(v, f)
    assert mesh.is_closed
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.2, hi + 0.2, (200, 3))
    inside = mesh.contains(p)
    np.testing.assert_array_equal(inside, ref.contains_by_winding(p, v, f))
    # rigid motion: the same answers as in the original frame
    original = TriangleMesh((v - shift) @ rotation, f)
    cp = mesh.closest_point(p)
    cp0 = original.closest_point((p - shift) @ rotation)
    np.testing.assert_allclose(cp.distance, cp0.distance, atol=1e-12)
    # segments with neither end on the surface: a change of side implies a hit
    s, e = p[:100], p[100:]
    hits = mesh.intersect_segments(s, e)
    changed = inside[:100] != inside[100:]
    assert np.all(hits.hit[changed])
    # segments starting exactly on the surface (at vertices): t = 0 hits, never inside
    on = v[f[:20, 0]]
    hits = mesh.intersect_segments(on, on + rng.normal(size=on.shape))
    assert hits.hit.all() and np.all(hits.t == 0.0)
    assert not mesh.contains(on).any()
    np.testing.assert_array_equal(mesh.closest_point(on).distance, 0.0)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(3, 32))
def test_cone_rigid_motion_parity(seed, k):
    rng = np.random.default_rng(seed)
    v, f = cone(k)
    rotation = random_rotation(rng)
    v = v @ rotation.T + rng.uniform(-2, 2, 3)
    mesh = TriangleMesh(v, f)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.2, hi + 0.2, (100, 3))
    inside = mesh.contains(p)
    np.testing.assert_array_equal(inside, ref.contains_by_winding(p, v, f))
    apex = v[k]
    # segments through the apex from inside to outside always hit
    hits = mesh.intersect_segments(p, 2 * apex - p)
    changed = inside != mesh.contains(2 * apex - p)
    assert np.all(hits.hit[changed])


# ---------------------------------------------------------------------------------------
# meshes that are not closed: generalized winding number


@pytest.mark.parametrize("name", ["soup.stl", "bunny.ply", "chair_model.obj", "shared.STL",
                                  "two_objects.obj"])
def test_open_meshes_winding_number_and_contains(meshes, name):
    mesh = meshes[name]
    rng = np.random.default_rng(6)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (200, 3))
    # the winding number of the faces as reported (face_orientation -1: reversed)
    oriented = np.where(mesh.face_orientation[:, None] < 0, mesh.faces[:, ::-1], mesh.faces)
    exact = ref.winding_numbers(p, mesh.vertices, oriented)
    np.testing.assert_allclose(mesh.winding_number(p, beta=None), exact, atol=1e-10)
    np.testing.assert_allclose(mesh.winding_number(p), exact, atol=0.02)
    if mesh.is_closed:  # edges on four faces: parity, the winding number's parity there
        decided = np.abs(exact - np.round(exact)) < 1e-6
        expected = np.round(exact) % 2 == 1
    else:
        decided = np.abs(exact - 0.5) > 1e-9
        expected = exact >= 0.5
    assert decided.mean() > 0.9
    np.testing.assert_array_equal(mesh.contains(p)[decided], expected[decided])
    sd = mesh.signed_distance(p)
    np.testing.assert_array_equal(sd < 0, mesh.contains(p))
    assert np.all(np.isfinite(mesh.normal(p)))
    hits = mesh.intersect_segments(p, p[::-1])
    assert np.all(np.isfinite(hits.normal[hits.hit]))


def test_winding_number_of_closed_meshes(meshes):
    mesh = meshes["fandisk.obj"]
    rng = np.random.default_rng(7)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo, hi, (200, 3))
    w = mesh.winding_number(p, beta=None)
    np.testing.assert_allclose(w, mesh.contains(p).astype(float), atol=1e-9)
    assert mesh.winding_number(p[0]).shape == ()
    with pytest.raises(ValueError, match="beta"):
        mesh.winding_number(p, beta=0.5)


def test_double_sided_chair_is_never_inside(meshes):
    # every face has an opposite twin: the winding number is 0 everywhere off the surface
    mesh = meshes["chair_model.obj"]
    p = np.random.default_rng(8).uniform(*mesh.bounds(), (300, 3))
    assert not mesh.contains(p).any()
    np.testing.assert_allclose(mesh.winding_number(p, beta=None), 0.0, atol=1e-9)


def test_hollow_shell_parity_and_outward_normals():
    import manifold3d as mf

    shell = (mf.Manifold.sphere(1.0, 48) - mf.Manifold.sphere(0.5, 32)).to_mesh()
    mesh = TriangleMesh(np.asarray(shell.vert_properties, dtype=np.float64)[:, :3],
                        np.asarray(shell.tri_verts, dtype=np.intp))
    assert mesh.is_closed
    directions = np.random.default_rng(9).normal(size=(50, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    for radius, inside in ((0.0, False), (0.25, False), (0.75, True), (1.5, False)):
        assert np.all(mesh.contains(radius * directions) == inside), radius
    # in the cavity the outward normal of the solid points toward the centre
    n = mesh.normal(0.3 * directions)
    assert np.all(np.einsum("ij,ij->i", n, directions) < -0.99)


def test_large_batches_in_spatial_order_give_the_same_answers(meshes, monkeypatch):
    # batches of >= 1024 rows are queried in Morton order and put back in the callers' order
    # (segments only on very large meshes: forced here)
    import geom.mesh

    monkeypatch.setattr(geom.mesh, "_SORT_SEGMENTS_FROM_FACES", 0)
    mesh = meshes["fandisk.obj"]
    rng = np.random.default_rng(10)
    lo, hi = mesh.bounds()
    p = rng.uniform(lo - 0.2, hi + 0.2, (3000, 3))
    e = p + rng.normal(size=p.shape)
    small = [slice(k, k + 500) for k in range(0, 3000, 500)]
    for method in ("contains", "signed_distance", "normal"):
        whole = getattr(mesh, method)(p)
        np.testing.assert_array_equal(whole, np.concatenate([getattr(mesh, method)(p[k])
                                                             for k in small]))
    cp = mesh.closest_point(p)
    for k in small:
        for a, b in zip(cp, mesh.closest_point(p[k]), strict=True):
            np.testing.assert_array_equal(a[k], b)
    hits = mesh.intersect_segments(p, e)
    for k in small:
        for a, b in zip(hits, mesh.intersect_segments(p[k], e[k]), strict=True):
            np.testing.assert_array_equal(a[k], b)
