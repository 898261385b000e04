"""sim robustness (issue 16 items 7 and 8, issue 14 item 1): non-finite steps are
reported and change nothing, returned states are read-only, particles end outside
the union of overlapping colliders."""

import numpy as np
import pytest

import geom
import sim

G = 9.81


def _snapshot(state):
    return state.x.copy(), state.v.copy(), state.mass.copy(), state.t


def _unchanged(state, snapshot):
    x, v, mass, t = snapshot
    return (np.array_equal(state.x, x) and np.array_equal(state.v, v)
            and np.array_equal(state.mass, mass) and state.t == t)


class _Poison:
    """A force that is NaN (or inf) on chosen particles."""

    def __init__(self, rows, value=np.nan):
        self.rows, self.value = rows, value

    def force(self, x, v, t):
        out = np.zeros_like(x)
        out[self.rows] = self.value
        return out

    def jacobians(self, x, v, t):
        return None, None


# ---- issue 16 item 7: non-finite steps -------------------------------------------------


@pytest.mark.parametrize("method", sim.METHODS[:3] + ("simplified_backward_euler",))
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_nonfinite_force_names_force_and_particles(method, value):
    state = sim.State(np.arange(30.0).reshape(10, 3))
    system = sim.SecondOrder([sim.Gravity((0, -G, 0)), _Poison([2, 7], value)])
    before = _snapshot(state)
    with pytest.raises(ValueError, match=r"_Poison.*non-finite.*\[2, 7\]"):
        sim.step(system, state, 0.01, method)
    assert _unchanged(state, before)


def test_nonfinite_particle_list_is_bounded():
    state = sim.State(np.zeros((100, 3)))
    system = sim.SecondOrder([_Poison(np.arange(5, 100))])
    with pytest.raises(ValueError, match=r"\[5, 6, 7, 8, 9, 10, 11, 12, 13, 14, \.\.\. "
                                         r"\(95 in all\)\]"):
        sim.step(system, state, 0.01)


@pytest.mark.parametrize("method", ["forward_euler", "backward_euler",
                                    "simplified_backward_euler"])
def test_nonfinite_velocity_field(method):
    def field(x, t):
        out = -x.copy()
        out[3] = np.nan
        return out

    state = sim.State(np.ones((5, 3)))
    before = _snapshot(state)
    with pytest.raises(ValueError, match=r"velocity.*non-finite.*\[3\]"):
        sim.step(sim.FirstOrder(field), state, 0.1, method)
    assert _unchanged(state, before)


def test_nonfinite_jacobian_is_reported():
    def jacobian(x, t):
        blocks = -np.broadcast_to(np.eye(3), (x.shape[0], 3, 3)).copy()
        blocks[1, 0, 0] = np.inf
        return blocks

    state = sim.State(np.ones((4, 3)))
    with pytest.raises(ValueError, match=r"jacobian.*non-finite.*\[1\]"):
        sim.step(sim.FirstOrder(lambda x, t: -x, jacobian), state, 0.1, "backward_euler")


@pytest.mark.parametrize("method", sim.METHODS)
def test_huge_dt_overflow_is_reported(method):
    # Every force is finite, but dt = 1e300 makes x ~ dt * v (or dt^2 g) overflow.
    x = np.array([[0.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    v = np.array([[0.0, 1e10, 0.0], [0.0, 1e10, 0.0], [0.0, 0.0, 0.0]])
    state = sim.State(x, v, mass=[1.0, 1.0, np.inf])  # the pinned particle stays finite
    system = sim.SecondOrder([sim.Gravity((0, -G, 0)), sim.Springs([[0, 1]], 1.0, 1.0)])
    before = _snapshot(state)
    with pytest.raises(ValueError, match=r"particles \[0, 1\].*Gravity") as info:
        sim.step(system, state, 1e300, method)
    assert "dt=1e+300" in str(info.value)
    assert _unchanged(state, before)


def test_huge_dt_first_order():
    state = sim.State(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    system = sim.FirstOrder(lambda x, t: 1e10 * x + 1.0)
    with pytest.raises(ValueError, match=r"particles \[0\] .*velocity inf"):  # 1 ends at 1e300
        sim.step(system, state, 1e300, "forward_euler")


def test_time_overflow_is_reported():
    state = sim.State(np.zeros((1, 3)), t=1e308)
    with pytest.raises(ValueError, match="dt"):
        sim.step(sim.SecondOrder([sim.Gravity((0, -G, 0))]), state, 1e308)


def test_nonfinite_after_collisions_is_reported():
    class Broken(geom.Sphere):
        """A sphere whose crossings put particles at NaN (a broken shape)."""

        def _intersect_segments(self, starts, ends):
            hits = super()._intersect_segments(starts, ends)
            return hits._replace(point=np.where(hits.hit[:, None], np.nan, hits.point))

    state = sim.State([[0.0, 2.0, 0.0], [5.0, 5.0, 5.0]], v=[[0.0, -10.0, 0.0], [0, 0, 0]])
    collider = sim.Collider(Broken((0, 0, 0), 1.0))
    before = _snapshot(state)
    with pytest.raises(ValueError, match="finite"):  # in the response or after it
        sim.step(sim.SecondOrder([]), state, 0.2, colliders=[collider])
    assert _unchanged(state, before)


def test_finite_steps_still_work():
    state = sim.State([[0.0, 1.0, 0.0]])
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    for method in sim.METHODS:
        new = sim.step(system, state, 0.1, method)
        assert np.all(np.isfinite(new.x)) and np.all(np.isfinite(new.v))


# ---- issue 14 item 1: read-only states -------------------------------------------------


def test_step_returns_read_only_states():
    x = np.random.default_rng(1).random((20, 3)) + [0, 1, 0]
    state = sim.State(x)
    floor = sim.Collider(geom.Plane((0, 0, 0), (0, 1, 0)))
    system = sim.SecondOrder([sim.Gravity((0, -G, 0)), sim.Drag(0.1)])
    for method in sim.METHODS:
        for colliders in ((), (floor,)):
            new = sim.step(system, state, 0.05, method, colliders)
            for array in (new.x, new.v, new.mass):
                assert not array.flags.writeable
                with pytest.raises(ValueError, match="read-only"):
                    array[0] = 1.0
            with pytest.raises(ValueError, match="read-only"):
                new.x += 1.0


def test_first_order_states_read_only():
    new = sim.step(sim.FirstOrder(lambda x, t: -x), sim.State(np.ones((3, 2))), 0.1,
                   "forward_euler")
    assert not new.x.flags.writeable and not new.v.flags.writeable


def test_constructor_copies_the_callers_arrays():
    x = np.zeros((3, 3))
    v = np.ones((3, 3))
    mass = np.array([1.0, 2.0, 3.0])
    state = sim.State(x, v, mass)
    x[:] = 7.0
    v[:] = 7.0
    mass[:] = 7.0
    assert np.all(state.x == 0) and np.all(state.v == 1)
    assert state.mass.tolist() == [1.0, 2.0, 3.0]
    assert x.flags.writeable  # the caller's arrays stay theirs
    assert not state.x.flags.writeable


def test_moving_particles_by_hand_means_a_new_state():
    floor = sim.Collider(geom.Box((0, -1, 0), (5, 1, 5)))
    system = sim.SecondOrder([sim.Gravity((0, -G, 0))])
    state = sim.step(system, sim.State([[0.0, 0.5, 0.0]]), 0.01, colliders=[floor])
    with pytest.raises(ValueError):
        state.x[0, 1] = -0.5  # would fool the "already checked" cache
    # a new State is checked again: the particle put inside is pushed out
    moved = sim.State(state.x - [0, 1.0, 0], state.v, state.mass, state.t)
    after = sim.step(system, moved, 0.01, colliders=[floor])
    assert not floor.shape.contains(after.x).any()


def test_copy_is_read_only_and_independent():
    state = sim.step(sim.SecondOrder([]), sim.State(np.ones((2, 3))), 0.1)
    copy = state.copy()
    assert not copy.x.flags.writeable
    assert not np.shares_memory(copy.x, state.x)


# ---- issue 16 item 8: overlapping colliders --------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SYSTEM = sim.SecondOrder([sim.Gravity((0, -G, 0))])


def _inside_any(colliders, x):
    return np.any([c.shape.contains(x) for c in colliders], axis=0)


def test_particle_in_the_overlap_of_two_boxes_ends_outside_both():
    # the reproducer: pushed out of one box into the other, it used to stay there
    a = sim.Collider(geom.Box((0, 0, 0), (1.0, 1.0, 1.0)))
    b = sim.Collider(geom.Box((1.5, 0, 0), (1.0, 1.0, 1.0)))
    x = np.array([[0.9, 0.0, 0.0], [0.6, 0.1, 0.2], [1.0, 0.95, -0.9]])
    state = sim.State(x)
    assert _inside_any((a, b), x).all()
    new = sim.step(SYSTEM, state, 1e-3, colliders=[a, b])
    assert not _inside_any((a, b), new.x).any()
    # out of a (least penetrated, exit at x = 1) and on along +x out of b (x = 2.5)
    assert new.x[0, 0] >= 2.5


def test_placement_outside_one_collider_inside_another():
    # an oblique path crosses the box's top at x = 0.2; the margin puts it at y = 1.05,
    # inside a small block beside the path (x in [0.19, 0.3]) that the path never meets;
    # friction stops it there
    box = sim.Collider(geom.Box((0, 0, 0), (1.0, 1.0, 1.0)), margin=0.05, friction=10.0)
    block = sim.Collider(geom.Box((0.245, 1.05, 0), (0.055, 0.03, 0.5)))
    state = sim.State([[0.0, 1.2, 0.0]], v=[[4.0, -4.0, 0.0]])
    assert not _inside_any((box, block), state.x).any()
    new = sim.step(sim.SecondOrder([]), state, 0.1, colliders=[box, block])
    assert not _inside_any((box, block), new.x).any()
    assert new.x[0, 1] >= 1.05


def test_union_without_a_reachable_outside_is_an_error():
    below = sim.Collider(geom.Plane((0, 0, 0), (0, 1, 0)))
    above = sim.Collider(geom.Plane((0, -1, 0), (0, -1, 0)))
    state = sim.State([[0.0, -0.5, 0.0], [0.0, 5.0, 0.0]])
    before = _snapshot(state)
    with pytest.raises(ValueError, match=r"particles \[0\] stay inside.*colliders \["):
        sim.step(SYSTEM, state, 1e-3, colliders=[below, above])
    assert _unchanged(state, before)


def test_pinned_particles_are_never_pushed():
    a = sim.Collider(geom.Box((0, 0, 0), (1.0, 1.0, 1.0)))
    b = sim.Collider(geom.Sphere((1.0, 0, 0), 0.8))
    state = sim.State([[0.9, 0.0, 0.0], [0.8, 0.1, 0.0]], mass=[np.inf, 1.0])
    new = sim.step(SYSTEM, state, 1e-3, colliders=[a, b])
    assert np.array_equal(new.x[0], [0.9, 0.0, 0.0])
    assert not _inside_any((a, b), new.x[1:]).any()


_coordinate = st.floats(-1.5, 1.5, allow_nan=False)
_size = st.floats(0.1, 1.0, allow_nan=False)


@st.composite
def _primitive(draw):
    kind = draw(st.sampled_from(["box", "sphere", "capsule", "cylinder", "rotated box"]))
    center = np.array([draw(_coordinate) for _ in range(3)])
    if kind == "sphere":
        return geom.Sphere(center, draw(_size))
    if kind in ("box", "rotated box"):
        rotation = None
        if kind == "rotated box":
            q, r = np.linalg.qr(np.array(draw(st.lists(_coordinate, min_size=9, max_size=9)))
                                .reshape(3, 3) + np.eye(3) * 2)
            q = q * np.sign(np.diag(r))
            rotation = q if np.linalg.det(q) > 0 else -q
        return geom.Box(center, [draw(_size) for _ in range(3)], rotation=rotation)
    offset = np.array([draw(_coordinate) for _ in range(3)]) * 0.5
    if not np.any(offset):
        offset[0] = 0.3
    cls = geom.Capsule if kind == "capsule" else geom.Cylinder
    return cls(center - offset, center + offset, draw(_size))


@settings(max_examples=60)
@given(shapes=st.lists(_primitive(), min_size=2, max_size=5),
       floor=st.one_of(st.none(), st.tuples(_coordinate, _coordinate, _coordinate)),
       margin=st.sampled_from([0.0, 0.01]),
       seed=st.integers(0, 2**32 - 1),
       restitution=st.sampled_from([0.0, 0.5]))
def test_random_overlapping_primitives_never_end_inside(shapes, floor, margin, seed,
                                                        restitution):
    if floor is not None and any(floor):  # one half-space too: the union stays escapable
        shapes = [*shapes, geom.Plane((0.0, -1.0, 0.0), floor)]
    colliders = [sim.Collider(s, restitution=restitution, friction=0.3, margin=margin)
                 for s in shapes]
    rng = np.random.default_rng(seed)
    n = 200
    # particles anywhere: many start inside one or several colliders
    x = rng.uniform(-2.5, 2.5, size=(n, 3))
    v = rng.normal(scale=3.0, size=(n, 3))
    state = sim.State(x, v)
    for _ in range(3):
        state = sim.step(SYSTEM, state, 0.02, colliders=colliders)
        assert not _inside_any(colliders, state.x).any()


@pytest.mark.parametrize("coupled", [False, True])
def test_singular_implicit_system_is_reported(coupled):
    # dt = 0.5 and dv/dx = 2 I (or coupled): I - dt dv/dx is singular
    def jacobian(x, t):
        blocks = np.broadcast_to(2.0 * np.eye(2), (x.shape[0], 2, 2))
        if not coupled:
            return blocks.copy()
        size = x.size  # I - dt J = all ones, rank 1 (sparse LU path)
        return 2.0 * (np.eye(size) - np.ones((size, size)))

    state = sim.State(np.ones((3, 2)))
    before = _snapshot(state)
    system = sim.FirstOrder(lambda x, t: 2.0 * x, jacobian)
    with pytest.raises(ValueError, match=r"particles \[0, 1, 2\].*singular"):
        sim.step(system, state, 0.5, "simplified_backward_euler")
    assert _unchanged(state, before)
