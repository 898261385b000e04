"""A few instances of every kind of shape, for the contract suite (tests/test_contract.py).

Every entry of ``CASES`` is one :class:`Case`: an id, a factory that builds the shape and the
box the suite draws its query points and segments from. A new kind of shape gets the whole
contract (result shapes and dtypes, miss sentinels, signs, distances, normals, segment hits,
untouched inputs, pickling, bad input) by adding one line here.

Factories are module-level functions (not lambdas) where the shape keeps a callable, so
that the shapes pickle.
"""

from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

import geom

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


class Case(NamedTuple):
    """One shape of the registry.

    Attributes
    ----------
    id : str
        The pytest id.
    make : callable
        ``make() -> geom.Shape``; called once per test session (see ``build``).
    region : (2, 3) tuple
        Lower and upper corner of the box the queries are drawn from: it should hold the
        surface with some room around it (the suite does not use ``bounds()``, which may be
        infinite).
    closed : bool
        The surface separates inside from outside, so a segment whose ends disagree on
        ``contains`` crosses it (False for open meshes). A heightfield is a solid (issue 16
        item 1: its sides are walls), so it is closed.
    """

    id: str
    make: Callable[[], geom.Shape]
    region: tuple
    closed: bool = True


def _mesh(name):
    return geom.TriangleMesh.load(FIXTURES / name)


def _open_box():
    # the unit cube without its two last triangles: a box with one open side
    cube = _mesh("unit_cube.STL")
    return geom.TriangleMesh(cube.vertices, cube.faces[:-2])


def _square_patch():
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    return geom.TriangleMesh(vertices, [[0, 1, 2], [0, 2, 3]])


def _rotation(axis, angle):
    """Rodrigues' formula for the rotation by ``angle`` about the unit ``axis``."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _terrain(nx=9, nz=7):
    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    return 0.3 * np.sin(0.9 * i) * np.cos(0.7 * k) + 0.05 * i


# ---- implicit functions (module level so that the shapes pickle) ----------------------


def ball_function(points):
    """``|x| - 1``: the unit ball, a distance function (Lipschitz 1)."""
    return np.sqrt(np.einsum("ij,ij->i", points, points)) - 1.0


def ball_gradient(points):
    norm = np.sqrt(np.einsum("ij,ij->i", points, points))
    return points / np.maximum(norm, 1e-300)[:, None]


def torus_function(points):
    """A torus of radii 1 and 0.35 around the z axis, as a (non-distance) polynomial."""
    x, y, z = points.T
    q = x * x + y * y + z * z + 1.0 - 0.35**2
    return q * q - 4.0 * (x * x + y * y)


def _ball_implicit():
    return geom.Implicit(ball_function, ball_gradient, bounds=[[-1] * 3, [1] * 3], lipschitz=1.0)


def _torus_implicit():
    return geom.Implicit(torus_function, bounds=[[-1.4, -1.4, -0.4], [1.4, 1.4, 0.4]])


def _levelset_sphere():
    sphere = geom.Sphere([0.1, 0.0, -0.1], 0.8)
    return geom.LevelSet.from_shape(sphere, [[-1.2] * 3, [1.2] * 3], 0.15)


UNIT = ((-2.0, -2.0, -2.0), (2.0, 2.0, 2.0))

CASES = [
    Case("plane", lambda: geom.Plane([0.1, -0.2, 0.3], [1.0, 2.0, -0.5]), UNIT),
    Case("plane-axis", lambda: geom.Plane([0, 0, 0], [0, 0, 1]), UNIT),
    Case("sphere", lambda: geom.Sphere([0.2, -0.1, 0.3], 1.1), UNIT),
    Case("sphere-tiny", lambda: geom.Sphere([1e-3, 0, 0], 2e-3), ((-4e-3,) * 3, (4e-3,) * 3)),
    Case("box", lambda: geom.Box([0, 0, 0], [1.0, 0.5, 0.25]), UNIT),
    Case("box-rotated", lambda: geom.Box([0.1, 0.2, -0.1], [0.9, 0.4, 0.6],
                                         _rotation([1, 2, 3], 0.7)), UNIT),
    Case("cylinder", lambda: geom.Cylinder([-0.5, -0.3, 0.1], [0.8, 0.6, -0.4], 0.45), UNIT),
    Case("capsule", lambda: geom.Capsule([-0.6, 0.2, 0.0], [0.7, -0.3, 0.4], 0.35), UNIT),
    Case("heightfield", lambda: geom.Heightfield(_terrain(), (0.4, 0.5), (-1.5, -0.2, -1.4)),
         ((-2.0, -1.0, -2.0), (2.0, 1.0, 2.0))),
    Case("mesh-tet", lambda: _mesh("tet.ply"), UNIT),
    Case("mesh-cube", lambda: _mesh("unit_cube.STL"), UNIT),
    Case("mesh-sphere", lambda: _mesh("unit_sphere.STL"), UNIT),
    Case("mesh-origin-inside", lambda: _mesh("origin_inside.STL"), UNIT),
    Case("mesh-large-block", lambda: _mesh("large_block.STL"),
         ((-500.0, -400.0, -300.0), (5000.0, 400.0, 2800.0))),
    Case("mesh-open-box", _open_box, UNIT, closed=False),
    Case("mesh-patch", _square_patch, UNIT, closed=False),
    Case("mesh-soup", lambda: _mesh("soup.stl"), ((-0.5,) * 3, (1.5,) * 3), closed=False),
    Case("implicit-ball", _ball_implicit, UNIT),
    Case("implicit-torus", _torus_implicit, UNIT),
    Case("union", lambda: geom.union(geom.Sphere([0.5, 0, 0], 0.7),
                                     geom.Box([-0.4, 0, 0], [0.5, 0.4, 0.6])), UNIT),
    Case("intersection", lambda: geom.intersection(
        geom.Sphere([0, 0, 0], 1.0), geom.Box([0.3, 0, 0], [0.8, 0.8, 0.5])), UNIT),
    Case("difference", lambda: geom.difference(_mesh("unit_cube.STL"),
                                               geom.Sphere([0.5, 0.5, 0.5], 0.6)), UNIT),
    Case("levelset", _levelset_sphere, UNIT),
    Case("posed-box", lambda: geom.Box([0, 0, 0], [0.8, 0.4, 0.3]).posed(
        _rotation([1.0, 2.0, 0.5], 0.7), [0.1, -0.2, 0.15]), UNIT),
    Case("posed-mesh", lambda: _mesh("unit_cube.STL").posed(
        _rotation([0.3, -1.0, 0.2], 2.1), [-0.1, 0.05, 0.2]).posed(
        _rotation([0.0, 0.0, 1.0], 0.4)), UNIT),
]

_BUILT = {}


def build(case):
    """The shape of ``case``, built once per session (meshes build trees, level sets sample)."""
    if case.id not in _BUILT:
        _BUILT[case.id] = case.make()
    return _BUILT[case.id]
