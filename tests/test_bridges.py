"""Bridges to trimesh, Open3D, PyVista and meshio (issue 15, item 5)."""

import importlib
import importlib.util
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

import geom
import sim


def _box_mesh():
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    return geom.TriangleMesh(box.vertices, box.faces)


def _heightfield():
    rng = np.random.default_rng(3)
    return geom.Heightfield(rng.random((5, 4)), spacing=(0.5, 0.25), origin=(1.0, -2.0, 3.0))


def _same_mesh(mesh, vertices, faces):
    np.testing.assert_array_equal(np.asarray(vertices), mesh.vertices)
    np.testing.assert_array_equal(np.asarray(faces), mesh.faces)


def test_trimesh_round_trip_keeps_vertices_faces_and_geometry():
    mesh = _box_mesh()
    tm = mesh.to_trimesh()
    assert isinstance(tm, trimesh.Trimesh)
    _same_mesh(mesh, tm.vertices, tm.faces)
    assert tm.is_watertight and tm.volume == pytest.approx(6.0)
    back = geom.TriangleMesh.from_trimesh(tm, merge_tolerance=0)
    _same_mesh(mesh, back.vertices, back.faces)
    assert back.is_closed
    # copies: editing the trimesh leaves the (read-only) geom mesh alone
    tm.vertices[0] = 100.0
    assert not np.any(mesh.vertices == 100.0)


def test_heightfield_to_mesh_is_the_heightfields_own_triangulation():
    field = _heightfield()
    mesh = field.to_mesh()
    nx, nz = field.heights.shape
    assert mesh.n_faces == 2 * (nx - 1) * (nz - 1)
    # the diagonal convention of the class Notes: triangle 0 of cell (i, k) is
    # ((i, k), (i+1, k+1), (i+1, k)), triangle 1 is ((i, k), (i, k+1), (i+1, k+1))
    for i in range(nx - 1):
        for k in range(nz - 1):
            f = 2 * (i * (nz - 1) + k)
            corner = [(i, k), (i + 1, k + 1), (i + 1, k)], [(i, k), (i, k + 1), (i + 1, k + 1)]
            for t in range(2):
                expected = [(field.xs[a], field.ys[a, b], field.zs[b]) for a, b in corner[t]]
                np.testing.assert_array_equal(mesh.vertices[mesh.faces[f + t]], expected)
    assert np.all(mesh.face_normals[:, 1] > 0)  # counter-clockwise seen from above
    # same surface: heights along random points, closest points agree
    rng = np.random.default_rng(0)
    lower, upper = field.top_bounds()
    p = lower + (upper - lower) * rng.random((200, 3)) + [0.0, 0.5, 0.0]
    np.testing.assert_allclose(mesh.closest_point(p).distance, field.closest_point(p).distance,
                               rtol=1e-12, atol=1e-12)
    # and it saves through trimesh: the OBJ read back has the same triangles
    tm = mesh.to_trimesh()
    text = trimesh.exchange.obj.export_obj(tm, digits=17)
    again = trimesh.load(trimesh.util.wrap_as_stream(text), file_type="obj", process=False)
    np.testing.assert_array_equal(np.asarray(again.vertices), mesh.vertices)
    np.testing.assert_array_equal(np.asarray(again.faces), mesh.faces)


def _optional(name, install):
    """The optional package, or skip saying why (not installed, or it fails to load, e.g.
    Open3D without its system libraries)."""
    if importlib.util.find_spec(name) is None:
        pytest.skip(f"{name} is not installed (optional: {install})")
    try:
        return importlib.import_module(name)
    except ImportError as error:
        pytest.skip(f"{name} is installed but does not import: {error}")


def test_open3d_round_trip():
    o3d = _optional("open3d", "pip install open3d")

    mesh = _box_mesh()
    o = mesh.to_open3d()
    assert isinstance(o, o3d.geometry.TriangleMesh)
    _same_mesh(mesh, o.vertices, o.triangles)
    back = geom.TriangleMesh.from_open3d(o, merge_tolerance=0)
    _same_mesh(mesh, back.vertices, back.faces)
    box = geom.TriangleMesh.from_open3d(o3d.geometry.TriangleMesh.create_box(1.0, 2.0, 3.0))
    assert box.is_closed and box.contains([0.5, 1.0, 1.5]) and not box.contains([2, 2, 2])


def test_pyvista_mesh_and_heightfield():
    pv = _optional("pyvista", "pip install pyvista")

    for mesh in (_box_mesh(), _heightfield().to_mesh()):
        poly = mesh.to_pyvista()
        assert isinstance(poly, pv.PolyData)
        np.testing.assert_array_equal(np.asarray(poly.points), mesh.vertices)
        np.testing.assert_array_equal(np.asarray(poly.faces).reshape(-1, 4)[:, 1:], mesh.faces)
        assert np.all(np.asarray(poly.faces).reshape(-1, 4)[:, 0] == 3)
    field = _heightfield()
    np.testing.assert_array_equal(np.asarray(field.to_pyvista().points), field.to_mesh().vertices)


def test_from_open3d_reads_vertices_and_triangles_of_any_such_object():
    # Open3D's mesh exposes `vertices` and `triangles`; from_open3d reads only those, merged
    # like from_trimesh (bit-identical duplicates of a triangle soup are joined)
    box = trimesh.creation.box()
    soup = box.vertices[box.faces].reshape(-1, 3)

    class Like:
        vertices = soup
        triangles = np.arange(soup.shape[0]).reshape(-1, 3)

    mesh = geom.TriangleMesh.from_open3d(Like())
    assert mesh.vertices.shape == (8, 3) and mesh.is_closed


@pytest.mark.parametrize("method, package", [("to_open3d", "open3d"), ("to_pyvista", "pyvista")])
def test_missing_optional_package_names_what_to_install(monkeypatch, method, package):
    monkeypatch.setitem(sys.modules, package, None)  # import now raises ImportError
    with pytest.raises(ImportError, match=f"pip install {package}"):
        getattr(_box_mesh(), method)()


# ---- sim.write_series ------------------------------------------------------------------


def _states(d=3, frames=4):
    rng = np.random.default_rng(7)
    states = []
    for k in range(frames):
        n = 5 + k  # the particle count may change between frames
        mass = rng.random(n) + 0.5
        mass[0] = np.inf  # pinned
        states.append(sim.State(rng.normal(size=(n, d)), rng.normal(size=(n, d)), mass,
                                t=0.25 * k))
    return states


def _pad(a):
    return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])


@pytest.mark.parametrize("d", [2, 3])
def test_write_series_vtu_reads_back_with_meshio(tmp_path, d):
    meshio = pytest.importorskip("meshio")
    states = _states(d)
    paths = sim.write_series(states, tmp_path / "out", format="vtu")
    assert len(paths) == len(states) + 1 and paths[-1].endswith("particles.pvd")
    for state, path in zip(states, paths[:-1], strict=True):
        read = meshio.read(path)
        np.testing.assert_array_equal(read.points, _pad(state.x))
        np.testing.assert_array_equal(read.point_data["position"], _pad(state.x))
        np.testing.assert_array_equal(read.point_data["velocity"], _pad(state.v))
        np.testing.assert_array_equal(read.point_data["mass"], state.mass)
        (block,) = read.cells
        assert block.type == "vertex"
        np.testing.assert_array_equal(block.data.ravel(), np.arange(state.x.shape[0]))
    collection = ET.parse(paths[-1]).getroot()
    assert collection.get("type") == "Collection"
    data_sets = collection.find("Collection").findall("DataSet")
    assert [float(e.get("timestep")) for e in data_sets] == [s.t for s in states]
    assert [e.get("file") for e in data_sets] == [os.path.basename(p) for p in paths[:-1]]


def test_write_series_ply_reads_back_with_meshio(tmp_path):
    meshio = pytest.importorskip("meshio")
    states = _states(3)
    paths = sim.write_series(iter(states), tmp_path, format="ply", name="drops")
    assert len(paths) == len(states)
    assert [os.path.basename(p) for p in paths] == [f"drops_{k:06d}.ply" for k in range(4)]
    for state, path in zip(states, paths, strict=True):
        read = meshio.read(path)
        np.testing.assert_array_equal(read.points, state.x)
        velocity = np.stack([read.point_data[c] for c in ("vx", "vy", "vz")], axis=1)
        np.testing.assert_array_equal(velocity, state.v)
        np.testing.assert_array_equal(read.point_data["mass"], state.mass)


def test_write_series_rejects_bad_input(tmp_path):
    states = _states(3, frames=1)
    with pytest.raises(ValueError, match="format"):
        sim.write_series(states, tmp_path, format="stl")
    with pytest.raises(ValueError, match="states"):
        sim.write_series([], tmp_path)
    with pytest.raises(ValueError, match="states"):
        sim.write_series([np.zeros((2, 3))], tmp_path)
    with pytest.raises(ValueError, match="dimension"):
        sim.write_series([states[0], _states(2, frames=1)[0]], tmp_path)
    with pytest.raises(ValueError, match="dimension"):
        sim.write_series([sim.State(np.zeros((2, 4)))], tmp_path)
    with pytest.raises(ValueError, match="name"):
        sim.write_series(states, tmp_path, name="")
