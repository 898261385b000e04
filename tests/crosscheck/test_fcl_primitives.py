"""Primitive distances and nearest points against python-fcl (an independent GJK/EPA code).

fcl measures the distance between two convex objects; a query point is an fcl sphere of
radius 0. fcl's GJK stops at about 1e-6 absolute in distance, and its nearest points on
curved surfaces are only good to about sqrt(1e-6 * radius), so the checks are: the
distances agree to 2e-6, fcl's nearest point lies on our surface to 1e-5, and our closest
point is no farther from the query than fcl's (we are exact to rounding).

fcl's Cylinder and Capsule are centred at the origin along z with a total length; the
test places them with a rotation taking z to the axis, built here with scipy (not with the
frame our classes use).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import geom

fcl = pytest.importorskip("fcl")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


def fcl_nearest(fcl_shape, rotation, translation, points):
    """fcl's distance and nearest point on ``fcl_shape`` for each query point."""
    obstacle = fcl.CollisionObject(fcl_shape, fcl.Transform(rotation, translation))
    request = fcl.DistanceRequest(enable_nearest_points=True)
    distances = np.empty(len(points))
    nearest = np.empty((len(points), 3))
    for i, point in enumerate(points):
        probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(point))
        result = fcl.DistanceResult()
        distances[i] = fcl.distance(obstacle, probe, request, result)
        nearest[i] = result.nearest_points[0]
    return distances, nearest


def z_to(axis):
    """A rotation matrix taking +z to the unit vector ``axis`` (scipy's align_vectors)."""
    rotation, _ = Rotation.align_vectors([axis], [[0.0, 0.0, 1.0]])
    return rotation.as_matrix()


def make_pair(kind, rng):
    """(our shape, fcl shape, fcl rotation, fcl translation) for the same solid."""
    if kind == "sphere":
        center, radius = rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0)
        return geom.Sphere(center, radius), fcl.Sphere(radius), np.eye(3), center
    if kind == "box":
        center, half = rng.uniform(-2, 2, 3), rng.uniform(0.2, 2.0, 3)
        rotation = Rotation.random(random_state=rng.integers(2**31)).as_matrix()
        return geom.Box(center, half, rotation), fcl.Box(*(2 * half)), rotation, center
    start = rng.uniform(-2, 2, 3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    length, radius = rng.uniform(0.3, 3.0), rng.uniform(0.2, 1.5)
    end = start + length * axis
    middle = 0.5 * (start + end)
    if kind == "cylinder":
        return geom.Cylinder(start, end, radius), fcl.Cylinder(radius, length), z_to(axis), middle
    return geom.Capsule(start, end, radius), fcl.Capsule(radius, length), z_to(axis), middle


@pytest.mark.parametrize("kind", ["sphere", "box", "cylinder", "capsule"])
@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**32 - 1))
def test_distances_match_fcl(kind, seed):
    rng = np.random.default_rng(seed)
    shape, fcl_shape, rotation, translation = make_pair(kind, rng)
    points = rng.uniform(-6, 6, size=(60, 3))
    # near the surface too: 0.05 to 0.5 outside along the normal
    surface = shape.closest_point(points[:20]).point
    points[:20] = surface + rng.uniform(0.05, 0.5, (20, 1)) * shape.normal(surface)
    ours = shape.signed_distance(points)
    points, ours = points[ours > 0.01], ours[ours > 0.01]
    theirs, nearest = fcl_nearest(fcl_shape, rotation, translation, points)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=2e-6)
    np.testing.assert_allclose(shape.signed_distance(nearest), 0.0, rtol=0, atol=1e-5)
    closest = shape.closest_point(points)
    assert np.all(np.linalg.norm(points - closest.point, axis=1) <= theirs + 1e-9)
    # on flat faces fcl's nearest points are accurate: compare them directly for the box
    if kind == "box":
        np.testing.assert_allclose(closest.point, nearest, rtol=0, atol=1e-5)
