"""sim: a particle stepper with implicit integrators, forces and colliders.

Positions and velocities are ``(n, d)`` float64 arrays held by a :class:`State`;
a :class:`FirstOrder` (dx/dt = v(x, t)) or :class:`SecondOrder` (forces)
system is advanced by :func:`step` with one of four methods, and
:class:`Collider` objects keep particles out of any ``geom`` shape.

    import numpy as np, geom, sim
    state = sim.State(np.random.rand(1000, 3) + [0, 2, 0])
    system = sim.SecondOrder([sim.Gravity((0, -9.81, 0))])
    floor = sim.Collider(geom.Plane((0, 0, 0), (0, 1, 0)), restitution=0.5, friction=0.3)
    for _ in range(100):
        state = sim.step(system, state, 0.01, colliders=[floor])
"""

from importlib import metadata as _metadata

from .collide import Collider, avoid
from .forces import Drag, Gravity, ParticleContacts, Repulsion, Springs
from .integrators import METHODS, step
from .io import write_series
from .state import FirstOrder, SecondOrder, State

try:
    __version__ = _metadata.version("geomsim")
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "State",
    "FirstOrder",
    "SecondOrder",
    "step",
    "METHODS",
    "Gravity",
    "Springs",
    "Drag",
    "Repulsion",
    "ParticleContacts",
    "Collider",
    "avoid",
    "write_series",
]
