"""geom.point_triangle_ccd against exact rational answers and IPC Toolkit's Tight Inclusion.

The guarantee under test: no false negatives, ever (a contact in [0, 1] is always reported,
at a time no later than the first one), and false positives only near contacts.
"""

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import geom
from geom.triangle import closest_points

try:
    import ipctk
except ImportError:  # the oracle is in the test extra; the exact-arithmetic tests still run
    ipctk = None
needs_ipctk = pytest.mark.skipif(ipctk is None, reason="ipctk (IPC Toolkit) is not installed")

TOLERANCE = 1e-6


# ---------------------------------------------------------------- exact oracle ------------

def _solve_exact(rows, rhs):
    """The unique solution of ``rows x = rhs`` (Fractions, 3 unknowns), or None when the
    system is inconsistent or its rank is below 3."""
    m = [list(r) + [b] for r, b in zip(rows, rhs, strict=True)]
    pivot_rows = []
    r = 0
    for col in range(3):
        pivot = next((i for i in range(r, len(m)) if m[i][col] != 0), None)
        if pivot is None:
            return None
        m[r], m[pivot] = m[pivot], m[r]
        for i in range(len(m)):
            if i != r and m[i][col] != 0:
                f = m[i][col] / m[r][col]
                m[i] = [x - f * y for x, y in zip(m[i], m[r], strict=True)]
        pivot_rows.append(r)
        r += 1
    if any(m[i][3] != 0 for i in range(3, len(m))):
        return None
    return [m[i][3] / m[i][i] for i in range(3)]


# inequalities g . (t, u, v) <= h of the search domain
_INEQUALITIES = [((-1, 0, 0), 0), ((1, 0, 0), 1), ((0, -1, 0), 0), ((0, 0, -1), 0),
                 ((0, 1, 1), 1)]


def exact_toi(p0, p1, tri0, tri1):
    """Exact first time of impact (Fraction) or None, for a triangle that translates.

    In the triangle's frame the point moves linearly, so the contact times form an
    interval and the first is the minimum of ``t`` over the polytope
    ``p0 + t d = a + u (b - a) + v (c - a)``, ``t in [0, 1]``, ``u, v >= 0``, ``u + v <= 1``:
    attained at a vertex, found by trying every set of active constraints.
    """
    q = lambda x: [Fraction(float(c)) for c in x]  # noqa: E731
    shift = q(np.asarray(tri1[0]) - np.asarray(tri0[0]))  # exact on grids (checked below)
    for j in range(3):
        assert q(np.asarray(tri1[j])) == [x + s for x, s in zip(q(tri0[j]), shift, strict=True)]
    a, b, c = (q(v) for v in tri0)
    s0 = q(p0)
    d = [y - x - s for x, y, s in zip(s0, q(p1), shift, strict=True)]
    rows = [(d[k], a[k] - b[k], a[k] - c[k]) for k in range(3)]
    rhs = [a[k] - s0[k] for k in range(3)]
    best = None
    for size in range(4):
        for active in itertools.combinations(_INEQUALITIES, size):
            x = _solve_exact(rows + [g for g, _ in active], rhs + [h for _, h in active])
            if x is None:
                continue
            feasible = all(sum(gi * xi for gi, xi in zip(g, x, strict=True)) <= h
                           for g, h in _INEQUALITIES)
            if feasible:
                best = x[0] if best is None else min(best, x[0])
    return best


def test_exact_oracle_itself():
    tri = np.array([[0.0, 0, 0], [4, 0, 0], [0, 4, 0]])
    assert exact_toi([1, 1, 3], [1, 1, -1], tri, tri) == Fraction(3, 4)
    assert exact_toi([-2, 1, 0], [2, 1, 0], tri, tri) == Fraction(1, 2)  # coplanar slide
    assert exact_toi([3, 3, 1], [3, 3, -1], tri, tri) is None
    assert exact_toi([2, 2, 0], [2, 2, 0], tri, tri) == 0  # on the edge, no motion
    moved = tri + [0, 0, 2]
    assert exact_toi([1, 1, 1], [1, 1, 1], tri, moved) == Fraction(1, 2)


# ---------------------------------------------------------------- helpers ------------------

def ours(p0, p1, tri0, tri1):
    return geom.point_triangle_ccd(p0, p1, tri0, tri1, return_status=True)


def oracle(p0, p1, tri0, tri1):
    """ipctk's answers, row by row: (hit (n,), toi (n,)). A row where ipctk itself fails
    (it ran out of memory on a few degenerate grid rows) counts as its miss: then only our
    own distance bound is checked there."""
    ipctk.set_logger_level(ipctk.LoggerLevel.error)
    ccd = ipctk.TightInclusionCCD(tolerance=1e-6, max_iterations=10**7, conservative_rescaling=1.0)
    hits, tois = [], []
    for i in range(len(p0)):
        try:
            h, toi = ccd.point_triangle_ccd(p0[i], tri0[i, 0], tri0[i, 1], tri0[i, 2],
                                             p1[i], tri1[i, 0], tri1[i, 1], tri1[i, 2])
        except MemoryError:
            h, toi = False, np.inf
        hits.append(h)
        tois.append(toi if h else np.inf)
    return np.array(hits), np.array(tois)


def distance_at(t, p0, p1, tri0, tri1):
    """Float distance from the point to the triangle at times ``t (n,)``."""
    t = np.asarray(t)
    p = (1 - t)[:, None] * p0 + t[:, None] * p1
    tri = (1 - t)[:, None, None] * tri0 + t[:, None, None] * tri1
    return closest_points(p, tri).distance


def bound(p0, p1, tri0, tri1):
    """The documented distance within which a hit may be reported (plus float slack)."""
    allp = np.concatenate([p0[:, None], p1[:, None], tri0, tri1], axis=1)
    extent = np.max(allp.max(axis=1) - allp.min(axis=1), axis=1)
    r = 32 * np.finfo(float).eps * np.max(np.abs(allp), axis=(1, 2))
    return (TOLERANCE * extent + 2 * np.sqrt(3) * r) * 1.01 + 1e-12 * (extent + 1)


def constructed_hits(rng, n, grid=4, denominator=8, moving=True):
    """Rows whose point is in the triangle at a known dyadic time ``t*`` (all exact floats)."""
    tri0 = rng.integers(-grid, grid + 1, (n, 3, 3)).astype(float)
    tri1 = tri0 + rng.integers(-grid, grid + 1, (n, 3, 3)) if moving else tri0.copy()
    ts = rng.integers(0, denominator + 1, n) / denominator
    w0 = rng.integers(0, denominator + 1, n)
    w1 = rng.integers(0, denominator + 1 - w0)
    w = np.stack([w0, w1, denominator - w0 - w1], axis=1) / denominator
    at = (1 - ts)[:, None, None] * tri0 + ts[:, None, None] * tri1
    q = np.einsum("nj,njk->nk", w, at)
    # p0 + ts * step = q with an integer step: every value a small dyadic, so exact
    step = rng.integers(-grid, grid + 1, (n, 3))
    p0 = q - ts[:, None] * step
    p1 = p0 + step
    assert np.array_equal((1 - ts)[:, None] * p0 + ts[:, None] * p1, q)
    return p0, p1, tri0, tri1, ts


def grid_cases(rng, n, grid=2, translate=True):
    """Small integer grids: full of coplanar, edge, vertex and collapsed cases."""
    tri0 = rng.integers(-grid, grid + 1, (n, 3, 3)).astype(float)
    if translate:
        tri1 = tri0 + rng.integers(-grid, grid + 1, (n, 1, 3))
    else:
        tri1 = tri0 + rng.integers(-grid, grid + 1, (n, 3, 3))
    p0 = rng.integers(-grid, grid + 1, (n, 3)).astype(float)
    p1 = p0 + rng.integers(-grid, grid + 1, (n, 3)) * (rng.random((n, 1)) < 0.8)
    return p0, p1, tri0, tri1


# ---------------------------------------------------------------- tests --------------------

def test_simple_closed_forms():
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    hit, t = geom.point_triangle_ccd([0.2, 0.2, 1.0], [0.2, 0.2, -1.0], tri, tri)
    assert hit and 0.5 - 1e-5 <= t <= 0.5
    hit, t = geom.point_triangle_ccd([0.6, 0.6, 1.0], [0.6, 0.6, -1.0], tri, tri)
    assert not hit and t == np.inf
    hit, t = geom.point_triangle_ccd([0.2, 0.2, 1.0], [0.2, 0.2, 1.0], tri, tri)
    assert not hit
    hit, t = geom.point_triangle_ccd(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3, 3)),
                                     np.zeros((0, 3, 3)))
    assert hit.shape == (0,) and t.shape == (0,)


def test_exact_grid_cases_no_false_negative_and_false_positive_rate():
    rng = np.random.default_rng(14)
    p0, p1, tri0, tri1 = grid_cases(rng, 3000)
    hit, t, exhausted = ours(p0, p1, tri0, tri1)
    truth = [exact_toi(*row) for row in zip(p0, p1, tri0, tri1, strict=True)]
    collide = np.array([x is not None for x in truth])
    assert 150 < collide.sum() < 2850  # a mix of both answers
    missed = np.flatnonzero(collide & ~hit)
    assert missed.size == 0, [(p0[i], p1[i], tri0[i], tri1[i]) for i in missed[:3]]
    for i in np.flatnonzero(collide):
        assert t[i] <= truth[i], i  # no later than the exact first time of impact
        assert t[i] >= truth[i] - 1e-3, i  # and close to it on these well-separated grids
    false = hit & ~collide
    # The false positives are near contacts (the documented bound)
    d = distance_at(t[false], p0[false], p1[false], tri0[false], tri1[false])
    assert np.all(d <= bound(p0[false], p1[false], tri0[false], tri1[false]))
    rate = false.sum() / max(1, (~collide).sum())
    print(f"false positives on exact grid cases: {false.sum()} of {(~collide).sum()} misses "
          f"({rate:.2%}), {exhausted.sum()} exhausted")
    assert rate < 0.02


def test_constructed_hits_on_moving_triangles():
    rng = np.random.default_rng(1414)
    for moving in (False, True):
        p0, p1, tri0, tri1, ts = constructed_hits(rng, 2000, moving=moving)
        hit, t, _ = ours(p0, p1, tri0, tri1)
        assert hit.all()
        assert np.all(t <= ts)


def test_degenerate_families():
    """Coplanar starts, points on edges, collapsed triangles, parallel motion, vertex passes
    vertex, zero motion: every exact contact is reported."""
    tri = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0]])
    segment = np.array([[0.0, 0, 0], [2, 0, 0], [1, 0, 0]])  # collapsed to a segment
    point = np.array([[1.0, 1, 1]] * 3)  # collapsed to a point
    flipped = np.array([[0.0, 0, 0], [2, 0, 0], [0, -2, 0]])  # tri with c mirrored
    rows = [
        ([1, 0, 0], [1, 0, 0], tri, tri, 0),  # on an edge, no motion
        ([-1, 0, 0], [3, 0, 0], tri, tri, Fraction(1, 4)),  # slides along an edge
        ([2, 2, 0], [-2, -2, 0], tri, tri, Fraction(1, 4)),  # coplanar, enters at the middle
        ([2, 0, 1], [2, 0, -1], tri, tri, Fraction(1, 2)),  # through a vertex
        ([4, 0, 0], [0, 0, 0], tri, tri, Fraction(1, 2)),  # vertex meets vertex head-on
        ([1, 0, 1], [1, 0, -1], segment, segment, Fraction(1, 2)),  # through a segment
        ([3, 0, 0], [-1, 0, 0], segment, segment, Fraction(1, 4)),  # along a segment
        ([0, 0, 0], [2, 2, 2], point, point, Fraction(1, 2)),  # through a point triangle
        ([1, 1, 0], [1, 1, 0], tri, tri + [0, 0, 5], 0),  # triangle leaves the point
        ([1, 0.5, 1], [1, 0.5, 1], tri, tri + [0, 0, 2], Fraction(1, 2)),  # still point
        # c passes through a: at t = 1/2 the triangle is the segment ab, and the point
        # crosses it then (it is off the plane at every other time)
        ([1, 1, 1], [1, -1, -1], tri, flipped, Fraction(1, 2)),
        # the still point is reached once the flipped triangle has grown enough (h = 4t - 2)
        ([1, -0.5, 0], [1, -0.5, 0], tri, flipped, Fraction(3, 4)),
    ]
    p0 = np.array([r[0] for r in rows], float)
    p1 = np.array([r[1] for r in rows], float)
    tri0 = np.array([r[2] for r in rows], float)
    tri1 = np.array([r[3] for r in rows], float)
    hit, t, _ = ours(p0, p1, tri0, tri1)
    for i, row in enumerate(rows):
        if np.allclose(tri1[i] - tri0[i], tri1[i, 0] - tri0[i, 0]):
            assert exact_toi(p0[i], p1[i], tri0[i], tri1[i]) == row[4], i
        assert hit[i], i
        assert row[4] - 1e-5 <= t[i] <= row[4], (i, t[i])
    # near misses of the same families: no hit
    miss = [
        ([-1, -0.01, 0], [3, -0.01, 0], tri, tri),  # parallel to an edge, outside
        ([1.01, 1.01, 0], [3, 3, 0], tri, tri),  # coplanar, moving away
        ([1, 0.5, 0.01], [-1, 0.5, 0.01], tri, tri),  # parallel to the plane above it
        ([1, 0.01, 1], [1, 0.01, -1], segment, segment),  # beside a segment
    ]
    hit, _, _ = ours(*(np.array([r[k] for r in miss], float) for k in range(4)))
    assert not hit.any()


@needs_ipctk
@pytest.mark.parametrize("translate", [True, False])
def test_against_ipctk_on_grids(translate):
    rng = np.random.default_rng(16 + translate)
    p0, p1, tri0, tri1 = grid_cases(rng, 1500, translate=translate)
    hit, t, _ = ours(p0, p1, tri0, tri1)
    ref_hit, ref_t = oracle(p0, p1, tri0, tri1)
    missed = np.flatnonzero(ref_hit & ~hit)
    assert missed.size == 0, [(p0[i], p1[i], tri0[i], tri1[i]) for i in missed[:3]]
    extra = hit & ~ref_hit
    d = distance_at(t[extra], p0[extra], p1[extra], tri0[extra], tri1[extra])
    assert np.all(d <= bound(p0[extra], p1[extra], tri0[extra], tri1[extra]))


@needs_ipctk
def test_against_ipctk_random_floats():
    rng = np.random.default_rng(161)
    n = 3000
    tri0 = rng.normal(size=(n, 3, 3))
    tri1 = tri0 + rng.normal(size=(n, 3, 3)) * rng.choice([0.0, 0.1, 1.0], (n, 1, 1))
    centre = tri0.mean(axis=1)
    p0 = centre + rng.normal(size=(n, 3)) * 0.7
    p1 = p0 + rng.normal(size=(n, 3)) * rng.choice([0.0, 0.5, 2.0], (n, 1))
    hit, t, _ = ours(p0, p1, tri0, tri1)
    ref_hit, ref_t = oracle(p0, p1, tri0, tri1)
    assert ref_hit.sum() > 100
    assert not np.any(ref_hit & ~hit)
    both = hit & ref_hit
    assert np.all(t[both] <= ref_t[both] + 2e-6)  # both are conservative
    extra = hit & ~ref_hit
    d = distance_at(t[extra], p0[extra], p1[extra], tri0[extra], tri1[extra])
    assert np.all(d <= bound(p0[extra], p1[extra], tri0[extra], tri1[extra]))


@given(st.integers(0, 2**32 - 1), st.sampled_from([2.0**-900, 2.0**-20, 1.0, 2.0**20, 2.0**900]),
       st.sampled_from([0.0, 1.0, 1024.0]), st.booleans())
def test_constructed_hits_scaled_and_shifted(seed, scale, shift, moving):
    """A contact at a known time is found at every scale and offset (powers of two and
    integer shifts keep the constructed contact exact)."""
    rng = np.random.default_rng(seed)
    p0, p1, tri0, tri1, ts = constructed_hits(rng, 50, denominator=16, moving=moving)
    p0, p1, tri0, tri1 = ((x + shift) * scale for x in (p0, p1, tri0, tri1))
    hit, t, _ = ours(p0, p1, tri0, tri1)
    assert hit.all()
    assert np.all(t <= ts)


def test_bad_input():
    tri = np.eye(3)
    with pytest.raises(ValueError, match="p0"):
        geom.point_triangle_ccd([0, 0], [0, 0, 0], tri, tri)
    with pytest.raises(ValueError, match="p1"):
        geom.point_triangle_ccd([0, 0, 0], [np.nan, 0, 0], tri, tri)
    with pytest.raises(ValueError, match="tri0"):
        geom.point_triangle_ccd([0, 0, 0], [0, 0, 0], np.eye(2), tri)
    with pytest.raises(ValueError, match="tri1"):
        geom.point_triangle_ccd([0, 0, 0], [0, 0, 0], tri, np.where(tri > 0, np.inf, 0))
    with pytest.raises(ValueError, match="tri1"):
        geom.point_triangle_ccd(np.zeros((2, 3)), np.zeros((2, 3)), tri, np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="p0"):
        geom.point_triangle_ccd([1e301, 0, 0], [0, 0, 0], tri, tri)
    with pytest.raises(ValueError, match="tolerance"):
        geom.point_triangle_ccd([0, 0, 0], [0, 0, 0], tri, tri, tolerance=0)


def test_iteration_limit_gives_conservative_hits():
    """With a tiny budget the search gives up early: still no false negative, the time
    still no later than the contact, and the fallback is flagged."""
    rng = np.random.default_rng(3)
    p0, p1, tri0, tri1, ts = constructed_hits(rng, 500)
    hit, t, exhausted = geom.point_triangle_ccd(p0, p1, tri0, tri1, max_iterations=2,
                                                return_status=True)
    assert hit.all() and np.all(t <= ts)
    assert exhausted.any()
    full_hit, full_t, full_exhausted = ours(p0, p1, tri0, tri1)
    assert not full_exhausted.any()
    assert np.all(t[exhausted] <= full_t[exhausted])
    # a clear miss is decided within any budget that reaches its first interval
    hit, t, exhausted = geom.point_triangle_ccd([5.0, 5, 5], [6.0, 6, 6], tri0[0], tri1[0],
                                                max_iterations=1, return_status=True)
    assert not hit and not exhausted and t == np.inf


def test_tiny_triangles_far_away():
    """Contacts of triangles 1e-6 across at 1e3 from the origin, and of huge coordinates:
    found (the rounding bound scales with the coordinates, not the triangle)."""
    rng = np.random.default_rng(4)
    p0, p1, tri0, tri1, ts = constructed_hits(rng, 300, denominator=16)
    for shift, scale in ((2.0**30, 2.0**-20), (2.0**-10, 2.0**990)):
        args = [(x + shift) * scale for x in (p0, p1, tri0, tri1)]
        hit, t, _ = ours(*args)
        assert hit.all() and np.all(t <= ts)
