"""geom.point_triangle_ccd against an exact algebraic oracle for general linear motion.

The oracle (rational arithmetic with fractions.Fraction, no floats): every vertex moves
linearly, so whether the point is in the closed triangle at time ``t`` is a boolean
combination of sign conditions on polynomials in ``t`` of degree at most 4 (the triangle's
normal, the coplanarity cubic, the three in-plane edge tests, and for collapsed triangles
the segment and point tests). Between consecutive real roots of those polynomials every
sign is constant, so the contact set is a union of closed intervals and points whose first
point is 0 or one of those roots. The oracle isolates the roots in [0, 1] with Sturm
sequences, decides membership at each root exactly (signs of polynomials at algebraic
numbers: gcds and interval refinement), and returns the smallest member, exactly.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import geom
from geom.triangle import closest_points

# ------------------------------------------------------------ polynomials over Q ------------
# A polynomial is a tuple of Fractions, lowest degree first, without trailing zeros.


def trim(p):
    p = list(p)
    while p and p[-1] == 0:
        p.pop()
    return tuple(p)


def add(p, q):
    n = max(len(p), len(q))
    return trim((p[i] if i < len(p) else 0) + (q[i] if i < len(q) else 0) for i in range(n))


def neg(p):
    return tuple(-c for c in p)


def sub(p, q):
    return add(p, neg(q))


def mul(p, q):
    if not p or not q:
        return ()
    out = [Fraction(0)] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] += a * b
    return trim(out)


def divmod_poly(p, q):
    p = list(p)
    quotient = [Fraction(0)] * max(0, len(p) - len(q) + 1)
    while len(p) >= len(q) and p:
        f = p[-1] / q[-1]
        shift = len(p) - len(q)
        quotient[shift] = f
        for i, c in enumerate(q):
            p[shift + i] -= f * c
        p = list(trim(p))
    return trim(quotient), trim(p)


def monic(p):
    return tuple(c / p[-1] for c in p)


def gcd(p, q):
    while q:
        p, q = q, divmod_poly(p, q)[1]
    return monic(p) if p else ()


def derivative(p):
    return trim(i * p[i] for i in range(1, len(p)))


def value(p, t):
    r = Fraction(0)
    for c in reversed(p):
        r = r * t + c
    return r


def sign(x):
    return (x > 0) - (x < 0)


def squarefree(p):
    g = gcd(p, derivative(p))
    return monic(divmod_poly(p, g)[0]) if len(g) > 1 else monic(p)


def sturm(p):
    chain = [p, derivative(p)]
    while len(chain[-1]) > 1:
        r = divmod_poly(chain[-2], chain[-1])[1]
        if not r:
            break
        chain.append(neg(r))
    return chain


def variations(chain, t):
    signs = [s for s in (sign(value(q, t)) for q in chain) if s]
    return sum(1 for a, b in zip(signs, signs[1:], strict=False) if a != b)


class Algebraic:
    """The unique root of the square-free ``f`` in the open interval ``(lo, hi)``, where
    ``f(lo)`` and ``f(hi)`` are nonzero."""

    def __init__(self, f, lo, hi):
        self.f, self.lo, self.hi = f, lo, hi

    @classmethod
    def rational(cls, q):
        return cls((-q, Fraction(1)), q - 1, q + 1)

    def refine(self):
        m = (self.lo + self.hi) / 2
        fm = value(self.f, m)
        if fm == 0:
            self.f, self.lo, self.hi = (-m, Fraction(1)), m - (self.hi - self.lo) / 4, \
                m + (self.hi - self.lo) / 4
        elif sign(fm) == sign(value(self.f, self.lo)):
            self.lo = m
        else:
            self.hi = m

    def sign_of(self, h):
        """The exact sign of the polynomial ``h`` at this number."""
        if not h:
            return 0
        g = gcd(self.f, h)
        if len(g) > 1 and sign(value(g, self.lo)) != sign(value(g, self.hi)):
            return 0  # g's roots are roots of f, and only one of those is in (lo, hi)
        hs = sturm(squarefree(h))
        while True:
            # roots of h in the open interval: Sturm counts (lo, hi] (zeros dropped)
            inside = variations(hs, self.lo) - variations(hs, self.hi)
            inside -= value(h, self.hi) == 0
            if inside == 0:  # h keeps one sign on (lo, hi), which holds this number
                return sign(value(h, (self.lo + self.hi) / 2))
            self.refine()

    def compare(self, other):
        while True:
            if self.hi <= other.lo:
                return -1
            if other.hi <= self.lo:
                return 1
            g = gcd(self.f, other.f)
            lo, hi = max(self.lo, other.lo), min(self.hi, other.hi)
            if len(g) > 1 and sign(value(g, lo)) != sign(value(g, hi)):
                return 0
            self.refine()
            other.refine()


def roots_in_unit_interval(p):
    """Algebraic numbers for the distinct roots of ``p`` (not identically 0) in [0, 1]."""
    if len(p) <= 1:
        return []
    f = squarefree(p)
    out = []
    for end in (Fraction(0), Fraction(1)):
        if value(f, end) == 0:
            out.append(Algebraic.rational(end))
            f = monic(divmod_poly(f, (-end, Fraction(1)))[0])
    if len(f) <= 1:
        return out
    chain = sturm(f)
    pending = [(Fraction(0), Fraction(1))]
    while pending:
        lo, hi = pending.pop()
        count = variations(chain, lo) - variations(chain, hi)
        if count == 0:
            continue
        if count == 1:
            out.append(Algebraic(f, lo, hi))
            continue
        m = (lo + hi) / 2
        k = 3
        while value(f, m) == 0:  # split at a non-root
            m = lo + (hi - lo) / k
            k += 1
        pending += [(lo, m), (m, hi)]
    return out


# ------------------------------------------------------------ the oracle ---------------------

def _linear(x0, x1):
    """Coordinates of a linearly moving point as polynomials in t."""
    return [trim((Fraction(a), Fraction(b) - Fraction(a))) for a, b in zip(x0, x1, strict=True)]


def _vsub(x, y):
    return [sub(a, b) for a, b in zip(x, y, strict=True)]


def _cross(x, y):
    return [sub(mul(x[1], y[2]), mul(x[2], y[1])), sub(mul(x[2], y[0]), mul(x[0], y[2])),
            sub(mul(x[0], y[1]), mul(x[1], y[0]))]


def _dot(x, y):
    return add(add(mul(x[0], y[0]), mul(x[1], y[1])), mul(x[2], y[2]))


class _Conditions:
    """The polynomials of the membership test for one row."""

    def __init__(self, p0, p1, tri0, tri1):
        self.p = _linear(p0, p1)
        self.v = [_linear(tri0[j], tri1[j]) for j in range(3)]
        a, b, c = self.v
        self.n = _cross(_vsub(b, a), _vsub(c, a))
        self.coplanar = _dot(self.n, _vsub(self.p, a))
        self.edges = [_dot(self.n, _cross(_vsub(y, x), _vsub(self.p, x)))
                      for x, y in ((a, b), (b, c), (c, a))]
        self.segments = []
        for x, y in ((a, b), (b, c), (c, a)):
            d = _vsub(y, x)
            self.segments.append((d, _vsub(self.p, x), _cross(_vsub(self.p, x), d),
                                  _dot(_vsub(self.p, x), d), _dot(_vsub(self.p, y), _vsub(x, y))))

    def polynomials(self):
        out = [*self.n, self.coplanar, *self.edges]
        for d, r, cr, s0, s1 in self.segments:
            out += [*d, *r, *cr, s0, s1]
        return [q for q in out if len(q) > 1]

    def contains(self, at):
        """Whether the point is in the closed triangle at time ``at`` (an Algebraic)."""
        if any(at.sign_of(q) for q in self.n):
            return (at.sign_of(self.coplanar) == 0
                    and all(at.sign_of(q) >= 0 for q in self.edges))
        for d, r, cr, s0, s1 in self.segments:  # collinear: the union of the three segments
            if not any(at.sign_of(q) for q in d):
                if not any(at.sign_of(q) for q in r):
                    return True  # a zero-length edge at the point
            elif (not any(at.sign_of(q) for q in cr) and at.sign_of(s0) >= 0
                  and at.sign_of(s1) >= 0):
                return True
        return False


def exact_first_contact(p0, p1, tri0, tri1):
    """The exact first time in [0, 1] at which the point is in the triangle (an
    :class:`Algebraic`), or None. Inputs are floats (read exactly)."""
    cond = _Conditions(p0, p1, tri0, tri1)
    candidates = [Algebraic.rational(Fraction(0))]
    for q in cond.polynomials():
        candidates += roots_in_unit_interval(q)
    best = None
    for c in candidates:
        if (best is None or c.compare(best) < 0) and cond.contains(c):
            best = c
    return best


def at_most(x, alg):
    """``x <= alg`` exactly, for a float ``x``."""
    return Algebraic.rational(Fraction(float(x))).compare(alg) <= 0


# ------------------------------------------------------------ tests --------------------------

def test_oracle_on_known_answers():
    tri = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0]])
    flipped = np.array([[0.0, 0, 0], [2, 0, 0], [0, -2, 0]])
    cases = [
        ([1, 0.5, 1], [1, 0.5, -1], tri, tri, Fraction(1, 2)),
        ([3, 3, 1], [3, 3, -1], tri, tri, None),
        ([-1, 0, 0], [3, 0, 0], tri, tri, Fraction(1, 4)),  # along an edge
        ([1, 1, 1], [1, -1, -1], tri, flipped, Fraction(1, 2)),  # through the collapse
        ([1, -0.5, 0], [1, -0.5, 0], tri, flipped, Fraction(3, 4)),
        ([1, 1, 1], [1, 1, 1], [[1, 1, 1]] * 3, [[1, 1, 1]] * 3, Fraction(0)),  # all one point
    ]
    for p0, p1, t0, t1, want in cases:
        got = exact_first_contact(p0, p1, np.asarray(t0, float), np.asarray(t1, float))
        if want is None:
            assert got is None
        else:
            assert got.compare(Algebraic.rational(want)) == 0
    # a tilting triangle (the normal changes with t), the point fixed
    tri1 = np.array([[0.0, 0, 0], [2, 0, 2], [0, 2, 2]])
    got = exact_first_contact([0.5, 0.25, 0.375], [0.5, 0.25, 0.375], tri, tri1)
    # at t the plane through a, b(t), c(t) is z = t (x + y): 0.375 = 0.75 t
    assert got.compare(Algebraic.rational(Fraction(1, 2))) == 0
    assert roots_in_unit_interval((Fraction(-1, 2), Fraction(0), Fraction(1)))[0].compare(
        Algebraic.rational(Fraction(7071, 10000))) == 1  # sqrt(1/2) > 0.7071


def _grid(rng, n, grid):
    tri0 = rng.integers(-grid, grid + 1, (n, 3, 3)).astype(float)
    tri1 = tri0 + rng.integers(-grid, grid + 1, (n, 3, 3)) * (rng.random((n, 3, 1)) < 0.7)
    p0 = rng.integers(-grid, grid + 1, (n, 3)).astype(float)
    p1 = p0 + rng.integers(-grid, grid + 1, (n, 3)) * (rng.random((n, 1)) < 0.8)
    # a third of the points start in the triangle's plane (coplanar motion, edges, vertices)
    w = rng.integers(-1, 3, (n, 3)).astype(float)
    w[:, 2] = 1 - w[:, 0] - w[:, 1]
    planar = rng.random(n) < 0.33
    p0[planar] = np.einsum("nj,njk->nk", w, tri0)[planar]
    return p0, p1, tri0, tri1


@pytest.mark.parametrize("grid", [1, 2])
def test_no_false_negative_against_exact_oracle_general_motion(grid):
    """Non-rigid motion on integer grids (triangles that deform, collapse and flip): every
    exact contact is found, at a time no later than the exact first one; false positives
    are near contacts. Prints the false-positive rate."""
    rng = np.random.default_rng(140 + grid)
    p0, p1, tri0, tri1 = _grid(rng, 700, grid)
    hit, t, exhausted = geom.point_triangle_ccd(p0, p1, tri0, tri1, return_status=True)
    truth = [exact_first_contact(*row) for row in zip(p0, p1, tri0, tri1, strict=True)]
    collide = np.array([x is not None for x in truth])
    assert 50 < collide.sum() < 650
    missed = np.flatnonzero(collide & ~hit)
    assert missed.size == 0, [(p0[i], p1[i], tri0[i], tri1[i]) for i in missed[:3]]
    lag = 0.0
    for i in np.flatnonzero(collide):
        assert at_most(t[i], truth[i]), i
        lag = max(lag, float(truth[i].lo) - t[i])
    false = hit & ~collide
    # every decided hit, true or false, is within the documented distance at its time
    decided = hit & ~exhausted
    tol = 1e-6
    allp = np.concatenate([p0[:, None], p1[:, None], tri0, tri1], axis=1)
    extent = np.max(allp.max(axis=1) - allp.min(axis=1), axis=1)
    pos = (1 - t[decided])[:, None] * p0[decided] + t[decided][:, None] * p1[decided]
    tri = ((1 - t[decided])[:, None, None] * tri0[decided]
           + t[decided][:, None, None] * tri1[decided])
    d = closest_points(pos, tri).distance
    assert np.all(d <= tol * extent[decided] * 1.01 + 1e-12)
    print(f"grid {grid}: {collide.sum()} contacts, false positives {false.sum()} of "
          f"{(~collide).sum()} misses ({false.sum() / (~collide).sum():.2%}), "
          f"{exhausted.sum()} exhausted, largest lag of t behind the first contact {lag:.2g}")
    assert false.sum() <= 0.02 * (~collide).sum()
    # The time is early only by the time the point takes to come within the acceptance
    # distance: short for a transversal contact, longer for a tangential one.
    assert lag < 1e-2


def _near_edge(rng, n, h):
    """Deforming triangles and points whose path crosses the plane at a time ``ts`` at
    signed distance ``h`` outside (``h > 0``) or inside an edge of the triangle
    (coordinates on a 2**-20 grid, so the exact oracle's fractions stay small)."""
    grid = lambda x: np.round(x * 2**20) / 2**20  # noqa: E731
    tri0 = grid(rng.normal(size=(n, 3, 3)))
    tri1 = grid(tri0 + 0.3 * rng.normal(size=(n, 3, 3)))
    ts = grid(rng.uniform(0.1, 0.9, n))
    tri = (1 - ts)[:, None, None] * tri0 + ts[:, None, None] * tri1
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    out = np.cross(b - a, np.cross(b - a, c - a))
    out /= np.linalg.norm(out, axis=1)[:, None]
    out *= np.sign(np.einsum("ij,ij->i", out, a - c))[:, None]  # away from c
    lam = rng.uniform(0.2, 0.8, (n, 1))
    q = a + lam * (b - a) + h * out
    # relative to the triangle's point under q, the path crosses the plane at a right
    # angle, so it is nearest to the edge near ts (a slanted path would pass the edge's
    # line closer than h at another time)
    dv = tri1 - tri0
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    d = dv[:, 0] + lam * (dv[:, 1] - dv[:, 0]) + rng.uniform(0.5, 2, (n, 1)) * normal
    return q - ts[:, None] * d, q + (1 - ts)[:, None] * d, tri0, tri1


@pytest.mark.parametrize("h", [1e-4, 1e-5, 1e-6, 3e-7, -1e-4])
def test_near_edge_against_exact_oracle(h):
    """Paths that pass just outside (h > 0) or just inside (h < 0) an edge of a deforming
    triangle: no false negative; a false positive only below the tolerance's distance
    (about 1e-6 * extent, extent ~ 3 here). Prints the false-positive rate."""
    rng = np.random.default_rng(int(abs(h) * 1e9) + (h < 0))
    p0, p1, tri0, tri1 = _near_edge(rng, 100, h)
    hit, t, exhausted = geom.point_triangle_ccd(p0, p1, tri0, tri1, return_status=True)
    truth = [exact_first_contact(*row) for row in zip(p0, p1, tri0, tri1, strict=True)]
    collide = np.array([x is not None for x in truth])
    assert not np.any(collide & ~hit)
    for i in np.flatnonzero(collide):
        assert at_most(t[i], truth[i]), i
    false = hit & ~collide
    assert not exhausted.any()
    k = np.flatnonzero(false)  # false positives are within the documented distance
    pos = (1 - t[k])[:, None] * p0[k] + t[k][:, None] * p1[k]
    tri = (1 - t[k])[:, None, None] * tri0[k] + t[k][:, None, None] * tri1[k]
    allp = np.concatenate([p0[k, None], p1[k, None], tri0[k], tri1[k]], axis=1)
    extent = np.max(allp.max(axis=1) - allp.min(axis=1), axis=1)
    assert np.all(closest_points(pos, tri).distance <= 1e-6 * extent * 1.01 + 1e-12)
    print(f"h = {h:g}: {collide.sum()} contacts, false positives {false.sum()} of "
          f"{(~collide).sum()} misses, {exhausted.sum()} exhausted")
    if h < 0:
        assert collide.all()
    elif h >= 1e-5:
        # well above the tolerance's distance: a false positive needs the path to graze
        # the triangle elsewhere (the triangle turns as it deforms)
        assert false.sum() <= 0.05 * (~collide).sum()


_coord = st.integers(-2, 2)
_point = st.tuples(_coord, _coord, _coord)


@st.composite
def degenerate_rows(draw):
    """One row with a forced degeneracy: a collapsed triangle (a vertex on another or at
    an edge's middle, at the start, the end or both), a point that starts or ends on an
    edge or a vertex, zero motion, or a triangle that only translates."""
    tri0 = np.array([draw(_point) for _ in range(3)], float)
    tri1 = np.array([draw(_point) for _ in range(3)], float)
    p0 = np.array(draw(_point), float)
    p1 = np.array(draw(_point), float)
    kind = draw(st.sampled_from(["collapse0", "collapse1", "collapse both", "on edge",
                                 "on vertex", "still point", "translate"]))
    if kind.startswith("collapse"):
        for tri in ([tri0] if kind == "collapse0" else [tri1] if kind == "collapse1"
                    else [tri0, tri1]):
            tri[2] = draw(st.sampled_from([tri[0], tri[1], (tri[0] + tri[1]) / 2]))
    elif kind == "on edge":
        tri, which = draw(st.sampled_from([(tri0, 0), (tri1, 1)]))
        q = (tri[0] + tri[1]) / 2
        if which == 0:
            p0 = q
        else:
            p1 = q
    elif kind == "on vertex":
        p1 = tri1[draw(st.integers(0, 2))].copy()
    elif kind == "still point":
        p1 = p0.copy()
    else:
        tri1 = tri0 + np.array(draw(_point), float)
    return p0, p1, tri0, tri1


@given(degenerate_rows())
def test_degenerate_rows_against_exact_oracle(row):
    p0, p1, tri0, tri1 = row
    truth = exact_first_contact(p0, p1, tri0, tri1)
    hit, t = geom.point_triangle_ccd(p0, p1, tri0, tri1)
    if truth is not None:
        assert hit and at_most(t, truth)
    if hit:  # a near contact at the reported time
        q = closest_points(((1 - t) * p0 + t * p1)[None], ((1 - t) * tri0 + t * tri1)[None])
        extent = np.ptp(np.vstack([p0, p1, tri0, tri1]), axis=0).max()
        assert q.distance[0] <= 1e-6 * extent * 1.01 + 1e-12
