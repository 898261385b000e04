"""sim forces: values against closed forms, Jacobians against finite differences."""

import numpy as np
import pytest
import scipy.sparse as sparse
from scipy.spatial import cKDTree

import geom
import sim


def numeric_jacobians(force, x, v, t=0.0, h=1e-6):
    """Central differences of ``force(x, v, t)`` w.r.t. x and v: dense (n*d, n*d)."""
    size = x.size
    result = []
    for which in (0, 1):
        columns = np.empty((size, size))
        for k in range(size):
            plus, minus = [x.copy(), v.copy()], [x.copy(), v.copy()]
            plus[which].ravel()[k] += h
            minus[which].ravel()[k] -= h
            columns[:, k] = (force(*plus, t) - force(*minus, t)).ravel() / (2 * h)
        result.append(columns)
    return result


def dense(matrix, size):
    if matrix is None:
        return np.zeros((size, size))
    assert sparse.issparse(matrix) and matrix.shape == (size, size)
    return matrix.toarray()


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("damping", [0.0, 0.7])
def test_spring_jacobians_match_finite_differences(d, damping):
    rng = np.random.default_rng(10)
    n = 6
    x, v = rng.normal(size=(n, d)), rng.normal(size=(n, d))
    pairs = np.array([[0, 1], [1, 2], [2, 0], [3, 4], [4, 5], [5, 1], [0, 5]])
    springs = sim.Springs(pairs, rng.uniform(1, 10, 7), rng.uniform(0.2, 2, 7), damping)
    dfdx, dfdv = springs.jacobians(x, v, 0.0)
    fx, fv = numeric_jacobians(springs.force, x, v)
    np.testing.assert_allclose(dense(dfdx, n * d), fx, atol=1e-7, rtol=1e-6)
    np.testing.assert_allclose(dense(dfdv, n * d), fv, atol=1e-7, rtol=1e-6)
    if damping == 0:
        assert dfdv is None
        np.testing.assert_allclose(dfdx.toarray(), dfdx.toarray().T, atol=1e-14)


def test_spring_force_closed_form_and_energy():
    # One spring along x: stretched by 0.5, k = 4 -> force 2 pulling the ends together.
    x = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [1.0, 3.0, 0.0]])
    springs = sim.Springs([[0, 1]], 4.0, 1.0, damping=0.5)
    force = springs.force(x, v, 0.0)
    np.testing.assert_allclose(force, [[2.0 + 0.5, 0, 0], [-2.5, 0, 0]])  # damping along x only
    assert springs.energy(x) == pytest.approx(0.5 * 4 * 0.25)
    # The elastic force is minus the gradient of the energy.
    rng = np.random.default_rng(11)
    x = rng.normal(size=(5, 3))
    net = sim.Springs([[0, 1], [1, 2], [2, 3], [3, 4], [4, 0]], 3.0, 0.8)
    h = 1e-6
    gradient = np.empty(x.size)
    for k in range(x.size):
        plus, minus = x.copy(), x.copy()
        plus.ravel()[k] += h
        minus.ravel()[k] -= h
        gradient[k] = (net.energy(plus) - net.energy(minus)) / (2 * h)
    np.testing.assert_allclose(net.force(x, np.zeros_like(x), 0), -gradient.reshape(x.shape),
                               atol=1e-7)


def test_zero_length_spring_is_finite():
    x = np.zeros((2, 3))
    springs = sim.Springs([[0, 1]], 2.0, 1.0, damping=1.0)
    assert np.all(springs.force(x, x, 0) == 0)
    dfdx, dfdv = springs.jacobians(x, x, 0)
    assert np.all(np.isfinite(dfdx.toarray())) and np.all(np.isfinite(dfdv.toarray()))


def test_gravity_scales_with_mass_and_drag():
    system = sim.SecondOrder([sim.Gravity((0, -9.81, 0)), sim.Drag(0.5)])
    x = np.zeros((3, 3))
    v = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0]])
    mass = np.array([1.0, 2.0, np.inf])
    force = system.force(x, v, 0.0, mass)
    np.testing.assert_allclose(force, [[-0.5, -9.81, 0], [0, -19.62 - 1.0, 0], [0, 0, 0]])
    dfdx, dfdv = system.jacobians(x, v, 0.0)
    assert dfdx is None
    np.testing.assert_allclose(dfdv.toarray(), -0.5 * np.eye(9))
    assert sim.Gravity((0, -2.0, 0)).energy(np.array([[0, 3.0, 0]]), np.array([2.0])) == 12.0


def test_repulsion_plane_exact_jacobian():
    plane = geom.Plane((0, 0, 0), (0, 0, 1))
    repulsion = sim.Repulsion(plane, stiffness=50.0, thickness=0.5, damping=2.0)
    rng = np.random.default_rng(12)
    x = rng.uniform(-1, 1, (8, 3))
    v = rng.normal(size=(8, 3))
    force = repulsion.force(x, v, 0.0)
    depth = np.maximum(0.5 - x[:, 2], 0)
    approach = np.where(depth > 0, np.minimum(v[:, 2], 0), 0)
    np.testing.assert_allclose(force[:, 2], 50 * depth - 2.0 * approach)
    assert np.all(force[:, :2] == 0)
    assert np.all(force[x[:, 2] >= 0.5] == 0)
    dfdx, dfdv = repulsion.jacobians(x, v, 0.0)
    fx, fv = numeric_jacobians(repulsion.force, x, v)
    np.testing.assert_allclose(dfdx.toarray(), fx, atol=1e-6)
    np.testing.assert_allclose(dfdv.toarray(), fv, atol=1e-6)


class _SphereWithoutHessian(geom.Sphere):
    has_distance_hessian = False


def test_repulsion_sphere_jacobian_curvature_term():
    # dF/dx = -k n n^T + k (h - s) (I - n n^T) / |x - c| for a sphere: exact with the
    # sphere's Hessian (issue 16 item 9); a shape without one keeps only the first term
    # (the documented approximation): the difference is exactly the second.
    center, radius = np.array([0.1, -0.2, 0.3]), 1.0
    k, h = 20.0, 0.3
    rng = np.random.default_rng(13)
    direction = rng.normal(size=(6, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = center + direction * rng.uniform(0.8, 1.25, (6, 1))
    v = np.zeros_like(x)
    distance = np.linalg.norm(x - center, axis=1)
    curvature = np.zeros((18, 18))
    for i in range(6):
        if distance[i] - radius < h:
            n = direction[i]
            block = k * (h - (distance[i] - radius)) * (np.eye(3) - np.outer(n, n)) / distance[i]
            curvature[3 * i:3 * i + 3, 3 * i:3 * i + 3] = block
    assert np.abs(curvature).max() > 1.0
    for shape, dropped in ((geom.Sphere(center, radius), 0.0),
                           (_SphereWithoutHessian(center, radius), 1.0)):
        repulsion = sim.Repulsion(shape, k, h)
        dfdx, dfdv = repulsion.jacobians(x, v, 0.0)
        assert dfdv is None
        fx, _ = numeric_jacobians(repulsion.force, x, v)
        np.testing.assert_allclose(dfdx.toarray() + dropped * curvature, fx, atol=1e-6)


def test_particle_contacts_against_brute_force():
    rng = np.random.default_rng(14)
    x = rng.uniform(0, 1, (30, 3))
    radius, k = 0.12, 100.0
    contacts = sim.ParticleContacts(radius, k)
    pairs = sim.forces.neighbour_pairs(x, 2 * radius)
    expected = np.sort(np.array(sorted(cKDTree(x).query_pairs(2 * radius))), axis=1)
    assert np.array_equal(pairs, expected)
    force = contacts.force(x, np.zeros_like(x), 0.0)
    brute = np.zeros_like(x)
    for i in range(30):
        for j in range(30):
            delta = x[i] - x[j]
            distance = np.linalg.norm(delta)
            if i != j and distance < 2 * radius:
                brute[i] += k * (2 * radius - distance) * delta / distance
    np.testing.assert_allclose(force, brute, atol=1e-12)
    assert np.abs(force).max() > 0
    dfdx, _ = contacts.jacobians(x, np.zeros_like(x), 0.0)
    fx, _ = numeric_jacobians(contacts.force, x, np.zeros_like(x), h=1e-7)
    np.testing.assert_allclose(dfdx.toarray(), fx, atol=1e-4)


def test_neighbour_pairs_other_dimensions():
    x = np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 1.0]])
    assert np.array_equal(sim.forces.neighbour_pairs(x, 0.1), [[0, 1]])


def test_force_bad_input():
    with pytest.raises(ValueError, match="pairs"):
        sim.Springs([[0, 1, 2]], 1.0, 1.0)
    with pytest.raises(ValueError, match="pairs"):
        sim.Springs([[0, 0]], 1.0, 1.0)
    with pytest.raises(ValueError, match="stiffness"):
        sim.Springs([[0, 1]], -1.0, 1.0)
    with pytest.raises(ValueError, match="rest_length"):
        sim.Springs([[0, 1]], 1.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="damping"):
        sim.Springs([[0, 1]], 1.0, 1.0, damping=np.nan)
    with pytest.raises(ValueError, match="pairs"):
        sim.Springs([[0, 5]], 1.0, 1.0).force(np.zeros((2, 3)), np.zeros((2, 3)), 0)
    with pytest.raises(ValueError, match="g"):
        sim.Gravity([[0, 1]])
    with pytest.raises(ValueError, match="c"):
        sim.Drag(-1)
    with pytest.raises(ValueError, match="shape"):
        sim.Repulsion("plane", 1.0, 1.0)
    plane = geom.Plane((0, 0, 0), (0, 0, 1))
    with pytest.raises(ValueError, match="thickness"):
        sim.Repulsion(plane, 1.0, 0.0)
    with pytest.raises(ValueError, match="stiffness"):
        sim.Repulsion(plane, 0.0, 1.0)
    with pytest.raises(ValueError, match="radius"):
        sim.ParticleContacts(0.0, 1.0)
