"""Hypothesis strategies for geometric shapes and for the queries that are hard for them.

Requires hypothesis (``pip install geomsim[testing]``); :mod:`geom` itself never imports it.

Shapes: :func:`spheres`, :func:`boxes`, :func:`planes`, :func:`cylinders`, :func:`capsules`,
:func:`closed_meshes` (manifold3d solids and CSG, with a requested genus, slivers or
near-coincident faces), :func:`open_meshes`, :func:`triangle_soups`, :func:`triangles`,
:func:`heightfields`, :func:`level_sets` and :func:`posed` (any of them moved rigidly).

Queries: :func:`points_near` (on the surface, one or a few ulps inside and outside, at
given distances, around edges and vertices), :func:`segments_through_features` (through
vertices, along edges, in a face's plane, ending or starting on the surface) and
:func:`grid_aligned` (cases whose exact answer is a simple fraction, with that answer).

Every strategy shrinks towards small, readable examples: coordinates are small multiples
of 1/4 before they are arbitrary floats, rotations shrink to the identity, meshes to a
cube, features to vertex 0 and offsets to none.

Examples
--------
>>> from hypothesis import given
>>> from geom.testing import oracles, strategies as gst
>>> @given(gst.closed_meshes(genus=1).flatmap(lambda m: gst.points_near(m).map(
...     lambda p: (m, p))))
... def test_contains(case):
...     mesh, p = case
...     assert mesh.contains(p) == oracles.contains(mesh, p)[0]
"""

from typing import NamedTuple

import numpy as np

try:
    from hypothesis import strategies as st
except ImportError as error:  # hypothesis is optional: only this module needs it
    raise ImportError(
        "geom.testing.strategies needs hypothesis, which is not installed: "
        "pip install 'geomsim[testing]' (or pip install hypothesis)") from error

import geom

from . import meshes as _meshes

__all__ = [
    "coordinates",
    "vectors",
    "rotations",
    "spheres",
    "boxes",
    "planes",
    "cylinders",
    "capsules",
    "triangles",
    "closed_meshes",
    "open_meshes",
    "triangle_soups",
    "heightfields",
    "level_sets",
    "posed",
    "shapes",
    "points_near",
    "segments_through_features",
    "grid_aligned",
    "GridCase",
]


# ---------------------------------------------------------------------------------------
# numbers


def coordinates(bound=2.0, quarters=True):
    """Floats in ``[-bound, bound]``: first multiples of 1/4 (exact, readable), then any float.

    Shrinks to 0.
    """
    grid = st.integers(-int(4 * bound), int(4 * bound)).map(lambda i: i / 4)
    if not quarters:
        return st.floats(-bound, bound, allow_nan=False, allow_infinity=False)
    return st.one_of(grid, st.floats(-bound, bound, allow_nan=False, allow_infinity=False))


def vectors(bound=2.0, nonzero=False):
    """``(3,)`` float64 arrays of :func:`coordinates`; ``nonzero`` excludes the zero vector."""
    out = st.tuples(*[coordinates(bound)] * 3).map(lambda v: np.array(v, dtype=np.float64))
    return out.filter(lambda v: np.any(v != 0)) if nonzero else out


def _positive(low, high):
    return st.one_of(st.integers(max(1, int(np.ceil(4 * low))), int(4 * high)).map(lambda i: i / 4),
                     st.floats(low, high, allow_nan=False, allow_infinity=False))


def _rotation_from(q):
    # unit quaternion (w, x, y, z) -> rotation matrix (Shoemake 1985)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotations():
    """``(3, 3)`` proper rotations: the identity, axis permutations (exact), then any.

    Shrinks to the identity.
    """
    permutations = st.sampled_from([
        np.eye(3),
        np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    ])
    unit = st.floats(-1, 1, allow_nan=False)
    general = st.tuples(unit, unit, unit, unit).map(np.array).filter(
        lambda q: np.linalg.norm(q) > 0.1).map(_rotation_from)
    return st.one_of(permutations, general)


# ---------------------------------------------------------------------------------------
# primitives


def spheres(bound=2.0, max_radius=2.0):
    """:class:`geom.Sphere` with centre in ``[-bound, bound]^3``.

    Shrinks to radius 1/4 at the origin.
    """
    return st.builds(geom.Sphere, vectors(bound), _positive(0.25, max_radius))


def boxes(bound=2.0, max_half=2.0, rotated=True):
    """:class:`geom.Box`, axis-aligned with dyadic parameters first, then rotated."""
    half = st.tuples(*[_positive(0.25, max_half)] * 3).map(np.array)
    rotation = rotations() if rotated else st.just(np.eye(3))
    return st.builds(geom.Box, vectors(bound), half, rotation)


def planes(bound=2.0):
    """:class:`geom.Plane` through a point of ``[-bound, bound]^3`` with a nonzero normal."""
    return st.builds(geom.Plane, vectors(bound), vectors(1.0, nonzero=True))


def _axes(bound, min_length):
    return st.tuples(vectors(bound), vectors(2.0, nonzero=True)).filter(
        lambda a: np.linalg.norm(a[1]) >= min_length).map(lambda a: (a[0], a[0] + a[1]))


def cylinders(bound=2.0, max_radius=1.5):
    """:class:`geom.Cylinder` (capped) with an axis of length >= 1/4."""
    return st.builds(lambda axis, r: geom.Cylinder(axis[0], axis[1], r), _axes(bound, 0.25),
                     _positive(0.25, max_radius))


def capsules(bound=2.0, max_radius=1.5):
    """:class:`geom.Capsule` with an axis of length >= 1/4."""
    return st.builds(lambda axis, r: geom.Capsule(axis[0], axis[1], r), _axes(bound, 0.25),
                     _positive(0.25, max_radius))


# ---------------------------------------------------------------------------------------
# triangles and meshes


def triangles(bound=10.0, degenerate=True):
    """``(3, 3)`` float64 triangles; with ``degenerate`` also slivers, needles, points and
    collinear ones (a vertex within 1e-300 to 1e-5 of the others' line or point)."""
    coords = st.floats(-bound, bound, allow_nan=False)
    point = st.tuples(coords, coords, coords).map(np.array)
    tiny = st.sampled_from([0.0, 1e-300, 1e-200, 1e-15, 1e-9, 1e-5])
    kinds = ["general", "sliver", "needle", "point", "collinear"] if degenerate else ["general"]

    @st.composite
    def build(draw):
        a, b, c = draw(point), draw(point), draw(point)
        kind = draw(st.sampled_from(kinds))
        if kind == "sliver":  # c close to the line ab
            c = a + draw(st.floats(-1, 2)) * (b - a) + draw(tiny) * c
        elif kind == "needle":  # b close to a
            b = a + draw(tiny) * b
        elif kind == "point":
            b = a.copy()
            c = a.copy()
        elif kind == "collinear":
            c = a + draw(st.floats(-1, 2)) * (b - a)
        return np.array([a, b, c])

    return build()


def _mesh(vertices, faces):
    return geom.TriangleMesh(vertices, faces)


def _drilled_block(genus, segments):
    # a slab with `genus` round holes through it: a closed surface of that genus
    import manifold3d as mf

    width = 1.5 * max(genus, 1) + 0.5
    block = mf.Manifold.cube([width, 1.5, 1.0], True)
    for i in range(genus):
        hole = mf.Manifold.cylinder(2.0, 0.4, 0.4, segments, True)
        block = block - hole.translate([-width / 2 + 1.0 + 1.5 * i, 0.0, 0.0])
    return block


@st.composite
def _convex_part(draw):
    import manifold3d as mf

    kind = draw(st.sampled_from(["cube", "tetrahedron", "sphere", "cylinder"]))
    if kind == "cube":
        size = [draw(_positive(0.5, 2.0)) for _ in range(3)]
        part = mf.Manifold.cube(size, True)
    elif kind == "tetrahedron":
        part = mf.Manifold.tetrahedron()
    elif kind == "sphere":
        part = mf.Manifold.sphere(draw(_positive(0.5, 1.0)), draw(st.integers(8, 24)))
    else:
        part = mf.Manifold.cylinder(draw(_positive(0.5, 2.0)), draw(_positive(0.25, 1.0)), -1.0,
                                    draw(st.integers(3, 16)), True)
    angles = draw(st.tuples(*[st.sampled_from([0.0, 90.0, 45.0, 30.0, 17.0])] * 3))
    return part.rotate(list(angles))


@st.composite
def closed_meshes(draw, genus=None, slivers=False, near_coincident=False, max_parts=3):
    """Closed, consistently oriented :class:`geom.TriangleMesh` from manifold3d.

    Parameters
    ----------
    genus : int or None
        None: a CSG of up to ``max_parts`` convex parts (unions and differences, any genus).
        An int: a slab with that many holes (closed surface of that genus, Euler
        characteristic ``2 - 2 genus``); 0 is a convex part or the union of two that overlap.
    slivers : bool
        Unite the solid with a copy rotated by a tiny angle: long thin triangles along the
        copies' intersection curves.
    near_coincident : bool
        Unite the solid with a copy shifted by 1e-12 to 1e-7: faces almost on top of each
        other (manifold3d may merge some of them).
    max_parts : int
        Number of parts of a CSG (``genus=None``).

    Notes
    -----
    manifold3d's ``genus()`` is checked after each operation, so the requested genus is the
    drawn mesh's genus. Shrinks to a cube.
    """
    if genus is not None and genus < 0:
        raise ValueError(f"genus must be None or a non-negative int, got {genus}")
    if genus is None:
        solid = draw(_convex_part())
        for _ in range(draw(st.integers(0, max_parts - 1))):
            part = draw(_convex_part()).translate(list(draw(vectors(0.75))))
            combined = solid - part if draw(st.booleans()) else solid + part
            if not combined.is_empty():
                solid = combined
    elif genus == 0:
        solid = draw(_convex_part())
        if draw(st.booleans()):
            # two convex solids that both contain the origin: their union is a ball
            solid = solid + draw(_convex_part()).translate(list(draw(vectors(0.25))))
    else:
        solid = _drilled_block(genus, draw(st.integers(4, 12)))
    if slivers:
        angle = draw(st.sampled_from([1e-3, 1e-5, 1e-7]))
        solid = solid + solid.rotate([angle, 2 * angle, 0.0])
    if near_coincident:
        shift = draw(st.sampled_from([1e-7, 1e-9, 1e-12]))
        solid = solid + solid.translate([shift, shift / 2, 0.0])
    if genus is not None and solid.genus() != genus:
        raise AssertionError(f"built genus {solid.genus()} for requested genus {genus}")
    vertices, faces = _meshes.manifold_arrays(solid)
    if draw(st.booleans()):
        vertices = vertices @ draw(rotations()).T + draw(vectors(1.0))
    return _mesh(vertices, faces)


@st.composite
def open_meshes(draw):
    """:class:`geom.TriangleMesh` with a boundary: a triangle, a height patch, or a closed
    mesh with some faces removed (holes). Shrinks to one triangle."""
    kind = draw(st.sampled_from(["triangle", "patch", "punctured"]))
    if kind == "triangle":
        tri = draw(triangles(2.0, degenerate=False).filter(
            lambda t: np.linalg.norm(np.cross(t[1] - t[0], t[2] - t[0])) > 1e-3))
        return _mesh(tri, [[0, 1, 2]])
    if kind == "patch":
        field = draw(heightfields(max_size=4))
        vertices, faces = field.mesh_arrays()
        return _mesh(vertices, faces)
    mesh = draw(closed_meshes(max_parts=2))
    m = mesh.faces.shape[0]
    removed = draw(st.sets(st.integers(0, m - 1), min_size=1, max_size=max(1, min(5, m - 1))))
    keep = np.setdiff1d(np.arange(m), sorted(removed))
    return _mesh(mesh.vertices, mesh.faces[keep])


def triangle_soups(max_triangles=6, degenerate=True):
    """:class:`geom.TriangleMesh` of unconnected triangles (own vertices each), possibly
    crossing and degenerate, within the meshes' supported scale (all zero, or largest
    coordinate at least 2**-100); shrinks to one triangle."""

    def in_scale(tris):
        scale = float(np.max(np.abs(np.concatenate(tris))))
        return scale == 0.0 or scale >= 2.0**-100

    return st.lists(triangles(2.0, degenerate), min_size=1, max_size=max_triangles).filter(
        in_scale).map(
        lambda tris: _mesh(np.concatenate(tris), np.arange(3 * len(tris)).reshape(-1, 3)))


@st.composite
def heightfields(draw, max_size=6):
    """:class:`geom.Heightfield` of 2..max_size nodes per axis: integer half-heights (ties,
    coplanar cells, flat patches) or Gaussian heights; dyadic and other spacings."""
    nx = draw(st.integers(2, max_size))
    nz = draw(st.integers(2, max_size))
    if draw(st.booleans()):  # integer heights: ties, coplanar cells, flat patches
        values = draw(st.lists(st.integers(-3, 3), min_size=nx * nz, max_size=nx * nz))
        heights = 0.5 * np.array(values, dtype=np.float64).reshape(nx, nz)
    else:
        seed = draw(st.integers(0, 2**32 - 1))
        heights = np.random.default_rng(seed).normal(size=(nx, nz))
    spacing = (draw(st.sampled_from([0.25, 0.5, 1.0, 0.3, 1.7])),
               draw(st.sampled_from([0.25, 0.5, 1.0, 0.7, 2.0])))
    origin = draw(st.sampled_from([(0.0, 0.0, 0.0), (-1.0, 0.5, 2.0), (0.1, -0.3, 0.7)]))
    return geom.Heightfield(heights, spacing=spacing, origin=origin)


@st.composite
def level_sets(draw, max_nodes=8):
    """:class:`geom.LevelSet` sampling a sphere's or a box's exact signed distance on a grid
    of an odd number of nodes per axis (3..max_nodes) that covers the solid with a margin;
    the middle node is the solid's centre, so the values change sign."""
    kind = draw(st.sampled_from(["sphere", "box"]))
    n = draw(st.sampled_from(range(3, max(max_nodes, 3) + 1, 2)))
    shape = draw(spheres(0.5, 1.0) if kind == "sphere" else boxes(0.5, 1.0, rotated=False))
    lower, upper = shape.bounds()
    spacing = (upper - lower + 1.0) / (n - 1)
    origin = lower - 0.5
    axes = [origin[k] + spacing[k] * np.arange(n) for k in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = shape.signed_distance(nodes).reshape(n, n, n)
    return geom.LevelSet(values, origin, spacing)


def shapes():
    """Any analytic primitive or small mesh (for properties every Shape must have)."""
    return st.one_of(spheres(), boxes(), capsules(), cylinders(), planes(),
                     closed_meshes(max_parts=2))


def posed(shape_strategy, bound=2.0):
    """Shapes of ``shape_strategy`` moved rigidly by ``shape.posed(rotation, translation)``.

    Needs :meth:`geom.Shape.posed`; raises ``NotImplementedError`` naming it when this
    version of geom lacks it. Shrinks to the identity motion.
    """
    if not hasattr(geom.Shape, "posed"):
        raise NotImplementedError(
            "posed() needs geom.Shape.posed(rotation, translation), which this version of "
            "geom does not have")
    return st.builds(lambda shape, r, t: shape.posed(rotation=r, translation=t),
                     shape_strategy, rotations(), vectors(bound))


# ---------------------------------------------------------------------------------------
# hard queries


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1.0), [0.0, 0.0, 1.0])


class _Features(NamedTuple):
    points: dict  # kind -> (k, 3) anchor points on (or nearest to) the surface
    normals: dict  # kind -> (k, 3) unit outward directions at them


def _mesh_features(mesh):
    v, f = mesh.vertices, mesh.faces
    used = np.unique(f)
    a, b = v[f[:, 0]], v[f[:, 1]]
    edge_normal = _unit(mesh.edge_normals[:, 2])
    centroid = v[f].mean(axis=1)
    return _Features(
        {"vertex": v[used], "edge": (a + b) / 2, "face": centroid},
        {"vertex": _unit(mesh.vertex_normals[used]), "edge": edge_normal,
         "face": _unit(mesh.face_normals)})


def _box_features(box):
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    corners = signs.astype(float)
    edges = np.array([s * (np.arange(3) != k) for s in corners for k in range(3)])
    faces = np.array([s * (np.arange(3) == k) for s in corners[[0, 7]] for k in range(3)])

    def world(local):
        local = np.unique(local, axis=0)
        points = box.center + (local * box.half_extents) @ box.rotation.T
        return points, _unit(local @ box.rotation.T)

    (pc, nc), (pe, ne), (pf, nf) = world(corners), world(edges), world(faces)
    return _Features({"vertex": pc, "edge": pe, "face": pf},
                     {"vertex": nc, "edge": ne, "face": nf})


def _sampled_features(shape):
    # anchors from the shape's own closest points of simple grid points: inputs only, the
    # oracle decides what the answer is
    lower, upper = shape.bounds()
    lower = np.where(np.isfinite(lower), lower, -2.0)
    upper = np.where(np.isfinite(upper), upper, 2.0)
    t = np.linspace(0.0, 1.0, 5)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    q = shape.closest_point(lower - 0.25 + grid * (upper - lower + 0.5)).point
    q = q[np.all(np.isfinite(q), axis=1)]
    normals = _unit(shape.normal(q))
    points = {"face": q}
    directions = {"face": normals}
    if isinstance(shape, geom.Sphere):
        poles = np.concatenate([np.eye(3), -np.eye(3)])
        points["vertex"] = shape.center + shape.radius * poles
        directions["vertex"] = poles
    if isinstance(shape, geom.Heightfield):
        xs, zs = np.meshgrid(shape.xs, shape.zs, indexing="ij")
        nodes = np.column_stack([xs.ravel(), shape.ys.ravel(), zs.ravel()])
        points["vertex"] = nodes
        directions["vertex"] = np.tile([0.0, 1.0, 0.0], (len(nodes), 1))
    return _Features(points, directions)


def _features(shape):
    if isinstance(shape, geom.TriangleMesh):
        return _mesh_features(shape)
    if isinstance(shape, geom.Box):
        return _box_features(shape)
    return _sampled_features(shape)


def _ulp_step(point, direction, steps):
    # `steps` ulps per coordinate towards `direction` (coordinates where it is 0 stay)
    out = point.copy()
    target = np.where(direction > 0, np.inf, -np.inf)
    moving = direction != 0
    for _ in range(steps):
        out[moving] = np.nextafter(out[moving], target[moving])
    return out


def points_near(shape, distances=(1e-12, 1e-6, 1e-3, 0.1), ulps=(1, 2, 4)):
    """Single points ``(3,)`` float64 chosen to be hard for ``shape``.

    Anchors are the shape's vertices, edge midpoints and face points (a mesh's vertices,
    edge midpoints and centroids; a box's corners, edge midpoints and face centres; a
    heightfield's nodes; a sphere's poles; other shapes' closest points of grid points).
    From an anchor, the point is the anchor itself (on the surface up to its rounding), a
    few ulps inside or outside along the outward direction, at one of ``distances``
    inside or outside, or at such a distance in any direction (around edges and vertices).

    Shrinks to vertex 0, on the surface.
    """
    features = _features(shape)
    kinds = [k for k in ("vertex", "edge", "face") if len(features.points.get(k, ())) > 0]
    if not kinds:
        raise ValueError("shape has no surface points to draw queries near")
    scale = 1.0
    lower, upper = shape.bounds()
    if np.all(np.isfinite([lower, upper])):
        scale = max(float(np.max(upper - lower)), 1e-300)
    distances = tuple(float(d) for d in distances)
    if any(d < 0 for d in distances):
        raise ValueError("distances must be non-negative")

    @st.composite
    def build(draw):
        kind = draw(st.sampled_from(kinds))
        anchors = features.points[kind]
        i = draw(st.integers(0, len(anchors) - 1))
        p, n = anchors[i].copy(), features.normals[kind][i]
        mode = draw(st.sampled_from(["on", "ulps", "distance", "around"]))
        side = draw(st.sampled_from([1.0, -1.0]))
        if mode == "ulps":
            return _ulp_step(p, side * n, draw(st.sampled_from(ulps)))
        if mode == "on":
            return p
        d = draw(st.sampled_from(distances)) * scale if distances else 0.0
        if mode == "around":
            n = _unit(draw(vectors(1.0, nonzero=True)))
        return p + side * d * n

    return build()


def _on_face(draw, mesh):
    f = draw(st.integers(0, mesh.faces.shape[0] - 1))
    a, b, c = mesh.vertices[mesh.faces[f]]
    u, v = draw(st.sampled_from([(1 / 3, 1 / 3), (0.5, 0.0), (0.25, 0.25), (0.0, 0.0),
                                 (0.5, 0.5)]))
    return a + u * (b - a) + v * (c - a), mesh.face_normals[f]


def segments_through_features(mesh):
    """``(start (3,), end (3,))`` float64 pairs that are hard for a triangle mesh.

    Through a vertex, along an edge (collinear with it, partly or wholly), through an edge's
    midpoint, within a face's plane, and ending (or starting) on a face. Lengths are a
    simple multiple of the mesh's size, never zero. Shrinks to a segment through vertex 0.
    """
    if not isinstance(mesh, geom.TriangleMesh):
        raise ValueError(f"mesh must be a geom.TriangleMesh, got {type(mesh).__name__}")
    v, f = mesh.vertices, mesh.faces
    size = max(float(np.max(v.max(axis=0) - v.min(axis=0))), 1e-300)
    fraction = st.sampled_from([-0.5, 0.0, 0.25, 0.5, 1.0, 1.5])
    direction = st.tuples(*[st.integers(-2, 2)] * 3).map(np.array).filter(lambda d: d.any())

    @st.composite
    def build(draw):
        kind = draw(st.sampled_from(["vertex", "edge_midpoint", "along_edge", "in_plane",
                                     "ending_on_surface"]))
        length = size * draw(st.sampled_from([1.0, 0.5, 2.0]))
        if kind in ("vertex", "edge_midpoint"):
            face = f[draw(st.integers(0, f.shape[0] - 1))]
            k = draw(st.integers(0, 2))
            p = v[face[k]] if kind == "vertex" else 0.5 * (v[face[k]] + v[face[(k + 1) % 3]])
            d = _unit(draw(direction).astype(float)) * length
            return p - d, p + d
        face = f[draw(st.integers(0, f.shape[0] - 1))]
        a, b, c = v[face]
        if kind == "along_edge":
            lo, hi = draw(fraction), draw(fraction)
            if lo == hi:
                hi = lo + 1.0
            return a + lo * (b - a), a + hi * (b - a)
        if kind == "in_plane":
            s = a + draw(fraction) * (b - a) + draw(fraction) * (c - a)
            e = a + draw(fraction) * (b - a) + draw(fraction) * (c - a)
            return s, e
        p, _ = _on_face(draw, mesh)
        s = p + _unit(draw(direction).astype(float)) * length
        return (p, s) if draw(st.booleans()) else (s, p)

    return build().filter(lambda pair: not np.array_equal(pair[0], pair[1]))


class GridCase(NamedTuple):
    """One query on the cube ``[0, n]^3`` with its exact answer.

    Attributes
    ----------
    shape : geom.TriangleMesh or geom.Box
    query : str
        ``"contains"``, ``"signed_distance"`` or ``"first_hit"``.
    inputs : (3,) float64 point, or a pair of them (start, end)
    expected : bool, or fractions.Fraction, or None (a segment that misses)
    """

    shape: object
    query: str
    inputs: object
    expected: object


def grid_aligned(n=2, shape="mesh", queries=("contains", "signed_distance", "first_hit")):
    """:class:`GridCase` queries on the cube ``[0, n]^3`` with simple-fraction answers.

    Coordinates are multiples of 1/4. ``contains``: any such point; ``signed_distance``: a
    point inside, on the surface, or outside beyond one face only (the answer is a
    coordinate difference); ``first_hit``: axis-parallel segments whose other coordinates are
    strictly inside or outside the cube's cross-section (``t`` a ratio of quarters).

    Parameters
    ----------
    n : int
        Cube size; the mesh is :func:`geom.testing.meshes.grid_cube`.
    shape : {"mesh", "box"}
        The cube as a :class:`geom.TriangleMesh` (integer grid) or a :class:`geom.Box`.
    """
    from fractions import Fraction

    if shape == "mesh":
        solid = geom.TriangleMesh(*_meshes.grid_cube(n))
    elif shape == "box":
        solid = geom.Box([n / 2] * 3, [n / 2] * 3)
    else:
        raise ValueError(f"shape must be 'mesh' or 'box', got {shape!r}")
    quarter = st.integers(-4, 4 * n + 4)
    interior = st.integers(1, 4 * n - 1)
    exterior = st.one_of(st.integers(-4, -1), st.integers(4 * n + 1, 4 * n + 4))

    def point(q):
        return np.array(q, dtype=np.float64) / 4

    @st.composite
    def contains_case(draw):
        q = draw(st.tuples(quarter, quarter, quarter))
        return GridCase(solid, "contains", point(q), all(0 < x < 4 * n for x in q))

    @st.composite
    def distance_case(draw):
        q = list(draw(st.tuples(interior, interior, interior)))
        where = draw(st.sampled_from(["inside", "surface", "outside"]))
        if where == "inside":
            expected = -min(min(x, 4 * n - x) for x in q)
        else:
            k = draw(st.integers(0, 2))
            q[k] = draw(st.sampled_from([0, 4 * n])) if where == "surface" else draw(exterior)
            expected = max(-q[k], q[k] - 4 * n, 0)
        return GridCase(solid, "signed_distance", point(q), Fraction(expected, 4))

    @st.composite
    def segment_case(draw):
        k = draw(st.integers(0, 2))
        fixed = [draw(st.one_of(interior, exterior)) for _ in range(2)]
        a, b = draw(quarter), draw(quarter)
        if a == b:
            b = a + 1
        s, e = [0, 0, 0], [0, 0, 0]
        others = [j for j in range(3) if j != k]
        for j, value in zip(others, fixed, strict=True):
            s[j] = e[j] = value
        s[k], e[k] = a, b
        expected = None
        if all(0 < x < 4 * n for x in fixed):
            if 0 < a < 4 * n:  # starts inside: where it leaves
                plane = 4 * n if b > a else 0
                expected = Fraction(plane - a, b - a) if min(a, b) <= plane <= max(a, b) else None
            elif a in (0, 4 * n):
                expected = Fraction(0)
            else:
                plane = 0 if a < 0 else 4 * n
                expected = Fraction(plane - a, b - a) if min(a, b) <= plane <= max(a, b) else None
        return GridCase(solid, "first_hit", (point(s), point(e)), expected)

    builders = {"contains": contains_case, "signed_distance": distance_case,
                "first_hit": segment_case}
    unknown = set(queries) - set(builders)
    if unknown:
        raise ValueError(f"queries must be among {sorted(builders)}, got {sorted(unknown)}")
    return st.one_of(*[builders[q]() for q in queries])
