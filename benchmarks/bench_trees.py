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
    """Best wall time of ``repeat`` calls (and that call's CPU time, kept in ``CPU``)."""
    best = (float("inf"), float("inf"))
    result = None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        result = function()
        best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
    LAST_CPU[0] = best[1]
    return best[0], result


LAST_CPU = [0.0]


def row(table, task, ours, theirs, name, ours_cpu=None, theirs_cpu=None):
    ratio = theirs / ours if ours > 0 else float("inf")
    cpu_ratio = None
    if ours_cpu is not None and theirs_cpu is not None and ours_cpu > 0:
        cpu_ratio = theirs_cpu / ours_cpu
    table.append((task, ours, theirs, name, ratio, cpu_ratio))


def timed(function, repeat):
    """(wall, cpu, result) of the best of ``repeat`` calls."""
    wall, result = best_time(function, repeat)
    return wall, LAST_CPU[0], result


def bench_kdtree(table, n, repeat, rng):
    from scipy.spatial import cKDTree

    try:
        from pykdtree.kdtree import KDTree as PyKDTree
    except ImportError:
        PyKDTree = None
    data = rng.random((n, 3))
    queries = rng.random((n, 3))
    warm = geom.KDTree(data[:1000])  # compile every kernel used below
    warm.query(queries[:2000], k=8)
    warm.query(queries[:2000])
    warm.query_pairs(0.05)
    w, c, tree = timed(lambda: geom.KDTree(data), repeat)
    wr, cr, ref = timed(lambda: cKDTree(data), repeat)
    row(table, f"KDTree build n={n:,}", w, wr, "cKDTree", c, cr)
    if PyKDTree is not None:
        wp, cp, pyk = timed(lambda: PyKDTree(data), repeat)
        row(table, f"KDTree build n={n:,}", w, wp, "pykdtree", c, cp)
    for k in (1, 8):
        w, c, (d, _) = timed(lambda k=k: tree.query(queries, k=k), repeat)
        wr, cr, (ds, _) = timed(lambda k=k: ref.query(queries, k=k, workers=-1), repeat)
        assert np.allclose(d, ds, rtol=1e-15, atol=0)
        row(table, f"KDTree query {n:,} pts k={k}", w, wr, "cKDTree(workers=-1)", c, cr)
        if PyKDTree is not None:
            wp, cp, _ = timed(lambda k=k: pyk.query(queries, k=k), repeat)
            row(table, f"KDTree query {n:,} pts k={k}", w, wp, "pykdtree", c, cp)
    r = (10.0 / n / (4.0 / 3.0 * np.pi)) ** (1 / 3)  # about 10 neighbours per point
    w, c, pairs = timed(lambda: tree.query_pairs(r), repeat)
    wr, cr, ref_pairs = timed(lambda: ref.query_pairs(r, output_type="ndarray"), repeat)
    # same rows (ours sorted lexicographically, cKDTree's in no particular order)
    assert np.array_equal(pairs, ref_pairs[np.lexsort((ref_pairs[:, 1], ref_pairs[:, 0]))])
    row(table, f"KDTree query_pairs n={n:,} ({len(pairs):,} pairs)", w, wr, "cKDTree", c, cr)


def bench_aabbtree(table, n, n_queries, repeat, rng):
    centers = rng.random((n, 3))
    half = rng.random((n, 3)) * (0.5 / n ** (1 / 3))
    lower, upper = centers - half, centers + half
    warm = geom.AABBTree(lower[:5000], upper[:5000])  # compile (both build paths, queries)
    warm.query(lower[:2000], upper[:2000])
    w_build, c_build, tree = timed(lambda: geom.AABBTree(lower, upper), repeat)
    qc = rng.random((n_queries, 3))
    qh = 1.0 / n ** (1 / 3)
    qlo, qhi = qc - qh, qc + qh
    w, c, pairs = timed(lambda: tree.query(qlo, qhi), repeat)
    try:
        from rtree import index as rtree_index
    except ImportError:
        row(table, f"AABBTree build n={n:,}", w_build, float("nan"), "rtree missing")
        return
    properties = rtree_index.Property()
    properties.dimension = 3
    stream = ((i, (*lower[i], *upper[i]), None) for i in range(n))
    wr, cr, index = timed(
        lambda: rtree_index.Index(stream, properties=properties, interleaved=True), 1)
    row(table, f"AABBTree build n={n:,} (goal 1M < 1 s)", w_build, wr, "rtree (bulk load)",
        c_build, cr)

    def rtree_query():
        # the batched (vectorized) rtree query: ids and counts per query box
        ids, counts = index.intersection_v(qlo, qhi)
        return int(counts.sum())

    wr, cr, total = timed(rtree_query, 1)
    assert total == len(pairs)
    row(table, f"AABBTree query {n_queries:,} boxes ({len(pairs):,} pairs) n={n:,}", w, wr,
        "rtree intersection_v", c, cr)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100k only")
    parser.add_argument("--repeat", type=int, default=None, help="timed runs per case")
    args = parser.parse_args()
    sizes = [100_000] if args.quick else [100_000, 1_000_000]
    repeat = args.repeat or (1 if args.quick else 3)
    n_queries = 10_000 if args.quick else 100_000
    rng = np.random.default_rng(1)
    table = []
    for n in sizes:
        bench_kdtree(table, n, repeat, rng)
    for n in sizes:
        bench_aabbtree(table, n, n_queries, repeat, rng)
    print(f"cores: {os.cpu_count()}, numba threads: {numba.get_num_threads()}, "
          f"load average: {os.getloadavg()[0]:.1f}")
    print(f"{'task':58s} {'geom [s]':>9s} {'other [s]':>9s}  {'other':22s} {'ratio':>6s} "
          f"{'cpu ratio':>9s}")
    for task, ours, theirs, name, ratio, cpu_ratio in table:
        cpu_text = f"{cpu_ratio:9.2f}" if cpu_ratio is not None else "        -"
        print(f"{task:58s} {ours:9.4f} {theirs:9.4f}  {name:22s} {ratio:6.2f} {cpu_text}")
    print("ratio = other wall time / geom wall time (> 1: geom is faster); cpu ratio: the same")
    print("for process CPU time (all threads), which is less sensitive to a loaded machine")


if __name__ == "__main__":
    main()
