"""Time ``TriangleMesh.with_vertices`` (tree refit) against building the mesh, in one run.

Usage::

    python benchmarks/bench_refit.py              # a 1M-face sphere (goal: refit <= build / 10)
    python benchmarks/bench_refit.py --quick      # 82k faces

The mesh is an icosphere (trimesh) subdivided to about 1M faces; each refit moves every
vertex (a breathing sphere with noise). Rows: the whole constructor against
``with_vertices`` (boxes and the tree; the face and pseudonormals follow on first use) and
against ``with_vertices`` plus computing those normals, the
tree alone (``build_sah`` against ``refit_nodes_sorted``), and, after a segment query has built the
eight-wide segment tree, ``with_vertices`` refitting it too against building a mesh and its
segment tree. Each timing is the best of ``--repeat`` runs after one warm-up call (numba
compilation excluded); CPU time (all threads) is shown beside wall time, with the machine's
load average, since other processes skew wall times.
"""

import argparse
import itertools
import os
import time

import numba
import numpy as np

import geom
from geom._kernels import bvh as _bvh
from geom._kernels import mesh as _mesh


def timed(function, repeat):
    """(wall, cpu) of the fastest of ``repeat`` calls."""
    best = (float("inf"), float("inf"))
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        function()
        best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
    return best


def sphere(subdivisions):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.intp)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="82k faces instead of 1.3M")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    vertices, faces = sphere(6 if args.quick else 8)
    rng = np.random.default_rng(0)
    frames = [vertices * (1.0 + 0.3 * np.sin(k)) + rng.normal(scale=1e-3, size=vertices.shape)
              for k in range(args.repeat + 1)]

    mesh = geom.TriangleMesh(vertices, faces)  # warm-up: compiles or loads every kernel
    mesh.with_vertices(frames[0]).intersect_segments([0, 0, -5.0], [0, 0, 5.0])
    it = itertools.cycle(frames)
    rows = []

    build = timed(lambda: geom.TriangleMesh(next(it), faces), args.repeat)
    refit = timed(lambda: mesh.with_vertices(next(it)), args.repeat)
    rows.append(("whole mesh (normals deferred)", build, refit))

    def refit_and_normals():
        mesh.with_vertices(next(it)).face_normals  # noqa: B018 - computes the normals

    rows.append(("whole mesh, normals computed", build, timed(refit_and_normals, args.repeat)))

    tree = mesh.face_tree
    lower, upper = mesh.tree.lower, mesh.tree.upper
    node_lower = np.empty_like(tree.node_lower)
    node_upper = np.empty_like(tree.node_upper)
    tree_build = timed(lambda: _bvh.build_sah(lower, upper, 4, numba.get_num_threads()),
                       args.repeat)
    tree_refit = timed(lambda: _bvh.refit_nodes_sorted(
        tree.sorted_lower, tree.sorted_upper, node_lower, node_upper, tree.node_left,
        tree.node_right, tree.node_start, tree.node_count), args.repeat)
    rows.append(("tree only (build_sah / refit_nodes_sorted)", tree_build, tree_refit))

    geometry = timed(lambda: _mesh.face_geometry(mesh.vertices, faces), args.repeat)
    rows.append(("face geometry (both need it)", geometry, geometry))

    mesh.intersect_segments([0, 0, -5.0], [0, 0, 5.0])  # builds the segment tree

    def build_with_segment_tree():
        geom.TriangleMesh(next(it), faces)._first_hit_arrays()

    both_build = timed(build_with_segment_tree, args.repeat)
    both_refit = timed(lambda: mesh.with_vertices(next(it)), args.repeat)
    rows.append(("mesh + segment tree", both_build, both_refit))

    print(f"TriangleMesh: {len(faces):,} faces, {len(vertices):,} vertices; "
          f"{numba.get_num_threads()} threads, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'':38s} {'build wall':>11s} {'cpu':>8s} {'refit wall':>11s} {'cpu':>8s} "
          f"{'build/refit':>12s}")
    for name, (bw, bc), (rw, rc) in rows:
        print(f"{name:38s} {bw:10.3f}s {bc:7.3f}s {rw:10.3f}s {rc:7.3f}s {bw / rw:11.1f}x")
    print("goal: refit of the whole mesh at most 1/10 of its build (build/refit >= 10)")


if __name__ == "__main__":
    main()
