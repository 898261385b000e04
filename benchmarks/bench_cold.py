"""First use from an empty numba cache: the README snippet and each query kind per shape.

Every case runs in a fresh Python process with its own empty ``NUMBA_CACHE_DIR``, so it
pays every compile that a new user pays. For each case the child process reports the
time to ``import geom``, to build the shape (which may compile construction kernels),
the first call of the query (compiling it) and a second call (the steady state).
A second pass with the same cache folder shows what a later process pays.

    python benchmarks/bench_cold.py [--quick] [--shapes Sphere TriangleMesh ...]
        [--queries contains ...] [--json FILE]

Goals (issue 15): the README snippet in at most 20 s, every first call of a query kind
on any shape in at most 5 s, on a quiet two-core machine.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUERIES = ("contains", "signed_distance", "closest_point", "normal", "intersect_segments")

# How each shape is built in the child (the warm-up's small instances).
SHAPES = {
    "Plane": "geom.Plane([0, 0, 0], [0, 1, 0])",
    "Sphere": "geom.Sphere([0, 0, 0], 1.0)",
    "Box": "geom.Box([0, 0, 0], [1, 0.5, 0.25])",
    "Cylinder": "geom.Cylinder([0, -1, 0], [0, 1, 0], 0.5)",
    "Capsule": "geom.Capsule([0, -1, 0], [0, 1, 0], 0.5)",
    "Heightfield": "geom.Heightfield(np.random.default_rng(0).uniform(0, 1, (65, 65)), "
                   "spacing=(1 / 32, 1 / 32), origin=(-1, -1, -1))",
    "TriangleMesh": f"geom.TriangleMesh.load({str(ROOT / 'fixtures' / 'featuretype.STL')!r})",
    "LevelSet": "geom.LevelSet.from_shape(geom.Sphere([0, 0, 0], 1.0), "
                "([-1.5] * 3, [1.5] * 3), 0.1)",
    "Implicit": "geom.Implicit(lambda p: np.linalg.norm(p, axis=-1) - 1.0, "
                "bounds=([-1.5] * 3, [1.5] * 3))",
}

CHILD = """
import time
start = time.perf_counter()
import numpy as np
import geom
imported = time.perf_counter()
shape = {build}
built = time.perf_counter()
rng = np.random.default_rng(1)
points = rng.uniform(-3, 3, ({n}, 3))
ends = points[::-1].copy()
run = (lambda: shape.{query}(points, ends)) if "{query}" == "intersect_segments" else (
    lambda: shape.{query}(points))
run()
first = time.perf_counter()
run()
second = time.perf_counter()
print(imported - start, built - imported, first - built, second - first)
"""


def readme_snippet():
    text = (ROOT / "README.md").read_text()
    return text.split("```python\n", 1)[1].split("```", 1)[0]


def run_child(code, cache):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, cwd=str(ROOT))
    wall = time.perf_counter() - start
    if result.returncode:
        raise RuntimeError(result.stderr)
    return wall, result.stdout


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="the README snippet and the mesh's queries only")
    parser.add_argument("--shapes", nargs="*", default=None, choices=sorted(SHAPES))
    parser.add_argument("--queries", nargs="*", default=list(QUERIES), choices=QUERIES)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--json", default=None, help="also write the rows here")
    args = parser.parse_args()
    shapes = args.shapes or (["TriangleMesh"] if args.quick else list(SHAPES))
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder) / "readme"
        cold, _ = run_child(readme_snippet(), cache)
        warm, _ = run_child(readme_snippet(), cache)
        rows.append({"case": "README snippet", "cold_s": cold, "warm_s": warm})
        print(f"{'README snippet':40s} cold {cold:7.2f} s   warm {warm:6.2f} s", flush=True)
        for shape in shapes:
            for query in args.queries:
                cache = Path(folder) / f"{shape}-{query}"
                code = CHILD.format(build=SHAPES[shape], query=query, n=args.points)
                cold, out = run_child(code, cache)
                imported, built, first, second = map(float, out.split())
                warm, _ = run_child(code, cache)
                rows.append({"case": f"{shape}.{query}", "cold_s": cold, "warm_s": warm,
                             "import_s": imported, "build_s": built, "first_call_s": first,
                             "second_call_s": second})
                print(f"{shape + '.' + query:40s} cold {cold:7.2f} s   warm {warm:6.2f} s"
                      f"   (build {built:6.2f} s, first call {first:6.2f} s,"
                      f" then {second * 1e3:7.1f} ms)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
