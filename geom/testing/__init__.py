"""geom.testing: a property-test harness for geometry code (geom's own, or anyone's).

- :mod:`geom.testing.oracles`: exact, slow answers (brute force, rational arithmetic).
- :mod:`geom.testing.strategies`: hypothesis strategies for shapes and hard queries
  (needs hypothesis, in the ``testing`` extra; imported only on use).
- :mod:`geom.testing.meshes`: deterministic meshes with known answers.
- :func:`crosscheck`: compare any callable with the exact answer, get a report.
- ``python -m geom.testing crosscheck PEER MESH``: the same for trimesh, Open3D, fcl.

``import geom`` never imports this package, and this package imports hypothesis only
when :mod:`~geom.testing.strategies` (or the shrinking of :func:`crosscheck`) is used.
"""

import importlib

from . import meshes, oracles
from .crosscheck import Case, CrosscheckReport, crosscheck, peer

# strategies is not in __all__: a star import must not need hypothesis
__all__ = ["crosscheck", "CrosscheckReport", "Case", "peer", "oracles", "meshes"]


def __getattr__(name):
    if name == "strategies":
        module = importlib.import_module(".strategies", __name__)
        globals()[name] = module
        return module
    raise AttributeError(f"module 'geom.testing' has no attribute {name!r}")
