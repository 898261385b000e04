"""Heightfield: exact cases, brute force, exact rationals, trimesh and TriangleMesh."""

import pickle

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

import geom
from geom._jit import njit
from geom._kernels.triangle import closest_point_triangle, segment_triangle_hit
from geom.heightfield import Heightfield
from geom.predicates import orient3d
from geom.testing.oracles import heightfield_contains_exact as exact_contains
from geom.testing.strategies import heightfields as fields

try:  # the mesh helper's TriangleMesh; these cross-checks wait for it
    import geom._kernels.mesh  # noqa: F401
    from geom.mesh import TriangleMesh
except ImportError:  # pragma: no cover - removed once geom.mesh lands
    TriangleMesh = None

needs_mesh = pytest.mark.skipif(TriangleMesh is None, reason="geom.mesh.TriangleMesh not landed")


# ---------------------------------------------------------------------------------------
# oracles


@njit
def _brute_closest(vertices, faces, points):
    """Every triangle, no hierarchy: min squared distance, smallest index on ties."""
    n = points.shape[0]
    d2_best = np.full(n, np.inf)
    index = np.full(n, -1, np.intp)
    closest = np.empty((n, 3))
    for j in range(n):
        p = points[j]
        for f in range(faces.shape[0]):
            a = vertices[faces[f, 0]]
            b = vertices[faces[f, 1]]
            c = vertices[faces[f, 2]]
            qx, qy, qz, _, _, _, d2 = closest_point_triangle(p, a, b, c)
            if d2 < d2_best[j]:
                d2_best[j] = d2
                index[j] = f
                closest[j, 0] = qx
                closest[j, 1] = qy
                closest[j, 2] = qz
    return closest, np.sqrt(d2_best), index


@njit
def _brute_first_hit(vertices, faces, starts, ends, candidates):
    """Min t over the triangles ``candidates``, smallest index on ties."""
    n = starts.shape[0]
    t_best = np.full(n, np.inf)
    index = np.full(n, -1, np.intp)
    for j in range(n):
        for f in candidates:
            a = vertices[faces[f, 0]]
            b = vertices[faces[f, 1]]
            c = vertices[faces[f, 2]]
            hit, t, _, _, _ = segment_triangle_hit(starts[j], ends[j], a, b, c)
            if hit and (t < t_best[j] or (t == t_best[j] and f < index[j])):
                t_best[j] = t
                index[j] = f
    return t_best, index


@njit
def _brute_first_hit_cells(xs, zs, ys, s, e, i0, i1, k0, k1):
    """Min t over both triangles of every cell (i, k), i0 <= i < i1, k0 <= k < k1.

    The triangles are assembled here from the documented convention (triangle 0 of cell
    (i, k) is (i, k), (i+1, k+1), (i+1, k); triangle 1 is (i, k), (i, k+1), (i+1, k+1)).
    """
    nz = zs.shape[0]
    t_best = np.inf
    best = -1
    tri = np.empty((3, 3))
    for i in range(i0, i1):
        for k in range(k0, k1):
            for t in range(2):
                corners = ((i, k), (i + 1, k + 1), (i + 1, k)) if t == 0 else (
                    (i, k), (i, k + 1), (i + 1, k + 1))
                for c in range(3):
                    vi, vk = corners[c]
                    tri[c, 0] = xs[vi]
                    tri[c, 1] = ys[vi, vk]
                    tri[c, 2] = zs[vk]
                hit, th, _, _, _ = segment_triangle_hit(s, e, tri[0], tri[1], tri[2])
                index = 2 * (i * (nz - 1) + k) + t
                if hit and (th < t_best or (th == t_best and index < best)):
                    t_best = th
                    best = index
    return t_best, best


def brute_first_hit(field, starts, ends, cells=None):
    """First hits by brute force: over every triangle, or the cells ((i0, i1), (k0, k1))."""
    starts, ends = np.atleast_2d(starts).astype(float), np.atleast_2d(ends).astype(float)
    if cells is None:
        vertices, faces = field.mesh_arrays()
        return _brute_first_hit(vertices, faces, starts, ends,
                                np.arange(len(faces), dtype=np.intp))
    (i0, i1), (k0, k1) = cells
    t = np.empty(len(starts))
    index = np.empty(len(starts), dtype=np.intp)
    for j in range(len(starts)):
        t[j], index[j] = _brute_first_hit_cells(field.xs, field.zs, field.ys, starts[j], ends[j],
                                                i0, i1, k0, k1)
    return t, index


def closed_arrays(field, bottom):
    """The closed solid as a triangle mesh cut off at y = ``bottom``: the top's faces (same
    indices), then the walls (two triangles per border edge, from the rim to the bottom),
    then a fan closing the bottom. Below the field's points the walls are the same surface.
    """
    vertices, faces = field.mesh_arrays()
    nx, nz = field.shape
    ring = []  # boundary vertex ids, counter-clockwise seen from above
    ring += [i * nz for i in range(nx)]                       # k = 0, x increasing
    ring += [(nx - 1) * nz + k for k in range(1, nz)]         # i = nx-1, z increasing
    ring += [i * nz + nz - 1 for i in range(nx - 2, -1, -1)]  # k = nz-1, x decreasing
    ring += [k for k in range(nz - 2, 0, -1)]                 # i = 0, z decreasing
    ring = np.array(ring)
    base = vertices[ring].copy()
    base[:, 1] = bottom
    below = len(vertices) + np.arange(len(ring))
    all_vertices = np.vstack([vertices, base])
    sides = []
    for a in range(len(ring)):
        b = (a + 1) % len(ring)
        sides += [[ring[a], ring[b], below[a]], [ring[b], below[b], below[a]]]
    centre = len(all_vertices)
    all_vertices = np.vstack([all_vertices, base.mean(axis=0)])
    bottom_faces = [[below[a], below[(a + 1) % len(ring)], centre] for a in range(len(ring))]
    return all_vertices, np.vstack([faces, sides, bottom_faces]).astype(np.intp)


def check_against_closed_brute_force(field, starts, ends, hits, t=None, index=None):
    """First crossings ``hits`` of the field against a brute force (or the given ``t,
    index``) over the triangles of :func:`closed_arrays`.

    Where the top is hit first: the same t and triangle. Where a wall face is: the same t
    to rounding (ours may be the wall or, at the rim, the top). The one allowed difference:
    a segment lying in a top triangle's plane that only touches the rim (the rim is the
    top's and a segment in a triangle's plane does not hit it; the mesh's wall faces report
    the touch), where we report the next crossing or none.
    """
    low = min(field.ys.min(), starts[:, 1].min(), ends[:, 1].min())
    vertices, faces = closed_arrays(field, bottom=low - 50.0)
    top = 2 * (field.shape[0] - 1) * (field.shape[1] - 1)
    if t is None:
        t, index = _brute_first_hit(vertices, faces, starts, ends,
                                    np.arange(len(faces), dtype=np.intp))
    assert (index < len(faces) - (len(vertices) - field.ys.size - 1)).all()  # no bottom
    differ = (hits.hit != (index >= 0)) | ~np.isclose(hits.t, t, rtol=0, atol=1e-12)
    for j in np.flatnonzero(differ):
        assert index[j] >= top and hits.t[j] > t[j]
        assert any(orient3d(*vertices[f], starts[j]) == 0 and orient3d(*vertices[f], ends[j]) == 0
                   for f in faces[:top])
    same = ~differ
    on_top = same & (index >= 0) & (index < top) & (hits.index >= 0)
    np.testing.assert_array_equal(hits.t[on_top], t[on_top])
    np.testing.assert_array_equal(hits.index[on_top], index[on_top])
    # a wall reported where the brute force finds a wall face
    assert (index[same & (hits.index < -1)] >= top).all()
    assert np.isnan(hits.point[~hits.hit]).all()
    return differ.sum()


def trimesh_of(field):
    vertices, faces = field.mesh_arrays()
    return trimesh.Trimesh(vertices, faces, process=False)


# ---------------------------------------------------------------------------------------
# strategies


def special_points(field, rng, n):
    """Points on grid vertices, grid lines, diagonals, the surface and around the field."""
    lower, upper = field.top_bounds()
    xs, zs = field.xs, field.zs
    x = rng.uniform(lower[0] - 0.5, upper[0] + 0.5, n)
    z = rng.uniform(lower[2] - 0.5, upper[2] + 0.5, n)
    kind = rng.integers(0, 4, n)
    i = rng.integers(0, len(xs), n)
    k = rng.integers(0, len(zs), n)
    x = np.where(kind == 1, xs[i], x)                      # on an x grid line
    z = np.where(kind == 2, zs[k], z)                      # on a z grid line
    x = np.where(kind == 3, xs[i], x)                      # on a grid vertex
    z = np.where(kind == 3, zs[k], z)
    on_diagonal = rng.random(n) < 0.15
    ic = np.minimum(i, len(xs) - 2)
    kc = np.minimum(k, len(zs) - 2)
    x = np.where(on_diagonal, 0.5 * (xs[ic] + xs[ic + 1]), x)
    z = np.where(on_diagonal, 0.5 * (zs[kc] + zs[kc + 1]), z)
    y = rng.uniform(lower[1] - 1.0, upper[1] + 1.0, n)
    surface = field.height(x, z)
    on_surface = (rng.random(n) < 0.3) & np.isfinite(surface)
    y = np.where(on_surface, surface, y)
    return np.column_stack([x, y, z])


# ---------------------------------------------------------------------------------------
# exact cases


def test_single_cell_diagonal_is_ours():
    # The 1 at v11 = (i+1, k+1), on our diagonal v00-v11: the centre is at 0.5. With the
    # other diagonal (v10-v01, both 0) it would be 0.
    field = Heightfield([[0.0, 0.0], [0.0, 1.0]])
    assert field.height(0.5, 0.5) == 0.5
    assert field.contains([[0.5, 0.49, 0.5]]).tolist() == [True]
    assert field.contains([[0.5, 0.25, 0.5]]).tolist() == [True]   # outside on v10-v01
    assert field.contains([[0.5, 0.5, 0.5]]).tolist() == [False]   # on the surface
    assert field.signed_distance([0.5, 0.5, 0.5]) == 0.0
    # The 1 at v10 = (i+1, k): the centre is on our diagonal between two zeros: 0, where
    # the other diagonal (through v10 = 1 and v01 = 0) would give 0.5.
    field = Heightfield([[0.0, 0.0], [1.0, 0.0]])
    assert field.height(0.5, 0.5) == 0.0
    assert field.contains([[0.5, 0.25, 0.5]]).tolist() == [False]
    assert field.contains([[0.5, -1e-300, 0.5]]).tolist() == [True]
    # the two halves: triangle 0 (x side) rises to 1 at v10, triangle 1 stays at 0
    assert field.height(0.75, 0.25) == pytest.approx(0.5)
    assert field.height(0.25, 0.75) == 0.0
    hits = field.intersect_segments([[0.75, 2, 0.25], [0.25, 2, 0.75]],
                                    [[0.75, -2, 0.25], [0.25, -2, 0.75]])
    assert hits.hit.all() and hits.index.tolist() == [0, 1]
    np.testing.assert_allclose(hits.point[:, 1], [0.5, 0.0])


def test_planar_field_is_analytic():
    a, b = 0.5, -0.25
    nx, nz = 9, 7
    dx, dz = 0.5, 0.25
    origin = np.array([1.0, -2.0, 3.0])
    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    field = Heightfield(a * i + b * k, spacing=(dx, dz), origin=origin)
    slope = np.array([-a / dx, 1.0, -b / dz])
    unit = slope / np.linalg.norm(slope)

    def plane_height(x, z):
        return origin[1] + a * (x - origin[0]) / dx + b * (z - origin[2]) / dz

    rng = np.random.default_rng(5)
    # footprint interior points, with the foot of the perpendicular inside the footprint
    feet = np.column_stack([rng.uniform(origin[0] + 0.5, origin[0] + 3.5, 400), np.zeros(400),
                            rng.uniform(origin[2] + 0.3, origin[2] + 1.2, 400)])
    feet[:, 1] = plane_height(feet[:, 0], feet[:, 2])
    offsets = rng.uniform(-0.2, 0.2, 400)
    points = feet + offsets[:, None] * unit
    np.testing.assert_allclose(field.signed_distance(points), offsets, atol=1e-12)
    closest = field.closest_point(points)
    np.testing.assert_allclose(closest.point, feet, atol=1e-12)
    np.testing.assert_allclose(closest.distance, np.abs(offsets), atol=1e-12)
    np.testing.assert_allclose(field.normal(points), np.tile(unit, (400, 1)), atol=1e-12)
    np.testing.assert_array_equal(field.contains(points),
                                  points[:, 1] < plane_height(points[:, 0], points[:, 2]))
    np.testing.assert_allclose(field.height(points[:, 0], points[:, 2]),
                               plane_height(points[:, 0], points[:, 2]), atol=1e-12)
    np.testing.assert_allclose(field.vertical_distance(points),
                               points[:, 1] - plane_height(points[:, 0], points[:, 2]),
                               atol=1e-12)
    # vertical segments: t where y crosses the plane
    starts = points + [0.0, 5.0, 0.0]
    ends = points - [0.0, 5.0, 0.0]
    hits = field.intersect_segments(starts, ends)
    assert hits.hit.all()
    expected_t = (starts[:, 1] - plane_height(points[:, 0], points[:, 2])) / 10.0
    np.testing.assert_allclose(hits.t, expected_t, atol=1e-12)
    np.testing.assert_allclose(hits.normal, np.tile(unit, (400, 1)), atol=1e-12)
    # a segment within the plane does not hit it; one crossing it at a known t does
    vertices = field.mesh_arrays()[0]  # exactly coplanar: a, b, dx, dz are dyadic
    inplane = field.intersect_segments(vertices[1 * nz + 1], vertices[7 * nz + 5])
    assert not inplane.hit and inplane.index == -1 and np.isnan(inplane.point).all()
    crossing = field.intersect_segments(feet[0] + unit, feet[0] - 3 * unit)
    assert crossing.hit and crossing.t == pytest.approx(0.25, abs=1e-12)


def test_off_footprint_policy():
    # issue 16: the solid is closed by vertical walls along the footprint's border
    field = Heightfield(np.ones((3, 4)), spacing=(1.0, 2.0))
    # under the surface's level but beyond the footprint: outside, NaN height
    assert not field.contains([-0.1, 0.0, 1.0])
    assert not field.contains([1.0, 0.0, 6.0 + 1e-12])
    assert not field.contains([2.0, 0.0, 6.0])  # on a corner line of the walls
    assert not field.contains([1.0, 0.0, 6.0])  # on a wall
    assert field.contains([1.0, 0.0, 6.0 - 1e-12])
    assert np.isnan(field.height(2.0 + 1e-9, 1.0))
    assert np.isnan(field.vertical_distance([5.0, 0.0, 0.0]))
    # distance from beside the field: to the rim above it, to the wall below it
    assert field.signed_distance([-3.0, 1.0, 2.0]) == pytest.approx(3.0)
    assert field.signed_distance([-3.0, 4.0, 2.0]) == pytest.approx(np.hypot(3.0, 3.0))
    assert field.signed_distance([-3.0, -3.0, 2.0]) == 3.0
    np.testing.assert_array_equal(field.normal([-3.0, -3.0, 2.0]), [-1.0, 0.0, 0.0])
    # the walls are surface: a horizontal segment under the field hits the first one
    hit = field.intersect_segments([-1.0, 0.0, 1.0], [3.0, 0.0, 1.0])
    assert hit.hit and hit.t == 0.25 and hit.index == -2
    # a segment partly off the footprint crossing the patch above the rim hits the patch
    hit = field.intersect_segments([-1.0, 2.0, 1.0], [1.0, 0.5, 1.0])
    assert hit.hit and hit.point[1] == pytest.approx(1.0)
    # the solid reaches down without end
    assert field.bounds()[0, 1] == -np.inf
    np.testing.assert_array_equal(field.top_bounds(), [[0.0, 1.0, 0.0], [2.0, 1.0, 6.0]])


def test_vertical_segments_through_vertices_and_edge_midpoints():
    rng = np.random.default_rng(11)
    field = Heightfield(rng.normal(size=(9, 8)), spacing=(0.7, 0.3), origin=(0.1, 0.2, 0.3))
    xs, zs = field.xs, field.zs
    xm = 0.5 * (xs[:-1] + xs[1:])
    zm = 0.5 * (zs[:-1] + zs[1:])
    grids = [np.meshgrid(xs, zs, indexing="ij"), np.meshgrid(xm, zs, indexing="ij"),
             np.meshgrid(xs, zm, indexing="ij"), np.meshgrid(xm, zm, indexing="ij")]
    x = np.concatenate([g[0].ravel() for g in grids])
    z = np.concatenate([g[1].ravel() for g in grids])
    lower, upper = field.top_bounds()
    for y0, y1 in ((upper[1] + 1, lower[1] - 1), (lower[1] - 1, upper[1] + 1)):
        starts = np.column_stack([x, np.full_like(x, y0), z])
        ends = np.column_stack([x, np.full_like(x, y1), z])
        hits = field.intersect_segments(starts, ends)
        assert hits.hit.all()
        np.testing.assert_allclose(hits.point[:, 1], field.height(x, z), atol=1e-12)
        t, index = brute_first_hit(field, starts, ends)
        np.testing.assert_array_equal(hits.t, t)
        np.testing.assert_array_equal(hits.index, index)
    # starting exactly on the surface at a grid vertex: t = 0
    vx, vz = np.meshgrid(np.arange(9), np.arange(8), indexing="ij")
    surface = np.column_stack([xs[vx.ravel()], field.ys[vx.ravel(), vz.ravel()], zs[vz.ravel()]])
    for direction in ([0, -1, 0], [0, 1, 0], [0.3, -1, 0.2]):
        hits = field.intersect_segments(surface, surface + direction)
        assert hits.hit.all() and (hits.t == 0).all()
        np.testing.assert_array_equal(hits.point, surface)
    # zero-length segments on the surface hit at t = 0, off it they miss
    assert field.intersect_segments(surface, surface).hit.all()
    assert not field.intersect_segments(surface + [0, 1e-9, 0], surface + [0, 1e-9, 0]).hit.any()


def test_segments_along_grid_lines_and_diagonals():
    rng = np.random.default_rng(12)
    n = 12
    heights = rng.integers(-2, 3, size=(n, n)).astype(float)  # ties and flat patches
    field = Heightfield(heights, spacing=0.5, origin=(-1.0, 0.0, 2.0))
    xs, zs = field.xs, field.zs
    lower, upper = field.top_bounds()
    starts, ends = [], []
    for i in range(n):
        for y0, y1 in ((upper[1] + 0.5, lower[1] - 0.5), (0.25, 0.25), (-0.5, 1.0)):
            # along x = xs[i] and along z = zs[i], from off the footprint to off it
            starts += [[xs[i], y0, zs[0] - 1], [xs[0] - 1, y0, zs[i]]]
            ends += [[xs[i], y1, zs[-1] + 1], [xs[-1] + 1, y1, zs[i]]]
            # along diagonals (square cells: through grid vertices)
            starts += [[xs[0], y0, zs[i]], [xs[i], y0, zs[0]]]
            ends += [[xs[n - 1 - i], y1, zs[-1]], [xs[-1], y1, zs[n - 1 - i]]]
    # segments along the surface's own edges, between grid vertices
    for _ in range(60):
        i, k = rng.integers(0, n - 1, 2)
        di, dk = [(1, 0), (0, 1), (1, 1)][rng.integers(3)]
        a = [xs[i], field.ys[i, k], zs[k]]
        b = [xs[i + di], field.ys[i + di, k + dk], zs[k + dk]]
        starts += [a, np.add(a, [0, 0.5, 0])]
        ends += [b, np.add(b, [0, -0.5, 0])]
    starts, ends = np.array(starts), np.array(ends)
    hits = field.intersect_segments(starts, ends)
    check_against_closed_brute_force(field, starts, ends, hits)
    assert hits.hit.sum() > len(starts) // 2
    # crossing downwards from above to below always hits
    lines = (starts[:, 1] > upper[1]) & (ends[:, 1] < lower[1])
    assert hits.hit[lines].all()


def test_long_segments_over_a_large_field():
    size = 2048
    u = np.linspace(0, 1, size)
    heights = (0.3 * np.sin(17 * u)[:, None] * np.cos(11 * u)[None, :]
               + 0.05 * np.sin(130 * u)[:, None])
    field = Heightfield(heights, spacing=(1.0, 1.0))
    lower, upper = field.top_bounds()
    rng = np.random.default_rng(13)
    starts, ends = [], []
    for _ in range(6):  # long, shallow segments along x, crossing thousands of cells
        z0 = rng.uniform(0, size - 60)
        starts.append([0.25, upper[1] + 0.01, z0])
        ends.append([size - 1.5, lower[1] - 0.01, z0 + rng.uniform(0, 50)])
    # grazing just above the surface's maximum, then dipping at the far end
    starts.append([3.0, upper[1] + 1e-3, 1500.0])
    ends.append([2040.0, upper[1] - 0.5, 1480.0])
    # the full diagonal, through every grid vertex (i, i)
    starts.append([0.0, upper[1] + 1, 0.0])
    ends.append([size - 1.0, lower[1] - 1, size - 1.0])
    starts, ends = np.array(starts), np.array(ends)
    hits = field.intersect_segments(starts, ends)
    assert hits.hit.all()
    assert np.abs(hits.point[:, 0] - starts[:, 0]).min() > 150  # crossed many cells first
    assert np.abs(hits.point[:, 0] - starts[:, 0]).max() > 1000
    for j in range(len(starts)):
        # brute force over the cells of the bounding box of the segment up to just past our
        # hit (x increases along every segment: cells further on are entered at larger t)
        i1 = min(int(hits.point[j, 0]) + 3, size - 1)
        z = np.array([starts[j, 2], ends[j, 2]])
        k0, k1 = max(int(z.min()) - 1, 0), min(int(z.max()) + 2, size - 1)
        t, index = brute_first_hit(field, starts[j], ends[j], ((0, i1), (k0, k1)))
        assert hits.t[j] == t[0] and hits.index[j] == index[0]


# ---------------------------------------------------------------------------------------
# random fields: brute force, exact rationals, trimesh


@given(fields(), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_random_fields_against_brute_force(field, seed):
    rng = np.random.default_rng(seed)
    points = special_points(field, rng, 60)
    # the closed solid (issue 16): the top's faces, then the walls down to far below
    vertices, faces = closed_arrays(field, bottom=field.ys.min() - 50.0)

    # contains: exact rationals on the same floats
    inside = field.contains(points)
    np.testing.assert_array_equal(inside, exact_contains(field, points))

    # closest point and distance: brute force over every triangle of the closed solid
    closest = field.closest_point(points)
    q, d, index = _brute_closest(vertices, faces, points)
    np.testing.assert_allclose(closest.distance, d, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(points - closest.point, axis=1),
                               closest.distance, rtol=1e-9, atol=1e-12)
    unique = index == closest.index
    np.testing.assert_allclose(closest.point[unique], q[unique], atol=1e-12)
    # the reported triangle holds the reported point (walls: tests/test_heightfield_walls.py)
    for j in np.flatnonzero(~unique & (closest.index >= 0)):
        a, b, c = vertices[faces[closest.index[j]]]
        qx, qy, qz, *_, d2 = closest_point_triangle(points[j], a, b, c)
        np.testing.assert_allclose([qx, qy, qz], closest.point[j], atol=1e-12)

    # signed distance: |sd| == distance, sign == contains
    sd = field.signed_distance(points)
    np.testing.assert_array_equal(sd < 0, inside)
    np.testing.assert_array_equal(np.abs(sd), np.where(inside & (closest.distance == 0),
                                                       5e-324, closest.distance))

    # normals: unit, never NaN; +-(p - q)/d away from the surface
    normals = field.normal(points)
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    far = closest.distance > 1e-6
    expected = (points - closest.point)[far] / closest.distance[far, None]
    expected *= np.where(inside[far], -1.0, 1.0)[:, None]
    np.testing.assert_allclose(normals[far], expected, atol=1e-9)
    assert (normals[(closest.distance == 0) & (closest.index >= 0)][:, 1] > 0).all()

    # first crossings: brute force with the same exact kernel over the closed solid's
    # triangles; same t and same triangle where the top is hit first
    ends = special_points(field, rng, 60)
    ends[(ends == points).all(axis=1), 1] += 1.0  # zero-length segments: tested elsewhere
    hits = field.intersect_segments(points, ends)
    check_against_closed_brute_force(field, points, ends, hits)
    # crossing from inside to a point strictly above the surface must hit
    above = ends[:, 1] > np.nan_to_num(field.height(ends[:, 0], ends[:, 2]), nan=np.inf)
    assert hits.hit[inside & above].all()


def test_against_trimesh():
    rng = np.random.default_rng(21)
    field = Heightfield(rng.normal(size=(14, 11)) * 0.4, spacing=(0.3, 0.45),
                        origin=(-2.0, 1.0, -2.5))
    lower, upper = field.top_bounds()
    # the closed solid, its walls cut off far below every point and segment
    mesh = _closed_solid(field, bottom=lower[1] - 50.0)
    points = rng.uniform(lower - 1.0, upper + 1.0, size=(3000, 3))

    q, d, _ = trimesh.proximity.closest_point(mesh, points)
    closest = field.closest_point(points)
    np.testing.assert_allclose(closest.distance, d, atol=1e-9)
    assert (closest.index < -1).sum() > 100  # many are nearest to a wall

    # first crossings against trimesh's ray test (pure-numpy intersector)
    ends = rng.uniform(lower - 1.0, upper + 1.0, size=(3000, 3))
    directions = ends - points
    length = np.linalg.norm(directions, axis=1)
    intersector = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    locations, rays, _ = intersector.intersects_location(points, directions / length[:, None],
                                                         multiple_hits=True)
    along = np.linalg.norm(locations - points[rays], axis=1)
    first = np.full(len(points), np.inf)
    np.minimum.at(first, rays, along)
    first[first > length] = np.inf
    hits = field.intersect_segments(points, ends)
    clear = np.abs(first - length) > 1e-9  # rays ending on the surface are borderline
    np.testing.assert_array_equal(hits.hit[clear], np.isfinite(first)[clear])
    both = hits.hit & np.isfinite(first)
    np.testing.assert_allclose(hits.t[both] * length[both], first[both], atol=1e-9)
    assert (hits.index < -1).sum() > 100  # many cross a wall first

    # contains against trimesh on the closed solid (patch + vertical sides + bottom)
    solid = _closed_solid(field, bottom=lower[1] - 2.0)
    assert solid.is_watertight
    away = closest.distance > 1e-6
    np.testing.assert_array_equal(field.contains(points)[away], solid.contains(points[away]))


def _closed_solid(field, bottom):
    solid = trimesh.Trimesh(*closed_arrays(field, bottom), process=False)
    assert solid.is_winding_consistent and solid.volume > 0
    return solid


# ---------------------------------------------------------------------------------------
# TriangleMesh (same triangulation, same face order)


@needs_mesh
def test_against_triangle_mesh():
    rng = np.random.default_rng(31)
    field = Heightfield(rng.normal(size=(17, 13)), spacing=(0.5, 0.4), origin=(1.0, 0.0, -1.0))
    lower, upper = field.top_bounds()
    # the closed solid (issue 16), its walls cut off far below every query
    mesh = TriangleMesh(*closed_arrays(field, bottom=lower[1] - 50.0))
    assert mesh.is_closed
    points = special_points(field, rng, 2000)
    ends = special_points(field, rng, 2000)
    ours, theirs = field.closest_point(points), mesh.closest_point(points)
    np.testing.assert_allclose(ours.distance, theirs.distance, rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(field.contains(points), mesh.contains(points))
    np.testing.assert_allclose(field.signed_distance(points), mesh.signed_distance(points),
                               rtol=1e-12, atol=1e-13)
    ours_hits, their_hits = field.intersect_segments(points, ends), mesh.intersect_segments(
        points, ends)
    check_against_closed_brute_force(field, points, ends, ours_hits, their_hits.t,
                                     their_hits.index)
    top = 2 * (field.shape[0] - 1) * (field.shape[1] - 1)
    on_top = (their_hits.index >= 0) & (their_hits.index < top)
    same = ours_hits.index[on_top] == their_hits.index[on_top]
    assert same.mean() > 0.95  # ties between triangles sharing the hit edge may differ


# ---------------------------------------------------------------------------------------
# images, validation, pickling


def test_from_image_fixture(fixtures_dir):
    field = Heightfield.from_image(fixtures_dir / "terrain.png", spacing=(0.1, 0.2),
                                   height_scale=3.0, origin=(1.0, 2.0, 3.0))
    pixels = np.asarray(Image.open(fixtures_dir / "terrain.png"), dtype=np.float64)
    assert field.shape == (pixels.shape[1], pixels.shape[0])
    np.testing.assert_array_equal(field.heights, pixels.T / 65535.0 * 3.0)
    assert field.ys.max() == 5.0 and field.ys.min() == 2.0
    eight = Heightfield.from_image(fixtures_dir / "terrain8.png", height_scale=3.0)
    np.testing.assert_allclose(eight.heights, field.heights, atol=3.0 / 255)


@pytest.mark.parametrize("dtype, full", [(np.uint8, 255), (np.uint16, 65535)])
def test_from_image_orientation_and_scale(tmp_path, dtype, full):
    pixels = np.zeros((5, 8), dtype=dtype)  # 5 rows (z), 8 columns (x)
    pixels[1, 6] = full                      # row 1, column 6
    pixels[4, 0] = full // 2
    path = tmp_path / "image.png"
    Image.fromarray(pixels).save(path)
    field = Heightfield.from_image(path, spacing=(1.0, 1.0), height_scale=2.0)
    assert field.shape == (8, 5)
    assert field.heights[6, 1] == 2.0                         # column -> x index i
    assert field.heights[0, 4] == pytest.approx((full // 2) / full * 2.0)
    assert field.height(6.0, 1.0) == 2.0
    constant = np.full((3, 4), full // 3, dtype=dtype)
    Image.fromarray(constant).save(path)
    flat = Heightfield.from_image(path, height_scale=1.0)
    assert np.ptp(flat.ys) == 0.0
    assert flat.intersect_segments([1, 5, 1], [1, -5, 1]).hit


def test_from_image_rejects_colour_and_junk(tmp_path):
    colour = tmp_path / "colour.png"
    Image.fromarray(np.zeros((4, 4, 3), dtype=np.uint8)).save(colour)
    with pytest.raises(ValueError, match="greyscale"):
        Heightfield.from_image(colour)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="path"):
        Heightfield.from_image(junk)
    with pytest.raises(ValueError, match="height_scale"):
        Heightfield.from_image(colour, height_scale=np.nan)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(heights=[[0.0, np.nan], [0.0, 0.0]]), "heights"),
        (dict(heights=[[0.0, np.inf], [0.0, 0.0]]), "heights"),
        (dict(heights=np.zeros((1, 5))), "heights"),
        (dict(heights=np.zeros((5, 1))), "heights"),
        (dict(heights=np.zeros(5)), "heights"),
        (dict(heights=np.zeros((2, 2, 2))), "heights"),
        (dict(heights=np.zeros((2, 2)), spacing=(0.0, 1.0)), "spacing"),
        (dict(heights=np.zeros((2, 2)), spacing=(1.0, -1.0)), "spacing"),
        (dict(heights=np.zeros((2, 2)), spacing=(1.0, np.nan)), "spacing"),
        (dict(heights=np.zeros((2, 2)), spacing=(1.0, 1.0, 1.0)), "spacing"),
        (dict(heights=np.zeros((2, 2)), spacing=-2.0), "spacing"),
        (dict(heights=np.zeros((2, 2)), spacing=(1e-20, 1.0), origin=(1e6, 0, 0)), "spacing"),
        (dict(heights=np.zeros((2, 2)), origin=(0.0, 0.0)), "origin"),
        (dict(heights=np.zeros((2, 2)), origin=(0.0, np.nan, 0.0)), "origin"),
    ],
)
def test_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Heightfield(**kwargs)


def test_scalar_spacing_single_points_and_empty_batches():
    field = Heightfield(np.arange(12.0).reshape(3, 4), spacing=2.0)
    np.testing.assert_array_equal(field.spacing, [2.0, 2.0])
    assert isinstance(field.height(1.0, 1.0), float)
    assert field.height(np.zeros((2, 3)), 0.0).shape == (2, 3)
    assert field.contains([1.0, 100.0, 1.0]).shape == ()
    assert field.closest_point(np.zeros((0, 3))).point.shape == (0, 3)
    assert field.intersect_segments(np.zeros((0, 3)), np.zeros((0, 3))).hit.shape == (0,)
    assert field.vertical_distance(np.zeros((0, 3))).shape == (0,)
    assert isinstance(geom.Heightfield(np.zeros((2, 2))), geom.Shape)


def test_pickle_keeps_plain_arrays():
    rng = np.random.default_rng(41)
    field = Heightfield(rng.normal(size=(40, 30)), spacing=(0.5, 0.25), origin=(1, 2, 3))
    copy = pickle.loads(pickle.dumps(field))
    for key, value in vars(field).items():
        assert isinstance(value, np.ndarray), key
        np.testing.assert_array_equal(getattr(copy, key), value)
    points = rng.uniform(-1, 25, size=(200, 3))
    np.testing.assert_array_equal(copy.signed_distance(points), field.signed_distance(points))


def test_mesh_arrays_order_and_orientation():
    field = Heightfield([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], spacing=(1.0, 2.0))
    vertices, faces = field.mesh_arrays()
    np.testing.assert_array_equal(vertices[4], [1.0, 4.0, 2.0])      # vertex i*nz + k
    np.testing.assert_array_equal(faces[:2], [[0, 4, 3], [0, 1, 4]])  # cell (0, 0)
    np.testing.assert_array_equal(faces[2:], [[1, 5, 4], [1, 2, 5]])  # cell (0, 1)
    normals = trimesh_of(field).face_normals
    assert (normals[:, 1] > 0).all()
    # the triangle over a point is the face the queries report
    hits = field.intersect_segments([[0.75, 9, 2.5], [0.25, 9, 3.5]],
                                    [[0.75, -9, 2.5], [0.25, -9, 3.5]])
    assert hits.index.tolist() == [2, 3]
    np.testing.assert_allclose(hits.normal, normals[[2, 3]])


def _angle_weighted_normal(vertices, faces, vertex):
    """Baerentzen & Aanaes pseudonormal at a mesh vertex, from the mesh (numpy)."""
    total = np.zeros(3)
    for face in faces[(faces == vertex).any(axis=1)]:
        a, b, c = vertices[face]
        normal = np.cross(b - a, c - a)
        normal /= np.linalg.norm(normal)
        corner = list(face).index(vertex)
        p, q, r = vertices[np.roll(face, -corner)]
        u, v = q - p, r - p
        total += np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)) * normal
    return total / np.linalg.norm(total)


def test_normals_on_the_surface_are_pseudonormals():
    rng = np.random.default_rng(51)
    field = Heightfield(rng.normal(size=(6, 5)), spacing=(0.5, 0.75), origin=(0.0, 1.0, 0.0))
    vertices, faces = field.mesh_arrays()
    face_normals = trimesh_of(field).face_normals
    # at every grid vertex (interior, boundary and corner): the angle-weighted pseudonormal
    # of the closed solid (on the border the walls' faces join the top's)
    closed_vertices, closed_faces = closed_arrays(field, bottom=-10.0)
    expected = np.array([_angle_weighted_normal(closed_vertices, closed_faces, v)
                         for v in range(len(vertices))])
    np.testing.assert_allclose(field.normal(vertices), expected, atol=1e-12)
    # at the midpoint of an interior grid edge and of a diagonal: the mean of the two faces
    nz = field.shape[1]
    i, k = 2, 1
    x_edge = np.array([field.xs[i], field.ys[i, k] / 2 + field.ys[i, k + 1] / 2,
                       field.zs[k] / 2 + field.zs[k + 1] / 2])
    # faces sharing the grid edge x = xs[i]: triangle 0 of cell (i-1, k), triangle 1 of (i, k)
    pair = face_normals[2 * ((i - 1) * (nz - 1) + k)] + face_normals[2 * (i * (nz - 1) + k) + 1]
    np.testing.assert_allclose(field.normal(x_edge), pair / np.linalg.norm(pair), atol=1e-12)
    # on a diagonal: triangles 0 and 1 of the same cell
    diagonal = 0.5 * (vertices[i * nz + k] + vertices[(i + 1) * nz + k + 1])
    pair = face_normals[2 * (i * (nz - 1) + k)] + face_normals[2 * (i * (nz - 1) + k) + 1]
    np.testing.assert_allclose(field.normal(diagonal), pair / np.linalg.norm(pair), atol=1e-12)
    # inside a face, on the surface: the face normal; slightly above and below: the same
    centre = vertices[faces[7]].mean(axis=0)
    for offset in (0.0, 1e-9, -1e-9):
        np.testing.assert_allclose(field.normal(centre + [0, offset, 0]), face_normals[7],
                                   atol=1e-6)
    normals = field.normal(special_points(field, rng, 500))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)


def test_large_batches_in_morton_order_give_the_same_answers():
    rng = np.random.default_rng(61)
    field = Heightfield(rng.normal(size=(40, 30)), spacing=(0.25, 0.5), origin=(-1, 0, 2))
    points = special_points(field, rng, 6000)
    ends = special_points(field, rng, 6000)
    whole = field.intersect_segments(points, ends), field.closest_point(points)
    parts = [(field.intersect_segments(points[a:a + 1000], ends[a:a + 1000]),
              field.closest_point(points[a:a + 1000])) for a in range(0, 6000, 1000)]
    for which in range(2):
        for name in whole[which]._fields:
            joined = np.concatenate([getattr(part[which], name) for part in parts])
            np.testing.assert_array_equal(getattr(whole[which], name), joined)
    for method in (field.signed_distance, field.normal):
        joined = np.concatenate([method(points[a:a + 1000]) for a in range(0, 6000, 1000)])
        np.testing.assert_array_equal(method(points), joined)
