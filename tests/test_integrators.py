"""sim.step: the four integrators against closed forms."""

import numpy as np
import pytest
import scipy.sparse as sparse

import sim

ALL = ("forward_euler", "symplectic_euler", "backward_euler", "simplified_backward_euler")
BACKWARD = ("backward_euler", "simplified_backward_euler")


class LinearSpring:
    """F = -k x (a spring to the origin per coordinate): a test-only linear force."""

    def __init__(self, k):
        self.k = k

    def force(self, x, v, t):
        return -self.k * x

    def jacobians(self, x, v, t):
        return -self.k * sparse.identity(x.size, format="csr"), None


def oscillator_energy(state, k):
    return 0.5 * np.sum(state.mass[:, None] * state.v**2) + 0.5 * k * np.sum(state.x**2)


# ---- harmonic oscillator -------------------------------------------------------------


@pytest.mark.parametrize("a", [0.1, 0.5, 1.0, 1.9, 3.0])
@pytest.mark.parametrize("method", ["forward_euler", *BACKWARD])
def test_oscillator_energy_factor(method, a):
    # x'' = -omega^2 x; in the coordinates (omega x, v) forward Euler is a rotation
    # times sqrt(1 + a^2) and backward Euler one divided by it, a = omega dt.
    mass, k = 2.0, 8.0
    omega = np.sqrt(k / mass)
    dt = a / omega
    system = sim.SecondOrder([LinearSpring(k)])
    rng = np.random.default_rng(1)
    state = sim.State(rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), mass=mass)
    factor = 1 + a * a if method == "forward_euler" else 1 / (1 + a * a)
    for _ in range(20):
        new = sim.step(system, state, dt, method)
        ratio = oscillator_energy(new, k) / oscillator_energy(state, k)
        assert ratio == pytest.approx(factor, rel=1e-13)
        state = new
    assert state.t == pytest.approx(20 * dt)


@pytest.mark.parametrize("a", [0.1, 1.0, 1.5, 1.99])
def test_symplectic_euler_modified_energy(a):
    # v1 = v - h w^2 x, x1 = x + h v1 conserves Q = v^2 + w^2 x^2 - h w^2 x v
    # (the map has determinant 1 and trace 2 - a^2, so it is stable for a < 2).
    k, mass = 3.0, 1.0
    omega = np.sqrt(k / mass)
    h = a / omega
    system = sim.SecondOrder([LinearSpring(k)])
    state = sim.State([[0.3, -1.0]], [[0.8, 0.25]], mass=mass)

    def quadratic(s):
        x, v = s.x[0], s.v[0]
        return v * v + omega**2 * x * x - h * omega**2 * x * v

    q0 = quadratic(state)
    largest = np.zeros(2)
    for _ in range(2000):
        state = sim.step(system, state, h, "symplectic_euler")
        np.testing.assert_allclose(quadratic(state), q0, rtol=1e-11, atol=1e-13)
        largest = np.maximum(largest, np.abs(state.x[0]))
    # bounded: Q >= w^2 x^2 (1 - a^2/4) for the positive definite form Q
    assert np.all(largest <= np.sqrt(q0 / (omega**2 * (1 - a * a / 4))) * (1 + 1e-9))


def test_symplectic_euler_unstable_beyond_two():
    system = sim.SecondOrder([LinearSpring(1.0)])
    state = sim.State([[1.0]], mass=1.0)
    for _ in range(200):
        state = sim.step(system, state, 2.1, "symplectic_euler")
    assert np.abs(state.x).max() > 1e10


# ---- first order: the rotating field ---------------------------------------------------


def rotation(x, t):
    return np.stack([-x[:, 1], x[:, 0]], axis=1)


def rotation_blocks(x, t):
    return np.broadcast_to(np.array([[0.0, -1.0], [1.0, 0.0]]), (x.shape[0], 2, 2)).copy()


def rotation_dense(x, t):
    return sparse.block_diag([[[0.0, -1.0], [1.0, 0.0]]] * x.shape[0]).toarray()


def rotation_sparse(x, t):
    return sparse.block_diag([[[0.0, -1.0], [1.0, 0.0]]] * x.shape[0], format="csc")


@pytest.mark.parametrize("jacobian", [rotation_blocks, rotation_dense, rotation_sparse, None])
@pytest.mark.parametrize("method", ["forward_euler", *BACKWARD])
@pytest.mark.parametrize("dt", [0.05, 0.7, 2.0])
def test_rotating_field_radius(method, jacobian, dt):
    system = sim.FirstOrder(rotation, jacobian)
    rng = np.random.default_rng(2)
    state = sim.State(rng.normal(size=(7, 2)) * 3)
    factor = np.sqrt(1 + dt * dt)
    if method != "forward_euler":
        factor = 1 / factor
    tolerance = 1e-13 if jacobian is not None else 1e-9  # central differences of a linear field
    for _ in range(5):
        new = sim.step(system, state, dt, method)
        ratio = np.linalg.norm(new.x, axis=1) / np.linalg.norm(state.x, axis=1)
        np.testing.assert_allclose(ratio, factor, rtol=tolerance)
        np.testing.assert_allclose(new.v, (new.x - state.x) / dt)
        state = new


def test_linear_system_takes_one_newton_step():
    system = sim.FirstOrder(rotation, rotation_blocks)
    new = sim.step(system, sim.State([[1.0, 2.0]]), 0.5, "backward_euler")
    assert new.iterations == 1 and new.residuals.shape == (1,)
    assert new.residuals[0] < 1e-14
    simple = sim.step(system, sim.State([[1.0, 2.0]]), 0.5, "simplified_backward_euler")
    assert simple.iterations == 0 and simple.residuals.shape == (0,)


# ---- first order: x' = -x^2 ----------------------------------------------------------------


def quadratic_decay(x, t):
    return -x * x


def quadratic_decay_jacobian(x, t):
    return (-2 * x)[:, :, None]


@pytest.mark.parametrize("jacobian", [quadratic_decay_jacobian, None])
def test_quadratic_decay_one_newton_step(jacobian):
    h = 0.4
    x0 = np.array([0.0, 0.1, 1.0, 2.5, 10.0])
    system = sim.FirstOrder(quadratic_decay, jacobian)
    new = sim.step(system, sim.State(x0[:, None]), h, "simplified_backward_euler")
    expected = x0 * (1 + h * x0) / (1 + 2 * h * x0)
    np.testing.assert_allclose(new.x[:, 0], expected, rtol=1e-13 if jacobian else 1e-9)


def test_quadratic_decay_full_backward_euler_and_quadratic_convergence():
    h, x0 = 1.0, np.array([3.0])
    system = sim.FirstOrder(quadratic_decay, quadratic_decay_jacobian)
    new = sim.step(system, sim.State(x0[:, None]), h, "backward_euler")
    exact = (-1 + np.sqrt(1 + 4 * h * x0)) / (2 * h)  # root of x - x0 + h x^2 = 0
    np.testing.assert_allclose(new.x[:, 0], exact, rtol=1e-15)
    residuals = new.residuals
    assert new.iterations == residuals.size and 3 <= new.iterations <= 8
    # Quadratic convergence: r_{k+1} / r_k^2 -> g'' / (2 g'^2) = h / (1 + 2 h x*)^2.
    limit = h / (1 + 2 * h * exact[0]) ** 2
    big = residuals[residuals > 1e-7]
    ratios = big[1:] / big[:-1] ** 2
    assert ratios.size >= 2
    np.testing.assert_allclose(ratios[-1], limit, rtol=0.2)
    assert np.all(ratios < 3 * limit)


def test_iteration_cap_is_respected():
    system = sim.FirstOrder(quadratic_decay, quadratic_decay_jacobian)
    new = sim.step(system, sim.State([[30.0]]), 1.0, "backward_euler", max_iterations=2)
    assert new.iterations == 2 and new.residuals.shape == (2,)


# ---- second order: projectile, chain, Newton ------------------------------------------------


@pytest.mark.parametrize("method", ["symplectic_euler", "forward_euler"])
def test_projectile_exact(method):
    # Dyadic numbers, so every operation is exact and equality can be asserted.
    h = 1.0 / 16
    g = np.array([0.0, -8.0, 2.0])
    x0 = np.array([[1.0, 100.0, -3.0], [0.5, 0.0, 0.25]])
    v0 = np.array([[2.0, 4.0, 0.0], [-1.0, 0.5, 8.0]])
    system = sim.SecondOrder([sim.Gravity(g)])
    state = sim.State(x0, v0, mass=[1.0, 3.0])
    shift = 1 if method == "symplectic_euler" else -1
    for n in range(1, 65):
        state = sim.step(system, state, h, method)
        expected = x0 + n * h * v0 + g * h * h * n * (n + shift) / 2
        assert np.array_equal(state.x, expected)
        assert np.array_equal(state.v, v0 + n * h * g)


def chain(n_free, k, mass, spacing=1.0):
    count = n_free + 2
    x = np.zeros((count, 3))
    x[:, 0] = spacing * np.arange(count)
    masses = np.full(count, mass)
    masses[[0, -1]] = np.inf
    pairs = np.stack([np.arange(count - 1), np.arange(1, count)], axis=1)
    return x, masses, sim.Springs(pairs, k, spacing)


def test_chain_eigenfrequencies():
    n_free, k, mass = 9, 50.0, 2.0
    x, masses, springs = chain(n_free, k, mass)
    stiffness, _ = springs.jacobians(x, np.zeros_like(x), 0.0)
    # Longitudinal (x) degrees of freedom of the free particles.
    dofs = 3 * np.arange(1, n_free + 1)
    matrix = -stiffness.toarray()[np.ix_(dofs, dofs)] / mass
    omega = np.sqrt(np.sort(np.linalg.eigvalsh(matrix)))
    j = np.arange(1, n_free + 1)
    expected = 2 * np.sqrt(k / mass) * np.sin(j * np.pi / (2 * (n_free + 1)))
    np.testing.assert_allclose(omega, expected, rtol=1e-12)


@pytest.mark.parametrize("mode", [1, 4, 7])
def test_chain_measured_frequency(mode):
    # Run the chain in one longitudinal mode and measure its frequency from the
    # run: a discrete cosine s_n obeys s_{n+1} + s_{n-1} = 2 cos(w~ h) s_n, and for
    # symplectic Euler cos(w~ h) = 1 - (w h)^2 / 2 (trace of its map).
    n_free, k, mass, h = 7, 30.0, 1.5, 0.01
    x, masses, springs = chain(n_free, k, mass)
    shape = np.sin(mode * np.pi * np.arange(n_free + 2) / (n_free + 1))
    x[:, 0] += 1e-3 * shape
    state = sim.State(x, mass=masses)
    system = sim.SecondOrder([springs])
    rest = chain(n_free, k, mass)[0][:, 0]
    signal = []
    for _ in range(400):
        state = sim.step(system, state, h, "symplectic_euler")
        signal.append((state.x[:, 0] - rest) @ shape)
        assert np.all(state.x[[0, -1]] == x[[0, -1]])
    s = np.array(signal)
    cosine = np.dot(s[2:] + s[:-2], s[1:-1]) / (2 * np.dot(s[1:-1], s[1:-1]))
    omega = np.sqrt(2 * (1 - cosine)) / h
    expected = 2 * np.sqrt(k / mass) * np.sin(mode * np.pi / (2 * (n_free + 1)))
    np.testing.assert_allclose(omega, expected, rtol=1e-9)
    # And the FFT peak of a longer run lies in the right bin.
    spectrum = np.abs(np.fft.rfft(s * np.hanning(s.size)))
    frequencies = np.fft.rfftfreq(s.size, h) * 2 * np.pi
    assert abs(frequencies[np.argmax(spectrum)] - expected) <= 2 * np.pi / (s.size * h)


def test_nonlinear_springs_newton_converges():
    # A stretched 2-D spring net under gravity, large step: Newton converges and the
    # returned state solves the implicit equations.
    rng = np.random.default_rng(3)
    x = rng.normal(size=(12, 3))
    pairs = np.array([(i, j) for i in range(12) for j in range(i + 1, 12) if (i + j) % 3 == 0])
    springs = sim.Springs(pairs, 40.0, 0.5, damping=0.3)
    system = sim.SecondOrder([springs, sim.Gravity((0, -9.8, 0)), sim.Drag(0.1)])
    mass = np.ones(12)
    mass[0] = np.inf
    state = sim.State(x, rng.normal(size=(12, 3)), mass=mass)
    dt = 0.05
    new = sim.step(system, state, dt, "backward_euler")
    assert 2 <= new.iterations < 10
    force = system.force(new.x, new.v, new.t, mass)
    residual = (new.v - state.v) - dt * force / mass[:, None]
    assert np.abs(residual[1:]).max() < 1e-10
    np.testing.assert_allclose(new.x[1:], state.x[1:] + dt * new.v[1:], rtol=1e-14, atol=1e-14)
    assert np.all(new.x[0] == x[0]) and np.all(new.v[0] == 0)
    r = new.residuals
    assert np.all(r[1:] < r[:-1])


# ---- contract: pinning, no mutation, bad input -------------------------------------------------


@pytest.mark.parametrize("method", ALL)
def test_pinned_never_move_and_input_untouched(method):
    rng = np.random.default_rng(4)
    x, v = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    mass = np.array([1.0, np.inf, 2.0, 1.0, np.inf, 3.0])
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]])
    system = sim.SecondOrder([sim.Gravity((0, -9.8, 0)), sim.Springs(pairs, 100.0, 0.3, 0.5)])
    state = sim.State(x, v, mass=mass)
    copies = (state.x.copy(), state.v.copy(), state.mass.copy(), state.t)
    new = sim.step(system, state, 0.01, method)
    assert np.array_equal(new.x[[1, 4]], x[[1, 4]])
    assert np.all(new.v[[1, 4]] == 0)
    assert not np.array_equal(new.x[[0, 2, 3, 5]], x[[0, 2, 3, 5]])
    assert np.array_equal(state.x, copies[0]) and np.array_equal(state.v, copies[1])
    assert np.array_equal(state.mass, copies[2]) and state.t == copies[3]
    if method != "backward_euler":
        assert new.iterations == 0 and new.residuals.size == 0


def test_first_order_pinned():
    system = sim.FirstOrder(rotation, rotation_blocks)
    state = sim.State([[1.0, 0.0], [0.0, 1.0]], mass=[np.inf, 1.0])
    for method in ("forward_euler", *BACKWARD):
        new = sim.step(system, state, 0.3, method)
        assert np.array_equal(new.x[0], [1.0, 0.0])
        assert not np.array_equal(new.x[1], [0.0, 1.0])


def test_bad_input():
    gravity = sim.SecondOrder([sim.Gravity((0, -1, 0))])
    state = sim.State(np.zeros((3, 3)))
    for dt in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="dt"):
            sim.step(gravity, state, dt)
    with pytest.raises(ValueError, match="method"):
        sim.step(gravity, state, 0.1, "runge_kutta")
    with pytest.raises(ValueError, match="symplectic_euler"):
        sim.step(sim.FirstOrder(rotation), sim.State(np.zeros((2, 2))), 0.1, "symplectic_euler")
    with pytest.raises(ValueError, match="system"):
        sim.step(object(), state, 0.1)
    with pytest.raises(ValueError, match="state"):
        sim.step(gravity, np.zeros((3, 3)), 0.1)
    with pytest.raises(ValueError, match="v must have the shape"):
        sim.State(np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="x"):
        sim.State(np.zeros(3))
    with pytest.raises(ValueError, match="x"):
        sim.State([[0, np.nan, 0]])
    with pytest.raises(ValueError, match="mass"):
        sim.State(np.zeros((3, 3)), mass=[1.0, 2.0])
    with pytest.raises(ValueError, match="mass"):
        sim.State(np.zeros((3, 3)), mass=0.0)
    with pytest.raises(ValueError, match="mass"):
        sim.State(np.zeros((3, 3)), mass=np.nan)
    with pytest.raises(ValueError, match="t"):
        sim.State(np.zeros((3, 3)), t=np.nan)
    with pytest.raises(ValueError, match="velocity"):
        sim.step(sim.FirstOrder(lambda x, t: x[:, :1]), sim.State(np.zeros((2, 2))), 0.1,
                 "forward_euler")
    with pytest.raises(ValueError, match="jacobian"):
        sim.step(sim.FirstOrder(rotation, lambda x, t: np.zeros((3, 3))),
                 sim.State(np.zeros((2, 2))), 0.1, "backward_euler")
    with pytest.raises(ValueError, match="velocity"):
        sim.FirstOrder("not a function")
    with pytest.raises(ValueError, match="forces"):
        sim.SecondOrder([object()])
    with pytest.raises(ValueError, match="g"):
        sim.step(gravity, sim.State(np.zeros((3, 2))), 0.1)
    with pytest.raises(ValueError, match="colliders"):
        sim.step(gravity, state, 0.1, colliders=[object()])
    with pytest.raises(ValueError, match="tolerance"):
        sim.step(gravity, state, 0.1, "backward_euler", tolerance=0)


def test_empty_state():
    system = sim.SecondOrder([sim.Gravity((0, -1, 0))])
    for method in ALL:
        new = sim.step(system, sim.State(np.zeros((0, 3))), 0.1, method)
        assert new.x.shape == (0, 3) and new.t == pytest.approx(0.1)
