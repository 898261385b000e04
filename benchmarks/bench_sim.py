"""Particle-steps per second of sim.step with a mesh and a heightfield collider.

For each collider (a ~20k-face icosphere mesh and the terrain heightfield) this
times, over the same particles falling under gravity:

- ``free``: ``sim.step`` without colliders (the integrator alone);
- ``collide``: ``sim.step`` with the collider, with ``verify=False`` (the default
  for these exact shapes: trusting the crossings, no final ``contains`` pass) and
  with ``verify=True`` (one extra ``contains`` over all particles per step);
- ``one query``: one batched ``shape.intersect_segments(x0, x1)`` over the
  same paths;

and reports particle-steps per second, the share of the step spent inside the
shape's queries (instrumented), and the goal ratio
``(collide - free) / one query`` (goal: <= 1.5).

``moving`` (issue 14): the same particles against the icosphere mesh at rest, rotating
(a rigid ``motion``, 0.5 rad/s about its vertical axis) and deforming (the breathing
sphere, vertices ``c + (v - c) (1 + 0.3 sin t)``), the three stepped in turn (round robin,
so that load on a shared machine hits all three alike); it reports each step's median
time, particle-steps per second and the ratio moving / static (goal: <= 2), and the
static collider's particle-steps per second (issue 17's goal: >= 5M with 100k
particles).

    /work/venv/bin/python benchmarks/bench_sim.py [--quick] [--particles N] [--steps K]
        [--only mesh heightfield sphere moving]

On a machine shared by many processes, run with NUMBA_NUM_THREADS=1 as well: each
parallel numba region then starts in microseconds instead of the tens of
milliseconds two contended threads can take, which otherwise dominates the small
follow-up queries over the particles that hit.
"""

import argparse
import time
from pathlib import Path

import numpy as np

import geom
import sim

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"
QUERIES = ("intersect_segments", "contains", "signed_distance", "normal", "closest_point")


class Timer:
    """Wraps a shape's public queries (instance attributes) and sums their time."""

    def __init__(self, shape):
        self.total = 0.0
        self.calls = {name: 0 for name in QUERIES}
        for name in QUERIES:
            method = getattr(shape, name)

            def timed(*args, _method=method, _name=name):
                start = time.perf_counter()
                try:
                    return _method(*args)
                finally:
                    self.total += time.perf_counter() - start
                    self.calls[_name] += 1

            setattr(shape, name, timed)


def make_mesh():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=2.0)
    vertices = np.asarray(sphere.vertices) + [5.0, 1.0, 5.0]
    return geom.TriangleMesh(vertices, np.asarray(sphere.faces)), "icosphere(5) mesh"


def make_sphere():
    return geom.Sphere((5.0, 1.0, 5.0), 2.0), "analytic sphere"


def make_heightfield():
    field = geom.Heightfield.from_image(FIXTURES / "terrain.png", spacing=10.0 / 128,
                                        height_scale=2.5)
    return field, "terrain heightfield 129x129"


def particles(n, rng, shape):
    """Particles over the 10 x 10 footprint, outside the shape, some falling into it."""
    x = np.column_stack([rng.uniform(0.5, 9.5, n), rng.uniform(0.0, 4.0, n),
                         rng.uniform(0.5, 9.5, n)])
    inside = shape.contains(x)
    x[inside, 1] += 4.0  # lift the ones that start inside
    x = x[~shape.contains(x)]
    return x, rng.normal(scale=1.0, size=x.shape) + [0, -3.0, 0]


def run_steps(system, state, dt, steps, colliders):
    """Median wall time of one step (the machine is shared: medians resist noise)."""
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        state = sim.step(system, state, dt, colliders=colliders)
        times.append(time.perf_counter() - start)
    run_steps.mean = float(np.mean(times))
    return float(np.median(times)), state


def bench(make, n, steps, dt, rng):
    shape, name = make()
    x, v = particles(n, rng, shape)
    n = x.shape[0]
    system = sim.SecondOrder([sim.Gravity((0.0, -9.81, 0.0))])
    state = sim.State(x, v)
    # Warm up the kernels (numba compile/cache load).
    sim.step(system, state, dt, colliders=[sim.Collider(shape, 0.5, 0.3)])
    free, _ = run_steps(system, state, dt, steps, ())
    rows = []
    for verify in (True, False):
        timed_shape, _ = make()
        timer = Timer(timed_shape)
        collider = sim.Collider(timed_shape, 0.5, 0.3, verify=verify)
        sim.step(system, state, dt, colliders=[collider])
        timer.total = 0.0
        timer.calls = dict.fromkeys(QUERIES, 0)
        # Step once without timing to get a state in contact, then time.
        per_step, final = run_steps(system, state, dt, steps, [collider])
        geometry = timer.total / run_steps.mean / steps  # share of the mean step
        calls = {k: c / steps for k, c in timer.calls.items() if c}
        rows.append((verify, per_step, geometry, calls))
    # One batched intersect_segments call over the same paths.
    moved = sim.step(system, state, dt)
    shape.intersect_segments(state.x, moved.x)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        shape.intersect_segments(state.x, moved.x)
        times.append(time.perf_counter() - start)
    query = float(np.median(times))
    print(f"\n{name}: {n} particles, dt = {dt}, {steps} timed steps")
    print(f"  free step (no colliders)        {free * 1e3:8.2f} ms   "
          f"{n / free / 1e6:6.2f} M particle-steps/s")
    print(f"  one intersect_segments call     {query * 1e3:8.2f} ms")
    for verify, per_step, geometry, calls in rows:
        ratio = (per_step - free) / query
        label = "verify=True " if verify else "verify=False (default)"
        print(f"  collide {label:22s}  {per_step * 1e3:8.2f} ms   "
              f"{n / per_step / 1e6:6.2f} M particle-steps/s   "
              f"geometry queries {100 * geometry:4.1f}% of the step   "
              f"(collide - free) / query = {ratio:4.2f}")
        print("      queries per step: "
              + ", ".join(f"{k} {c:g}" for k, c in calls.items()))


def bench_moving(n, steps, dt, rng):
    shape, name = make_mesh()
    base = np.asarray(shape.vertices)
    centre = np.array([5.0, 1.0, 5.0])
    x, v = particles(n, rng, shape)
    n = x.shape[0]

    def rotating(t):
        c, s = np.cos(0.5 * t), np.sin(0.5 * t)
        rotation = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return rotation, centre - rotation @ centre

    def breathing(t):
        return centre + (base - centre) * (1.0 + 0.3 * np.sin(t))

    system = sim.SecondOrder([sim.Gravity((0.0, -9.81, 0.0))])
    runs = {"static": None, "rotating": rotating, "deforming": breathing}
    colliders = {label: [sim.Collider(make_mesh()[0], 0.5, 0.3, motion=motion)]
                 for label, motion in runs.items()}
    states = {}
    for label, c in colliders.items():  # warm-up, and a state known to be clear of c
        states[label] = sim.step(system, sim.State(x, v), dt, colliders=c)
    times = {label: [] for label in runs}
    for _ in range(steps):
        for label, c in colliders.items():
            start = time.perf_counter()
            states[label] = sim.step(system, states[label], dt, colliders=c)
            times[label].append(time.perf_counter() - start)
    static = float(np.median(times["static"]))
    print(f"\nmoving {name} ({shape.faces.shape[0]} faces): {n} particles, dt = {dt}, "
          f"{steps} timed steps each, round robin")
    for label in runs:
        per_step = float(np.median(times[label]))
        print(f"  {label:10s} {per_step * 1e3:8.2f} ms   {n / per_step / 1e6:6.2f} M "
              f"particle-steps/s   moving / static = {per_step / static:4.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20k particles, 3 steps")
    parser.add_argument("--particles", type=int, default=None)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--only", nargs="+",
                        choices=("mesh", "heightfield", "sphere", "moving"),
                        help="run only these colliders")
    args = parser.parse_args()
    n = args.particles or (20_000 if args.quick else 100_000)
    steps = args.steps or (3 if args.quick else 10)
    rng = np.random.default_rng(7)
    makers = {"mesh": make_mesh, "heightfield": make_heightfield, "sphere": make_sphere}
    for name in args.only or (*makers, "moving"):
        if name == "moving":
            bench_moving(n, steps, 0.01, rng)
        else:
            bench(makers[name], n, steps, 0.01, rng)


if __name__ == "__main__":
    main()
