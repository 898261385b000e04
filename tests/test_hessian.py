"""Hessians of the signed distance (issue 16 item 9) and the Repulsion Jacobian that uses
them: closed forms against central differences of the normals and of the force, and
Newton's quadratic convergence near a curved surface."""

import numpy as np
import pytest
import trimesh

import geom
import sim


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _box_mesh():
    box = trimesh.creation.box(extents=(1.0, 0.6, 1.4))
    return geom.TriangleMesh(box.vertices, box.faces)


def _sphere_mesh():
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
    return geom.TriangleMesh(ball.vertices, ball.faces)


SHAPES = {
    "plane": lambda: geom.Plane((0.1, 0.2, 0.3), (1.0, -2.0, 0.5)),
    "sphere": lambda: geom.Sphere((0.1, -0.2, 0.3), 0.7),
    "box": lambda: geom.Box((0.1, 0.0, -0.1), (0.5, 0.3, 0.7), rotation=_rotation(1)),
    "cylinder": lambda: geom.Cylinder((0.0, -0.3, 0.1), (0.3, 0.5, 0.6), 0.4),
    "capsule": lambda: geom.Capsule((0.0, -0.3, 0.1), (0.3, 0.5, 0.6), 0.4),
    "box mesh": _box_mesh,
    "sphere mesh": _sphere_mesh,
}


def _normal_differences(shape, points, h):
    """Central differences of ``shape.normal``: ``(n, 3, 3)``, column b = d n / d x_b."""
    out = np.empty((points.shape[0], 3, 3))
    for b in range(3):
        step = np.zeros(3)
        step[b] = h
        out[:, :, b] = (shape.normal(points + step) - shape.normal(points - step)) / (2 * h)
    return out


def _smooth(reference, coarse, tolerance=1e-6):
    """Rows where two step sizes agree: no kink of the distance within reach of the stencil."""
    scale = np.maximum(np.abs(reference).max(axis=(1, 2)), 1.0)
    return np.abs(reference - coarse).max(axis=(1, 2)) <= tolerance * scale


@pytest.mark.parametrize("name", list(SHAPES))
def test_hessian_matches_differences_of_the_normal(name):
    shape = SHAPES[name]()
    points = np.random.default_rng(2).normal(scale=0.8, size=(1500, 3))
    hessian = shape.signed_distance_hessian(points)
    assert hessian.shape == (1500, 3, 3) and hessian.dtype == np.float64
    reference = _normal_differences(shape, points, 1e-6)
    smooth = _smooth(reference, _normal_differences(shape, points, 4e-6))
    assert smooth.mean() > 0.9, "too few points away from kinks for a meaningful test"
    scale = np.maximum(np.abs(reference).max(axis=(1, 2)), 1.0)
    error = np.abs(hessian - reference).max(axis=(1, 2)) / scale
    assert error[smooth].max() < 1e-5
    np.testing.assert_allclose(hessian, np.swapaxes(hessian, 1, 2), atol=1e-12)


@pytest.mark.parametrize("name", list(SHAPES))
def test_hessian_annihilates_the_normal(name):
    # a distance function's gradient has unit length, so H n = 0 (grad |grad s|^2 = 2 H n)
    shape = SHAPES[name]()
    points = np.random.default_rng(3).normal(scale=0.8, size=(500, 3))
    hessian = shape.signed_distance_hessian(points)
    normal = shape.normal(points)
    far = np.abs(shape.signed_distance(points)) > 1e-3
    product = np.einsum("nij,nj->ni", hessian, normal)
    assert np.abs(product[far]).max() < 1e-9 * max(1.0, np.abs(hessian).max())


def test_sphere_closed_form():
    center, radius = np.array([1.0, 2.0, 3.0]), 0.5
    points = center + np.random.default_rng(4).normal(size=(100, 3))
    offset = points - center
    r = np.linalg.norm(offset, axis=1)
    u = offset / r[:, None]
    expected = (np.eye(3) - u[:, :, None] * u[:, None, :]) / r[:, None, None]
    np.testing.assert_allclose(geom.Sphere(center, radius).signed_distance_hessian(points),
                               expected, rtol=1e-13, atol=1e-15)


def test_box_regions():
    box = geom.Box((0, 0, 0), (1.0, 2.0, 3.0))
    # inside, in a face's region, an edge's and a corner's
    points = np.array([[0.2, 0.1, 0.0], [1.5, 0.3, 0.0], [1.5, 2.5, 0.0], [2.0, 3.0, 4.0]])
    h = box.signed_distance_hessian(points)
    assert np.all(h[0] == 0) and np.all(h[1] == 0)
    u = np.array([0.5, 0.5, 0.0]) / np.sqrt(0.5)
    np.testing.assert_allclose(h[2], (np.diag([1, 1, 0]) - np.outer(u, u)) / np.sqrt(0.5))
    u = np.ones(3) / np.sqrt(3)
    np.testing.assert_allclose(h[3], (np.eye(3) - np.outer(u, u)) / np.sqrt(3))


def test_cylinder_side_and_rim():
    cylinder = geom.Cylinder((0, 0, -1), (0, 0, 1), 1.0)
    side, rim, cap = cylinder.signed_distance_hessian(
        np.array([[2.0, 0, 0.5], [2.0, 0, 2.0], [0.3, 0, 2.0]]))
    np.testing.assert_allclose(side, np.diag([0, 0.5, 0]), atol=1e-15)
    # rim: distance to the circle rho = 1, z = 1 from (2, 0, 2); d = sqrt(2), dr = 1
    u = np.array([1, 0, 1]) / np.sqrt(2)
    expected = (np.diag([1, 0, 1]) - np.outer(u, u)) / np.sqrt(2) + np.diag([0, 1, 0]) / (
        np.sqrt(2) * 2.0)
    np.testing.assert_allclose(rim, expected, atol=1e-15)
    assert np.all(cap == 0)


def test_mesh_regions_closed_form():
    mesh = _box_mesh()  # faces at |x| = 0.5, |y| = 0.3, |z| = 0.7, each two triangles
    face, edge, corner, inside = mesh.signed_distance_hessian(
        np.array([[0.9, 0.1, 0.2], [0.9, 0.6, 0.2], [0.9, 0.6, 1.1], [0.0, 0.0, 0.0]]))
    assert np.all(face == 0) and np.all(inside == 0)
    # straight above a face's diagonal (closest point on an edge between coplanar faces)
    diagonal = mesh.signed_distance_hessian(np.array([[0.9, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    assert np.all(diagonal == 0)
    u = np.array([0.4, 0.3, 0.0]) / 0.5
    np.testing.assert_allclose(edge, (np.diag([1, 1, 0]) - np.outer(u, u)) / 0.5, atol=1e-12)
    offset = np.array([0.4, 0.3, 0.4])
    d = np.linalg.norm(offset)
    np.testing.assert_allclose(corner, (np.eye(3) - np.outer(offset, offset) / d**2) / d,
                               atol=1e-12)


def test_mesh_hessian_is_signed_inside_a_concave_edge():
    # an L-shaped solid: inside, near its reflex edge, the distance is -|x - edge|
    solid = trimesh.boolean.union([trimesh.creation.box(bounds=[[0, 0, 0], [2, 1, 1]]),
                                   trimesh.creation.box(bounds=[[0, 0, 0], [1, 2, 1]])],
                                  engine="manifold")
    mesh = geom.TriangleMesh(solid.vertices, solid.faces)
    point = np.array([0.9, 0.9, 0.5])  # inside; nearest the reflex edge x = y = 1
    assert mesh.signed_distance(point) == pytest.approx(-np.sqrt(0.02))
    u = np.array([-1.0, -1.0, 0.0]) / np.sqrt(2)  # from the edge to the point
    expected = -(np.diag([1.0, 1.0, 0.0]) - np.outer(u, u)) / np.sqrt(0.02)
    hessian = mesh.signed_distance_hessian(point)
    np.testing.assert_allclose(hessian, expected, atol=1e-12)
    reference = _normal_differences(mesh, point[None], 1e-6)[0]
    np.testing.assert_allclose(hessian, reference, rtol=1e-6, atol=1e-6)


def test_level_set_hessian_converges_to_the_sphere():
    sphere = geom.Sphere((0.0, 0.0, 0.0), 0.6)
    directions = np.random.default_rng(5).normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    points = directions * (0.6 + np.random.default_rng(6).uniform(-0.2, 0.2, 300))[:, None]
    exact = sphere.signed_distance_hessian(points)
    errors = []
    for spacing in (0.1, 0.05):
        grid = geom.LevelSet.from_shape(sphere, ([-1.2] * 3, [1.2] * 3), spacing)
        errors.append(np.abs(grid.signed_distance_hessian(points) - exact).max())
    assert errors[1] < 0.5 * errors[0] and errors[1] < 0.3


def test_level_set_outside_the_grid_adds_the_box_distance():
    # phi = x (a plane) on [0, 1]^3: beyond the corner the value is phi(c) + |x - c|
    nodes = np.linspace(0, 1, 5)
    values = np.broadcast_to(nodes[:, None, None], (5, 5, 5)).copy()
    grid = geom.LevelSet(values, (0, 0, 0), 0.25)
    point = np.array([0.5, 2.0, 3.0])  # beyond the box along y and z only
    offset = np.array([0.0, 1.0, 2.0])
    d = np.linalg.norm(offset)
    expected = (np.diag([0, 1, 1]) - np.outer(offset, offset) / d**2) / d
    np.testing.assert_allclose(grid.signed_distance_hessian(point), expected, atol=1e-12)


def test_level_set_node_hessians_of_a_quadratic_are_exact():
    # phi = x^2 + 3 x y - z^2 / 2 + y z: second differences are exact for quadratics,
    # also one-sided on the border and trilinearly interpolated in between
    nodes = [np.linspace(-1, 1, 6), np.linspace(0, 2, 5), np.linspace(-0.5, 1.5, 7)]
    x, y, z = np.meshgrid(*nodes, indexing="ij")
    values = x * x + 3 * x * y - z * z / 2 + y * z
    spacing = [n[1] - n[0] for n in nodes]
    grid = geom.LevelSet(values, (-1, 0, -0.5), spacing)
    expected = np.array([[2.0, 3.0, 0.0], [3.0, 0.0, 1.0], [0.0, 1.0, -1.0]])
    points = np.random.default_rng(8).uniform((-1, 0, -0.5), (1, 2, 1.5), size=(200, 3))
    np.testing.assert_allclose(grid.signed_distance_hessian(points),
                               np.broadcast_to(expected, (200, 3, 3)), atol=1e-10)


def test_shapes_without_hessian_and_batches():
    implicit = geom.Implicit(lambda p: np.linalg.norm(p, axis=1) - 1.0,
                             bounds=([-2] * 3, [2] * 3))
    assert not implicit.has_distance_hessian
    with pytest.raises(NotImplementedError, match="Implicit"):
        implicit.signed_distance_hessian(np.zeros((1, 3)))
    sphere = geom.Sphere((0, 0, 0), 1.0)
    assert sphere.signed_distance_hessian([2.0, 0, 0]).shape == (3, 3)
    assert sphere.signed_distance_hessian(np.zeros((0, 3))).shape == (0, 3, 3)
    with pytest.raises(ValueError, match="points"):
        sphere.signed_distance_hessian(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="points"):
        sphere.signed_distance_hessian([[np.nan, 0, 0]])
    # where it does not exist: finite (0 at the centre and on the axis)
    assert np.all(sphere.signed_distance_hessian([0.0, 0, 0]) == 0)
    capsule = geom.Capsule((0, 0, 0), (0, 0, 1), 0.5)
    assert np.all(capsule.signed_distance_hessian([0.0, 0, 0.5]) == 0)
    far = sphere.signed_distance_hessian([[1e300, 1e300, 0.0], [1e-300, 0, 0]])
    assert np.all(np.isfinite(far))


# ---- the Repulsion Jacobian ------------------------------------------------------------


def _force_differences(force, x, v, h):
    """Central differences of a per-particle force: ``(n, 3, 3)`` blocks dF_i / dx_i."""
    out = np.empty((x.shape[0], 3, 3))
    for b in range(3):
        step = np.zeros(3)
        step[b] = h
        out[:, :, b] = (force.force(x + step, v, 0.0) - force.force(x - step, v, 0.0)) / (2 * h)
    return out


def _blocks(matrix, n):
    dense = matrix.toarray().reshape(n, 3, n, 3)
    return dense[np.arange(n), :, np.arange(n), :]


@pytest.mark.parametrize("name", ["sphere", "box", "sphere mesh", "box mesh", "cylinder"])
@pytest.mark.parametrize("damping", [0.0, 3.0])
def test_repulsion_jacobian_matches_differences(name, damping):
    shape = SHAPES[name]()
    rng = np.random.default_rng(7)
    # particles anywhere in the layer (0.3 thick) and below it, moving towards the surface
    lower, upper = shape.bounds()
    candidates = rng.uniform(lower - 0.3, upper + 0.3, size=(20000, 3))
    depth = shape.signed_distance(candidates)
    x = candidates[(depth > -0.1) & (depth < 0.25)][:600]
    assert x.shape[0] == 600
    v = -shape.normal(x) * rng.uniform(0.5, 2.0, 600)[:, None] + rng.normal(size=(600, 3))
    force = sim.Repulsion(shape, stiffness=50.0, thickness=0.3, damping=damping)
    dfdx, _ = force.jacobians(x, v, 0.0)
    jacobian = _blocks(dfdx, 600)
    reference = _force_differences(force, x, v, 1e-6)
    smooth = _smooth(reference, _force_differences(force, x, v, 4e-6), 1e-7)
    smooth &= np.abs(shape.signed_distance(x)) > 1e-3  # the layer's inner kinks
    assert smooth.mean() > 0.8
    error = (np.abs(jacobian - reference).max(axis=(1, 2))
             / np.abs(reference).max(axis=(1, 2)))
    assert error[smooth].max() < 1e-5


def test_repulsion_curvature_term_matters_on_a_sphere():
    # the reproducer: without k (h - s) dn/dx the Jacobian was ~46% off
    sphere = geom.Sphere((0, 0, 0), 1.0)
    x = np.array([[0.0, 0.95, 0.1]])
    force = sim.Repulsion(sphere, stiffness=100.0, thickness=0.2)
    reference = _force_differences(force, x, np.zeros_like(x), 1e-6)[0]
    jacobian = force.jacobians(x, np.zeros_like(x), 0.0)[0].toarray()
    approximate = -100.0 * np.outer(sphere.normal(x)[0], sphere.normal(x)[0])
    assert np.abs(approximate - reference).max() > 0.2 * np.abs(reference).max()
    np.testing.assert_allclose(jacobian, reference, rtol=1e-6, atol=1e-6)


class _WithoutHessian(geom.Sphere):
    has_distance_hessian = False


def _newton_residuals(shape):
    x = np.array([[0.05, 0.93, 0.02], [0.6, 0.5, 0.55], [-0.3, -0.9, 0.2]])
    v = np.array([[0.5, -3.0, 0.0], [0.0, 0.0, -2.0], [1.0, 1.0, 0.0]])
    system = sim.SecondOrder([sim.Repulsion(shape, stiffness=400.0, thickness=0.3),
                              sim.Gravity((0, -9.81, 0))])
    state = sim.step(system, sim.State(x, v), 0.05, "backward_euler", tolerance=1e-14,
                     max_iterations=40)
    return state.residuals


def test_newton_is_quadratic_near_a_sphere():
    residuals = _newton_residuals(geom.Sphere((0, 0, 0), 1.0))
    assert residuals[-1] < 1e-11
    # quadratic: each residual well above rounding is at most C times the previous squared
    big = np.flatnonzero(residuals[1:] > 1e-10) + 1
    assert big.size >= 2
    ratios = residuals[big] / residuals[big - 1] ** 2
    assert ratios.max() < 10 * max(ratios.min(), 1e-3)
    assert np.all(np.diff(np.log(residuals[big])) < 0)
    exponents = np.log(residuals[big[1:]]) / np.log(residuals[big[1:] - 1])
    assert exponents.min() > 1.6
    # the approximate Jacobian takes clearly more iterations (linear convergence)
    assert len(_newton_residuals(_WithoutHessian((0, 0, 0), 1.0))) > len(residuals) + 2


def test_repulsion_without_curvature_keeps_the_approximation():
    sphere = geom.Sphere((0, 0, 0), 1.0)
    x = np.array([[0.0, 0.95, 0.1], [0.3, 0.2, 1.05]])
    normal = sphere.normal(x)
    force = sim.Repulsion(sphere, 100.0, 0.2, curvature=False)
    expected = -100.0 * normal[:, :, None] * normal[:, None, :]
    np.testing.assert_allclose(_blocks(force.jacobians(x, np.zeros_like(x), 0.0)[0], 2),
                               expected, atol=1e-12)
    with pytest.raises(ValueError, match="curvature"):
        sim.Repulsion(sphere, 100.0, 0.2, curvature="yes")
