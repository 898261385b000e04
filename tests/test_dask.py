"""geom.dask on a real distributed.LocalCluster with 2 worker processes."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

dask = pytest.importorskip("dask")
distributed = pytest.importorskip("distributed")
import dask.array as da  # noqa: E402

import geom  # noqa: E402
from geom import dask as gdask  # noqa: E402

METHODS = ["contains", "signed_distance", "normal", "closest_point"]


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


@pytest.fixture(scope="module")
def fixtures_dir_module():
    return Path(__file__).resolve().parent.parent / "fixtures"


@pytest.fixture(scope="module")
def mesh(fixtures_dir_module):
    return geom.TriangleMesh.load(fixtures_dir_module / "featuretype.STL")


def _equal(a, b):
    if isinstance(a, tuple):
        assert type(a) is type(b)
        for x, y in zip(a, b, strict=True):
            _equal(x, y)
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    np.testing.assert_array_equal(a, b)  # bit-identical, NaN == NaN


@pytest.mark.parametrize("chunks", [(1000, 3), (777, 1), (2500, 2)])
def test_query_equals_in_process(client, mesh, chunks):
    rng = np.random.default_rng(1)
    points = rng.uniform(-3, 3, size=(2500, 3))
    ends = points + rng.normal(size=(2500, 3))
    dpoints = da.from_array(points, chunks=chunks)
    for method in METHODS:
        lazy = gdask.query(mesh, method, dpoints)
        (result,) = dask.compute(lazy)
        _equal(result, getattr(mesh, method)(points))
    lazy = gdask.query(mesh, "intersect_segments", dpoints, da.from_array(ends, chunks=500))
    (result,) = dask.compute(lazy)
    _equal(result, mesh.intersect_segments(points, ends))


def test_query_many_shapes(client):
    rng = np.random.default_rng(2)
    points = rng.uniform(-2, 2, size=(999, 3))
    shapes = [geom.Sphere([0.1, 0, 0], 1.0), geom.Plane([0, 0, 0], [0, 0, 1])]
    for shape in shapes:
        for method in METHODS:
            (result,) = dask.compute(gdask.query(shape, method, points, chunk_rows=250))
            _equal(result, getattr(shape, method)(points))


def test_query_streams_into_zarr(client, mesh, tmp_path):
    """Points made chunk by chunk on the workers, distances written chunk by chunk to zarr
    (never gathered): the store holds the in-process answers bit for bit."""
    zarr = pytest.importorskip("zarr")
    points = da.random.default_rng(3).uniform(-3, 3, size=(5000, 3), chunks=(1200, 3))
    store = str(tmp_path / "distances.zarr")
    da.to_zarr(gdask.query(mesh, "signed_distance", points), store)
    written = zarr.open_array(store, mode="r")
    assert written.shape == (5000,) and written.dtype == np.float64
    np.testing.assert_array_equal(written[:], mesh.signed_distance(points.compute()))


def test_shape_is_in_the_graph_once(mesh):
    points = da.zeros((1000, 3), chunks=(100, 3))
    lazy = gdask.query(mesh, "signed_distance", points)
    graph = dict(lazy.__dask_graph__())
    holders = [k for k, v in graph.items() if "TriangleMesh" in repr(v)]
    assert len(holders) == 1


def test_bad_input(mesh):
    with pytest.raises(ValueError, match="method"):
        gdask.query(mesh, "volume", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="points"):
        gdask.query(mesh, "contains", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="ends"):
        gdask.query(mesh, "intersect_segments", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        gdask.query("mesh", "contains", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="n_points"):
        gdask.sample_signed_distance([], 0, "unused")


def test_sampler_files_match_in_process(client, tmp_path, fixtures_dir_module):
    good = [fixtures_dir_module / "tet.ply", fixtures_dir_module / "unit_cube.STL"]
    corrupt = tmp_path / "corrupt.stl"
    corrupt.write_bytes(b"solid nothing\nthis is not an stl\n" * 3)
    missing = tmp_path / "missing.obj"
    out = tmp_path / "out"
    report = gdask.sample_signed_distance(
        [*good, corrupt, missing], 400, out, client=client, seed=7, progress=False
    )
    assert sorted(report["done"]) == sorted(str(p) for p in good)
    assert sorted(p for p, _ in report["failed"]) == sorted([str(corrupt), str(missing)])
    for path in good:
        saved = np.load(out / (path.stem + ".npz"))
        mesh = geom.TriangleMesh.load(path)
        points, sdf = gdask.sample_mesh(mesh, 400, gdask._mesh_seed(path, 7))
        np.testing.assert_array_equal(saved["points"], points)
        np.testing.assert_array_equal(saved["sdf"], sdf)
        assert bool(saved["is_closed"]) == mesh.is_closed
        assert saved["points"].shape == (400, 3)
    assert not [name for name in os.listdir(out) if name.endswith(".tmp")]

    # An interrupted run: one output lost, a stale temporary left behind; the rerun
    # skips the finished mesh, redoes the lost one and produces the same bytes.
    first = (out / "tet.npz").read_bytes()
    kept = (out / "unit_cube.npz").read_bytes()
    (out / "tet.npz").unlink()
    (out / ".tet.abc.tmp").write_bytes(b"half")
    report = gdask.sample_signed_distance(good, 400, out, client=client, seed=7, progress=False)
    assert report["done"] == [str(good[0])] and report["skipped"] == [str(good[1])]
    assert (out / "tet.npz").read_bytes() == first
    assert (out / "unit_cube.npz").read_bytes() == kept


def test_cli(tmp_path, fixtures_dir_module, client):
    from geom.__main__ import main

    mesh_file = tmp_path / "tet.ply"
    shutil.copy(fixtures_dir_module / "tet.ply", mesh_file)
    code = main(
        ["sample", str(mesh_file), "--points", "50", "--out", str(tmp_path / "o"),
         "--scheduler", client.scheduler.address]
    )
    assert code == 0
    assert np.load(tmp_path / "o" / "tet.npz")["sdf"].shape == (50,)
