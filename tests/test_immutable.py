"""Shapes are immutable: every array a shape keeps is read-only and its own (issue 14)."""

import pickle

import numpy as np
import pytest

import geom


def _icosphere():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    return np.array(mesh.vertices), np.array(mesh.faces, dtype=np.intp)


def _sdf(points):
    return np.linalg.norm(points, axis=1) - 1.0


def _kinds():
    """(name, constructor, its array arguments as fresh writable NumPy arrays)."""
    v, f = _icosphere()
    heights = np.sin(np.arange(30.0).reshape(6, 5))
    values = np.linalg.norm(np.stack(np.meshgrid(*[np.linspace(-1.5, 1.5, 7)] * 3,
                                                 indexing="ij"), -1), axis=-1) - 1.0
    return {
        "plane": (geom.Plane, dict(point=np.array([0.0, 0, 0.5]), normal=np.array([0.0, 1, 1]))),
        "sphere": (geom.Sphere, dict(center=np.array([0.2, 0, 0]), radius=1.3)),
        "box": (geom.Box, dict(center=np.array([0.1, 0, 0]), half_extents=np.array([1, .5, .25]),
                               rotation=np.eye(3))),
        "cylinder": (geom.Cylinder, dict(start=np.array([0.0, 0, -1]), end=np.array([0, .5, 1]),
                                         radius=0.7)),
        "capsule": (geom.Capsule, dict(start=np.array([0.0, 0, -1]), end=np.array([0, .5, 1]),
                                       radius=0.7)),
        "closed mesh": (geom.TriangleMesh, dict(vertices=v, faces=f)),
        "open mesh": (geom.TriangleMesh, dict(vertices=v.copy(), faces=f[:60].copy())),
        "heightfield": (geom.Heightfield, dict(heights=heights, spacing=np.array([0.5, 0.4]),
                                               origin=np.array([-1.0, -0.5, -1.0]))),
        "levelset": (geom.LevelSet, dict(values=values, origin=np.array([-1.5] * 3),
                                         spacing=np.array([0.5] * 3))),
        "implicit": (geom.Implicit, dict(function=_sdf, lipschitz=1.0,
                                         bounds=np.array([[-1.0] * 3, [1.0] * 3]))),
    }


KINDS = _kinds()


def _arrays(shape, prefix="shape"):
    """Every array a shape keeps: its attributes, inside tuples too, and the shapes it holds."""
    for name, value in vars(shape).items():
        if isinstance(value, np.ndarray):
            yield f"{prefix}.{name}", value
        elif isinstance(value, (tuple, list)):
            for k, item in enumerate(value):
                if isinstance(item, np.ndarray):
                    yield f"{prefix}.{name}[{k}]", item
                elif isinstance(item, geom.Shape):
                    yield from _arrays(item, f"{prefix}.{name}[{k}]")
        elif isinstance(value, geom.Shape):
            yield from _arrays(value, f"{prefix}.{name}")


def _probe(shape, seed=0, n=300):
    rng = np.random.default_rng(seed)
    lower, upper = np.nan_to_num(shape.bounds(), posinf=3.0, neginf=-3.0)
    points = rng.uniform(lower - 0.5, upper + 0.5, size=(n, 3))
    ends = points + rng.normal(size=(n, 3))
    return points, ends


def _answers(shape, points, ends):
    """All five queries (runs the lazily built parts too: winding data, segment trees)."""
    return (shape.contains(points), shape.signed_distance(points),
            *shape.closest_point(points), shape.normal(points),
            *shape.intersect_segments(points, ends))


def _assert_frozen(shape, name):
    found = list(_arrays(shape))
    assert found, name
    for label, array in found:
        assert not array.flags.writeable, f"{name}: {label} is writable"
        if array.size:
            with pytest.raises(ValueError, match="read-only"):
                array.reshape(-1)[0] = 0  # NumPy's own error
            with pytest.raises(ValueError, match="read-only"):
                array += 0


@pytest.mark.parametrize("name", list(KINDS))
def test_every_array_is_read_only_and_owned(name):
    kind, arguments = KINDS[name]
    arguments = {key: value.copy() if isinstance(value, np.ndarray) else value
                 for key, value in arguments.items()}
    shape = kind(**arguments)
    points, ends = _probe(shape)
    before = _answers(shape, points, ends)
    _assert_frozen(shape, name)  # lazily built data (winding, wide trees) included
    for key, value in arguments.items():  # the caller's arrays: untouched, still writable
        if isinstance(value, np.ndarray):
            assert value.flags.writeable, key
            for label, array in _arrays(shape):
                assert not np.shares_memory(array, value), (key, label)
            value[...] = 7 if value.dtype.kind == "i" else value * 2.0 + 1.0  # change them
    for a, b in zip(_answers(shape, points, ends), before, strict=True):
        np.testing.assert_array_equal(a, b)
    # a pickle comes back frozen too, with the same answers
    copy = pickle.loads(pickle.dumps(shape))
    _assert_frozen(copy, name)
    for a, b in zip(_answers(copy, points, ends), before, strict=True):
        np.testing.assert_array_equal(a, b)


def test_mesh_in_place_scaling_raises():
    v, f = _icosphere()
    mesh = geom.TriangleMesh(v, f)
    with pytest.raises(ValueError, match="read-only"):
        mesh.vertices *= 2
    with pytest.raises(ValueError, match="read-only"):
        mesh.faces[0] = [0, 1, 2]
    assert mesh.contains([0.0, 0.0, 0.0])


def test_read_only_input_and_lists_work():
    v, f = _icosphere()
    v.flags.writeable = False
    mesh = geom.TriangleMesh(v.tolist(), f)
    assert not mesh.vertices.flags.writeable
    np.testing.assert_array_equal(mesh.vertices, v)
    mesh = geom.TriangleMesh(v, f)
    assert not mesh.vertices.flags.writeable
    assert geom.Sphere([0, 0, 0], 1.0).contains([0.1, 0.0, 0.0])


def test_views_of_the_callers_arrays_are_copied():
    v, f = _icosphere()
    # a contiguous view passes validation as it is: the mesh must copy it
    block = np.ascontiguousarray(np.concatenate([v, v]))
    mesh = geom.TriangleMesh(block[: len(v)], f)
    assert not np.shares_memory(mesh.vertices, block)
    block[:] = 0.0
    np.testing.assert_array_equal(mesh.vertices, v)


def test_posed_and_csg_keep_frozen_parts():
    sphere = geom.Sphere(np.array([0.0, 0, 0]), 1.0)
    box = geom.Box(np.array([1.0, 0, 0]), np.array([1.0, 1, 1]))
    for shape in (geom.union(sphere, box), sphere.posed(np.eye(3), np.array([1.0, 2, 3]))):
        points, ends = _probe(shape)
        _answers(shape, points, ends)
        _assert_frozen(shape, type(shape).__name__)


@pytest.mark.parametrize("make", ["kdtree", "aabbtree"])
def test_trees_keep_frozen_arrays(make):
    rng = np.random.default_rng(1)
    data = rng.normal(size=(200, 3))
    queries = data[:5] + 0.01
    if make == "kdtree":
        tree = geom.KDTree(data)

        def answer():
            return tree.query(queries)
    else:
        tree = geom.AABBTree(data, data + 0.1)

        def answer():
            return (tree.query(queries, queries + 0.05),)
    before = answer()
    assert data.flags.writeable
    for name, value in vars(tree).items():
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
            assert not np.shares_memory(value, data), name
    data[:] = 0.0
    for a, b in zip(answer(), before, strict=True):
        np.testing.assert_array_equal(a, b)
    if make == "aabbtree":
        tree.refit(data + 1.0, data + 1.5)
        for name, value in vars(tree).items():
            if isinstance(value, np.ndarray):
                assert not value.flags.writeable, name
