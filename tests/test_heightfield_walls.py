"""Heightfield walls (issue 16, item 1): the heightfield is a closed solid.

The solid is the region strictly below the top over the open footprint; its surface is the
top plus four vertical walls along the footprint's border, reaching from the rim down
without end. Oracles written here, independently of the kernels: a NumPy brute force over
the top triangles and the walls (each wall cut into semi-infinite rectangles and
triangles under the rim segments), exact rationals (``fractions.Fraction``) for inside
tests and wall crossings, and closed forms for planar fields.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sim
from geom.heightfield import Heightfield
from geom.testing.oracles import heightfield_contains_exact

HALF = np.sqrt(0.5)
# wall w: (axis fixed by its plane, 0 for x or 2 for z; which end: 0 first, 1 last; normal)
WALLS = {0: (0, 0, (-1.0, 0.0, 0.0)), 1: (0, 1, (1.0, 0.0, 0.0)),
         2: (2, 0, (0.0, 0.0, -1.0)), 3: (2, 1, (0.0, 0.0, 1.0))}


# ---------------------------------------------------------------------------------------
# oracles


def closest_on_triangles(points, a, b, c):
    """Closest points of the triangles ``a, b, c (m, 3)`` to ``points (n, 3)``: ``(n, m, 3)``.

    Ericson, "Real-Time Collision Detection" (2005), section 5.1.5: the Voronoi regions of
    the vertices, edges and face, vectorized over every (point, triangle) pair.
    """
    p = points[:, None, :]
    a, b, c = a[None], b[None], c[None]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    bp = p - b
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    cp = p - c
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        face = a + ab * (vb * denom)[..., None] + ac * (vc * denom)[..., None]
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    out = face
    # regions from the last tested to the first, so the earlier (vertex) tests win
    bc_region = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    out = np.where(bc_region[..., None], b + t_bc[..., None] * (c - b), out)
    ac_region = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    out = np.where(ac_region[..., None], a + t_ac[..., None] * ac, out)
    ab_region = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    out = np.where(ab_region[..., None], a + t_ab[..., None] * ab, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], np.broadcast_to(c, out.shape), out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], np.broadcast_to(b, out.shape), out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], np.broadcast_to(a, out.shape), out)
    return out


def top_triangles(field):
    """The top's triangles ``(m, 3, 3)`` from the documented split of each cell."""
    xs, zs, ys = field.xs, field.zs, field.ys
    tris = []
    for i in range(len(xs) - 1):
        for k in range(len(zs) - 1):
            v = lambda a, b: (xs[a], ys[a, b], zs[b])  # noqa: E731
            tris.append([v(i, k), v(i + 1, k + 1), v(i + 1, k)])
            tris.append([v(i, k), v(i, k + 1), v(i + 1, k + 1)])
    return np.array(tris)


def wall_profile(field, wall):
    """``(plane, along, rim)`` of a wall: its plane's coordinate, the grid coordinates along
    it and the rim heights over them."""
    axis, end, _ = WALLS[wall]
    if axis == 0:
        return field.xs[-end], field.zs, field.ys[-end, :]
    return field.zs[-end], field.xs, field.ys[:, -end]


def to_world(plane, y, b, axis):
    """Points ``(plane, y, b)`` of a wall's frame in world coordinates."""
    a = np.broadcast_to(plane, np.shape(y))
    return np.stack([a, y, b], -1) if axis == 0 else np.stack([b, y, a], -1)


def brute_closest(field, points):
    """``(distance (n,), point (n, 3))`` to the nearest point of the top or a wall."""
    tris = top_triangles(field)
    q = closest_on_triangles(points, tris[:, 0], tris[:, 1], tris[:, 2])
    candidates = [q]
    for wall in range(4):
        axis = WALLS[wall][0]
        plane, along, rim = wall_profile(field, wall)
        a_b = points[:, 2] if axis == 0 else points[:, 0]
        for k in range(len(along) - 1):
            b0, b1, y0, y1 = along[k], along[k + 1], rim[k], rim[k + 1]
            low = min(y0, y1)
            # the semi-infinite rectangle below both rim heights
            rect = to_world(plane, np.minimum(points[:, 1], low), np.clip(a_b, b0, b1), axis)
            candidates.append(rect[:, None, :])
            if y0 != y1:  # the triangle between that level and the rim segment
                corner = (b0, y1) if y0 > y1 else (b1, y0)
                tri = np.array([to_world(plane, y, b, axis) for b, y in
                                ((b0, y0), (b1, y1), corner)])
                candidates.append(closest_on_triangles(points, tri[None, 0], tri[None, 1],
                                                       tri[None, 2]))
    q = np.concatenate(candidates, axis=1)
    d = np.linalg.norm(q - points[:, None, :], axis=2)
    best = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return d[rows, best], q[rows, best]


def exact_rim(along, rim, b):
    """Rim height over ``b`` (a Fraction in ``[along[0], along[-1]]``), exact."""
    k = max(j for j in range(len(along) - 1) if Fraction(along[j]) <= b)
    b0, b1 = Fraction(along[k]), Fraction(along[k + 1])
    return Fraction(rim[k]) + (b - b0) / (b1 - b0) * (Fraction(rim[k + 1]) - Fraction(rim[k]))


def exact_wall_crossing(field, wall, s, e):
    """Exact crossing of ``s -> e`` with the plane of ``wall`` (s, e strictly on opposite
    sides): ``(t, c_y, c_b, where)`` with ``where`` 'below', 'rim', 'above' or 'off'."""
    axis = WALLS[wall][0]
    plane, along, rim = wall_profile(field, wall)
    s = [Fraction(float(v)) for v in s]
    e = [Fraction(float(v)) for v in e]
    other = 2 - axis
    t = (Fraction(plane) - s[axis]) / (e[axis] - s[axis])
    cy = s[1] + t * (e[1] - s[1])
    cb = s[other] + t * (e[other] - s[other])
    if not Fraction(along[0]) <= cb <= Fraction(along[-1]):
        return t, cy, cb, "off"
    r = exact_rim(along, rim, cb)
    return t, cy, cb, "below" if cy < r else ("rim" if cy == r else "above")


# ---------------------------------------------------------------------------------------
# strategies


@st.composite
def fields(draw):
    nx = draw(st.integers(2, 6))
    nz = draw(st.integers(2, 6))
    # small integers make flat stretches, equal rim heights and exact ties
    integer = draw(st.booleans())
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    heights = (rng.integers(-2, 3, size=(nx, nz)).astype(float) if integer
               else rng.normal(size=(nx, nz)))
    spacing = (draw(st.sampled_from([0.25, 0.5, 1.0, 0.3])),
               draw(st.sampled_from([0.25, 0.5, 1.0, 0.7])))
    origin = (draw(st.sampled_from([0.0, -1.0, 0.1])), draw(st.sampled_from([0.0, 2.0])),
              draw(st.sampled_from([0.0, 1.5, -0.2])))
    return Heightfield(heights, spacing=spacing, origin=origin)


def special_points(field, rng, n):
    """Points on and near the walls, the rim, the corner lines, beside, above and inside."""
    xs, zs, ys = field.xs, field.zs, field.ys
    lo, hi = ys.min(), ys.max()
    pts = []
    for _ in range(n):
        kind = rng.integers(0, 6)
        x = rng.uniform(xs[0] - 1.0, xs[-1] + 1.0)
        z = rng.uniform(zs[0] - 1.0, zs[-1] + 1.0)
        y = rng.uniform(lo - 2.0, hi + 1.0)
        if kind == 1:  # on a wall's plane
            if rng.integers(2):
                x = xs[-rng.integers(2)]
            else:
                z = zs[-rng.integers(2)]
        elif kind == 2:  # on a corner line
            x, z = xs[-rng.integers(2)], zs[-rng.integers(2)]
        elif kind == 3:  # on a border grid vertex's vertical line, at or near its height
            if rng.integers(2):
                i, k = rng.integers(len(xs)), (len(zs) - 1) * rng.integers(2)
            else:
                i, k = (len(xs) - 1) * rng.integers(2), rng.integers(len(zs))
            x, z = xs[i], zs[k]
            y = ys[i, k] + rng.choice([0.0, -1e-9, 1e-9, -0.5])
        elif kind == 4:  # just inside the footprint next to the border
            x = rng.choice([xs[0] + 1e-7, xs[-1] - 1e-7, x])
            z = rng.choice([zs[0] + 1e-7, zs[-1] - 1e-7, z])
        pts.append((x, y, z))
    return np.array(pts)


# ---------------------------------------------------------------------------------------
# the reproducer: a particle moving in from beside the footprint, below the rim


def test_particle_from_the_side_is_stopped_at_the_wall():
    field = Heightfield(np.ones((5, 5)), spacing=0.5)  # footprint [0, 2] x [0, 2], top y = 1
    start = np.array([[-0.5, 0.5, 1.0]])
    # the path crosses the wall x = 0 at half height; the top is never crossed
    hits = field.intersect_segments(start, start + [1.0, 0.0, 0.0])
    assert hits.hit[0] and hits.t[0] == 0.5 and hits.index[0] == -2
    np.testing.assert_array_equal(hits.point[0], [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(hits.normal[0], [-1.0, 0.0, 0.0])
    collider = sim.Collider(field, verify=False)
    assert not collider.verify
    # first order: constant velocity into the terrain
    state = sim.State(start, v=np.zeros((1, 3)))
    system = sim.FirstOrder(lambda x, t: np.tile([2.0, 0.0, 0.0], (len(x), 1)))
    for _ in range(4):
        state = sim.step(system, state, 0.5, method="forward_euler", colliders=[collider])
        assert not field.contains(state.x).any()
        assert state.x[0, 0] <= 0.0  # held at the wall, outside
    # second order with gravity: it must not fall inside through the wall either
    rng = np.random.default_rng(16)
    n = 300
    side = rng.integers(0, 4, n)
    x = np.column_stack([rng.uniform(0.0, 2.0, n), rng.uniform(-3.0, 0.9, n),
                         rng.uniform(0.0, 2.0, n)])
    x[side == 0, 0] = -0.05
    x[side == 1, 0] = 2.05
    x[side == 2, 2] = -0.05
    x[side == 3, 2] = 2.05
    inward = np.zeros((n, 3))
    inward[side == 0, 0], inward[side == 1, 0] = 3.0, -3.0
    inward[side == 2, 2], inward[side == 3, 2] = 3.0, -3.0
    state = sim.State(x, inward + rng.normal(scale=0.5, size=(n, 3)))
    system = sim.SecondOrder([sim.Gravity((0.0, -9.81, 0.0))])
    # without the collider most of them end the first step inside: the walls are in the way
    assert field.contains(sim.step(system, state, 0.05).x).sum() > n // 2
    for _ in range(6):
        state = sim.step(system, state, 0.05, colliders=[collider])
        assert not field.contains(state.x).any()


# ---------------------------------------------------------------------------------------
# closed forms: crossings of planar fields


def test_crossings_of_the_four_walls_of_a_flat_field():
    field = Heightfield(np.ones((3, 4)), spacing=(1.0, 2.0))  # [0, 2] x [0, 6], y = 1
    cases = [  # start, end, t, point, normal, index
        ((-1, 0, 1), (3, 0, 1), 0.25, (0, 0, 1), (-1, 0, 0), -2),
        ((4, -5, 3), (0, -5, 3), 0.5, (2, -5, 3), (1, 0, 0), -3),
        ((1, 0.5, -2), (1, 0.5, 2), 0.5, (1, 0.5, 0), (0, 0, -1), -4),
        ((0.5, -1e6, 7), (0.5, -1e6, 5), 0.5, (0.5, -1e6, 6), (0, 0, 1), -5),
    ]
    for s, e, t, point, normal, index in cases:
        hits = field.intersect_segments(s, e)
        assert hits.hit and hits.t == t and hits.index == index
        np.testing.assert_array_equal(hits.point, point)
        np.testing.assert_array_equal(hits.normal, normal)
    # above the rim: the segment passes over the wall and misses (the top is at y = 1)
    assert not field.intersect_segments([-1, 1.5, 1], [3, 1.5, 1]).hit
    # entirely beside the footprint: no wall is crossed
    assert not field.intersect_segments([-1, 0, -1], [-1, 0, 7]).hit
    # starting on a wall: t = 0, going in or out
    for e in ([1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]):
        hits = field.intersect_segments([0.0, 0.0, 1.0], e)
        assert hits.hit and hits.t == 0.0 and hits.index == -2
    # zero-length on a wall below the rim: a hit at t = 0; in the wall's plane: no hit
    assert field.intersect_segments([2.0, 0.0, 1.0], [2.0, 0.0, 1.0]).index == -3
    assert not field.intersect_segments([0.0, -1.0, 1.0], [0.0, 0.0, 5.0]).hit
    # from inside out through a wall: the leaving crossing
    hits = field.intersect_segments([1.0, 0.0, 3.0], [3.0, 0.0, 3.0])
    assert hits.hit and hits.t == 0.5 and hits.index == -3


def test_corner_lines_are_one_crossing_reported_by_the_x_wall():
    field = Heightfield(np.ones((3, 4)), spacing=(1.0, 2.0))  # [0, 2] x [0, 6]
    for (cx, cz), index in (((0, 0), -2), ((2, 0), -3), ((0, 6), -2), ((2, 6), -3)):
        out_x, out_z = (-1 if cx == 0 else 1), (-1 if cz == 0 else 1)
        s = (cx + out_x, -0.25, cz + out_z)
        e = (cx - out_x, -0.25, cz - out_z)
        hits = field.intersect_segments(s, e)
        assert hits.hit and hits.t == 0.5 and hits.index == index
        np.testing.assert_array_equal(hits.point, [cx, -0.25, cz])
        np.testing.assert_allclose(hits.normal, [out_x * HALF, 0, out_z * HALF], rtol=1e-15)
    # a segment in the plane x = 0 crosses the corner line: only the z wall reports it
    hits = field.intersect_segments([0, 0, -1], [0, 0, 1])
    assert hits.hit and hits.t == 0.5 and hits.index == -4
    np.testing.assert_array_equal(hits.point, [0, 0, 0])
    # through the corner vertex (at the corner's height), then below the top: the top's
    hits = field.intersect_segments([-1, 1.5, -1], [1, 0.5, 1])
    assert hits.hit and hits.t == pytest.approx(0.5, abs=1e-15) and hits.index >= 0
    # in the top's plane through the corner vertex: it only touches the solid
    assert not field.intersect_segments([-1, 1, -1], [1, 1, 1]).hit


def test_crossings_at_and_near_a_sloped_rim():
    # planar top y = 0.5 x + 0.25 z over [0, 1] x [0, 2]: the rim of wall 0 is y = 0.25 z
    xs, zs = np.arange(3) * 0.5, np.arange(5) * 0.5
    field = Heightfield(0.5 * xs[:, None] + 0.25 * zs[None, :], spacing=0.5)
    z = 1.25
    rim = 0.25 * z
    # exactly on the rim: one crossing, the top's (t = 0.5 exactly, from the plane)
    hits = field.intersect_segments([-1.0, rim, z], [1.0, rim, z])
    assert hits.hit and hits.index >= 0 and hits.t == pytest.approx(0.5, abs=1e-15)
    # an ulp below: the wall, at exactly t = 0.5
    below = np.nextafter(rim, -np.inf)
    hits = field.intersect_segments([-1.0, below, z], [1.0, below, z])
    assert hits.hit and hits.index == -2 and hits.t == 0.5
    np.testing.assert_array_equal(hits.normal, [-1.0, 0.0, 0.0])
    # an ulp above: over the wall, then into the top at x = 2 (y - 0.25 z): closed form
    for y in (np.nextafter(rim, np.inf), rim + 0.2):
        hits = field.intersect_segments([-1.0, y, z], [1.0, y, z])
        x = 2 * (Fraction(y) - Fraction(rim))
        assert hits.hit and hits.index >= 0
        assert hits.t == pytest.approx(float((x + 1) / 2), abs=1e-15)
    # a steep segment through the wall below the rim, then on towards the top from below
    hits = field.intersect_segments([-1.0, -1.0, 1.0], [1.0, 1.0, 1.0])
    assert hits.index == -2 and hits.t == 0.5


def test_random_crossings_of_wall_planes_against_exact_rationals():
    rng = np.random.default_rng(160)
    field = Heightfield(rng.integers(-3, 4, size=(6, 5)) * 0.5, spacing=(0.5, 0.75),
                        origin=(-1.0, 0.0, 0.5))
    checked = {"below": 0, "rim": 0, "above": 0}
    for wall in range(4):
        axis, end, normal = WALLS[wall]
        plane, along, rim = wall_profile(field, wall)
        outward = normal[axis]
        n = 300
        b = rng.uniform(along[0], along[-1], n)
        # on the rim at grid vertices and between them (dyadic: exact), below and above
        b[:60] = rng.choice(along, 60)
        b[60:120] = 0.5 * (along[rng.integers(0, len(along) - 1, 60)]
                           + along[rng.integers(1, len(along), 60)])
        k = np.clip(np.searchsorted(along, b, side="right") - 1, 0, len(along) - 2)
        f = (b - along[k]) / (along[k + 1] - along[k])
        y = rim[k] + f * (rim[k + 1] - rim[k]) + rng.choice([0.0, -0.3, 0.3, -1e-12, 1e-12], n)
        # horizontal segments perpendicular to the wall from outside to inside, crossing
        # the plane at (plane, y, b) with t = 1/4
        s = to_world(plane + outward * 0.25, y, b, axis)
        e = to_world(plane - outward * 0.75, y, b, axis)
        hits = field.intersect_segments(s, e)
        for j in range(n):
            t, cy, cb, where = exact_wall_crossing(field, wall, s[j], e[j])
            checked[where] += 1
            if where == "below":
                # on a corner line too: the segment lies in the x wall's plane, so the z
                # wall reports it
                assert hits.index[j] == -2 - wall
                assert hits.t[j] == float(t) == 0.25 and hits.point[j, axis] == plane
                assert hits.point[j, 1] == y[j]
            else:  # on or above the rim: the crossing, if any, is the top's
                assert hits.index[j] >= 0 or not hits.hit[j]
                assert hits.t[j] >= 0.25 - 1e-15
                if where == "rim" and field.contains(s[j] + (0.25 + 1e-6) * (e[j] - s[j])):
                    # it enters the solid at the rim: the top reports that crossing (a
                    # segment in the top's plane only touches it and goes on)
                    assert hits.t[j] == pytest.approx(0.25, abs=1e-15)
    assert min(checked.values()) > 20


@given(fields(), st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_oblique_crossings_of_walls_against_exact_rationals(field, seed):
    # segments from beside the footprint (outside one wall's plane) inwards, in any direction:
    # where the exact crossing of that plane lies on the wall strictly below the rim, it is
    # the first crossing (the segment enters the footprint there) and is reported by that
    # wall, or on a corner line by the x wall; t is the rounded plane crossing
    rng = np.random.default_rng(seed)
    xs, ys = field.xs, field.ys
    n = 100
    found = 0
    for wall in range(4):
        axis, end, normal = WALLS[wall]
        plane, along, rim = wall_profile(field, wall)
        outward = normal[axis]
        a_s = plane + outward * rng.uniform(1e-6, 1.0, n)
        a_e = plane - outward * rng.uniform(0.0, 1.0, n)
        b_s = rng.uniform(along[0] - 1.0, along[-1] + 1.0, n)
        b_e = rng.uniform(along[0] - 0.5, along[-1] + 0.5, n)
        y_s = rng.uniform(ys.min() - 2.0, ys.max() + 1.0, n)
        y_e = rng.uniform(ys.min() - 2.0, ys.max() + 1.0, n)
        # some through the corner lines and the border vertices' lines exactly
        through = rng.integers(0, 3, n)
        b_e = np.where(through == 1, 2 * rng.choice(along, n) - b_s, b_e)  # c_b on a node
        a_e = np.where(through == 1, 2 * plane - a_s, a_e)  # ... when t = 1/2 is exact
        s = np.column_stack([a_s, y_s, b_s]) if axis == 0 else np.column_stack([b_s, y_s, a_s])
        e = np.column_stack([a_e, y_e, b_e]) if axis == 0 else np.column_stack([b_e, y_e, a_e])
        hits = field.intersect_segments(s, e)
        for j in range(n):
            if s[j, axis] == e[j, axis] or (e[j, axis] - plane) * outward > 0:
                continue
            t, cy, cb, where = exact_wall_crossing(field, wall, s[j], e[j])
            if where != "below":
                continue
            found += 1
            corner = cb in (Fraction(along[0]), Fraction(along[-1]))
            if corner and axis == 2:
                x_wall = 0 if cb == Fraction(xs[0]) else 1
                assert hits.index[j] == -2 - x_wall
            else:
                assert hits.index[j] == -2 - wall
            # three roundings: plane - s_a, e_a - s_a and the quotient
            assert hits.t[j] == pytest.approx(float(t), rel=1e-15, abs=1e-300)
            assert hits.point[j, axis] == plane
            if corner:
                assert Fraction(hits.point[j, 2 - axis]) == cb
                assert hits.normal[j, 0] != 0 and hits.normal[j, 2] != 0
            else:
                np.testing.assert_array_equal(hits.normal[j], normal)
    assert found > 20


# ---------------------------------------------------------------------------------------
# random fields: brute force and exact rationals


@given(fields(), st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_queries_against_brute_force_over_top_and_walls(field, seed):
    rng = np.random.default_rng(seed)
    points = special_points(field, rng, 80)
    scale = 1.0 + np.abs(points).max()

    inside = field.contains(points)
    np.testing.assert_array_equal(inside, heightfield_contains_exact(field, points))

    closest = field.closest_point(points)
    d, q = brute_closest(field, points)
    np.testing.assert_allclose(closest.distance, d, rtol=1e-12, atol=1e-14 * scale)
    np.testing.assert_allclose(np.linalg.norm(points - closest.point, axis=1),
                               closest.distance, rtol=1e-9, atol=1e-12 * scale)
    # the reported point lies on the surface (brute force distance of it about 0)
    on, _ = brute_closest(field, closest.point)
    assert (on <= 1e-12 * scale).all()
    # a wall's index: the point is in that wall's plane, exactly
    for wall in range(4):
        axis, end, _ = WALLS[wall]
        plane = (field.xs if axis == 0 else field.zs)[-end]
        mine = closest.index == -2 - wall
        assert (closest.point[mine, axis] == plane).all()
    assert (closest.index >= -5).all() and (closest.index != -1).all()

    # signed distance: sign agrees with contains, magnitude is the distance
    sd = field.signed_distance(points)
    np.testing.assert_array_equal(sd < 0, inside)
    np.testing.assert_array_equal(np.abs(sd), np.where(inside & (closest.distance == 0),
                                                       5e-324, closest.distance))

    # normals: unit, finite; away from the surface the gradient of the distance
    normals = field.normal(points)
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    far = closest.distance > 1e-6
    expected = (points - closest.point)[far] / closest.distance[far, None]
    expected *= np.where(inside[far], -1.0, 1.0)[:, None]
    np.testing.assert_allclose(normals[far], expected, atol=1e-9)
    # on a wall strictly below the rim, away from corners: that wall's normal exactly
    for wall in range(4):
        axis, end, normal = WALLS[wall]
        mine = ((closest.index == -2 - wall) & (closest.distance == 0)
                & (points[:, 2 - axis] != (field.zs if axis == 0 else field.xs)[0])
                & (points[:, 2 - axis] != (field.zs if axis == 0 else field.xs)[-1]))
        np.testing.assert_array_equal(normals[mine], np.tile(normal, (mine.sum(), 1)))


@given(fields(), st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_contains_agrees_with_the_sign_of_the_distance(field, seed):
    rng = np.random.default_rng(seed)
    points = special_points(field, rng, 150)
    # points exactly on walls below the rim and on corner lines below the corner
    xs, zs, ys = field.xs, field.zs, field.ys
    wall_points = np.array([[xs[0], ys.min() - 1.0, rng.uniform(zs[0], zs[-1])],
                            [xs[-1], ys.min() - 3.0, zs[0]],
                            [rng.uniform(xs[0], xs[-1]), ys.min() - 0.5, zs[-1]]])
    points = np.vstack([points, wall_points])
    inside = field.contains(points)
    sd = field.signed_distance(points)
    np.testing.assert_array_equal(inside, sd < 0)
    assert not inside[-3:].any()
    np.testing.assert_array_equal(sd[-3:], 0.0)
    # a point on the boundary of the footprint is never inside, whatever its height
    border = (points[:, 0] == xs[0]) | (points[:, 0] == xs[-1]) | (points[:, 2] == zs[0]) \
        | (points[:, 2] == zs[-1])
    assert not inside[border].any()
    # segments between points that differ in being inside always hit
    ends = special_points(field, rng, 150)
    ends = np.vstack([ends, ends[:3]])
    differ = inside != field.contains(ends)
    hits = field.intersect_segments(points, ends)
    assert hits.hit[differ].all()


# ---------------------------------------------------------------------------------------
# particles entering from every side


@given(fields(), st.integers(0, 2**32 - 1), st.sampled_from(["first", "second"]))
@settings(max_examples=30, deadline=None)
def test_particles_entering_from_every_side_never_end_inside(field, seed, order):
    rng = np.random.default_rng(seed)
    xs, zs, ys = field.xs, field.zs, field.ys
    n = 120
    side = rng.integers(0, 8, n)  # 4 sides and 4 corners
    gap = rng.choice([1e-9, 0.01, 0.5], n)
    x = rng.uniform(xs[0], xs[-1], n)
    z = rng.uniform(zs[0], zs[-1], n)
    x = np.where(np.isin(side, [0, 4, 6]), xs[0] - gap, x)
    x = np.where(np.isin(side, [1, 5, 7]), xs[-1] + gap, x)
    z = np.where(np.isin(side, [2, 4, 5]), zs[0] - gap, z)
    z = np.where(np.isin(side, [3, 6, 7]), zs[-1] + gap, z)
    # below the rim (mostly), down to well below the lowest vertex
    y = rng.uniform(ys.min() - 2.0, ys.max() + 0.2, n)
    start = np.column_stack([x, y, z])
    target = np.column_stack([rng.uniform(xs[0], xs[-1], n),
                              rng.uniform(ys.min() - 2.0, ys.max() + 0.5, n),
                              rng.uniform(zs[0], zs[-1], n)])
    assert not field.contains(start).any()
    dt = 0.25
    velocity = (target - start) / dt
    collider = sim.Collider(field, restitution=rng.choice([0.0, 0.5]),
                            friction=rng.choice([0.0, 0.3]), verify=False)
    if order == "first":
        state = sim.State(start)
        system = sim.FirstOrder(lambda p, t: velocity)
        method = "forward_euler"
    else:
        state = sim.State(start, velocity)
        system = sim.SecondOrder([sim.Gravity((0.0, -9.81, 0.0))])
        method = "symplectic_euler"
    entering = field.contains(target)
    hits = field.intersect_segments(start, target)
    assert hits.hit[entering].all()
    for _ in range(3):
        state = sim.step(system, state, dt, method=method, colliders=[collider])
        assert not field.contains(state.x).any()
