"""The same queries over Dask arrays, and a signed-distance dataset sampler.

Optional: needs the extra ``dask`` (``pip install -e ".[dask]"``); ``import geom``
never imports this module. Nothing here runs a scheduler or a worker pool of its
own: the work goes to whatever Dask scheduler is active (a ``distributed.Client``
the user made, or dask's default threaded scheduler), and the sampler starts a
``LocalCluster`` only when it is given no client.

How a shape travels: it is put in the task graph **once**, as one piece of data
that every chunk's task refers to by key (``dask.delayed(shape, pure=True)``).
On a distributed cluster it is therefore pickled once by the client and copied
to each worker that needs it, not re-serialised with every chunk. Shapes pickle
as plain arrays (vertices, faces, flat tree nodes), so nothing is rebuilt on a
worker; numba's on-disk cache spares recompiling the kernels there.
"""

import hashlib
import os
import uuid
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:
    import dask
    import dask.array as da
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "geom.dask needs the optional dependencies: pip install 'geomsim[dask]'"
    ) from error

from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["query", "sample_signed_distance", "sample_mesh", "DEFAULT_CHUNK_ROWS"]

#: Default rows per chunk when :func:`query` is given a NumPy array. Chosen from
#: ``benchmarks/bench_dask.py``: the fixed cost of a chunk on a LocalCluster is a
#: few milliseconds, so chunks of 2**18 points keep it below a few percent of the
#: work even for the cheapest queries.
DEFAULT_CHUNK_ROWS = 2**18

# method -> (number of packed float64 columns, whether the result is 1-D)
_POINT_METHODS = {
    "contains": 1,
    "signed_distance": 1,
    "normal": 3,
    "closest_point": 5,  # point (3), distance, index
}
_SEGMENT_METHODS = {"intersect_segments": 9}  # hit, t, point (3), normal (3), index


def _as_row_chunked(points, name, chunk_rows):
    """A dask array of shape (n, 3), one chunk across the columns."""
    if isinstance(points, da.Array):
        array = points
    else:
        array = da.from_array(np.asarray(points), chunks=(chunk_rows, -1))
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {array.shape}")
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be real numbers, got dtype {array.dtype}")
    if array.numblocks[1] != 1:
        array = array.rechunk({1: -1})
    return array.astype(np.float64)


def _is_single(points):
    """Whether ``points`` is one point of shape (3,) rather than a batch."""
    return np.ndim(points) == 1 and np.shape(points) == (3,)


def _packed_points(block, shape, method):
    result = getattr(shape, method)(block)
    if method == "closest_point":
        return np.column_stack([result.point, result.distance, result.index.astype(np.float64)])
    if method == "normal":
        return np.asarray(result, dtype=np.float64).reshape(-1, 3)
    return np.asarray(result, dtype=np.float64).reshape(-1, 1)


def _packed_segments(starts, ends, shape):
    hits = shape.intersect_segments(starts, ends)
    return np.column_stack(
        [hits.hit.astype(np.float64), hits.t, hits.point, hits.normal, hits.index]
    ).astype(np.float64)


def query(
    shape: Shape,
    method: str,
    points: Any,
    ends: Any = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
) -> Any:
    """Run one query of ``shape`` over a dask array of points.

    A single point (or segment) of shape ``(3,)`` is accepted as the shapes' own
    queries accept it, and gives results without the batch axis.

    Parameters
    ----------
    shape : geom.Shape
        Any geom shape (it is placed in the graph once and shared by all chunks).
    method : str
        ``"contains"``, ``"signed_distance"``, ``"normal"``, ``"closest_point"``
        or ``"intersect_segments"``.
    points : dask.array.Array or array_like, (n, 3)
        Query points, or the segments' starts for ``intersect_segments``.
        Chunked along rows; other chunkings are rechunked (columns into one chunk).
    ends : dask.array.Array or array_like, (n, 3), optional
        The segments' ends (only for ``intersect_segments``); rechunked to the
        row chunks of ``points``.
    chunk_rows : int
        Rows per chunk for NumPy input.

    Returns
    -------
    dask.array.Array or NamedTuple of dask.array.Array
        ``(n,)`` bool for contains, ``(n,)`` float64 for signed_distance,
        ``(n, 3)`` float64 for normal, :class:`geom.ClosestPoints` or
        :class:`geom.SegmentHits` of dask arrays. Computing them gives results
        bit-identical to the in-process call.

    Examples
    --------
    Signed distances of a million points in chunks of 2**18 rows, with whatever
    scheduler is active (here dask's default threads); ``dask.array.to_zarr`` would
    stream them to disk instead.

    >>> import dask.array as da, geom
    >>> from geom.dask import query
    >>> points = da.random.default_rng(0).uniform(-2, 2, size=(1_000_000, 3),
    ...                                           chunks=(2**18, 3))
    >>> distances = query(geom.Sphere([0, 0, 0], 1.0), "signed_distance", points)
    >>> distances.shape, distances.numblocks
    ((1000000,), (4,))
    >>> bool(distances.min().compute() >= -1.0)
    True
    """
    if not isinstance(shape, Shape):
        raise ValueError(f"shape must be a geom.Shape, got {type(shape).__name__}")
    if method not in _POINT_METHODS and method not in _SEGMENT_METHODS:
        known = sorted([*_POINT_METHODS, *_SEGMENT_METHODS])
        raise ValueError(f"method must be one of {known}, got {method!r}")
    if not isinstance(chunk_rows, (int, np.integer)) or chunk_rows < 1:
        raise ValueError(f"chunk_rows must be a positive integer, got {chunk_rows!r}")
    if _is_single(points) and (ends is None or _is_single(ends)):
        ends = None if ends is None else np.reshape(ends, (1, 3))
        batch = query(shape, method, np.reshape(points, (1, 3)), ends, chunk_rows)
        if isinstance(batch, tuple):
            return type(batch)(*(field[0] for field in batch))
        return batch[0]
    shape_in_graph = dask.delayed(shape, pure=True)
    starts = _as_row_chunked(points, "points", chunk_rows)
    if method in _SEGMENT_METHODS:
        if ends is None:
            raise ValueError("ends is required for intersect_segments")
        ends = _as_row_chunked(ends, "ends", chunk_rows)
        if ends.shape != starts.shape:
            raise ValueError(f"ends must have shape {starts.shape}, got {ends.shape}")
        ends = ends.rechunk(starts.chunks)
        packed = da.map_blocks(
            _packed_segments, starts, ends, shape_in_graph,
            dtype=np.float64, chunks=(starts.chunks[0], (9,)), meta=np.empty((0, 9)),
        )
        return SegmentHits(
            packed[:, 0].astype(bool),
            packed[:, 1],
            packed[:, 2:5],
            packed[:, 5:8],
            packed[:, 8].astype(np.intp),
        )
    if ends is not None:
        raise ValueError(f"ends is only used by intersect_segments, not {method}")
    width = _POINT_METHODS[method]
    packed = da.map_blocks(
        _packed_points, starts, shape_in_graph, method,
        dtype=np.float64, chunks=(starts.chunks[0], (width,)), meta=np.empty((0, width)),
    )
    if method == "contains":
        return packed[:, 0].astype(bool)
    if method == "signed_distance":
        return packed[:, 0]
    if method == "normal":
        return packed
    return ClosestPoints(packed[:, :3], packed[:, 3], packed[:, 4].astype(np.intp))


# ---- the dataset sampler --------------------------------------------------------------


def _mesh_seed(path, seed):
    """A deterministic per-mesh seed from the file name (not its folder) and ``seed``."""
    return [int(seed), zlib.crc32(Path(path).name.encode("utf-8"))]


def sample_mesh(
    mesh: Any,
    n_points: int,
    seed: Any,
    noise: tuple[float, float] = (0.005, 0.05),
    uniform_fraction: float = 0.2,
    padding: float = 0.1,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed-distance samples of one mesh (DeepSDF-style).

    Parameters
    ----------
    mesh : geom.TriangleMesh
    n_points : int
        Number of samples (>= 1).
    seed : int or sequence of int
        Seed of ``numpy.random.default_rng``.
    noise : (2,) float
        Standard deviations of the two Gaussian offsets of surface samples, as
        fractions of the bounding-box diagonal (half the near-surface points each).
    uniform_fraction : float
        Share of points drawn uniformly in the padded bounding box.
    padding : float
        Padding of the bounding box, as a fraction of its diagonal.

    Returns
    -------
    points : (n_points, 3) float64
    sdf : (n_points,) float64
        Signed distance, negative inside (exact parity for closed meshes, the
        generalized winding number otherwise: see ``TriangleMesh.contains``).

    Examples
    --------
    >>> import numpy as np, trimesh, geom
    >>> from geom.dask import sample_mesh
    >>> cube = trimesh.creation.box()
    >>> points, sdf = sample_mesh(geom.TriangleMesh(cube.vertices, cube.faces), 1000, seed=0)
    >>> points.shape, bool(np.all(np.abs(sdf) <= 1.0)), bool((sdf < 0).any())
    ((1000, 3), True, True)
    """
    rng = np.random.default_rng(seed)
    lower, upper = mesh.bounds()
    diagonal = float(np.linalg.norm(upper - lower)) or 1.0
    n_uniform = int(round(n_points * uniform_fraction))
    n_surface = n_points - n_uniform
    triangles = mesh.vertices[mesh.faces]
    areas = 0.5 * np.linalg.norm(
        np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    weights = areas / areas.sum() if areas.sum() > 0 else None
    chosen = rng.choice(len(triangles), size=n_surface, p=weights)
    # Uniform point in a triangle by the square-root map (Osada et al. 2002, eq. 1).
    r1, r2 = rng.random(n_surface), rng.random(n_surface)
    s = np.sqrt(r1)
    tri = triangles[chosen]
    surface = (
        (1 - s)[:, None] * tri[:, 0] + (s * (1 - r2))[:, None] * tri[:, 1]
        + (s * r2)[:, None] * tri[:, 2]
    )
    scales = np.where(np.arange(n_surface) % 2 == 0, noise[0], noise[1]) * diagonal
    near = surface + rng.standard_normal((n_surface, 3)) * scales[:, None]
    pad = padding * diagonal
    uniform = rng.uniform(lower - pad, upper + pad, size=(n_uniform, 3))
    points = np.concatenate([near, uniform])
    return points, mesh.signed_distance(points)


def _output_names(paths):
    """The ``.npz`` name of each input: its stem, plus a short hash of its resolved path
    where two inputs share a stem (``a.stl`` and ``b/a.ply``), so no output overwrites
    another and a rerun with the same inputs finds the same names."""
    stems = [Path(p).stem for p in paths]
    names = []
    for path, stem in zip(paths, stems, strict=True):
        if stems.count(stem) > 1:
            digest = hashlib.sha1(str(Path(path).resolve()).encode()).hexdigest()[:8]
            stem = f"{stem}-{digest}"
        names.append(stem + ".npz")
    return names


def _sample_file(path, target, n_points, seed, options):
    """Sample one mesh file into ``target`` (a ``.npz`` path); returns (path, status, detail)."""
    from .mesh import TriangleMesh

    target = Path(target)
    if target.exists():
        return str(path), "skipped", str(target)
    try:
        mesh = TriangleMesh.load(path)
        points, sdf = sample_mesh(mesh, n_points, _mesh_seed(path, seed), **options)
    except Exception as error:  # a bad file is reported, never stops the run
        return str(path), "failed", f"{type(error).__name__}: {error}"
    # Write under a temporary name in the same folder, then rename: an interrupted
    # run leaves no half-written .npz behind, and os.replace is atomic. open(..., "xb")
    # rather than tempfile.mkstemp, whose files are 0600: outputs get the user's umask.
    temporary = target.with_name(f".{target.stem}.{uuid.uuid4().hex}.tmp")
    try:
        with open(temporary, "xb") as stream:
            np.savez(stream, points=points, sdf=sdf, is_closed=np.bool_(mesh.is_closed))
        os.replace(temporary, target)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
    return str(path), "done", str(target)


def sample_signed_distance(
    paths: "str | os.PathLike[str] | Sequence[str | os.PathLike[str]]",
    n_points: int,
    out_dir: "str | os.PathLike[str]",
    client: Any = None,
    seed: int = 0,
    progress: bool = True,
    **options: Any,
) -> dict[str, list]:
    """Sample signed distances of many mesh files on a Dask cluster, one ``.npz`` each.

    For each mesh: points on the surface offset by Gaussian noise at two scales,
    plus points uniform in the padded bounds (see :func:`sample_mesh`), with their
    signed distances and whether the mesh is closed. Each file holds ``points
    (n, 3) float64``, ``sdf (n,) float64`` and ``is_closed ()`` bool.

    Parameters
    ----------
    paths : sequence of str or Path
        Mesh files (any format trimesh reads).
    n_points : int
        Samples per mesh (>= 1).
    out_dir : str or Path
        Output folder (created if missing). Each mesh is written to ``<stem>.npz``, or
        ``<stem>-<hash>.npz`` where several inputs share a stem (the hash is of the
        input's resolved path). Finished meshes are skipped on a rerun.
    client : distributed.Client, optional
        Where to run; without one a ``LocalCluster`` is started for the call.
    seed : int
        Base seed; each mesh's seed also depends on its file name, so results do
        not depend on the order of ``paths`` or on the cluster.
    progress : bool
        Show a progress bar.
    **options
        Passed to :func:`sample_mesh` (``noise``, ``uniform_fraction``, ``padding``).

    Returns
    -------
    dict
        ``{"done": [...], "skipped": [...], "failed": [(path, reason), ...]}``.

    Examples
    --------
    Two meshes on a one-worker in-process cluster; the second run skips both.

    >>> import pathlib, tempfile, numpy as np, trimesh
    >>> from distributed import Client
    >>> from geom.dask import sample_signed_distance
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = trimesh.creation.box().export(folder / "box.stl")
    >>> _ = trimesh.creation.icosphere(2).export(folder / "ball.stl")
    >>> paths = sorted(folder.glob("*.stl"))
    >>> with Client(processes=False, n_workers=1, threads_per_worker=1,
    ...             dashboard_address=None) as client:
    ...     first = sample_signed_distance(paths, 500, folder / "out", client=client,
    ...                                    progress=False)
    ...     again = sample_signed_distance(paths, 500, folder / "out", client=client,
    ...                                    progress=False)
    >>> len(first["done"]), len(again["skipped"]), first["failed"]
    (2, 2, [])
    >>> sorted(np.load(folder / "out" / "box.npz"))
    ['is_closed', 'points', 'sdf']
    """
    from distributed import Client, LocalCluster, as_completed
    from tqdm.auto import tqdm

    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [str(p) for p in paths]
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ValueError(f"n_points must be an integer >= 1, got {n_points!r}")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"out_dir {str(out_dir)!r} exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    targets = [str(out_dir / name) for name in _output_names(paths)]
    own_cluster = client is None
    if own_cluster:
        cluster = LocalCluster(processes=True, threads_per_worker=1, dashboard_address=None)
        client = Client(cluster)
    report: dict[str, list] = {"done": [], "skipped": [], "failed": []}
    try:
        futures = [
            client.submit(_sample_file, p, target, int(n_points), seed, options, pure=False)
            for p, target in zip(paths, targets, strict=True)
        ]
        with tqdm(total=len(futures), desc="sampling meshes", disable=not progress) as bar:
            for future in as_completed(futures):
                path, status, detail = future.result()
                if status == "failed":
                    report["failed"].append((path, detail))
                    bar.write(f"skipped {path}: {detail}")
                else:
                    report[status].append(path)
                bar.update()
    finally:
        if own_cluster:
            client.close()
            cluster.close()
    for key in ("done", "skipped"):
        report[key].sort()
    report["failed"].sort()
    return report
