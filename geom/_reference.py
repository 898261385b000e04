"""Deprecated location of the brute-force references: they are :mod:`geom.testing.oracles`.

Kept so that code importing ``geom._reference`` keeps working; import
``geom.testing.oracles`` instead.
"""

from .testing.oracles import *  # noqa: F401,F403
from .testing.oracles import __all__  # noqa: F401
