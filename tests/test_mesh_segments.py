"""TriangleMesh segment traversal (geom/_kernels/mesh.py) against a brute force over every face.

The reported face must be the minimum over all faces of the exact kernel's ``(t, index)``,
also where the segment passes through a vertex or an edge shared by several faces (their
rounded t differ in the last bits: pruning must not drop the smallest), and for segments
that are axis-parallel, of zero length, on grid values or tiny. Both the serial and the
parallel twin of the batched kernel are checked.
"""

import numpy as np
import pytest
import trimesh

from geom._jit import njit
from geom._kernels import mesh as mesh_kernels
from geom._kernels.results import empty_segment_hits
from geom._kernels.triangle import segment_triangle_hit
from geom.mesh import TriangleMesh


@njit
def _brute_first_hits(starts, ends, vertices, faces):
    n = starts.shape[0]
    best_t = np.full(n, np.inf)
    best_face = np.full(n, -1, np.intp)
    for i in range(n):
        for f in range(faces.shape[0]):
            h, t, _, _, _ = segment_triangle_hit(starts[i], ends[i], vertices[faces[f, 0]],
                                                 vertices[faces[f, 1]], vertices[faces[f, 2]])
            if h and (t < best_t[i] or (t == best_t[i] and f < best_face[i])):
                best_t[i] = t
                best_face[i] = f
    return best_t, best_face


def _segments(mesh, n, rng):
    starts = rng.uniform(-1.5, 1.5, (n, 3))
    ends = starts + rng.normal(size=(n, 3))
    k = n // 6
    ends[:k, 1:] = starts[:k, 1:]  # parallel to x
    ends[k:2 * k] = starts[k:2 * k]  # zero length
    hub = mesh.vertices[rng.integers(0, len(mesh.vertices), k)]  # through a vertex at t = 1/2
    starts[2 * k:3 * k] = hub + rng.normal(size=(k, 3))
    ends[2 * k:3 * k] = 2.0 * hub - starts[2 * k:3 * k]
    f = mesh.faces[rng.integers(0, len(mesh.faces), k)]  # through an edge midpoint
    middle = 0.5 * (mesh.vertices[f[:, 0]] + mesh.vertices[f[:, 1]])
    starts[3 * k:4 * k] = middle + rng.normal(size=(k, 3))
    ends[3 * k:4 * k] = 2.0 * middle - starts[3 * k:4 * k]
    starts[4 * k:5 * k] = np.round(starts[4 * k:5 * k] * 2.0) / 2.0  # grid values
    ends[4 * k:5 * k] = np.round(ends[4 * k:5 * k] * 2.0) / 2.0
    ends[5 * k:5 * k + 50] = starts[5 * k:5 * k + 50] + 1e-310  # 1 / d overflows
    return starts, ends


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("subdivisions", [1, 3])
def test_first_hits_equal_brute_force(parallel, subdivisions):
    sphere = trimesh.creation.icosphere(subdivisions)
    mesh = TriangleMesh(sphere.vertices, sphere.faces)
    starts, ends = _segments(mesh, 3000, np.random.default_rng(subdivisions))
    kernel = mesh_kernels._FIRST_HITS[1 if parallel else 0]
    out = empty_segment_hits(len(starts))
    kernel(starts, ends, *mesh._first_hit_arrays(), 7, out)
    hit, t, point, normal, face = out
    best_t, best_face = _brute_first_hits(starts, ends, mesh.vertices, mesh.faces)
    assert hit.sum() > 1000
    np.testing.assert_array_equal(hit, best_face >= 0)
    np.testing.assert_array_equal(face, best_face)
    np.testing.assert_array_equal(t, best_t)
    expected = starts + np.where(hit, best_t, 0.0)[:, None] * (ends - starts)
    expected[best_t == 1.0] = ends[best_t == 1.0]
    np.testing.assert_array_equal(point[hit], expected[hit])
    np.testing.assert_array_equal(normal[hit], mesh.fallback_normals[face[hit]])
    assert np.isnan(point[~hit]).all() and np.isnan(normal[~hit]).all()


@pytest.mark.parametrize("n_chunks", [1, 2, 5, 40, 64])
def test_first_hits_do_not_depend_on_which_segments_share_a_thread(n_chunks):
    # a thread searches two segments at a time (a node step of each in turn) and refills a
    # slot as its search ends: runs of segments that miss the whole mesh, chunks of one
    # segment and more chunks than segments must all give the brute-force answers
    sphere = trimesh.creation.icosphere(2)
    mesh = TriangleMesh(sphere.vertices, sphere.faces)
    starts, ends = _segments(mesh, 40, np.random.default_rng(n_chunks))
    starts[[0, 1, 2, 17, 18, 39]] += 10.0  # far from the mesh: the root box is missed
    ends[[0, 1, 2, 17, 18, 39]] += 10.0
    best_t, best_face = _brute_first_hits(starts, ends, mesh.vertices, mesh.faces)
    assert 5 < (best_face >= 0).sum() < 34
    for kernel in mesh_kernels._FIRST_HITS:
        out = empty_segment_hits(len(starts))
        kernel(starts, ends, *mesh._first_hit_arrays(), n_chunks, out)
        np.testing.assert_array_equal(out[4], best_face)
        np.testing.assert_array_equal(out[1], best_t)


def test_intersect_segments_uses_the_same_faces():
    sphere = trimesh.creation.icosphere(2)
    mesh = TriangleMesh(sphere.vertices, sphere.faces)
    starts, ends = _segments(mesh, 1200, np.random.default_rng(9))
    hits = mesh.intersect_segments(starts, ends)
    best_t, best_face = _brute_first_hits(starts, ends, mesh.vertices, mesh.faces)
    np.testing.assert_array_equal(hits.index, best_face)
    np.testing.assert_array_equal(hits.t, best_t)


def test_first_hits_with_many_identical_faces(rng):
    # 30 copies of one triangle (their centroids coincide: one leaf of 30 faces, split into
    # runs in the wide tree) next to a small sphere; segments through it, its edges, corners
    sphere = trimesh.creation.icosphere(1)
    tri = np.array([[2.0, 0, 0], [3, 0, 0], [2, 1, 0]])
    vertices = np.vstack([sphere.vertices, tri])
    v = len(sphere.vertices)
    faces = np.vstack([sphere.faces, np.tile([v, v + 1, v + 2], (30, 1)),
                       np.tile([v, v + 2, v + 1], (5, 1))])
    mesh = TriangleMesh(vertices, faces)
    starts, ends = _segments(mesh, 1200, rng)
    targets = tri[rng.integers(0, 3, 300)] * 0.75 + tri.mean(axis=0) * 0.25
    starts[-300:] = targets + rng.normal(size=(300, 3))
    ends[-300:] = 2.0 * targets - starts[-300:]
    starts[-10:], ends[-10:] = tri[0] + [0, 0, 1], tri[0] - [0, 0, 1]  # through a corner
    hits = mesh.intersect_segments(starts, ends)
    best_t, best_face = _brute_first_hits(starts, ends, mesh.vertices, mesh.faces)
    assert np.array_equal(hits.t, best_t)
    assert np.array_equal(hits.index, best_face)
    assert (best_face >= len(sphere.faces)).sum() > 200
