"""TriangleMesh against independent libraries: trimesh, python-fcl, libigl (if importable).

trimesh's signed distance is positive inside: it is flipped here.
"""

from pathlib import Path

import numpy as np
import pytest

from geom.mesh import TriangleMesh

trimesh = pytest.importorskip("trimesh")

FIXTURES = Path(__file__).resolve().parent.parent.parent / "fixtures"
WATERTIGHT = ["unit_cube.STL", "featuretype.STL", "fandisk.obj", "torus.STL", "tet.ply",
              "unit_sphere.STL"]
ANY = WATERTIGHT + ["bunny.ply", "soup.stl", "capsule.obj", "chair_model.obj"]


def _load(name):
    mesh = TriangleMesh.load(FIXTURES / name)
    peer = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    return mesh, peer


def _points(mesh, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds()
    pad = 0.15 * (hi - lo)
    return rng.uniform(lo - pad, hi + pad, (n, 3))


@pytest.mark.parametrize("name", ANY)
def test_closest_point_matches_trimesh(name):
    mesh, peer = _load(name)
    p = _points(mesh, 200, 11)
    q, d, _ = trimesh.proximity.closest_point(peer, p)
    cp = mesh.closest_point(p)
    # trimesh is sometimes a few 1e-8 too far (it filters candidate faces with tolerances),
    # never nearer: ours must be the smaller to rounding, and close
    assert np.all(cp.distance <= d * (1 + 1e-12) + 1e-15 * mesh.scale)
    np.testing.assert_allclose(cp.distance, d, rtol=1e-6, atol=1e-12 * mesh.scale)
    np.testing.assert_allclose(np.linalg.norm(cp.point - p, axis=1), cp.distance, rtol=1e-12)


@pytest.mark.parametrize("name", WATERTIGHT)
def test_contains_and_signed_distance_match_trimesh_on_watertight(name):
    mesh, peer = _load(name)
    assert mesh.is_closed and peer.is_watertight
    p = _points(mesh, 300, 12)
    sd = mesh.signed_distance(p)
    expected = -trimesh.proximity.signed_distance(peer, p)  # trimesh: positive inside
    # trimesh decides the sign by ray tests with tolerances: compare away from the surface
    away = np.abs(expected) > 1e-6 * mesh.scale
    np.testing.assert_allclose(sd[away], expected[away], rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(mesh.contains(p)[away], peer.contains(p)[away])


def test_distance_matches_fcl():
    fcl = pytest.importorskip("fcl")
    for name in ("fandisk.obj", "torus.STL", "bunny.ply"):
        mesh, _ = _load(name)
        model = fcl.BVHModel()
        model.beginModel(mesh.vertices.shape[0], mesh.faces.shape[0])
        model.addSubModel(mesh.vertices, mesh.faces)
        model.endModel()
        body = fcl.CollisionObject(model, fcl.Transform())
        p = _points(mesh, 40, 13)
        d = mesh.closest_point(p).distance
        radius = 1e-9
        for i in np.flatnonzero(d > 10 * radius):
            probe = fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(p[i]))
            got = fcl.distance(body, probe, fcl.DistanceRequest(), fcl.DistanceResult())
            # fcl works in float64 with its own GJK tolerances on the sphere: ~1e-6 relative
            assert abs(got + radius - d[i]) <= 1e-6 * max(d[i], mesh.scale * 1e-3), (name, i)


@pytest.mark.parametrize("name", ["fandisk.obj", "torus.STL", "featuretype.STL"])
def test_signed_distance_matches_libigl(name):
    igl = pytest.importorskip("igl")
    mesh, _ = _load(name)
    p = _points(mesh, 300, 14)
    result = igl.signed_distance(p, mesh.vertices, mesh.faces.astype(np.int64))
    s, closest = result[0], result[2]
    sd = mesh.signed_distance(p)
    # libigl decides the sign by pseudonormals (float): compare away from the surface
    away = np.abs(s) > 1e-6 * mesh.scale
    np.testing.assert_allclose(sd[away], s[away], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.abs(sd), np.linalg.norm(closest - p, axis=1), rtol=1e-9,
                               atol=1e-12)


def test_segments_match_trimesh_rays():
    mesh, peer = _load("fandisk.obj")
    rng = np.random.default_rng(15)
    p = _points(mesh, 300, 16)
    d = rng.normal(size=p.shape)
    d /= np.linalg.norm(d, axis=1)[:, None]
    hits = mesh.intersect_segments(p, p + 10.0 * d)
    locations, ray_index, _ = peer.ray.intersects_location(p, d, multiple_hits=True)
    first = np.full(len(p), np.inf)
    np.minimum.at(first, ray_index, np.linalg.norm(locations - p[ray_index], axis=1))
    both = np.isfinite(first) & hits.hit
    # rays and segments agree except within rounding of edges (trimesh uses tolerances)
    assert np.mean(np.isfinite(first) == hits.hit) > 0.98
    np.testing.assert_allclose(10.0 * hits.t[both], first[both], atol=1e-7)
