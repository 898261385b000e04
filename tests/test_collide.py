"""sim colliders: bounces, Coulomb friction, and never ending a step inside."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
import sim

G = 9.81


def rotation_from(vector):
    """A rotation matrix whose columns are an orthonormal frame with column 1 = vector."""
    up = np.asarray(vector, float) / np.linalg.norm(vector)
    helper = np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 0, 1.0])
    first = np.cross(up, helper)
    first /= np.linalg.norm(first)
    return np.stack([first, up, np.cross(first, up)], axis=1)


@pytest.mark.parametrize("restitution", [0.3, 0.6, 0.9])
def test_ball_rebounds_to_h_e_squared(restitution):
    height, dt = 2.0, 5e-4
    floor = sim.Collider(geom.Plane((0, 0, 0), (0, 1, 0)), restitution=restitution)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    state = sim.State([[0.3, height, -0.2]])
    bounced, peak = False, 0.0
    for _ in range(int(3.0 / dt)):
        previous = state
        state = sim.step(system, state, dt, colliders=[floor])
        assert state.x[0, 1] > 0
        if state.v[0, 1] > 0 and previous.v[0, 1] < 0:
            if bounced:
                break  # second bounce
            bounced = True
        if bounced:
            peak = max(peak, state.x[0, 1])
            if state.v[0, 1] < 0 and previous.v[0, 1] >= 0:
                break
    assert bounced
    # The impact speed is right to O(g dt), so the height to O(sqrt(g H) dt / H).
    tolerance = 4 * np.sqrt(2 * G * height) * dt / height
    assert peak == pytest.approx(height * restitution**2, rel=tolerance)
    np.testing.assert_allclose(state.x[0, [0, 2]], [0.3, -0.2])  # no sideways drift


@pytest.mark.parametrize("normal", [(0, 1, 0), (0.3, 1.0, -0.5)])
@pytest.mark.parametrize("friction", [0.2, 0.5])
def test_coulomb_sliding_stops_after_v0_squared_over_2_mu_g(normal, friction):
    frame = rotation_from(normal)
    up, along = frame[:, 1], frame[:, 0]
    origin = np.array([0.5, -1.0, 2.0])
    plane = sim.Collider(geom.Plane(origin, up), friction=friction)
    system = sim.SecondOrder([sim.Gravity(-G * up)])  # gravity straight into the plane
    v0, dt = 3.0, 2e-3
    state = sim.State([origin], [v0 * along])
    for _ in range(int(2 * v0 / (friction * G) / dt)):
        state = sim.step(system, state, dt, colliders=[plane])
        assert not plane.shape.contains(state.x)[0]
    travelled = (state.x[0] - origin) @ along
    expected = v0**2 / (2 * friction * G)
    assert travelled == pytest.approx(expected, abs=2 * v0 * dt)
    assert np.linalg.norm(state.v[0]) < 1e-12  # at rest
    assert abs((state.x[0] - origin) @ up) < 1e-12  # on the surface
    assert abs(plane.shape.signed_distance(state.x)[0]) < 1e-12


@pytest.mark.parametrize("angle, friction", [(20, 0.5), (35, 0.3), (40, 0.0)])
def test_incline_sticks_or_slides_as_coulomb_says(angle, friction):
    theta = np.radians(angle)
    up = np.array([-np.sin(theta), np.cos(theta), 0.0])
    downhill = np.array([-np.cos(theta), -np.sin(theta), 0.0])
    plane = sim.Collider(geom.Plane((0, 0, 0), up), friction=friction)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    state = sim.State(np.zeros((1, 3)))
    dt, steps = 1e-3, 1000
    for _ in range(steps):
        state = sim.step(system, state, dt, colliders=[plane])
    acceleration = max(G * (np.sin(theta) - friction * np.cos(theta)), 0.0)
    time = steps * dt
    travelled = state.x[0] @ downhill
    assert travelled == pytest.approx(0.5 * acceleration * time**2, abs=acceleration * time * dt
                                      + 1e-12)
    assert state.v[0] @ downhill == pytest.approx(acceleration * time, abs=2 * G * dt)


def test_start_inside_is_pushed_out_and_margin():
    sphere = geom.Sphere((0, 0, 0), 1.0)
    collider = sim.Collider(sphere, margin=0.05)
    system = sim.SecondOrder([sim.Gravity((0, 0, 0))])
    rng = np.random.default_rng(20)
    direction = rng.normal(size=(50, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = direction * rng.uniform(0.1, 0.99, (50, 1))
    state = sim.State(x, -direction)  # moving inwards
    new = sim.step(system, state, 1e-3, colliders=[collider])
    distance = sphere.signed_distance(new.x)
    assert np.all(distance > 0)
    np.testing.assert_allclose(distance, 0.05, atol=1e-12)
    # Pushed out along the normal: same direction from the centre.
    np.testing.assert_allclose(new.x / np.linalg.norm(new.x, axis=1)[:, None], direction,
                               atol=1e-12)
    assert np.all(np.sum(new.v * direction, axis=1) >= -1e-12)  # no inward velocity left


def test_margin_after_a_hit_and_no_mutation():
    plane = geom.Plane((0, 0, 0), (0, 0, 1))
    collider = sim.Collider(plane, restitution=0.0, margin=0.01)
    system = sim.SecondOrder([sim.Gravity((0, 0, -G))])
    x = np.array([[0.0, 0.0, 0.05], [1.0, 1.0, 3.0]])
    v = np.array([[0.0, 0.0, -10.0], [0.0, 0.0, 0.0]])
    state = sim.State(x, v)
    new = sim.step(system, state, 0.01, colliders=[collider])
    assert new.x[0, 2] == pytest.approx(0.01, abs=1e-12)  # put at the margin, e = 0: stays
    assert new.v[0, 2] == 0
    assert new.x[1, 2] == pytest.approx(3.0 - G * 1e-4)
    assert np.array_equal(state.x, x) and np.array_equal(state.v, v)


def test_margin_zero_nudges_off_the_surface():
    # A surface point can round to inside; the stepper nudges it out so contains is False.
    sphere = geom.Sphere((0.1, 0.2, 0.3), 0.7)
    collider = sim.Collider(sphere)
    system = sim.SecondOrder([sim.Gravity((0, 0, 0))])
    rng = np.random.default_rng(21)
    target = rng.normal(size=(2000, 3))
    target = sphere.center + 0.7 * target / np.linalg.norm(target, axis=1)[:, None]
    start = sphere.center + 3 * (target - sphere.center)
    state = sim.State(start, (target - start) * 2.0)  # reaches the sphere at dt = 1/3
    new = sim.step(system, state, 1.0, colliders=[collider])
    assert not sphere.contains(new.x).any()
    assert np.all(sphere.signed_distance(new.x) < 1e-9)  # still (nearly) on the surface


SHAPES = st.sampled_from(["sphere", "box", "cylinder", "capsule"])


def make_shape(kind, rng):
    center = rng.uniform(-0.5, 0.5, 3)
    if kind == "sphere":
        return geom.Sphere(center, rng.uniform(0.3, 1.0))
    if kind == "box":
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        return geom.Box(center, rng.uniform(0.2, 1.0, 3), rotation=q * np.sign(np.linalg.det(q)))
    axis = rng.normal(size=3)
    axis *= rng.uniform(0.3, 0.8) / np.linalg.norm(axis)
    shape = geom.Cylinder if kind == "cylinder" else geom.Capsule
    return shape(center - axis, center + axis, rng.uniform(0.2, 0.6))


@settings(max_examples=25, deadline=None)
@given(kind=SHAPES, seed=st.integers(0, 2**32 - 1), dt=st.floats(0.02, 0.4),
       restitution=st.floats(0, 1), friction=st.floats(0, 2), verify=st.booleans(),
       method=st.sampled_from(["symplectic_euler", "forward_euler", "backward_euler"]))
def test_rain_never_ends_a_step_inside(kind, seed, dt, restitution, friction, verify, method):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    floor = geom.Plane((0, -1.5, 0), (0, 1, 0))
    colliders = [sim.Collider(shape, restitution, friction, verify=verify),
                 sim.Collider(floor, restitution, friction, verify=verify)]
    x = rng.uniform(-1.2, 1.2, (400, 3))
    x[:, 1] += 2.5
    v = rng.normal(size=(400, 3)) * 3
    system = sim.SecondOrder([sim.Gravity((0.3, -G, 0.1))])
    state = sim.State(x, v)
    for _ in range(12):
        state = sim.step(system, state, dt, method, colliders=colliders)
        for c in colliders:
            assert not c.shape.contains(state.x).any()
        assert np.all(np.isfinite(state.x)) and np.all(np.isfinite(state.v))


def test_particles_starting_on_the_surface_and_sliding_on_a_box():
    box = geom.Box((0, 0, 0), (1, 0.5, 1))
    collider = sim.Collider(box, friction=0.1)
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    rng = np.random.default_rng(22)
    x = np.column_stack([rng.uniform(-1, 1, 300), np.full(300, 0.5), rng.uniform(-1, 1, 300)])
    state = sim.State(x, np.column_stack([rng.normal(size=300), np.zeros(300),
                                          rng.normal(size=300)]))
    for _ in range(100):
        state = sim.step(system, state, 0.01, colliders=[collider])
        assert not box.contains(state.x).any()
    on_top = np.abs(state.x[:, 0]) < 0.99
    on_top &= np.abs(state.x[:, 2]) < 0.99
    np.testing.assert_allclose(state.x[on_top, 1], 0.5, atol=1e-12)


def test_first_order_with_avoid_streams_around():
    sphere = geom.Sphere((0, 0, 0), 1.0)

    def wind(x, t):
        return np.broadcast_to([1.0, 0.0, 0.0], x.shape).copy()

    field = sim.avoid(wind, sphere, 0.2)
    # On the surface facing the wind the inward component is gone entirely.
    front = np.array([[-1.0, 0.0, 0.0], [-0.6, 0.8, 0.0]])
    assert np.all(np.sum(field(front, 0) * sphere.normal(front), axis=1) >= -1e-15)
    assert np.array_equal(field(np.array([[-5.0, 0, 0]]), 0), [[1.0, 0, 0]])  # far: unchanged
    rng = np.random.default_rng(23)
    x = np.column_stack([np.full(200, -3.0), rng.uniform(-1.2, 1.2, (200, 2))])
    state = sim.State(x)
    system = sim.FirstOrder(field)
    collider = sim.Collider(sphere)
    for _ in range(300):
        state = sim.step(system, state, 0.02, "forward_euler", colliders=[collider])
        assert not sphere.contains(state.x).any()
    # Everything away from the stagnation line (where the wind meets the sphere head-on
    # and avoid() leaves no tangential velocity) got past the obstacle.
    offset = np.linalg.norm(x[:, 1:], axis=1)
    assert np.all(state.x[offset > 0.3, 0] > 1.0)
    assert np.mean(state.x[:, 0] > 1.0) > 0.9
    implicit = sim.step(system, state, 0.02, "backward_euler", colliders=[collider])
    assert not sphere.contains(implicit.x).any()


def test_collider_bad_input():
    plane = geom.Plane((0, 0, 0), (0, 1, 0))
    with pytest.raises(ValueError, match="shape"):
        sim.Collider("plane")
    with pytest.raises(ValueError, match="restitution"):
        sim.Collider(plane, restitution=1.5)
    with pytest.raises(ValueError, match="friction"):
        sim.Collider(plane, friction=-0.1)
    with pytest.raises(ValueError, match="margin"):
        sim.Collider(plane, margin=np.nan)
    with pytest.raises(ValueError, match="thickness"):
        sim.avoid(lambda x, t: x, plane, 0.0)
    with pytest.raises(ValueError, match="colliders need 3-D"):
        sim.step(sim.SecondOrder([sim.Gravity((0, -1))]), sim.State(np.zeros((2, 2))), 0.1,
                 colliders=[sim.Collider(plane)])


@pytest.mark.parametrize("name", ["torus.STL", "featuretype.STL", "fandisk.obj",
                                  "unit_sphere.STL"])
def test_rain_on_meshes_never_ends_a_step_inside(name, fixtures_dir):
    loaded = geom.TriangleMesh.load(fixtures_dir / name)
    vertices = np.asarray(loaded.vertices)
    lower, upper = vertices.min(axis=0), vertices.max(axis=0)
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    vertices = ((vertices - (lower + upper) / 2) * (2.0 / (upper - lower).max())) @ q.T
    mesh = geom.TriangleMesh(vertices, np.asarray(loaded.faces))
    assert mesh.is_closed
    x = rng.uniform(-1.1, 1.1, (500, 3))
    x[:, 1] += 2.5
    state = sim.State(x, rng.normal(size=(500, 3)))
    system = sim.SecondOrder([sim.Gravity((0.0, -G, 0.0))])
    touched = 0
    for verify, friction in ((False, 0.3), (True, 0.0)):
        collider = sim.Collider(mesh, restitution=0.5, friction=friction, verify=verify)
        for _ in range(8):
            free = sim.step(system, state, 0.15)
            state = sim.step(system, state, 0.15, colliders=[collider])
            assert not mesh.contains(state.x).any()
            touched += int(np.sum(np.any(free.x != state.x, axis=1)))
    assert touched > 50  # the mesh was really in the way


def test_rain_on_a_heightfield_never_ends_a_step_inside(fixtures_dir):
    field = geom.Heightfield.from_image(fixtures_dir / "terrain.png", spacing=4.0 / 128,
                                        height_scale=1.0)
    rng = np.random.default_rng(24)
    x = np.column_stack([rng.uniform(0.1, 3.9, 200), rng.uniform(1.2, 2.5, 200),
                         rng.uniform(0.1, 3.9, 200)])
    state = sim.State(x, rng.normal(size=(200, 3)))
    system = sim.SecondOrder([sim.Gravity((0.5, -G, -0.3))])
    collider = sim.Collider(field, restitution=0.4, friction=0.5, verify=False)
    for _ in range(8):
        state = sim.step(system, state, 0.1, colliders=[collider])
        assert not field.contains(state.x).any()
    over = ~np.isnan(field.height(state.x[:, 0], state.x[:, 2]))
    assert over.sum() > 50  # many stayed over the footprint, resting on the surface
    np.testing.assert_array_less(field.height(state.x[over, 0], state.x[over, 2]) - 1e-9,
                                 state.x[over, 1])


def test_implicit_collider_verifies_by_default():
    # |x|^2 - 1 is not a distance: distance_is_exact is False, so verify is on.
    blob = geom.Implicit(lambda p: np.sum(p * p, axis=1) - 1.0,
                         bounds=(np.full(3, -1.0), np.full(3, 1.0)))
    collider = sim.Collider(blob, restitution=0.3, friction=0.2)
    assert collider.verify
    assert not sim.Collider(geom.Sphere((0, 0, 0), 1.0)).verify
    rng = np.random.default_rng(25)
    x = rng.uniform(-1.2, 1.2, (200, 3))
    x[:, 1] += 2.0
    state = sim.State(x)
    system = sim.SecondOrder([sim.Gravity((0.0, -G, 0.0))])
    for _ in range(8):
        state = sim.step(system, state, 0.1, colliders=[collider])
        assert not blob.contains(state.x).any()
