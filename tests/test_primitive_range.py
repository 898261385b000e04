"""Cylinders, capsules and spheres at extreme magnitudes (issue 16, item 6): segment
crossings of a scene scaled by a power of two are those of the unscaled scene.

Oracle: the same scene at magnitude 1 (scaling by a power of two is exact, and the segment
parameter t does not depend on the scale).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom

_SHAPES = {
    "cylinder": lambda s: geom.Cylinder(np.array([0.0, 0, -1]) * s, np.array([0.5, 0.2, 1]) * s,
                                        0.7 * s),
    "capsule": lambda s: geom.Capsule(np.array([0.0, 0, -1]) * s, np.array([0.5, 0.2, 1]) * s,
                                      0.7 * s),
    "sphere": lambda s: geom.Sphere(np.array([0.1, -0.2, 0.3]) * s, 1.3 * s),
}


@pytest.mark.parametrize("kind", sorted(_SHAPES))
@settings(max_examples=25)
@given(exponent=st.integers(-1000, 1000))
def test_segments_of_scaled_scenes(kind, exponent):
    rng = np.random.default_rng(abs(exponent))
    starts = rng.uniform(-3, 3, (400, 3))
    ends = starts[::-1].copy()
    ends[:200] = -starts[:200] * rng.uniform(0.1, 1.0, (200, 1))  # toward the centre
    s = 2.0**exponent
    unit, scaled = _SHAPES[kind](1.0), _SHAPES[kind](s)
    expected = unit.intersect_segments(starts, ends)
    with np.errstate(all="raise"):  # no overflow in the NumPy parts (set-up, results)
        got = scaled.intersect_segments(starts * s, ends * s)
    assert expected.hit.sum() > 50
    np.testing.assert_array_equal(got.hit, expected.hit)
    np.testing.assert_allclose(got.t[got.hit], expected.t[got.hit], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got.normal[got.hit], expected.normal[got.hit], atol=1e-12)


@pytest.mark.parametrize("kind", sorted(_SHAPES))
@pytest.mark.parametrize("exponent", [-300, -280, 260, 300, 320])
def test_segments_in_the_former_overflow_band(kind, exponent):
    # 1e77 .. 1e100 and 1e-100 .. 1e-77: the radial quadratic overflowed or underflowed
    # there (missed crossings, t = NaN) before ball_interval rescaled beyond 2**+-64
    test_segments_of_scaled_scenes.hypothesis.inner_test(kind, exponent)
