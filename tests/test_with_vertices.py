"""``TriangleMesh.with_vertices``: a refitted tree answers bit for bit like a fresh build."""

import pickle

import numpy as np
import pytest

import geom


def _sphere(subdivisions=3):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.intp)


def _grid(n=12):
    """An open, flat-ish grid surface of axis-aligned edges (many exact ties)."""
    i, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    vertices = np.stack([i.ravel(), np.zeros(n * n), k.ravel()], axis=1).astype(float)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                            np.stack([a, d, c], -1).reshape(-1, 3)])
    return vertices, faces


def _deformations(vertices, seed):
    """Deformations far from the original, so that the refitted tree is a poor fit."""
    rng = np.random.default_rng(seed)
    x, y, z = vertices.T
    angle = 2.0 * y
    twist = np.stack([x * np.cos(angle) - z * np.sin(angle), y,
                      x * np.sin(angle) + z * np.cos(angle)], axis=1)
    yield "twist", twist * [1.0, 3.0, 0.5]
    yield "noise", vertices + rng.normal(scale=0.05, size=vertices.shape)
    yield "mirror", vertices * [-1.0, 1.0, 1.0] + [5.0, 0.0, 0.0]  # orientation flips
    # big moves and collapses: half the vertices pulled onto one point, a random shuffle
    pulled = vertices.copy()
    pulled[rng.random(len(vertices)) < 0.5] = [0.3, 0.3, 0.3]
    yield "collapse", pulled
    yield "shuffle", vertices[rng.permutation(len(vertices))] * 2.0


def _queries(mesh, seed, n=3000):
    """Random points and segments plus the hard ones: on vertices, edges and faces (exact
    ties between faces), just off the surface, and segments through vertices and edges."""
    rng = np.random.default_rng(seed)
    lower, upper = mesh.bounds()
    size = upper - lower
    v, f = mesh.vertices, mesh.faces
    pick = rng.integers(0, len(f), size=n // 6)
    tri = v[f[pick]]
    edge_mid = 0.5 * (tri[:, 0] + tri[:, 1])
    bary = rng.dirichlet([1, 1, 1], size=len(pick))
    face_points = np.einsum("nk,nkd->nd", bary, tri)
    points = np.concatenate([
        rng.uniform(lower - 0.3 * size, upper + 0.3 * size, size=(n // 2, 3)),
        v[rng.integers(0, len(v), size=n // 6)],
        edge_mid,
        face_points + rng.normal(scale=1e-9, size=face_points.shape),
    ])
    direction = rng.normal(size=points.shape) * size.max()
    starts = np.concatenate([points - 0.5 * direction, rng.uniform(lower, upper, (n // 3, 3))])
    ends = np.concatenate([points + 0.5 * direction, rng.uniform(lower, upper, (n // 3, 3))])
    return points, starts, ends


def _assert_same_answers(a, b, points, starts, ends):
    np.testing.assert_array_equal(a.contains(points), b.contains(points))
    np.testing.assert_array_equal(a.signed_distance(points), b.signed_distance(points))
    for x, y in zip(a.closest_point(points), b.closest_point(points), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.normal(points), b.normal(points))
    hits_a, hits_b = a.intersect_segments(starts, ends), b.intersect_segments(starts, ends)
    for x, y in zip(hits_a, hits_b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert hits_a.hit.any() and not hits_a.hit.all()


@pytest.mark.parametrize("segments_first", [False, True])
@pytest.mark.parametrize("kind", ["closed", "open", "grid"])
def test_bit_identical_to_a_fresh_build(kind, segments_first):
    if kind == "grid":
        vertices, faces = _grid()
    else:
        vertices, faces = _sphere()
        if kind == "open":
            faces = faces[: 3 * len(faces) // 4]
    original = geom.TriangleMesh(vertices, faces)
    if segments_first:  # the eight-wide segment tree exists and is refitted too
        original.intersect_segments([0, 0, -5.0], [0, 0, 5.0])
        assert hasattr(original, "wide_tree")
    differs = []
    for k, (_, moved) in enumerate(_deformations(vertices, seed=len(kind))):
        refitted = original.with_vertices(moved)
        fresh = geom.TriangleMesh(moved, faces)
        assert refitted.is_closed == fresh.is_closed == (kind == "closed")
        assert refitted.orientation == fresh.orientation
        assert hasattr(refitted, "wide_tree") == segments_first
        # (the refitted tree is another tree than the fresh one: checked below)
        differs.append(not np.array_equal(refitted.face_tree.order, fresh.face_tree.order))
        assert refitted.face_tree.order is original.face_tree.order
        _assert_same_answers(refitted, fresh, *_queries(fresh, seed=k))
        for attribute in ("face_normals", "vertex_normals", "edge_normals",
                          "fallback_normals", "repeated_index"):
            np.testing.assert_array_equal(getattr(refitted, attribute),
                                          getattr(fresh, attribute))
        np.testing.assert_array_equal(refitted.bounds(), fresh.bounds())
    assert sum(differs) >= 3, differs
    if kind == "closed":
        assert geom.TriangleMesh(vertices * [-1, 1, 1], faces).orientation == -1


def test_refitted_boxes_hold_their_faces():
    vertices, faces = _sphere(2)
    moved = vertices * [2.0, 0.5, 1.0] + np.random.default_rng(0).normal(0, 0.1, vertices.shape)
    mesh = geom.TriangleMesh(vertices, faces)
    mesh.intersect_segments([0, 0, -5.0], [0, 0, 5.0])
    tree = mesh.with_vertices(moved).tree
    corners = moved[faces]
    np.testing.assert_array_equal(tree.lower, corners.min(axis=1))
    np.testing.assert_array_equal(tree.upper, corners.max(axis=1))
    for node in range(tree.n_nodes):  # exact unions of the faces below (no padding)
        items = tree.order[tree.node_start[node]:tree.node_start[node] + tree.node_count[node]]
        np.testing.assert_array_equal(tree.node_lower[node], tree.lower[items].min(axis=0))
        np.testing.assert_array_equal(tree.node_upper[node], tree.upper[items].max(axis=0))
    # the wide tree: each item lane holds its face's box rounded outward to float32
    refitted = mesh.with_vertices(moved)
    lanes = refitted.wide_tree.children[:, 6]
    node, lane = np.nonzero(lanes < 0)
    face = refitted.wide_tree.order[-1 - lanes[node, lane]]
    low = refitted.wide_tree.nodes[node, :3, lane]
    high = refitted.wide_tree.nodes[node, 3:6, lane]
    assert np.all(low <= tree.lower[face]) and np.all(high >= tree.upper[face])
    np.testing.assert_allclose(low, tree.lower[face], rtol=2.0**-22, atol=1e-30)
    np.testing.assert_allclose(high, tree.upper[face], rtol=2.0**-22, atol=1e-30)


def test_ties_go_to_the_smallest_face_index():
    vertices, faces = _grid(6)
    mesh = geom.TriangleMesh(vertices, faces)
    bent = mesh.with_vertices(vertices + [0.0, 0.0, 0.0])
    for m in (mesh, bent):
        # a query on a vertex is at distance 0 from every face around it
        got = m.closest_point(vertices)
        want = [np.min(np.nonzero((faces == i).any(axis=1))[0]) for i in range(len(vertices))]
        np.testing.assert_array_equal(got.index, want)
        np.testing.assert_array_equal(got.distance, 0.0)
        np.testing.assert_array_equal(got.point, vertices)
        # a vertical segment through an interior vertex meets all its faces at t = 1/2
        hits = m.intersect_segments(vertices + [0, 1, 0], vertices - [0, 1, 0])
        assert hits.hit.all()
        np.testing.assert_array_equal(hits.t, 0.5)
        np.testing.assert_array_equal(hits.index, want)


def test_chained_refits_and_rebuild():
    vertices, faces = _sphere(2)
    mesh = geom.TriangleMesh(vertices, faces)
    rng = np.random.default_rng(3)
    current, positions = mesh, vertices
    for _ in range(3):
        positions = positions + rng.normal(scale=0.2, size=vertices.shape)
        current = current.with_vertices(positions)
    fresh = geom.TriangleMesh(positions, faces)
    _assert_same_answers(current, fresh, *_queries(fresh, seed=4, n=1200))
    rebuilt = current.rebuild()
    assert rebuilt.face_tree.order is not current.face_tree.order
    np.testing.assert_array_equal(rebuilt.face_tree.order, fresh.face_tree.order)
    _assert_same_answers(rebuilt, fresh, *_queries(fresh, seed=5, n=1200))
    copy = pickle.loads(pickle.dumps(current))
    _assert_same_answers(copy, fresh, *_queries(fresh, seed=6, n=600))


def test_original_unchanged_and_arrays_shared_or_owned():
    vertices, faces = _sphere(1)
    mesh = geom.TriangleMesh(vertices, faces)
    points, starts, ends = _queries(mesh, seed=7, n=600)
    before = (mesh.signed_distance(points), mesh.intersect_segments(starts, ends).t)
    moved = vertices * 1.5
    kept = moved.copy()
    refitted = mesh.with_vertices(moved)
    np.testing.assert_array_equal(mesh.signed_distance(points), before[0])
    np.testing.assert_array_equal(mesh.intersect_segments(starts, ends).t, before[1])
    assert refitted.faces is mesh.faces and refitted.edge_id is mesh.edge_id
    assert not np.shares_memory(refitted.vertices, moved)
    moved[:] = 0.0  # the caller's array is its own: the mesh keeps its copy
    assert moved.flags.writeable
    np.testing.assert_array_equal(refitted.vertices, kept)
    for name, value in vars(refitted).items():
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name


def test_normals_are_computed_on_first_use():
    vertices, faces = _sphere(1)
    mesh = geom.TriangleMesh(vertices, faces)
    mirrored = vertices * [-1.0, 1.0, 1.0]
    refitted = mesh.with_vertices(mirrored)
    assert "face_normals" not in vars(refitted) and refitted.normals_pending
    copy = pickle.loads(pickle.dumps(refitted))  # pending travels too
    fresh = geom.TriangleMesh(mirrored, faces)
    assert refitted.orientation == fresh.orientation == -1
    assert not refitted.normals_pending and not refitted.face_normals.flags.writeable
    for name in ("face_normals", "vertex_normals", "edge_normals", "fallback_normals"):
        np.testing.assert_array_equal(getattr(refitted, name), getattr(fresh, name))
        np.testing.assert_array_equal(getattr(copy, name), getattr(fresh, name))
    with pytest.raises(AttributeError):
        refitted.no_such_attribute  # noqa: B018


@pytest.mark.parametrize("bad, message", [
    (np.zeros((5, 3)), "shape"),
    (np.zeros((42, 2)), "shape"),
    (np.zeros(126), "shape"),
    (np.full((42, 3), np.nan), "finite"),
    (np.full((42, 3), np.inf), "finite"),
    ("abc", ""),
])
def test_bad_vertices_raise(bad, message):
    vertices, faces = _sphere(1)
    assert len(vertices) == 42
    mesh = geom.TriangleMesh(vertices, faces)
    with pytest.raises(ValueError, match="new_vertices") as error:
        mesh.with_vertices(bad)
    assert message in str(error.value)
