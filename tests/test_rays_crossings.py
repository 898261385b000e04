"""intersect_rays and segment_crossings (issue 15, item 6), against independent oracles."""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
import trimesh

import geom
from geom._reference import segment_triangle_exact


def _unit(d):
    return d / np.linalg.norm(d, axis=1)[:, None]


def _shapes():
    rng = np.random.default_rng(11)
    box = trimesh.creation.box(extents=(2.0, 1.0, 1.5))
    return {
        "sphere": geom.Sphere([0.1, -0.2, 0.3], 1.1),
        "box": geom.Box([0.0, 0.1, -0.1], [1.0, 0.5, 0.75]),
        "plane": geom.Plane([0.0, 0.2, 0.0], [0.3, 1.0, -0.2]),
        "mesh": geom.TriangleMesh(box.vertices, box.faces),
        "heightfield": geom.Heightfield(0.3 * rng.random((6, 5)), spacing=(0.5, 0.5),
                                        origin=(-1.25, -0.5, -1.0)),
    }


# ---- intersect_rays ------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(_shapes()))
def test_intersect_rays_is_intersect_segments_with_t_a_distance(name):
    shape = _shapes()[name]
    rng = np.random.default_rng(5)
    origins = rng.uniform(-3, 3, (300, 3))
    directions = rng.normal(size=(300, 3)) * rng.uniform(0.01, 100, (300, 1))
    distance = rng.uniform(0, 6, 300)
    rays = shape.intersect_rays(origins, directions, max_distance=distance)
    segments = shape.intersect_segments(origins, origins + _unit(directions) * distance[:, None])
    np.testing.assert_array_equal(rays.hit, segments.hit)
    # (the test's unit vectors may round differently from the method's in the last bit)
    np.testing.assert_allclose(rays.t[rays.hit], segments.t[rays.hit] * distance[rays.hit],
                               rtol=1e-14, atol=1e-15)
    assert np.all(np.isinf(rays.t[~rays.hit]))
    np.testing.assert_allclose(rays.point, segments.point, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(rays.normal, segments.normal, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(rays.index, segments.index)
    assert np.all(rays.t[rays.hit] <= distance[rays.hit])
    # without a limit: the same first hits as on segments far longer than the scene
    far = shape.intersect_rays(origins, directions)
    long = shape.intersect_segments(origins, origins + _unit(directions) * 1e6)
    np.testing.assert_array_equal(far.hit, long.hit)
    np.testing.assert_allclose(far.t[far.hit], long.t[far.hit] * 1e6, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(far.index, long.index)


def test_intersect_rays_distances_against_closed_forms_and_trimesh():
    sphere = geom.Sphere([0.0, 0.0, 0.0], 2.0)
    rays = sphere.intersect_rays([[-10.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0, 5, 0]],
                                 [[3.0, 0.0, 0.0], [0.0, 0.0, -7.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(rays.t[:2], [8.0, 2.0])
    assert not rays.hit[2] and rays.index[2] == -1 and np.isnan(rays.point[2]).all()
    # a nearly parallel ray still meets a plane far away
    plane = geom.Plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    hit = plane.intersect_rays([0.0, 1.0, 0.0], [1.0, -1e-6, 0.0])
    assert hit.hit and hit.t == pytest.approx(1e6, rel=1e-9)
    # a heightfield's walls go down without end: a ray far below its lowest height is
    # followed until it leaves the footprint (x = 2), not cut off at the lowest height
    field = geom.Heightfield(np.zeros((3, 3)))
    reach = field._ray_reach(np.array([[-50.0, -30.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    assert 52.0 <= reach[0] <= 128.0 and np.log2(reach[0]).is_integer()
    # generic rays on a mesh: trimesh's first hits
    tm = trimesh.creation.icosphere(subdivisions=2)
    mesh = geom.TriangleMesh(tm.vertices, tm.faces)
    rng = np.random.default_rng(2)
    origins = rng.uniform(-2, 2, (200, 3))
    directions = rng.normal(size=(200, 3))
    ours = mesh.intersect_rays(origins, directions)
    loc, ray, _ = tm.ray.intersects_location(origins, _unit(directions), multiple_hits=False)
    expected = np.full(200, np.inf)
    np.minimum.at(expected, ray, np.linalg.norm(loc - origins[ray], axis=1))
    np.testing.assert_array_equal(ours.hit, np.isfinite(expected))
    np.testing.assert_allclose(ours.t[ours.hit], expected[ours.hit], rtol=1e-9, atol=1e-12)


def test_intersect_rays_rejects_bad_input():
    sphere = geom.Sphere([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="directions"):
        sphere.intersect_rays([[0, 0, 0], [1, 1, 1]], [[1, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="directions"):
        sphere.intersect_rays([0, 0, 0], [np.nan, 0, 0])
    with pytest.raises(ValueError, match="max_distance"):
        sphere.intersect_rays([0, 0, 0], [1, 0, 0], max_distance=-1.0)
    with pytest.raises(ValueError, match="max_distance"):
        sphere.intersect_rays([0, 0, 0], [1, 0, 0], max_distance=np.nan)
    with pytest.raises(ValueError, match="max_distance"):
        sphere.intersect_rays(np.zeros((2, 3)), [1, 0, 0], max_distance=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="rows"):
        sphere.intersect_rays(np.zeros((2, 3)), np.ones((3, 3)))
    empty = sphere.intersect_rays(np.zeros((0, 3)), np.zeros((0, 3)))
    assert empty.hit.shape == (0,)
    # one origin, many directions; max_distance 0: only a ray starting on the surface hits
    many = sphere.intersect_rays([1.0, 0.0, 0.0], np.eye(3), max_distance=0.0)
    np.testing.assert_array_equal(many.hit, [True, True, True])
    assert np.all(many.t == 0.0)


# ---- segment_crossings: helpers ------------------------------------------------------------


def _check_layout(c, n):
    assert c.offsets.shape == (n + 1,) and c.offsets.dtype == np.intp and c.offsets[0] == 0
    m = c.offsets[-1]
    assert np.all(np.diff(c.offsets) >= 0)
    assert c.t.shape == (m,) and c.point.shape == (m, 3) and c.normal.shape == (m, 3)
    assert c.index.shape == (m,) and c.entering.shape == (m,) and c.entering.dtype == bool
    assert c.inside_length.shape == (n,)
    assert not np.isnan(c.t).any() and not np.isnan(c.normal).any()
    assert np.all((c.t >= 0) & (c.t <= 1))
    np.testing.assert_allclose(np.linalg.norm(c.normal, axis=1), 1.0, rtol=1e-12)
    for i in range(n):
        assert np.all(np.diff(c.t[c.offsets[i]:c.offsets[i + 1]]) >= 0)


def _check_alternation(c):
    for i in range(len(c.offsets) - 1):
        labels = c.entering[c.offsets[i]:c.offsets[i + 1]]
        assert np.all(labels[1:] != labels[:-1]), (i, labels)


def _chords_sphere(starts, ends, center, radius):
    """Length of each segment inside an open ball (closed form: the roots of
    |s + t d - c|^2 = r^2, clipped to [0, 1])."""
    d = ends - starts
    m = starts - center
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", m, d)
    c = np.einsum("ij,ij->i", m, m) - radius**2
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.clip((-b - root) / a, 0, 1)
        hi = np.clip((-b + root) / a, 0, 1)
    return np.where((disc > 0) & (a > 0), hi - lo, 0.0) * np.sqrt(a)


def _chords_box(starts, ends, lower, upper):
    """Length of each segment inside an axis-aligned box (slab clipping)."""
    d = ends - starts
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lower - starts) / d
        t2 = (upper - starts) / d
    near = np.where(d == 0, np.where((starts > lower) & (starts < upper), -np.inf, np.inf),
                    np.minimum(t1, t2))
    far = np.where(d == 0, np.where((starts > lower) & (starts < upper), np.inf, -np.inf),
                   np.maximum(t1, t2))
    lo = np.clip(near.max(axis=1), 0, 1)
    hi = np.clip(far.min(axis=1), 0, 1)
    return np.maximum(hi - lo, 0.0) * np.linalg.norm(d, axis=1)


# ---- segment_crossings: primitives and closed forms ----------------------------------------


def test_crossings_of_sphere_and_box_match_closed_forms():
    rng = np.random.default_rng(9)
    starts = rng.uniform(-2.5, 2.5, (2000, 3))
    ends = rng.uniform(-2.5, 2.5, (2000, 3))
    ends[:50] = starts[:50]  # zero length: no crossing
    center, radius = np.array([0.2, -0.1, 0.3]), 1.3
    sphere = geom.Sphere(center, radius)
    c = sphere.segment_crossings(starts, ends)
    _check_layout(c, 2000)
    _check_alternation(c)
    np.testing.assert_allclose(c.inside_length, _chords_sphere(starts, ends, center, radius),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(c.point - center, axis=1), radius, rtol=1e-12)
    np.testing.assert_allclose(c.normal, (c.point - center) / radius, atol=1e-12)
    assert np.all(np.diff(c.offsets)[:50] == 0) and np.all(c.inside_length[:50] == 0)
    # parity: an odd count exactly where contains differs at the two ends
    odd = np.diff(c.offsets) % 2 == 1
    np.testing.assert_array_equal(odd, sphere.contains(starts) != sphere.contains(ends))

    lower, upper = np.array([-1.0, -0.5, -0.75]), np.array([1.0, 0.5, 0.75])
    tm = trimesh.creation.box(bounds=[lower, upper])
    for shape in (geom.Box(0.5 * (lower + upper), 0.5 * (upper - lower)),
                  geom.TriangleMesh(tm.vertices, tm.faces)):
        c = shape.segment_crossings(starts, ends)
        _check_layout(c, 2000)
        _check_alternation(c)
        np.testing.assert_allclose(c.inside_length, _chords_box(starts, ends, lower, upper),
                                   rtol=1e-9, atol=1e-12)
        odd = np.diff(c.offsets) % 2 == 1
        np.testing.assert_array_equal(odd, shape.contains(starts) != shape.contains(ends))
        entering_normals = np.einsum("ij,ij->i", c.normal, (ends - starts)[c.segment])
        assert np.all(entering_normals[c.entering] <= 0)
        assert np.all(entering_normals[~c.entering] >= 0)


def test_box_crossings_through_edges_and_corners_count_once():
    box = geom.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    tm = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    mesh = geom.TriangleMesh(tm.vertices, tm.faces)
    starts = np.array([[-2.0, -2.0, -2.0],   # corner to corner through the centre
                       [-2.0, -2.0, 0.0],    # through two opposite edges
                       [-2.0, 0.0, 0.0],     # through face centres
                       [-2.0, 0.0, 2.0],     # in through the edge x = -1, z = 1
                       [-1.0, 0.0, 0.0]])    # starts on a face, going in
    ends = np.array([[2.0, 2.0, 2.0], [2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                     [1.0, 0.0, 0.0]])
    expected_length = np.array([2 * np.sqrt(3), 2 * np.sqrt(2), 2.0, np.sqrt(2), 2.0])
    for shape in (box, mesh):
        c = shape.segment_crossings(starts, ends)
        _check_layout(c, 5)
        _check_alternation(c)
        np.testing.assert_allclose(c.inside_length, expected_length, rtol=1e-12)
        counts = np.diff(c.offsets)
        np.testing.assert_array_equal(counts[:3], [2, 2, 2])
        assert counts[3] == 1 and c.entering[c.offsets[3]]  # in through the edge (-1, ., 1)
        np.testing.assert_allclose(c.point[c.offsets[0]], [-1, -1, -1])
        np.testing.assert_allclose(c.point[c.offsets[0] + 1], [1, 1, 1])


# ---- segment_crossings: meshes against brute force --------------------------------------


def _exact_crossings(s, e, vertices, faces):
    """Brute force over every face in rational arithmetic, for segments in general position:
    (face, t, entering) of each face the segment meets."""
    out = []
    d = [Fraction(float(e[k])) - Fraction(float(s[k])) for k in range(3)]
    for f, (i, j, k) in enumerate(faces):
        t = segment_triangle_exact(s, e, vertices[i], vertices[j], vertices[k])
        if t is None:
            continue
        a, b, c = ([Fraction(float(x)) for x in vertices[q]] for q in (i, j, k))
        u = [b[m] - a[m] for m in range(3)]
        w = [c[m] - a[m] for m in range(3)]
        n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
        out.append((f, t, sum(n[m] * d[m] for m in range(3)) < 0))
    return sorted(out, key=lambda x: x[1])


def test_mesh_crossings_equal_brute_force_in_general_position():
    tm = trimesh.creation.icosphere(subdivisions=1)
    # a non-convex closed mesh: the icosphere with one vertex pulled in
    vertices = np.array(tm.vertices)
    vertices[0] *= 0.3
    mesh = geom.TriangleMesh(vertices, tm.faces)
    assert mesh.is_closed
    rng = np.random.default_rng(4)
    starts = rng.uniform(-1.5, 1.5, (60, 3))
    ends = rng.uniform(-1.5, 1.5, (60, 3))
    c = mesh.segment_crossings(starts, ends)
    _check_layout(c, 60)
    _check_alternation(c)
    for i in range(60):
        exact = _exact_crossings(starts[i], ends[i], mesh.vertices, mesh.faces)
        rows = slice(c.offsets[i], c.offsets[i + 1])
        assert [f for f, _, _ in exact] == c.index[rows].tolist()
        assert [x for _, _, x in exact] == c.entering[rows].tolist()
        np.testing.assert_allclose(c.t[rows], [float(t) for _, t, _ in exact], atol=1e-12)
        np.testing.assert_array_equal(c.normal[rows], mesh.face_normals[c.index[rows]])


def test_inside_out_mesh_crosses_like_the_outward_one():
    tm = trimesh.creation.icosphere(subdivisions=1)
    outward = geom.TriangleMesh(tm.vertices, tm.faces)
    inward = geom.TriangleMesh(tm.vertices, tm.faces[:, ::-1])
    assert inward.orientation == -1
    rng = np.random.default_rng(23)
    starts = rng.uniform(-1.5, 1.5, (100, 3))
    ends = rng.uniform(-1.5, 1.5, (100, 3))
    a = outward.segment_crossings(starts, ends)
    b = inward.segment_crossings(starts, ends)
    for field in ("offsets", "index", "entering"):  # exact decisions
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    # t rounds differently with the corners in another order
    for field in ("t", "inside_length", "normal"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=1e-14)


def _voxel_mesh(cells):
    """The boundary of a union of unit cubes (integer cells), as a closed outward mesh."""
    cells = set(map(tuple, cells))
    corners = {}
    faces = []

    def vid(p):
        return corners.setdefault(p, len(corners))

    for cell in cells:
        for axis in range(3):
            for side in (0, 1):
                other = list(cell)
                other[axis] += 1 if side else -1
                if tuple(other) in cells:
                    continue
                u, v = [(axis + 1) % 3, (axis + 2) % 3]
                quad = []
                for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    p = list(cell)
                    p[axis] += side
                    p[u] += du
                    p[v] += dv
                    quad.append(vid(tuple(p)))
                if not side:  # outward: +axis for side 1 with (u, v) counter-clockwise
                    quad = quad[::-1]
                faces += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
    vertices = np.zeros((len(corners), 3))
    for p, i in corners.items():
        vertices[i] = p
    return geom.TriangleMesh(vertices, faces), cells


def _inside_voxels(p, cells):
    """Exact: p (Fractions) lies in the open interior of the union of closed unit cubes."""
    options = [[int(x) - 1, int(x)] if x.denominator == 1 else [math.floor(x)] for x in p]
    return all(cell in cells for cell in itertools.product(*options))


def _on_voxel_boundary(p, cells):
    options = [[int(x) - 1, int(x)] if x.denominator == 1 else [math.floor(x)] for x in p]
    around = [cell in cells for cell in itertools.product(*options)]
    return any(around) and not all(around)


def test_grid_aligned_crossings_through_edges_and_vertices():
    # an L-shaped block of 2 x 2 x 1 cubes plus one on top, on the integer grid; segments
    # between integer points pass through its vertices and edges and along its faces
    mesh, cells = _voxel_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1)])
    assert mesh.is_closed
    rng = np.random.default_rng(8)
    starts = rng.integers(-1, 4, (400, 3)).astype(float)
    ends = rng.integers(-1, 4, (400, 3)).astype(float)
    c = mesh.segment_crossings(starts, ends)
    _check_layout(c, 400)
    _check_alternation(c)
    checked = 0
    for i in range(400):
        s = [Fraction(x) for x in starts[i]]
        d = [Fraction(x) for x in ends[i] - starts[i]]
        if not any(d):
            assert c.offsets[i + 1] == c.offsets[i] and c.inside_length[i] == 0
            continue
        # the segment's state can change only where a coordinate crosses an integer
        breaks = {Fraction(0), Fraction(1)}
        for k in range(3):
            if d[k]:
                for g in range(-2, 6):
                    t = (g - s[k]) / d[k]
                    if 0 < t < 1:
                        breaks.add(t)
        breaks = sorted(breaks)
        middles = [(a + b) / 2 for a, b in zip(breaks[:-1], breaks[1:], strict=True)]
        points = [[s[k] + m * d[k] for k in range(3)] for m in middles]
        if any(_on_voxel_boundary(p, cells) for p in points):
            continue  # runs along a face: the symbolic perturbation decides (see docs)
        checked += 1
        state = [_inside_voxels(p, cells) for p in points]
        length = float(np.linalg.norm(ends[i] - starts[i]))
        exact = sum(float(b - a) for a, b, x in zip(breaks[:-1], breaks[1:], state,
                                                    strict=True) if x)
        assert c.inside_length[i] == pytest.approx(exact * length, abs=1e-12)
        rows = slice(c.offsets[i], c.offsets[i + 1])
        t, entering = c.t[rows], c.entering[rows]
        # every crossing at a break point; at an inner break, exactly one crossing where
        # the state changes (once, even through an edge or vertex), else none or a pair
        for k, b in enumerate(breaks):
            here = np.abs(t - float(b)) < 1e-12
            before = state[k - 1] if k > 0 else None
            after = state[k] if k < len(state) else None
            if before is not None and after is not None:
                if before != after:
                    assert here.sum() == 1 and entering[here][0] == after
                else:
                    assert here.sum() in (0, 2)
            else:  # an end point on the surface: in or out there, or a touch (a pair)
                assert here.sum() <= 2
        assert sum(np.any(np.abs(t[j] - np.array([float(b) for b in breaks])) < 1e-12)
                   for j in range(t.size)) == t.size
    assert checked > 200


def test_mesh_crossings_against_trimesh_multiple_hits():
    tm = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=24,
                                minor_sections=12)
    mesh = geom.TriangleMesh.from_trimesh(tm)
    assert mesh.is_closed
    rng = np.random.default_rng(12)
    origins = rng.uniform(-2, 2, (300, 3))
    directions = _unit(rng.normal(size=(300, 3)))
    reach = 10.0
    c = mesh.segment_crossings(origins, origins + reach * directions)
    _check_layout(c, 300)
    _check_alternation(c)
    loc, ray, tri = tm.ray.intersects_location(origins, directions, multiple_hits=True)
    for i in range(300):
        theirs = np.sort(np.linalg.norm(loc[ray == i] - origins[i], axis=1))
        ours = c.t[c.offsets[i]:c.offsets[i + 1]] * reach
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9)
    # inside length: against contains sampled densely along the segments
    samples = np.linspace(0, 1, 4001)[1:-1]
    points = origins[:, None] + samples[None, :, None] * reach * directions[:, None]
    fraction = mesh.contains(points.reshape(-1, 3)).reshape(300, -1).mean(axis=1)
    np.testing.assert_allclose(c.inside_length, fraction * reach, atol=reach * 2 / 4000)


def test_open_mesh_crossings_and_inside_length():
    # one square of two triangles: no solid to speak of, every pass counts once
    mesh = geom.TriangleMesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2],
                                                                           [0, 2, 3]])
    assert not mesh.is_closed
    c = mesh.segment_crossings([[0.5, 0.5, 1.0], [0.3, 0.3, -1.0], [2, 2, 1]],
                               [[0.5, 0.5, -1.0], [0.7, 0.7, 1.0], [2, 2, -1]])
    _check_layout(c, 3)
    np.testing.assert_array_equal(np.diff(c.offsets), [1, 1, 0])  # through the diagonal once
    np.testing.assert_array_equal(c.entering, [True, False])
    np.testing.assert_allclose(c.t, [0.5, 0.5])


def test_open_mesh_with_a_hole_against_its_closed_mesh_and_sampled_contains():
    tm = trimesh.creation.icosphere(subdivisions=2)
    closed = geom.TriangleMesh(tm.vertices, tm.faces)
    opened = geom.TriangleMesh(tm.vertices, tm.faces[1:])  # face 0 removed: a hole
    assert closed.is_closed and not opened.is_closed
    rng = np.random.default_rng(21)
    starts = rng.uniform(-1.5, 1.5, (150, 3))
    ends = rng.uniform(-1.5, 1.5, (150, 3))
    c = opened.segment_crossings(starts, ends)
    ref = closed.segment_crossings(starts, ends)
    _check_layout(c, 150)
    keep = ref.index != 0
    np.testing.assert_array_equal(c.index, ref.index[keep] - 1)
    np.testing.assert_array_equal(c.entering, ref.entering[keep])
    np.testing.assert_array_equal(c.t, ref.t[keep])
    samples = np.linspace(0, 1, 2001)[1:-1]
    points = starts[:, None] + samples[None, :, None] * (ends - starts)[:, None]
    fraction = opened.contains(points.reshape(-1, 3)).reshape(150, -1).mean(axis=1)
    length = np.linalg.norm(ends - starts, axis=1)
    np.testing.assert_allclose(c.inside_length, fraction * length, atol=length.max() / 500)


# ---- segment_crossings: heightfields and the other shapes ---------------------------------


def test_heightfield_crossings_surface_and_walls():
    rng = np.random.default_rng(1)
    field = geom.Heightfield(rng.random((7, 6)), spacing=(0.5, 0.4), origin=(-1.5, -0.5, -1.0))
    lower, upper = field.top_bounds()
    starts = rng.uniform(lower - 0.5, upper + 0.5, (500, 3))
    ends = rng.uniform(lower - 0.5, upper + 0.5, (500, 3))
    ends[:100, [0, 2]] = starts[:100, [0, 2]]  # vertical
    ends[100:200, 1] = starts[100:200, 1]  # horizontal: through the walls below the surface
    c = field.segment_crossings(starts, ends)
    _check_layout(c, 500)
    _check_alternation(c)
    odd = np.diff(c.offsets) % 2 == 1
    np.testing.assert_array_equal(odd, field.contains(starts) != field.contains(ends))
    surface = c.index >= 0
    np.testing.assert_allclose(c.point[surface, 1], field.height(c.point[surface, 0],
                                                                 c.point[surface, 2]),
                               atol=1e-12)
    # wall crossings lie on the footprint's border, below the surface, normals horizontal
    on_border = np.isclose(c.point[~surface, 0], lower[0]) | \
        np.isclose(c.point[~surface, 0], upper[0]) | \
        np.isclose(c.point[~surface, 2], lower[2]) | np.isclose(c.point[~surface, 2], upper[2])
    assert on_border.all() and np.all(c.normal[~surface, 1] == 0)
    samples = np.linspace(0, 1, 4001)[1:-1]
    points = starts[:, None] + samples[None, :, None] * (ends - starts)[:, None]
    fraction = field.contains(points.reshape(-1, 3)).reshape(500, -1).mean(axis=1)
    length = np.linalg.norm(ends - starts, axis=1)
    np.testing.assert_allclose(c.inside_length, fraction * length, atol=length.max() / 1000)
    solid = field.closed_mesh(lower[1] - 1.0)
    assert solid.is_closed and solid.orientation == 1
    for bad in (upper[1], np.nan, -np.inf):
        with pytest.raises(ValueError, match="bottom"):
            field.closed_mesh(bad)
    # the top faces crossed are those of to_mesh
    top = field.to_mesh().segment_crossings(starts, ends)
    assert sorted(top.index.tolist()) == sorted(c.index[surface].tolist())


def test_heightfield_crossings_label_walls_like_intersect_segments():
    rng = np.random.default_rng(3)
    field = geom.Heightfield(rng.random((6, 5)), spacing=(0.5, 0.4), origin=(-1.5, -0.5, -1.0))
    lower, upper = field.top_bounds()
    starts = rng.uniform(lower - 0.5, upper + 0.5, (400, 3))
    ends = rng.uniform(lower - 0.5, upper + 0.5, (400, 3))
    ends[:150, 1] = starts[:150, 1] = rng.uniform(lower[1] - 1, lower[1], 150)  # walls only
    c = field.segment_crossings(starts, ends)
    hits = field.intersect_segments(starts, ends)
    first = c.offsets[:-1][hits.hit]
    assert np.all(np.diff(c.offsets)[~hits.hit] == 0)
    np.testing.assert_array_equal(c.index[first], hits.index[hits.hit])
    np.testing.assert_allclose(c.t[first], hits.t[hits.hit], rtol=0, atol=1e-12)
    walls = c.index < 0
    assert walls[:150].any() and set(c.index[walls].tolist()) <= {-2, -3, -4, -5}
    # each wall's crossings lie in its plane, with its normal
    for index, axis, value, sign in ((-2, 0, lower[0], -1), (-3, 0, upper[0], 1),
                                     (-4, 2, lower[2], -1), (-5, 2, upper[2], 1)):
        mine = c.index == index
        np.testing.assert_allclose(c.point[mine, axis], value, atol=1e-12)
        assert np.all(c.normal[mine, axis] == sign)
    # the closed mesh behind the crossings is made once, and again only for lower segments
    kept = field.__dict__["_solid_cache"][1]
    field.segment_crossings(starts[:10], ends[:10])
    assert field.__dict__["_solid_cache"][1] is kept
    field.segment_crossings([0, -100.0, 0], [0, -99.0, 0.1])
    assert field.__dict__["_solid_cache"][1] is not kept


def test_heightfield_crossing_on_a_corner_line_is_the_x_walls():
    field = geom.Heightfield(np.ones((3, 3)), spacing=(1.0, 1.0))  # footprint [0, 2]^2
    half = np.sqrt(0.5)
    # horizontal, below the top, diagonally through the corner lines over (0, 0) and (2, 2)
    c = field.segment_crossings([[-1, 0.5, -1]], [[3, 0.5, 3]])
    hits = field.intersect_segments([[-1, 0.5, -1]], [[3, 0.5, 3]])
    assert c.index.tolist() == [-2, -3] and c.entering.tolist() == [True, False]
    np.testing.assert_array_equal(c.normal, [[-half, 0, -half], [half, 0, half]])
    assert hits.index[0] == -2
    np.testing.assert_array_equal(c.normal[0], hits.normal[0])
    # in the x wall's plane x = 0 the segment touches the surface (a hit: the z wall's, by
    # the tie rule) but never enters the solid: no crossing
    c = field.segment_crossings([[0, 0.5, -1]], [[0, 0.5, 1]])
    hits = field.intersect_segments([[0, 0.5, -1]], [[0, 0.5, 1]])
    assert c.offsets.tolist() == [0, 0] and hits.index.tolist() == [-4]


def test_approximate_crossings_of_a_union_of_spheres():
    a = geom.Sphere([-1.0, 0.0, 0.0], 0.6)
    b = geom.Sphere([1.0, 0.1, 0.0], 0.5)
    union = geom.union(a, b)
    rng = np.random.default_rng(6)
    starts = rng.uniform(-2, 2, (200, 3))
    ends = rng.uniform(-2, 2, (200, 3))
    c = union.segment_crossings(starts, ends)
    _check_layout(c, 200)
    _check_alternation(c)
    expected = _chords_sphere(starts, ends, a.center, a.radius) + \
        _chords_sphere(starts, ends, b.center, b.radius)
    np.testing.assert_allclose(c.inside_length, expected, atol=1e-6)
    ca = a.segment_crossings(starts, ends)
    cb = b.segment_crossings(starts, ends)
    np.testing.assert_array_equal(np.diff(c.offsets), np.diff(ca.offsets) + np.diff(cb.offsets))


def test_segment_crossings_input():
    sphere = geom.Sphere([0, 0, 0], 1.0)
    one = sphere.segment_crossings([-2, 0, 0], [2, 0, 0])
    assert one.offsets.tolist() == [0, 2] and one.segment.tolist() == [0, 0]
    many = sphere.segment_crossings([-2, 0, 0], [[2, 0, 0], [-2, 5, 0]])
    assert many.offsets.tolist() == [0, 2, 2]
    empty = sphere.segment_crossings(np.zeros((0, 3)), np.zeros((0, 3)))
    assert empty.offsets.tolist() == [0] and empty.t.shape == (0,)
    with pytest.raises(ValueError, match="ends"):
        sphere.segment_crossings([[0, 0, 0]], [[0, 0]])
    with pytest.raises(ValueError, match="starts"):
        sphere.segment_crossings([[np.inf, 0, 0]], [[0, 0, 0]])


@pytest.mark.parametrize("shape", [
    geom.Plane([0.1, 0.0, 0.0], [1.0, 2.0, -0.5]),
    geom.Cylinder([-1.0, 0.0, 0.0], [1.0, 0.5, 0.0], 0.7),
    geom.Capsule([-1.0, 0.0, 0.0], [1.0, 0.5, 0.0], 0.6),
    geom.Box([0.0, 0.0, 0.0], [1.0, 0.4, 0.6], rotation=trimesh.transformations.rotation_matrix(
        0.7, [1, 2, 3])[:3, :3]),
    geom.LevelSet.from_shape(geom.Sphere([0.0, 0.0, 0.0], 1.0), ([-1.5] * 3, [1.5] * 3), 0.1),
], ids=["plane", "cylinder", "capsule", "rotated-box", "levelset"])
def test_crossings_of_other_shapes_against_sampled_contains(shape):
    rng = np.random.default_rng(13)
    starts = rng.uniform(-2, 2, (300, 3))
    ends = rng.uniform(-2, 2, (300, 3))
    c = shape.segment_crossings(starts, ends)
    _check_layout(c, 300)
    _check_alternation(c)
    odd = np.diff(c.offsets) % 2 == 1
    np.testing.assert_array_equal(odd, shape.contains(starts) != shape.contains(ends))
    samples = np.linspace(0, 1, 4001)[1:-1]
    points = starts[:, None] + samples[None, :, None] * (ends - starts)[:, None]
    fraction = shape.contains(points.reshape(-1, 3)).reshape(300, -1).mean(axis=1)
    length = np.linalg.norm(ends - starts, axis=1)
    np.testing.assert_allclose(c.inside_length, fraction * length, atol=length.max() / 1000)
    # each crossing lies on the surface
    np.testing.assert_allclose(shape.signed_distance(c.point), 0.0, atol=1e-9)


def test_alternating_order_repairs_ties_and_rounding_swaps():
    from geom._kernels.crossings import alternating_order

    # segment 0: a touch (exit listed before entry at the same t) after an entry-exit pair;
    # segment 1: starts inside (two exits, one entry), its first exit and entry swapped by
    # rounding (1e-13 apart);
    # segment 2: alternating already; segment 3: nothing
    t = np.array([0.1, 0.2, 0.5, 0.5, 0.3, 0.3 + 1e-13, 0.6, 0.2, 0.4])
    entering = np.array([True, False, False, True, True, False, False, True, False])
    offsets = np.array([0, 4, 7, 9, 9])
    order = np.empty(9, dtype=np.intp)
    alternating_order(offsets, t, entering, np.zeros(4, dtype=bool), order)
    np.testing.assert_array_equal(order, [0, 1, 3, 2, 5, 4, 6, 7, 8])
    # far apart (beyond rounding): the order of t wins, even against alternation
    t2 = np.array([0.1, 0.9])
    order2 = np.empty(2, dtype=np.intp)
    alternating_order(np.array([0, 2]), t2, np.array([True, True]), np.zeros(1, bool), order2)
    np.testing.assert_array_equal(order2, [0, 1])


def test_rays_and_crossings_against_open3d_when_installed():
    import importlib.util

    if importlib.util.find_spec("open3d") is None:
        pytest.skip("Open3D is not installed (optional: pip install open3d)")
    try:
        import open3d as o3d
    except ImportError as error:
        pytest.skip(f"Open3D is installed but does not import: {error}")
    tm = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=24,
                                minor_sections=12)
    mesh = geom.TriangleMesh.from_trimesh(tm)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh.to_open3d()))
    rng = np.random.default_rng(17)
    origins = rng.uniform(-2, 2, (300, 3))
    directions = _unit(rng.normal(size=(300, 3)))
    rays = o3d.core.Tensor(np.hstack([origins, directions]).astype(np.float32))
    answer = scene.cast_rays(rays)
    t_hit = answer["t_hit"].numpy()  # float32, inf on a miss
    ours = mesh.intersect_rays(origins, directions)
    np.testing.assert_array_equal(ours.hit, np.isfinite(t_hit))
    np.testing.assert_allclose(ours.t[ours.hit], t_hit[ours.hit], rtol=1e-5, atol=1e-5)
    # Open3D's own count of all intersections along each ray
    count = scene.count_intersections(rays).numpy()
    crossings = mesh.segment_crossings(origins, origins + 10.0 * directions)
    np.testing.assert_array_equal(np.diff(crossings.offsets), count)
