"""Generalized winding numbers (geom._kernels.winding): exact and hierarchical.

Oracles: closed forms (octant and cube-face solid angles, a cube seen from its corners, edges
and faces), l'Huilier's theorem for the spherical excess in extended precision (a different
algebraic form from Van Oosterom & Strackee), libigl's exact ``igl.winding_number``, symmetry
identities for open meshes, and the exact brute-force sum for the hierarchical evaluation
(which must stay within the certified far-field bound it returns).
"""

import math
import pickle
from fractions import Fraction

import manifold3d
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from geom._kernels.winding import (
    build_winding_data,
    evaluate_winding,
    triangle_half_solid_angle,
    winding_at_least,
    winding_numbers_exact,
    winding_precompute,
)
from geom.bvh import AABBTree
from geom.testing.meshes import manifold_arrays

ROUNDING = 1e-12  # floating-point allowance on top of the certified far-field bound


# -- helpers -------------------------------------------------------------------------------


def face_tree(vertices, faces):
    triangles = vertices[faces]
    return AABBTree(triangles.min(axis=1), triangles.max(axis=1))


def exact(points, vertices, faces):
    return evaluate_winding(points, vertices, faces, None, None, beta=None)


def hierarchical(points, vertices, faces, beta=2.0, expansion=3):
    tree = face_tree(vertices, faces)
    data = build_winding_data(vertices, faces, tree)
    return evaluate_winding(
        points, vertices, faces, tree, data, beta=beta, return_bound=True, expansion=expansion
    )


def arrays(mesh):
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.intp)


def csg_solid():
    """A sphere minus a corner box plus a cylinder: non-convex, watertight (manifold3d)."""
    sphere = manifold3d.Manifold.sphere(1.0, 40)
    corner = manifold3d.Manifold.cube((1.2, 1.2, 1.2), True).translate((0.6, 0.6, 0.6))
    rod = manifold3d.Manifold.cylinder(2.4, 0.25, 0.25, 24, True).rotate((90.0, 0.0, 0.0))
    return (sphere - corner) + rod


def unit_cube():
    """Axis-aligned cube [-0.5, 0.5]^3, 12 outward triangles (trimesh.creation.box)."""
    return arrays(trimesh.creation.box((1.0, 1.0, 1.0)))


def away_from_surface(vertices, faces, points, margin):
    """Points whose distance to the mesh exceeds ``margin`` (trimesh closest point)."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    _, distance, _ = trimesh.proximity.closest_point(mesh, points)
    return points[distance > margin]


def lhuilier_winding(p, a, b, c):
    """Winding number of one triangle by l'Huilier's theorem, in numpy longdouble.

    The solid angle is the spherical excess E of the triangle's central projection:
    tan(E/4) = sqrt(tan(s/2) tan((s-x)/2) tan((s-y)/2) tan((s-z)/2)), s the half perimeter of
    the arcs x, y, z (each arc by atan2(|u x v|, u . v)); the sign is that of det[a-p, b-p, c-p].
    """
    ld = np.longdouble
    u, v, w = (np.asarray(q, dtype=ld) - np.asarray(p, dtype=ld) for q in (a, b, c))
    u, v, w = (q / np.sqrt(np.sum(q * q)) for q in (u, v, w))

    def arc(q, r):
        cross = np.array([q[1] * r[2] - q[2] * r[1], q[2] * r[0] - q[0] * r[2],
                          q[0] * r[1] - q[1] * r[0]])
        return np.arctan2(np.sqrt(np.sum(cross * cross)), np.sum(q * r))

    x, y, z = arc(v, w), arc(w, u), arc(u, v)
    s = (x + y + z) / 2
    product = np.tan(s / 2) * np.tan((s - x) / 2) * np.tan((s - y) / 2) * np.tan((s - z) / 2)
    excess = 4 * np.arctan(np.sqrt(max(product, ld(0))))
    det = np.linalg.det(np.array([u, v, w], dtype=np.float64))
    return float(np.sign(det) * excess / (4 * np.pi))


def rotation_from_quaternion(q):
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


# -- one triangle --------------------------------------------------------------------------


def test_octant_and_cube_face_closed_forms():
    # the octant triangle seen from the origin covers 1/8 of the sphere; its normal (1,1,1)
    # points away from the origin, so the origin is "inside" (positive)
    vertices = np.eye(3)
    faces = np.array([[0, 1, 2]])
    assert exact(np.zeros((1, 3)), vertices, faces)[0] == pytest.approx(1 / 8, abs=1e-15)
    assert exact(np.zeros((1, 3)), vertices, faces[:, ::-1])[0] == pytest.approx(-1 / 8, abs=1e-15)
    # each face of a cube covers 1/6 of the sphere seen from the centre
    cube_v, cube_f = unit_cube()
    for pair in range(6):
        w = exact(np.zeros((1, 3)), cube_v, cube_f[2 * pair: 2 * pair + 2])
        assert abs(w[0]) == pytest.approx(1 / 6, abs=1e-14)


def test_single_triangle_matches_lhuilier(rng):
    checked = 0
    for _ in range(400):
        a, b, c, p = rng.normal(size=(4, 3))
        p = p * rng.choice([0.01, 1.0, 10.0])
        normal = np.cross(b - a, c - a)
        height = abs(np.dot(p - a, normal)) / np.linalg.norm(normal)
        if height < 1e-3:  # both formulas lose digits next to the plane
            continue
        vertices = np.array([a, b, c])
        ours = exact(p[None], vertices, np.array([[0, 1, 2]]))[0]
        assert ours == pytest.approx(lhuilier_winding(p, a, b, c), abs=1e-12)
        checked += 1
    assert checked > 300


def test_scalar_kernel_and_py_func_agree(rng):
    vertices = rng.normal(size=(3, 3))
    p = rng.normal(size=3)
    compiled = triangle_half_solid_angle(p[0], p[1], p[2], vertices, 0, 1, 2)
    plain = triangle_half_solid_angle.py_func(p[0], p[1], p[2], vertices, 0, 1, 2)
    assert compiled == pytest.approx(plain, abs=1e-15)
    assert compiled / (2 * math.pi) == pytest.approx(lhuilier_winding(p, *vertices), abs=1e-12)


def test_points_on_the_triangle_give_zero_not_nan():
    vertices = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    faces = np.array([[0, 1, 2]])
    on = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.0],
                   [1.0, 1.0, 0.0], [5.0, 5.0, 0.0]])
    w = exact(on, vertices, faces)
    np.testing.assert_array_equal(w, 0.0)
    # just above and below the middle: the one-sided limits +-1/2
    side = exact(np.array([[0.5, 0.5, -1e-9], [0.5, 0.5, 1e-9]]), vertices, faces)
    np.testing.assert_allclose(side, [0.5, -0.5], atol=1e-8)


def test_sign_of_each_face_term_is_exact(rng):
    # points rounded onto the plane of a triangle: inside it or on its edges the face term must
    # have the exact sign of det[A-p, B-p, C-p] (computed with Fractions) and be exactly 0 when
    # that determinant is 0; beyond the triangle (where the term is tiny whatever the sign of
    # the determinant) a wrong sign is allowed only for a term below 2e-14
    signs_seen = set()
    for _ in range(40):
        corners = rng.normal(size=(3, 3))
        a, b, c = corners
        for s, t in rng.uniform(-0.5, 1.2, size=(25, 2)):
            inside = s > 0.01 and t > 0.01 and s + t < 0.99
            on_edge = 0.01 < s < 0.99
            for p, strict in ((a + s * (b - a) + t * (c - a), inside),
                              (a + s * (b - a), on_edge), ((a + c) / 2, True)):
                exact_rows = [[Fraction(q[k]) - Fraction(p[k]) for k in range(3)]
                              for q in corners]
                (ax, ay, az), (bx, by, bz), (cx, cy, cz) = exact_rows
                det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
                expected = (det > 0) - (det < 0)
                term = triangle_half_solid_angle(p[0], p[1], p[2], corners, 0, 1, 2)
                if strict:
                    assert np.sign(term) == expected, (corners, p)
                    signs_seen.add(expected)
                else:
                    assert np.sign(term) == expected or abs(term) <= 2e-14
    assert signs_seen == {-1, 0, 1}


def test_degenerate_faces_contribute_nothing(rng):
    vertices, faces = arrays(trimesh.creation.icosphere(2))
    extra_vertices = np.vstack([vertices, [[0.1, 0.2, 0.3], [0.3, 0.2, 0.1], [0.7, 0.7, 0.7]]])
    v = len(vertices)
    degenerate = np.array([
        [0, 0, 1],  # repeated vertex
        [v, v, v],  # a point
        [5, 9, 5],
        [v, v + 1, v],
    ])
    points = rng.uniform(-1.3, 1.3, size=(300, 3))
    points = np.vstack([points, extra_vertices[[0, 1, v, v + 1]]])
    base = exact(points, vertices, faces)
    with_degenerate = exact(points, extra_vertices, np.vstack([faces, degenerate]))
    # exactly 0 nearby, at most 2e-14 of rounding noise from afar (module Notes)
    np.testing.assert_allclose(base, with_degenerate, rtol=0, atol=1e-13)
    w, bound = hierarchical(points, extra_vertices, np.vstack([faces, degenerate]))
    assert np.all(np.isfinite(w)) and np.all(np.abs(w - base) <= bound + ROUNDING)
    # a mesh made only of zero-area faces has winding number 0 everywhere
    w, bound = hierarchical(points, extra_vertices, degenerate)
    np.testing.assert_allclose(w, 0.0, rtol=0, atol=1e-13)


def test_triangle_second_moment_formula(rng):
    # the edge-midpoint rule integrates quadratics exactly over a triangle: an independent check
    # of integral (x - c)(x - c)^T dA = area (sum_q v_q v_q^T + s s^T) / 12 used by the kernel
    corners = rng.normal(size=(3, 3))
    centre = rng.normal(size=3)
    area = 0.5 * np.linalg.norm(np.cross(corners[1] - corners[0], corners[2] - corners[0]))
    midpoints = (corners + np.roll(corners, 1, axis=0)) / 2 - centre
    quadrature = area / 3 * sum(np.outer(m, m) for m in midpoints)
    v = corners - centre
    formula = area / 12 * (v.T @ v + np.outer(v.sum(axis=0), v.sum(axis=0)))
    np.testing.assert_allclose(formula, quadrature, atol=1e-13)


def test_precomputed_moments_match_direct_sums(rng):
    vertices, faces = manifold_arrays(csg_solid())
    tree = face_tree(vertices, faces)
    normal_sums, centroids, radii, areas, first, second, depth = winding_precompute(
        vertices, faces, tree.node_left, tree.node_right, tree.node_start, tree.node_count,
        tree.order)
    assert depth == tree.max_depth + 1
    triangles = vertices[faces]
    area_vectors = 0.5 * np.cross(triangles[:, 1] - triangles[:, 0],
                                  triangles[:, 2] - triangles[:, 0])
    for node in rng.choice(tree.n_nodes, size=60, replace=False):
        members = tree.order[tree.node_start[node]: tree.node_start[node] + tree.node_count[node]]
        tri = triangles[members]
        vec = area_vectors[members]
        face_area = np.linalg.norm(vec, axis=1)
        np.testing.assert_allclose(normal_sums[node], vec.sum(axis=0), atol=1e-14)
        assert areas[node] == pytest.approx(face_area.sum(), rel=1e-13)
        c = (face_area[:, None] * tri.mean(axis=1)).sum(axis=0) / face_area.sum()
        np.testing.assert_allclose(centroids[node], c, atol=1e-13)
        assert radii[node] == pytest.approx(np.linalg.norm(tri - c, axis=2).max(), rel=1e-13)
        v = tri - c
        s = v.sum(axis=1)
        np.testing.assert_allclose(first[node], np.einsum("fi,fj->ij", vec, s) / 3, atol=1e-13)
        spread = np.einsum("fqj,fql->fjl", v, v) + np.einsum("fj,fl->fjl", s, s)
        np.testing.assert_allclose(second[node], np.einsum("fi,fjl->ijl", vec, spread) / 12,
                                   atol=1e-13)


def test_far_field_error_decays_with_the_expansion_order(rng):
    # an asymmetric bumpy patch seen from afar as one cluster: after t terms of the Taylor
    # expansion the error falls like distance^-(t + 2)
    grid = np.linspace(-1, 1, 9)
    x, y = np.meshgrid(grid, grid)
    z = 0.3 * np.sin(2 * x + 1) * np.cos(3 * y) + 0.2 * x * x
    vertices = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    quads = np.array([[i * 9 + j, i * 9 + j + 1, (i + 1) * 9 + j + 1, (i + 1) * 9 + j]
                      for i in range(8) for j in range(8)])
    faces = np.vstack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]).astype(np.intp)
    tree = face_tree(vertices, faces)
    data = build_winding_data(vertices, faces, tree)
    centre, radius = data[0][0, :3], data[0][0, 3]
    direction = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    distances = radius * np.array([40.0, 80.0])
    points = centre + distances[:, None] * direction
    w = exact(points, vertices, faces)
    for expansion in (1, 2, 3):
        approx, bound = evaluate_winding(points, vertices, faces, tree, data, beta=1.01,
                                         return_bound=True, expansion=expansion)
        error = np.abs(approx - w)
        assert np.all(error <= bound + ROUNDING)
        slope = np.log2(error[1] / error[0])
        assert slope < -(expansion + 2) + 0.3, (expansion, error)


# -- closed meshes ---------------------------------------------------------------------------


def closed_meshes():
    yield "icosphere", arrays(trimesh.creation.icosphere(3))
    yield "manifold sphere", manifold_arrays(manifold3d.Manifold.sphere(0.8, 32))
    yield "manifold cube", manifold_arrays(manifold3d.Manifold.cube((1.0, 2.0, 0.5), True))
    yield "csg", manifold_arrays(csg_solid())


@pytest.mark.parametrize("name, mesh", list(closed_meshes()), ids=lambda x: x if isinstance(
    x, str) else "")
def test_closed_mesh_is_one_inside_zero_outside(name, mesh, rng):
    vertices, faces = mesh
    lower, upper = vertices.min(axis=0) - 0.3, vertices.max(axis=0) + 0.3
    points = away_from_surface(vertices, faces, rng.uniform(lower, upper, size=(1500, 3)), 0.02)
    inside = trimesh.Trimesh(vertices, faces, process=False).contains(points)
    assert 50 < inside.sum() < len(points) - 50
    reference = inside.astype(np.float64)
    w = exact(points, vertices, faces)
    np.testing.assert_allclose(w, reference, atol=1e-10)
    # igl's exact winding number (an independent implementation) agrees
    igl = pytest.importorskip("igl")
    np.testing.assert_allclose(igl.winding_number(vertices, faces.astype(np.int64), points), w,
                               atol=1e-10)
    for beta in (2.0, 4.0):
        approx, bound = hierarchical(points, vertices, faces, beta=beta)
        assert np.all(np.abs(approx - w) <= bound + ROUNDING)
        # observed accuracy (documented in the module): far better than the worst-case bound
        assert np.max(np.abs(approx - w)) < 0.01
        assert np.all((approx > 0.5) == inside)


def test_fixture_unit_cube_on_surface_values(fixtures_dir):
    mesh = trimesh.load(fixtures_dir / "unit_cube.STL")
    vertices, faces = arrays(mesh)
    # corners, edge midpoints and face centres: the incident and coplanar faces contribute 0
    # exactly, the rest add up to the interior solid angle of the cube there
    corners = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5])).reshape(3, -1).T
    edges = np.array([[0.0, 0.5, 0.5], [-0.5, 0.0, 0.5], [0.5, -0.5, 0.0]])
    centres = np.array([[0.5, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, 0.5]])
    np.testing.assert_allclose(exact(corners, vertices, faces), 1 / 8, atol=1e-14)
    np.testing.assert_allclose(exact(edges, vertices, faces), 1 / 4, atol=1e-14)
    np.testing.assert_allclose(exact(centres, vertices, faces), 1 / 2, atol=1e-14)
    points = np.vstack([corners, edges, centres, [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    w, bound = hierarchical(points, vertices, faces)
    assert np.all(np.isfinite(w))
    assert np.all(np.abs(w - exact(points, vertices, faces)) <= bound + ROUNDING)
    assert w[-2] == pytest.approx(1.0, abs=1e-12) and w[-1] == pytest.approx(0.0, abs=0.01)


def test_vertices_of_a_sphere_are_finite():
    vertices, faces = arrays(trimesh.creation.icosphere(3))
    w = exact(vertices, vertices, faces)
    approx, bound = hierarchical(vertices, vertices, faces)
    assert np.all(np.isfinite(w)) and np.all(np.isfinite(approx))
    # a vertex of a convex surface sees slightly less than half of the sphere
    assert np.all((w > 0.45) & (w < 0.5))
    assert np.all(np.abs(approx - w) <= bound + ROUNDING)


def test_hierarchical_near_the_surface(rng):
    vertices, faces = manifold_arrays(csg_solid())
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    samples, face_index = trimesh.sample.sample_surface(mesh, 800, seed=7)
    offsets = rng.choice([1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3, 0.05], size=len(samples))
    points = samples + offsets[:, None] * mesh.face_normals[face_index]
    w = exact(points, vertices, faces)
    for expansion in (1, 2, 3):
        approx, bound = hierarchical(points, vertices, faces, beta=2.0, expansion=expansion)
        assert np.all(np.abs(approx - w) <= bound + 1e-9)
    # far from the surface the answer is 0/1 also at 1e-9 away on the right side
    outside = offsets > 0
    assert np.all(w[outside & (offsets >= 1e-6)] < 0.5)
    assert np.all(w[~outside & (offsets <= -1e-6)] > 0.5)


def test_larger_beta_is_more_accurate(rng):
    vertices, faces = arrays(trimesh.creation.icosphere(4))
    points = rng.uniform(-1.5, 1.5, size=(1000, 3))
    w = exact(points, vertices, faces)
    errors = []
    for beta in (1.5, 2.0, 4.0, 8.0):
        approx, bound = hierarchical(points, vertices, faces, beta=beta)
        assert np.all(np.abs(approx - w) <= bound + ROUNDING)
        errors.append(np.max(np.abs(approx - w)))
    assert errors[-1] < errors[1] < errors[0] and errors[-1] < 1e-4


# -- open meshes, soups, double-sided surfaces -----------------------------------------------


def upper_hemisphere(rings=12, segments=32):
    """UV hemisphere z >= 0 of radius 1 with the equator exactly at z = 0, outward faces."""
    theta = np.linspace(0.0, np.pi / 2, rings + 1)[1:]
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring_points = np.stack([
        np.outer(np.sin(theta), np.cos(phi)),
        np.outer(np.sin(theta), np.sin(phi)),
        np.outer(np.cos(theta), np.ones_like(phi)),
    ], axis=-1)
    ring_points[-1, :, 2] = 0.0
    vertices = np.vstack([[[0.0, 0.0, 1.0]], ring_points.reshape(-1, 3)])
    faces = []
    for j in range(segments):
        faces.append([0, 1 + j, 1 + (j + 1) % segments])
    for i in range(rings - 1):
        for j in range(segments):
            a = 1 + i * segments + j
            b = 1 + i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [[a, c, d], [a, d, b]]
    return vertices, np.array(faces, dtype=np.intp)


def test_hemisphere_cap_is_half_on_the_cut_and_complements_its_mirror(rng):
    vertices, faces = upper_hemisphere()
    # the mirror image of the cap (reversed) closes it: w(p) + w(mirror p) is 1 inside the ball
    assert trimesh.Trimesh(
        np.vstack([vertices, vertices * [1, 1, -1]]),
        np.vstack([faces, faces[:, ::-1] + len(vertices)]),
    ).is_watertight
    radius = np.sqrt(rng.uniform(0, 0.9**2, size=300))
    angle = rng.uniform(0, 2 * np.pi, size=300)
    disc = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(300)], axis=1)
    near_cut = disc + [0.0, 0.0, 1e-7] * rng.choice([-1.0, 1.0], size=(300, 1))
    np.testing.assert_allclose(exact(disc, vertices, faces), 0.5, atol=1e-12)
    np.testing.assert_allclose(exact(near_cut, vertices, faces), 0.5, atol=1e-5)
    approx, bound = hierarchical(near_cut, vertices, faces)
    assert np.all(np.abs(approx - exact(near_cut, vertices, faces)) <= bound + ROUNDING)
    assert np.all(np.abs(approx - 0.5) < 0.01)
    points = rng.uniform(-1.5, 1.5, size=(600, 3))
    points = points[np.abs(np.linalg.norm(points, axis=1) - 1) > 1e-3]
    total = exact(points, vertices, faces) + exact(points * [1, 1, -1], vertices, faces)
    np.testing.assert_allclose(total, np.linalg.norm(points, axis=1) < 1, atol=1e-12)


def test_cube_with_a_missing_face(rng):
    vertices, faces = unit_cube()
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                       vertices[faces[:, 2]] - vertices[faces[:, 0]])
    missing = normals[:, 0] > 0  # the two triangles of the face x = +0.5
    assert missing.sum() == 2
    open_faces = faces[~missing]
    inside = rng.uniform(-0.49, 0.49, size=(300, 3))
    beyond_hole = np.column_stack([rng.uniform(0.51, 1.0, 300), rng.uniform(-0.4, 0.4, (300, 2))])
    for points in (inside, beyond_hole):
        w = exact(points, vertices, open_faces)
        assert np.all((w > 0) & (w < 1))
        # w(open) = w(closed) - w(missing face)
        np.testing.assert_allclose(
            w, exact(points, vertices, faces) - exact(points, vertices, faces[missing]),
            atol=1e-14,
        )
        approx, bound = hierarchical(points, vertices, open_faces)
        assert np.all(np.abs(approx - w) <= bound + ROUNDING)
    assert np.all(exact(beyond_hole, vertices, open_faces) < 0.5)


def test_soup_hierarchical_matches_exact(rng, fixtures_dir):
    corners = rng.uniform(0, 1, size=(400, 1, 3)) + rng.normal(scale=0.08, size=(400, 3, 3))
    random_soup = (corners.reshape(-1, 3), np.arange(1200, dtype=np.intp).reshape(-1, 3))
    fixture = trimesh.load(fixtures_dir / "soup.stl", process=False)
    for vertices, faces in (random_soup, arrays(fixture)):
        points = np.vstack([rng.uniform(-0.2, 1.2, size=(1500, 3)), vertices[::7]])
        w = exact(points, vertices, faces)
        approx, bound = hierarchical(points, vertices, faces)
        assert np.all(np.isfinite(approx))
        assert np.all(np.abs(approx - w) <= bound + ROUNDING)


def test_double_sided_surfaces_have_zero_winding(rng, fixtures_dir):
    vertices, faces = arrays(trimesh.creation.icosphere(3))
    both = np.vstack([faces, faces[:, ::-1]])
    points = rng.uniform(-1.5, 1.5, size=(500, 3))
    assert np.max(np.abs(exact(points, vertices, both))) < 1e-13
    approx, _ = hierarchical(points, vertices, both)
    assert np.max(np.abs(approx)) < 1e-12
    chair = trimesh.load(fixtures_dir / "chair_model.obj", process=False, force="mesh")
    chair_v, chair_f = arrays(chair)
    lower, upper = chair_v.min(axis=0), chair_v.max(axis=0)
    points = rng.uniform(lower, upper, size=(300, 3))
    # about half of its faces are opposite-wound duplicates of the others
    w = exact(points, chair_v, chair_f)
    approx, bound = hierarchical(points, chair_v, chair_f)
    assert np.all(np.abs(approx - w) <= bound + ROUNDING)


def exact_hierarchical(points, vertices, faces):
    tree = face_tree(vertices, faces)
    data = build_winding_data(vertices, faces, tree)
    return evaluate_winding(points, vertices, faces, tree, data, beta=None)


def test_patch_boundaries_match_a_direct_count(rng, fixtures_dir):
    bunny = trimesh.load(fixtures_dir / "bunny.ply", process=False)
    for vertices, faces in (arrays(bunny), upper_hemisphere(), manifold_arrays(csg_solid())):
        tree = face_tree(vertices, faces)
        offsets, pairs, nets, anchors = build_winding_data(vertices, faces, tree)[2:]
        for node in rng.choice(tree.n_nodes, size=min(tree.n_nodes, 40), replace=False):
            members = faces[tree.order[
                tree.node_start[node]: tree.node_start[node] + tree.node_count[node]]]
            count = {}
            for face in members:
                for u, v in ((face[0], face[1]), (face[1], face[2]), (face[2], face[0])):
                    if u != v:
                        key = (min(u, v), max(u, v))
                        count[key] = count.get(key, 0) + (1 if u < v else -1)
            expected = {key: net for key, net in count.items() if net != 0}
            rows = range(offsets[node], offsets[node + 1])
            assert {tuple(pairs[r]): nets[r] for r in rows} == expected
            assert anchors[node] in members
        closed = trimesh.Trimesh(vertices, faces, process=False).is_watertight
        assert (offsets[1] == 0) == closed  # the root's boundary: empty for a closed mesh


def test_exact_hierarchical_equals_brute_force(rng, fixtures_dir):
    bunny = trimesh.load(fixtures_dir / "bunny.ply", process=False)
    cube_v, cube_f = unit_cube()
    meshes = [arrays(bunny), upper_hemisphere(), manifold_arrays(csg_solid()),
              (cube_v, cube_f[2:]), arrays(trimesh.load(fixtures_dir / "soup.stl", process=False))]
    for vertices, faces in meshes:
        lower, upper = vertices.min(axis=0), vertices.max(axis=0)
        span = upper - lower
        points = np.vstack([
            rng.uniform(lower - 0.2 * span, upper + 0.2 * span, size=(1500, 3)),
            vertices[rng.choice(len(vertices), 100)],
            vertices[faces[:50]].mean(axis=1),
        ])
        np.testing.assert_allclose(exact_hierarchical(points, vertices, faces),
                                   exact(points, vertices, faces), atol=1e-11)


def test_winding_at_least_half_matches_the_exact_decision(rng, fixtures_dir):
    bunny = trimesh.load(fixtures_dir / "bunny.ply", process=False)
    for vertices, faces in (arrays(bunny), upper_hemisphere(), manifold_arrays(csg_solid())):
        tree = face_tree(vertices, faces)
        data = build_winding_data(vertices, faces, tree)
        lower, upper = vertices.min(axis=0), vertices.max(axis=0)
        span = upper - lower
        points = np.vstack([rng.uniform(lower - 0.1 * span, upper + 0.1 * span, (3000, 3)),
                            vertices[rng.choice(len(vertices), 200)]])
        w = exact(points, vertices, faces)
        # on a flat part of the surface w is 1/2 up to rounding: a coin flip for any method
        clear = np.abs(w - 0.5) > 1e-9
        assert clear.sum() > 3000
        for beta in (2.0, 4.0):
            decided = winding_at_least(points, vertices, faces, tree, data, beta=beta)
            np.testing.assert_array_equal(decided[clear], w[clear] >= 0.5)


# -- invariance, API ---------------------------------------------------------------------------


@settings(max_examples=15, deadline=None)
@given(
    quaternion=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: np.linalg.norm(q) > 0.1),
    shift=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
    seed=st.integers(0, 2**32 - 1),
)
def test_rigid_motions_leave_the_winding_number_unchanged(quaternion, shift, seed):
    vertices, faces = CSG_MESH
    generator = np.random.default_rng(seed)
    points = generator.uniform(-1.4, 1.4, size=(200, 3))
    rotation = rotation_from_quaternion(quaternion)
    moved_vertices = vertices @ rotation.T + shift
    moved_points = points @ rotation.T + shift
    w = exact(points, vertices, faces)
    moved = exact(moved_points, moved_vertices, faces)
    # the winding number varies like 1/distance^2 near the surface: compare where it is tame
    tame = np.abs(w - np.round(w)) < 0.45
    np.testing.assert_allclose(moved[tame], w[tame], atol=1e-8)
    approx, bound = hierarchical(moved_points, moved_vertices, faces)
    assert np.all(np.abs(approx - moved) <= bound + 1e-9)


CSG_MESH = manifold_arrays(csg_solid())


def test_api_edges():
    vertices, faces = unit_cube()
    tree = face_tree(vertices, faces)
    data = build_winding_data(vertices, faces, tree)
    for beta in (1.0, 0.5, -2.0, float("nan")):
        with pytest.raises(ValueError, match="beta"):
            evaluate_winding(np.zeros((1, 3)), vertices, faces, tree, data, beta=beta)
    with pytest.raises(ValueError, match="tree and data"):
        evaluate_winding(np.zeros((1, 3)), vertices, faces, tree, None)
    with pytest.raises(ValueError, match="tree and data"):
        evaluate_winding(np.zeros((1, 3)), vertices, faces, None, None, beta=2.0)
    with pytest.raises(ValueError, match="expansion"):
        evaluate_winding(np.zeros((1, 3)), vertices, faces, tree, data, expansion=4)
    assert evaluate_winding(np.zeros((0, 3)), vertices, faces, tree, data).shape == (0,)
    w_inf = evaluate_winding(np.zeros((2, 3)), vertices, faces, tree, data, beta=np.inf)
    np.testing.assert_allclose(w_inf, 1.0, atol=1e-14)
    # the data pickles as plain arrays and gives the same answers afterwards
    restored = pickle.loads(pickle.dumps(data))
    points = np.array([[0.1, 0.2, 0.3], [3.0, 0.0, 0.0]])
    np.testing.assert_array_equal(
        evaluate_winding(points, vertices, faces, tree, restored),
        evaluate_winding(points, vertices, faces, tree, data),
    )
    # an empty mesh
    empty_v, empty_f = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.intp)
    empty_tree = face_tree(empty_v, empty_f)
    empty_data = build_winding_data(empty_v, empty_f, empty_tree)
    np.testing.assert_array_equal(
        evaluate_winding(points, empty_v, empty_f, empty_tree, empty_data), 0.0
    )
    np.testing.assert_array_equal(winding_numbers_exact(points, empty_v, empty_f), 0.0)
