"""sim colliders that move: rigid kinematic and deforming triangle meshes."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
import sim

G = 9.81


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def box_mesh(extents):
    box = trimesh.creation.box(extents=extents)
    return geom.TriangleMesh(np.array(box.vertices), np.array(box.faces))


def sphere_mesh(subdivisions=2):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return geom.TriangleMesh(np.array(sphere.vertices), np.array(sphere.faces))


def cloud(rng, n, half):
    return rng.uniform(-half, half, size=(n, 3))


def inside_after(mesh, motion, t, x):
    """An independent check: a mesh freshly built at the collider's pose at ``t``."""
    value = motion(t)
    if isinstance(value, tuple):
        rotation, translation = value
        vertices = np.asarray(mesh.vertices) @ np.asarray(rotation).T + translation
    else:
        vertices = value
    return geom.TriangleMesh(vertices, mesh.faces).contains(x)


def run_never_inside(mesh, motion, x, v, dt, steps, system=None, **kwargs):
    collider = sim.Collider(mesh, motion=motion, **kwargs)
    system = system or sim.SecondOrder([])
    state = sim.State(x, v=v)
    for _ in range(steps):
        state = sim.step(system, state, dt, colliders=[collider])
        assert not inside_after(mesh, motion, state.t, state.x).any()
        assert np.isfinite(state.x).all() and np.isfinite(state.v).all()
    return state


@settings(max_examples=8)
@given(omega=st.floats(0.2, 3.0), seed=st.integers(0, 2**16),
       restitution=st.floats(0, 1), friction=st.floats(0, 2))
def test_never_inside_a_rotating_box(omega, seed, restitution, friction):
    rng = np.random.default_rng(seed)
    mesh = box_mesh([3.0, 0.4, 1.0])  # a paddle: its tip moves up to 1.5 * omega per step

    def motion(t):
        return rotation_z(omega * t), np.zeros(3)

    x = cloud(rng, 150, 2.0)
    outside = ~mesh.contains(x)
    x = x[outside]
    half = np.array([1.5, 0.2, 0.5])
    state = run_never_inside(mesh, motion, x, rng.normal(size=x.shape), 1.0, 6,
                             restitution=restitution, friction=friction)
    # a second oracle: the box in its own frame at the final time
    local = state.x @ rotation_z(omega * state.t)
    assert not np.all(np.abs(local) < half * (1 - 1e-9), axis=1).any()


@settings(max_examples=8)
@given(speed=st.floats(0.5, 4.0), seed=st.integers(0, 2**16), margin=st.floats(0, 0.05))
def test_never_inside_a_fast_moving_sphere(speed, seed, margin):
    # particles are points; "diameters" of 0.05: the sphere moves 10-80 of them per step
    rng = np.random.default_rng(seed)
    mesh = sphere_mesh()

    def motion(t):
        return np.eye(3), np.array([speed * t - 4.0, 0.0, 0.0])

    x = rng.uniform([-3, -1.2, -1.2], [3, 1.2, 1.2], size=(300, 3))
    x = x[~inside_after(mesh, motion, 0.0, x)]
    run_never_inside(mesh, motion, x, np.zeros_like(x), 1.0, 8, margin=margin)


@settings(max_examples=8)
@given(rate=st.floats(0.3, 3.0), seed=st.integers(0, 2**16), restitution=st.floats(0, 1))
def test_never_inside_a_breathing_sphere(rate, seed, restitution):
    rng = np.random.default_rng(seed)
    mesh = sphere_mesh()
    base = np.asarray(mesh.vertices)

    def motion(t):
        return base * (1.0 + 0.3 * np.sin(rate * t))

    x = cloud(rng, 300, 1.6)
    x = x[~inside_after(mesh, motion, 0.0, x)]
    run_never_inside(mesh, motion, x, 0.1 * rng.normal(size=x.shape), 0.7, 8,
                     restitution=restitution)


def platform_run(friction, u, steps=20, dt=0.01):
    mesh = box_mesh([4.0, 1.0, 4.0])  # top face at y = 0.5

    def motion(t):
        return np.eye(3), np.array([u * t, -0.5, 0.0])  # top at y = 0

    collider = sim.Collider(mesh, friction=friction, motion=motion)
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


@settings(max_examples=20)
@given(u=st.floats(-1.0, 2.0), w=st.floats(1.2, 5.0), e=st.floats(0, 1),
       gap=st.floats(0.05, 0.9))
def test_moving_wall_rebound_closed_form(u, w, e, gap):
    # the wall's face x = 0.5 + u t moves at u; the particle approaches at -w (w > |u|)
    mesh = box_mesh([1.0, 4.0, 4.0])
    dt = 1.0

    def motion(t):
        return np.eye(3), np.array([u * t, 0.0, 0.0])

    collider = sim.Collider(mesh, restitution=e, motion=motion)
    # the particle meets the wall during the first step: 0.5 + gap - w tau = 0.5 + u tau
    x = np.array([[0.5 + gap * (u + w) * dt, 0.1, -0.2]])
    state = sim.step(sim.SecondOrder([]), sim.State(x, v=[[-w, 0.0, 0.0]]), dt,
                     colliders=[collider])
    expected = u + e * (u + w)
    assert state.v[0, 0] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert state.v[0, 1] == 0 and state.v[0, 2] == 0
    # position: at the contact time tau = gap, then at the rebound speed for the rest
    wall = 0.5 + u * dt
    assert state.x[0, 0] >= wall
    assert state.x[0, 0] == pytest.approx(0.5 + u * gap * dt + expected * (1 - gap) * dt,
                                          rel=1e-9, abs=1e-9)


def bad_motions(mesh):
    n = np.asarray(mesh.vertices).shape[0]
    reflection = np.diag([1.0, 1.0, -1.0])
    sheared = np.eye(3) + 1e-6 * np.eye(3)[[1, 0, 2]]
    return {
        "wrong vertex count": lambda t: np.zeros((n + 1, 3)),
        "wrong width": lambda t: np.zeros((n, 2)),
        "nan vertices": lambda t: np.full((n, 3), np.nan),
        "nan translation": lambda t: (np.eye(3), np.array([0.0, np.nan, 0.0])),
        "inf rotation": lambda t: (np.full((3, 3), np.inf), np.zeros(3)),
        "reflection": lambda t: (reflection, np.zeros(3)),
        "not orthonormal": lambda t: (sheared, np.zeros(3)),
        "rotation shape": lambda t: (np.eye(2), np.zeros(3)),
        "translation shape": lambda t: (np.eye(3), np.zeros(2)),
        "three items": lambda t: (np.eye(3), np.zeros(3), 1.0),
        "bad only later": lambda t: np.asarray(mesh.vertices) if t < 0.05 else np.zeros((3, 3)),
    }


@pytest.mark.parametrize("name", list(bad_motions(box_mesh([1.0, 1.0, 1.0]))))
def test_bad_motion_raises_and_leaves_the_state(name):
    mesh = box_mesh([1.0, 1.0, 1.0])
    collider = sim.Collider(mesh, motion=bad_motions(mesh)[name])
    x = np.array([[2.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    v = np.array([[-1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    state = sim.State(x, v=v)
    before = (state.x.copy(), state.v.copy(), state.t)
    with pytest.raises(ValueError, match="motion"):
        sim.step(sim.SecondOrder([sim.Gravity((0, -G, 0))]), state, 0.1, colliders=[collider])
    assert np.array_equal(state.x, before[0]) and np.array_equal(state.v, before[1])
    assert state.t == before[2]


def test_motion_argument_checks():
    with pytest.raises(ValueError, match="motion"):
        sim.Collider(box_mesh([1.0, 1.0, 1.0]), motion=3.0)
    # a moving analytic shape needs a rigid pose (tests/test_moving_shapes.py)
    sphere = sim.Collider(geom.Sphere((0, 0, 0), 1.0), motion=lambda t: np.zeros((3, 3)))
    with pytest.raises(ValueError, match="motion"):
        sim.step(sim.SecondOrder([]), sim.State(np.ones((1, 3))), 0.1, colliders=[sphere])


def test_static_collider_has_no_motion():
    collider = sim.Collider(box_mesh([1.0, 1.0, 1.0]))
    assert collider.motion is None and "motion" not in repr(collider)


@settings(max_examples=6)
@given(speed=st.floats(0.2, 2.0), seed=st.integers(0, 2**16))
def test_moving_sphere_squeezing_particles_against_a_static_floor(speed, seed):
    # the sphere comes down to 0.2 above a floor at y = 0 and goes on
    # sideways: particles on the floor are pushed by it, never left inside it or the floor
    rng = np.random.default_rng(seed)
    mesh = sphere_mesh()

    def motion(t):
        return np.eye(3), np.array([speed * t, max(3.0 - speed * t, 1.2), 0.0])

    floor = geom.Plane((0, 0, 0), (0, 1, 0))
    colliders = [sim.Collider(floor, friction=0.5),
                 sim.Collider(mesh, restitution=0.3, friction=0.5, motion=motion)]
    x = rng.uniform([-1.5, 0.0, -1.0], [2.5, 0.6, 1.0], size=(200, 3))
    x = x[~inside_after(mesh, motion, 0.0, x) & ~floor.contains(x)]
    mass = np.ones(x.shape[0])
    mass[0] = np.inf  # pinned: never moved, even where the sphere passes
    state = sim.State(x, mass=mass)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    for _ in range(10):
        state = sim.step(system, state, 0.5, colliders=colliders)
        free = ~state.pinned
        assert not (inside_after(mesh, motion, state.t, state.x) & free).any()
        assert not (floor.contains(state.x) & free).any()
    assert np.array_equal(state.x[0], x[0])


@settings(max_examples=10)
@given(seed=st.integers(0, 2**16), scale=st.floats(0.01, 0.5))
def test_first_contacts_equal_mesh_ccd(seed, scale):
    # sim's broad phase (box prefilter, its own swept tree) gives geom.mesh_ccd's answers
    from sim.moving import _SweptFaces, first_contacts, overlapping

    rng = np.random.default_rng(seed)
    mesh = sphere_mesh()
    v0 = np.asarray(mesh.vertices)
    v1 = v0 * (1.0 + scale * rng.normal()) + scale * rng.normal(size=3)
    faces = np.asarray(mesh.faces)
    starts = rng.uniform(-1.6, 1.6, size=(400, 3))
    ends = starts + scale * 3 * rng.normal(size=starts.shape)
    ends[:20] = starts[:20]  # zero-length paths
    swept = _SweptFaces(faces)
    swept.refit(v0, v1)
    for rest in (False, True):
        a = v1 if rest else v0
        hit, t, face = geom.mesh_ccd(a, v1, faces, starts, ends)
        near = overlapping(starts, ends, np.minimum(a.min(0), v1.min(0)),
                           np.maximum(a.max(0), v1.max(0)))
        rows, t2, face2 = first_contacts(swept, a, v1, starts[near], ends[near], at_rest=rest)
        assert np.array_equal(near[rows], np.flatnonzero(hit))
        assert np.array_equal(t2, t[hit]) and np.array_equal(face2, face[hit])


def test_overlapping_is_the_box_test():
    rng = np.random.default_rng(0)
    starts = rng.integers(-3, 4, size=(2000, 3)).astype(float)
    ends = rng.integers(-3, 4, size=(2000, 3)).astype(float)
    lower, upper = np.array([-1.0, 0.0, -2.0]), np.array([1.0, 0.0, 2.0])
    expected = np.all((np.minimum(starts, ends) <= upper) & (np.maximum(starts, ends) >= lower),
                      axis=1)
    from sim.moving import overlapping

    assert np.array_equal(overlapping(starts, ends, lower, upper), np.flatnonzero(expected))


@pytest.mark.parametrize("factor", [1.3, 0.5, -0.7, 1e-30])
def test_orientation_shortcut_is_the_meshs_own(factor):
    # the orientation used for a deforming mesh's contacts is geom's for the new vertices
    # (also when the motion turns the mesh inside out or flattens it)
    from sim.moving import _orientation, pose_at

    mesh = sphere_mesh()
    base = np.asarray(mesh.vertices)
    collider = sim.Collider(mesh, motion=lambda t: base * (1 + (factor - 1) * t))
    got = _orientation(collider, pose_at(collider, 0.0), pose_at(collider, 1.0))
    fresh = geom.TriangleMesh(base * factor, mesh.faces)
    assert np.array_equal(got, fresh.face_orientation)
    assert collider._one_piece


def test_two_piece_mesh_uses_the_meshs_orientation():
    from sim.moving import _one_closed_piece

    one = sphere_mesh()
    v = np.asarray(one.vertices)
    f = np.asarray(one.faces)
    two = geom.TriangleMesh(np.vstack([v, v * 0.5]), np.vstack([f, f + v.shape[0]]))
    assert _one_closed_piece(one) and not _one_closed_piece(two)
    assert not _one_closed_piece(geom.TriangleMesh(v, f[1:]))  # open
