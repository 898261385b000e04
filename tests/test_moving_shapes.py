"""sim colliders that move: analytic shapes (posed primitives) under a rigid ``motion``."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
import sim

G = 9.81


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_about(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def run_never_inside(shape, motion, x, v, dt, steps, system=None, **kwargs):
    """Step and check after every step: no particle inside the collider at ``t + dt``
    (``shape.posed(*motion(t))``, the collider's own definition)."""
    collider = sim.Collider(shape, motion=motion, **kwargs)
    system = system or sim.SecondOrder([])
    state = sim.State(x, v=v)
    for _ in range(steps):
        state = sim.step(system, state, dt, colliders=[collider])
        assert not shape.posed(*motion(state.t)).contains(state.x).any()
        assert np.isfinite(state.x).all() and np.isfinite(state.v).all()
    return state


@settings(max_examples=8)
@given(omega=st.floats(0.2, 3.0), seed=st.integers(0, 2**16),
       restitution=st.floats(0, 1), friction=st.floats(0, 2))
def test_never_inside_a_rotating_box(omega, seed, restitution, friction):
    rng = np.random.default_rng(seed)
    half = np.array([1.5, 0.2, 0.5])
    box = geom.Box((0, 0, 0), half)  # a paddle: its tip moves up to 1.5 * omega per step

    def motion(t):
        return rotation_z(omega * t), np.zeros(3)

    x = rng.uniform(-2, 2, size=(150, 3))
    x = x[~box.contains(x)]
    state = run_never_inside(box, motion, x, rng.normal(size=x.shape), 1.0, 6,
                             restitution=restitution, friction=friction)
    # a second oracle: the box in its own frame at the final time
    local = state.x @ rotation_z(omega * state.t)
    assert not np.all(np.abs(local) < half * (1 - 1e-9), axis=1).any()


@settings(max_examples=8)
@given(speed=st.floats(0.5, 4.0), seed=st.integers(0, 2**16), margin=st.floats(0, 0.05),
       spin=st.floats(0, 2))
def test_never_inside_a_fast_moving_sphere(speed, seed, margin, spin):
    # particles are points; "diameters" of 0.05: the sphere moves 10-80 of them per step
    rng = np.random.default_rng(seed)
    sphere = geom.Sphere((0, 0, 0), 1.0)

    def motion(t):
        return rotation_about((1, 2, 3), spin * t), np.array([speed * t - 4.0, 0.0, 0.0])

    x = rng.uniform([-3, -1.2, -1.2], [3, 1.2, 1.2], size=(300, 3))
    x = x[~sphere.posed(*motion(0.0)).contains(x)]
    state = run_never_inside(sphere, motion, x, np.zeros_like(x), 1.0, 8, margin=margin)
    centre = np.array([speed * state.t - 4.0, 0.0, 0.0])
    assert np.all(np.linalg.norm(state.x - centre, axis=1) >= 1.0 - 1e-12)


SHAPES = {
    "plane": geom.Plane((0, -0.5, 0), (0, 1, 0)),
    "capsule": geom.Capsule((-1, 0, 0), (1, 0, 0), 0.3),
    "cylinder": geom.Cylinder((-1, 0, 0), (1, 0, 0), 0.4),
    "posed box": geom.Box((0.2, 0, 0), (1, 0.3, 0.5)).posed(rotation_z(0.3), (0, 0.1, 0)),
}


@pytest.mark.parametrize("name", list(SHAPES))
@settings(max_examples=5)
@given(omega=st.floats(0.3, 2.5), speed=st.floats(0, 2), seed=st.integers(0, 2**16),
       restitution=st.floats(0, 1))
def test_never_inside_other_moving_shapes(name, omega, speed, seed, restitution):
    rng = np.random.default_rng(seed)
    shape = SHAPES[name]

    def motion(t):
        return rotation_about((0.3, 0.2, 1.0), omega * t), np.array([0.0, speed * t, 0.0])

    x = rng.uniform(-1.8, 1.8, size=(200, 3))
    x = x[~shape.posed(*motion(0.0)).contains(x)]
    run_never_inside(shape, motion, x, 0.5 * rng.normal(size=x.shape), 0.5, 6,
                     system=sim.SecondOrder([sim.Gravity((0, -G, 0))]),
                     restitution=restitution, friction=0.4)


def platform_run(friction, u, steps=20, dt=0.01):
    box = geom.Box((0, 0, 0), (2.0, 0.5, 2.0))  # top face at y = 0.5

    def motion(t):
        return np.eye(3), np.array([u * t, -0.5, 0.0])  # top at y = 0

    collider = sim.Collider(box, friction=friction, motion=motion)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    start = np.array([[0.1, 1e-12, 0.2]])
    v0 = [[u, 0.0, 0.0]] if friction >= 1 else [[0.0, 0.0, 0.0]]
    state = sim.State(start, v=v0)
    history = []
    for _ in range(steps):
        state = sim.step(system, state, dt, colliders=[collider])
        history.append((state.t, state.x[0].copy(), state.v[0].copy()))
    return start[0], history


@pytest.mark.parametrize("friction", [1.0, 2.5])
@pytest.mark.parametrize("u", [0.3, -2.0])
def test_particle_rides_a_moving_platform_with_friction(friction, u):
    start, history = platform_run(friction, u)
    for t, x, v in history:
        assert abs(x[0] - (start[0] + u * t)) <= 1e-12
        assert abs(x[2] - start[2]) <= 1e-12
        assert 0 <= x[1] <= 1e-9  # on the top face, outside
        assert abs(v[0] - u) <= 1e-12


@pytest.mark.parametrize("u", [0.3, -2.0])
def test_frictionless_particle_stays_still_on_a_moving_platform(u):
    start, history = platform_run(0.0, u)
    for _, x, v in history:
        assert abs(x[0] - start[0]) <= 1e-12 and abs(x[2] - start[2]) <= 1e-12
        assert 0 <= x[1] <= 1e-9
        assert abs(v[0]) <= 1e-12


@pytest.mark.parametrize("kind", ["box", "plane"])
@settings(max_examples=15)
@given(u=st.floats(-1.0, 2.0), w=st.floats(1.2, 5.0), e=st.floats(0, 1),
       gap=st.floats(0.05, 0.9))
def test_moving_wall_rebound_closed_form(kind, u, w, e, gap):
    # the wall's face x = 0.5 + u t moves at u; the particle approaches at -w (w > |u|)
    wall = geom.Box((0, 0, 0), (0.5, 2.0, 2.0)) if kind == "box" else \
        geom.Plane((0.5, 0, 0), (1, 0, 0))
    dt = 1.0

    def motion(t):
        return np.eye(3), np.array([u * t, 0.0, 0.0])

    collider = sim.Collider(wall, restitution=e, motion=motion)
    # the particle meets the wall during the first step: 0.5 + gap - w tau = 0.5 + u tau
    x = np.array([[0.5 + gap * (u + w) * dt, 0.1, -0.2]])
    state = sim.step(sim.SecondOrder([]), sim.State(x, v=[[-w, 0.0, 0.0]]), dt,
                     colliders=[collider])
    expected = u + e * (u + w)
    assert state.v[0, 0] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert state.v[0, 1] == 0 and state.v[0, 2] == 0
    # position: at the contact time tau = gap, then at the rebound speed for the rest
    assert state.x[0, 0] >= 0.5 + u * dt
    assert state.x[0, 0] == pytest.approx(0.5 + u * gap * dt + expected * (1 - gap) * dt,
                                          rel=1e-9, abs=1e-9)


@settings(max_examples=15)
@given(u=st.floats(0.5, 20.0), e=st.floats(0, 1), d=st.floats(0.05, 0.9))
def test_sphere_hits_a_particle_at_rest_closed_form(u, e, d):
    # a sphere of radius 1 moving at u along x meets a particle at rest head on at
    # tau = d (in steps): afterwards the particle moves at u (1 + e), from the contact on
    dt = 1.0
    sphere = geom.Sphere((0, 0, 0), 1.0)

    def motion(t):
        return np.eye(3), np.array([u * t - 1.0 - u * d * dt, 0.0, 0.0])

    collider = sim.Collider(sphere, restitution=e, motion=motion)
    state = sim.step(sim.SecondOrder([]), sim.State(np.zeros((1, 3))), dt, colliders=[collider])
    assert state.v[0, 0] == pytest.approx(u * (1 + e), rel=1e-9)
    assert state.v[0, 1] == 0 and state.v[0, 2] == 0
    # the sphere's front is at u (1 - d) dt after the step; the particle went on from it
    front = u * (1 - d) * dt
    assert state.x[0, 0] == pytest.approx(front + e * u * (1 - d) * dt, rel=1e-9, abs=1e-9)
    assert state.x[0, 0] >= front


def bad_motions():
    reflection = np.diag([1.0, 1.0, -1.0])
    sheared = np.eye(3) + 1e-6 * np.eye(3)[[1, 0, 2]]
    return {
        "vertices": lambda t: np.zeros((8, 3)),
        "nan translation": lambda t: (np.eye(3), np.array([0.0, np.nan, 0.0])),
        "inf rotation": lambda t: (np.full((3, 3), np.inf), np.zeros(3)),
        "reflection": lambda t: (reflection, np.zeros(3)),
        "not orthonormal": lambda t: (sheared, np.zeros(3)),
        "rotation shape": lambda t: (np.eye(2), np.zeros(3)),
        "translation shape": lambda t: (np.eye(3), np.zeros(2)),
        "three items": lambda t: (np.eye(3), np.zeros(3), 1.0),
        "bad only later": lambda t: (np.eye(3), np.zeros(3)) if t < 0.05 else None,
    }


@pytest.mark.parametrize("shape", [geom.Sphere((0, 0, 0), 1.0), geom.Box((0, 0, 0), (1, 1, 1)),
                                   geom.Plane((0, 0, 0), (0, 1, 0))], ids=repr)
@pytest.mark.parametrize("name", list(bad_motions()))
def test_bad_motion_raises_and_leaves_the_state(shape, name):
    collider = sim.Collider(shape, motion=bad_motions()[name])
    x = np.array([[2.0, 3.0, 0.0], [0.0, 3.0, 0.0]])
    v = np.array([[-1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    state = sim.State(x, v=v)
    before = (state.x.copy(), state.v.copy(), state.t)
    with pytest.raises(ValueError, match="motion"):
        sim.step(sim.SecondOrder([sim.Gravity((0, -G, 0))]), state, 0.1, colliders=[collider])
    assert np.array_equal(state.x, before[0]) and np.array_equal(state.v, before[1])
    assert state.t == before[2]


def test_moving_sphere_and_static_floor_squeeze():
    # a sphere comes down onto particles on a static floor and rolls on: none left inside
    rng = np.random.default_rng(3)
    sphere = geom.Sphere((0, 0, 0), 1.0)
    floor = geom.Plane((0, 0, 0), (0, 1, 0))

    def motion(t):
        return rotation_z(-t), np.array([t, max(3.0 - t, 1.2), 0.0])

    colliders = [sim.Collider(floor, friction=0.5),
                 sim.Collider(sphere, restitution=0.3, friction=0.5, motion=motion)]
    x = rng.uniform([-1.5, 0.0, -1.0], [2.5, 0.6, 1.0], size=(300, 3))
    x = x[~sphere.posed(*motion(0.0)).contains(x) & ~floor.contains(x)]
    state = sim.State(x)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    for _ in range(10):
        state = sim.step(system, state, 0.5, colliders=colliders)
        assert not sphere.posed(*motion(state.t)).contains(state.x).any()
        assert not floor.contains(state.x).any()


@settings(max_examples=5)
@given(seed=st.integers(0, 2**16), omega=st.floats(0.5, 3.0))
def test_moving_mesh_moving_box_and_static_floor(seed, omega):
    # three colliders, two of them moving and overlapping the floor: nobody left inside any
    import trimesh

    rng = np.random.default_rng(seed)
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.6)
    mesh = geom.TriangleMesh(np.array(ball.vertices), np.array(ball.faces))
    box = geom.Box((0, 0, 0), (1.2, 0.15, 0.3))
    floor = geom.Plane((0, 0, 0), (0, 1, 0))

    def mesh_motion(t):
        return np.eye(3), np.array([np.sin(omega * t), 0.5, 0.0])

    def box_motion(t):
        return rotation_about((0, 1, 0), omega * t), np.array([0.0, 0.1, 0.0])

    colliders = [sim.Collider(floor, friction=0.3),
                 sim.Collider(mesh, restitution=0.5, motion=mesh_motion),
                 sim.Collider(box, friction=1.0, motion=box_motion)]

    def solids(t):
        vertices = np.asarray(mesh.vertices) + mesh_motion(t)[1]
        return [floor, geom.TriangleMesh(vertices, mesh.faces), box.posed(*box_motion(t))]

    x = rng.uniform([-1.5, 0.0, -1.0], [1.5, 1.2, 1.0], size=(300, 3))
    for solid in solids(0.0):
        x = x[~solid.contains(x)]
    state = sim.State(x)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    for _ in range(8):
        state = sim.step(system, state, 0.1, colliders=colliders)
        for solid in solids(state.t):
            assert not solid.contains(state.x).any()


def test_moving_heightfield():
    # a terrain rising through resting particles lifts them: none ends below its surface
    heights = np.add.outer(np.sin(np.linspace(0, 3, 9)), np.cos(np.linspace(0, 2, 9))) * 0.2
    field = geom.Heightfield(heights, spacing=(0.5, 0.5), origin=(-2.0, -1.0, -2.0))

    def motion(t):
        return np.eye(3), np.array([0.0, 0.8 * t, 0.0])

    rng = np.random.default_rng(1)
    x = rng.uniform([-1.9, -0.6, -1.9], [1.9, 0.4, 1.9], size=(200, 3))
    x = x[~field.contains(x)]
    state = run_never_inside(field, motion, x, np.zeros_like(x), 0.25, 8, friction=0.5)
    assert np.all(state.x[:, 1] > -1.0)
