"""Benchmark geom.TriangleMesh against Open3D, FCPW, Embree, libigl (and trimesh, python-fcl).

Usage::

    python benchmarks/bench_mesh.py            # icospheres 20k/82k/328k, bunny, CSG; 200k queries
    python benchmarks/bench_mesh.py --quick    # 20k icosphere, bunny, small CSG; 50k queries
    python benchmarks/bench_mesh.py --levels 7 --meshes   # the 328k icosphere alone

Queries per second for closest point and signed distance (on points uniform in 1.2x the
mesh's bounds, and near the surface: surface samples moved by a Gaussian of 1% of the
diagonal, as signed-distance datasets are sampled), contains (closed meshes) and the first
crossing of segments (random directions, half the diagonal and the whole diagonal long).
Meshes: icospheres, the Stanford bunny (open, from ``fixtures/``) and a closed CSG solid
(a box minus ten spheres, made with manifold3d). Every library runs on every core it uses
by default (numba threads for geom); Embree through embreex runs on one thread. The first
call of each geom kernel compiles it (numba, cached on disk afterwards): reported apart
from the steady state, with the build times.

Peers: Open3D ``RaycastingScene`` (float32, Embree inside: compute_closest_points,
compute_signed_distance, compute_occupancy, cast_rays), FCPW ``scene_3D`` (float32,
vectorised BVH: find_closest_points, contains, intersect), Embree through embreex
(segments), libigl ``signed_distance`` (on a tenth of the points); with ``--slow-peers``
also trimesh and python-fcl (per-point loop) on subsamples. Inputs are converted to the
peers' float32 layouts before timing. Open3D's wheel needs the system library
``libusb-1.0-0``; a peer that fails to import is skipped.

geom is exact (exact predicates for contains and segments, float64 closest points) where
the peers work in float32 and decide by floating point.
"""

import argparse
import time

import numpy as np


def _peer(module, label):
    """The peer's module, or None (with a note) when it cannot be imported."""
    import importlib

    try:
        return importlib.import_module(module)
    except Exception as error:  # noqa: BLE001 - a peer that cannot load is skipped
        print(f"  {label} skipped: {error}")
        return None


def _timed(function, *args, repeat=1):
    best = np.inf
    result = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = function(*args)
        best = min(best, time.perf_counter() - t0)
    return best, result


def _box_minus_spheres(segments):
    """A box minus ten spheres (manifold3d), the closed CSG solid of the issues."""
    import manifold3d as mf

    rng = np.random.default_rng(7)
    solid = mf.Manifold.cube([2.0, 2.0, 2.0], True)
    centres, radii = rng.uniform(-1.0, 1.0, (10, 3)), rng.uniform(0.25, 0.5, 10)
    for centre, radius in zip(centres, radii, strict=True):
        solid = solid - mf.Manifold.sphere(float(radius), segments).translate(centre.tolist())
    mesh = solid.to_mesh()
    return (np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
            np.asarray(mesh.tri_verts, dtype=np.int64))


def _meshes(quick, levels=None, names=None):
    """``(label, vertices, faces)`` for the benchmark's meshes."""
    import pathlib

    import trimesh

    levels = levels if levels is not None else ([5] if quick else [5, 6, 7])
    for level in levels:
        sphere = trimesh.creation.icosphere(level)
        yield f"icosphere {len(sphere.faces) // 1000}k", np.asarray(sphere.vertices), np.asarray(
            sphere.faces, dtype=np.int64)
    if "bunny" in names:
        bunny = trimesh.load(pathlib.Path(__file__).parents[1] / "fixtures" / "bunny.ply",
                             process=False)
        yield (f"bunny {len(bunny.faces) // 1000}k (open)", np.asarray(bunny.vertices, float),
               np.asarray(bunny.faces, dtype=np.int64))
    if "csg" in names:
        v, f = _box_minus_spheres(48 if quick else 100)
        yield f"CSG box-10 spheres {len(f) // 1000}k", v, f


def _queries(vertices, faces, n, rng):
    """Query points (uniform in 1.2x the bounds, and near the surface) and segment ends.

    Near the surface: uniform surface samples moved by a Gaussian of 1% of the bounding
    box's diagonal (how signed-distance datasets are sampled). Segments start at the
    uniform points, in random directions, half the diagonal long and the whole diagonal
    long.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    diagonal = float(np.linalg.norm(hi - lo))
    uniform = rng.uniform(centre - 1.2 * half, centre + 1.2 * half, (n, 3))
    corners = vertices[faces]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                   corners[:, 2] - corners[:, 0]), axis=1)
    chosen = rng.choice(len(faces), n, p=area / area.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    c = corners[chosen]
    near = (c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0])
            + rng.normal(scale=0.01 * diagonal, size=(n, 3)))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return {"uniform": uniform, "near": near,
            "ends half": uniform + 0.5 * diagonal * d, "ends long": uniform + diagonal * d}


ROWS = (  # (row label, query kind, points, segment ends)
    ("closest point, uniform", "closest point", "uniform", None),
    ("closest point, near", "closest point", "near", None),
    ("signed distance, uniform", "signed distance", "uniform", None),
    ("signed distance, near", "signed distance", "near", None),
    ("contains", "contains", "uniform", None),
    ("segments, half diagonal", "segments", "uniform", "ends half"),
    ("segments, diagonal", "segments", "uniform", "ends long"),
)
PEERS = ("open3d", "fcpw", "embree", "libigl", "trimesh", "fcl")


def _run_rows(calls, queries, out, n_sub=None, repeat=3, closed=True):
    """Queries per second of each row whose kind is in ``calls`` (kind -> f(points, ends))."""
    for row, kind, points, ends in ROWS:
        if kind not in calls or (kind == "contains" and not closed):
            continue
        p = queries[points][:n_sub]
        e = None if ends is None else queries[ends][:n_sub]
        seconds, _ = _timed(calls[kind], p, e, repeat=repeat)
        out[row] = len(p) / seconds


def _ours(vertices, faces, queries, out):
    from geom.mesh import TriangleMesh

    build, mesh = _timed(TriangleMesh, vertices, faces, repeat=2)
    out["build s"] = build
    calls = {
        "closest point": lambda p, e: mesh.closest_point(p),
        "signed distance": lambda p, e: mesh.signed_distance(p),
        "contains": lambda p, e: mesh.contains(p),
        "segments": lambda p, e: mesh.intersect_segments(p, e),
    }
    first = {}
    for kind, call in calls.items():  # the first call compiles (or loads from the cache)
        first[kind], _ = _timed(call, queries["uniform"][:64], queries["ends half"][:64])
    _run_rows(calls, queries, out, repeat=5, closed=mesh.is_closed)
    return mesh, first


def _open3d(vertices, faces, queries, out, closed):
    o3d = _peer("open3d", "open3d")
    if o3d is None:
        return
    scene = o3d.t.geometry.RaycastingScene()
    t0 = time.perf_counter()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(faces.astype(np.uint32)))
    scene.compute_closest_points(o3d.core.Tensor(queries["uniform"][:8].astype(np.float32)))
    out["build s"] = time.perf_counter() - t0  # (Open3D builds its BVH on the first query)

    def tensor(p):
        return o3d.core.Tensor(p.astype(np.float32))

    def rays(p, e):  # Open3D's t is in units of the direction: a segment is t <= 1
        return o3d.core.Tensor(np.hstack([p, e - p]).astype(np.float32))

    prepared = {key: tensor(value) for key, value in queries.items() if key in ("uniform", "near")}
    prepared.update({key: rays(queries["uniform"], queries[key])
                     for key in ("ends half", "ends long")})
    calls = {
        "closest point": lambda p, e: scene.compute_closest_points(p),
        "signed distance": lambda p, e: scene.compute_signed_distance(p),
        "contains": lambda p, e: scene.compute_occupancy(p),
        "segments": lambda p, e: scene.cast_rays(e),
    }
    # conversions to float32 tensors are made before timing: only the queries are timed
    _run_rows(calls, prepared, out, closed=closed)


def _fcpw(vertices, faces, queries, out, closed):
    fcpw = _peer("fcpw", "fcpw")
    if fcpw is None:
        return
    t0 = time.perf_counter()
    scene = fcpw.scene_3D()
    scene.set_object_count(1)
    scene.set_object_vertices(vertices.astype(np.float32), 0)
    scene.set_object_triangles(faces.astype(np.int32), 0)
    scene.build(fcpw.aggregate_type.bvh_surface_area, True)
    out["build s"] = time.perf_counter() - t0

    def closest(p, e):
        interactions = fcpw.interaction_3D_list()
        scene.find_closest_points(p, np.full(len(p), np.inf, np.float32), interactions)
        return interactions

    def contains(p, e):
        result = np.empty(len(p), np.int32)
        scene.contains(p, result)
        return result

    def segments(p, e):
        origins, directions, lengths = e
        interactions = fcpw.interaction_3D_list()
        scene.intersect(origins, directions, lengths, interactions)
        return interactions

    prepared = {key: np.asfortranarray(queries[key], np.float32) for key in ("uniform", "near")}
    for key in ("ends half", "ends long"):
        d = queries[key] - queries["uniform"]
        length = np.linalg.norm(d, axis=1)
        prepared[key] = (prepared["uniform"], np.asfortranarray(d / length[:, None], np.float32),
                         length.astype(np.float32))
    # FCPW's signed distance is its closest point plus contains: timed as closest point only
    calls = {"closest point": closest, "contains": contains, "segments": segments}
    _run_rows(calls, prepared, out, closed=closed)


def _embree(vertices, faces, queries, out):
    """Embree through embreex (float32, one thread): first hits only."""
    embreex = _peer("embreex", "embreex")
    if embreex is None:
        return
    from embreex import mesh_construction, rtcore_scene
    scene = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(scene, vertices[faces].astype(np.float32))

    def segments(p, e):
        d = e - p
        length = np.linalg.norm(d, axis=1)
        return scene.run(p.astype(np.float32), (d / length[:, None]).astype(np.float32),
                         dists=length.astype(np.float32))

    _run_rows({"segments": segments}, queries, out)


def _igl(vertices, faces, queries, out):
    igl = _peer("igl", "libigl")
    if igl is None:
        return
    f = faces.astype(np.int64)
    n_sub = max(len(queries["uniform"]) // 10, 1000)
    _run_rows({"signed distance": lambda p, e: igl.signed_distance(p, vertices, f)},
              queries, out, n_sub=n_sub, repeat=1)


def _trimesh(vertices, faces, queries, out, n_sub, closed):
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    calls = {
        "closest point": lambda p, e: trimesh.proximity.closest_point(mesh, p),
        "signed distance": lambda p, e: trimesh.proximity.signed_distance(mesh, p),
        "contains": lambda p, e: mesh.contains(p),
        "segments": lambda p, e: mesh.ray.intersects_first(p, e - p),
    }
    _run_rows(calls, queries, out, n_sub=n_sub, repeat=1, closed=closed)


def _fcl(vertices, faces, queries, out, n_sub):
    fcl = _peer("fcl", "python-fcl")
    if fcl is None:
        return
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(vertices, faces)
    model.endModel()
    body = fcl.CollisionObject(model, fcl.Transform())
    sphere = fcl.Sphere(1e-9)
    request = fcl.DistanceRequest()

    def loop(p, e):
        for x in p:
            probe = fcl.CollisionObject(sphere, fcl.Transform(x))
            fcl.distance(body, probe, request, fcl.DistanceResult())

    _run_rows({"closest point": loop}, queries, out, n_sub=n_sub, repeat=1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, short run")
    parser.add_argument("--points", type=int, default=None,
                        help="queries per mesh (default 200000; --quick: 50000)")
    parser.add_argument("--levels", type=int, nargs="*", default=None,
                        help="icosphere subdivision levels (default 5 6 7; --quick: 5)")
    parser.add_argument("--meshes", nargs="*", default=["bunny", "csg"],
                        help="other meshes: bunny, csg (default both; none: --meshes)")
    parser.add_argument("--slow-peers", action="store_true",
                        help="also trimesh and python-fcl (on subsamples; slow)")
    parser.add_argument("--peers", nargs="*", default=list(PEERS), help="peers to run")
    args = parser.parse_args()
    n = args.points or (50_000 if args.quick else 200_000)
    n_slow = 1_000 if args.quick else 3_000
    rng = np.random.default_rng(0)
    import numba

    peers = [p for p in args.peers if args.slow_peers or p not in ("trimesh", "fcl")]
    print(f"bench_mesh: {n} queries of each kind per mesh, numba threads "
          f"{numba.get_num_threads()}, peers {' '.join(peers)}")
    for label, vertices, faces in _meshes(args.quick, args.levels, args.meshes):
        queries = _queries(vertices, faces, n, rng)
        results = {lib: {} for lib in ("geom", *PEERS)}
        mesh, first = _ours(vertices, faces, queries, results["geom"])
        closed = mesh.is_closed
        if "open3d" in peers:
            _open3d(vertices, faces, queries, results["open3d"], closed)
        if "fcpw" in peers:
            _fcpw(vertices, faces, queries, results["fcpw"], closed)
        if "embree" in peers:
            _embree(vertices, faces, queries, results["embree"])
        if "libigl" in peers:
            _igl(vertices, faces, queries, results["libigl"])
        if "trimesh" in peers:
            # trimesh's proximity queries hold (points x candidate faces) arrays: 3000
            # points on the 328k-face sphere took over 20 GB, so its subsample shrinks
            _trimesh(vertices, faces, queries, results["trimesh"],
                     max(100, min(n_slow, n_slow * 20480 // len(faces))), closed)
        if "fcl" in peers:
            _fcl(vertices, faces, queries, results["fcl"], n_slow // 4)
        print(f"\n{label} ({len(faces)} faces)   queries/s, and geom / peer")
        print(f"  {'query':25s} {'geom':>9s} {'first s':>8s}" + "".join(
            f" {lib:>19s}" for lib in peers))
        for row, kind, _, _ in ROWS:
            ours = results["geom"].get(row)
            if ours is None:
                continue
            line = f"  {row:25s} {ours:9.3g} {first[kind]:8.3f}"
            for lib in peers:
                theirs = results[lib].get(row)
                line += (f" {'-':>19s}" if theirs is None
                         else f" {theirs:9.3g} ({ours / theirs:5.2f}x)")
            print(line)
        print("  build s: " + ", ".join(f"{lib} {results[lib]['build s']:.3f}"
                                       for lib in ("geom", *peers) if "build s" in results[lib]))
    if not args.quick and args.levels is None:
        import trimesh

        from geom.mesh import TriangleMesh

        big = trimesh.creation.icosphere(8)
        v, f = np.asarray(big.vertices), np.asarray(big.faces, dtype=np.int64)
        seconds, _ = _timed(TriangleMesh, v, f, repeat=2)
        print(f"\nbuild of a {len(f)}-face mesh: {seconds:.3f} s")


if __name__ == "__main__":
    main()
