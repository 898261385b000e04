"""``python -m geom warmup [--all]``: compile and cache the kernels ahead of first use.

For container images and CI: every query of every shape kind runs once on a small batch
(the serial kernels) and once on a batch large enough for the parallel ones, so that
later processes load machine code from numba's on-disk cache instead of compiling it.
``--all`` also warms the trees, the predicates, the triangle kernels, level-set
construction and the simulator's integrators and colliders.
"""

import numpy as np

__all__ = ["warmup_cases", "warmup"]

# Above every threshold at which a batched query switches to its parallel kernel.
_LARGE = 25_000
_SMALL = 8


def _octahedron(scale=1.0, shift=(0.0, 0.0, 0.0)):
    vertices = scale * np.array(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
    ) + shift
    faces = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    return vertices, faces


def _shapes(full):
    import geom

    rng = np.random.default_rng(0)
    vertices, faces = _octahedron()
    shapes = {
        "Plane": geom.Plane([0, 0, 0], [0, 1, 0]),
        "Sphere": geom.Sphere([0, 0, 0], 1.0),
        "Box": geom.Box([0, 0, 0], [1, 0.5, 0.25]),
        "Cylinder": geom.Cylinder([0, -1, 0], [0, 1, 0], 0.5),
        "Capsule": geom.Capsule([0, -1, 0], [0, 1, 0], 0.5),
        "Heightfield": geom.Heightfield(rng.uniform(0, 1, (9, 9)), spacing=(0.25, 0.25),
                                        origin=(-1, -1, -1)),
        "TriangleMesh (closed)": geom.TriangleMesh(vertices, faces),
        "TriangleMesh (open)": geom.TriangleMesh(vertices, faces[:6]),
    }
    if full:
        shapes["LevelSet"] = geom.LevelSet.from_shape(
            shapes["Sphere"], ([-1.5] * 3, [1.5] * 3), 0.25
        )
        shapes["Implicit"] = geom.Implicit(
            lambda p: np.linalg.norm(p, axis=-1) - 1.0, bounds=([-1.5] * 3, [1.5] * 3)
        )
    return shapes


def _queries(shape, n):
    rng = np.random.default_rng(1)
    points = rng.uniform(-1.5, 1.5, (n, 3))
    ends = points[::-1].copy()
    return [
        ("contains", lambda: shape.contains(points)),
        ("signed_distance", lambda: shape.signed_distance(points)),
        ("closest_point", lambda: shape.closest_point(points)),
        ("normal", lambda: shape.normal(points)),
        ("intersect_segments", lambda: shape.intersect_segments(points, ends)),
    ]


def _construction():
    # construction kernels that the shapes above do not reach: the cavity test of a closed
    # mesh of several pieces (a hollow octahedron) and the parallel subtrees of a tree of
    # at least 4096 items
    import geom

    vertices, faces = _octahedron()
    inner, _ = _octahedron(0.5)
    geom.TriangleMesh(np.vstack([vertices, inner]), np.vstack([faces, faces + 6]))
    corners = np.random.default_rng(3).uniform(-1, 1, (4096, 3))
    geom.AABBTree(corners, corners + 0.01)


def _extras():
    import geom
    import sim

    rng = np.random.default_rng(2)
    points = rng.uniform(-1, 1, (_LARGE, 3))

    def trees():
        for n in (_SMALL, _LARGE):
            tree = geom.KDTree(points)
            tree.query(points[:n], k=1)
            tree.query(points[:n], k=4)
            tree.query_pairs(0.01)
            boxes = geom.AABBTree(points, points + 0.01)
            boxes.query(points[:n], points[:n] + 0.01)

    def predicates():
        for n in (_SMALL, _LARGE):
            a, b, c, d = (rng.uniform(-1, 1, (n, 3)) for _ in range(4))
            geom.predicates.orient3d(a, b, c, d)

    def simulator():
        state = sim.State(rng.uniform(-1, 1, (_SMALL, 3)) + [0, 2, 0])
        system = sim.SecondOrder([sim.Gravity([0, -9.81, 0]), sim.Drag(0.1)])
        floor = sim.Collider(geom.Plane([0, 0, 0], [0, 1, 0]), restitution=0.5, friction=0.3)
        for method in sim.METHODS:
            sim.step(system, state, 0.01, method=method, colliders=[floor])

    return [("trees", trees), ("predicates", predicates), ("simulator", simulator)]


def warmup_cases(full=False):
    """The ``(label, callable)`` pairs that :func:`warmup` runs, in order."""
    cases = [("TriangleMesh and AABBTree construction", _construction)]
    for name, shape in _shapes(full).items():
        for n in (_SMALL, _LARGE):
            for query, call in _queries(shape, n):
                cases.append((f"{name}.{query} ({'small' if n == _SMALL else 'large'} batch)",
                              call))
    if full:
        cases.extend(_extras())
    return cases


def warmup(full=False, progress=True):
    """Compile and cache the kernels; returns the number of cases run.

    Parameters
    ----------
    full : bool
        Also the trees, predicates, level sets, implicits and the simulator.
    progress : bool
        Show a progress bar on stderr.
    """
    import logging

    from tqdm.auto import tqdm

    logger = logging.getLogger("geom")
    level = logger.level
    logger.setLevel(logging.ERROR)  # the progress bar says what compiles
    try:
        cases = warmup_cases(full)
        with tqdm(total=len(cases), desc="compiling", unit="case", disable=not progress) as bar:
            for label, call in cases:
                bar.set_postfix_str(label, refresh=True)
                call()
                bar.update()
    finally:
        logger.setLevel(level)
    return len(cases)
