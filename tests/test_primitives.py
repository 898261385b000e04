"""Analytic primitives: Plane, Sphere, Box, Cylinder, Capsule.

Closed forms derived by hand for every query, then hypothesis properties from docs/contracts.md
(|signed_distance| = closest distance, contains = signed_distance < 0, closest point on
the surface, normal = finite-difference gradient, rigid-motion equivariance, first-crossing
properties of intersect_segments checked against dense sampling of contains).
"""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom
from geom.results import ClosestPoints, SegmentHits
from geom.testing.meshes import random_rotation
from geom.testing.oracles import box_first_hit_exact

SQRT2 = np.sqrt(2.0)
SQRT3 = np.sqrt(3.0)
KINDS = ["plane", "sphere", "box", "cylinder", "capsule"]


def assert_hits(hits, hit, t=None, point=None, normal=None):
    hits = SegmentHits(*(np.atleast_1d(np.asarray(f)) for f in hits))
    np.testing.assert_array_equal(hits.hit, hit)
    assert np.all(hits.index == -1)
    assert np.all(np.isinf(hits.t[~hits.hit]))
    assert np.all(np.isnan(hits.point[~hits.hit])) and np.all(np.isnan(hits.normal[~hits.hit]))
    if t is not None:
        np.testing.assert_allclose(hits.t[hits.hit], t, rtol=0, atol=1e-15)
    if point is not None:
        np.testing.assert_allclose(hits.point[hits.hit], point, rtol=0, atol=1e-15)
    if normal is not None:
        np.testing.assert_allclose(hits.normal[hits.hit], normal, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# Plane
# ---------------------------------------------------------------------------------------


def test_plane_closed_forms():
    plane = geom.Plane([0, 0, 1], [0, 0, 2])
    points = np.array([[3, 4, 3], [0, 0, -1], [5, -2, 1], [1, 1, 1 - 2**-53]])
    np.testing.assert_array_equal(plane.signed_distance(points), [2, -2, 0, -(2**-53)])
    np.testing.assert_array_equal(plane.contains(points), [False, True, False, True])
    closest = plane.closest_point(points)
    np.testing.assert_array_equal(closest.point, [[3, 4, 1], [0, 0, 1], [5, -2, 1], [1, 1, 1]])
    np.testing.assert_array_equal(closest.distance, [2, 2, 0, 2**-53])
    np.testing.assert_array_equal(closest.index, -1)
    np.testing.assert_array_equal(plane.normal(points), np.tile([0, 0, 1.0], (4, 1)))
    np.testing.assert_array_equal(plane.bounds(), [[-np.inf] * 3, [np.inf, np.inf, 1]])
    flipped = geom.Plane([0, 2, 0], [0, -1, 0])
    np.testing.assert_array_equal(flipped.bounds(), [[-np.inf, 2, -np.inf], [np.inf] * 3])
    assert np.all(np.isinf(geom.Plane([0, 0, 0], [1, 1, 0]).bounds()))
    tilted = geom.Plane([1, 1, 1], [1, 1, 1])
    np.testing.assert_allclose(tilted.signed_distance([0, 0, 0]), -SQRT3, rtol=1e-15)
    np.testing.assert_allclose(tilted.normal([5, 6, 7]), np.ones(3) / SQRT3, rtol=1e-15)


def test_plane_segments():
    plane = geom.Plane([0, 0, 1], [0, 0, 1])
    starts = [[0, 0, 3], [0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [2, 2, 1], [0, 0, 2],
              [0, 0, 0], [0, 0, 2]]
    ends = [[0, 0, -1], [4, 0, 2], [0, 0, 5], [0, 0, -5], [3, 0, 1], [2, 2, 1], [0, 0, 3],
            [0, 0, -1], [0, 0, 1]]
    hits = plane.intersect_segments(starts, ends)
    assert_hits(
        hits,
        [True, True, True, True, False, True, False, False, True],
        t=[0.5, 0.5, 0, 0, 0, 1],
        point=[[0, 0, 1], [2, 0, 1], [0, 0, 1], [0, 0, 1], [2, 2, 1], [0, 0, 1]],
        normal=np.tile([0, 0, 1.0], (6, 1)),
    )


# ---------------------------------------------------------------------------------------
# Sphere
# ---------------------------------------------------------------------------------------


def test_sphere_closed_forms():
    sphere = geom.Sphere([1, 2, 3], 2)
    points = np.array([[1, 2, 9], [1, 2, 3], [1, 3, 3], [3, 2, 3], [4, 6, 3]])
    np.testing.assert_array_equal(sphere.signed_distance(points), [4, -2, -1, 0, 3])
    np.testing.assert_array_equal(sphere.contains(points), [False, True, True, False, False])
    closest = sphere.closest_point(points)
    # the centre has the documented direction +x
    np.testing.assert_allclose(
        closest.point, [[1, 2, 5], [3, 2, 3], [1, 4, 3], [3, 2, 3], [1 + 1.2, 2 + 1.6, 3]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_array_equal(closest.distance, [4, 2, 1, 0, 3])
    np.testing.assert_allclose(
        sphere.normal(points), [[0, 0, 1], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0.6, 0.8, 0]],
        rtol=0, atol=1e-16,
    )
    np.testing.assert_allclose(sphere.bounds(), [[-1, 0, 1], [3, 4, 5]], rtol=0, atol=1e-13)
    lower, upper = sphere.bounds()
    assert np.all(lower <= [-1, 0, 1]) and np.all(upper >= [3, 4, 5])


def test_sphere_segments():
    sphere = geom.Sphere([0, 0, 0], 1)
    starts = [[-3, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [0.5, 0, 0], [2, 2, 2], [0, 1, -1],
              [0, 1, 0], [0, 0.2, 0], [-2, 0, 0], [3, 0, 0]]
    ends = [[3, 0, 0], [0, 0, 2], [2, 0, 0], [0, 0, 0], [0.5, 0.1, 0], [3, 3, 3], [0, 1, 1],
            [0, 1, 0], [0, 0.2, 0.1], [-1, 0, 0], [2, 0, 0]]
    hits = sphere.intersect_segments(starts, ends)
    assert_hits(
        hits,
        [True, True, True, True, False, False, True, True, False, True, False],
        t=[1 / 3, 0.5, 0, 0, 0.5, 0, 1],
        point=[[-1, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [-1, 0, 0]],
        normal=[[-1, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [-1, 0, 0]],
    )


def test_sphere_far_and_tiny():
    sphere = geom.Sphere([1e6, -1e6, 1e6], 1e-3)
    p = np.array([1e6 + 3e-3, -1e6, 1e6])
    assert sphere.signed_distance(p) == pytest.approx((p[0] - 1e6) - 1e-3, rel=1e-12)
    tiny = geom.Sphere([0, 0, 0], 1e-200)
    assert tiny.signed_distance([3e-200, 4e-200, 0]) == pytest.approx(4e-200, rel=1e-14)
    assert np.all(np.isfinite(tiny.normal([3e-200, 4e-200, 0])))
    huge = geom.Sphere([0, 0, 0], 1e200)
    assert huge.signed_distance([3e200, 4e200, 0]) == pytest.approx(4e200, rel=1e-14)


# ---------------------------------------------------------------------------------------
# Box
# ---------------------------------------------------------------------------------------


def test_box_closed_forms():
    box = geom.Box([0, 0, 0], [1, 2, 3])
    points = np.array(
        [
            [0, 0, 0],  # centre: ties between all faces -> +x (documented order)
            [0.5, 0, 0],
            [2, 0, 0],
            [2, 3, 0],  # outside an edge
            [2, 3, 4],  # outside a corner
            [1, 2, 3],  # on a corner
            [1, 0, 0],  # on a face
            [1, 2, 0],  # on an edge
            [0, 1.5, 2.5],  # inside, tie between +y and +z -> +y
            [-0.5, -1.75, 0],  # inside, nearest face -y
            [0, 0, -2.9],
        ]
    )
    np.testing.assert_allclose(
        box.signed_distance(points),
        [-1, -0.5, 1, SQRT2, SQRT3, 0, 0, 0, -0.5, -0.25, -0.1],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_array_equal(
        box.contains(points), [1, 1, 0, 0, 0, 0, 0, 0, 1, 1, 1]
    )
    closest = box.closest_point(points)
    np.testing.assert_allclose(
        closest.point,
        [[1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 2, 0], [1, 2, 3], [1, 2, 3], [1, 0, 0], [1, 2, 0],
         [0, 2, 2.5], [-0.5, -2, 0], [0, 0, -3]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(
        closest.distance, [1, 0.5, 1, SQRT2, SQRT3, 0, 0, 0, 0.5, 0.25, 0.1], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(
        box.normal(points),
        [[1, 0, 0], [1, 0, 0], [1, 0, 0], [1 / SQRT2, 1 / SQRT2, 0], [1 / SQRT3] * 3,
         [1 / SQRT3] * 3, [1, 0, 0], [1 / SQRT2, 1 / SQRT2, 0], [0, 1, 0], [0, -1, 0],
         [0, 0, -1]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(box.bounds(), [[-1, -2, -3], [1, 2, 3]], rtol=0, atol=1e-14)


def test_box_segments():
    box = geom.Box([0, 0, 0], [1, 2, 3])
    cases = [
        # start, end, t, point, normal  (None: a miss)
        ([-3, 0, 0], [3, 0, 0], 1 / 3, [-1, 0, 0], [-1, 0, 0]),
        ([0, 0, 0], [0, 0, 5], 0.6, [0, 0, 3], [0, 0, 1]),  # exit from inside
        ([1, 0, 0], [2, 0, 0], 0, [1, 0, 0], [1, 0, 0]),  # starts on the surface
        ([1, 0, 0], [0, 0, 0], 0, [1, 0, 0], [1, 0, 0]),
        ([1, 0, 0], [1, 1, 1], None, None, None),  # slides within the +x face
        ([1, 0, 0], [1, 5, 0], 0.4, [1, 2, 0], [1 / SQRT2, 1 / SQRT2, 0]),  # slides to the edge
        ([2, 3, 0], [0, 1, 0], 0.5, [1, 2, 0], [1 / SQRT2, 1 / SQRT2, 0]),  # through an edge
        ([1, 2.5, 0], [1, 0, 0], 0.2, [1, 2, 0], [1 / SQRT2, 1 / SQRT2, 0]),  # in a face plane
        ([1, -3, 0], [1, 3, 0], 1 / 6, [1, -2, 0], [1 / SQRT2, -1 / SQRT2, 0]),
        ([1, 0, 0], [1, 0, 0], 0, [1, 0, 0], [1, 0, 0]),  # zero length on the surface
        ([0.5, 0, 0], [0.5, 0, 0], None, None, None),  # zero length inside
        ([3, 4, 5], [-1, 0, 1], 0.5, [1, 2, 3], [1 / SQRT3] * 3),  # touches a corner
        ([3, 0, 0], [2, 2, 2], None, None, None),
        ([0, 3, 0], [2, 1, 0], 0.5, [1, 2, 0], [1 / SQRT2, 1 / SQRT2, 0]),  # grazes an edge
        ([-2, 0, 4], [2, 0, 4], None, None, None),
        ([0, 0, 0], [0.5, 0.5, 0.5], None, None, None),  # both ends inside
        ([-0.5, 0, 0], [2, 0, 0], 0.6, [1, 0, 0], [1, 0, 0]),
    ]
    starts = [c[0] for c in cases]
    ends = [c[1] for c in cases]
    hits = box.intersect_segments(starts, ends)
    expected = [c for c in cases if c[2] is not None]
    assert_hits(
        hits,
        [c[2] is not None for c in cases],
        t=[c[2] for c in expected],
        point=[c[3] for c in expected],
        normal=[c[4] for c in expected],
    )


def test_box_rotated_closed_forms():
    # the box's local x axis is world y, local y is world -x: world = center + R @ local
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    box = geom.Box([10, 0, 0], [1, 2, 3], rotation)
    # world (10, 1.5, 0) is local (1.5, 0, 0): 0.5 outside the local +x face (world +y)
    np.testing.assert_allclose(box.signed_distance([10, 1.5, 0]), 0.5, rtol=0, atol=1e-15)
    np.testing.assert_allclose(box.normal([10, 1.5, 0]), [0, 1, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(box.signed_distance([11.5, 0, 0]), -0.5, rtol=0, atol=1e-15)
    np.testing.assert_allclose(box.closest_point([11.5, 0, 0]).point, [12, 0, 0], atol=1e-15)
    np.testing.assert_allclose(box.bounds(), [[8, -1, -3], [12, 1, 3]], rtol=0, atol=1e-13)
    hits = box.intersect_segments([20, 0, 0], [0, 0, 0])
    assert hits.hit and hits.t == pytest.approx(0.4, abs=1e-15)
    np.testing.assert_allclose(hits.normal, [1, 0, 0], atol=1e-15)
    # a slightly non-orthonormal rotation is accepted and made exactly orthonormal
    tilted = geom.Box([0, 0, 0], [1, 1, 1], np.eye(3) + 1e-12)
    np.testing.assert_allclose(tilted.rotation.T @ tilted.rotation, np.eye(3), atol=1e-15)


# ---------------------------------------------------------------------------------------
# Cylinder
# ---------------------------------------------------------------------------------------


def test_cylinder_closed_forms():
    cylinder = geom.Cylinder([0, 0, -1], [0, 0, 1], 1)
    points = np.array(
        [
            [0, 0, 0],  # centre, on the axis: the cap and side are equidistant -> end cap
            [0.5, 0, 0],
            [2, 0, 0],
            [2, 0, 2],  # outside the rim: direction from the rim
            [0, 0, 3],
            [1, 0, 1],  # on the rim
            [0, 0, 1],  # on the end cap
            [1, 0, 0],  # on the side
            [0.2, 0, 0.9],
            [0, 0, -0.5],  # on the axis, nearer the start cap
            [0, 0.3, -0.95],
        ]
    )
    np.testing.assert_allclose(
        cylinder.signed_distance(points),
        [-1, -0.5, 1, SQRT2, 2, 0, 0, 0, -0.1, -0.5, -0.05],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_array_equal(
        cylinder.contains(points), [1, 1, 0, 0, 0, 0, 0, 0, 1, 1, 1]
    )
    closest = cylinder.closest_point(points)
    np.testing.assert_allclose(
        closest.point,
        [[0, 0, 1], [1, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1], [1, 0, 1], [0, 0, 1], [1, 0, 0],
         [0.2, 0, 1], [0, 0, -1], [0, 0.3, -1]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(
        cylinder.normal(points),
        [[0, 0, 1], [1, 0, 0], [1, 0, 0], [1 / SQRT2, 0, 1 / SQRT2], [0, 0, 1],
         [1 / SQRT2, 0, 1 / SQRT2], [0, 0, 1], [1, 0, 0], [0, 0, 1], [0, 0, -1], [0, 0, -1]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(cylinder.bounds(), [[-1, -1, -1], [1, 1, 1]], rtol=0, atol=1e-14)
    # on the axis of a long cylinder the side is nearest: the documented radial direction v1
    long = geom.Cylinder([0, 0, -3], [0, 0, 3], 1)
    v1 = long.frame[:, 0]
    np.testing.assert_array_equal(v1, [0, 1, 0])  # z x e_x, e_x being least aligned with z
    np.testing.assert_allclose(long.normal([0, 0, 0.5]), v1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(long.closest_point([0, 0, 0.5]).point, v1 + [0, 0, 0.5], atol=1e-15)
    assert long.signed_distance([0, 0, 0.5]) == -1
    # a tilted cylinder: axis along (1, 1, 0)/sqrt2, radius 0.5
    tilted = geom.Cylinder([0, 0, 0], [2, 2, 0], 0.5)
    np.testing.assert_allclose(tilted.signed_distance([1, 1, 2]), 1.5, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tilted.signed_distance([3, 3, 0]), SQRT2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tilted.normal([3, 3, 0]), [1 / SQRT2, 1 / SQRT2, 0], atol=1e-15)
    np.testing.assert_allclose(
        tilted.bounds(),
        [[-0.5 / SQRT2, -0.5 / SQRT2, -0.5], [2 + 0.5 / SQRT2, 2 + 0.5 / SQRT2, 0.5]],
        rtol=0, atol=1e-14,
    )


def test_cylinder_segments():
    cylinder = geom.Cylinder([0, 0, -1], [0, 0, 1], 1)
    rim = [1 / SQRT2, 0, 1 / SQRT2]
    cases = [
        ([-3, 0, 0], [3, 0, 0], 1 / 3, [-1, 0, 0], [-1, 0, 0]),
        ([0, 0, 0], [0, 0, 5], 0.2, [0, 0, 1], [0, 0, 1]),  # exit through the cap
        ([0, 0, 0], [0, 4, 0], 0.25, [0, 1, 0], [0, 1, 0]),  # exit through the side
        ([1, 0, 0], [2, 0, 0], 0, [1, 0, 0], [1, 0, 0]),  # starts on the side
        ([1, 0, 0], [1, 0, 0.5], None, None, None),  # slides along the side
        ([1, 0, -2], [1, 0, 2], 0.25, [1, 0, -1], [1 / SQRT2, 0, -1 / SQRT2]),  # along a ruling
        ([0.5, 0, 1], [3, 0, 1], 0.2, [1, 0, 1], rim),  # slides in the cap to the rim
        ([0.5, 0, 1], [0.6, 0, 1], None, None, None),  # slides within the cap
        ([2, 0, 1], [0, 0, 1], 0.5, [1, 0, 1], rim),  # in the cap plane, hits the rim
        ([3, 0, 3], [-1, 0, -1], 0.5, [1, 0, 1], rim),  # through the rim
        ([0, 0, 3], [0, 0, -3], 1 / 3, [0, 0, 1], [0, 0, 1]),  # along the axis
        ([0, 0, 1], [0, 0, 1], 0, [0, 0, 1], [0, 0, 1]),  # zero length on the cap
        ([0, 0, 0.5], [0, 0, 0.5], None, None, None),
        ([0, 2, 0], [0, 2, 3], None, None, None),
        ([0, 0, 0], [0.1, 0.1, 0.1], None, None, None),
        ([0, -1, -3], [0, 1, 1], 0.5, [0, 0, -1], [0, 0, -1]),
    ]
    hits = cylinder.intersect_segments([c[0] for c in cases], [c[1] for c in cases])
    expected = [c for c in cases if c[2] is not None]
    assert_hits(
        hits,
        [c[2] is not None for c in cases],
        t=[c[2] for c in expected],
        point=[c[3] for c in expected],
        normal=[c[4] for c in expected],
    )


# ---------------------------------------------------------------------------------------
# Capsule
# ---------------------------------------------------------------------------------------


def test_capsule_closed_forms():
    capsule = geom.Capsule([0, 0, -1], [0, 0, 1], 1)
    v1 = capsule.frame[:, 0]
    points = np.array(
        [[0, 0, 0], [0.5, 0, 0], [3, 0, 0], [0, 0, 3], [0, 3, 4 / 3 * 3 + 1], [0, 0, 1.5],
         [1, 0, 0.5], [0, 0, 2], [0.6, 0, 1.8]]
    )
    # [0, 3, 5]: offset (0, 3, 4) from the end point (0, 0, 1): distance 5
    np.testing.assert_allclose(
        capsule.signed_distance(points), [-1, -0.5, 2, 1, 4, -0.5, 0, 0, 0], rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(capsule.contains(points), [1, 1, 0, 0, 0, 1, 0, 0, 0])
    closest = capsule.closest_point(points)
    np.testing.assert_allclose(
        closest.point,
        [v1, [1, 0, 0], [1, 0, 0], [0, 0, 2], [0, 0.6, 1.8], [0, 0, 2], [1, 0, 0.5], [0, 0, 2],
         [0.6, 0, 1.8]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(
        capsule.normal(points),
        [v1, [1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0.6, 0.8], [0, 0, 1], [1, 0, 0], [0, 0, 1],
         [0.6, 0, 0.8]],
        rtol=0, atol=1e-15,
    )
    np.testing.assert_allclose(capsule.bounds(), [[-1, -1, -2], [1, 1, 2]], rtol=0, atol=1e-14)
    # start == end is a sphere
    ball = geom.Capsule([1, 2, 3], [1, 2, 3], 2)
    sphere = geom.Sphere([1, 2, 3], 2)
    probe = np.array([[1, 2, 3], [4, 6, 3], [1, 2, 4], [0, 0, 0]])
    np.testing.assert_allclose(ball.signed_distance(probe), sphere.signed_distance(probe))
    np.testing.assert_allclose(ball.normal(probe[1:]), sphere.normal(probe[1:]), atol=1e-15)
    starts, ends = probe, probe[::-1] + 0.25
    a, b = ball.intersect_segments(starts, ends), sphere.intersect_segments(starts, ends)
    np.testing.assert_array_equal(a.hit, b.hit)
    np.testing.assert_allclose(a.t[a.hit], b.t[b.hit], atol=1e-15)


def test_capsule_segments():
    capsule = geom.Capsule([0, 0, -1], [0, 0, 1], 1)
    cases = [
        ([-3, 0, 0], [3, 0, 0], 1 / 3, [-1, 0, 0], [-1, 0, 0]),
        ([0, 0, 0], [0, 0, 4], 0.5, [0, 0, 2], [0, 0, 1]),  # exit through the end ball
        ([0, 0, 5], [0, 0, -5], 0.3, [0, 0, 2], [0, 0, 1]),  # along the axis
        ([1, 0, -3], [1, 0, 3], 1 / 3, [1, 0, -1], [1, 0, 0]),  # tangent along a ruling line
        ([1, 0, 0], [3, 0, 0], 0, [1, 0, 0], [1, 0, 0]),  # starts on the surface
        ([1, 0, 0], [1, 0, 0.5], 0, [1, 0, 0], [1, 0, 0]),  # starts on, moves along the side
        ([0, 0, 2], [0, 0, 2], 0, [0, 0, 2], [0, 0, 1]),  # zero length on the surface
        ([0.6, 0, 4], [0.6, 0, 1], 2.2 / 3, [0.6, 0, 1.8], [0.6, 0, 0.8]),
        ([2, 0, 0], [2, 5, 5], None, None, None),
        ([0, 0.2, 0], [0, 0.2, 1.5], None, None, None),
    ]
    hits = capsule.intersect_segments([c[0] for c in cases], [c[1] for c in cases])
    expected = [c for c in cases if c[2] is not None]
    assert_hits(
        hits,
        [c[2] is not None for c in cases],
        t=[c[2] for c in expected],
        point=[c[3] for c in expected],
        normal=[c[4] for c in expected],
    )


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: geom.Plane([0, 0, 0], [0, 0, 0]), "normal"),
        (lambda: geom.Plane([0, 0, np.nan], [0, 0, 1]), "point"),
        (lambda: geom.Plane([0, 0], [0, 0, 1]), "point"),
        (lambda: geom.Plane("abc", [0, 0, 1]), "point"),
        (lambda: geom.Plane([0, 0, 0], [0, np.inf, 1]), "normal"),
        (lambda: geom.Sphere([0, 0, 0], -1), "radius"),
        (lambda: geom.Sphere([0, 0, 0], 0), "radius"),
        (lambda: geom.Sphere([0, 0, 0], np.nan), "radius"),
        (lambda: geom.Sphere([0, 0, 0], "1"), "radius"),
        (lambda: geom.Sphere([0, 0, 0], [1, 2]), "radius"),
        (lambda: geom.Sphere([[0, 0, 0]], 1), "center"),
        (lambda: geom.Box([0, 0, 0], [1, 0, 1]), "half_extents"),
        (lambda: geom.Box([0, 0, 0], [1, -1, 1]), "half_extents"),
        (lambda: geom.Box([0, 0, 0], [1, 1]), "half_extents"),
        (lambda: geom.Box([0, 0, np.inf], [1, 1, 1]), "center"),
        (lambda: geom.Box([0, 0, 0], [1, 1, 1], np.eye(3) * 2), "rotation"),
        (lambda: geom.Box([0, 0, 0], [1, 1, 1], np.diag([1.0, 1.0, -1.0])), "rotation"),
        (lambda: geom.Box([0, 0, 0], [1, 1, 1], np.eye(2)), "rotation"),
        (lambda: geom.Box([0, 0, 0], [1, 1, 1], "eye"), "rotation"),
        (lambda: geom.Box([0, 0, 0], [1, 1, 1], np.full((3, 3), np.nan)), "rotation"),
        (lambda: geom.Cylinder([0, 0, 0], [0, 0, 0], 1), "start and end"),
        (lambda: geom.Cylinder([0, 0, 0], [0, 0, 1], 0), "radius"),
        (lambda: geom.Cylinder([0, 0, 0], [0, 0, np.nan], 1), "end"),
        (lambda: geom.Capsule([0, 0, 0], [0, 0, 1], -2), "radius"),
        (lambda: geom.Capsule([0, 0], [0, 0, 1], 1), "start"),
        (lambda: geom.Capsule([0, 0, 0], [0, 0, 1], np.inf), "radius"),
    ],
)
def test_bad_parameters(build, name):
    with pytest.raises(ValueError, match=name):
        build()


@pytest.mark.parametrize("kind", KINDS)
def test_bad_points(kind, rng):
    shape = make_shape(kind, rng)
    for method in (shape.contains, shape.signed_distance, shape.closest_point, shape.normal):
        for bad in ([[0, np.nan, 0]], [[0, 0, np.inf]], np.zeros((2, 2)), "abc", [[1, 2, 3, 4]]):
            with pytest.raises(ValueError, match="points"):
                method(bad)
    with pytest.raises(ValueError, match="starts"):
        shape.intersect_segments([[np.nan, 0, 0]], [[0, 0, 0]])
    with pytest.raises(ValueError, match="ends"):
        shape.intersect_segments([[0, 0, 0]], "xyz")
    with pytest.raises(ValueError, match="same number of rows"):
        shape.intersect_segments(np.zeros((2, 3)), np.zeros((3, 3)))


def test_tiny_axes_do_not_underflow():
    cylinder = geom.Cylinder([0, 0, 0], [0, 0, 1e-300], 1e-300)
    assert cylinder.half_length == pytest.approx(0.5e-300)
    np.testing.assert_allclose(cylinder.frame[:, 2], [0, 0, 1])
    capsule = geom.Capsule([0, 0, 0], [3e-310, 4e-310, 0], 1.0)
    assert capsule.signed_distance([0, 0, 2]) == pytest.approx(1.0)
    assert np.all(np.isfinite(capsule.normal([0, 0, 0])))

# ---------------------------------------------------------------------------------------
# Properties shared by every primitive (docs/contracts.md and the oracles in CONTRIBUTING.md)
# ---------------------------------------------------------------------------------------


def random_axis(rng, length_range=(0.3, 3.0)):
    start = rng.uniform(-2, 2, 3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    return start, start + rng.uniform(*length_range) * direction


def make_shape(kind, rng):
    if kind == "plane":
        return geom.Plane(rng.uniform(-2, 2, 3), rng.normal(size=3))
    if kind == "sphere":
        return geom.Sphere(rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0))
    if kind == "box":
        if rng.random() < 0.3:  # axis aligned with dyadic parameters: exact face planes
            return geom.Box(rng.integers(-8, 8, 3) / 4, rng.integers(1, 8, 3) / 4)
        return geom.Box(rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0, 3), random_rotation(rng))
    if kind == "cylinder":
        if rng.random() < 0.3:  # along a coordinate axis with dyadic ends: exact cap planes
            start = rng.integers(-8, 8, 3) / 4
            end = start.copy()
            end[rng.integers(3)] += rng.integers(1, 12) / 4
            return geom.Cylinder(start, end, rng.integers(1, 6) / 4)
        return geom.Cylinder(*random_axis(rng), rng.uniform(0.2, 1.5))
    if kind == "capsule":
        return geom.Capsule(*random_axis(rng), rng.uniform(0.2, 1.5))
    raise AssertionError(kind)


def move(shape, rotation, translation):
    """The same shape after the rigid motion ``x -> rotation @ x + translation``."""
    def image(p):
        return rotation @ p + translation

    if isinstance(shape, geom.Plane):
        return geom.Plane(image(shape.point), rotation @ shape.unit_normal)
    if isinstance(shape, geom.Sphere):
        return geom.Sphere(image(shape.center), shape.radius)
    if isinstance(shape, geom.Box):
        return geom.Box(image(shape.center), shape.half_extents, rotation @ shape.rotation)
    return type(shape)(image(shape.start), image(shape.end), shape.radius)


def sample_points(shape, rng, n=200):
    """Random points plus points near and on the surface (offsets from 1e-12 to 0.1)."""
    spread = rng.uniform(-5, 5, size=(n, 3))
    on_surface = shape.closest_point(spread).point
    normals = shape.normal(on_surface)
    offsets = rng.choice([-0.1, -1e-3, -1e-7, -1e-12, 1e-12, 1e-7, 1e-3, 0.1], size=n)
    near = on_surface + offsets[:, None] * normals
    return np.concatenate([spread, near, on_surface])


SEEDS = st.integers(0, 2**32 - 1)
TOL = 1e-12  # absolute: shapes and points have coordinates of order 1 to 10


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_distance_properties(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    points = sample_points(shape, rng)
    distances = shape.signed_distance(points)
    closest = shape.closest_point(points)
    np.testing.assert_array_equal(shape.contains(points), distances < 0)
    np.testing.assert_allclose(np.abs(distances), closest.distance, rtol=0, atol=TOL)
    np.testing.assert_allclose(
        np.linalg.norm(points - closest.point, axis=1), closest.distance, rtol=0, atol=10 * TOL
    )
    np.testing.assert_allclose(shape.signed_distance(closest.point), 0.0, rtol=0, atol=10 * TOL)
    np.testing.assert_array_equal(closest.index, -1)
    normals = shape.normal(points)
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-14)
    lower, upper = shape.bounds()
    assert np.all(closest.point >= lower) and np.all(closest.point <= upper)


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_normal_is_distance_gradient(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    points = sample_points(shape, rng, n=100)
    points = points[np.abs(shape.signed_distance(points)) > 1e-4]
    step = 1e-6
    normals = shape.normal(points)
    gradient = np.empty_like(points)
    change = np.zeros(len(points))  # how much the normal turns within one step
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        forward, backward = points + offset, points - offset
        gradient[:, axis] = (
            shape.signed_distance(forward) - shape.signed_distance(backward)
        ) / (2 * step)
        for neighbour in (forward, backward):
            turn = np.linalg.norm(shape.normal(neighbour) - normals, axis=1)
            change = np.maximum(change, turn)
    # away from the medial axis the normal barely turns over one step; where the distance
    # is C1 but not C2 (the boundary of an edge's region) the central difference errs by
    # about a quarter of that turn, elsewhere by O(step^2)
    smooth = change < 1e-4
    assert smooth.mean() > 0.5
    error = np.linalg.norm(gradient - normals, axis=1)
    assert np.all(error[smooth] <= 1e-7 + change[smooth]), np.max(error[smooth])


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_rigid_motion_equivariance(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    rotation, translation = random_rotation(rng), rng.uniform(-10, 10, 3)
    moved = move(shape, rotation, translation)
    points = rng.uniform(-5, 5, size=(200, 3))
    images = points @ rotation.T + translation
    np.testing.assert_allclose(
        moved.signed_distance(images), shape.signed_distance(points), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        moved.closest_point(images).point,
        shape.closest_point(points).point @ rotation.T + translation,
        rtol=0,
        atol=1e-11,
    )
    np.testing.assert_allclose(
        moved.normal(images), shape.normal(points) @ rotation.T, rtol=0, atol=1e-9
    )
    ends = rng.uniform(-5, 5, size=(200, 3))
    before = shape.intersect_segments(points, ends)
    after = moved.intersect_segments(images, ends @ rotation.T + translation)
    np.testing.assert_array_equal(after.hit, before.hit)
    np.testing.assert_allclose(after.t[after.hit], before.t[before.hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        after.normal[after.hit], before.normal[before.hit] @ rotation.T, rtol=0, atol=1e-9
    )


def sample_segments(shape, rng, n=150):
    """Random segments, segments from/to the surface, from inside, and zero-length ones."""
    starts = rng.uniform(-5, 5, size=(n, 3))
    ends = rng.uniform(-5, 5, size=(n, 3))
    surface = shape.closest_point(starts).point
    inward = surface - 0.05 * shape.normal(surface)
    k = n // 5
    starts[:k] = surface[:k]  # start on the surface
    ends[k : 2 * k] = surface[k : 2 * k]  # end on the surface
    starts[2 * k : 3 * k] = inward[2 * k : 3 * k]  # start inside (for curved or deep shapes)
    ends[3 * k : 3 * k + 5] = starts[3 * k : 3 * k + 5]  # zero length
    # segments lying in the plane of a flat face (exact for axis-aligned dyadic shapes)
    block = slice(3 * k + 5, 4 * k)
    count = len(range(n)[block])
    if isinstance(shape, geom.Box):
        axis = rng.integers(3)
        face = shape.half_extents[axis] * rng.choice([-1.0, 1.0])
        local = rng.uniform(-1.5, 1.5, size=(2, count, 3)) * shape.half_extents
        local[:, :, axis] = face
        starts[block] = shape.center + local[0] @ shape.rotation.T
        ends[block] = shape.center + local[1] @ shape.rotation.T
    elif isinstance(shape, geom.Cylinder):
        cap = rng.choice([shape.start, shape.end])
        local = rng.uniform(-1.5, 1.5, size=(2, count, 2)) * shape.radius
        frame = shape.frame
        starts[block] = cap + local[0] @ frame[:, :2].T
        ends[block] = cap + local[1] @ frame[:, :2].T
    return starts, ends


@pytest.mark.parametrize("kind", KINDS)
@settings(deadline=None)
@given(seed=SEEDS)
def test_segments_first_crossing(kind, seed):
    rng = np.random.default_rng(seed)
    shape = make_shape(kind, rng)
    starts, ends = sample_segments(shape, rng)
    hits = shape.intersect_segments(starts, ends)
    assert np.all(hits.index == -1)
    assert np.all((hits.t[hits.hit] >= 0) & (hits.t[hits.hit] <= 1))
    assert np.all(np.isinf(hits.t[~hits.hit])) and np.all(np.isnan(hits.point[~hits.hit]))
    # the hit point lies on the surface, at start + t (end - start), with an outward normal
    hit = hits.hit
    np.testing.assert_allclose(
        hits.point[hit], starts[hit] + hits.t[hit, None] * (ends[hit] - starts[hit]), atol=1e-15
    )
    np.testing.assert_allclose(shape.signed_distance(hits.point[hit]), 0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(hits.normal[hit], axis=1), 1, rtol=0, atol=1e-14)
    # an outward normal of a convex solid: a small step along it leaves the solid by that step
    # (at edges and rims any normal of the normal cone passes)
    stepped = shape.signed_distance(hits.point[hit] + 1e-6 * hits.normal[hit])
    assert np.all(stepped > 0.999e-6)
    # end points that differ in being inside always give a hit
    inside_start, inside_end = shape.contains(starts), shape.contains(ends)
    assert np.all(hits.hit[inside_start != inside_end])
    # dense samples: the state of contains never changes before t, and a change means a hit
    # no later than where it is seen (samples within 1e-9 of the surface are undecided)
    u = np.linspace(0.0, 1.0, 129)
    samples = starts[:, None, :] + u[None, :, None] * (ends - starts)[:, None, :]
    flat = samples.reshape(-1, 3)
    states = shape.contains(flat).reshape(len(starts), -1)
    decided = (np.abs(shape.signed_distance(flat)) > 1e-9).reshape(len(starts), -1)
    changed = decided & (states != inside_start[:, None])
    first_change = np.where(changed.any(axis=1), u[np.argmax(changed, axis=1)], np.inf)
    assert np.all(hits.t <= first_change + 1e-9)
    assert np.all(hits.hit[np.isfinite(first_change)])
    # exactly in a face's plane (axis-aligned box): starting on the face is not a hit at t = 0
    if isinstance(shape, geom.Box) and np.array_equal(shape.rotation, np.eye(3)):
        k = len(starts) // 5
        block = slice(3 * k + 5, 4 * k)
        on_face = shape.signed_distance(starts[block]) == 0
        assert not np.any(hits.t[block][on_face] == 0)


@pytest.mark.parametrize("kind", KINDS)
def test_batch_shapes_and_pickle(kind, rng):
    shape = make_shape(kind, rng)
    assert isinstance(shape.contains([0.1, 0.2, 0.3]), (bool, np.bool_))
    assert np.ndim(shape.signed_distance([0.1, 0.2, 0.3])) == 0
    single = shape.closest_point([0.1, 0.2, 0.3])
    assert single.point.shape == (3,) and np.ndim(single.distance) == 0
    assert np.ndim(single.index) == 0
    assert shape.normal([0.1, 0.2, 0.3]).shape == (3,)
    one_hit = shape.intersect_segments([-9.0, 0.1, 0.2], [9.0, 0.3, 0.1])
    assert np.ndim(one_hit.hit) == 0 and one_hit.point.shape == (3,)
    empty = np.zeros((0, 3))
    assert shape.contains(empty).shape == (0,)
    assert shape.signed_distance(empty).shape == (0,)
    assert shape.closest_point(empty).point.shape == (0, 3)
    assert shape.normal(empty).shape == (0, 3)
    assert shape.intersect_segments(empty, empty).hit.shape == (0,)
    assert isinstance(shape.closest_point(np.ones((2, 3))), ClosestPoints)
    assert shape.bounds().shape == (2, 3)
    copy = pickle.loads(pickle.dumps(shape))
    points = rng.uniform(-3, 3, size=(50, 3))
    np.testing.assert_array_equal(copy.signed_distance(points), shape.signed_distance(points))
    assert all(
        isinstance(value, (np.ndarray, float, int)) for value in vars(shape).values()
    ), vars(shape)
    # one broadcast end point against many starts
    many = shape.intersect_segments(points, [9.0, 9.0, 9.0])
    assert many.hit.shape == (50,)


# ---------------------------------------------------------------------------------------
# Exactness near faces and far from the origin; the kernels' serial, parallel and Python
# versions agree bit for bit
# ---------------------------------------------------------------------------------------


def test_one_ulp_from_faces_far_from_origin():
    center = np.array([1e6, -1e6, 1e6])
    box = geom.Box(center, [0.5, 0.25, 2.0])
    face = center[0] + 0.5
    points = np.array([
        [np.nextafter(face, -np.inf), center[1], center[2]],  # one ulp inside
        [face, center[1], center[2]],  # on the face
        [np.nextafter(face, np.inf), center[1], center[2]],  # one ulp outside
    ])
    ulp = face - np.nextafter(face, -np.inf)
    np.testing.assert_array_equal(box.contains(points), [True, False, False])
    np.testing.assert_array_equal(box.signed_distance(points), [-ulp, 0.0, ulp])
    # moving +x: from one ulp inside it leaves at t = ulp, from the face t = 0, from outside misses
    hits = box.intersect_segments(points, points + [1.0, 0, 0])
    np.testing.assert_array_equal(hits.hit, [True, True, False])
    assert hits.t[1] == 0.0 and hits.t[0] == pytest.approx(ulp, abs=1e-15)
    cylinder = geom.Cylinder(center, center + [0, 0, 4.0], 0.5)
    rim_inside = np.array([np.nextafter(face, -np.inf), center[1], center[2] + 2.0])
    assert cylinder.contains(rim_inside)
    assert not cylinder.contains([face + 1e-9, center[1], center[2] + 2.0])
    assert cylinder.signed_distance([face, center[1], center[2] + 2.0]) == 0.0


@pytest.mark.parametrize("name, kind", [
    ("plane", "plane"), ("box", "box"), ("cylinder", "cylinder"), ("capsule", "capsule"),
    ("capsule", "sphere"),
])
def test_kernel_versions_agree(name, kind, rng):
    from geom._kernels.primitives import KERNELS

    shape = make_shape(kind, rng)
    parameters = shape._parameters()
    points = sample_points(shape, rng, n=40)
    starts, ends = sample_segments(shape, rng, n=60)
    serial, parallel = KERNELS[f"{name}_points"]
    results = []
    for run in (serial, parallel, serial.py_func):
        n = len(points)
        out = (np.empty(n), np.empty((n, 3)), np.empty((n, 3)))
        run(points, *parameters, True, True, *out)
        results.append(out)
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            np.testing.assert_array_equal(a, b)
    serial, parallel = KERNELS[f"{name}_segments"]
    results = []
    for run in (serial, parallel, serial.py_func):
        n = len(starts)
        out = (np.empty(n, bool), np.empty(n), np.empty((n, 3)), np.empty((n, 3)))
        run(starts, ends, *parameters, *out)
        results.append(out)
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            np.testing.assert_array_equal(a, b)


@settings(deadline=None)
@given(seed=SEEDS)
def test_box_segments_against_exact_rationals(seed):
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.2, 2.0, 3)
    box = geom.Box([0.0, 0.0, 0.0], half)
    starts = rng.uniform(-3, 3, size=(100, 3))
    ends = rng.uniform(-3, 3, size=(100, 3))
    # some starts on a face, some segments ending on a face
    starts[:10, 0] = half[0] * np.sign(starts[:10, 0])
    starts[:10, 1:] = np.clip(starts[:10, 1:], -half[1:], half[1:])
    hits = box.intersect_segments(starts, ends)
    for i in range(len(starts)):
        exact = box_first_hit_exact(starts[i], ends[i], half)
        assert hits.hit[i] == (exact is not None), (starts[i], ends[i])
        if exact is not None:
            assert abs(hits.t[i] - float(exact)) <= 1e-15 * (1 + float(exact)) + 4e-16


def scaled(shape, factor):
    """The same shape scaled by ``factor`` about the origin."""
    if isinstance(shape, geom.Plane):
        return geom.Plane(shape.point * factor, shape.unit_normal)
    if isinstance(shape, geom.Sphere):
        return geom.Sphere(shape.center * factor, shape.radius * factor)
    if isinstance(shape, geom.Box):
        return geom.Box(shape.center * factor, shape.half_extents * factor, shape.rotation)
    return type(shape)(shape.start * factor, shape.end * factor, shape.radius * factor)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("factor", [2.0**-660, 2.0**660])
def test_tiny_and_huge_scenes(kind, factor, rng):
    """Scaling a scene by 2^-660 (about 2e-199) or 2^660 scales distances and keeps t."""
    shape = make_shape(kind, rng)
    big = scaled(shape, factor)
    points = rng.uniform(-5, 5, size=(100, 3))
    np.testing.assert_allclose(
        big.signed_distance(points * factor) / factor, shape.signed_distance(points),
        rtol=0, atol=1e-12,
    )
    np.testing.assert_allclose(
        big.closest_point(points * factor).point / factor, shape.closest_point(points).point,
        rtol=0, atol=1e-12,
    )
    np.testing.assert_allclose(big.normal(points * factor), shape.normal(points), atol=1e-12)
    ends = rng.uniform(-5, 5, size=(100, 3))
    small_hits = shape.intersect_segments(points, ends)
    big_hits = big.intersect_segments(points * factor, ends * factor)
    np.testing.assert_array_equal(big_hits.hit, small_hits.hit)
    np.testing.assert_allclose(big_hits.t[big_hits.hit], small_hits.t[small_hits.hit], atol=1e-12)
