"""geom.dask: points per second in-process and on a LocalCluster with 1 and 2 workers.

    python benchmarks/bench_dask.py            # 10M points, 80k-face icosphere; 1e8 streamed
    python benchmarks/bench_dask.py --quick    # 1M points, 20k faces; 1e7 streamed

Prints points per second, the parallel efficiency (2 workers against 1; ideal 2x
on 2 cores), the fixed cost per chunk (from many tiny chunks), the sampler's
meshes per minute on the fixtures, and a streamed run: ``--stream`` points (1e8) made
chunk by chunk on the workers (``dask.array.random``), their signed distances written
into a zarr store on disk (``dask.array.to_zarr``) without ever being held whole, with
each worker's peak resident memory.
"""

import argparse
import resource
import tempfile
import time
from pathlib import Path

import dask
import dask.array as da
import numpy as np
import trimesh
from distributed import Client, LocalCluster

import geom
from geom import dask as gdask

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


def _timed(function):
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--stream", type=float, default=None,
                        help="points of the streamed zarr run (default 1e8; --quick: 1e7)")
    args = parser.parse_args()
    n_points = 1_000_000 if args.quick else 10_000_000
    subdivisions = 5 if args.quick else 6  # 20k or 80k faces
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh = geom.TriangleMesh(sphere.vertices, sphere.faces)
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.5, 1.5, size=(n_points, 3))
    method = "signed_distance"

    # Warm both the serial and the parallel kernels (batches above 20,000 rows run in
    # parallel) so that no timing below includes compiling or loading from numba's cache.
    warm_points = points[:50_000].copy()
    mesh.signed_distance(warm_points[:1000])
    mesh.signed_distance(warm_points)
    seconds = _timed(lambda: mesh.signed_distance(points))
    rows = [("in-process (all cores)", n_points / seconds, seconds)]

    chunk = gdask.DEFAULT_CHUNK_ROWS
    per_worker = {}
    for workers in (1, 2):
        # one numba thread per worker process (numba.set_num_threads is per thread, so it
        # is set through the environment the nanny starts each worker with)
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}
                          ) as cluster, Client(cluster) as client:
            dpoints = da.from_array(points, chunks=(chunk, 3)).persist()
            assert set(client.run(lambda: __import__("numba").config.NUMBA_NUM_THREADS)
                       .values()) == {1}
            # every worker loads the kernels before the timed run
            client.run(lambda m=mesh, w=warm_points: (m.signed_distance(w[:1000]),
                                                      m.signed_distance(w)) and None)
            seconds = _timed(lambda d=dpoints: dask.compute(gdask.query(mesh, method, d)))
            per_worker[workers] = n_points / seconds
            rows.append((f"LocalCluster {workers} worker(s)", n_points / seconds, seconds))
            if workers == 2:
                tiny = da.from_array(points[:200 * 64], chunks=(64, 3)).persist()
                dask.compute(gdask.query(mesh, method, tiny))
                seconds = _timed(lambda d=tiny: dask.compute(gdask.query(mesh, method, d)))
                fixed_cost = seconds / 200 * workers

    print(f"{n_points:,} points, {len(mesh.faces):,}-face icosphere, {method}, chunks of {chunk:,}")
    print(f"{'where':28s} {'points/s':>14s} {'seconds':>9s}")
    for name, rate, seconds in rows:
        print(f"{name:28s} {rate:14,.0f} {seconds:9.2f}")
    print(f"parallel efficiency, 2 workers vs 1: {per_worker[2] / per_worker[1]:.2f}x (ideal 2x)")
    print(f"fixed cost per chunk: {fixed_cost * 1e3:.2f} ms "
          f"(= {fixed_cost * per_worker[1]:,.0f} points of work on one worker)")

    _stream(mesh, int(args.stream or (1e7 if args.quick else 1e8)))

    paths = sorted(p for p in FIXTURES.iterdir() if p.suffix.lower() in {".stl", ".obj", ".ply"})
    with tempfile.TemporaryDirectory() as out, LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        start = time.perf_counter()
        report = gdask.sample_signed_distance(paths, 20_000, out, client=client, progress=False)
        seconds = time.perf_counter() - start
    print(f"sampler: {len(report['done'])} meshes x 20,000 points in {seconds:.1f} s "
          f"= {60 * len(report['done']) / seconds:.1f} meshes/minute "
          f"({len(report['failed'])} failed)")


def _peak_rss_mb():
    """This process's peak resident set size in MB (Linux reports ru_maxrss in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _stream(mesh, n_points):
    """Signed distances of ``n_points`` random points streamed into a zarr store."""
    import zarr

    chunk = gdask.DEFAULT_CHUNK_ROWS
    with tempfile.TemporaryDirectory() as out, LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        env={"NUMBA_NUM_THREADS": "1"}, memory_limit="2GiB",
    ) as cluster, Client(cluster) as client:
        client.run(lambda m=mesh: m.signed_distance(np.zeros((50_000, 3))).shape)
        before = client.run(_peak_rss_mb)
        points = da.random.default_rng(1).uniform(-1.5, 1.5, size=(n_points, 3),
                                                  chunks=(chunk, 3))
        distances = gdask.query(mesh, "signed_distance", points)
        store = str(Path(out) / "distances.zarr")
        seconds = _timed(lambda: da.to_zarr(distances, store))
        peaks = client.run(_peak_rss_mb)
        written = zarr.open_array(store, mode="r")
        assert written.shape == (n_points,)
        sample = np.asarray(written[:1000])
    inside = float(np.mean(sample < 0))
    print(f"streamed: {n_points:,} points -> zarr in {seconds:.1f} s "
          f"= {n_points / seconds:,.0f} points/s on 2 workers; peak resident memory per "
          f"worker {', '.join(f'{v:.0f} MB' for v in peaks.values())} (after warm-up "
          f"{', '.join(f'{v:.0f} MB' for v in before.values())}); {inside:.0%} of a "
          f"sample inside")


if __name__ == "__main__":
    main()
