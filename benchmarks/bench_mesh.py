"""Benchmark geom.TriangleMesh against Open3D, libigl, trimesh and python-fcl in one run.

Usage::

    python benchmarks/bench_mesh.py            # icospheres of 20k, 80k, 320k faces + CSG, 1M points
    python benchmarks/bench_mesh.py --quick    # 20k-face icosphere + CSG, 100k points

Queries per second for closest point, signed distance, contains and segments (first
crossing), on random points in a box 1.3 times the mesh's bounds (segments: random
directions, length 0.5 of the mesh's size). Every library runs on every core it uses by
default (numba threads for geom). The first call of each geom kernel compiles it (numba,
cached on disk afterwards): reported apart from the steady state. Also the build time of
``TriangleMesh`` (tree, normals, pseudonormals, closedness) and of a 1M-face build.

Peers: Open3D ``RaycastingScene`` (float32: compute_closest_points, compute_signed_distance,
compute_occupancy, cast_rays), libigl ``signed_distance``, trimesh (``proximity``,
``contains``, ``ray``; on a subsample: it is slow), python-fcl (distance to a BVHModel by a
per-point loop with a tiny sphere; on a subsample). Open3D's wheel needs the system library
``libusb-1.0-0`` (``apt-get install libusb-1.0-0``); a peer that fails to import is skipped.

Note that geom is exact (exact predicates for contains and segments, float64 closest points)
where Open3D works in float32 and decides by floating point.
"""

import argparse
import time

import numpy as np


def _timed(function, *args, repeat=1):
    best = np.inf
    result = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = function(*args)
        best = min(best, time.perf_counter() - t0)
    return best, result


def _csg_solid(segments):
    import manifold3d as mf

    solid = mf.Manifold.sphere(1.0, segments) - mf.Manifold.cube([1.2, 1.2, 1.2], True).translate(
        [0.6, 0.6, 0.6])
    solid = solid + mf.Manifold.cylinder(2.5, 0.4, 0.4, segments // 2).translate([0, 0, -1.25])
    mesh = solid.to_mesh()
    return (np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
            np.asarray(mesh.tri_verts, dtype=np.int64))


def _meshes(quick, levels=None):
    import trimesh

    levels = levels or ([5] if quick else [5, 6, 7])
    for level in levels:
        sphere = trimesh.creation.icosphere(level)
        yield f"icosphere {len(sphere.faces) // 1000}k", np.asarray(sphere.vertices), np.asarray(
            sphere.faces, dtype=np.int64)
    v, f = _csg_solid(96 if quick else 256)
    yield f"CSG solid {len(f) // 1000}k", v, f


def _queries(vertices, n, rng):
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    points = rng.uniform(centre - 1.3 * half, centre + 1.3 * half, (n, 3))
    d = rng.normal(size=(n, 3))
    d *= (0.5 * np.linalg.norm(hi - lo)) / np.linalg.norm(d, axis=1)[:, None]
    return points, points + d


def _ours(vertices, faces, points, ends, out):
    from geom.mesh import TriangleMesh

    build, mesh = _timed(TriangleMesh, vertices, faces, repeat=2)
    out["build s"] = build
    assert mesh.is_closed
    few = points[:64]
    compile_times = {}
    for name, call in (
        ("closest point", lambda p, e: mesh.closest_point(p)),
        ("signed distance", lambda p, e: mesh.signed_distance(p)),
        ("contains", lambda p, e: mesh.contains(p)),
        ("segments", lambda p, e: mesh.intersect_segments(p, e)),
    ):
        first, _ = _timed(call, few, ends[:64])
        compile_times[name] = first
        seconds, _ = _timed(call, points, ends, repeat=5)
        out[name] = len(points) / seconds
    return mesh, compile_times


def _open3d(vertices, faces, points, ends, out):
    try:
        import open3d as o3d
    except Exception as error:  # noqa: BLE001 - a peer that cannot load is skipped
        print(f"  open3d skipped: {error}")
        return
    scene = o3d.t.geometry.RaycastingScene()
    t0 = time.perf_counter()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(faces.astype(np.uint32)))
    p = o3d.core.Tensor(points.astype(np.float32))
    scene.compute_closest_points(p[:8])  # Open3D builds its BVH lazily on the first query
    out["build s"] = time.perf_counter() - t0
    rays = o3d.core.Tensor(np.hstack([points, ends - points]).astype(np.float32))
    for name, call in (
        ("closest point", lambda: scene.compute_closest_points(p)),
        ("signed distance", lambda: scene.compute_signed_distance(p)),
        ("contains", lambda: scene.compute_occupancy(p)),
        ("segments", lambda: scene.cast_rays(rays)),
    ):
        seconds, _ = _timed(call, repeat=5)
        out[name] = len(points) / seconds


def _igl(vertices, faces, points, out):
    try:
        import igl
    except Exception as error:  # noqa: BLE001
        print(f"  libigl skipped: {error}")
        return
    f = faces.astype(np.int64)
    seconds, _ = _timed(igl.signed_distance, points, vertices, f)
    out["signed distance"] = len(points) / seconds


def _trimesh(vertices, faces, points, ends, out, n_sub):
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    p = points[:n_sub]
    seconds, _ = _timed(trimesh.proximity.closest_point, mesh, p)
    out["closest point"] = n_sub / seconds
    seconds, _ = _timed(trimesh.proximity.signed_distance, mesh, p)
    out["signed distance"] = n_sub / seconds
    seconds, _ = _timed(mesh.contains, p)
    out["contains"] = n_sub / seconds
    seconds, _ = _timed(mesh.ray.intersects_first, p, ends[:n_sub] - p)
    out["segments"] = n_sub / seconds


def _fcl(vertices, faces, points, out, n_sub):
    try:
        import fcl
    except Exception as error:  # noqa: BLE001
        print(f"  python-fcl skipped: {error}")
        return
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(vertices, faces)
    model.endModel()
    body = fcl.CollisionObject(model, fcl.Transform())
    sphere = fcl.Sphere(1e-9)
    request = fcl.DistanceRequest()

    def loop():
        for x in points[:n_sub]:
            probe = fcl.CollisionObject(sphere, fcl.Transform(x))
            fcl.distance(body, probe, request, fcl.DistanceResult())

    seconds, _ = _timed(loop)
    out["closest point"] = n_sub / seconds


QUERIES = ("closest point", "signed distance", "contains", "segments")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, short run")
    parser.add_argument("--points", type=int, default=None, help="query points per mesh")
    parser.add_argument("--levels", type=int, nargs="*", default=None,
                        help="icosphere subdivision levels (default 5 6 7; --quick: 5)")
    parser.add_argument("--no-csg", action="store_true", help="skip the CSG solid")
    args = parser.parse_args()
    n = args.points or (100_000 if args.quick else 1_000_000)
    n_slow = 1_000 if args.quick else 3_000
    rng = np.random.default_rng(0)
    import numba

    print(f"bench_mesh: {n} points per mesh, numba threads {numba.get_num_threads()}")
    for label, vertices, faces in _meshes(args.quick, args.levels):
        if args.no_csg and label.startswith("CSG"):
            continue
        points, ends = _queries(vertices, n, rng)
        results = {lib: {} for lib in ("geom", "open3d", "libigl", "trimesh", "fcl")}
        _, compile_times = _ours(vertices, faces, points, ends, results["geom"])
        _open3d(vertices, faces, points, ends, results["open3d"])
        _igl(vertices, faces, points[: max(n // 10, 1000)], results["libigl"])
        # trimesh's proximity queries hold (points x candidate faces) arrays: 3000 points
        # on the 320k-face sphere took over 20 GB, so its subsample shrinks with the mesh
        _trimesh(vertices, faces, points, ends, results["trimesh"],
                 max(100, min(n_slow, n_slow * 20480 // len(faces))))
        _fcl(vertices, faces, points, results["fcl"], n_slow // 4)
        print(f"\n{label} ({len(faces)} faces)   queries/s, and geom / peer")
        print(f"  {'query':16s} {'geom':>11s} {'first call s':>13s}" + "".join(
            f" {lib:>20s}" for lib in ("open3d", "libigl", "trimesh", "fcl")))
        for q in QUERIES:
            ours = results["geom"][q]
            row = f"  {q:16s} {ours:11.3g} {compile_times[q]:13.3f}"
            for lib in ("open3d", "libigl", "trimesh", "fcl"):
                theirs = results[lib].get(q)
                if theirs is None:
                    row += f" {'-':>20s}"
                else:
                    row += f" {theirs:10.3g} ({ours / theirs:6.2f}x)"
            print(row)
        print(f"  build s: geom {results['geom']['build s']:.3f}"
              + (f", open3d {results['open3d']['build s']:.3f}" if "build s" in results["open3d"]
                 else ""))
    if not args.quick:
        import trimesh

        from geom.mesh import TriangleMesh

        big = trimesh.creation.icosphere(8)
        v, f = np.asarray(big.vertices), np.asarray(big.faces, dtype=np.int64)
        seconds, _ = _timed(TriangleMesh, v, f, repeat=2)
        print(f"\nbuild of a {len(f)}-face mesh: {seconds:.3f} s")


if __name__ == "__main__":
    main()
