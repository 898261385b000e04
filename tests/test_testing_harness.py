"""geom.testing, the public property-test harness: strategies, oracles, crosscheck, CLI.

Oracles are checked against closed forms (spheres, boxes, integer-grid cubes, planar
heightfields) in exact integer or rational arithmetic; strategies against what they promise
(closed meshes of the requested genus, points on and one ulp off the surface, segments
through vertices); crosscheck against deliberately broken functions whose wrong answers are
known in advance, against geom itself, and against trimesh on an open fixture.
"""

import importlib.util
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import find, given, settings
from hypothesis import strategies as st

import geom
from geom.testing import crosscheck, oracles, peer
from geom.testing import strategies as gst
from geom.testing.crosscheck import draw
from geom.testing.meshes import cone, euler_characteristic, grid_cube, manifold_solid

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
GRID = geom.TriangleMesh(*grid_cube(2))


def _run(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, env=ENV, timeout=600)


# ---------------------------------------------------------------------------------------
# optional dependency


def test_import_geom_imports_neither_the_harness_nor_hypothesis():
    out = _run("import sys, geom; print('geom.testing' in sys.modules, "
               "'hypothesis' in sys.modules, 'geom._reference' in sys.modules)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "False"]


BLOCK_HYPOTHESIS = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "hypothesis" or name.startswith("hypothesis."):
            raise ImportError("No module named 'hypothesis' (blocked)")
sys.meta_path.insert(0, Block())
"""


def test_strategies_without_hypothesis_raise_a_clear_import_error():
    out = _run(BLOCK_HYPOTHESIS + """
import geom.testing
try:
    import geom.testing.strategies
except ImportError as error:
    print("ImportError:", error)
""")
    assert out.returncode == 0, out.stderr
    assert "ImportError: geom.testing.strategies needs hypothesis" in out.stdout
    assert "geomsim[testing]" in out.stdout


def test_oracles_and_crosscheck_work_without_hypothesis():
    out = _run(BLOCK_HYPOTHESIS + """
import numpy as np, geom
from geom.testing import crosscheck, meshes, oracles
mesh = geom.TriangleMesh(*meshes.grid_cube(1))
p = np.array([[0.5, 0.5, 0.5], [0.0, 0.5, 0.375], [2.0, 0.0, 0.0], [0.0, 0.25, 0.75]])
report = crosscheck(lambda q: np.ones(len(q), bool), "contains", mesh, p)
print(oracles.contains(mesh, p).tolist(), report.disagreements, report.minimal.input.tolist())
""")
    assert out.returncode == 0, out.stderr
    # without shrinking, the minimal example is the simplest failing input of the batch
    assert out.stdout.split("]", 1)[0] == "[True, False, False, False"
    assert out.stdout.strip().endswith("3 [2.0, 0.0, 0.0]")


# ---------------------------------------------------------------------------------------
# strategies draw what they promise (hypothesis's health checks stay on)


@pytest.mark.parametrize("genus", [0, 1, 2])
@settings(max_examples=6)
@given(data=st.data())
def test_closed_meshes_are_closed_with_the_requested_genus(genus, data):
    mesh = data.draw(gst.closed_meshes(genus=genus))
    assert mesh.is_closed
    assert euler_characteristic(mesh.faces) == 2 - 2 * genus
    far = mesh.bounds()[1] + 1.0
    assert not oracles.contains(mesh, far)[0]


@pytest.mark.parametrize("options", [{}, {"slivers": True}, {"near_coincident": True}])
@settings(max_examples=5)
@given(data=st.data())
def test_closed_meshes_with_slivers_and_near_coincident_faces_are_closed(options, data):
    mesh = data.draw(gst.closed_meshes(**options))
    assert mesh.is_closed
    assert np.all(np.isfinite(mesh.vertices))


@settings(max_examples=10)
@given(gst.open_meshes())
def test_open_meshes_have_a_boundary(mesh):
    assert not mesh.is_closed


@settings(max_examples=20)
@given(gst.triangle_soups(max_triangles=4))
def test_triangle_soups_are_unconnected_triangles(mesh):
    assert mesh.vertices.shape[0] == 3 * mesh.faces.shape[0]
    assert 1 <= mesh.faces.shape[0] <= 4
    assert np.unique(mesh.faces).size == mesh.vertices.shape[0]


@settings(max_examples=10)
@given(gst.heightfields(max_size=4), gst.level_sets(max_nodes=5))
def test_heightfields_and_level_sets(field, level_set):
    assert isinstance(field, geom.Heightfield) and 2 <= field.ys.shape[0] <= 4
    assert np.all(np.isfinite(field.ys))
    assert isinstance(level_set, geom.LevelSet)
    # the sampled solid is inside the grid, a node at its centre: its values change sign
    assert level_set.values.min() < 0 < level_set.values.max()
    assert all(n % 2 == 1 for n in level_set.values.shape)


@settings(max_examples=30)
@given(gst.shapes(), gst.vectors(3.0))
def test_drawn_shapes_agree_with_geom_and_the_oracle(shape, point):
    assert shape.contains(point) == oracles.contains(shape, point)[0]


def test_posed_needs_shape_posed():
    if hasattr(geom.Shape, "posed"):
        sphere = find(gst.posed(gst.spheres()), lambda s: True)
        assert isinstance(sphere, geom.Shape)
    else:
        with pytest.raises(NotImplementedError, match="posed"):
            gst.posed(gst.spheres())


def test_points_near_reach_the_surface_and_one_ulp_off_it():
    strategy = gst.points_near(GRID)
    on = find(strategy, lambda p: oracles.closest_point(GRID, p)[1][0] == 0.0)
    assert oracles.signed_distance(GRID, on)[0] == 0.0
    # one ulp off a face: not on the surface, yet closer than 1e-15
    triangles = GRID.vertices[GRID.faces]
    off = find(strategy, lambda p: 0 < oracles.closest_point(GRID, p)[1][0] < 1e-15 and not any(
        oracles.point_on_triangle_exact(p, *t) for t in triangles))
    assert 0 < oracles.closest_point(GRID, off)[1][0] < 1e-15
    assert on.tolist() == [0.0, 0.0, 0.0]  # shrinks to vertex 0


@settings(max_examples=40)
@given(gst.points_near(GRID))
def test_points_near_are_finite_points(p):
    assert p.shape == (3,) and p.dtype == np.float64 and np.all(np.isfinite(p))


def _passes_through(start, end, point):
    s, e, p = ([Fraction(float(x)) for x in v] for v in (start, end, point))
    d, w = [e[k] - s[k] for k in range(3)], [p[k] - s[k] for k in range(3)]
    cross = [d[1] * w[2] - d[2] * w[1], d[2] * w[0] - d[0] * w[2], d[0] * w[1] - d[1] * w[0]]
    along = sum(d[k] * w[k] for k in range(3))
    return not any(cross) and 0 <= along <= sum(x * x for x in d)


def test_segments_through_features_pass_exactly_through_vertices_and_along_edges():
    strategy = gst.segments_through_features(GRID)
    s, e = find(strategy, lambda se: any(_passes_through(*se, v) for v in GRID.vertices)
                and not np.array_equal(se[0], se[1]))
    assert any(_passes_through(s, e, v) for v in GRID.vertices)
    # along an edge: both of the edge's ends lie on the segment's line
    s, e = find(strategy, lambda se: sum(_passes_through(*se, v) for v in GRID.vertices) >= 2)
    assert sum(_passes_through(s, e, v) for v in GRID.vertices) >= 2


@settings(max_examples=30)
@given(gst.segments_through_features(GRID))
def test_segments_through_features_are_proper_segments(segment):
    s, e = segment
    assert s.shape == e.shape == (3,) and not np.array_equal(s, e)


@pytest.mark.parametrize("kind", ["mesh", "box"])
@settings(max_examples=60)
@given(data=st.data())
def test_grid_aligned_answers_are_the_oracles_and_geoms(kind, data):
    case = data.draw(gst.grid_aligned(n=2, shape=kind))
    solid = case.shape
    if case.query == "contains":
        assert oracles.contains(solid, case.inputs)[0] == case.expected
        assert solid.contains(case.inputs) == case.expected
    elif case.query == "signed_distance":
        assert oracles.signed_distance(solid, case.inputs)[0] == float(case.expected)
        assert solid.signed_distance(case.inputs) == float(case.expected)
    else:
        t, _ = oracles.first_hit(solid, *(np.asarray(x)[None] for x in case.inputs))
        assert t[0] == case.expected
        hits = solid.intersect_segments(*case.inputs)
        assert hits.t == (np.inf if case.expected is None else float(case.expected))


# ---------------------------------------------------------------------------------------
# oracles agree with closed forms


def _eighths(low, high, step=1):
    k = np.arange(int(8 * low), int(8 * high) + 1, step)
    return np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)


def test_sphere_oracles_match_closed_forms():
    sphere = geom.Sphere([0.0, 0.0, 0.0], 1.0)
    k = _eighths(-1.25, 1.25, 2)
    p = k / 8.0
    r2 = np.sum(k * k, axis=1)  # exact integers: 64 |p|^2
    np.testing.assert_array_equal(oracles.contains(sphere, p), r2 < 64)
    np.testing.assert_allclose(oracles.signed_distance(sphere, p), np.sqrt(r2) / 8 - 1,
                               rtol=0, atol=1e-15)
    # x-parallel segments from x = -2 to 2: first hit where x = -sqrt(1 - y^2 - z^2)
    yz = p[:, 1:][np.sum(p[:, 1:] ** 2, axis=1) <= 1]
    starts = np.column_stack([np.full(len(yz), -2.0), yz])
    ends = np.column_stack([np.full(len(yz), 2.0), yz])
    t, _ = oracles.first_hit(sphere, starts, ends)
    expected = (2 - np.sqrt(1 - np.sum(yz**2, axis=1))) / 4
    np.testing.assert_allclose([float(x) for x in t], expected, rtol=0, atol=1e-15)
    outside = oracles.first_hit(sphere, [[-2.0, 1.125, 0.0]], [[2.0, 1.125, 0.0]])[0]
    assert outside == [None]


def test_box_oracles_match_closed_forms():
    # a rotated box (axis permutation, exact) with dyadic centre and half extents
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    box = geom.Box([0.25, -0.5, 0.0], [1.0, 0.5, 0.75], rotation)
    p = _eighths(-1.5, 1.5, 2) / 8.0
    local = (p - box.center) @ rotation
    gap = np.abs(local) - box.half_extents
    np.testing.assert_array_equal(oracles.contains(box, p), np.all(gap < 0, axis=1))
    outside = np.linalg.norm(np.maximum(gap, 0), axis=1)
    inside = np.minimum(np.max(gap, axis=1), 0)
    np.testing.assert_allclose(oracles.signed_distance(box, p), outside + inside, rtol=0,
                               atol=1e-15)


def test_mesh_oracles_match_closed_forms_on_the_grid_cube():
    # every point of the half-integer grid: the +x ray runs along edges and through
    # vertices of the triangulated faces, where only symbolic tie-breaking counts right
    k = _eighths(-0.5, 2.5, 4)
    p = k / 8.0
    inside = np.all((k > 0) & (k < 16), axis=1)
    np.testing.assert_array_equal(oracles.contains_by_parity(p, GRID.vertices, GRID.faces),
                                  inside)
    gap = np.maximum(np.maximum(-p, p - 2), 0)
    depth = np.min(np.minimum(p, 2 - p), axis=1)
    expected = np.where(inside, -depth, np.linalg.norm(gap, axis=1))
    np.testing.assert_allclose(oracles.signed_distance(GRID, p), expected, rtol=0, atol=1e-15)


def test_segment_crossings_group_the_faces_at_a_vertex():
    # along y = z = 1 from x = -1 to 3: through the face vertices (0, 1, 1) and (2, 1, 1)
    crossings = oracles.segment_crossings(GRID, [[-1.0, 1.0, 1.0]], [[3.0, 1.0, 1.0]])[0]
    assert [t for t, _ in crossings] == [Fraction(1, 4), Fraction(3, 4)]
    triangles = GRID.vertices[GRID.faces]
    for (_, faces), point in zip(crossings, ([0.0, 1.0, 1.0], [2.0, 1.0, 1.0]), strict=True):
        touching = [f for f in range(len(triangles))
                    if oracles.point_on_triangle_exact(point, *triangles[f])]
        assert sorted(faces) == touching and len(touching) >= 2


def test_parity_through_a_cone_apex_edge():
    # a +x ray from the axis goes exactly through the lateral edge of ring vertex 0
    vertices, faces = cone(7)
    z = np.arange(-2, 11) / 8
    p = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    np.testing.assert_array_equal(oracles.contains_by_parity(p, vertices, faces),
                                  (z > 0) & (z < 1))


def test_heightfield_oracle_matches_a_planar_closed_form():
    # heights[i, k] = i at x = i: the surface y = x, exact, over the footprint [0, 3] x [0, 2]
    field = geom.Heightfield(np.repeat(np.arange(4.0)[:, None], 3, axis=1))
    x, y, z = np.meshgrid(np.arange(-2, 15) / 4, np.arange(-2, 15) / 4, np.arange(-2, 11) / 4,
                          indexing="ij")
    p = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    below = p[:, 1] < p[:, 0]
    closed = (p[:, 0] >= 0) & (p[:, 0] <= 3) & (p[:, 2] >= 0) & (p[:, 2] <= 2)
    open_ = (p[:, 0] > 0) & (p[:, 0] < 3) & (p[:, 2] > 0) & (p[:, 2] < 2)
    # the walls are surface (the default, as geom.Heightfield): only the open footprint
    np.testing.assert_array_equal(oracles.contains(field, p), open_ & below)
    np.testing.assert_array_equal(oracles.heightfield_contains_exact(field, p, walls=False),
                                  closed & below)
    assert np.any(closed & below & ~open_)  # the two policies differ on the border


# ---------------------------------------------------------------------------------------
# crosscheck


def _grid_points(seed=0, n=150):
    rng = np.random.default_rng(seed)
    quarters = rng.integers(-2, 11, (n, 3)) / 4
    return np.concatenate([quarters, np.array(draw(gst.points_near(GRID), 60))])


def test_crosscheck_finds_a_contains_wrong_on_one_face():
    def broken(p):
        # says "inside" on the whole face x = 0 (which is surface, so outside)
        on_face = (p[:, 0] == 0) & np.all((p[:, 1:] >= 0) & (p[:, 1:] <= 2), axis=1)
        return GRID.contains(p) | on_face

    p = _grid_points()
    report = crosscheck(broken, "contains", GRID, p)
    on_face = (p[:, 0] == 0) & np.all((p[:, 1:] >= 0) & (p[:, 1:] <= 2), axis=1)
    assert on_face.sum() > 0
    assert report.disagreements == on_face.sum() and not report.ok
    assert report.minimal.input.tolist() == [0.0, 0.0, 0.0]
    assert report.minimal.got and not report.minimal.expected
    assert "minimal failing example: input [0.0, 0.0, 0.0]" in str(report)
    with pytest.raises(AssertionError, match="disagree with the exact answer"):
        assert report.ok, report


def test_crosscheck_finds_an_off_by_one_ulp_distance():
    def broken(p):
        d = oracles.signed_distance(GRID, p)
        return np.where(p[:, 2] > 1, np.nextafter(d, np.inf), d)

    p = _grid_points(1)
    report = crosscheck(broken, "signed_distance", GRID, p)
    assert report.disagreements == np.count_nonzero(p[:, 2] > 1)
    worst = report.worst[0]
    assert worst.error == np.spacing(abs(worst.expected))
    minimal = report.minimal.input
    assert minimal[2] > 1 and np.all(minimal * 4 == np.round(minimal * 4))
    assert minimal.tolist() == [0.0, 0.0, 2.0]
    # within a tolerance of one ulp of the largest distance, it agrees
    assert crosscheck(broken, "signed_distance", GRID, p, tolerance=1e-15).ok


def test_crosscheck_takes_a_strategy_of_inputs():
    report = crosscheck(GRID.contains, "contains", GRID, gst.points_near(GRID), max_examples=30)
    assert report.ok and 0 < report.n <= 30


@pytest.mark.parametrize("solid", [
    GRID,
    geom.TriangleMesh(*manifold_solid(3)),
    geom.Sphere([0.25, 0.0, -0.5], 0.75),
    geom.Box([0.0, 0.5, 0.0], [0.5, 0.25, 1.0]),
], ids=["grid cube", "manifold csg", "sphere", "box"])
def test_crosscheck_reports_zero_disagreements_on_geom(solid):
    size = float(np.max(solid.bounds()[1] - solid.bounds()[0]))
    points = np.array(draw(gst.points_near(solid), 60))
    # a mesh's and a box's contains are exact; a sphere's is signed_distance < 0 in floating
    # point (geom.Sphere's Notes), so points within rounding of it may go either way
    exact = not isinstance(solid, geom.Sphere)
    for query, function, tolerance in [("contains", solid.contains, 0.0 if exact else 1e-15),
                                       ("signed_distance", solid.signed_distance, 1e-12 * size),
                                       ("closest_point", solid.closest_point, 1e-12 * size)]:
        report = crosscheck(function, query, solid, points, tolerance=tolerance)
        assert report.ok, report
    if isinstance(solid, geom.TriangleMesh):
        segments = gst.segments_through_features(solid)
    else:
        segments = st.tuples(gst.points_near(solid), gst.points_near(solid)).filter(
            lambda se: not np.array_equal(*se))
    report = crosscheck(solid.intersect_segments, "first_hit", solid, segments,
                        tolerance=1e-12 * size, max_examples=60)
    assert report.ok and report.n > 0, report


def test_crosscheck_of_trimesh_contains_on_an_open_fixture(fixtures_dir):
    pytest.importorskip("trimesh")
    mesh = geom.TriangleMesh.load(fixtures_dir / "bunny.ply")
    assert not mesh.is_closed
    lower, upper = mesh.bounds()
    p = np.random.default_rng(5).uniform(lower - 0.1, upper + 0.1, (300, 3))
    function, query, _ = peer("trimesh.contains", mesh)
    answers = function(p)  # trimesh retries some rays in random directions: call it once

    def trimesh_contains(q):
        return answers if q.shape == p.shape and np.array_equal(q, p) else function(q)

    report = crosscheck(trimesh_contains, query, mesh, p, name="trimesh.contains")
    # what exact parity shows, computed apart: geom's own winding number (random points lie
    # off the surface almost surely, where w >= 1/2 decides)
    truth = mesh.winding_number(p) >= 0.5
    assert report.disagreements == np.count_nonzero(answers != truth) > 0
    assert report.ignored == 0
    assert "trimesh.contains" in str(report)


# ---------------------------------------------------------------------------------------
# bad input


def test_crosscheck_rejects_bad_arguments():
    p = np.zeros((4, 3))
    with pytest.raises(ValueError, match="query"):
        crosscheck(GRID.contains, "volume", GRID, p)
    with pytest.raises(ValueError, match="query"):  # no exact first hit for a cylinder
        cylinder = geom.Cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5)
        crosscheck(cylinder.intersect_segments, "first_hit", cylinder, (p, p + 1))
    with pytest.raises(ValueError, match="query"):  # not a shape: it lacks contains()
        crosscheck(GRID.contains, "contains", object(), p)
    with pytest.raises(ValueError, match="function"):
        crosscheck(lambda q: np.zeros((len(q), 2), bool), "contains", GRID, p)
    with pytest.raises(ValueError, match="function"):
        crosscheck(lambda q: np.zeros(len(q)), "contains", GRID, p)  # float, not bool
    with pytest.raises(ValueError, match="function"):
        crosscheck(lambda q: np.zeros(len(q), np.int64), "signed_distance", GRID, p)
    with pytest.raises(ValueError, match="function"):
        crosscheck(None, "contains", GRID, p)
    for tolerance in (-1e-12, np.nan, np.inf, "x"):
        with pytest.raises(ValueError, match="tolerance"):
            crosscheck(GRID.contains, "contains", GRID, p, tolerance=tolerance)
    with pytest.raises(ValueError, match="sign"):
        crosscheck(GRID.signed_distance, "signed_distance", GRID, p, sign=0)
    with pytest.raises(ValueError, match="inputs"):
        crosscheck(GRID.contains, "contains", GRID, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="inputs"):
        crosscheck(GRID.intersect_segments, "first_hit", GRID, p)
    with pytest.raises(ValueError, match="name"):
        peer("trimesh.volume", GRID)
    with pytest.raises(ValueError, match="genus"):
        find(gst.closed_meshes(genus=-1), lambda mesh: True)


# ---------------------------------------------------------------------------------------
# command line


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "geom.testing", *args], capture_output=True,
                          text=True, cwd=ROOT, env=ENV, timeout=600)


def test_command_line(fixtures_dir):
    pytest.importorskip("trimesh")
    mesh = str(fixtures_dir / "two_objects.obj")
    wrong = _cli("crosscheck", "trimesh.contains", mesh, "-n", "120")
    assert wrong.returncode == 1, wrong.stderr
    assert "disagree with the exact answer" in wrong.stdout
    assert "minimal failing example" in wrong.stdout
    right = _cli("crosscheck", "geom.contains", mesh, "-n", "60")
    assert right.returncode == 0, right.stdout + right.stderr
    assert ": 0 of 60 disagree" in right.stdout
    unknown = _cli("crosscheck", "nobody.contains", mesh)
    assert unknown.returncode == 2 and "name must be one of" in unknown.stderr
    listing = _cli("peers")
    assert listing.returncode == 0 and "trimesh.contains" in listing.stdout


def test_worked_example_shows_geom_at_zero(capsys):
    pytest.importorskip("trimesh")
    spec = importlib.util.spec_from_file_location("crosscheck_peers",
                                                  ROOT / "examples" / "crosscheck_peers.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    summary = example.main(["--inputs", "16"])
    peers = {name for name, *_ in summary}
    assert {"trimesh.contains", "trimesh.ray", "geom.contains",
            "geom.intersect_segments"} <= peers
    assert all(wrong == 0 for name, _, wrong, _ in summary if name.startswith("geom."))
    assert all(n == 16 for *_, n in summary)
    assert "summary: disagreements with the exact answer" in capsys.readouterr().out
