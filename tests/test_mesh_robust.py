"""TriangleMesh on bad, extreme and degenerate input (issue 16, items 4, 5, 6, 13, 14).

Oracles: the same mesh consistently oriented (whose exact parity test is checked against
exact rationals in tests/test_mesh.py), trimesh's ray test, closed forms, central differences
of the signed distance.
"""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from geom.mesh import TriangleMesh


def _sphere(subdivisions=2):
    ball = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(ball.vertices, dtype=float), np.asarray(ball.faces, dtype=np.intp)


def _flip(faces, rows):
    out = faces.copy()
    out[rows] = out[rows][:, ::-1]
    return out


def _lattice(n=31, half=1.2):
    axis = np.linspace(-half, half, n)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


# ---------------------------------------------------------------------------------------
# item 4: closedness is a property of the edges; orientation is repaired per piece


def test_one_flipped_face_is_closed_and_contains_is_exact_parity():
    vertices, faces = _sphere()
    good = TriangleMesh(vertices, faces)
    bad = TriangleMesh(vertices, _flip(faces, [7]))
    assert good.is_closed and good.is_consistently_oriented
    assert bad.is_closed and not bad.is_consistently_oriented and bad.is_orientable
    assert bad.face_orientation[7] == -1 and np.all(np.delete(bad.face_orientation, 7) == 1)
    points = _lattice()  # 29,791 points, many close to the flipped face
    inside = bad.contains(points)
    np.testing.assert_array_equal(inside, good.contains(points))
    # trimesh's own ray test, away from the surface where its tolerances cannot decide
    clear = np.abs(good.signed_distance(points)) > 1e-6
    peer = trimesh.Trimesh(vertices, _flip(faces, [7]), process=False)
    np.testing.assert_array_equal(inside[clear], peer.contains(points[clear]))
    # the repaired normals are those of the consistent mesh (to the rounding of the
    # reversed corner order), so normals and signs agree
    for name in ("face_normals", "vertex_normals"):
        np.testing.assert_allclose(getattr(bad, name), getattr(good, name), atol=1e-14)
    expected = good.edge_normals.copy()
    expected[7] = expected[7, ::-1]  # edge k is opposite corner k, and the corners reversed
    np.testing.assert_allclose(bad.edge_normals, expected, atol=1e-14)
    probe = points[::37]
    np.testing.assert_allclose(bad.signed_distance(probe), good.signed_distance(probe),
                               atol=1e-15)
    np.testing.assert_allclose(bad.normal(probe), good.normal(probe), atol=1e-12)
    np.testing.assert_allclose(bad.winding_number(probe), good.winding_number(probe),
                               atol=1e-12)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), fraction=st.floats(0.0, 1.0))
def test_random_flipped_faces_on_a_closed_mesh(seed, fraction):
    vertices, faces = _sphere(1)
    rng = np.random.default_rng(seed)
    rows = np.nonzero(rng.random(len(faces)) < fraction)[0]
    order = rng.permutation(len(faces))  # the walk's seed face changes too
    good = TriangleMesh(vertices, faces[order])
    bad = TriangleMesh(vertices, _flip(faces, rows)[order])
    assert bad.is_closed
    assert bad.is_consistently_oriented == (rows.size in (0, len(faces)))
    np.testing.assert_allclose(bad.face_normals, good.face_normals, atol=1e-14)
    points = rng.uniform(-1.2, 1.2, (2000, 3))
    points[:200] = vertices[rng.integers(0, len(vertices), 200)] * (1 + 1e-9)
    np.testing.assert_array_equal(bad.contains(points), good.contains(points))
    np.testing.assert_allclose(bad.normal(points), good.normal(points), atol=1e-9)


def test_closedness_counts_edge_uses_only():
    vertices, faces = _sphere(1)
    assert not TriangleMesh(vertices, faces[1:]).is_closed  # a hole: edges used once
    assert not TriangleMesh(vertices, np.vstack([faces, faces[:1]])).is_closed  # three uses
    doubled = TriangleMesh(vertices, np.vstack([faces, faces]))  # four uses: a mod-2 cycle
    assert doubled.is_closed
    # parity: every point crosses both copies, so nothing is inside (the documented rule)
    assert not doubled.contains(np.zeros(3))
    only_repeated = TriangleMesh(vertices, np.array([[0, 0, 1], [2, 3, 2]]))
    assert not only_repeated.is_closed


def test_hollow_ball_inner_shell_faces_the_cavity_in_either_input_orientation():
    vertices, faces = _sphere(1)
    shell = np.vstack([vertices, 0.5 * vertices])
    for inward in (False, True):  # the inner shell given outward or inward
        inner = faces[:, ::-1] if inward else faces
        mesh = TriangleMesh(shell, np.vstack([faces, inner + len(vertices)]))
        # consistency is per edge: each shell is consistent by itself either way
        assert mesh.is_closed and mesh.is_consistently_oriented
        assert mesh.orientation == (1 if inward else 0)  # 0: some faces were turned
        np.testing.assert_array_equal(mesh.contains([[0, 0, 0], [0.75, 0, 0], [2, 0, 0]]),
                                      [False, True, False])
        centres = shell[mesh.faces].mean(axis=1)
        radial = np.einsum("ij,ij->i", mesh.face_normals, centres)
        n = len(faces)
        assert np.all(radial[:n] > 0) and np.all(radial[n:] < 0)
        # signed distance gradient at points in the cavity and in the wall
        p = np.array([[0.3, 0, 0], [0.45, 0, 0], [0.55, 0, 0], [0.9, 0, 0]])
        # (a coarse sphere: its faces tilt up to 21 degrees from the radial direction)
        assert np.all(mesh.normal(p)[:, 0] * [-1, -1, -1, 1] > 0.9)


def test_two_separate_boxes_one_inside_out():
    box = trimesh.creation.box()
    v = np.asarray(box.vertices, dtype=float)
    f = np.asarray(box.faces, dtype=np.intp)
    mesh = TriangleMesh(np.vstack([v, v + [3, 0, 0]]), np.vstack([f, f[:, ::-1] + len(v)]))
    assert mesh.is_closed and mesh.is_consistently_oriented  # each box is consistent
    assert mesh.orientation == 0  # some faces turned, not all
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    own = np.where(np.arange(len(centres))[:, None] < len(f), [0, 0, 0], [3, 0, 0])
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, centres - own) > 0)
    p = np.array([[0.6, 0, 0], [3.6, 0, 0], [2.6, 0, 0]])  # boxes: [-.5, .5] and [2.5, 3.5]
    np.testing.assert_allclose(mesh.normal(p), [[1, 0, 0], [1, 0, 0], [-1, 0, 0]],
                               atol=1e-12)


def test_open_mesh_with_a_flipped_face_gets_the_consistent_winding_number():
    vertices, faces = _sphere(1)
    good = TriangleMesh(vertices, faces[1:])
    bad = TriangleMesh(vertices, _flip(faces, [4, 9])[1:])
    assert not bad.is_closed and not bad.is_consistently_oriented
    points = np.random.default_rng(3).uniform(-1.2, 1.2, (3000, 3))
    np.testing.assert_allclose(bad.winding_number(points), good.winding_number(points),
                               atol=1e-9)
    np.testing.assert_array_equal(bad.contains(points), good.contains(points))


def test_moebius_strip_is_not_orientable_and_answers_finite():
    n = 12
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = []
    for s in (-0.3, 0.3):
        rows.append(np.stack([(1 + s * np.cos(angle / 2)) * np.cos(angle),
                              (1 + s * np.cos(angle / 2)) * np.sin(angle),
                              s * np.sin(angle / 2)], axis=1))
    vertices = np.vstack(rows)
    faces = []
    for i in range(n):
        j = (i + 1) % n
        a, b = i, n + i
        c, d = (j, n + j) if j else (n + j, j)  # the half twist swaps the two rims
        faces += [[a, c, b], [b, c, d]]
    mesh = TriangleMesh(vertices, np.array(faces))
    assert not mesh.is_closed and not mesh.is_orientable
    points = np.random.default_rng(1).uniform(-1.5, 1.5, (200, 3))
    assert np.all(np.isfinite(mesh.normal(points)))
    assert np.all(np.isfinite(mesh.signed_distance(points)))


def _edge_counts(faces, n_vertices):
    """Uses and forward uses (tail < head) of each undirected edge, by sorted edge key."""
    tails = faces[:, [1, 2, 0]].reshape(-1)
    heads = faces[:, [2, 0, 1]].reshape(-1)
    key = np.minimum(tails, heads) * n_vertices + np.maximum(tails, heads)
    _, edge, uses = np.unique(key, return_inverse=True, return_counts=True)
    forward = np.bincount(edge.reshape(-1), weights=tails < heads, minlength=uses.size)
    return uses, forward


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 12),
       n_faces=st.integers(1, 60))
def test_orientation_of_random_soups_is_consistent_where_orientable(seed, n_vertices, n_faces):
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, n_vertices, (n_faces, 3))
    mesh = TriangleMesh(rng.normal(size=(n_vertices, 3)), faces)
    assert np.all(np.abs(mesh.face_orientation) == 1)
    usable = ~mesh.repeated_index
    if not usable.any():
        assert not mesh.is_closed
        return
    uses, given_forward = _edge_counts(faces[usable], n_vertices)
    turned = np.where(mesh.face_orientation[:, None] < 0, faces[:, ::-1], faces)[usable]
    uses_turned, forward = _edge_counts(turned, n_vertices)
    np.testing.assert_array_equal(uses, uses_turned)
    assert mesh.is_closed == bool(np.all(uses % 2 == 0))
    shared = uses >= 2
    assert mesh.is_consistently_oriented == bool(np.all(2 * given_forward[shared]
                                                        == uses[shared]))
    if mesh.is_orientable:  # every edge on two faces now runs both ways
        assert np.all(forward[uses == 2] == 1)


# ---------------------------------------------------------------------------------------
# item 13: loading reports bad files as FileNotFoundError / ValueError naming the file


def test_load_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.stl"):
        TriangleMesh.load(tmp_path / "missing.stl")


_BAD_FILES = {
    "empty.stl": b"",
    # a binary STL header announcing 10 triangles, with half of one
    "truncated.stl": b"\0" * 80 + (10).to_bytes(4, "little") + b"\0" * 25,
    "garbage.ply": bytes(range(256)) * 2,
    "no_extension": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # unsupported: no format
    "points.xyz": b"1 2 3\n4 5 6\n",  # a point cloud
    "vertices_only.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "bad_index.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",  # a face beyond the vertices
    "nan.obj": b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "short.off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n",  # fewer vertices than announced
    "unknown.abcxyz": b"solid\n",
}


@pytest.mark.parametrize("name", sorted(_BAD_FILES))
def test_load_bad_file_is_a_value_error_naming_it(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(_BAD_FILES[name])
    with pytest.raises(ValueError, match=name) as raised:
        TriangleMesh.load(path)
    assert type(raised.value) is ValueError


def test_load_directory_and_bad_path_argument(tmp_path):
    with pytest.raises(ValueError, match="directory"):
        TriangleMesh.load(tmp_path)
    with pytest.raises(ValueError, match="path"):
        TriangleMesh.load(3)


def test_load_good_file_still_loads(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box().export(path)
    mesh = TriangleMesh.load(str(path))
    assert mesh.is_closed and mesh.faces.shape == (12, 3)


# ---------------------------------------------------------------------------------------
# item 14: the sign of signed_distance agrees with contains one ulp inside


def _tetrahedron():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    return v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize("closed", [True, False])
def test_one_ulp_inside_has_a_negative_signed_distance(closed):
    v, f = _tetrahedron()
    # open: the face in x = 0 left out, the winding number decides
    mesh = TriangleMesh(v, f if closed else f[[0, 1, 3]])
    weights = np.random.default_rng(0).dirichlet([1, 1, 1], 20000)
    on_slant = weights @ v[[1, 2, 3]]
    p = np.nextafter(on_slant, -np.inf)  # one ulp toward the inside in every coordinate
    inside = mesh.contains(p)
    distance = mesh.signed_distance(p)
    rounded = inside & (np.abs(distance) < 1e-300)
    assert rounded.sum() > 10  # the case occurs: the distance rounds to 0 there
    np.testing.assert_array_equal(distance < 0, inside)
    assert np.all(distance[rounded] == -5e-324)
    if not closed:
        return
    # points exactly on the surface of a closed mesh stay at 0 (there contains is False)
    surface = np.vstack([v, (v[1] + v[2]) / 2, (v[0] + v[3]) / 2])
    np.testing.assert_array_equal(mesh.signed_distance(surface), 0.0)


# ---------------------------------------------------------------------------------------
# item 14: validation shared by every shape (geom._array)


def test_empty_batch_of_the_wrong_width_is_rejected():
    v, f = _tetrahedron()
    mesh = TriangleMesh(v, f)
    for query in (mesh.contains, mesh.signed_distance, mesh.normal, mesh.closest_point):
        with pytest.raises(ValueError, match=r"points must have shape \(n, 3\)"):
            query(np.zeros((0, 2)))
        result = query(np.zeros((0, 3)))
        assert (result.distance if query == mesh.closest_point else result).shape[0] == 0
    with pytest.raises(ValueError, match="starts"):
        mesh.intersect_segments(np.zeros((0, 2)), np.zeros((0, 3)))


def test_unsigned_indices_beyond_int64_are_out_of_range():
    v, f = _tetrahedron()
    faces = f.astype(np.uint64)
    faces[2, 1] = np.uint64(2**63 + 5)
    with pytest.raises(ValueError, match="faces holds 9223372036854775813, out of range"):
        TriangleMesh(v, faces)
    faces[2, 1] = np.uint64(2**64 - 1)
    with pytest.raises(ValueError, match="18446744073709551615"):
        TriangleMesh(v, faces)
    # integral floats beyond int64 are out of range too, not wrapped by the cast
    with pytest.raises(ValueError, match="out of range"):
        TriangleMesh(v, np.where(f == 3, 1e30, f))
    with pytest.raises(ValueError, match="out of range for 4 entries"):
        TriangleMesh(v, np.where(f == 3, 4, f).astype(np.uint64))


def test_complex_input_is_rejected_not_truncated():
    from geom import _array

    v, f = _tetrahedron()
    with pytest.raises(ValueError, match="vertices must be real"):
        TriangleMesh(v + 0j, f)
    mesh = TriangleMesh(v, f)
    with pytest.raises(ValueError, match="points must be real"):
        mesh.contains(np.array([0.1, 0.1, 0.1 + 1e-3j]))
    with pytest.raises(ValueError, match="beta must be a real number"):
        mesh.winding_number([0.1, 0.1, 0.1], beta=np.array(3 + 1j))
    with pytest.raises(ValueError, match="merge_tolerance must be a real number"):
        TriangleMesh.from_trimesh(trimesh.creation.box(), merge_tolerance=np.array(1j))
    with pytest.raises(ValueError, match="x must be a real number"):
        _array.as_finite_scalar(np.array("1.5"), "x")
    assert _array.as_finite_scalar(np.array(2), "x") == 2.0


# ---------------------------------------------------------------------------------------
# item 5: normals near the surface are decided relative to the feature, not the coordinates


def _gradient(mesh, points, h):
    """Central differences of signed_distance, normalised: ``(n, 3)``."""
    g = np.empty_like(points)
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        g[:, k] = (mesh.signed_distance(points + step) - mesh.signed_distance(points - step))
    return g / np.linalg.norm(g, axis=1)[:, None]


def _degrees(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def _near_features(vertices, faces, rng, n, distance):
    """Points at ``distance`` (times 0.5..1) off vertices, edge midpoints and face centres,
    in random directions (so in vertex, edge and face regions alike), inside and outside."""
    corners = vertices[faces]
    anchors = np.vstack([vertices, (corners[:, 0] + corners[:, 1]) / 2, corners.mean(axis=1)])
    anchors = anchors[rng.integers(0, len(anchors), n)]
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    return anchors + direction * (distance * rng.uniform(0.5, 1.0, n))[:, None]


@pytest.mark.parametrize("distance", [1e-2, 1e-3, 1e-4])
def test_normals_of_a_mesh_far_from_the_origin(distance):
    vertices, faces = _sphere(1)
    offset = np.array([1e8, -3e7, 2e8])
    local = (vertices + offset) - offset  # exactly representable both ways
    near = TriangleMesh(local, faces)
    far = TriangleMesh(local + offset, faces)
    rng = np.random.default_rng(11)
    p_local = (_near_features(local, faces, rng, 400, distance) + offset) - offset
    n_far = far.normal(p_local + offset)
    assert np.all(np.isfinite(n_far))
    # the same geometry at the origin (small coordinates: rounding there is negligible)
    assert _degrees(n_far, near.normal(p_local)).max() < 1.0
    # and the finite-difference gradient of the far mesh's own signed distance, where it
    # is smooth: outside the convex mesh, farther than the step
    h = distance / 20
    smooth = near.signed_distance(p_local) > 4 * h
    assert smooth.sum() > 100
    gradient = _gradient(far, p_local[smooth] + offset, h)
    assert _degrees(n_far[smooth], gradient).max() < 3.0


def test_normals_of_a_small_part_in_a_mesh_with_a_far_vertex():
    vertices, faces = _sphere(1)
    small = 1e-3 * vertices
    remote = np.array([[1e8, 0, 0], [1e8, 1, 0], [1e8, 0, 1]])  # a far triangle: scale 1e8
    mesh = TriangleMesh(np.vstack([small, remote]),
                        np.vstack([faces, [[0, 1, 2]] + np.intp(len(small))]))
    alone = TriangleMesh(small, faces)
    rng = np.random.default_rng(12)
    for distance in (1e-4, 1e-5, 1e-6):
        p = _near_features(small, faces, rng, 300, distance)
        n = mesh.normal(p)
        np.testing.assert_allclose(n, alone.normal(p), atol=1e-12)
        h = distance / 20
        smooth = alone.signed_distance(p) > 4 * h  # outside the convex part: smooth there
        assert smooth.sum() > 50
        assert _degrees(n[smooth], _gradient(mesh, p[smooth], h)).max() < 3.0


# ---------------------------------------------------------------------------------------
# item 6: a supported coordinate range, exact scaling inside it, ValueError outside


@settings(max_examples=20)
@given(exponent=st.integers(-76, 98))
def test_power_of_two_scaling_inside_the_range_is_exact(exponent):
    vertices, faces = _sphere(1)
    rng = np.random.default_rng(exponent & 0xFFFF)
    points = rng.uniform(-1.5, 1.5, (300, 3))
    points[:60] = _near_features(vertices, faces, rng, 60, 1e-6)
    # nonzero coordinates at least 2**-24: scaled by 2**-76 they stay in range
    points = np.where(np.abs(points) < 2.0**-24, np.copysign(2.0**-24, points), points)
    ends = points[::-1]
    s = 2.0**exponent
    unit = TriangleMesh(vertices, faces)
    scaled = TriangleMesh(vertices * s, faces)
    np.testing.assert_array_equal(scaled.contains(points * s), unit.contains(points))
    np.testing.assert_array_equal(scaled.signed_distance(points * s),
                                  unit.signed_distance(points) * s)
    cp, cp_unit = scaled.closest_point(points * s), unit.closest_point(points)
    np.testing.assert_array_equal(cp.point, cp_unit.point * s)
    np.testing.assert_array_equal(cp.index, cp_unit.index)
    np.testing.assert_array_equal(scaled.normal(points * s), unit.normal(points))
    hits, hits_unit = scaled.intersect_segments(points * s, ends * s), \
        unit.intersect_segments(points, ends)
    np.testing.assert_array_equal(hits.hit, hits_unit.hit)
    np.testing.assert_array_equal(hits.t, hits_unit.t)
    np.testing.assert_array_equal(hits.normal, hits_unit.normal)
    np.testing.assert_allclose(scaled.winding_number(points[60:] * s),
                               unit.winding_number(points[60:]), atol=1e-12)
    # an open mesh: contains by the winding number
    open_unit, open_scaled = TriangleMesh(vertices, faces[2:]), TriangleMesh(vertices * s,
                                                                             faces[2:])
    np.testing.assert_array_equal(open_scaled.contains(points * s), open_unit.contains(points))


def test_tiny_entries_are_accepted_but_not_a_tiny_scale():
    # an entry far below the mesh's scale is rounding next to the others: accepted, and the
    # answers are those of 0 there to rounding; a mesh whose whole scale is tiny is not
    vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                        dtype=float)
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5],
                      [3, 1, 5], [0, 3, 5]])
    tiny = vertices.copy()
    tiny[0, 1] = 1e-200  # a zero coordinate nudged far below the scale
    mesh, plain = TriangleMesh(tiny, faces), TriangleMesh(vertices, faces)
    points = np.array([[0.1, 1e-300, 0.2], [0.0, -5e-324, 3.0], [0.3, 0.2, -0.1]])
    np.testing.assert_allclose(mesh.signed_distance(points), plain.signed_distance(points),
                               atol=1e-15)
    with pytest.raises(ValueError, match="below the supported scale"):
        TriangleMesh(vertices * 1e-35, faces)


def test_contains_one_ulp_off_a_face_in_a_coordinate_plane(fixtures_dir):
    # two_objects.obj: a tetrahedron inside a cube, sharing its corner and three faces'
    # planes; (0.5, 5e-324, 0.5) is one ulp above the bottom face (inside the cube) and just
    # outside the tetrahedron's slanted face x + y + z = 1: inside by parity. It was
    # answered False when the exact predicates lost the subnormal y.
    from geom.testing import oracles

    mesh = TriangleMesh.load(fixtures_dir / "two_objects.obj")
    points = np.array([[0.5, 5e-324, 0.5], [0.5, 0.5, 5e-324], [5e-324, 0.5, 0.5],
                       [0.5, -5e-324, 0.5], [0.5, 1e-320, 0.5], [0.25, 5e-324, 0.75]])
    np.testing.assert_array_equal(mesh.contains(points), oracles.contains(mesh, points))
    assert mesh.contains(points).tolist()[:4] == [True, True, True, False]


@pytest.mark.parametrize("value", [1e31, -1e300])
def test_coordinates_outside_the_range_are_rejected(value):
    vertices, faces = _sphere(1)
    bad = vertices.copy()
    bad[3, 1] = value
    with pytest.raises(ValueError, match=r"vertices holds .* outside the supported"):
        TriangleMesh(bad, faces)
    mesh = TriangleMesh(vertices, faces)
    point = np.array([[0.1, value, 0.2]])
    for query in (mesh.signed_distance, mesh.closest_point, mesh.normal, mesh.winding_number,
                  TriangleMesh(vertices, faces[1:]).contains):  # open: the winding number
        with pytest.raises(ValueError, match=r"points holds .* outside the supported"):
            query(point)
    # the exact parity test of a closed mesh takes any finite point
    assert mesh.contains(point)[0] == (abs(value) < 0.9)
    with pytest.raises(ValueError, match="ends holds"):
        mesh.intersect_segments(np.zeros((1, 3)), point)
    with pytest.raises(ValueError, match="starts holds"):
        mesh.intersect_segments(point, np.zeros((1, 3)))
    # zero and the range's ends are accepted
    edge = np.array([[0.0, 2.0**-100, -(2.0**100)]])
    assert mesh.signed_distance(edge)[0] > 0


def test_kdtree_coordinate_range():
    from geom import KDTree

    rng = np.random.default_rng(4)
    data = rng.uniform(-1, 1, (200, 3))
    for value in (1e31, 1e155, 1e-31):
        bad = data.copy()
        bad[7, 2] = value
        with pytest.raises(ValueError, match=r"data holds .* outside the supported"):
            KDTree(bad)
        with pytest.raises(ValueError, match=r"x holds .* outside the supported"):
            KDTree(data).query(bad[7])
    # at the top of the range the neighbours are those of the unscaled points
    s = 2.0**99
    tree, scaled = KDTree(data), KDTree(data * s)
    queries = rng.uniform(-1, 1, (50, 3))
    d, i = tree.query(queries, k=3)
    d_s, i_s = scaled.query(queries * s, k=3)
    np.testing.assert_array_equal(i_s, i)
    np.testing.assert_allclose(d_s, d * s, rtol=1e-15)
    np.testing.assert_array_equal(scaled.query_pairs(0.3 * s), tree.query_pairs(0.3))
    # a tiny upper bound whose square underflows still finds an exact duplicate
    d, i = tree.query(data[:5], distance_upper_bound=1e-200)
    np.testing.assert_array_equal(i, np.arange(5))
    np.testing.assert_array_equal(d, 0.0)
