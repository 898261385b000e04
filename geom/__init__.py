"""geom: exact, batched geometric queries with one API for every object.

Every object is a :class:`geom.Shape` answering ``contains``, ``signed_distance``
(negative inside), ``closest_point``, ``normal``, ``intersect_segments`` and
``bounds`` for many points or segments at once.

Names are imported on first use, so ``import geom`` is quick and optional parts
(``geom.dask``) load only when asked for.
"""

import importlib
from importlib import metadata as _metadata

from .results import ClosestPoints, SegmentCrossings, SegmentHits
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
    "point_triangle_ccd": "ccd",
    "mesh_ccd": "ccd",
    "Posed": "posed",
}
_SUBMODULES = ("predicates", "triangle", "validation", "dask")

try:
    __version__ = _metadata.version("geomsim")
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

# geom.dask stays reachable as an attribute but is not in __all__: `from geom import *`
# must work without the optional dask extra.
__all__ = [
    "Shape", "ClosestPoints", "SegmentHits", "SegmentCrossings", *_NAMES, "predicates",
    "triangle", "validation",
]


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
    return sorted({*__all__, *_SUBMODULES, "__version__"})
