"""TriangleMesh construction kernels (geom._kernels.mesh, construction section) against
plain NumPy references, and the lazily built winding data (pickling, no rebuild)."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geom._kernels import mesh as _k
from geom._kernels import winding as _winding
from geom.mesh import TriangleMesh


def _icosahedron():
    t = (1.0 + 5.0**0.5) / 2.0
    vertices = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1],
                         [-t, 0, 1]], dtype=float)
    faces = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                      [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                      [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                      [8, 6, 7], [9, 8, 1]], dtype=np.intp)
    return vertices, faces


def _unit_rows(x):
    length = np.linalg.norm(x, axis=1)
    out = np.zeros_like(x)
    ok = length > 0
    out[ok] = x[ok] / length[ok, None]
    return out


def _reference_edges(faces):
    tails = faces[:, [1, 2, 0]].reshape(-1)
    heads = faces[:, [2, 0, 1]].reshape(-1)
    key = np.minimum(tails, heads).astype(np.int64) * (faces.max() + 1) + np.maximum(tails, heads)
    return np.unique(key, return_inverse=True)[1].reshape(-1), tails, heads


def _random_faces(seed, n_vertices, n_faces):
    return np.random.default_rng(seed).integers(0, n_vertices, (n_faces, 3)).astype(np.intp)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(1, 60),
       n_faces=st.integers(1, 400))
def test_match_edges_groups_like_unique(seed, n_vertices, n_faces):
    # soups with repeated indices and hub vertices (few vertices, many faces: long buckets)
    faces = _random_faces(seed, n_vertices, n_faces)
    edge_id, n_edges = _k.match_edges(faces, n_vertices)
    expected, _, _ = _reference_edges(faces)
    assert n_edges == expected.max() + 1
    assert edge_id.min() == 0 and edge_id.max() == n_edges - 1
    # the same partition of half-edges: a bijection between the two numberings
    pairs = np.unique(np.stack([edge_id, expected], axis=1), axis=0)
    assert len(pairs) == n_edges


def test_match_edges_fan_hub():
    # one vertex on 500 edges: the sorted-bucket path
    n = 500
    faces = np.array([[0, i, i % n + 1] for i in range(1, n + 1)], dtype=np.intp)
    edge_id, n_edges = _k.match_edges(faces, n + 1)
    assert n_edges == 2 * n
    expected, _, _ = _reference_edges(faces)
    assert len(np.unique(np.stack([edge_id, expected], axis=1), axis=0)) == n_edges


def _reference_closed(faces):
    # closed for parity: every edge used an even number of times by faces without a
    # repeated index (and at least one such face)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (
        faces[:, 2] == faces[:, 0])
    edge_id, _, _ = _reference_edges(faces)
    usable = np.repeat(~repeated, 3)
    if not usable.any():
        return False
    uses = np.bincount(edge_id[usable], minlength=edge_id.max() + 1)
    return bool(np.all(uses % 2 == 0))


@pytest.mark.parametrize("case", ["closed", "flipped", "open", "doubled", "with_degenerate",
                                  "degenerate_only"])
def test_closedness(case):
    vertices, faces = _icosahedron()
    expected = {"closed": True, "flipped": True, "open": False, "doubled": True,
                "with_degenerate": True, "degenerate_only": False}[case]
    if case == "flipped":
        faces = faces[:, ::-1].copy()
    elif case == "open":
        faces = faces[1:]
    elif case == "doubled":
        faces = np.vstack([faces, faces])
    elif case == "with_degenerate":
        faces = np.vstack([faces, [[0, 0, 5], [3, 3, 3]]])
    elif case == "degenerate_only":
        faces = np.array([[0, 0, 5], [1, 2, 1]])
    mesh = TriangleMesh(vertices, faces)
    assert mesh.is_closed is expected
    assert _reference_closed(faces) is expected
    assert mesh.orientation == (-1 if case == "flipped" else 1)
    if case == "flipped":  # inside out: reported normals still point out of the solid
        centres = vertices[faces].mean(axis=1)
        assert np.all(np.einsum("ij,ij->i", mesh.face_normals, centres) > 0)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 40),
       n_faces=st.integers(1, 200))
def test_geometry_and_pseudonormals_match_numpy(seed, n_vertices, n_faces):
    rng = np.random.default_rng(seed)
    vertices = rng.normal(size=(n_vertices, 3))
    vertices[rng.integers(0, n_vertices)] = vertices[0]  # a coincident pair: zero-area faces
    faces = _random_faces(seed, n_vertices, n_faces)
    mesh = TriangleMesh(vertices, faces)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    np.testing.assert_array_equal(mesh.tree.node_lower[0], np.minimum(np.minimum(a, b), c).min(0))
    # faces may be reported reversed (face_orientation: consistent per piece, outward)
    unit = mesh.face_orientation[:, None] * _unit_rows(np.cross(b - a, c - a))
    np.testing.assert_allclose(mesh.face_normals, unit, rtol=0, atol=1e-15)

    corners = (a, b, c)
    angles = np.empty((n_faces, 3))
    for k in range(3):
        u = corners[(k + 1) % 3] - corners[k]
        w = corners[(k + 2) % 3] - corners[k]
        angles[:, k] = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1),
                                  np.einsum("ij,ij->i", u, w))
    vertex_sum = np.zeros((n_vertices, 3))
    np.add.at(vertex_sum, faces.reshape(-1), (angles[:, :, None] * unit[:, None]).reshape(-1, 3))
    defined = np.linalg.norm(vertex_sum, axis=1) > 1e-9  # away from cancellation to rounding
    np.testing.assert_allclose(mesh.vertex_normals[defined], _unit_rows(vertex_sum)[defined],
                               rtol=0, atol=1e-12)
    # vertices no face uses have no normal (where the sum merely cancels, its rounding noise
    # differs between summation orders, so only unused vertices are checked for zero)
    unused = np.bincount(faces.reshape(-1), minlength=n_vertices) == 0
    assert np.all(mesh.vertex_normals[unused] == 0)

    edge_id, _, _ = _reference_edges(faces)
    edge_sum = np.zeros((edge_id.max() + 1, 3))
    np.add.at(edge_sum, edge_id, np.repeat(unit, 3, axis=0))
    edge_unit = _unit_rows(edge_sum)[edge_id].reshape(-1, 3, 3)
    defined = (np.linalg.norm(edge_sum, axis=1) > 1e-9)[edge_id].reshape(-1, 3)
    np.testing.assert_allclose(mesh.edge_normals[defined], edge_unit[defined], rtol=0, atol=1e-12)

    assert np.all(np.isfinite(mesh.fallback_normals))
    np.testing.assert_allclose(np.linalg.norm(mesh.fallback_normals, axis=1), 1.0, atol=1e-12)
    flat = ~np.any(unit != 0, axis=1)
    np.testing.assert_array_equal(mesh.fallback_normals[~flat], mesh.face_normals[~flat])


def test_open_mesh_winding_data_is_lazy_and_pickled(monkeypatch):
    vertices, faces = _icosahedron()
    mesh = TriangleMesh(vertices, faces[1:])
    assert not mesh.is_closed and mesh.winding_parts == 0
    points = np.random.default_rng(5).uniform(-2, 2, (300, 3))
    fresh = pickle.loads(pickle.dumps(mesh))  # pickled before the data exists
    inside = mesh.contains(points)
    assert mesh.winding_parts > 0
    np.testing.assert_array_equal(fresh.contains(points), inside)  # built on first use there

    restored = pickle.loads(pickle.dumps(mesh))
    assert restored.winding_parts == mesh.winding_parts
    for k in range(mesh.winding_parts):
        np.testing.assert_array_equal(np.asarray(restored.winding_data[k]),
                                      np.asarray(mesh.winding_data[k]))

    def no_rebuild(*args):
        raise AssertionError("winding data rebuilt after unpickling")

    monkeypatch.setattr(_winding, "build_winding_data", no_rebuild)
    np.testing.assert_array_equal(restored.contains(points), inside)
    exact = restored.winding_number(points, beta=None)
    np.testing.assert_array_equal(inside, exact >= 0.5)


def test_construction_compiles_only_the_kernels_it_needs():
    # In a fresh process, a closed mesh of one piece and a small tree leave the exact
    # cavity test and the parallel subtree build uncompiled (and unloaded); a hollow mesh
    # (two closed pieces) and a tree of 4096 boxes need them.
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import numba, numpy as np, geom\n"
        "from geom._kernels import bvh, orient\n"
        "from geom._warmup import _octahedron\n"
        "v, f = _octahedron()\n"
        "geom.TriangleMesh(v, f)\n"
        "geom.AABBTree(v, v + 1)\n"
        "print(len(orient.piece_cavities.signatures), len(bvh._build_subtrees.signatures))\n"
        "inner, _ = _octahedron(0.5)\n"
        "geom.TriangleMesh(np.vstack([v, inner]), np.vstack([f, f + 6]))\n"
        "c = np.random.default_rng(0).uniform(-1, 1, (4096, 3))\n"
        "geom.AABBTree(c, c + 0.01)\n"
        "print(len(orient.piece_cavities.signatures), len(bvh._build_subtrees.signatures),\n"
        "      numba.get_num_threads() > 1)\n"
    )
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=str(root), env={**os.environ, "PYTHONPATH": str(root)},
                            timeout=1200)
    assert result.returncode == 0, result.stderr
    small, large = result.stdout.splitlines()
    assert small.split() == ["0", "0"]
    cavities, subtrees, threads = large.split()
    assert cavities == "1"
    assert subtrees == ("1" if threads == "True" else "0")
