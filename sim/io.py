"""Particle states written for ParaView and Blender: :func:`write_series`.

The files are written by meshio (the optional ``io`` extra: ``pip install geomsim[io]``), a
maintained reader and writer of these formats, not by a writer of our own.
"""

import os
from collections.abc import Iterable
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

if TYPE_CHECKING:
    from .state import State

__all__ = ["write_series"]

_FORMATS = ("vtu", "ply")


def _padded(a):
    """``(n, d)`` with ``d <= 3`` as ``(n, 3)`` float64, zeros in the missing components
    (VTK and PLY points have three coordinates)."""
    out = np.zeros((a.shape[0], 3))
    out[:, : a.shape[1]] = a
    return out


def _pvd(entries):
    """ParaView's collection file (``.pvd``, VTK's XML "Collection" type): one ``DataSet``
    per frame with its time, so ParaView plays the series in time."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


def write_series(states: "Iterable[State]", directory: "str | os.PathLike[str]",
                 format: str = "vtu", name: str = "particles") -> list[str]:
    """Write particle states, one file per frame, plus a ParaView ``.pvd`` index.

    Parameters
    ----------
    states : iterable of sim.State
        The frames, in order. All must have the same dimension ``d <= 3`` (2-D states get
        ``z = 0``); the number of particles may change between frames.
    directory : str or os.PathLike
        Created if missing. Existing files of the same names are overwritten.
    format : {"vtu", "ply"}
        ``"vtu"``: VTK unstructured grids (one vertex cell per particle) with point data
        ``position (n, 3)`` (the points again), ``velocity (n, 3)`` and ``mass (n,)``;
        the index ``<name>.pvd`` lists every frame with its time ``state.t``, and ParaView
        opens it as a time series.
        ``"ply"``: binary PLY vertex clouds (no faces) with the scalar vertex properties
        ``vx, vy, vz`` and ``mass`` (PLY has no vector properties), for Blender's and
        ParaView's PLY readers; ParaView groups the numbered files into a series itself
        (its ``.pvd`` reader reads VTK XML files only, so no index is written).
    name : str
        File name prefix: frames are ``<name>_<k>.<format>`` with ``k`` zero-padded to six
        digits.

    Returns
    -------
    list of str
        The paths written: the frames in order, then the ``.pvd`` index (``"vtu"`` only).

    Raises
    ------
    ValueError
        An unknown ``format``, no states, a state that is not a ``sim.State``, or states of
        different dimensions or of dimension above 3.
    ImportError
        meshio is not installed.

    Examples
    --------
    >>> import tempfile, numpy as np, sim
    >>> states = [sim.State(np.zeros((2, 3)) + k, t=0.1 * k) for k in range(3)]
    >>> paths = sim.write_series(states, tempfile.mkdtemp(), format="vtu")
    >>> [os.path.basename(p) for p in paths]
    ['particles_000000.vtu', 'particles_000001.vtu', 'particles_000002.vtu', 'particles.pvd']
    """
    from .state import State

    if format not in _FORMATS:
        raise ValueError(f"format must be one of {_FORMATS}, got {format!r}")
    if not isinstance(name, str) or not name or os.sep in name:
        raise ValueError(f"name must be a non-empty file name prefix, got {name!r}")
    states = list(states)
    if not states:
        raise ValueError("states is empty: nothing to write")
    for k, state in enumerate(states):
        if not isinstance(state, State):
            raise ValueError(f"states[{k}] must be a sim.State, got {type(state).__name__}")
    dims = {state.x.shape[1] for state in states}
    if len(dims) != 1 or max(dims) > 3:
        raise ValueError(f"states must all have one dimension d <= 3, got {sorted(dims)}")
    try:
        import meshio
    except ImportError as error:
        raise ImportError("sim.write_series needs the optional package 'meshio', which is not "
                          "installed: pip install meshio (or geomsim[io])") from error

    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    paths, entries = [], []
    for k, state in enumerate(states):
        n = state.x.shape[0]
        velocity = _padded(state.v)
        file_name = f"{name}_{k:06d}.{format}"
        path = os.path.join(directory, file_name)
        if format == "vtu":
            cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
            # positions also as point data: ParaView's filters (glyphs, calculators) and
            # scripts read arrays, not only the points' coordinates
            point_data = {"position": _padded(state.x), "velocity": velocity,
                          "mass": state.mass.copy()}
        else:
            cells = []
            point_data = {"vx": velocity[:, 0].copy(), "vy": velocity[:, 1].copy(),
                          "vz": velocity[:, 2].copy(), "mass": state.mass.copy()}
        meshio.Mesh(_padded(state.x), cells, point_data=point_data).write(path)
        paths.append(path)
        entries.append((float(state.t), file_name))
    if format == "vtu":
        index = os.path.join(directory, f"{name}.pvd")
        with open(index, "w", encoding="utf-8") as f:
            f.write(_pvd(entries))
        paths.append(index)
    return paths
