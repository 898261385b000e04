"""Exact orientation predicates: a floating-point filter with an exact fallback.

Scalar kernels callable from other kernels:

- ``orient2d(ax, ay, bx, by, cx, cy) -> int`` in {-1, 0, 1}: the exact sign of
  ``(ax-cx)*(by-cy) - (ay-cy)*(bx-cx)`` (positive when a, b, c turn counter-clockwise).
- ``orient3d(a, b, c, d) -> int`` in {-1, 0, 1} for float64 arrays of shape (3,): the
  exact sign of ``det[a-d, b-d, c-d]`` (Shewchuk's convention: positive when d lies below
  the plane of a, b, c, seen counter-clockwise from above). ``orient3d_xyz`` takes the 12
  coordinates as scalars.
- ``orient3d_sos(a, ia, b, ib, c, ic, d, id) -> int`` in {-1, 1}: orient3d with ties broken
  by Simulation of Simplicity (Edelsbrunner & Muecke 1990) on distinct integer indices.
- ``orient3d_accurate(a, b, c, d) -> float``: the determinant to a relative error of about
  2**-40 (the exact expansion, rounded, where the filter is not that sure), for
  interpolation weights, never for decisions.

Method (Shewchuk, "Adaptive Precision Floating-Point Arithmetic and Fast Robust Geometric
Predicates", Discrete Comput. Geom. 18, 1997): the determinant is evaluated in floating
point together with the static error bound of the paper (``ccwerrboundA``,
``o3derrboundA``); when ``|det|`` exceeds the bound its sign is exact. Otherwise the sign is
computed exactly: first a cheap check whether every floating-point operation of the
determinant was exact (error-free transformations with zero tails; this settles small
integer and grid coordinates, where determinants are often exactly zero); for orient3d
then Shewchuk's adaptive stages B and C (exact determinant of the rounded differences,
then first-order tail corrections, each with the paper's error bound); finally expansion
arithmetic (two_sum, Dekker's split and two_product, scale_expansion and
fast_expansion_sum with zero elimination, all from section 2 of the paper; own
implementation). Only stages B-C and the expansion stage allocate a scratch buffer.

Notes
-----
The paper's bounds ignore underflow. A product that falls into the subnormal range has an
absolute error of at most 2**-1075, which is then multiplied by at most one coordinate
difference; the filter adds 2**-1020 * (1 + |adz| + |bdz| + |cdz|) to the bound (a margin of
about 2**50, kept in the normal range because subnormal arithmetic is slow), so it stays
valid for tiny inputs, which then go to the exact stages. The exact fallback first scales
each axis by a power of two so that the largest coordinate on it lies in [0.5, 1):
scaling a column of the determinant by a positive number keeps its sign, and it removes
overflow (coordinates near 1e300 are fine) and underflow of uniformly tiny inputs (near
1e-300). That fallback is exact when the scaling loses no bits and no partial product
underflows, which holds when on every axis each nonzero coordinate is at least about
2**-250 times the largest one on that axis among the points of the predicate; otherwise (a
subnormal coordinate next to one near 1, as one ulp off a face in a coordinate plane) the
sign comes from :func:`_determinant_sign_wide`, which keeps the exponents of its products
apart and is exact for every finite input whose coordinate differences are finite.

Cost per scalar orient3d call (benchmarks/bench_predicates.py on a shared 2-core machine,
varying with its load): about 20 ns when the filter decides (random input: always), about
40 ns when the float-exact stage does (exactly coplanar small integers), and about 0.75 us
in stages B-C (points coplanar only up to rounding).
"""

import math

import numpy as np

from geom._jit import njit

__all__ = [
    "orient2d",
    "orient3d",
    "orient3d_xyz",
    "orient3d_sos",
    "orient3d_accurate",
    "orient3d_accurate_xyz",
    "SOS_TERMS",
]

# Shewchuk 1997, section 4 / predicates.c exactinit(): epsilon = 2**-53, splitter = 2**27 + 1.
_EPSILON = 2.0**-53
_SPLITTER = 2.0**27 + 1.0
_CCW_ERRBOUND_A = (3.0 + 16.0 * _EPSILON) * _EPSILON
_O3D_ERRBOUND_A = (7.0 + 56.0 * _EPSILON) * _EPSILON
_O3D_ERRBOUND_B = (3.0 + 28.0 * _EPSILON) * _EPSILON
_O3D_ERRBOUND_C = (26.0 + 288.0 * _EPSILON) * _EPSILON * _EPSILON
_RESULT_ERRBOUND = (3.0 + 8.0 * _EPSILON) * _EPSILON
# Margin for subnormal products (each has absolute error <= 2**-1075), see Notes. It is
# itself a normal number (2**-1020 is far above what is needed): arithmetic on subnormal
# operands is very slow on x86, and this term is added on every call.
_UNDERFLOW_SLACK = 2.0**-1020
# Products at least this large have a representable Dekker tail (2**-1022 * 2**53 * 2**1).
_PRODUCT_MIN = 2.0**-968
_UNKNOWN = 2
_DIFFERENCE_MIN = 2.0**-250


# ---- error-free transformations (Shewchuk 1997, section 2) ------------------------------


@njit(inline="always")
def _two_sum(a, b):
    x = a + b
    b_virtual = x - a
    a_virtual = x - b_virtual
    b_roundoff = b - b_virtual
    a_roundoff = a - a_virtual
    return x, a_roundoff + b_roundoff


@njit(inline="always")
def _fast_two_sum(a, b):
    # requires |a| >= |b|
    x = a + b
    b_virtual = x - a
    return x, b - b_virtual


@njit(inline="always")
def _two_diff(a, b):
    x = a - b
    b_virtual = a - x
    a_virtual = x + b_virtual
    b_roundoff = b_virtual - b
    a_roundoff = a - a_virtual
    return x, a_roundoff + b_roundoff


@njit(inline="always")
def _split(a):
    c = _SPLITTER * a
    a_big = c - a
    a_hi = c - a_big
    return a_hi, a - a_hi


@njit(inline="always")
def _two_product_presplit(a, b, b_hi, b_lo):
    x = a * b
    a_hi, a_lo = _split(a)
    err1 = x - a_hi * b_hi
    err2 = err1 - a_lo * b_hi
    err3 = err2 - a_hi * b_lo
    return x, a_lo * b_lo - err3


@njit(inline="always")
def _exact_product(a, b):
    """a * b and whether it is exact (False also when it underflowed or overflowed)."""
    x = a * b
    if x == 0.0:
        return x, a == 0.0 or b == 0.0
    if not abs(x) >= _PRODUCT_MIN:  # subnormal range (or NaN): Dekker's tail is unreliable
        return x, False
    b_hi, b_lo = _split(b)
    y = _two_product_presplit(a, b, b_hi, b_lo)[1]
    return x, y == 0.0


@njit(inline="always")
def _exact_difference(a, b):
    x, y = _two_diff(a, b)
    return x, y == 0.0


@njit(inline="always")
def _exact_sum(a, b):
    x, y = _two_sum(a, b)
    return x, y == 0.0


# ---- expansion arithmetic (components nonoverlapping, increasing magnitude) ------------


# Expansions live in one scratch buffer ``buf`` and are passed as (offset, length): slicing
# views out of the buffer on every call costs far more than the arithmetic.


@njit
def _scale_expansion(buf, e, elen, b, h):
    """buf[h:] = buf[e:e+elen] * b (Shewchuk's scale_expansion_zeroelim); returns the length."""
    b_hi, b_lo = _split(b)
    q, hh = _two_product_presplit(buf[e], b, b_hi, b_lo)
    hlen = 0
    if hh != 0.0:
        buf[h + hlen] = hh
        hlen += 1
    for i in range(1, elen):
        product1, product0 = _two_product_presplit(buf[e + i], b, b_hi, b_lo)
        s, hh = _two_sum(q, product0)
        if hh != 0.0:
            buf[h + hlen] = hh
            hlen += 1
        q, hh = _fast_two_sum(product1, s)
        if hh != 0.0:
            buf[h + hlen] = hh
            hlen += 1
    if q != 0.0 or hlen == 0:
        buf[h + hlen] = q
        hlen += 1
    return hlen


@njit
def _expansion_sum(buf, e, elen, f, flen, h):
    """buf[h:] = e + f (Shewchuk's fast_expansion_sum_zeroelim); returns the length.

    The components of e and f are merged by increasing magnitude and accumulated into a
    running sum with two_sum, the error terms being emitted when nonzero. (Shewchuk uses
    fast_two_sum for the first step, where its precondition holds; two_sum gives the same
    pair.) h must not overlap e or f.
    """
    ei = 0
    fi = 0
    q = 0.0
    hlen = 0
    while ei < elen or fi < flen:
        if fi >= flen or (ei < elen and abs(buf[e + ei]) <= abs(buf[f + fi])):
            x = buf[e + ei]
            ei += 1
        else:
            x = buf[f + fi]
            fi += 1
        q, hh = _two_sum(q, x)
        if hh != 0.0:
            buf[h + hlen] = hh
            hlen += 1
    if q != 0.0 or hlen == 0:
        buf[h + hlen] = q
        hlen += 1
    return hlen


@njit
def _expansion_product(buf, e, elen, f, flen, h, scratch1, scratch2):
    """buf[h:] = e * f for a short f (a few components); returns the length."""
    hlen = _scale_expansion(buf, e, elen, buf[f], h)
    for i in range(1, flen):
        tlen = _scale_expansion(buf, e, elen, buf[f + i], scratch1)
        slen = _expansion_sum(buf, h, hlen, scratch1, tlen, scratch2)
        for k in range(slen):
            buf[h + k] = buf[scratch2 + k]
        hlen = slen
    return hlen


@njit(inline="always")
def _difference(buf, x, y, h):
    """buf[h:] = x - y exactly, one or two components; returns the length."""
    hi, lo = _two_diff(x, y)
    if lo != 0.0:
        buf[h] = lo
        buf[h + 1] = hi
        return 2
    buf[h] = hi
    return 1


@njit(inline="always")
def _expansion_sign(buf, e, elen):
    top = buf[e + elen - 1]
    return int(top > 0.0) - int(top < 0.0)


@njit
def _minor2(buf, x, xlen, y, ylen, z, zlen, w, wlen, h, scratch):
    """buf[h:] = x*y - z*w for short expansions; scratch: 96 free slots. Returns the length."""
    p = scratch
    q = scratch + 16
    plen = _expansion_product(buf, x, xlen, y, ylen, p, scratch + 32, scratch + 64)
    qlen = _expansion_product(buf, z, zlen, w, wlen, q, scratch + 32, scratch + 64)
    for i in range(qlen):
        buf[q + i] = -buf[q + i]
    return _expansion_sum(buf, p, plen, q, qlen, h)


@njit(inline="always")
def _axis_exponent(v0, v1, v2, v3):
    """Exponent e with max |v| in [2**(e-1), 2**e) (0 when all are zero)."""
    m = max(max(abs(v0), abs(v1)), max(abs(v2), abs(v3)))
    if m == 0.0:
        return 0
    return math.frexp(m)[1]


# ---- the exact sign for any range of magnitudes ----------------------------------------
#
# The expansion stages scale each axis so that its largest coordinate lies in [0.5, 1). That
# is exact, and keeps every partial product a normal float, while the coordinates of one axis
# span less than about 2**750; a subnormal coordinate next to one near 1 (a point one ulp off
# a face in the plane y = 0 has y = 5e-324) loses bits when scaled, and products of such tiny
# components underflow. For those inputs the determinant is evaluated as a sum of monomials
# (products of one component of each row's exact difference), each written as a product of
# frexp mantissas (an expansion of at most four components in [2**-162, 1), never tiny) times
# a power of two kept apart as an integer exponent. The monomials are added from the largest
# exponent down; once the running sum is nonzero and larger than all the monomials left can
# be together, its sign is the determinant's. Nothing is rounded, so the sign is exact for
# any finite inputs whose differences are finite.

# (columns of rows 0, 1, 2 and the permutation's sign) for the 3 x 3 and 2 x 2 determinants
_PERMUTATIONS3 = np.array([[0, 1, 2, 1], [1, 2, 0, 1], [2, 0, 1, 1],
                           [0, 2, 1, -1], [1, 0, 2, -1], [2, 1, 0, -1]], dtype=np.int64)
_PERMUTATIONS2 = np.array([[0, 1, 0, 1], [1, 0, 0, -1]], dtype=np.int64)


@njit
def _determinant_sign_wide(points, permutations):
    """Exact sign of det[p_0 - p_k, ..., p_(k-1) - p_k] for ``points (k + 1, k)`` (k = 2 or
    3), for any magnitudes; each entry is the exact two-float difference of _two_diff."""
    k = points.shape[1]
    entries = np.empty((2, k, k))  # heads, tails
    for r in range(k):
        for c in range(k):
            entries[0, r, c], entries[1, r, c] = _two_diff(points[r, c], points[k, c])
    n = permutations.shape[0] << k
    exponents = np.empty(n, dtype=np.int64)
    parts = np.zeros((n, 4))
    lengths = np.zeros(n, dtype=np.int64)
    buf = np.empty(8)
    factors = np.empty(k)
    count = 0
    for p in range(permutations.shape[0]):
        for choice in range(1 << k):
            exponent = 0
            for r in range(k):
                factors[r] = entries[(choice >> r) & 1, r, permutations[p, r]]
                exponent += math.frexp(factors[r])[1]
            if np.any(factors == 0.0):
                continue
            # the product of the k mantissas (each in [0.5, 1)) as an expansion
            buf[0] = math.frexp(factors[0])[0] * permutations[p, 3]
            length = 1
            for r in range(1, k):
                length = _scale_expansion(buf, 0, length, math.frexp(factors[r])[0], 4)
                for i in range(length):
                    buf[i] = buf[4 + i]
            exponents[count] = exponent
            lengths[count] = length
            for i in range(length):
                parts[count, i] = buf[i]
            count += 1
    order = np.argsort(-exponents[:count], kind="mergesort")
    size = 4 * n + 1  # the sum's, the monomial's and the new sum's regions
    total = np.empty(3 * size)
    total[0] = 0.0
    total_len = 1
    base = 0  # the running sum's value is total * 2**base
    for j in range(count):
        m = order[j]
        s = exponents[m]
        top = total[total_len - 1]
        if top == 0.0:
            base = s
        elif s < base:
            # what is left is below (count - j) * 2**s < 2**(s + 7); the sum exceeds
            # |top| (1 - 2**-52) > 2**(frexp(top) - 2) times 2**base
            if math.frexp(top)[1] - 2 + base >= s + 7:
                break
            for i in range(total_len):  # scaled up by less than 2**9: exact, finite
                total[i] = math.ldexp(total[i], base - s)
            base = s
        for i in range(lengths[m]):
            total[size + i] = parts[m, i]
        new_len = _expansion_sum(total, 0, total_len, size, lengths[m], 2 * size)
        for i in range(new_len):
            total[i] = total[2 * size + i]
        total_len = new_len
    top = total[total_len - 1]
    return int(top > 0.0) - int(top < 0.0)


@njit
def _lossless_axis(values, e):
    """Whether scaling every value by 2**-e is exact and leaves no nonzero value tiny."""
    for v in values:
        if v != 0.0:
            scaled = math.ldexp(v, -e)
            if math.ldexp(scaled, e) != v or abs(scaled) < _DIFFERENCE_MIN:
                return False
    return True


# ---- orient2d ---------------------------------------------------------------------------


@njit(inline="always")
def _orient2d_if_float_exact(ax, ay, bx, by, cx, cy):
    """The sign when every float operation of the determinant is exact, else _UNKNOWN.

    Cheap second stage for inputs such as small integers or grid coordinates, where the
    determinant is often exactly zero and the error bound can never decide.
    """
    acx, ok1 = _exact_difference(ax, cx)
    bcy, ok2 = _exact_difference(by, cy)
    acy, ok3 = _exact_difference(ay, cy)
    bcx, ok4 = _exact_difference(bx, cx)
    if not (ok1 and ok2 and ok3 and ok4):
        return _UNKNOWN
    left, ok1 = _exact_product(acx, bcy)
    right, ok2 = _exact_product(acy, bcx)
    det, ok3 = _exact_difference(left, right)
    if not (ok1 and ok2 and ok3):
        return _UNKNOWN
    return int(det > 0.0) - int(det < 0.0)


@njit
def _orient2d_exact(ax, ay, bx, by, cx, cy):
    sign = _orient2d_if_float_exact(ax, ay, bx, by, cx, cy)
    if sign != _UNKNOWN:
        return sign
    return _orient2d_expansion(ax, ay, bx, by, cx, cy)


@njit
def _orient2d_expansion(ax, ay, bx, by, cx, cy):
    ex = _axis_exponent(ax, bx, cx, 0.0)
    ey = _axis_exponent(ay, by, cy, 0.0)
    if not (_lossless_axis((ax, bx, cx), ex) and _lossless_axis((ay, by, cy), ey)):
        return _orient2d_wide(ax, ay, bx, by, cx, cy)
    ax = math.ldexp(ax, -ex)
    bx = math.ldexp(bx, -ex)
    cx = math.ldexp(cx, -ex)
    ay = math.ldexp(ay, -ey)
    by = math.ldexp(by, -ey)
    cy = math.ldexp(cy, -ey)
    buf = np.empty(160)
    # differences at 0, 2, 4, 6; the determinant at 8 (<= 16); scratch at 64
    acx_len = _difference(buf, ax, cx, 0)
    bcx_len = _difference(buf, bx, cx, 2)
    acy_len = _difference(buf, ay, cy, 4)
    bcy_len = _difference(buf, by, cy, 6)
    det_len = _minor2(buf, 0, acx_len, 6, bcy_len, 4, acy_len, 2, bcx_len, 8, 64)
    return _expansion_sign(buf, 8, det_len)


@njit
def _orient2d_wide(ax, ay, bx, by, cx, cy):
    """:func:`orient2d`'s exact sign by :func:`_determinant_sign_wide` (rows a - c, b - c)."""
    return _determinant_sign_wide(np.array([[ax, ay], [bx, by], [cx, cy]]), _PERMUTATIONS2)


@njit
def orient2d(ax, ay, bx, by, cx, cy):
    """Exact sign of ``(ax-cx)*(by-cy) - (ay-cy)*(bx-cx)``.

    Returns
    -------
    int
        1 when a, b, c are counter-clockwise, -1 clockwise, 0 collinear.
    """
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    # Shewchuk 1997, orient2d: |error| <= ccwerrboundA * (|detleft| + |detright|)
    errbound = _CCW_ERRBOUND_A * (abs(detleft) + abs(detright)) + _UNDERFLOW_SLACK
    if det > errbound:
        return 1
    if -det > errbound:
        return -1
    return _orient2d_exact(ax, ay, bx, by, cx, cy)


# ---- orient3d ---------------------------------------------------------------------------


@njit(inline="always")
def _orient3d_if_float_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """(sign, det) when every float operation of the determinant is exact, else _UNKNOWN."""
    adx, ok1 = _exact_difference(ax, dx)
    bdx, ok2 = _exact_difference(bx, dx)
    cdx, ok3 = _exact_difference(cx, dx)
    ady, ok4 = _exact_difference(ay, dy)
    bdy, ok5 = _exact_difference(by, dy)
    cdy, ok6 = _exact_difference(cy, dy)
    adz, ok7 = _exact_difference(az, dz)
    bdz, ok8 = _exact_difference(bz, dz)
    cdz, ok9 = _exact_difference(cz, dz)
    if not (ok1 and ok2 and ok3 and ok4 and ok5 and ok6 and ok7 and ok8 and ok9):
        return _UNKNOWN, 0.0
    p1, ok1 = _exact_product(bdx, cdy)
    p2, ok2 = _exact_product(cdx, bdy)
    p3, ok3 = _exact_product(cdx, ady)
    p4, ok4 = _exact_product(adx, cdy)
    p5, ok5 = _exact_product(adx, bdy)
    p6, ok6 = _exact_product(bdx, ady)
    if not (ok1 and ok2 and ok3 and ok4 and ok5 and ok6):
        return _UNKNOWN, 0.0
    m1, ok1 = _exact_difference(p1, p2)
    m2, ok2 = _exact_difference(p3, p4)
    m3, ok3 = _exact_difference(p5, p6)
    t1, ok4 = _exact_product(adz, m1)
    t2, ok5 = _exact_product(bdz, m2)
    t3, ok6 = _exact_product(cdz, m3)
    if not (ok1 and ok2 and ok3 and ok4 and ok5 and ok6):
        return _UNKNOWN, 0.0
    s12, ok1 = _exact_sum(t1, t2)
    det, ok2 = _exact_sum(s12, t3)
    if not (ok1 and ok2):
        return _UNKNOWN, 0.0
    return int(det > 0.0) - int(det < 0.0), det


@njit
def _orient3d_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """Exact sign of the determinant, and its value rounded (to a few ulps)."""
    sign, det = _orient3d_if_float_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)
    if sign != _UNKNOWN:
        return sign, det
    return _orient3d_expansion(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)


@njit
def _orient3d_expansion(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """Sign and rounded value of the determinant by expansion arithmetic (the sign by
    :func:`_determinant_sign_wide` where scaling an axis would lose bits)."""
    ex = _axis_exponent(ax, bx, cx, dx)
    ey = _axis_exponent(ay, by, cy, dy)
    ez = _axis_exponent(az, bz, cz, dz)
    wide = not (_lossless_axis((ax, bx, cx, dx), ex) and _lossless_axis((ay, by, cy, dy), ey)
                and _lossless_axis((az, bz, cz, dz), ez))
    buf = np.empty(720)
    # differences of a, b, c from d at 6*point + 2*axis (two slots each), lengths in lens
    lens = np.empty(9, dtype=np.int64)
    for k in range(3):
        if k == 0:
            px, py, pz = ax, ay, az
        elif k == 1:
            px, py, pz = bx, by, bz
        else:
            px, py, pz = cx, cy, cz
        lens[3 * k] = _difference(buf, math.ldexp(px, -ex), math.ldexp(dx, -ex), 6 * k)
        lens[3 * k + 1] = _difference(buf, math.ldexp(py, -ey), math.ldexp(dy, -ey), 6 * k + 2)
        lens[3 * k + 2] = _difference(buf, math.ldexp(pz, -ez), math.ldexp(dz, -ez), 6 * k + 4)
    scratch = 32  # 96 slots
    minor = 128  # <= 16
    term = 144  # <= 64
    s1 = 208
    s2 = 272
    total = 336  # <= 192
    total_next = 528
    total_len = 1
    buf[total] = 0.0
    # det = adz*(bdx*cdy - bdy*cdx) + bdz*(cdx*ady - cdy*adx) + cdz*(adx*bdy - ady*bdx)
    # with rows (p, q, r) cycling through (a, b, c): term = pz * (qx*ry - qy*rx)
    for p in range(3):
        q = (p + 1) % 3
        r = (p + 2) % 3
        mlen = _minor2(
            buf,
            6 * q, lens[3 * q],
            6 * r + 2, lens[3 * r + 1],
            6 * q + 2, lens[3 * q + 1],
            6 * r, lens[3 * r],
            minor, scratch,
        )  # fmt: skip
        tlen = _expansion_product(buf, minor, mlen, 6 * p + 4, lens[3 * p + 2], term, s1, s2)
        nlen = _expansion_sum(buf, total, total_len, term, tlen, total_next)
        for i in range(nlen):
            buf[total + i] = buf[total_next + i]
        total_len = nlen
    value = 0.0
    for i in range(total_len):  # nonoverlapping, increasing: summing upwards is accurate
        value += buf[total + i]
    value = math.ldexp(value, ex + ey + ez)
    if wide:
        return _orient3d_wide(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz), value
    return _expansion_sign(buf, total, total_len), value


@njit
def _orient3d_wide(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """orient3d's exact sign by :func:`_determinant_sign_wide` (rows a - d, b - d, c - d)."""
    points = np.array([[ax, ay, az], [bx, by, bz], [cx, cy, cz], [dx, dy, dz]])
    return _determinant_sign_wide(points, _PERMUTATIONS3)


@njit(inline="always")
def _orient3d_filter(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """Floating-point determinant and its error bound (Shewchuk 1997, orient3d)."""
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy
    adz = az - dz
    bdz = bz - dz
    cdz = cz - dz
    bdxcdy = bdx * cdy
    cdxbdy = cdx * bdy
    cdxady = cdx * ady
    adxcdy = adx * cdy
    adxbdy = adx * bdy
    bdxady = bdx * ady
    det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady)
    abs_adz = abs(adz)
    abs_bdz = abs(bdz)
    abs_cdz = abs(cdz)
    permanent = (
        (abs(bdxcdy) + abs(cdxbdy)) * abs_adz
        + (abs(cdxady) + abs(adxcdy)) * abs_bdz
        + (abs(adxbdy) + abs(bdxady)) * abs_cdz
    )
    errbound = _O3D_ERRBOUND_A * permanent + _UNDERFLOW_SLACK * (1.0 + abs_adz + abs_bdz + abs_cdz)
    return det, errbound, permanent


@njit(inline="always")
def _tiny(x):
    return x != 0.0 and abs(x) < _DIFFERENCE_MIN


@njit(inline="always")
def _no_tiny(v0, v1, v2, v3, v4, v5, v6, v7, v8):
    """No nonzero value below 2**-250: then no partial product of three (with the 2**-212
    of two Dekker tails) falls below 2**-968, where Dekker's tails stay exact."""
    return not (
        _tiny(v0) or _tiny(v1) or _tiny(v2) or _tiny(v3) or _tiny(v4)
        or _tiny(v5) or _tiny(v6) or _tiny(v7) or _tiny(v8)
    )  # fmt: skip


@njit
def _orient3d_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, permanent):
    """Stages B and C of Shewchuk's orient3dadapt: a sign, or _UNKNOWN.

    Stage B: the determinant of the rounded differences, exactly (expansions of at most
    24 components), with error bound o3derrboundB * permanent for the neglected difference
    tails. If every tail is zero that determinant is the exact one. Stage C: the first-order
    tail corrections in floating point, bound o3derrboundC * permanent + resulterrbound *
    |det|. Each bound also gets an underflow margin (see the module Notes; twice the
    filter's, still about 2**50 times what the larger number of products needs). Overflow
    makes the values non-finite, and non-finite values never pass a bound.
    """
    adx = ax - dx
    ady = ay - dy
    adz = az - dz
    bdx = bx - dx
    bdy = by - dy
    bdz = bz - dz
    cdx = cx - dx
    cdy = cy - dy
    cdz = cz - dz
    slack = 2.0 * _UNDERFLOW_SLACK * (1.0 + abs(adz) + abs(bdz) + abs(cdz))
    buf = np.empty(256)
    buf[0], buf[1], buf[2], buf[3], buf[4] = adx, ady, adz, bdx, bdy
    buf[5], buf[6], buf[7], buf[8] = bdz, cdx, cdy, cdz
    scratch = 16  # 96 slots
    minor = 112
    t0 = 128
    t1 = 144
    t2 = 160
    t01 = 176
    fin = 208
    # adz*(bdx*cdy - bdy*cdx) + bdz*(cdx*ady - cdy*adx) + cdz*(adx*bdy - ady*bdx)
    m = _minor2(buf, 3, 1, 7, 1, 4, 1, 6, 1, minor, scratch)
    l0 = _scale_expansion(buf, minor, m, adz, t0)
    m = _minor2(buf, 6, 1, 1, 1, 7, 1, 0, 1, minor, scratch)
    l1 = _scale_expansion(buf, minor, m, bdz, t1)
    m = _minor2(buf, 0, 1, 4, 1, 1, 1, 3, 1, minor, scratch)
    l2 = _scale_expansion(buf, minor, m, cdz, t2)
    l01 = _expansion_sum(buf, t0, l0, t1, l1, t01)
    lfin = _expansion_sum(buf, t01, l01, t2, l2, fin)
    det = 0.0
    for i in range(lfin):
        det += buf[fin + i]
    errbound = _O3D_ERRBOUND_B * permanent + slack
    if det > errbound:
        return 1
    if -det > errbound:
        return -1
    adxtail = _two_diff(ax, dx)[1]
    adytail = _two_diff(ay, dy)[1]
    adztail = _two_diff(az, dz)[1]
    bdxtail = _two_diff(bx, dx)[1]
    bdytail = _two_diff(by, dy)[1]
    bdztail = _two_diff(bz, dz)[1]
    cdxtail = _two_diff(cx, dx)[1]
    cdytail = _two_diff(cy, dy)[1]
    cdztail = _two_diff(cz, dz)[1]
    if (
        adxtail == 0.0
        and adytail == 0.0
        and adztail == 0.0
        and bdxtail == 0.0
        and bdytail == 0.0
        and bdztail == 0.0
        and cdxtail == 0.0
        and cdytail == 0.0
        and cdztail == 0.0
        and abs(det) < math.inf
        and permanent < math.inf
        and _no_tiny(adx, ady, adz, bdx, bdy, bdz, cdx, cdy, cdz)
    ):
        # exact: the differences were exact, and no product was small enough to underflow
        return _expansion_sign(buf, fin, lfin)
    errbound = _O3D_ERRBOUND_C * permanent + _RESULT_ERRBOUND * abs(det) + slack
    det += (
        (
            adz * ((bdx * cdytail + cdy * bdxtail) - (bdy * cdxtail + cdx * bdytail))
            + adztail * (bdx * cdy - bdy * cdx)
        )
        + (
            bdz * ((cdx * adytail + ady * cdxtail) - (cdy * adxtail + adx * cdytail))
            + bdztail * (cdx * ady - cdy * adx)
        )
        + (
            cdz * ((adx * bdytail + bdy * adxtail) - (ady * bdxtail + bdx * adytail))
            + cdztail * (adx * bdy - ady * bdx)
        )
    )
    if det > errbound:
        return 1
    if -det > errbound:
        return -1
    return _UNKNOWN


@njit
def orient3d_xyz(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """:func:`orient3d` on 12 scalar coordinates."""
    det, errbound, permanent = _orient3d_filter(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)
    if det > errbound:
        return 1
    if -det > errbound:
        return -1
    sign = _orient3d_if_float_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)[0]
    if sign != _UNKNOWN:
        return sign
    sign = _orient3d_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, permanent)
    if sign != _UNKNOWN:
        return sign
    return _orient3d_expansion(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)[0]


@njit(inline="always")
def orient3d(a, b, c, d):
    """Exact sign of ``det[a-d, b-d, c-d]`` for float64 arrays of shape (3,).

    Returns
    -------
    int
        1 when d lies below the plane of a, b, c (a, b, c counter-clockwise seen from
        above), -1 above, 0 when the four points are coplanar.
    """
    return orient3d_xyz(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], d[0], d[1], d[2])


# relative accuracy that orient3d_accurate guarantees before it falls back to the exact sum
_ACCURATE = 2.0**-40


@njit
def orient3d_accurate(a, b, c, d):
    """``det[a-d, b-d, c-d]`` to a relative error of about 2**-40 or better.

    The floating-point value is returned when its error bound allows; otherwise the exact
    expansion is computed and rounded (a few ulps). Exactly 0 only for coplanar points.
    For interpolation weights (e.g. where a segment crosses a sliver's plane).
    """
    return orient3d_accurate_xyz(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], d[0],
                                 d[1], d[2])


@njit
def orient3d_accurate_xyz(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """:func:`orient3d_accurate` on 12 scalar coordinates."""
    det, errbound, _ = _orient3d_filter(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)
    if errbound <= _ACCURATE * abs(det):
        return det
    return _orient3d_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)[1]


# ---- Simulation of Simplicity -----------------------------------------------------------
#
# Edelsbrunner & Muecke, "Simulation of Simplicity", ACM TOG 9(1), 1990: coordinate j
# (x, y, z = 1, 2, 3) of the point with index i moves by eps**(2**(3*i - j)). With the
# four points sorted by index into the rows of M = [[x y z 1]], the perturbed det(M) is a
# polynomial in eps whose terms, by decreasing magnitude, have the coefficients below
# (a coefficient is det(M) with some rows replaced by unit vectors e_j):
#   kind 0: det(M) itself = orient3d(P0, P1, P2, P3);
#   kind 1: factor * orient2d(Pp, Pq, Pr) on the axes (u, v) (a 3x3 minor of M);
#   kind 2: factor * sign(Pp[u] - Pq[u]) (a 2x2 minor);
#   kind 3: factor (a constant, which ends the sequence).
# Rows are (kind, p, q, r, u, v, factor). The order and the factors were derived by
# enumerating all admissible monomials; tests/test_predicates.py re-derives the sign by
# evaluating the perturbed determinant exactly at a tiny rational eps.
SOS_TERMS = np.array(
    [
        (0, 0, 1, 2, 0, 0, 1),
        (1, 1, 2, 3, 0, 1, 1),
        (1, 1, 2, 3, 0, 2, -1),
        (1, 1, 2, 3, 1, 2, 1),
        (1, 0, 2, 3, 0, 1, -1),
        (2, 2, 3, 0, 0, 0, 1),
        (2, 2, 3, 0, 1, 0, -1),
        (1, 0, 2, 3, 0, 2, 1),
        (2, 2, 3, 0, 0, 0, -1),
        (2, 2, 3, 0, 2, 0, 1),
        (1, 0, 2, 3, 1, 2, -1),
        (2, 2, 3, 0, 1, 0, 1),
        (2, 2, 3, 0, 2, 0, -1),
        (1, 0, 1, 3, 0, 1, 1),
        (2, 1, 3, 0, 0, 0, -1),
        (2, 1, 3, 0, 1, 0, 1),
        (2, 0, 3, 0, 0, 0, 1),
        (3, 0, 0, 0, 0, 0, 1),
    ],
    dtype=np.int64,
)


@njit
def orient3d_sos(a, ia, b, ib, c, ic, d, id):
    """:func:`orient3d` with Simulation of Simplicity: never 0 for distinct indices.

    Parameters
    ----------
    a, b, c, d : (3,) float64
        The points.
    ia, ib, ic, id : int
        Their distinct symbolic indices; a smaller index means a larger perturbation.

    Returns
    -------
    int
        ``orient3d(a, b, c, d)`` when that is nonzero, else the sign of the determinant of
        the perturbed points (-1 or 1). Swapping two points together with their indices
        flips the result, so every caller sees one consistent perturbed configuration.
    """
    sign = orient3d(a, b, c, d)
    if sign != 0:
        return sign
    # rank of each point among the four indices, and the parity of that permutation
    ra = int(ib < ia) + int(ic < ia) + int(id < ia)
    rb = int(ia < ib) + int(ic < ib) + int(id < ib)
    rc = int(ia < ic) + int(ib < ic) + int(id < ic)
    rd = int(ia < id) + int(ib < id) + int(ic < id)
    inversions = (
        int(ra > rb) + int(ra > rc) + int(ra > rd) + int(rb > rc) + int(rb > rd) + int(rc > rd)
    )
    parity = 1 - 2 * (inversions % 2)
    rows = np.empty((4, 3))
    for j in range(3):
        rows[ra, j] = a[j]
        rows[rb, j] = b[j]
        rows[rc, j] = c[j]
        rows[rd, j] = d[j]
    for t in range(1, SOS_TERMS.shape[0]):
        kind = SOS_TERMS[t, 0]
        p = SOS_TERMS[t, 1]
        q = SOS_TERMS[t, 2]
        r = SOS_TERMS[t, 3]
        u = SOS_TERMS[t, 4]
        v = SOS_TERMS[t, 5]
        if kind == 1:
            s = orient2d(rows[p, u], rows[p, v], rows[q, u], rows[q, v], rows[r, u], rows[r, v])
        elif kind == 2:
            s = int(rows[p, u] > rows[q, u]) - int(rows[p, u] < rows[q, u])
        else:
            s = 1
        if s != 0:
            return parity * SOS_TERMS[t, 6] * s
    return parity  # not reached: the last term is a nonzero constant
