"""Exact orientation predicates against exact rational arithmetic (fractions.Fraction)."""

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from geom import predicates
from geom._kernels import predicates as kernels

# ---- exact oracles -----------------------------------------------------------------------


def exact_orient2d(a, b, c):
    ax, ay, bx, by, cx, cy = (Fraction(float(v)) for v in (*a, *b, *c))
    value = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (value > 0) - (value < 0)


def det3(m):
    return (
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    )


def exact_orient3d(a, b, c, d):
    d = [Fraction(float(v)) for v in d]
    rows = [[Fraction(float(p[i])) - d[i] for i in range(3)] for p in (a, b, c)]
    value = det3(rows)
    return (value > 0) - (value < 0)


def naive_orient3d(a, b, c, d):
    with np.errstate(over="ignore", invalid="ignore"):
        value = np.linalg.det(np.array([a - d, b - d, c - d]))
    return int(np.sign(value)) if np.isfinite(value) else 0


# ---- near-degenerate constructions ------------------------------------------------------


def coplanar_cases(rng, n, scale, ulps=0):
    """d = a + s*(b-a) + r*(c-a) in floats (coplanar up to rounding), optionally moved."""
    cases = []
    for _ in range(n):
        a, b, c = rng.uniform(-1, 1, (3, 3)) * scale
        s, r = rng.uniform(-1, 2, 2)
        d = a + s * (b - a) + r * (c - a)
        for _ in range(ulps):
            axis = rng.integers(3)
            d[axis] = np.nextafter(d[axis], np.inf if rng.random() < 0.5 else -np.inf)
        cases.append((a, b, c, d))
    return cases


def check_orient3d(cases):
    a, b, c, d = (np.array(x) for x in zip(*cases, strict=True))
    got = predicates.orient3d(a, b, c, d)
    assert got.dtype == np.int8
    want = np.array([exact_orient3d(*case) for case in cases])
    np.testing.assert_array_equal(got, want)
    # the scalar kernel (compiled and plain Python) agrees with the batched wrapper
    for case, w in zip(cases[:20], want[:20], strict=True):
        assert kernels.orient3d(*case) == w
        assert kernels.orient3d.py_func(*case) == w
    naive_wrong = sum(naive_orient3d(*case) != w for case, w in zip(cases, want, strict=True))
    return naive_wrong, want


@pytest.mark.parametrize("scale", [1.0, 1e6, 1e-300, 1e300, 3e-5])
def test_orient3d_coplanar_up_to_rounding(rng, scale):
    naive_wrong, want = check_orient3d(coplanar_cases(rng, 400, scale))
    if scale in (1.0, 1e6, 3e-5):
        # the cases are hard: plain floating point gets a good share of the signs wrong
        assert naive_wrong > 20
    assert np.any(want != 0)


@pytest.mark.parametrize("ulps", [1, 2])
def test_orient3d_one_ulp_off_the_plane(rng, ulps):
    naive_wrong, want = check_orient3d(coplanar_cases(rng, 300, 1e6, ulps=ulps))
    assert naive_wrong > 10
    assert np.count_nonzero(want) > 100


def test_orient3d_exactly_coplanar_and_repeated_points(rng):
    cases = []
    for _ in range(100):
        a, b, c = rng.integers(-1000, 1000, (3, 3)).astype(float)
        s, r = rng.integers(-5, 5, 2)
        cases.append((a, b, c, a + s * (b - a) + r * (c - a)))  # exactly coplanar integers
        cases.append((a, a, b, c))
        cases.append((a, b, c, c))
        cases.append((a, b, a, c))
    cases.append(tuple(np.zeros((4, 3))))
    _, want = check_orient3d(cases)
    assert np.all(want == 0)


def test_exact_stages_separately(rng):
    """The float-is-exact stage and the expansion stage each agree with Fraction."""
    cases = coplanar_cases(rng, 100, 1.0, ulps=1) + coplanar_cases(rng, 100, 1e6)
    for _ in range(100):
        a, b, c = rng.integers(-1000, 1000, (3, 3)).astype(float)
        s, r = rng.integers(-5, 5, 2)
        cases.append((a, b, c, a + s * (b - a) + r * (c - a)))
        cases.append((a, b, c, a + s * (b - a) + r * (c - a) + rng.integers(-1, 2, 3)))
    stage_two = 0
    for a, b, c, d in cases:
        want = exact_orient3d(a, b, c, d)
        coords = (*a, *b, *c, *d)
        sign, value = kernels._orient3d_expansion(*coords)
        assert sign == want and np.sign(value) == want
        if want:
            exact_value = float(
                det3(
                    [
                        [Fraction(float(p[i])) - Fraction(float(d[i])) for i in range(3)]
                        for p in (a, b, c)
                    ]
                )
            )
            assert value == pytest.approx(exact_value, rel=1e-15)
            assert kernels.orient3d_accurate(a, b, c, d) == pytest.approx(exact_value, rel=1e-12)
        fast = kernels._orient3d_if_float_exact(*coords)[0]
        if fast != kernels._UNKNOWN:
            stage_two += 1
            assert fast == want
    assert stage_two > 150
    # Shewchuk's adaptive stages B and C: exact sign or undecided, deciding most hard cases
    decided = 0
    for a, b, c, d in cases:
        coords = (*a, *b, *c, *d)
        permanent = kernels._orient3d_filter(*coords)[2]
        sign = kernels._orient3d_adapt(*coords, permanent)
        if sign != kernels._UNKNOWN:
            decided += 1
            assert sign == exact_orient3d(a, b, c, d)
    assert decided > 250
    for a, b, c, _ in cases[:100]:
        want = exact_orient2d(a[:2], b[:2], c[:2])
        assert kernels._orient2d_expansion(a[0], a[1], b[0], b[1], c[0], c[1]) == want


def test_orient3d_mixed_magnitudes_per_axis(rng):
    # x near 1e300, y near 1e-300, z near 1: each axis is scaled on its own in the fallback
    factors = np.array([1e300, 1e-300, 1.0])
    cases = []
    for a, b, c, d in coplanar_cases(rng, 200, 1.0, ulps=1):
        cases.append((a * factors, b * factors, c * factors, d * factors))
    _, want = check_orient3d(cases)
    assert np.count_nonzero(want) > 50


def test_orient3d_tiny_differences_near_large_coordinates(rng):
    # four points within a few ulps of one point near 1e6: differences are exact and tiny
    cases = []
    for _ in range(200):
        base = rng.uniform(-1, 1, 3) * 1e6
        pts = []
        for _ in range(4):
            p = base.copy()
            for axis in range(3):
                for _ in range(rng.integers(0, 4)):
                    p[axis] = np.nextafter(p[axis], np.inf if rng.random() < 0.5 else -np.inf)
            pts.append(p)
        cases.append(tuple(pts))
    check_orient3d(cases)


# one ulp off a face in the plane y = 0 is y = 5e-324: subnormal coordinates next to ones
# near 1 used to lose their bits in the fallback's per-axis scaling (orient3d answered 0)
_WIDE_VALUES = [0.0, 5e-324, 1e-320, 1e-310, 2.0**-1022, 3 * 2.0**-1021, 1e-300, 2.0**-600,
                0.25, 0.5, 0.75, 1.0, float(np.nextafter(1.0, 2.0)), 3.0, 1e10, 1e300]


def test_orient3d_subnormal_next_to_normal_coordinates():
    a, b, c = np.eye(3)
    assert exact_orient3d(a, b, c, [0.5, 5e-324, 0.5]) == -1
    assert kernels.orient3d(a, b, c, np.array([0.5, 5e-324, 0.5])) == -1
    assert kernels.orient3d(a, b, c, np.array([0.5, -5e-324, 0.5])) == 1


def test_orient3d_and_orient2d_over_every_range_of_magnitudes(rng):
    values = np.array(_WIDE_VALUES)
    cases = []
    for _ in range(3000):
        points = rng.choice(values, (4, 3)) * rng.choice([1.0, 1.0, -1.0], (4, 3))
        if rng.random() < 0.5:  # d shares a's x and y: many determinants near zero
            points[3, :2] = points[0, :2]
        cases.append(tuple(points))
    check_orient3d(cases)
    a, b, c = (np.array([case[i][:2] for case in cases]) for i in range(3))
    want = [exact_orient2d(*(case[i][:2] for i in range(3))) for case in cases]
    np.testing.assert_array_equal(predicates.orient2d(a, b, c), want)


def test_orient2d_collinear_up_to_rounding(rng):
    for scale in (1.0, 1e6, 1e-300, 1e300):
        a = rng.uniform(-1, 1, (500, 2)) * scale
        b = rng.uniform(-1, 1, (500, 2)) * scale
        s = rng.uniform(-1, 2, (500, 1))
        c = a + s * (b - a)
        c[::2, 0] = np.nextafter(c[::2, 0], np.inf)
        got = predicates.orient2d(a, b, c)
        want = [exact_orient2d(*row) for row in zip(a, b, c, strict=True)]
        np.testing.assert_array_equal(got, want)
        if scale == 1.0:
            naive = np.sign(
                (a[:, 0] - c[:, 0]) * (b[:, 1] - c[:, 1])
                - (a[:, 1] - c[:, 1]) * (b[:, 0] - c[:, 0])
            )
            assert np.count_nonzero(naive != want) > 20
    # exact zeros and repeated points
    assert predicates.orient2d([0, 0], [1, 1], [3, 3]) == 0
    assert predicates.orient2d([0.1, 0.2], [0.1, 0.2], [5, 7]) == 0
    assert predicates.orient2d([0, 0], [1, 0], [0, 1]) == 1
    assert predicates.orient2d([0, 0], [0, 1], [1, 0]) == -1


finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@given(
    coords=st.lists(finite, min_size=9, max_size=9),
    s=st.floats(-2.0, 3.0),
    r=st.floats(-2.0, 3.0),
    exponent=st.integers(-300, 300),
    moves=st.lists(st.tuples(st.integers(0, 2), st.booleans()), max_size=3),
    repeat=st.sampled_from([None, 0, 1, 2]),
)
def test_orient3d_hypothesis_near_planar(coords, s, r, exponent, moves, repeat):
    scale = 10.0**exponent
    a, b, c = (np.array(coords[3 * i : 3 * i + 3]) * scale for i in range(3))
    d = a + s * (b - a) + r * (c - a)
    if not np.all(np.isfinite(d)):
        return
    for axis, up in moves:
        d[axis] = np.nextafter(d[axis], np.inf if up else -np.inf)
    if repeat is not None:
        d = (a, b, c)[repeat].copy()
    want = exact_orient3d(a, b, c, d)
    assert predicates.orient3d(a, b, c, d) == want
    # antisymmetry under swapping two points
    assert predicates.orient3d(b, a, c, d) == -want
    assert predicates.orient3d(a, b, d, c) == -want


@given(
    coords=st.lists(finite, min_size=4, max_size=4),
    s=st.floats(-2.0, 3.0),
    exponent=st.integers(-300, 300),
    up=st.sampled_from([None, True, False]),
)
def test_orient2d_hypothesis_near_collinear(coords, s, exponent, up):
    scale = 10.0**exponent
    a = np.array(coords[:2]) * scale
    b = np.array(coords[2:]) * scale
    c = a + s * (b - a)
    if not np.all(np.isfinite(c)):
        return
    if up is not None:
        c[1] = np.nextafter(c[1], np.inf if up else -np.inf)
    want = exact_orient2d(a, b, c)
    assert predicates.orient2d(a, b, c) == want
    assert predicates.orient2d(b, a, c) == -want


# ---- fixtures ---------------------------------------------------------------------------


def test_orient2d_fixture(fixtures_dir):
    rows = np.loadtxt(fixtures_dir / "predicates" / "orient2d.txt")
    assert rows.shape == (1000, 8)
    x, label = rows[:, 1:7], rows[:, 7]
    # the file's convention is Shewchuk's: its label equals the exact sign for every row
    exact = np.array([exact_orient2d(p[0:2], p[2:4], p[4:6]) for p in x])
    np.testing.assert_array_equal(label, exact)
    np.testing.assert_array_equal(predicates.orient2d(x[:, 0:2], x[:, 2:4], x[:, 4:6]), label)


def test_orient3d_fixture(fixtures_dir):
    rows = np.loadtxt(fixtures_dir / "predicates" / "orient3d.txt")
    assert rows.shape == (1000, 14)
    x, label = rows[:, 1:13], rows[:, 13]
    exact = np.array([exact_orient3d(p[0:3], p[3:6], p[6:9], p[9:12]) for p in x])
    np.testing.assert_array_equal(label, exact)
    got = predicates.orient3d(x[:, 0:3], x[:, 3:6], x[:, 6:9], x[:, 9:12])
    np.testing.assert_array_equal(got, label)


# ---- public API -------------------------------------------------------------------------


def test_api_shapes_and_broadcasting(rng):
    a = rng.standard_normal((7, 3))
    one = np.array([0.0, 0.0, 10.0])
    out = predicates.orient3d(a, [1, 0, 0], [0, 1, 0], one)
    assert out.shape == (7,) and out.dtype == np.int8
    full = predicates.orient3d(
        a, np.tile([1.0, 0, 0], (7, 1)), np.tile([0, 1.0, 0], (7, 1)), np.tile(one, (7, 1))
    )
    np.testing.assert_array_equal(out, full)
    single = predicates.orient3d([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, -1])
    assert np.ndim(single) == 0 and single == 1 and single.dtype == np.int8
    assert predicates.orient3d([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]) == -1
    assert predicates.orient3d(np.zeros((0, 3)), one, one, one).shape == (0,)
    assert predicates.orient2d(np.zeros((0, 2)), [0, 0], [1, 1]).shape == (0,)


@pytest.mark.parametrize(
    "args, name",
    [
        (([0, np.nan, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]), "a"),
        (([0, 0, 0], [1, 0, np.inf], [0, 1, 0], [0, 0, 1]), "b"),
        (([0, 0, 0], [1, 0, 0], [0, 1], [0, 0, 1]), "c"),
        (([0, 0, 0], [1, 0, 0], [0, 1, 0], "abc"), "d"),
        ((np.zeros((3, 3)), np.zeros((4, 3)), [0, 1, 0], [0, 0, 1]), "rows"),
    ],
)
def test_api_bad_input(args, name):
    with pytest.raises(ValueError, match=name):
        predicates.orient3d(*args)


def test_orient2d_bad_input():
    with pytest.raises(ValueError, match="c"):
        predicates.orient2d([0, 0], [1, 1], [0, np.nan])
    with pytest.raises(ValueError, match="a"):
        predicates.orient2d([0, 0, 0], [1, 1], [0, 1])


# ---- Simulation of Simplicity -----------------------------------------------------------


def sos_key(rank, axis):
    # Edelsbrunner & Muecke 1990: coordinate j = 1, 2, 3 of the point with index i moves by
    # eps ** 2 ** (3 i - j); only the order of the indices matters, so i = rank + 1.
    return 3 * (rank + 1) - (axis + 1)


def brute_force_sos(points, indices, bits=32):
    """Sign of det[[x y z 1]] of the perturbed points at eps = 2**-bits, exactly.

    Every entry is multiplied by N**2**12 with N = 2**bits (the perturbation of key k is
    N**-(2**k), k <= 11), so the determinant is a big integer of the same sign.
    """
    big = 2**12
    ranks = [int(r) for r in np.argsort(np.argsort(indices))]
    rows = []
    for p, rank in zip(points, ranks, strict=True):
        row = [
            int(Fraction(float(p[axis])) * 2 ** (bits * big))
            + 2 ** (bits * (big - 2 ** sos_key(rank, axis)))
            for axis in range(3)
        ]
        rows.append(row)
    value = det3([[rows[i][j] - rows[3][j] for j in range(3)] for i in range(3)])
    assert value != 0
    return 1 if value > 0 else -1


def test_sos_table_rederived():
    """The hard-coded term order and factors follow from enumerating the monomials."""
    cells = [(r, j) for r in range(4) for j in range(3)]
    sets = [
        s
        for size in range(4)
        for s in itertools.combinations(cells, size)
        if len({r for r, _ in s}) == size and len({j for _, j in s}) == size
    ]
    sets.sort(key=lambda s: sum(2 ** sos_key(r, j) for r, j in s))
    rng = np.random.default_rng(5)
    for row, s in zip(kernels.SOS_TERMS, sets, strict=False):
        kind, p, q, r, u, v, factor = (int(x) for x in row)
        assert kind == len(s)
        rest_rows = [i for i in range(4) if i not in {r_ for r_, _ in s}]
        rest_cols = [j for j in range(3) if j not in {j_ for _, j_ in s}]
        if kind == 1:
            assert [p, q, r] == rest_rows and [u, v] == rest_cols
        if kind == 2:
            assert [p, q] == rest_rows and [u] == rest_cols
        for _ in range(3):
            m = rng.integers(-9, 10, (4, 3))
            full = [[int(x) for x in row_] + [1] for row_ in m]
            for r_, j_ in s:
                full[r_] = [int(k == j_) for k in range(4)]
            coefficient = round(np.linalg.det(np.array(full, dtype=float)))
            if kind == 0:
                minor = round(np.linalg.det(m[:3] - m[3]))
            elif kind == 1:
                pp, qq, rr = m[p][[u, v]], m[q][[u, v]], m[r][[u, v]]
                minor = (pp[0] - rr[0]) * (qq[1] - rr[1]) - (pp[1] - rr[1]) * (qq[0] - rr[0])
            elif kind == 2:
                minor = m[p][u] - m[q][u]
            else:
                minor = 1
            assert coefficient == factor * minor
    assert kernels.SOS_TERMS[-1, 0] == 3  # the sequence ends with a nonzero constant


def degenerate_configurations(rng, n):
    """Small-integer points with many coincidences: coplanar, collinear, repeated."""
    for _ in range(n):
        values = rng.integers(-1, 2, (4, 3)).astype(float)
        kind = rng.integers(4)
        if kind == 1:
            values[3] = values[0]
        elif kind == 2:
            values[:, rng.integers(3)] = 0.0
        elif kind == 3:
            values[:] = values[0]
            values[1:, rng.integers(3)] += rng.integers(-1, 2, 3)
        indices = rng.choice(12, 4, replace=False)
        yield values, indices


def test_sos_against_brute_force(rng):
    count = 0
    for values, indices in degenerate_configurations(rng, 400):
        a, b, c, d = values
        ia, ib, ic, id_ = (int(i) for i in indices)
        got = kernels.orient3d_sos(a, ia, b, ib, c, ic, d, id_)
        assert got == brute_force_sos(values, indices)
        count += kernels.orient3d(a, b, c, d) == 0
    assert count > 200  # most cases are ties that only the symbolic rule decides


def test_sos_properties(rng):
    for values, indices in degenerate_configurations(rng, 300):
        pts = list(values)
        idx = [int(i) for i in indices]
        s = kernels.orient3d_sos(pts[0], idx[0], pts[1], idx[1], pts[2], idx[2], pts[3], idx[3])
        assert s in (-1, 1)
        plain = kernels.orient3d(*pts)
        if plain != 0:
            assert s == plain
        for perm in itertools.permutations(range(4)):
            parity = np.linalg.det(np.eye(4)[list(perm)])
            args = []
            for k in perm:
                args += [pts[k], idx[k]]
            assert kernels.orient3d_sos(*args) == round(parity) * s
    # the batched wrapper agrees
    cases = list(degenerate_configurations(rng, 50))
    pts = np.array([v for v, _ in cases])
    idx = np.array([i for _, i in cases])
    got = predicates.orient3d_sos(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3], idx)
    want = [brute_force_sos(v, i) for v, i in cases]
    np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="distinct"):
        predicates.orient3d_sos(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3], np.zeros((50, 4)))


def test_sos_near_degenerate_floats(rng):
    """SoS on floats that are coplanar only up to rounding: equals the exact sign or breaks
    the exact tie like the brute force."""
    for a, b, c, d in coplanar_cases(rng, 100, 1e3, ulps=int(rng.integers(0, 2))):
        indices = rng.choice(100, 4, replace=False)
        want_plain = exact_orient3d(a, b, c, d)
        got = kernels.orient3d_sos(
            a, int(indices[0]), b, int(indices[1]), c, int(indices[2]), d, int(indices[3])
        )
        if want_plain != 0:
            assert got == want_plain
        else:
            assert got == brute_force_sos(np.array([a, b, c, d]), indices, bits=160)
