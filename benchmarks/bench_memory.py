"""Peak working memory of Implicit point queries on large batches (issue 16, item 10).

    python benchmarks/bench_memory.py [--points 20000000]

For each query, the peak of tracemalloc (NumPy allocations) while it runs, against the
size of its output: the queries run in blocks, so the peak should be the output plus a
constant, whatever the batch.
"""

import argparse
import time
import tracemalloc

import numpy as np

import geom


def torus(points):
    ring = np.hypot(points[:, 0], points[:, 2]) - 1.0
    return np.hypot(ring, points[:, 1]) - 0.3


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=20_000_000)
    args = parser.parse_args()
    shape = geom.Implicit(torus, bounds=([-1.5] * 3, [1.5] * 3))
    points = np.random.default_rng(3).uniform(-1.5, 1.5, (args.points, 3))
    print(f"{args.points:.2e} points, input {points.nbytes / 1e6:.0f} MB")
    for name, query in (("signed_distance", shape.signed_distance),
                        ("contains", shape.contains), ("normal", shape.normal)):
        tracemalloc.start()
        start = time.perf_counter()
        result = query(points)
        seconds = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"{name:16s} output {result.nbytes / 1e6:7.0f} MB   peak {peak / 1e6:7.0f} MB   "
              f"(peak - output {(peak - result.nbytes) / 1e6:5.0f} MB)   {seconds:6.1f} s")
        del result


if __name__ == "__main__":
    main()
