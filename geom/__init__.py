"""geom: exact, batched geometric queries with one API for every object.

Every object is a :class:`geom.Shape` answering ``contains``, ``signed_distance``
(negative inside), ``closest_point``, ``normal``, ``intersect_segments`` and
``bounds`` for many points or segments at once.

Names are imported on first use, so ``import geom`` is quick and optional parts
(``geom.dask``) load only when asked for.
"""

import importlib

from .results import ClosestPoints, SegmentHits
from .shape import Shape

# public name -> module that defines it
_NAMES = {
    "Plane": "plane",
    "Sphere": "sphere",
    "Box": "box",
    "Cylinder": "cylinder",
    "Capsule": "capsule",
    "Heightfield": "heightfield",
    "TriangleMesh": "mesh",
    "Implicit": "implicit",
    "union": "implicit",
    "intersection": "implicit",
    "difference": "implicit",
    "LevelSet": "levelset",
    "AABBTree": "bvh",
    "KDTree": "kdtree",
    "Posed": "posed",
}
_SUBMODULES = ("predicates", "triangle", "dask")

__all__ = ["Shape", "ClosestPoints", "SegmentHits", *_NAMES, *_SUBMODULES]


def __getattr__(name):
    if name in _NAMES:
        module = importlib.import_module(f".{_NAMES[name]}", __name__)
        value = getattr(module, name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = importlib.import_module(f".{name}", __name__)
        globals()[name] = module
        return module
    raise AttributeError(f"module 'geom' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
