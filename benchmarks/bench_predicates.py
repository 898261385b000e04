"""orient3d throughput and the share of exact fallbacks.

    python benchmarks/bench_predicates.py            # 2,000,000 rows per input kind
    python benchmarks/bench_predicates.py --quick    # 200,000 rows

Three kinds of input: generic (random normal points), near-coplanar floats
(d = a + s (b - a) + r (c - a) rounded, the float filter's worst case) and exactly
coplanar small-integer points (grid meshes: every determinant is exactly 0). For each:
rows per second of the batched ``geom.predicates.orient3d`` (parallel over rows), the cost
of one scalar kernel call in a serial compiled loop, and rows per second of
``orient3d_sos`` (distinct indices), NumPy's inexact ``np.linalg.det`` for scale, how many
rows the static filter could not decide, how many of those the cheap "every float operation
was exact" stage settled, how many Shewchuk's adaptive stages B/C settled, how many needed
full expansion arithmetic, and how many signs the plain float determinant gets wrong.
There is no installed peer with exact predicates to compare. Last, rows per second of the
batched triangle kernels (closest point, exact segment hit, SoS crossing) on random rows.
"""

import argparse
import time

import numpy as np

from geom import predicates, triangle
from geom._jit import njit
from geom._kernels.predicates import (
    _UNKNOWN,
    _orient3d_adapt,
    _orient3d_filter,
    _orient3d_if_float_exact,
    orient3d,
)


@njit(cache=False)
def _stage_counts(a, b, c, d):
    uncertain = 0
    float_exact = 0
    adaptive = 0
    for i in range(a.shape[0]):
        ax, ay, az, bx, by, bz = a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2]
        cx, cy, cz, dx, dy, dz = c[i, 0], c[i, 1], c[i, 2], d[i, 0], d[i, 1], d[i, 2]
        det, errbound, permanent = _orient3d_filter(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)
        if not (det > errbound or -det > errbound):
            uncertain += 1
            sign = _orient3d_if_float_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)[0]
            if sign != _UNKNOWN:
                float_exact += 1
            elif (
                _orient3d_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, permanent)
                != _UNKNOWN
            ):
                adaptive += 1
    return uncertain, float_exact, adaptive


@njit(cache=False)
def _serial_orient3d(a, b, c, d):
    total = 0
    for i in range(a.shape[0]):
        total += orient3d(a[i], b[i], c[i], d[i])
    return total


def inputs(kind, n, rng):
    if kind == "generic":
        return tuple(rng.standard_normal((n, 3)) for _ in range(4))
    if kind == "near-coplanar":
        a, b, c = (rng.uniform(-1, 1, (n, 3)) * 1e3 for _ in range(3))
        s, r = rng.uniform(-1, 2, (2, n, 1))
        return a, b, c, a + s * (b - a) + r * (c - a)
    a, b, c = (rng.integers(-100, 100, (n, 3)).astype(float) for _ in range(3))
    s, r = rng.integers(-3, 4, (2, n, 1))
    return a, b, c, a + s * (b - a) + r * (c - a)


def timed(function, repeat=3):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 200_000 if args.quick else 2_000_000
    rng = np.random.default_rng(1)

    start = time.perf_counter()
    predicates.orient3d(*inputs("generic", 10, rng))
    predicates.orient3d_sos(*inputs("generic", 10, rng), np.arange(4))
    print(f"first calls (compile or cache load): {time.perf_counter() - start:.2f} s")
    print(f"{n} rows per kind\n")
    header = (
        f"{'input':<14} {'orient3d':>12} {'kernel':>9} {'orient3d_sos':>13} {'numpy det':>11} "
        f"{'uncertain':>10} {'float-exact':>12} {'stage B/C':>10} {'expansion':>10} "
        f"{'float wrong':>12}"
    )
    print(header)
    print("-" * len(header))
    indices = np.tile(np.arange(4), (n, 1))
    for kind in ("generic", "near-coplanar", "integer-flat"):
        a, b, c, d = inputs(kind, n, rng)
        t_exact, signs = timed(lambda a=a, b=b, c=c, d=d: predicates.orient3d(a, b, c, d))
        _serial_orient3d(a[:10], b[:10], c[:10], d[:10])
        t_kernel, _ = timed(lambda a=a, b=b, c=c, d=d: _serial_orient3d(a, b, c, d))
        t_sos, _ = timed(lambda a=a, b=b, c=c, d=d: predicates.orient3d_sos(a, b, c, d, indices))
        matrices = np.stack([a - d, b - d, c - d], axis=1)
        t_numpy, dets = timed(lambda m=matrices: np.linalg.det(m))
        uncertain, float_exact, adaptive = _stage_counts(a, b, c, d)
        wrong = np.count_nonzero(np.sign(dets) != signs)
        print(
            f"{kind:<14} {n / t_exact / 1e6:>9.1f} M/s {t_kernel / n * 1e9:>6.0f} ns "
            f"{n / t_sos / 1e6:>10.1f} M/s "
            f"{n / t_numpy / 1e6:>8.1f} M/s {uncertain / n:>10.2%} {float_exact / n:>12.2%} "
            f"{adaptive / n:>10.2%} {(uncertain - float_exact - adaptive) / n:>10.2%} "
            f"{wrong / n:>12.2%}"
        )
    print(
        "\nM/s = million predicates per second through the batched wrapper (validation included,"
        "\nbest of 3, every core numba is given); kernel = ns per scalar orient3d call in a"
        "\nserial compiled loop (what a mesh kernel pays)."
    )

    # the triangle kernels built on them, pairwise over rows (random triangles and segments)
    tris = rng.standard_normal((n, 3, 3))
    starts, ends = rng.standard_normal((2, n, 3))
    idx = np.arange(3 * n).reshape(n, 3)
    triangle.closest_points(starts[:10], tris[:10])
    triangle.intersect_segments(starts[:10], ends[:10], tris[:10])
    triangle.segment_crossings(starts[:10], ends[:10], tris[:10], idx[:10])
    print(f"\n{'triangle kernel (random rows)':<34} {'rate':>12}")
    for name, run in (
        ("closest_points", lambda: triangle.closest_points(starts, tris)),
        ("intersect_segments", lambda: triangle.intersect_segments(starts, ends, tris)),
        ("segment_crossings (SoS)", lambda: triangle.segment_crossings(starts, ends, tris, idx)),
    ):
        seconds, _ = timed(run)
        print(f"{name:<34} {n / seconds / 1e6:>9.1f} M/s")


if __name__ == "__main__":
    main()
