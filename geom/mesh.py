"""Triangle meshes, closed or open: :class:`TriangleMesh`.

Exact where it decides (inside/outside, on the surface, which faces a segment crosses), fast
by an :class:`geom.AABBTree` over the faces and batched numba kernels
(:mod:`geom._kernels.mesh`).
"""

import numpy as np
from numpy.typing import ArrayLike

from . import _array
from ._jit import n_chunks
from ._notice import compile_notice
from .bvh import AABBTree
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["TriangleMesh"]

# Points whose offset from their closest feature is below this fraction of their distance to
# the feature's nearest corner get the surface's (pseudo)normal: there rounding (a few ulps of
# that distance) dominates the offset's direction (see TriangleMesh._feature_offset).
_SURFACE_TOLERANCE = 2.0**-40
# normal returned where no surface normal is defined (every face near the point has zero area)
_FALLBACK_AXIS = np.array([0.0, 0.0, 1.0])
# the smallest positive float64 (subnormal): the magnitude of signed_distance at points inside
# whose distance rounds to 0
_TINIEST = float(np.nextafter(0.0, 1.0))
# batches at least this large are queried in Morton order (cache locality)
_SORT_QUERIES_FROM = 1024
# Segments are sorted spatially only on meshes this large: below, the sort and the copies
# cost more than they save (1M random segments on 20k / 82k / 328k faces: 0.28 / 0.43 /
# 0.69 s unsorted, 0.46 / 0.53 / 0.69 s sorted; 1M segments on the 2.09M-face surface of
# bench_heightfield: 2.2 s unsorted, 1.4 s sorted)
_SORT_SEGMENTS_FROM_FACES = 2**19
# samples per piece between crossings for the inside length of open meshes (changes of
# the winding number across holes are located by bisection between samples)
_OPEN_INSIDE_SAMPLES = 8
# attributes of a mesh made by with_vertices computed on first use (see __getattr__)
_LAZY_NORMALS = frozenset(["orientation", "face_normals", "vertex_normals", "edge_normals",
                           "fallback_normals", "face_orientation",
                           "is_consistently_oriented", "is_orientable"])
# default vertex-merge distance of load / from_trimesh, relative to the largest coordinate
_MERGE_TOLERANCE = 2.0**-40


def _merge_vertices(vertices, faces, tolerance):
    """Merge vertices closer than ``tolerance``; faces keep their order.

    Bit-identical coordinates (``-0.0 == 0.0``) always merge. With ``tolerance > 0``, vertices
    linked by chains of pairs closer than ``tolerance`` merge too, onto the first of them (by
    index): those vertices move by at most the chain's length. Returns the merged ``(v', 3)``
    vertices (in order of first occurrence) and re-indexed faces.
    """
    if vertices.shape[0] == 0:
        return vertices, faces
    canonical = vertices + 0.0  # -0.0 + 0.0 == +0.0 under round-to-nearest
    _, first, inverse = np.unique(canonical, axis=0, return_index=True, return_inverse=True)
    representative = first[inverse.reshape(-1)]  # first vertex with the same coordinates
    if tolerance > 0.0:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        unique_rows = np.sort(first)
        pairs = cKDTree(vertices[unique_rows]).query_pairs(tolerance, output_type="ndarray")
        if pairs.size:
            k = unique_rows.size
            graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(k, k))
            _, label = connected_components(graph, directed=False)
            lowest = np.full(label.max() + 1, vertices.shape[0], dtype=np.intp)
            np.minimum.at(lowest, label, unique_rows)
            remap = np.arange(vertices.shape[0])
            remap[unique_rows] = lowest[label]
            representative = remap[representative]
    kept, rank = np.unique(representative, return_inverse=True)
    return np.ascontiguousarray(vertices[kept]), np.ascontiguousarray(rank.reshape(-1)[faces])


class _Arrays:
    """``vertices`` and ``faces`` of another library's mesh, for ``from_trimesh``."""

    def __init__(self, vertices, faces):
        self.vertices = vertices
        self.faces = faces


def _optional(module, caller, package):
    """Import an optional dependency, or raise ImportError saying what to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise ImportError(f"{caller} needs the optional package {package!r}, which is not "
                          f"installed: pip install {package}") from error


def _signed(distance, inside):
    """``-distance`` inside, ``distance`` elsewhere; inside, a distance that rounded to 0 (a
    point a few ulps from a face) becomes the smallest subnormal, ``-5e-324``, so that the
    sign agrees with ``contains`` (``-0.0 < 0`` is False)."""
    return np.where(inside, -np.maximum(distance, _TINIEST), distance)


class TriangleMesh(Shape):
    """A triangle mesh, closed or open, with exact inside tests and exact segment crossings.

    Parameters
    ----------
    vertices : (v, 3) array_like of float
        Vertex coordinates, each 0 or of magnitude within ``[2**-100, 2**100]`` (about
        7.9e-31 to 1.3e30; see *Range* below). Unused vertices are allowed.
    faces : (m, 3) array_like of int
        Vertex indices of each triangle, ``0 <= index < v``; ``m >= 1``. The face normal is
        ``(b - a) x (c - a)`` for a face ``(a, b, c)``.

    Attributes
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    is_closed : bool
        Every edge is used by an even number of faces (the faces are a cycle mod 2: they
        bound a solid, whatever their orientation), so the exact parity test below applies.
        Faces with a repeated vertex index (e.g. ``(i, i, j)``) are left out of this count
        and out of the inside test: they have zero area, and under the symbolic perturbation
        that breaks ties their vertices stay coincident, so a ray never crosses them. Faces
        with zero area but distinct indices (coincident or collinear vertices) do count.
    is_consistently_oriented : bool
        The faces as given are consistently oriented: every edge used by two or more faces
        runs as often in one direction as in the other.
    is_orientable : bool
        Every piece (faces linked through edges used exactly twice) could be oriented
        consistently (False for a Moebius strip).
    face_orientation : (m,) int8
        +1 for a face whose normal is reported as given, -1 for one reported reversed. Each
        piece is oriented consistently by a walk over its edges used twice, then as a whole
        outward: a piece that is closed by itself gets a positive signed volume, or a
        negative one where it bounds a cavity of a closed mesh (its points inside the rest
        by exact parity: the inner shell of a hollow ball faces the hollow); any other piece
        keeps the caller's orientation on the larger part of its area. The faces themselves
        are never changed.
    orientation : int
        +1 when no face is reversed, -1 when every face is (an inside-out mesh), 0 otherwise.
    face_normals : (m, 3) float64
        Unit normals ``face_orientation * (b - a) x (c - a) / |...|``: outward for a closed
        mesh; zero rows for zero-area faces. Vertex and edge pseudonormals, the winding number
        and segment hits use these orientations.
    vertex_normals : (v, 3) float64
        Angle-weighted pseudonormals (Baerentzen & Aanaes 2005); zero where undefined.
    edge_normals : (m, 3, 3) float64
        ``edge_normals[f, k]``: pseudonormal of face ``f``'s edge opposite its corner ``k``
        (the sum of the unit normals of all faces on that edge, normalised).
    tree : geom.AABBTree
        Bounding-volume hierarchy over the face boxes; kept as its record ``face_tree``
        (:class:`geom._kernels.tree.FlatTree`, what the kernels take).
    winding_parts : int
        The per-node data of the hierarchical winding number (:mod:`geom._kernels.winding`)
        is kept as the record ``winding_data`` (:class:`geom._kernels.tree.WindingData`) of
        ``winding_parts`` arrays, built on the first call of ``winding_number`` (or of
        ``contains`` for a mesh that is not closed); 0 until then.
        A pickle holds it once built: query one point before pickling an open mesh for many
        workers to save each of them the build (about 1.2 microseconds per face).

    Notes
    -----
    *Inside.* For a closed mesh, ``contains`` is an exact ray-parity test: an axis-parallel
    ray from the point toward the nearest side of the bounds, ending beyond them, crossings
    counted by ``segment_triangle_crossing`` of :mod:`geom._kernels.triangle` with
    Simulation of Simplicity (every shared edge or vertex is counted once, never twice), and
    a point exactly on the surface (decided by exact ``orient3d`` and ``orient2d``) is not
    inside. The answer is the exact answer for the float64 input, with no tolerance. It
    needs only what ``is_closed`` checks (every edge used an even number of times: then
    every ray from a point crosses the faces with the same parity), not the orientation: a
    closed mesh with flipped faces gets the same answer as the consistent one.
    Self-intersecting closed meshes get the parity answer (a point inside two overlapping
    shells is outside; faces given twice cancel), and an inside-out closed mesh the same
    answer as the outward one. For a mesh that is not closed, ``contains`` is
    ``winding_number >= 0.5`` (Jacobson et al. 2013), evaluated hierarchically (Barill et al.
    2018, ``beta = 4``) and re-evaluated exactly (to rounding) wherever the hierarchical
    error bound of :mod:`geom._kernels.winding` cannot decide the comparison
    (``winding_at_least``).
    A point on an open surface has winding number about 1/2 and may go either way.

    *Distance.* Closest points are exact to rounding (an ordered depth-first tree search,
    nearer child first, with the barycentric closest-point kernel; each query is seeded
    with the previous one's face, which bounds the search without changing the answer);
    zero-area faces count as their segment or point.
    ``signed_distance`` carries the sign of ``contains`` (0 on the surface); inside, where
    the distance rounds to 0 (a point a few ulps from a face), it is ``-5e-324`` (the
    smallest subnormal), never ``-0.0``: ``signed_distance < 0`` is ``contains`` everywhere.

    *Normals.* ``normal`` is ``sign * (p - q) / |p - q|`` (``q`` the closest point, ``sign``
    -1 inside), the gradient of the signed distance, with ``p - q`` recomputed from the
    closest feature's own corners (``((p - a) . n) n`` in a face's region, the part of
    ``p - a`` across the edge near an edge, ``p - a`` at a vertex; ``a`` the feature's
    corner nearest to ``q``): its rounding error is a few ulps of ``|p - a|``, the local
    feature size, not of the coordinates, so a mesh far from the origin or a small part of a
    mesh with far vertices gets the same normals as at the origin. Where that offset is
    below ``2**-40 |p - a|`` (rounding could dominate its direction) the surface's normal is
    returned instead: the face normal inside a face, the edge or vertex pseudonormal where
    the closest point's barycentric coordinates have exact zeros. Where that is undefined
    (zero-area faces, opposite faces cancelling) the face's vertex pseudonormals are
    averaged, and as a last resort ``(0, 0, 1)`` is returned: never NaN.

    *Hessian.* ``signed_distance_hessian`` (:func:`geom._hessian.mesh_hessian`) is 0 where
    the closest point is inside a face, ``sign (I - u u^T - e e^T) / d`` where it is on an
    edge ``e`` and ``sign (I - u u^T) / d`` at a vertex (``u`` the unit direction from the
    closest point, ``d`` the distance), decided by the same exact barycentric zeros as the
    normals (a point straight above a face, on its normal, counts as in the face, as it
    must where the faces around an edge are coplanar); 0 on the surface itself
    (``d = 0``), where it does not exist.

    *Segments.* ``intersect_segments`` reports the smallest ``t`` over the faces the segment
    meets (closed triangles: edges and vertices count; a segment lying in a face's plane does
    not hit that face; a zero-length segment hits, at t = 0, where its point lies on a
    face), with the outward face normal of the face hit. The first segment query builds the
    search's own eight-wide tree and a copy of the faces' corners in its order (about 120
    bytes a face, 0.15 s for 328k faces), kept for the next ones.

    *Range.* Every coordinate of the vertices and of query points and segment ends must be
    0 or of magnitude within ``[2**-100, 2**100]`` (about 7.9e-31 to 1.3e30:
    ``geom._array.MIN_COORDINATE`` and ``MAX_COORDINATE``); others raise ``ValueError``
    naming the argument. The one exception: ``contains`` of a closed mesh (exact parity,
    exact predicates only) takes any finite point. The kernels multiply coordinate
    differences (up to four for closest points and crossings, up to eight in the winding
    number's far field), which this keeps normal floats: outside about 1e-77 .. 1e77
    closest points and crossings were wrong (wrong features, inf distances, NaN normals,
    NaN crossing parameters), the winding number from about 1e44. Inside the range the
    answers scale exactly with a power of two. A power-of-two rescaling of the input is
    exact and brings any mesh into range.

    *Ties.* Every answer is independent of the trees' shapes (so that
    :meth:`with_vertices`, which refits the trees, answers bit for bit like a fresh build):
    ``closest_point`` is the minimum over all faces of the computed ``(squared distance,
    face index)``, equal distances going to the smaller face index (the tree search prunes
    a box only when it is farther than the best face by more than rounding can explain);
    ``intersect_segments`` reports the smallest computed ``t`` over all faces, equal ``t``
    going to the smaller face index (boxes are pruned only beyond ``t + 2**-36``); the
    closed inside test is an exact parity count, whatever the order of the faces.

    *Loading.* :meth:`load` and :meth:`from_trimesh` merge coincident vertices (STL stores
    every triangle separately; without merging no STL would be closed): bit-identical ones,
    and by default those within ``2**-40`` times the largest coordinate (exporter rounding
    noise; featuretype.STL writes ``-2.7e-16`` for some zeros). Pass ``merge_tolerance=0`` to
    keep geometry bit-exact. The constructor itself never merges.

    Examples
    --------
    >>> import geom
    >>> vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    >>> faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    >>> tet = geom.TriangleMesh(vertices, faces)
    >>> tet.is_closed, tet.is_consistently_oriented
    (True, True)
    >>> tet.contains([[0.1, 0.1, 0.1], [1, 1, 1]])
    array([ True, False])
    >>> float(tet.signed_distance([0.1, 0.1, -1.0])), int(tet.closest_point([0.1, 0.1, -1.0]).index)
    (1.0, 0)
    >>> hits = tet.intersect_segments([0.1, 0.1, -1.0], [0.1, 0.1, 1.0])
    >>> float(hits.t), hits.normal
    (0.5, array([ 0.,  0., -1.]))
    """

    def __init__(self, vertices: ArrayLike, faces: ArrayLike) -> None:
        source_vertices, source_faces = vertices, faces
        vertices = _array.as_array(vertices, "vertices")
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices must have shape (v, 3), got {vertices.shape}")
        _array.check_magnitudes(vertices, "vertices")
        faces = _array.as_array(faces, "faces", dtype=np.intp)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3) (triangles), got {faces.shape}")
        if faces.shape[0] == 0:
            raise ValueError("faces is empty: a TriangleMesh needs at least one face")
        faces = _array.as_indices(faces, "faces", 3, vertices.shape[0])
        self.vertices = _array.frozen(vertices, source_vertices)
        self.faces = _array.frozen(faces, source_faces)
        with compile_notice("TriangleMesh construction"):
            self._build()

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_trimesh(cls, mesh, merge_vertices=True, merge_tolerance=None):
        """A TriangleMesh from a ``trimesh.Trimesh`` (its ``vertices`` and ``faces``).

        Parameters
        ----------
        mesh : trimesh.Trimesh
        merge_vertices : bool
            Merge coincident vertices (default True; face order is kept).
        merge_tolerance : float, optional
            Vertices closer than this merge onto the first of them. Default
            ``2**-40`` times the largest absolute coordinate (about 1e-12 relative): only
            rounding noise of the exporter, e.g. ``-2.7e-16`` written for ``0``. Pass 0 to merge
            bit-identical coordinates only (geometry then unchanged).

        Examples
        --------
        >>> import trimesh, geom
        >>> geom.TriangleMesh.from_trimesh(trimesh.creation.box())
        TriangleMesh(vertices=8, faces=12, is_closed=True)
        """
        vertices = _array.as_array(np.asarray(mesh.vertices), "vertices")
        faces = _array.as_array(np.asarray(mesh.faces), "faces", dtype=np.intp)
        if merge_tolerance is not None:
            merge_tolerance = _array.as_nonnegative(merge_tolerance, "merge_tolerance")
        if vertices.ndim == 2 and vertices.shape[1] == 3 and faces.ndim == 2 and merge_vertices:
            if faces.size and faces.min() >= 0 and faces.max() < vertices.shape[0]:
                if merge_tolerance is None:
                    merge_tolerance = _MERGE_TOLERANCE * float(np.abs(vertices).max())
                vertices, faces = _merge_vertices(vertices, faces, merge_tolerance)
        return cls(vertices, faces)

    @classmethod
    def load(cls, path, merge_vertices=True, merge_tolerance=None):
        """Read any mesh format trimesh reads (STL, OBJ, PLY, OFF, GLB, ...).

        The file is read with ``trimesh.load(path, force="mesh", process=False)`` (scenes are
        concatenated, nothing is repaired), then coincident vertices are merged as in
        :meth:`from_trimesh` (STL stores every triangle apart: without merging no STL file
        would be closed).

        Parameters
        ----------
        path : str or os.PathLike
        merge_vertices, merge_tolerance
            As in :meth:`from_trimesh`.

        Raises
        ------
        FileNotFoundError
            No file at ``path``.
        ValueError
            ``path`` is a directory, has a format trimesh does not read, or the file is
            corrupt, truncated or holds no valid triangles (NaN coordinates, indices out of
            range); the message names the file and the reason. Whatever the reader raised
            (``IndexError``, ``NotImplementedError``, ...) is chained as the cause.

        Examples
        --------
        STL stores each triangle's corners apart; they are merged on loading:

        >>> import pathlib, tempfile, trimesh, geom
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "box.stl"
        >>> _ = trimesh.creation.box().export(path)
        >>> geom.TriangleMesh.load(path)
        TriangleMesh(vertices=8, faces=12, is_closed=True)
        >>> geom.TriangleMesh.load(path.with_name("missing.stl"))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        FileNotFoundError: [Errno 2] no such mesh file: '...missing.stl'
        """
        import os

        if not isinstance(path, (str, os.PathLike)):
            raise ValueError(f"path must be a file name (str or os.PathLike), got {path!r}")
        name = os.fspath(path)
        if isinstance(name, bytes):
            name = os.fsdecode(name)
        if not os.path.exists(name):
            raise FileNotFoundError(2, "no such mesh file", name)
        if os.path.isdir(name):
            raise ValueError(f"mesh file {name!r} is a directory")
        import trimesh

        try:
            mesh = trimesh.load(name, force="mesh", process=False)
        except (PermissionError, MemoryError):
            raise
        except Exception as error:  # any reader failure is a bad file, reported as such
            reason = str(error) or type(error).__name__
            raise ValueError(f"mesh file {name!r} could not be read ({type(error).__name__}: "
                             f"{reason}): corrupt, truncated or of an unsupported format"
                             ) from error
        if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            raise ValueError(f"mesh file {name!r} holds no triangles (empty, truncated, of an "
                             "unsupported format, or points or lines only)")
        try:
            return cls.from_trimesh(mesh, merge_vertices=merge_vertices,
                                    merge_tolerance=merge_tolerance)
        except ValueError as error:
            if "merge_tolerance" in str(error):
                raise
            raise ValueError(f"mesh file {name!r} holds an invalid mesh: {error}") from error

    @classmethod
    def from_open3d(cls, mesh, merge_vertices=True, merge_tolerance=None):
        """A TriangleMesh from an ``open3d.geometry.TriangleMesh`` (its ``vertices`` and
        ``triangles``), merged as in :meth:`from_trimesh`.

        Parameters
        ----------
        mesh : open3d.geometry.TriangleMesh
        merge_vertices : bool
        merge_tolerance : float, optional
            See :meth:`from_trimesh`.

        Examples
        --------
        Open3D is optional: the example checks the result only where it loads.

        >>> import geom
        >>> try:
        ...     import open3d as o3d
        ... except (ImportError, OSError):
        ...     o3d = None
        >>> if o3d is not None:
        ...     box = geom.TriangleMesh.from_open3d(o3d.geometry.TriangleMesh.create_box())
        ...     assert box.is_closed and box.n_faces == 12
        """
        return cls.from_trimesh(_Arrays(np.asarray(mesh.vertices), np.asarray(mesh.triangles)),
                                merge_vertices=merge_vertices, merge_tolerance=merge_tolerance)

    def to_trimesh(self):
        """The same vertices and faces as a ``trimesh.Trimesh`` (copies; ``process=False``,
        so nothing is merged, reordered or repaired).

        Returns
        -------
        trimesh.Trimesh

        Examples
        --------
        >>> import geom
        >>> mesh = geom.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
        >>> mesh.to_trimesh().faces.tolist()
        [[0, 1, 2]]
        """
        import trimesh

        return trimesh.Trimesh(vertices=self.vertices.copy(), faces=self.faces.copy(),
                               process=False)

    def to_open3d(self):
        """The same vertices and faces as an ``open3d.geometry.TriangleMesh``.

        Open3D is optional (``pip install open3d``); without it this raises ImportError.

        Returns
        -------
        open3d.geometry.TriangleMesh

        Examples
        --------
        >>> import geom
        >>> mesh = geom.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
        >>> try:
        ...     import open3d
        ... except (ImportError, OSError):  # optional: checked only where it loads
        ...     open3d = None
        >>> if open3d is not None:
        ...     assert len(mesh.to_open3d().triangles) == 1
        """
        o3d = _optional("open3d", "TriangleMesh.to_open3d", "open3d")
        return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.vertices.copy()),
                                         o3d.utility.Vector3iVector(self.faces.astype(np.int32)))

    def to_pyvista(self):
        """The same vertices and faces as a ``pyvista.PolyData`` of triangles.

        PyVista is optional (``pip install pyvista``); without it this raises ImportError.

        Returns
        -------
        pyvista.PolyData

        Examples
        --------
        >>> import geom
        >>> mesh = geom.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
        >>> import importlib.util
        >>> if importlib.util.find_spec("pyvista"):  # optional: checked where installed
        ...     assert mesh.to_pyvista().n_cells == 1
        """
        pv = _optional("pyvista", "TriangleMesh.to_pyvista", "pyvista")
        cells = np.empty((self.n_faces, 4), dtype=np.int64)
        cells[:, 0] = 3  # VTK's cell array: the vertex count, then the vertex ids
        cells[:, 1:] = self.faces
        return pv.PolyData(self.vertices.copy(), cells.ravel())

    def _build(self):
        from ._kernels import mesh as _k

        v, f = self.vertices, self.faces
        lower, upper, unit, angles, volume_terms, self.repeated_index = _k.face_geometry(v, f)
        # the tree is kept as its record (see the tree property)
        self.face_tree = AABBTree(lower, upper).flat

        # closed for parity: every edge used an even number of times, whatever the
        # orientation (a topological property: with_vertices reuses the edge ids)
        self.edge_id, n_edges = _k.match_edges(f, v.shape[0])
        self.n_edges = int(n_edges)
        self._set_geometry(unit, angles, volume_terms)

    def _set_geometry(self, unit, angles, volume_terms):
        """Everything that depends on the vertex positions besides the tree."""
        self._set_bounds()
        self._set_normals(unit, angles, volume_terms)

    def _set_bounds(self):
        self._bounds = np.stack([self.face_tree.node_lower[0], self.face_tree.node_upper[0]])
        self.scale = float(max(np.abs(self._bounds).max(), np.finfo(float).tiny))

    def _set_normals(self, unit, angles, volume_terms):
        from ._kernels import mesh as _k
        from ._kernels.orient import orient_faces

        # faces oriented outward per piece (the caller's faces and their order are kept:
        # only normals turn); outward depends on the positions, so a refit redoes it
        flip, closed, consistent, orientable = orient_faces(
            self.vertices, self.faces, self.repeated_index, self.edge_id, self.n_edges,
            self.face_tree)
        self.is_closed = bool(closed)
        self.is_consistently_oriented = bool(consistent)
        self.is_orientable = bool(orientable)
        self.face_orientation = flip
        self.orientation = int(1 if np.all(flip > 0) else -1 if np.all(flip < 0) else 0)
        unit = unit * flip[:, None]
        self.face_normals = unit
        # angle-weighted vertex and edge pseudonormals (Baerentzen & Aanaes 2005) and the
        # last-resort normal of each face
        self.vertex_normals, self.edge_normals, self.fallback_normals = _k.pseudonormals(
            self.faces, self.vertices.shape[0], unit, angles, self.edge_id, self.n_edges,
            _FALLBACK_AXIS)
        self.normals_pending = False

    def __getattr__(self, name):
        # Called only for attributes that are not there: the normals and the orientation
        # of a mesh made by with_vertices are computed on their first use.
        if name in _LAZY_NORMALS and self.__dict__.get("normals_pending"):
            from ._kernels import mesh as _k

            _, _, unit, angles, volume_terms, _ = _k.face_geometry(self.vertices, self.faces)
            self._set_normals(unit, angles, volume_terms)
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def with_vertices(self, new_vertices):
        """This mesh with new vertex positions: same faces, the tree refitted, not rebuilt.

        The face tree keeps its topology and gets the new boxes bottom-up (O(m)); so does
        the segment search's eight-wide tree when it was built. Connectivity (``faces``,
        ``is_closed``, edges) is shared with this mesh; the bounds are recomputed, and the
        face normals, pseudonormals and ``orientation`` on their first use (by ``normal``,
        ``intersect_segments`` or the attributes themselves: about as long again as the
        refit). The original is unchanged.

        Parameters
        ----------
        new_vertices : (v, 3) array_like of float
            Finite, as many vertices as this mesh has.

        Returns
        -------
        TriangleMesh

        Notes
        -----
        The result answers ``contains``, ``signed_distance``, ``closest_point``, ``normal``
        and ``intersect_segments`` bit for bit like ``TriangleMesh(new_vertices, faces)``:
        every answer is the one a brute-force pass over all faces would give, whatever the
        tree (see *Ties* in the class Notes). Only the tree's speed depends on its shape:
        after large deformations a refitted tree may search more boxes; :meth:`rebuild`
        makes a fresh one. For a mesh that is not closed, ``contains`` compares the winding
        number with 1/2 through the tree (``winding_number`` and its data are rebuilt lazily
        on the refitted tree), so the two may differ where the winding number is within
        rounding of 1/2: points on the open surface itself.

        Examples
        --------
        >>> import numpy as np, geom
        >>> vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
        >>> tet = geom.TriangleMesh(vertices, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        >>> bool(tet.with_vertices(2 * vertices).contains([1.5, 0.2, 0.2]))
        True
        """
        source = new_vertices
        vertices = _array.as_array(new_vertices, "new_vertices")
        if vertices.shape != self.vertices.shape:
            raise ValueError(f"new_vertices must have shape {self.vertices.shape} (as many "
                             f"vertices as the mesh), got {vertices.shape}")
        _array.check_magnitudes(vertices, "new_vertices")
        from ._kernels import mesh as _k
        from ._kernels.bvh import refitted

        mesh = TriangleMesh.__new__(TriangleMesh)
        mesh.vertices = _array.frozen(vertices, source)
        # connectivity: shared
        for name in ("faces", "repeated_index", "edge_id", "n_edges", "is_closed"):
            setattr(mesh, name, getattr(self, name))
        # the tree: topology shared, boxes refitted from the leaves up
        tree = self.face_tree
        mesh.face_tree = refitted(tree, *_k.refit_boxes(mesh.vertices, self.faces, tree.order))
        mesh._set_bounds()
        mesh.normals_pending = True  # see __getattr__
        if "wide_tree" in self.__dict__:  # the segment search's tree, refitted likewise
            from ._kernels.widebvh import aligned_nodes, refit_packed

            wide = self.wide_tree
            corners = mesh.vertices[self.faces[wide.order]].reshape(-1, 9)
            nodes = aligned_nodes(wide.nodes.shape[0])
            nodes[...] = wide.nodes
            children = nodes.view(np.int32)
            refit_packed(nodes, children, corners)
            mesh.wide_tree = wide._replace(corners=corners, nodes=nodes, children=children)
        return mesh

    def rebuild(self):
        """The same mesh with freshly built trees (after :meth:`with_vertices` has refitted
        them through large deformations). Same answers, possibly faster queries.

        Returns
        -------
        TriangleMesh

        Examples
        --------
        >>> import numpy as np, trimesh, geom
        >>> ball = trimesh.creation.icosphere(2)
        >>> mesh = geom.TriangleMesh(ball.vertices, ball.faces)
        >>> moved = mesh.with_vertices(mesh.vertices * [3.0, 1.0, 1.0])  # refitted, not rebuilt
        >>> fresh = moved.rebuild()
        >>> points = np.array([[2.5, 0, 0], [0, 0.5, 0], [0, 2, 0]])
        >>> same = fresh.signed_distance(points) == moved.signed_distance(points)
        >>> fresh.contains(points), bool(same.all())
        (array([ True,  True, False]), True)
        """
        return TriangleMesh(self.vertices, self.faces)

    # -- properties -----------------------------------------------------------------------

    @property
    def n_faces(self):
        """Number of faces ``m``."""
        return self.faces.shape[0]

    def bounds(self):
        """``(2, 3)`` float64: lower and upper corner of the faces' vertices.

        Examples
        --------
        >>> import trimesh, geom
        >>> geom.TriangleMesh.from_trimesh(trimesh.creation.box()).bounds()
        array([[-0.5, -0.5, -0.5],
               [ 0.5,  0.5,  0.5]])
        """
        return self._bounds.copy()

    def __repr__(self):
        return (f"TriangleMesh(vertices={self.vertices.shape[0]}, faces={self.n_faces}, "
                f"is_closed={self.is_closed})")

    @property
    def tree(self):
        """The :class:`geom.AABBTree` over the face boxes (item ``i`` is face ``i``).

        The mesh keeps the tree as its record ``face_tree`` (so a pickle holds arrays only);
        this wraps an AABBTree around it without rebuilding anything (a new one on each
        access: its face boxes in face order are made from the record).
        """
        return AABBTree.from_flat(self.face_tree)

    @property
    def winding_parts(self):
        """Arrays of the winding number's record ``winding_data``; 0 until it is built."""
        data = self.__dict__.get("winding_data")
        return 0 if data is None else len(data)

    # -- queries --------------------------------------------------------------------------

    def _in_spatial_order(self, kernel, points, *args):
        """``kernel(points, *args)`` run on the rows in Morton order (neighbouring queries
        share cached tree nodes: several times faster on large batches); results come back
        in the callers' order. ``points`` and every array in ``args`` have one row per query;
        ``kernel`` returns a tuple of arrays with one row per query."""
        if points.shape[0] < _SORT_QUERIES_FROM:
            return kernel(points, *args)
        from ._kernels.kdtree import spatial_order

        perm = spatial_order(points, self._bounds[0], self._bounds[1])
        results = kernel(np.ascontiguousarray(points[perm]),
                         *(np.ascontiguousarray(a[perm]) for a in args))
        out = []
        for r in results:
            back = np.empty_like(r)
            back[perm] = r
            out.append(back)
        return tuple(out)

    def _closest(self, points):
        from ._kernels import mesh as _k

        def kernel(p):
            return _k.closest_points(p, self.vertices, self.faces, self.face_tree,
                                     n_chunks(p.shape[0]))

        return self._in_spatial_order(kernel, points)

    def _closest_point(self, points):
        _array.check_magnitudes(points, "points", low=0.0)
        q, d2, face, _ = self._closest(points)
        return ClosestPoints(q, np.sqrt(d2), face)

    def winding_number(self, points, beta=2.0):
        """Generalized winding number (Jacobson et al. 2013) of the surface at each point.

        1 inside and 0 outside a closed, outward-oriented mesh (-1 inside an inside-out one);
        for open meshes, soups and non-manifold meshes a smooth measure of insideness
        (``contains`` uses ``>= 0.5``). About 1/2 on the surface itself.

        Parameters
        ----------
        points : (n, 3) or (3,) array_like of float
        beta : float or None
            Accuracy of the hierarchical evaluation (Barill et al. 2018): clusters farther
            than ``beta`` times their radius use their far-field expansion, with the error
            bound documented in :mod:`geom._kernels.winding`. None: exact sum (to rounding).

        Returns
        -------
        (n,) float64 (a float for one point)

        Examples
        --------
        About 1 inside a closed mesh, 0 outside; an open one (a box without its top) gives
        fractions that say how enclosed a point is:

        >>> import numpy as np, trimesh, geom
        >>> box = trimesh.creation.box()
        >>> closed = geom.TriangleMesh(box.vertices, box.faces)
        >>> np.round(closed.winding_number([[0, 0, 0], [2, 0, 0]]), 6)
        array([1., 0.])
        >>> top = np.flatnonzero(box.face_normals[:, 2] > 0.5)
        >>> lidless = geom.TriangleMesh(box.vertices, np.delete(box.faces, top, axis=0))
        >>> bool(0.5 < lidless.winding_number([0, 0, 0]) < 1)
        True
        """
        p, single = _array.as_points(points)
        if beta is not None:
            beta = _array.as_finite_scalar(beta, "beta")
            if not beta > 1.0:
                raise ValueError(f"beta must be greater than 1 (or None for exact), got {beta}")
        if p.shape[0] == 0:
            return np.zeros(0)
        _array.check_magnitudes(p, "points", low=0.0)
        return _array.unbatch(self._winding_number(p, beta), single)

    def _oriented_faces(self):
        """``faces (m, 3) intp`` with the last two corners of every face of
        ``face_orientation`` -1 swapped (the orientation the winding number uses); made on
        first use and kept as the attribute ``oriented_faces`` unless no face is turned."""
        if self.orientation == 1:
            return self.faces
        if not hasattr(self, "oriented_faces"):
            flipped = self.face_orientation < 0
            self.oriented_faces = np.ascontiguousarray(
                np.where(flipped[:, None], self.faces[:, [0, 2, 1]], self.faces))
        return self.oriented_faces

    def _winding(self):
        # per-node data of the hierarchical winding number, built on first use and kept as
        # the record winding_data (so it travels with a pickle once built)
        if "winding_data" not in self.__dict__:
            from ._kernels.winding import build_winding_data

            self.winding_data = build_winding_data(self.vertices, self._oriented_faces(),
                                                   self.face_tree)
        return self.winding_data

    def _winding_number(self, points, beta=2.0, return_bound=False):
        from ._kernels.winding import evaluate_winding

        return evaluate_winding(points, self.vertices, self._oriented_faces(), self.face_tree,
                                self._winding(),
                                beta=beta, return_bound=return_bound)

    def _contains_open(self, points):
        # winding number >= 1/2: a hierarchical pass (beta = 4) decides where its certified
        # error bound allows, the rest is evaluated exactly (geom._kernels.winding)
        from ._kernels.winding import winding_at_least

        def kernel(p):
            return (winding_at_least(p, self.vertices, self._oriented_faces(), self.face_tree,
                                     self._winding()),)

        return self._in_spatial_order(kernel, points)[0]

    def _contains_closed(self, p):
        from ._kernels import mesh as _k

        return _k.contains_closed(p, self.vertices, self.faces, self.repeated_index,
                                  self.face_tree, n_chunks(p.shape[0]))

    def _contains(self, points):
        if not self.is_closed:  # the winding number: the range applies
            _array.check_magnitudes(points, "points", low=0.0)
            return self._contains_open(points)
        # exact parity (exact predicates only): any finite point
        return self._in_spatial_order(lambda p: (self._contains_closed(p),), points)[0]

    def _signed_distance(self, points):
        _array.check_magnitudes(points, "points", low=0.0)
        if not self.is_closed:
            distance = self._closest_point(points).distance
            return _signed(distance, self._contains_open(points))
        from ._kernels import mesh as _k

        def kernel(p):  # both queries on one spatial order of the points
            distance = np.sqrt(_k.closest_points(p, self.vertices, self.faces, self.face_tree,
                                                 n_chunks(p.shape[0]))[1])
            return (_signed(distance, self._contains_closed(p)),)

        return self._in_spatial_order(kernel, points)[0]

    def _normal(self, points):
        _array.check_magnitudes(points, "points", low=0.0)
        q, _, face, bary = self._closest(points)
        sign = np.where(self._contains(points), -1.0, 1.0)
        offset = self._feature_offset(points, q, face, bary)
        length = np.sqrt(np.einsum("ij,ij->i", offset[0], offset[0]))
        anchor = np.sqrt(np.einsum("ij,ij->i", offset[1], offset[1]))
        n = np.empty_like(points)
        far = length > _SURFACE_TOLERANCE * anchor
        n[far] = offset[0][far] * (sign[far] / length[far])[:, None]

        near = ~far
        if near.any():
            f = face[near]
            b = bary[near]
            zero = b == 0.0
            n_zero = zero.sum(axis=1)
            surface = self.face_normals[f].copy()
            edge = n_zero == 1
            if edge.any():
                k = np.argmax(zero[edge], axis=1)
                surface[edge] = self.edge_normals[f[edge], k]
            corner = n_zero >= 2
            if corner.any():
                k = np.argmax(~zero[corner], axis=1)
                surface[corner] = self.vertex_normals[self.faces[f[corner], k]]
            missing = ~np.any(surface != 0.0, axis=1)
            surface[missing] = self.fallback_normals[f[missing]]
            n[near] = surface
        return n

    has_distance_hessian = True

    def _signed_distance_hessian(self, points):
        from ._hessian import mesh_hessian

        q, _, face, bary = self._closest(points)
        sign = np.where(self._contains(points), -1.0, 1.0)
        return mesh_hessian(points, q, bary, face, self.vertices, self.faces,
                            self.face_normals, sign)

    def _feature_offset(self, points, q, face, bary):
        """``p - q`` recomputed from the closest feature's own corners, and ``p - anchor``.

        The rounding error of ``q`` grows with the coordinates' magnitude, that of these
        offsets only with the feature's size and the distance: in a face's region the
        offset is ``((p - a) . n) n``, near an edge the part of ``p - a`` perpendicular to
        it (``a`` its corner nearer to ``q``), at a vertex ``p - a``. Their error is a few
        ulps of ``|p - a|``, so the direction is sound where ``|offset|`` exceeds
        ``_SURFACE_TOLERANCE |p - a|``. Faces without a normal (zero area) keep ``p - q``.

        Returns
        -------
        offset, to_anchor : (n, 3) float64
        """
        rows = np.arange(points.shape[0])
        corners = self.vertices[self.faces[face]]  # (n, 3 corners, 3)
        zero = bary == 0.0
        n_zero = zero.sum(axis=1)
        anchor = np.argmax(bary, axis=1)  # the corner of the largest weight: nearest to q
        to_anchor = points - corners[rows, anchor]
        offset = points - q
        normal = self.face_normals[face]
        flat = np.any(normal != 0.0, axis=1)
        inside = (n_zero == 0) & flat
        if inside.any():
            height = np.einsum("ij,ij->i", to_anchor[inside], normal[inside])
            offset[inside] = height[:, None] * normal[inside]
        edge = n_zero == 1
        if edge.any():
            # the edge's other end: the corner that is neither the anchor nor the zero one
            other = 3 - anchor[edge] - np.argmax(zero[edge], axis=1)
            along = corners[rows[edge], other] - corners[rows[edge], anchor[edge]]
            length2 = np.einsum("ij,ij->i", along, along)
            t = np.einsum("ij,ij->i", to_anchor[edge], along) / np.where(length2 > 0, length2,
                                                                        1.0)
            offset[edge] = to_anchor[edge] - t[:, None] * along
        corner = n_zero == 2
        offset[corner] = to_anchor[corner]
        return offset, to_anchor

    def _first_hit_arrays(self):
        """The arguments of the segment kernel ``geom._kernels.mesh.first_hits`` after the
        segments: the eight-wide face tree (:mod:`geom._kernels.widebvh`) with the faces'
        corners in its order, the face normals and the root box.

        The wide tree is made on first use and kept as the record ``wide_tree``
        (:class:`geom._kernels.tree.WideTree`): it is collapsed from a
        binary tree over the face boxes with leaves of up to eight faces (not the
        closest-point tree's four: its wide nodes come out fuller, 5.3 -> 6.1-6.4 lanes, and
        1M segments ran 3-16% faster on 20k-328k faces), then packed. Its ``corners (m,
        9)`` copies the three corners of every face in tree order (72 bytes a face), so the
        search reads one row where it would look up the face and then its three vertices.
        """
        if "wide_tree" not in self.__dict__:
            from ._kernels.tree import WideTree
            from ._kernels.widebvh import WIDTH, collapse, pack

            faces = self.tree  # the face boxes, in face order
            tree = AABBTree(faces.lower, faces.upper, leaf_size=WIDTH)
            boxes, child, _, depth = collapse(tree.flat)
            corners = self.vertices[self.faces[tree.order]].reshape(-1, 9)
            self.wide_tree = WideTree(corners, tree.order, *pack(boxes, child), int(depth))
        return (self.wide_tree, self.fallback_normals, self.face_tree.node_lower[0],
                self.face_tree.node_upper[0])

    def _intersect_segments(self, starts, ends):
        _array.check_magnitudes(starts, "starts", low=0.0)
        _array.check_magnitudes(ends, "ends", low=0.0)
        from ._kernels import mesh as _k

        def kernel(s, e):
            return _k.first_hits(s, e, *self._first_hit_arrays(), n_chunks(s.shape[0]))

        if self.n_faces < _SORT_SEGMENTS_FROM_FACES:
            return SegmentHits(*kernel(starts, ends))
        return SegmentHits(*self._in_spatial_order(kernel, starts, ends))

    def _segment_crossings(self, starts, ends):
        # Every face the box search cannot rule out, with the symbolic crossing test of
        # contains (Simulation of Simplicity): exact decisions, shared edges and vertices
        # counted once, entries and exits alternating on closed meshes.
        from ._crossings import assemble, inside_by_midpoints
        from ._kernels.crossings import crossing_arrays, pair_crossings

        pairs = self.tree.query_segments(starts, ends)
        segment = np.ascontiguousarray(pairs[:, 0])
        face = np.ascontiguousarray(pairs[:, 1])
        sign, t = crossing_arrays(segment.size)
        if segment.size:
            pair_crossings(segment, face, starts, ends, self.vertices, self.faces, sign, t)
        keep = sign != 0
        segment, face, t = segment[keep], face[keep], t[keep]
        normal = self.face_normals[face]
        flat = ~np.any(normal != 0.0, axis=1)  # zero-area face: its last-resort normal
        normal[flat] = self.fallback_normals[face[flat]]
        # +1: from the side the face's own normal (b - a) x (c - a) points to, which is the
        # outside for orientation +1
        entering = sign[keep] * self.orientation > 0
        start_inside = self._contains(starts) if self.is_closed else None
        if self.is_closed:
            return assemble(starts, ends, segment, t, normal, face, entering, alternate=True,
                            start_inside=start_inside, shape=self)
        # open: the winding number also changes across holes, away from every face
        crossings = assemble(starts, ends, segment, t, normal, face, entering,
                             inside_length=np.zeros(starts.shape[0]))
        inside = inside_by_midpoints(self, starts, ends, crossings.offsets, crossings.t,
                                     samples=_OPEN_INSIDE_SAMPLES)
        return crossings._replace(inside_length=inside)
