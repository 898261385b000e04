"""Time geom.KDTree and geom.AABBTree against cKDTree, pykdtree and rtree, in one run.

Usage::

    python benchmarks/bench_trees.py            # 100k and 1M points / boxes
    python benchmarks/bench_trees.py --quick    # 100k only, fewer rtree queries

Everything runs on all cores numba and scipy see (cKDTree with ``workers=-1``; pykdtree uses
OpenMP; rtree is single-threaded). Each timing is the best of ``--repeat`` runs after one
warm-up call (numba compilation is excluded). Ratios > 1 mean geom is faster.
"""

import argparse
import os
import time

import numba
import numpy as np

import geom


def best_time(function, repeat):
    times = []
    result = None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def row(table, task, ours, theirs, name):
    ratio = theirs / ours if ours > 0 else float("inf")
    table.append((task, ours, theirs, name, ratio))


def bench_kdtree(table, n, repeat, rng):
    from scipy.spatial import cKDTree

    try:
        from pykdtree.kdtree import KDTree as PyKDTree
    except ImportError:
        PyKDTree = None
    data = rng.random((n, 3))
    queries = rng.random((n, 3))
    geom.KDTree(data[:1000]).query(queries[:10], k=8)  # compile
    t_ours, tree = best_time(lambda: geom.KDTree(data), repeat)
    t_ref, ref = best_time(lambda: cKDTree(data), repeat)
    row(table, f"KDTree build n={n:,}", t_ours, t_ref, "cKDTree")
    if PyKDTree is not None:
        t_py, pyk = best_time(lambda: PyKDTree(data), repeat)
        row(table, f"KDTree build n={n:,}", t_ours, t_py, "pykdtree")
    for k in (1, 8):
        t_ours, (d, _) = best_time(lambda k=k: tree.query(queries, k=k), repeat)
        t_ref, (ds, _) = best_time(lambda k=k: ref.query(queries, k=k, workers=-1), repeat)
        assert np.allclose(d, ds, rtol=1e-15, atol=0)
        row(table, f"KDTree query {n:,} pts k={k}", t_ours, t_ref, "cKDTree(workers=-1)")
        if PyKDTree is not None:
            t_py, _ = best_time(lambda k=k: pyk.query(queries, k=k), repeat)
            row(table, f"KDTree query {n:,} pts k={k}", t_ours, t_py, "pykdtree")
    r = (8.0 / n) ** (1 / 3)  # about 4 pairs per point
    t_ours, pairs = best_time(lambda: tree.query_pairs(r), 1)
    t_ref, ref_pairs = best_time(lambda: ref.query_pairs(r, output_type="ndarray"), 1)
    assert len(pairs) == len(ref_pairs)
    row(table, f"KDTree query_pairs n={n:,} ({len(pairs):,} pairs)", t_ours, t_ref, "cKDTree")


def bench_aabbtree(table, n, n_rtree_queries, repeat, rng):
    centers = rng.random((n, 3))
    half = rng.random((n, 3)) * (0.5 / n ** (1 / 3))
    lower, upper = centers - half, centers + half
    geom.AABBTree(lower[:1000], upper[:1000]).query(lower[:10], upper[:10])  # compile
    t_build, tree = best_time(lambda: geom.AABBTree(lower, upper), repeat)
    table.append((f"AABBTree build n={n:,}", t_build, float("nan"), "(goal 1M < 1 s)", None))
    qc = rng.random((n_rtree_queries, 3))
    qh = 1.0 / n ** (1 / 3)
    qlo, qhi = qc - qh, qc + qh
    t_ours, pairs = best_time(lambda: tree.query(qlo, qhi), repeat)
    try:
        from rtree import index as rtree_index
    except ImportError:
        table.append((f"AABBTree query {n_rtree_queries:,} boxes", t_ours, float("nan"),
                      "rtree missing", None))
        return
    properties = rtree_index.Property()
    properties.dimension = 3
    stream = ((i, (*lower[i], *upper[i]), None) for i in range(n))
    start = time.perf_counter()
    index = rtree_index.Index(stream, properties=properties, interleaved=True)
    t_rtree_build = time.perf_counter() - start
    row(table, f"AABBTree build n={n:,}", t_build, t_rtree_build, "rtree (bulk load)")

    def rtree_query():
        # the batched (vectorized) rtree query: ids and counts per query box
        ids, counts = index.intersection_v(qlo, qhi)
        return int(counts.sum())

    t_ref, total = best_time(rtree_query, 1)
    assert total == len(pairs)
    row(table, f"AABBTree query {n_rtree_queries:,} boxes ({len(pairs):,} pairs) n={n:,}",
        t_ours, t_ref, "rtree intersection_v")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100k only")
    parser.add_argument("--repeat", type=int, default=None, help="timed runs per case")
    args = parser.parse_args()
    sizes = [100_000] if args.quick else [100_000, 1_000_000]
    repeat = args.repeat or (1 if args.quick else 3)
    n_rtree_queries = 10_000 if args.quick else 50_000
    rng = np.random.default_rng(1)
    table = []
    for n in sizes:
        bench_kdtree(table, n, repeat, rng)
    for n in sizes:
        bench_aabbtree(table, n, n_rtree_queries, repeat, rng)
    print(f"cores: {os.cpu_count()}, numba threads: {numba.get_num_threads()}")
    print(f"{'task':58s} {'geom [s]':>9s} {'other [s]':>9s}  {'other':22s} {'ratio':>7s}")
    for task, ours, theirs, name, ratio in table:
        ratio_text = f"{ratio:7.2f}" if ratio is not None else "      -"
        print(f"{task:58s} {ours:9.4f} {theirs:9.4f}  {name:22s} {ratio_text}")
    print("ratio = other time / geom time (> 1: geom is faster)")


if __name__ == "__main__":
    main()
