"""geom.mesh_ccd (broad phase over swept boxes + point_triangle_ccd) against brute force
over all faces, and against the winding-number change of a deforming closed mesh."""

import numpy as np
import pytest
import trimesh

import geom
from geom.ccd import swept_face_boxes


def brute_force(v0, v1, faces, starts, ends):
    """point_triangle_ccd over every (particle, face) pair; per particle the minimum over
    all faces and over the faces whose swept box meets the particle's box."""
    n, m = len(starts), len(faces)
    i = np.repeat(np.arange(n), m)
    f = np.tile(np.arange(m), n)
    hit, t = geom.point_triangle_ccd(starts[i], ends[i], v0[faces[f]], v1[faces[f]])
    lo, hi = swept_face_boxes(v0, v1, faces)
    plo, phi = np.minimum(starts, ends), np.maximum(starts, ends)
    overlap = np.all((plo[i] <= hi[f]) & (lo[f] <= phi[i]), axis=1)
    t_all = np.where(hit, t, np.inf).reshape(n, m)
    t_box = np.where(hit & overlap, t, np.inf).reshape(n, m)
    return t_all, t_box, overlap.reshape(n, m)


def sphere(subdivisions=2):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.intp)


@pytest.mark.parametrize("seed", [0, 1])
def test_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    v0, faces = sphere(1)
    # a non-rigid motion: random vertex jitter plus a drift, so the mesh deforms
    v1 = v0 * rng.uniform(0.7, 1.3) + 0.2 * rng.normal(size=v0.shape) + rng.normal(size=3) * 0.3
    n = 300
    starts = rng.normal(size=(n, 3)) * 1.2
    ends = starts + rng.normal(size=(n, 3)) * rng.choice([0.0, 0.05, 0.5, 2.0], (n, 1))
    hit, t, face = geom.mesh_ccd(v0, v1, faces, starts, ends)
    t_all, t_box, overlap = brute_force(v0, v1, faces, starts, ends)
    want = t_box.min(axis=1)
    assert np.array_equal(t, want)
    assert np.array_equal(hit, np.isfinite(want))
    assert hit.sum() > 15 and (~hit).sum() > 30
    for k in np.flatnonzero(hit):  # the smallest face of the earliest time
        assert face[k] == np.flatnonzero(t_box[k] == want[k])[0]
    assert np.all(face[~hit] == -1)
    # the pairs the broad phase drops are not contacts: their boxes are apart, and (checked
    # here as well) the narrow phase misses them too on this data
    assert np.all(np.isinf(t_all[~overlap]))


def test_winding_change_means_hit():
    """A particle inside the closed mesh at the start and outside at the end (or the
    reverse) crossed the moving surface, whatever the motion: it must be reported, at a
    time no later than the crossing's. Breathing sphere: vertices scaled by 1 + 0.3 sin."""
    rng = np.random.default_rng(7)
    base, faces = sphere(2)
    n = 4000
    starts = rng.uniform(-1.5, 1.5, (n, 3))
    ends = starts + rng.normal(size=(n, 3)) * 0.3
    tree = None
    crossings = 0
    for step in range(4):
        s0, s1 = 1 + 0.3 * np.sin(0.7 * step), 1 + 0.3 * np.sin(0.7 * (step + 1))
        v0, v1 = base * s0, base * s1
        inside0 = geom.TriangleMesh(v0, faces).contains(starts)
        inside1 = geom.TriangleMesh(v1, faces).contains(ends)
        if tree is None:
            tree = geom.AABBTree(*swept_face_boxes(v0, v1, faces))
        hit, t, face = geom.mesh_ccd(v0, v1, faces, starts, ends, tree=tree)
        crossed = inside0 != inside1
        crossings += crossed.sum()
        assert np.all(hit[crossed])
        # the reported time is a near contact with the reported face
        k = np.flatnonzero(hit)
        tk = t[k][:, None]
        p = (1 - tk) * starts[k] + tk * ends[k]
        tri = (1 - tk)[:, :, None] * v0[faces[face[k]]] + tk[:, :, None] * v1[faces[face[k]]]
        d = geom.triangle.closest_points(p, tri).distance
        assert np.all(d <= 1e-5)
        # a fresh tree gives the same answers as the refitted one
        again = geom.mesh_ccd(v0, v1, faces, starts, ends)
        assert np.array_equal(again[1], t) and np.array_equal(again[2], face)
        starts, ends = ends, ends + rng.normal(size=(n, 3)) * 0.3
    assert crossings > 200


def test_single_and_empty():
    v, faces = sphere(1)
    hit, t, face = geom.mesh_ccd(v, v, faces, [0, 0, 0], [0, 0, 3])
    assert hit and 0.3 < t < 0.34 and 0 <= face < len(faces)
    hit, t, face = geom.mesh_ccd(v, v, faces, np.zeros((0, 3)), np.zeros((0, 3)))
    assert hit.shape == t.shape == face.shape == (0,)
    hit, t, face = geom.mesh_ccd(v, v, np.zeros((0, 3), int), np.zeros((2, 3)), np.ones((2, 3)))
    assert not hit.any() and np.all(face == -1) and np.all(np.isinf(t))


def test_bad_input():
    v, faces = sphere(0)
    p = np.zeros((2, 3))
    with pytest.raises(ValueError, match="vertices0"):
        geom.mesh_ccd(v[:, :2], v, faces, p, p)
    with pytest.raises(ValueError, match="vertices1"):
        geom.mesh_ccd(v, v[:-1], faces, p, p)
    with pytest.raises(ValueError, match="vertices1"):
        geom.mesh_ccd(v, np.where(v > 0, np.nan, v), faces, p, p)
    with pytest.raises(ValueError, match="faces"):
        geom.mesh_ccd(v, v, faces + len(v), p, p)
    with pytest.raises(ValueError, match="ends"):
        geom.mesh_ccd(v, v, faces, p, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="starts"):
        geom.mesh_ccd(v, v, faces, [np.inf, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="tree"):
        geom.mesh_ccd(v, v, faces, p, p, tree=geom.AABBTree(np.zeros((1, 3)), np.ones((1, 3))))
    with pytest.raises(ValueError, match="max_iterations"):
        geom.mesh_ccd(v, v, faces, p, p, max_iterations=0)
