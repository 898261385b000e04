"""Generalized winding numbers: hierarchical vs exact vs libigl, queries per second.

    python benchmarks/bench_winding.py            # 80k-face icosphere, 100k points
    python benchmarks/bench_winding.py --quick    # 20k faces, 20k points

Times (same machine, every core numba and libigl are given): the build (AABBTree over the
faces plus the cluster moments), the first call (numba compile or cache load) apart from the
steady state, then queries per second of

- geom hierarchical (Barill et al. 2018) at beta = 2 with 1 and 3 expansion terms, and beta = 4;
- geom exact: every face (parallel brute force, on a subset of the points), and hierarchical
  with patch caps (Jacobson et al. 2013: exact, no far-field approximation);
- libigl ``igl.fast_winding_number(V, F, Q)`` (its own tree and expansion; the call rebuilds
  them every time, so its build is inside its time) and ``igl.winding_number`` (exact), if
  importable.

The accuracy columns are the largest and mean ``|w - exact|`` on the exact subset; "bound" is
the largest certified error bound geom returns for that subset.
"""

import argparse
import time

import numpy as np
import trimesh

from geom._kernels.winding import build_winding_data, evaluate_winding
from geom.bvh import AABBTree

try:
    import igl
except ImportError:  # libigl is an optional peer (extra "bench")
    igl = None


def timed(function, repeat=1):
    best = np.inf
    result = None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    subdivisions = 5 if args.quick else 6  # 20480 or 81920 faces
    n_points = 20_000 if args.quick else 100_000
    n_exact = 500 if args.quick else 2_000

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    vertices = np.ascontiguousarray(sphere.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(sphere.faces, dtype=np.intp)
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.5, 1.5, size=(n_points, 3))
    subset = points[:n_exact]
    print(f"icosphere: {len(faces)} faces; {n_points} points uniform in [-1.5, 1.5]^3; "
          f"exact reference on {n_exact} of them")

    def build():
        triangles = vertices[faces]
        tree = AABBTree(triangles.min(axis=1), triangles.max(axis=1))
        return tree, build_winding_data(vertices, faces, tree)

    first_build, _ = timed(build)
    build_seconds, (tree, data) = timed(build, repeat=3)
    first_call, _ = timed(lambda: evaluate_winding(points[:100], vertices, faces, tree, data))
    first_exact, _ = timed(lambda: evaluate_winding(points[:10], vertices, faces, None, None,
                                                    beta=None))
    print(f"build (tree + moments): {build_seconds * 1e3:.1f} ms steady, "
          f"{first_build:.2f} s first (compile/cache)")
    print(f"first call: hierarchical {first_call:.2f} s, exact {first_exact:.2f} s")

    exact_seconds, reference = timed(
        lambda: evaluate_winding(subset, vertices, faces, None, None, beta=None))
    rows = [("geom exact (brute force)", n_exact / exact_seconds, 0.0, 0.0, 0.0)]
    seconds, _ = timed(lambda: evaluate_winding(points, vertices, faces, tree, data, beta=None),
                       repeat=3)
    error = np.abs(evaluate_winding(subset, vertices, faces, tree, data, beta=None) - reference)
    rows.append(("geom exact (tree + caps)", n_points / seconds, error.max(), error.mean(), 0.0))
    for beta, expansion in ((2.0, 1), (2.0, 3), (4.0, 3)):
        seconds, _ = timed(lambda b=beta, e=expansion: evaluate_winding(
            points, vertices, faces, tree, data, beta=b, expansion=e), repeat=3)
        w, bound = evaluate_winding(subset, vertices, faces, tree, data, beta=beta,
                                    return_bound=True, expansion=expansion)
        error = np.abs(w - reference)
        rows.append((f"geom beta={beta:g} expansion={expansion}", n_points / seconds,
                     error.max(), error.mean(), bound.max()))
    if igl is not None:
        faces64 = faces.astype(np.int64)
        igl.fast_winding_number(vertices, faces64, points[:100])  # warm up
        seconds, _ = timed(lambda: igl.fast_winding_number(vertices, faces64, points), repeat=3)
        error = np.abs(igl.fast_winding_number(vertices, faces64, subset) - reference)
        rows.append(("igl.fast_winding_number", n_points / seconds, error.max(), error.mean(),
                     np.nan))
        seconds, w = timed(lambda: igl.winding_number(vertices, faces64, subset))
        error = np.abs(w - reference)
        rows.append(("igl.winding_number (exact)", n_exact / seconds, error.max(), error.mean(),
                     np.nan))
    else:
        print("libigl not importable: its rows are skipped")

    print(f"\n{'method':32s} {'queries/s':>12s} {'max err':>10s} {'mean err':>10s} "
          f"{'bound':>8s}")
    for name, rate, max_error, mean_error, bound in rows:
        print(f"{name:32s} {rate:12.4g} {max_error:10.2e} {mean_error:10.2e} {bound:8.2g}")
    if igl is not None:
        ours = next(rate for name, rate, *_ in rows if name == "geom beta=2 expansion=3")
        peer = next(rate for name, rate, *_ in rows if name == "igl.fast_winding_number")
        print(f"\ngeom (beta=2, expansion=3) / igl.fast_winding_number: {ours / peer:.2f}x")


if __name__ == "__main__":
    main()
