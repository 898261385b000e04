"""Level-set throughput: signed distance, segments, reinitialisation.

Usage::

    python benchmarks/bench_levelset.py [--quick]

Full run: signed distance over 10M points, 1M segments, reinitialisation of a
256^3 grid. ``--quick``: 2M points, 200k segments, 128^3 grid. Peers in the
same run: scipy's RegularGridInterpolator (trilinear values) and scikit-fmm
(``skfmm.distance``, reinitialisation), when installed. The first call of each
kernel (numba compilation or cache load) is reported apart.
"""

import argparse
import time

import numpy as np

import geom


def timed(function, repeat=3):
    """Best wall-clock time of ``repeat`` calls, the CPU time of that call, the result.

    The CPU time (all threads) shows the cost independent of other load on the
    machine: on a shared machine the wall-clock rate can be far below it.
    """
    best, best_cpu = np.inf, np.inf
    result = None
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = function()
        wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
        if wall < best:
            best, best_cpu = wall, cpu
    return best, best_cpu, result


def sphere_grid(n):
    """A sphere's exact signed distance on an n^3 grid over [-1.5, 1.5]^3."""
    h = 3.0 / (n - 1)
    axis = -1.5 + h * np.arange(n)
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij", sparse=True)
    values = np.sqrt(x * x + y * y + z * z) - 1.0
    return geom.LevelSet(values, [-1.5] * 3, h), h


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes")
    args = parser.parse_args()
    n_points = 2_000_000 if args.quick else 10_000_000
    n_segments = 200_000 if args.quick else 1_000_000
    n_grid = 128 if args.quick else 256
    rng = np.random.default_rng(0)
    rows = []

    level_set, h = sphere_grid(128)
    start = time.perf_counter()
    for count in (10, 5000):  # the serial and the parallel kernels
        warm = rng.uniform(-1.5, 1.5, (count, 3))
        level_set.signed_distance(warm)
        level_set.contains(warm)
        level_set.normal(warm)
        level_set.closest_point(warm)
        level_set.intersect_segments(warm, -warm)
    rows.append(("first calls (compile or cache load)", time.perf_counter() - start, "", ""))

    points = rng.uniform(-1.6, 1.6, (n_points, 3))
    seconds, cpu, _ = timed(lambda: level_set.signed_distance(points))
    rows.append((f"signed_distance, {n_points:,} points, 128^3 grid", seconds,
                 f"{n_points / seconds / 1e6:.1f} M points/s",
                 f"{n_points / cpu / 1e6:.1f} M points per CPU-second"))
    try:
        from scipy.interpolate import RegularGridInterpolator

        axis = level_set.origin[0] + h * np.arange(128)
        interpolator = RegularGridInterpolator((axis, axis, axis), level_set.values,
                                               bounds_error=False, fill_value=None)
        inside = np.clip(points, -1.5, 1.5)
        peer, _, _ = timed(lambda: interpolator(inside), repeat=1)
        rows.append(("  scipy RegularGridInterpolator (values only)", peer,
                     f"{n_points / peer / 1e6:.1f} M points/s", f"ours {peer / seconds:.1f}x"))
    except ImportError:
        pass
    seconds, cpu, _ = timed(lambda: level_set.normal(points))
    rows.append((f"normal, {n_points:,} points", seconds,
                 f"{n_points / seconds / 1e6:.1f} M points/s",
                 f"{n_points / cpu / 1e6:.1f} M points per CPU-second"))

    starts = rng.uniform(-1.5, 1.5, (n_segments, 3))
    ends = rng.uniform(-1.5, 1.5, (n_segments, 3))
    seconds, cpu, hits = timed(lambda: level_set.intersect_segments(starts, ends))
    rows.append((f"intersect_segments, {n_segments:,} random segments (128^3)", seconds,
                 f"{n_segments / seconds / 1e6:.2f} M segments/s",
                 f"{hits.hit.mean():.0%} hit; {n_segments / cpu / 1e6:.2f} M per CPU-second"))
    short = starts + 0.05 * (ends - starts)
    seconds, cpu, _ = timed(lambda: level_set.intersect_segments(starts, short))
    rows.append((f"intersect_segments, {n_segments:,} short segments (|d| ~ 0.1)", seconds,
                 f"{n_segments / seconds / 1e6:.2f} M segments/s",
                 f"{n_segments / cpu / 1e6:.2f} M per CPU-second"))
    closest_points = points[: n_points // 10]
    seconds, _, _ = timed(lambda: level_set.closest_point(closest_points), repeat=1)
    rows.append((f"closest_point, {len(closest_points):,} points", seconds,
                 f"{len(closest_points) / seconds / 1e6:.2f} M points/s", ""))

    grid, h = sphere_grid(n_grid)
    x = grid.origin[0] + h * np.arange(n_grid)
    distorted = geom.LevelSet(grid.values * (1 + 0.5 * x)[:, None, None], grid.origin, h)
    geom.LevelSet(np.asarray(distorted.values[:8, :8, :8]), grid.origin, h).reinitialize()
    seconds, cpu, fixed = timed(distorted.reinitialize, repeat=1)
    error = np.abs(fixed.values - grid.values)[np.abs(grid.values) < 0.3].max()
    rows.append((f"reinitialize {n_grid}^3 (fast sweeping)", seconds,
                 f"{n_grid**3 / seconds / 1e6:.1f} M nodes/s",
                 f"max err {error / h:.2f} h (|phi| < 0.3); CPU {cpu:.2f} s"))
    try:
        import skfmm

        peer, _, reference = timed(lambda: skfmm.distance(distorted.values, dx=h, order=1),
                                   repeat=1)
        peer_error = np.abs(reference - grid.values)[np.abs(grid.values) < 0.3].max()
        rows.append(("  scikit-fmm distance (order 1)", peer,
                     f"{n_grid**3 / peer / 1e6:.1f} M nodes/s",
                     f"max err {peer_error / h:.2f} h; ours {peer / seconds:.2f}x"))
    except ImportError:
        pass

    width = max(len(row[0]) for row in rows)
    print(f"{'case':<{width}}  {'seconds':>9}  {'rate (wall clock)':<22} notes")
    for name, seconds, rate, note in rows:
        print(f"{name:<{width}}  {seconds:9.3f}  {rate:<22} {note}")


if __name__ == "__main__":
    main()
