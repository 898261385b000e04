"""Every shape pickles cheaply and exactly, without rebuilding anything."""

import pickle
from pathlib import Path

import numpy as np
import pytest

import geom

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


def _sphere_sdf(points):
    return np.linalg.norm(points, axis=1) - 1.0


def _factories():
    yield "plane", lambda: geom.Plane([0, 0, 0.5], [0, 1, 1])
    yield "sphere", lambda: geom.Sphere([0.2, 0, 0], 1.3)
    yield "box", lambda: geom.Box([0, 0, 0], [1, 0.5, 0.25])
    yield "cylinder", lambda: geom.Cylinder([0, 0, -1], [0, 0.5, 1], 0.7)
    yield "capsule", lambda: geom.Capsule([0, 0, -1], [0, 0.5, 1], 0.7)
    yield "mesh", lambda: geom.TriangleMesh.load(FIXTURES / "fandisk.obj")
    yield "open mesh", lambda: geom.TriangleMesh.load(FIXTURES / "soup.stl")
    yield "heightfield", lambda: geom.Heightfield.from_image(
        FIXTURES / "terrain.png", spacing=(0.05, 0.05), origin=(-3, -1, -3), height_scale=2
    )
    yield "implicit", lambda: geom.Implicit(_sphere_sdf, lipschitz=1.0, bounds=([-1] * 3, [1] * 3))
    yield "levelset", lambda: geom.LevelSet.from_shape(
        geom.Sphere([0, 0, 0], 1.0), ([-1.5] * 3, [1.5] * 3), 0.1
    )
    yield "union", lambda: geom.union(geom.Sphere([0, 0, 0], 1), geom.Box([1, 0, 0], [1, 1, 1]))


@pytest.mark.parametrize("name, make", list(_factories()), ids=[n for n, _ in _factories()])
def test_pickle_round_trip_is_bit_identical(name, make, monkeypatch):
    shape = make()
    data = pickle.dumps(shape, protocol=pickle.HIGHEST_PROTOCOL)
    arrays = sum(v.nbytes for v in vars(shape).values() if isinstance(v, np.ndarray))
    assert len(data) < 2 * arrays + 20_000, "pickle should hold little beyond the arrays"

    # Nothing is rebuilt on unpickling: the tree builders must not run.
    import geom.bvh

    def _no_build(*args, **kwargs):
        raise AssertionError("a tree was rebuilt while unpickling")

    monkeypatch.setattr(geom.bvh.AABBTree, "__init__", _no_build)
    copy = pickle.loads(data)
    monkeypatch.undo()

    rng = np.random.default_rng(3)
    lower, upper = np.nan_to_num(shape.bounds(), posinf=2.0, neginf=-2.0)
    points = rng.uniform(lower - 0.5, upper + 0.5, size=(300, 3))
    ends = points + rng.normal(size=(300, 3))
    for method in ("contains", "signed_distance", "normal", "closest_point"):
        expected, got = getattr(shape, method)(points), getattr(copy, method)(points)
        if not isinstance(expected, tuple):
            expected, got = (expected,), (got,)
        for a, b in zip(expected, got, strict=True):
            np.testing.assert_array_equal(a, b)
    for a, b in zip(shape.intersect_segments(points, ends), copy.intersect_segments(points, ends),
                    strict=True):
        np.testing.assert_array_equal(a, b)
