"""Triangle kernels against closed forms, brute force and exact rational classification."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geom import triangle
from geom._kernels import triangle as kernels
from geom.testing import strategies as gst
from geom.testing.oracles import point_on_triangle_exact

UNIT = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


# ---- closest point ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "p, q, bary",
    [
        ([0.2, 0.3, 5.0], [0.2, 0.3, 0.0], [0.5, 0.2, 0.3]),  # face region
        ([0.25, 0.25, -2.0], [0.25, 0.25, 0.0], [0.5, 0.25, 0.25]),
        ([-1.0, -1.0, 2.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),  # vertex regions
        ([3.0, -0.5, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([-0.5, 4.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.5, -1.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0]),  # edge regions
        ([1.0, 1.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.5, 0.5]),
        ([-2.0, 0.75, 3.0], [0.0, 0.75, 0.0], [0.25, 0.0, 0.75]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),  # on a vertex
    ],
)
def test_closest_point_closed_forms(p, q, bary):
    result = triangle.closest_points(p, UNIT)
    np.testing.assert_allclose(result.point, q, atol=1e-15)
    np.testing.assert_allclose(result.barycentric, bary, atol=1e-15)
    assert result.distance == pytest.approx(np.linalg.norm(np.subtract(p, q)), rel=1e-15)
    # clipped sides are exact zeros, so callers can pick edge/vertex normals
    assert np.all((result.barycentric == 0) == (np.array(bary) == 0))


def edge_distance(p, x, y):
    """Independent point-segment distance: perpendicular via the cross product, or an end."""
    d = y - x
    length = np.linalg.norm(d)
    if length == 0:
        return np.linalg.norm(p - x)
    along = np.dot(p - x, d) / length
    if along <= 0:
        return np.linalg.norm(p - x)
    if along >= length:
        return np.linalg.norm(p - y)
    return np.linalg.norm(np.cross(p - x, d)) / length


def check_closest(p, tri):
    a, b, c = tri
    result = triangle.closest_points(p, tri)
    q, dist, bary = result
    assert np.all(np.isfinite(q)) and np.isfinite(dist) and np.all(np.isfinite(bary))
    assert np.all(bary >= 0) and abs(bary.sum() - 1) < 1e-12
    scale = max(np.abs(tri).max(), np.abs(p).max(), 1e-300)
    assert np.linalg.norm(q - (bary[0] * a + bary[1] * b + bary[2] * c)) <= 1e-12 * scale
    assert abs(dist - np.linalg.norm(p - q)) <= 1e-12 * scale
    bounds = [np.linalg.norm(p - v) for v in tri]
    bounds += [edge_distance(p, a, b), edge_distance(p, b, c), edge_distance(p, c, a)]
    assert dist <= min(bounds) + 1e-12 * scale
    return result


def test_closest_point_against_dense_sampling(rng):
    grid = np.linspace(0, 1, 301)
    v, w = np.meshgrid(grid, grid)
    keep = v + w <= 1
    v, w = v[keep], w[keep]
    for _ in range(40):
        tri = rng.standard_normal((3, 3))
        samples = (1 - v - w)[:, None] * tri[0] + v[:, None] * tri[1] + w[:, None] * tri[2]
        spacing = max(np.linalg.norm(tri[1] - tri[0]), np.linalg.norm(tri[2] - tri[0])) / 300
        for p in rng.standard_normal((5, 3)) * 1.5:
            _, dist, _ = check_closest(p, tri)
            sampled = np.sqrt(((samples - p) ** 2).sum(axis=1)).min()
            assert dist <= sampled + 1e-12
            assert sampled <= dist + 2 * spacing


def test_closest_point_against_trimesh(rng):
    trimesh = pytest.importorskip("trimesh")
    tris = rng.standard_normal((500, 3, 3))
    pts = rng.standard_normal((500, 3)) * 2
    ours = triangle.closest_points(pts, tris)
    theirs = trimesh.triangles.closest_point(tris, pts)
    np.testing.assert_allclose(ours.point, theirs, atol=1e-9)


def test_closest_point_degenerate_triangles():
    # a point-triangle, a segment-triangle (collinear), a needle, repeated vertices
    point_tri = np.array([[1.0, 2.0, 3.0]] * 3)
    r = check_closest(np.array([0.0, 0.0, 0.0]), point_tri)
    assert r.distance == pytest.approx(np.sqrt(14))
    segment_tri = np.array([[0.0, 0, 0], [2.0, 0, 0], [1.0, 0, 0]])
    r = check_closest(np.array([1.5, 3.0, 4.0]), segment_tri)
    assert r.distance == pytest.approx(5.0)
    np.testing.assert_allclose(r.point, [1.5, 0, 0])
    r = check_closest(np.array([-1.0, 0.0, 0.0]), segment_tri)
    assert r.distance == pytest.approx(1.0)
    needle = np.array([[0.0, 0, 0], [1e-300, 0, 0], [0.0, 1.0, 0]])
    check_closest(np.array([0.5, 0.5, 0.5]), needle)


@given(tri=gst.triangles(), p=st.tuples(*[st.floats(-20, 20)] * 3).map(np.array))
def test_closest_point_hypothesis(tri, p):
    check_closest(p, tri)
    # the point on the triangle is its own closest point, at distance ~0
    q, dist, bary = triangle.closest_points(p, tri)
    q2 = triangle.closest_points(q, tri)
    assert q2.distance <= dist + 1e-9 * max(1.0, np.abs(tri).max())


@settings(max_examples=30)
@given(tri=gst.triangles())
def test_closest_point_of_points_on_the_triangle(tri):
    rng = np.random.default_rng(0)
    for _ in range(5):
        weights = rng.dirichlet([1, 1, 1])
        p = weights @ tri
        r = check_closest(p, tri)
        # the error bound of the docstring: ~1e-8 of the size for extreme slivers
        assert r.distance <= 1e-7 * max(1.0, np.abs(tri).max())


# ---- segment-triangle: an independent exact classifier -----------------------------------


def exact_segment_triangle(s, e, tri):
    """Solve s + t (e - s) = a + beta (b - a) + gamma (c - a) in rationals (Cramer's rule).

    Returns (hit, t, barycentric) with a miss for a singular system (segment parallel to
    the plane or in it, zero-area triangle), as the contract says; a zero-length segment
    hits at t = 0 exactly when its point lies on the closed triangle (barycentric None).
    """
    s, e = [[Fraction(float(x)) for x in p] for p in (s, e)]
    a, b, c = [[Fraction(float(x)) for x in p] for p in tri]
    if s == e:
        return point_on_triangle_exact(s, a, b, c), Fraction(0), None
    cols = [
        [e[i] - s[i] for i in range(3)],
        [a[i] - b[i] for i in range(3)],
        [a[i] - c[i] for i in range(3)],
    ]
    rhs = [a[i] - s[i] for i in range(3)]

    def det(c0, c1, c2):
        return (
            c0[0] * (c1[1] * c2[2] - c1[2] * c2[1])
            - c1[0] * (c0[1] * c2[2] - c0[2] * c2[1])
            + c2[0] * (c0[1] * c1[2] - c0[2] * c1[1])
        )

    d = det(*cols)
    if d == 0:
        return False, None, None
    t = det(rhs, cols[1], cols[2]) / d
    beta = det(cols[0], rhs, cols[2]) / d
    gamma = det(cols[0], cols[1], rhs) / d
    hit = 0 <= t <= 1 and beta >= 0 and gamma >= 0 and beta + gamma <= 1
    return hit, t, (1 - beta - gamma, beta, gamma)


def check_hits(starts, ends, tris, slivers=False):
    got = triangle.intersect_segments(starts, ends, tris)
    n_hits = 0
    for i in range(len(starts)):
        hit, t, bary = exact_segment_triangle(starts[i], ends[i], tris[i])
        assert got.hit[i] == hit, (i, starts[i], ends[i], tris[i])
        if hit:
            n_hits += 1
            assert got.t[i] == pytest.approx(float(t), rel=1e-11, abs=1e-11)
            if t == 0:
                assert got.t[i] == 0.0
            if t == 1:
                assert got.t[i] == 1.0
            if slivers or bary is None:  # they must reproduce the point
                bary_i = got.barycentric[i]
                assert np.all(bary_i >= 0) and abs(bary_i.sum() - 1) < 1e-12
                np.testing.assert_allclose(bary_i @ tris[i], got.point[i], atol=1e-9)
            else:
                np.testing.assert_allclose(got.barycentric[i], [float(x) for x in bary], atol=1e-9)
                assert np.all(got.barycentric[i][np.array(bary) == 0] == 0)
        else:
            assert got.t[i] == np.inf and np.all(np.isnan(got.point[i]))
    return got, n_hits


def test_hit_random_segments(rng):
    tris = rng.standard_normal((400, 3, 3)) * 2
    starts = rng.standard_normal((400, 3))
    ends = rng.standard_normal((400, 3))
    got, n_hits = check_hits(starts, ends, tris)
    assert n_hits > 20
    hits = got.hit
    np.testing.assert_allclose(
        got.point[hits],
        np.einsum("ni,nij->nj", got.barycentric[hits], tris[hits]),
        atol=1e-9,
    )


def through(point, direction):
    """A segment whose midpoint is exactly ``point`` (integer input keeps it exact)."""
    return point + direction, point - direction


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_hit_through_vertices_and_edge_midpoints(rng, offset):
    starts, ends, tris = [], [], []
    for _ in range(60):
        tri = rng.integers(-50, 50, (3, 3)).astype(float) + offset
        targets = list(tri) + [(tri[0] + tri[1]) / 2, (tri[1] + tri[2]) / 2, (tri[2] + tri[0]) / 2]
        for x in targets:
            s, e = through(x, rng.integers(-20, 20, 3).astype(float))
            starts.append(s)
            ends.append(e)
            tris.append(tri)
    _, n_hits = check_hits(np.array(starts), np.array(ends), np.array(tris))
    assert n_hits > 300  # nearly all of them hit exactly at a vertex or an edge


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_hit_one_ulp_outside_an_edge(rng, offset):
    starts, ends, tris = [], [], []
    for _ in range(100):
        tri = rng.standard_normal((3, 3)) + offset
        t = rng.uniform(0.1, 0.9)
        edge_point = tri[0] + t * (tri[1] - tri[0])  # on edge ab up to rounding
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        for axis in range(3):
            for direction in (-np.inf, np.inf):
                x = edge_point.copy()
                x[axis] = np.nextafter(x[axis], direction)
                starts.append(x + normal)
                ends.append(x - normal)
                tris.append(tri)
        starts.append(edge_point + normal)
        ends.append(edge_point - normal)
        tris.append(tri)
    got, n_hits = check_hits(np.array(starts), np.array(ends), np.array(tris))
    assert 0 < n_hits < len(starts)  # both sides of the edge occur


def test_hit_coplanar_and_endpoint_on_triangle(rng):
    starts, ends, tris = [], [], []
    for _ in range(50):
        tri = rng.integers(-9, 10, (3, 3)).astype(float)
        inside = (tri[0] + tri[1] + tri[2]) / 4 + tri[0] / 4  # exact: weights 1/2, 1/4, 1/4
        # in the plane, through the triangle: no hit
        starts.append(inside + (tri[1] - tri[0]))
        ends.append(inside - (tri[1] - tri[0]))
        tris.append(tri)
        # starting on the triangle (t = 0) and ending on it (t = 1)
        out = rng.integers(-9, 10, 3).astype(float)
        starts += [inside, out, tri[2], (tri[0] + tri[1]) / 2]
        ends += [out, inside, out, out]
        tris += [tri] * 4
        # zero-length segment on the triangle
        starts.append(inside)
        ends.append(inside)
        tris.append(tri)
    got, n_hits = check_hits(np.array(starts), np.array(ends), np.array(tris))
    assert n_hits > 100
    assert np.all(~got.hit[::6])  # the coplanar ones
    assert np.all(got.t[1::6][got.hit[1::6]] == 0.0)
    assert np.all(got.hit[5::6]) and np.all(got.t[5::6] == 0.0)  # zero length on it


def test_hit_zero_length_segments(rng):
    # a zero-length segment is a point: it hits (t = 0) exactly when the point lies on the
    # closed triangle: vertices, edge points, 1 ulp off an edge in the plane, off the plane,
    # and zero-area triangles (a point on their segment hits)
    points, tris = [], []
    for _ in range(60):
        tri = rng.integers(-9, 10, (3, 3)).astype(float)
        if rng.random() < 0.2:  # collinear: c on the line through a and b
            tri[2] = tri[0] + 2.0 * (tri[1] - tri[0])
        middle = (tri[0] + tri[1]) / 2
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        points += [tri[0], tri[2], middle, (tri[0] + tri[1] + 2 * tri[2]) / 4,
                   np.nextafter(middle, middle + (middle - tri[2])), middle + normal,
                   (tri[1] + tri[2]) / 2]
        tris += [tri] * 7
    points = np.array(points)
    got, n_hits = check_hits(points, points.copy(), np.array(tris))
    assert 150 < n_hits < len(points)
    assert np.all(got.t[got.hit] == 0.0)


def test_hit_slivers(rng):
    starts, ends, tris = [], [], []
    for _ in range(200):
        a, b = rng.standard_normal((2, 3))
        c = (
            a
            + rng.uniform(0, 1) * (b - a)
            + rng.choice([1e-15, 1e-10, 0.0]) * rng.standard_normal(3)
        )
        tri = np.array([a, b, c])
        x = a + rng.uniform(0, 1) * (b - a)
        direction = rng.standard_normal(3)
        starts.append(x + direction)
        ends.append(x - direction)
        tris.append(tri)
    _, n_hits = check_hits(np.array(starts), np.array(ends), np.array(tris), slivers=True)
    assert n_hits > 50


@settings(max_examples=100)
@given(
    data=st.lists(st.integers(-4, 4), min_size=15, max_size=15),
    scale=st.sampled_from([1.0, 0.5, 1e-3, 1e6]),
)
def test_hit_hypothesis_small_integers(data, scale):
    """Small integer coordinates make vertex, edge and coplanar cases frequent."""
    v = np.array(data, dtype=float).reshape(5, 3) * scale
    check_hits(v[3:4], v[4:5], v[None, :3])


def test_hit_api():
    r = triangle.intersect_segments([[0.2, 0.2, 1]] * 2, [0.2, 0.2, -1], UNIT)
    assert r.hit.shape == (2,) and np.all(r.hit)
    r = triangle.intersect_segments(np.zeros((0, 3)), np.zeros((0, 3)), UNIT)
    assert r.hit.shape == (0,)
    with pytest.raises(ValueError, match="triangles"):
        triangle.intersect_segments([0, 0, 1], [0, 0, -1], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="starts"):
        triangle.intersect_segments([0, np.nan, 1], [0, 0, -1], UNIT)
    with pytest.raises(ValueError, match="points"):
        triangle.closest_points([0, 1], UNIT)
    with pytest.raises(ValueError, match="rows"):
        triangle.closest_points(np.zeros((3, 3)), np.zeros((2, 3, 3)))


# ---- symbolic crossings: watertight on closed meshes ------------------------------------


def closed_cone(k, radius=10**6, height=777_777):
    """A convex cone: apex, k rim vertices (integers) and a flat base fanned from its centre.

    Faces are oriented with outward normals. Vertex 0 is the apex, 1 the base centre.
    """
    angles = 2 * np.pi * np.arange(k) / k
    rim = np.stack(
        [np.round(radius * np.cos(angles)), np.round(radius * np.sin(angles)), np.zeros(k)], axis=1
    )
    vertices = np.vstack([[0.0, 0.0, height], [0.0, 0.0, 0.0], rim])
    faces = []
    for i in range(k):
        r0, r1 = 2 + i, 2 + (i + 1) % k
        faces.append((r0, r1, 0))
        faces.append((1, r1, r0))
    return vertices, np.array(faces)


def grid_cube(n):
    """The cube [0, n]^3, every face split into n*n squares of two triangles, outward."""
    vertices = {}
    faces = []

    def vid(p):
        return vertices.setdefault(tuple(p), len(vertices))

    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for side in (0, n):
            for i in range(n):
                for j in range(n):
                    corners = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0, 0, 0]
                        p[axis], p[u], p[v] = side, i + di, j + dj
                        corners.append(vid(p))
                    q = corners if side == n else corners[::-1]  # (u x v) = +axis
                    faces += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
    verts = np.zeros((len(vertices), 3))
    for p, i in vertices.items():
        verts[i] = p
    return verts, np.array(faces)


def assert_closed_and_oriented(faces):
    edges = {}
    for f in faces:
        for k in range(3):
            edge = (f[k], f[(k + 1) % 3])
            edges[edge] = edges.get(edge, 0) + 1
    assert all(count == 1 for count in edges.values())
    assert all((b, a) in edges for a, b in edges)


def convex_side(vertices, faces):
    """side(p): -1 strictly inside a convex closed mesh, 0 on its surface, 1 outside.

    Exact: every coordinate used here is a multiple of 1/8, so scaled by 8 it is an
    integer and the face tests are done in Python integers.
    """

    def scaled(p):
        q = np.asarray(p, dtype=float) * 8
        assert np.all(q == np.round(q))
        return [int(x) for x in q]

    planes = []
    for f in faces:
        a, b, c = (scaled(vertices[i]) for i in f)
        e0 = [b[i] - a[i] for i in range(3)]
        e1 = [c[i] - a[i] for i in range(3)]
        n = [
            e0[1] * e1[2] - e0[2] * e1[1],
            e0[2] * e1[0] - e0[0] * e1[2],
            e0[0] * e1[1] - e0[1] * e1[0],
        ]
        planes.append((n, sum(n[i] * a[i] for i in range(3))))

    def side(p):
        q = scaled(p)
        worst = -1
        for n, offset in planes:
            height = sum(n[i] * q[i] for i in range(3)) - offset
            worst = max(worst, (height > 0) - (height < 0))
        return worst

    return side


def crossings(s, e, vertices, faces):
    m = len(faces)
    return triangle.segment_crossings(
        np.tile(s, (m, 1)), np.tile(e, (m, 1)), vertices[faces], faces
    ).astype(int)


def check_watertight(vertices, faces, interior, targets, rng):
    assert_closed_and_oriented(faces)
    side = convex_side(vertices, faces)
    assert side(interior) == -1
    for x in targets:
        outside = 2 * x - interior  # beyond the boundary point x, seen from the interior
        c = crossings(interior, outside, vertices, faces)
        assert c.sum() == -1 and np.abs(c).sum() == 1  # exits once, through x
        c = crossings(outside, interior, vertices, faces)
        assert c.sum() == 1 and np.abs(c).sum() == 1
        # through x, on through the interior and out of the far side: both ends outside
        beyond = x + 1000 * (interior - x)
        assert side(beyond) == 1
        c = crossings(outside, beyond, vertices, faces)
        assert c.sum() == 0 and np.abs(c).sum() == 2
        # a random segment with midpoint exactly x: winding difference from the exact test
        d = rng.integers(-3, 4, 3).astype(float) * (1 + rng.integers(0, 5))
        s, e = x + d, x - d
        side_s = side(s)
        side_e = side(e)
        if side_s != 0 and side_e != 0:
            c = crossings(s, e, vertices, faces)
            assert c.sum() == int(side_e < 0) - int(side_s < 0)


@pytest.mark.parametrize("k", [3, 4, 5, 8, 17, 32])
def test_crossings_watertight_cone(k, rng):
    vertices, faces = closed_cone(k)
    interior = np.array([0.0, 0.0, 2.0 * 77_777])
    rim_mid = [(vertices[2 + i] + vertices[2 + (i + 1) % k]) / 2 for i in range(k)]
    slant_mid = [(vertices[0] + vertices[2 + i]) / 2 for i in range(k)]
    base_mid = [(vertices[1] + vertices[2 + i]) / 2 for i in range(k)]
    targets = list(vertices) + rim_mid + slant_mid + base_mid
    check_watertight(vertices, faces, interior, targets, rng)
    # through the apex and the base centre along the axis: exactly once in, once out
    c = crossings([0, 0, -5.0], [0, 0, 10.0**6], vertices, faces)
    assert c.sum() == 0 and np.abs(c).sum() == 2
    c = crossings([0, 0, 5.0], [0, 0, 10.0**6], vertices, faces)
    assert c.sum() == -1 and np.abs(c).sum() == 1


@pytest.mark.parametrize("n", [1, 2, 4])
def test_crossings_watertight_grid_cube(n, rng):
    vertices, faces = grid_cube(n)
    interior = np.array([n / 2, n / 2, n / 2]) + np.array([0.25, 0.125, -0.125]) * (n > 1)
    mids = [(vertices[f[i]] + vertices[f[(i + 1) % 3]]) / 2 for f in faces for i in range(3)]
    targets = list(vertices) + mids[::3]
    check_watertight(vertices, faces, interior, targets, rng)
    # segments lying in a face plane, along grid lines, through the whole cube
    for axis in range(3):
        s = np.zeros(3)
        s[axis] = -1
        e = np.zeros(3)
        e[axis] = n + 1
        for offset in ([0, 0], [0, n], [n / 2, 0], [n / 2, n / 2]):
            others = [i for i in range(3) if i != axis]
            s2, e2 = s.copy(), e.copy()
            s2[others], e2[others] = offset, offset
            c = crossings(s2, e2, vertices, faces)
            assert c.sum() == 0 and np.abs(c).sum() % 2 == 0
            if 0 < offset[0] < n and 0 < offset[1] < n:  # through the interior
                assert np.abs(c).sum() == 2


def test_crossings_random_segments_grid_cube(rng):
    vertices, faces = grid_cube(2)
    side = convex_side(vertices, faces)
    for _ in range(150):
        s, e = rng.integers(-1, 4, (2, 3)).astype(float)
        c = crossings(s, e, vertices, faces)
        if all(
            not (np.all((p >= 0) & (p <= 2)) and np.any((p == 0) | (p == 2))) for p in (s, e)
        ):  # neither end on the surface
            assert c.sum() == int(side(e) < 0) - int(side(s) < 0)


def test_crossings_agree_with_exact_hits_when_generic(rng):
    tris = rng.standard_normal((300, 3, 3))
    starts = rng.standard_normal((300, 3)) * 2
    ends = rng.standard_normal((300, 3)) * 2
    idx = np.arange(900).reshape(300, 3)
    c = triangle.segment_crossings(starts, ends, tris, idx)
    h = triangle.intersect_segments(starts, ends, tris)
    np.testing.assert_array_equal(c != 0, h.hit)
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    side = np.einsum("ij,ij->i", starts - tris[:, 0], normal)
    np.testing.assert_array_equal(c[h.hit], np.sign(side[h.hit]))
    # repeated indices: degenerate, never crossed
    assert triangle.segment_crossings([0.2, 0.2, 1], [0.2, 0.2, -1], UNIT, [0, 0, 1]) == 0
    with pytest.raises(ValueError, match="indices"):
        triangle.segment_crossings([0.2, 0.2, 1], [0.2, 0.2, -1], UNIT, [-1, 0, 1])


def test_kernels_python_twins_agree(rng):
    """The .py_func twins run the same algorithm without numba."""
    for _ in range(20):
        p, a, b, c, s, e = rng.standard_normal((6, 3))
        assert kernels.closest_point_triangle(p, a, b, c) == pytest.approx(
            kernels.closest_point_triangle.py_func(p, a, b, c)
        )
        assert (
            kernels.segment_triangle_hit(s, e, a, b, c)[0]
            == (kernels.segment_triangle_hit.py_func(s, e, a, b, c)[0])
        )


def _scalar_kernel_agrees(starts, ends, tris):
    """Assert segment_triangle_t gives segment_triangle_hit's decision and t on every row;
    returns the number of hits."""
    from geom._kernels.triangle import segment_triangle_hit, segment_triangle_t

    hits = 0
    for i in range(len(starts)):
        s, e, (a, b, c) = starts[i], ends[i], tris[i]
        hit, t = segment_triangle_hit(s, e, a, b, c)[:2]
        hits += hit
        t_scalar = segment_triangle_t(*s, *e, *a, *b, *c)
        assert (t_scalar < np.inf) == hit, i
        assert t_scalar == t or not hit, i
    return hits


def test_scalar_segment_kernel_equals_the_array_kernel(rng):
    # segment_triangle_t (scalars, inlined filters, for the mesh and heightfield searches)
    # must give the decision and the t of segment_triangle_hit bit for bit
    n = 4000
    tris = rng.integers(-4, 5, (n, 3, 3)).astype(float)
    starts = rng.integers(-4, 5, (n, 3)).astype(float) / 2
    ends = rng.integers(-4, 5, (n, 3)).astype(float) / 2
    ends[::7] = starts[::7]  # zero length
    tris[1::7, 2] = 2 * tris[1::7, 1] - tris[1::7, 0]  # zero area
    slivers = rng.standard_normal((n // 4, 3))
    tris[2::4, 2] = tris[2::4, 0] + 1e-13 * slivers[: len(tris[2::4])]  # near-degenerate
    assert 150 < _scalar_kernel_agrees(starts, ends, tris) < n


def test_scalar_segment_kernel_equals_the_array_kernel_on_floats(rng):
    # segment_triangle_t shares its filters' work (pivot s for the edges, the triangle's own
    # edges for the sides); segment_triangle_hit runs one orient3d per sign: the same exact
    # decisions and t on float triangles, segments through their vertices and edges, long
    # segments through tiny triangles far from the origin, and tiny coordinates
    n = 3000
    tris = rng.normal(size=(n, 3, 3))
    starts, ends = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    weights = rng.integers(0, 3, (n, 3)).astype(float)
    weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1.0)
    through = np.einsum("ni,nij->nj", weights, tris)  # vertices, edge points, centroids
    k = n // 3
    starts[:k], ends[:k] = through[:k] - (ends[:k] - starts[:k]), through[:k] + ends[:k]
    tiny = 1e3 + 1e-6 * rng.normal(size=(k, 3, 3))
    tris[k:2 * k] = tiny
    starts[k:2 * k] = tiny.mean(axis=1) - rng.normal(size=(k, 3))
    ends[k:2 * k] = 2 * tiny.mean(axis=1) - starts[k:2 * k]
    tris[2 * k:2 * k + 100] *= 1e-160
    starts[2 * k:2 * k + 100] *= 1e-160
    ends[2 * k:2 * k + 100] *= 1e-160
    # exactly coplanar points with large integer coordinates, whose float determinants are
    # rounded (so only exact fallbacks get their zero signs right): s, e, a, b on the plane
    # z = x + y (the segment's line meets the edge a-b), or s on the plane of the triangle
    m = 2 * k + 100
    xy = rng.integers(-2**25, 2**25, (n - m, 4, 2)).astype(float)
    on_plane = np.concatenate([xy, xy.sum(axis=2, keepdims=True)], axis=2)
    starts[m:], ends[m:] = on_plane[:, 0], on_plane[:, 1]
    tris[m:, 0], tris[m:, 1] = on_plane[:, 2], on_plane[:, 3]
    tris[m:, 2] = rng.integers(-2**25, 2**25, (n - m, 3))
    half = m + (n - m) // 2
    tris[half:, 2, 2] = tris[half:, 2, :2].sum(axis=1)  # now the triangle lies in the plane
    ends[half:, 2] += rng.choice([-1.0, 1.0], n - half) * 2.0**20  # and e does not
    assert 800 < _scalar_kernel_agrees(starts, ends, tris) < n


def test_crossing_t_of_long_segments_through_tiny_triangles(rng):
    # the case the volumes over the triangle's own edges are for: a segment 1e6 times longer
    # than the triangle (orient3d measured from the far ends cancels); t must stay within
    # the documented 2**-39 of the exact crossing (the mesh search prunes with that slack)
    n = 300
    centres = rng.uniform(-1, 1, (n, 3))
    tris = centres[:, None, :] + 1e-6 * rng.standard_normal((n, 3, 3))
    through = tris.mean(axis=1)
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    starts = through - rng.uniform(0.5, 2, (n, 1)) * direction
    ends = through + rng.uniform(0.5, 2, (n, 1)) * direction
    got = triangle.intersect_segments(starts, ends, tris)
    checked = 0
    for i in range(n):
        hit, t, _ = exact_segment_triangle(starts[i], ends[i], tris[i])
        assert got.hit[i] == hit
        if hit:
            checked += 1
            assert abs(got.t[i] - float(t)) <= 2.0**-39, i
    assert checked > 250
