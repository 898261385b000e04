"""Heightfield: segments and closest points on a 1024 x 1024 field, against the same surface.

    python benchmarks/bench_heightfield.py            # 1024 x 1024 samples (2.1M triangles)
    python benchmarks/bench_heightfield.py --quick    # 256 x 256 samples

Peers, in the same run on the same triangles (``Heightfield.mesh_arrays``):

- ``geom.TriangleMesh`` (our own BVH path): ``intersect_segments``, ``closest_point``;
- Open3D ``RaycastingScene``: ``cast_rays`` (rays ``start, end - start``; a hit is
  ``t_hit <= 1``) and ``compute_closest_points`` (float32 inside Open3D).

Prints build times (our pyramid, the mesh's tree, Open3D's scene), first-call (compile) times
apart, queries per second and agreement with our answers.
"""

import argparse
import time

import numpy as np

import geom


def _timed(function, repeat=1):
    best = np.inf
    result = None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def terrain(size):
    """Smooth hills plus some roughness, heights in about [0, 0.3] over the unit square."""
    u = np.linspace(0.0, 1.0, size)
    x, z = np.meshgrid(u, u, indexing="ij")
    rng = np.random.default_rng(1)
    heights = 0.1 * (np.sin(7 * x) * np.cos(5 * z) + 1.0)
    for cx, cz, width, height in rng.uniform([0, 0, 0.03, 0.02], [1, 1, 0.2, 0.1], (12, 4)):
        heights += height * np.exp(-((x - cx) ** 2 + (z - cz) ** 2) / (2 * width**2))
    heights += 0.002 * rng.standard_normal((size, size))
    return heights


def queries(field, n, rng):
    """Half vertical 'rain' segments, half oblique ones from above to below the surface."""
    lower, upper = field.top_bounds()  # bounds() reaches y = -inf (the walls)
    half = n // 2
    rain = rng.uniform(lower, upper, size=(half, 3))
    rain_starts = rain.copy()
    rain_starts[:, 1] = upper[1] + 0.1
    rain_ends = rain.copy()
    rain_ends[:, 1] = lower[1] - 0.1
    oblique_starts = rng.uniform(lower, upper, size=(n - half, 3))
    oblique_starts[:, 1] = upper[1] + 0.05
    oblique_ends = oblique_starts + rng.normal(scale=0.2, size=(n - half, 3))
    oblique_ends[:, 1] = lower[1] - 0.05
    starts = np.vstack([rain_starts, oblique_starts])
    ends = np.vstack([rain_ends, oblique_ends])
    points = rng.uniform(lower - 0.1, upper + 0.1, size=(n, 3))
    return starts, ends, points


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    size = 256 if args.quick else 1024
    n = 100_000 if args.quick else 1_000_000
    rng = np.random.default_rng(0)
    heights = terrain(size)
    spacing = 1.0 / (size - 1)
    print(f"field {size} x {size} ({2 * (size - 1) ** 2} triangles), {n} segments and points, "
          f"numba threads: {__import__('numba').get_num_threads()}")

    first, field = _timed(lambda: geom.Heightfield(heights, spacing=spacing))
    build, field = _timed(lambda: geom.Heightfield(heights, spacing=spacing), repeat=3)
    print(f"Heightfield build (pyramid): {build * 1e3:.1f} ms (first call {first:.2f} s)")
    starts, ends, points = queries(field, n, rng)
    vertices, faces = field.mesh_arrays()

    rows = []
    small = slice(0, 1000)
    compile_hf = _timed(lambda: (field.intersect_segments(starts[small], ends[small]),
                                 field.closest_point(points[small])))[0]
    t_seg, ours = _timed(lambda: field.intersect_segments(starts, ends), repeat=2)
    t_cp, ours_cp = _timed(lambda: field.closest_point(points), repeat=2)
    rows.append(("geom.Heightfield", t_seg, t_cp, "-", "-"))
    print(f"Heightfield first calls (compile): {compile_hf:.2f} s")

    try:
        from geom.mesh import TriangleMesh
    except ImportError as error:
        print(f"geom.TriangleMesh skipped: {error}")
    else:
        t_build, mesh = _timed(lambda: TriangleMesh(vertices, faces))
        compile_mesh = _timed(lambda: (mesh.intersect_segments(starts[small], ends[small]),
                                       mesh.closest_point(points[small])))[0]
        t_seg_m, theirs = _timed(lambda: mesh.intersect_segments(starts, ends), repeat=2)
        t_cp_m, theirs_cp = _timed(lambda: mesh.closest_point(points), repeat=2)
        agree_hit = np.mean(theirs.hit == ours.hit)
        both = theirs.hit & ours.hit
        dt = np.max(np.abs(theirs.t[both] - ours.t[both])) if both.any() else 0.0
        dd = np.max(np.abs(theirs_cp.distance - ours_cp.distance))
        rows.append(("geom.TriangleMesh", t_seg_m, t_cp_m, f"hit {agree_hit:.6f}, |dt| {dt:.1e}",
                     f"|dd| {dd:.1e}"))
        print(f"TriangleMesh build: {t_build:.2f} s, first calls (compile): {compile_mesh:.2f} s")

    try:
        import open3d as o3d
    except ImportError as error:
        print(f"Open3D skipped: {error}")
    else:
        t_build, scene = _timed(lambda: _open3d_scene(o3d, vertices, faces))
        rays = o3d.core.Tensor(np.hstack([starts, ends - starts]).astype(np.float32))
        query = o3d.core.Tensor(points.astype(np.float32))
        scene.cast_rays(rays[:1000])
        scene.compute_closest_points(query[:1000])
        t_seg_o, cast = _timed(lambda: scene.cast_rays(rays), repeat=2)
        t_cp_o, nearest = _timed(lambda: scene.compute_closest_points(query), repeat=2)
        t_hit = cast["t_hit"].numpy().astype(np.float64)
        hit = t_hit <= 1.0
        agree_hit = np.mean(hit == ours.hit)
        both = hit & ours.hit
        dt = np.max(np.abs(t_hit[both] - ours.t[both])) if both.any() else 0.0
        near = nearest["points"].numpy().astype(np.float64)
        dd = np.max(np.abs(np.linalg.norm(points - near, axis=1) - ours_cp.distance))
        rows.append(("Open3D RaycastingScene", t_seg_o, t_cp_o,
                     f"hit {agree_hit:.6f}, |dt| {dt:.1e}", f"|dd| {dd:.1e} (float32)"))
        print(f"Open3D scene build: {t_build:.2f} s")

    print()
    print(f"{'':24s} {'segments/s':>12s} {'x ours':>7s} {'closest/s':>12s} {'x ours':>7s}"
          "   agreement (segments; closest)")
    for name, t_seg_x, t_cp_x, agree_seg, agree_cp in rows:
        print(f"{name:24s} {n / t_seg_x:12.3e} {t_seg_x / t_seg:7.2f} {n / t_cp_x:12.3e} "
              f"{t_cp_x / t_cp:7.2f}   {agree_seg}; {agree_cp}")
    print("('x ours' = their time / our time: above 1 means the heightfield is faster)")


def _open3d_scene(o3d, vertices, faces):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(faces.astype(np.uint32)))
    return scene


if __name__ == "__main__":
    main()
