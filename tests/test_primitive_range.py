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


@pytest.mark.parametrize("kind", ["cylinder", "capsule"])
def test_parameters_and_queries_beyond_the_range_are_rejected(kind):
    make = {"cylinder": geom.Cylinder, "capsule": geom.Capsule}[kind]
    with pytest.raises(ValueError, match=r"start holds -1e\+308 at index \(0,\), outside"):
        make([-1e308, 0, 0], [1e308, 0, 0], 1.0)  # the axis length overflowed: NaN answers
    with pytest.raises(ValueError, match=r"end holds 1e\+308"):
        make([1.0, 0, 0], [1e308, 1, 0], 1.0)
    with pytest.raises(ValueError, match=r"radius holds 1e\+308"):
        make([0.0, 0, 0], [1.0, 0, 0], 1e308)
    shape = make([-4e307, 0, 0], [4e307, 0, 0], 4e307)  # the largest accepted magnitudes
    p = np.array([[0.0, 0.5, 0.0], [-4e307, 4e307, 0.0], [4e307, -4e307, 4e307]])
    for query in (shape.signed_distance, shape.normal):
        assert np.all(np.isfinite(query(p)))
    assert np.all(np.isfinite(shape.closest_point(p).point))
    assert np.all(np.isfinite(shape.bounds()))
    with pytest.raises(ValueError, match=r"points holds -1e\+308"):
        shape.signed_distance([[0.0, -1e308, 0.0]])
    with pytest.raises(ValueError, match=r"points holds"):
        shape.contains([[0.0, -1e308, 0.0]])
    with pytest.raises(ValueError, match=r"ends holds"):
        shape.intersect_segments([0.0, 0, 0], [1e308, 0, 0])


def test_sphere_and_box_parameters_beyond_the_range_are_rejected():
    with pytest.raises(ValueError, match="center holds"):
        geom.Sphere([1e308, 0, 0], 1.0)
    with pytest.raises(ValueError, match="half_extents holds"):
        geom.Box([0, 0, 0], [1e308, 1, 1])
    # tiny magnitudes are exact for the primitives: no lower limit
    r = 2.0**-990
    tiny = geom.Sphere([0, 0, 0], r)
    assert tiny.contains([r / 2, 0, 0]) and tiny.signed_distance([3 * r, 0, 0]) == 2 * r


# ---------------------------------------------------------------------------------------
# heightfields: the TriangleMesh range, exact power-of-two scaling inside it


def _terrain():
    x, z = np.meshgrid(np.arange(9.0), np.arange(7.0), indexing="ij")
    return np.sin(0.7 * x) * np.cos(0.5 * z) + 0.1 * x


@pytest.mark.parametrize("exponent", [-70, -40, 40, 90])
def test_heightfield_scaled_by_a_power_of_two(exponent):
    s = 2.0**exponent
    heights = _terrain()
    unit = geom.Heightfield(heights, spacing=(0.5, 0.75), origin=(-1.0, 0.25, -2.0))
    scaled = geom.Heightfield(heights * s, spacing=(0.5 * s, 0.75 * s),
                              origin=(-1.0 * s, 0.25 * s, -2.0 * s))
    rng = np.random.default_rng(5)
    points = rng.uniform([-1.5, -1.5, -2.5], [4.5, 2.5, 3.5], (300, 3))
    points = np.where(np.abs(points) < 2.0**-20, 2.0**-20, points)
    ends = points[::-1]
    np.testing.assert_array_equal(scaled.contains(points * s), unit.contains(points))
    np.testing.assert_allclose(scaled.signed_distance(points * s) / s,
                               unit.signed_distance(points), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(scaled.normal(points * s), unit.normal(points), atol=1e-9)
    got, expected = scaled.intersect_segments(points * s, ends * s), \
        unit.intersect_segments(points, ends)
    np.testing.assert_array_equal(got.hit, expected.hit)
    np.testing.assert_allclose(got.t[got.hit], expected.t[got.hit], rtol=1e-12, atol=1e-15)


def test_heightfield_beyond_the_range_is_rejected():
    heights = _terrain()
    with pytest.raises(ValueError, match=r"heights \+ origin\[1\] holds"):
        geom.Heightfield(heights * 1e40)
    with pytest.raises(ValueError, match="grid's x coordinates"):
        geom.Heightfield(heights, spacing=(1e31, 1.0))
    field = geom.Heightfield(heights)
    with pytest.raises(ValueError, match="points holds"):
        field.signed_distance([1.0, 1e35, 1.0])
    with pytest.raises(ValueError, match="below the supported scale"):
        geom.Heightfield(heights * 1e-40, spacing=(1e-40, 1e-40))
    with pytest.raises(ValueError, match="ends holds"):
        field.intersect_segments([1.0, 5.0, 1.0], [1.0, -1e200, 1.0])
