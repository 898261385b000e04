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
