"""Terrain: ``Heightfield(heights, spacing, origin)`` and ``Heightfield.from_image(path, ...)``."""

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ._array import (
    as_array,
    as_finite_scalar,
    as_points,
    as_positive,
    as_vector,
    check_magnitudes,
    frozen,
    unbatch,
)
from ._kernels import heightfield as kernels
from ._kernels.results import empty_segment_hits, unpermute_segment_hits
from ._notice import compile_notice
from .predicates import orient2d
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Heightfield"]

# full-scale pixel value of each accepted Pillow image mode (PNG bit depths 1, 8 and 16)
_MODE_MAX = {"1": 1.0, "L": 255.0, "I;16": 65535.0, "I;16B": 65535.0, "I;16L": 65535.0,
             "I": 65535.0}


# batches at least this large are run in the tile order of kernels.point_order / segment_order
_COHERENT_BATCH = 4096


class Heightfield(Shape):
    """The solid under a triangulated height map, closed by vertical walls.

    The top is ``y = origin[1] + heights[i, k]`` at ``x = origin[0] + i * dx``,
    ``z = origin[2] + k * dz``; each grid cell is split along the diagonal from ``(i, k)``
    to ``(i + 1, k + 1)`` into two triangles. The solid is the open region strictly below
    the top over the open footprint ``(x_0, x_last) x (z_0, z_last)``. Its surface is the
    top together with four vertical walls along the footprint's border, each reaching from
    the rim (the top's piecewise-linear height along the border) down without end:

    ========  ===============  ======================
    wall      plane            outward normal, index
    ========  ===============  ======================
    0         ``x = xs[0]``    ``(-1, 0, 0)``, ``-2``
    1         ``x = xs[-1]``   ``(+1, 0, 0)``, ``-3``
    2         ``z = zs[0]``    ``(0, 0, -1)``, ``-4``
    3         ``z = zs[-1]``   ``(0, 0, +1)``, ``-5``
    ========  ===============  ======================

    So the heightfield is a closed solid (unbounded below, ``bounds()[0, 1] = -inf``):
    a point is inside, outside or on the surface from whichever side it comes, and a
    segment that enters the solid always hits the surface, through the top or a wall.

    Parameters
    ----------
    heights : (nx, nz) array_like float64
        Finite heights, ``nx, nz >= 2``.
    spacing : (2,) array_like or float
        ``(dx, dz)``, positive (one number for both).
    origin : (3,) array_like
        ``(x0, y0, z0)``.

    Attributes
    ----------
    heights : (nx, nz) float64
        The heights as given (relative to ``origin[1]``).
    spacing : (2,) float64
    origin : (3,) float64
    xs : (nx,) float64
        Vertex x coordinates ``origin[0] + i * dx`` (rounded once; strictly increasing).
    zs : (nz,) float64
        Vertex z coordinates ``origin[2] + k * dz``.
    ys : (nx, nz) float64
        Vertex world heights ``origin[1] + heights``. The triangles have exactly the
        vertices ``(xs[i], ys[i, k], zs[k])``; every exact decision uses these floats.
    level_bounds, level_offset, level_dims
        The min/max pyramid of cell blocks (see :mod:`geom._kernels.heightfield`).

    Notes
    -----
    Indices. Triangle ``t`` of cell ``(i, k)`` has index ``2 * (i * (nz - 1) + k) + t``;
    triangle 0 is ``((i, k), (i+1, k+1), (i+1, k))`` (the half with larger x), triangle 1 is
    ``((i, k), (i, k+1), (i+1, k+1))``: exactly the faces of :meth:`to_mesh`, in that order,
    so ``closest_point(...).index`` and ``intersect_segments(...).index`` are face indices of
    that mesh. Cell ``(i, k)`` of a triangle index ``f`` is ``divmod(f // 2, nz - 1)``.
    Walls have the negative indices of the table above (-1 stays "nothing").

    Policy (see also docs/contracts.md). Every query treats the walls as part of the surface.
    ``contains`` is False on and off the footprint's border (a point on a wall or on the
    rim is on the surface), True strictly below the top over the open footprint.
    ``signed_distance`` is the Euclidean distance to the nearest point of the top or of a
    wall, negative where ``contains`` is True; ``closest_point`` returns that point, with
    the triangle's index or the wall's (table above; on a wall's corner line below a
    footprint corner, the x wall's). ``intersect_segments`` reports the first crossing of
    the top or of a wall. :meth:`height` is NaN off the footprint.

    Features and tie rules (each point of the surface belongs to one feature). The rim and
    the corner vertices belong to the top's triangles (their closed edges); a wall is the
    part of its plane strictly below the rim over the closed border edge; the two walls
    meeting at a corner line (below a footprint corner, strictly below its height) share
    it, and it is reported as the x wall's (wall 0 or 1). ``closest_point``: the nearest
    feature, exact ties to the triangle with the smallest index, then to the wall with the
    smallest number. ``intersect_segments``: the first crossing, a crossing reported once,
    by the feature it lies on. The order of wall and top crossings is exact (not that of
    the rounded ``t``): a wall crossing that enters the footprint comes before every
    crossing of the top, one that leaves it after them; among triangles the smallest
    ``t`` wins, then the smallest index. A segment lying in the top's plane that reaches
    the rim there only touches the solid and is not reported, like a segment lying in a
    wall's plane.

    Range. The grid's coordinates (``origin + i * spacing``, ``heights + origin[1]``) and
    every query point and segment end must be 0 or of magnitude within ``[2**-100, 2**100]``
    (about 7.9e-31 to 1.3e30), the range of :class:`geom.TriangleMesh` (its triangle
    kernels multiply up to four coordinate differences); others raise ``ValueError``.
    ``contains`` (exact predicates only) takes any finite point.

    Exactness. ``contains`` is exact: the triangle over ``(x, z)`` is found with exact
    comparisons against the grid lines and the exact sign of ``orient2d`` against the
    diagonal, then the point is tested with the exact sign of ``orient3d`` against that
    triangle. Points on grid lines and diagonals belong to every triangle whose closed
    footprint holds them, and all of those give the same sign (the surface is continuous and
    neighbouring triangles share the edge exactly). A point on the surface is not inside.
    ``intersect_segments`` uses the exact closed segment-triangle test on every cell whose
    box a conservative slab test cannot rule out, so segments through grid vertices, along
    grid lines or diagonals, vertical segments and segments starting on the surface (t = 0)
    are never missed; a segment lying in a triangle's plane does not hit that triangle; a
    zero-length segment hits (t = 0) where its point lies on the surface. Wall crossings are
    decided exactly as well (``orient2d`` for the crossing's place along the border,
    ``orient3d`` against the rim segment above it); their ``t`` is the crossing of the
    wall's plane, ``(plane - s) / (e - s)`` in the wall's coordinate, rounded, and the
    reported point has the plane's coordinate exactly (on a corner line both horizontal
    coordinates). A segment lying in a wall's plane does not hit that wall.
    ``closest_point`` is the minimum over the triangles and the walls of the distance
    (computed in floating point); blocks are pruned by a lower bound. ``height``
    interpolates barycentrically on the triangle chosen exactly (the interpolation itself
    rounds).

    Normals. Where the closest point lies inside a face, ``normal`` is that face's normal
    (for a wall, its horizontal outward normal); on an edge or vertex it is
    ``+-(p - q) / |p - q|`` (the gradient of the signed distance), and within ``1e-12``
    relative of the surface the angle-weighted pseudonormal of the feature under the point
    (Baerentzen & Aanaes 2005) of the closed surface: on the rim the walls' normals join
    the top's, on a corner line it is the unit mean of the two walls' normals. Hit normals
    of ``intersect_segments`` are the normals of the triangle or wall hit (the unit mean of
    both walls' on a corner line). Never NaN.

    Coordinates must be such that ``origin + i * spacing`` is strictly increasing in floats
    (a spacing below the resolution of the origin raises ``ValueError``).

    Examples
    --------
    >>> import geom
    >>> field = geom.Heightfield([[0, 0, 0], [0, 1, 0], [0, 0, 0]], spacing=(1, 1))
    >>> field.contains([[1, 0.5, 1], [1, 1.5, 1]])
    array([ True, False])
    >>> field.height([1.0, 0.5], [1.0, 1.0])
    array([1. , 0.5])
    >>> hits = field.intersect_segments([-1, 0.5, 1], [1, 0.5, 1])
    >>> bool(hits.hit), float(hits.t)
    (True, 0.75)
    """

    def __init__(self, heights: ArrayLike, spacing: ArrayLike = (1.0, 1.0),
                 origin: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        source, heights = heights, as_array(heights, "heights")
        if heights.ndim != 2:
            raise ValueError(f"heights must be a 2-D array (nx, nz), got shape {heights.shape}")
        if heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f"heights needs at least 2 x 2 samples, got shape {heights.shape}")
        spacing_array = as_array((spacing, spacing) if np.ndim(spacing) == 0 else spacing,
                                 "spacing")
        if spacing_array.shape != (2,):
            raise ValueError(f"spacing must be (dx, dz), got shape {spacing_array.shape}")
        dx = as_positive(spacing_array[0], "spacing")
        dz = as_positive(spacing_array[1], "spacing")
        self.heights = frozen(heights, source)
        self.spacing = np.array([dx, dz])
        self.origin = frozen(as_vector(origin, "origin"), origin)
        self.xs = self.origin[0] + np.arange(heights.shape[0]) * dx
        self.zs = self.origin[2] + np.arange(heights.shape[1]) * dz
        for name, coords in (("x", self.xs), ("z", self.zs)):
            if not np.all(np.isfinite(coords)) or not np.all(np.diff(coords) > 0):
                raise ValueError(
                    f"spacing is too small (or too large) for origin: the grid's {name} "
                    "coordinates origin + i * spacing are not finite and strictly increasing"
                )
        self.ys = self.origin[1] + heights
        if not np.all(np.isfinite(self.ys)):
            raise ValueError("heights + origin[1] overflows to inf")
        # the triangle kernels' supported range, as TriangleMesh's (geom._array)
        check_magnitudes(self.xs, "origin[0] + i * spacing[0] (the grid's x coordinates)")
        check_magnitudes(self.zs, "origin[2] + j * spacing[1] (the grid's z coordinates)")
        check_magnitudes(self.ys, "heights + origin[1]")
        with compile_notice("Heightfield construction"):
            self.level_bounds, self.level_offset, self.level_dims = kernels.build_pyramid(self.ys)

    # ---- construction from an image ---------------------------------------------------

    @classmethod
    def from_image(cls, path, spacing=(1.0, 1.0), height_scale=1.0, origin=(0.0, 0.0, 0.0)):
        """A heightfield from a greyscale image (8- or 16-bit PNG, or any greyscale Pillow reads).

        Parameters
        ----------
        path : str or path-like
            The image file.
        spacing : (2,) array_like or float
            ``(dx, dz)`` between pixels.
        height_scale : float
            Height of a full-scale (white) pixel.
        origin : (3,) array_like
            ``(x0, y0, z0)``.

        Returns
        -------
        Heightfield

        Notes
        -----
        Orientation: image column ``c`` is the x index ``i`` and image row ``r`` the z index
        ``k`` (``heights = image.T``), so the picture shows the terrain seen from above
        (from +y, with x to the right and z down the page, as a right-handed y-up frame
        looks from above). Scaling: ``heights = pixel / full_scale * height_scale`` with
        ``full_scale`` = 255 for 8-bit images, 65535 for 16-bit ones (Pillow modes
        ``I;16*``; 32-bit integer mode ``I``, which some Pillow versions use for 16-bit PNGs,
        is taken as 16-bit and must hold values in 0..65535), 1 for 1-bit images; so pixel
        values map to ``0..height_scale``. A constant image gives a flat field. Colour and
        palette images are rejected (``ValueError``): convert them to greyscale first (e.g.
        ``PIL.Image.open(path).convert("L")``) so the rule is yours.

        Examples
        --------
        >>> import pathlib, tempfile, numpy as np, geom
        >>> from PIL import Image
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "hill.png"
        >>> Image.fromarray(np.array([[0, 0, 0], [0, 255, 0]], np.uint8)).save(path)
        >>> field = geom.Heightfield.from_image(path, spacing=2.0, height_scale=10.0)
        >>> field.shape, float(field.height(2.0, 2.0))  # column 1, row 1: the white pixel
        ((3, 2), 10.0)
        """
        from PIL import Image

        height_scale = as_finite_scalar(height_scale, "height_scale")
        try:
            image = Image.open(Path(path))
            image.load()
        except (OSError, ValueError) as error:
            raise ValueError(f"path could not be read as an image: {error}") from None
        mode = image.mode
        if mode not in _MODE_MAX:
            raise ValueError(
                f"path must be a greyscale image (8- or 16-bit), got Pillow mode {mode!r}; "
                "convert it first, e.g. PIL.Image.open(path).convert('L')"
            )
        pixels = np.asarray(image, dtype=np.float64)
        if pixels.ndim != 2:
            raise ValueError(f"path must hold a single-channel image, got shape {pixels.shape}")
        full_scale = _MODE_MAX[mode]
        if pixels.size and (pixels.min() < 0 or pixels.max() > full_scale):
            raise ValueError(
                f"path holds pixel values outside 0..{full_scale:g} for mode {mode!r}"
            )
        heights = pixels.T / full_scale * height_scale
        return cls(heights, spacing=spacing, origin=origin)

    # ---- terrain-specific queries -------------------------------------------------------

    @property
    def shape(self):
        """``(nx, nz)``: samples along x and z."""
        return self.heights.shape

    def height(self, x, z):
        """Surface height (world y) over ``(x, z)``; NaN off the footprint.

        Parameters
        ----------
        x, z : array_like float64, broadcastable to each other
            World coordinates.

        Returns
        -------
        float64 array of the broadcast shape (a float for scalars)

        Examples
        --------
        >>> import geom
        >>> field = geom.Heightfield([[0, 0], [2, 2]], spacing=(1, 1))  # rises along x
        >>> field.height([0.0, 0.5, 1.0, 3.0], 0.5)
        array([ 0.,  1.,  2., nan])
        """
        scalar = np.ndim(x) == 0 and np.ndim(z) == 0
        x = as_array(x, "x")
        z = as_array(z, "z")
        try:
            x, z = np.broadcast_arrays(x, z)
        except ValueError:
            raise ValueError(
                f"x and z must broadcast, got shapes {x.shape} and {z.shape}"
            ) from None
        shape = x.shape
        flat_x = np.ascontiguousarray(x.ravel())
        flat_z = np.ascontiguousarray(z.ravel())
        if flat_x.size == 0:
            return np.zeros(shape)
        result = kernels.heights_at(self.xs, self.zs, self.ys, flat_x, flat_z).reshape(shape)
        return float(result[0]) if scalar else result

    def vertical_distance(self, points):
        """``y - height(x, z)`` of each point: positive above the surface, NaN off the footprint.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n,) float64 (a float for one point)

        Examples
        --------
        >>> import geom
        >>> field = geom.Heightfield([[0, 0], [2, 2]], spacing=(1, 1))
        >>> field.vertical_distance([[0.5, 3.0, 0.5], [0.5, 0.0, 0.5]])
        array([ 2., -1.])
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros(0)
        heights = kernels.heights_at(self.xs, self.zs, self.ys, p[:, 0].copy(), p[:, 2].copy())
        return unbatch(p[:, 1] - heights, single)

    def mesh_arrays(self):
        """The same triangulation as a triangle mesh.

        Returns
        -------
        vertices : (nx * nz, 3) float64
            Vertex ``i * nz + k`` is ``(xs[i], ys[i, k], zs[k])``.
        faces : (2 * (nx - 1) * (nz - 1), 3) intp
            Face ``2 * (i * (nz - 1) + k) + t`` is triangle ``t`` of cell ``(i, k)`` (see the
            class Notes), counter-clockwise seen from above (normals point up).

        Examples
        --------
        >>> import geom
        >>> vertices, faces = geom.Heightfield([[0, 0], [2, 2]]).mesh_arrays()
        >>> vertices.shape, faces.tolist()
        ((4, 3), [[0, 3, 2], [0, 1, 3]])
        """
        nx, nz = self.heights.shape
        vertices = np.empty((nx, nz, 3))
        vertices[:, :, 0] = self.xs[:, None]
        vertices[:, :, 1] = self.ys
        vertices[:, :, 2] = self.zs[None, :]
        ids = np.arange(nx * nz, dtype=np.intp).reshape(nx, nz)
        v00 = ids[:-1, :-1].ravel()
        v10 = ids[1:, :-1].ravel()
        v01 = ids[:-1, 1:].ravel()
        v11 = ids[1:, 1:].ravel()
        faces = np.empty((v00.size, 2, 3), dtype=np.intp)
        faces[:, 0] = np.stack([v00, v11, v10], axis=1)
        faces[:, 1] = np.stack([v00, v01, v11], axis=1)
        return vertices.reshape(-1, 3), faces.reshape(-1, 3)

    def to_mesh(self):
        """The top's triangulation as a :class:`geom.TriangleMesh` (open, without the walls;
        same face order).

        Examples
        --------
        >>> import geom
        >>> top = geom.Heightfield([[0, 0], [2, 2]]).to_mesh()
        >>> top.n_faces, top.is_closed
        (2, False)
        """
        from .mesh import TriangleMesh

        return TriangleMesh(*self.mesh_arrays())

    def to_pyvista(self):
        """The top surface as a ``pyvista.PolyData`` of the triangles of :meth:`to_mesh`.

        PyVista is optional (``pip install pyvista``); without it this raises ImportError.
        For trimesh or Open3D use ``to_mesh().to_trimesh()`` or ``to_mesh().to_open3d()``.

        Returns
        -------
        pyvista.PolyData

        Examples
        --------
        PyVista is optional, so this example checks the result only where it is installed:

        >>> import importlib.util, geom
        >>> if importlib.util.find_spec("pyvista"):
        ...     assert geom.Heightfield([[0, 0], [2, 2]]).to_pyvista().n_cells == 2
        """
        return self.to_mesh().to_pyvista()

    # ---- the Shape protocol ---------------------------------------------------------------

    def _tree(self):
        return (self.xs, self.zs, self.ys, self.level_bounds, self.level_offset,
                self.level_dims)

    def bounds(self):
        """``(2, 3)`` float64: the footprint, and y from ``-inf`` (the walls reach down
        without end) to the highest vertex.

        Examples
        --------
        >>> import geom
        >>> geom.Heightfield([[0, 1], [2, 3]]).bounds()
        array([[  0., -inf,   0.],
               [  1.,   3.,   1.]])
        """
        return np.array([[self.xs[0], -np.inf, self.zs[0]],
                         [self.xs[-1], self.ys.max(), self.zs[-1]]])

    def top_bounds(self):
        """``(2, 3)`` float64: the box of the top alone (footprint, lowest and highest
        vertex).

        Examples
        --------
        >>> import geom
        >>> geom.Heightfield([[0, 1], [2, 3]]).top_bounds()
        array([[0., 0., 0.],
               [1., 3., 1.]])
        """
        return np.array([[self.xs[0], self.ys.min(), self.zs[0]],
                         [self.xs[-1], self.ys.max(), self.zs[-1]]])

    def _reach_bounds(self):
        # the vertical walls along the footprint's border go down without end (the
        # heightfield policy): a ray may meet them below the lowest height
        box = self.bounds()
        box[0, 1] = -np.inf
        return box

    def _contains(self, points):
        # exact predicates only: any finite point (no range check)
        return kernels.contains_points(self.xs, self.zs, self.ys, points)

    def _run(self, kernel, points):
        """``kernel(*tree, points)``, in the tile order of :func:`kernels.point_order` for
        large batches (the same results, in the callers' order)."""
        if points.shape[0] < _COHERENT_BATCH:
            return kernel(*self._tree(), points)
        order = kernels.point_order(self.xs, self.zs, points)
        result = kernel(*self._tree(), points[order])
        outputs = result if isinstance(result, tuple) else (result,)
        restored = []
        for output in outputs:
            back = np.empty_like(output)
            back[order] = output
            restored.append(back)
        return tuple(restored) if isinstance(result, tuple) else restored[0]

    def _signed_distance(self, points):
        check_magnitudes(points, "points", low=0.0)
        return self._run(kernels.signed_distances, points)

    def _closest_point(self, points):
        check_magnitudes(points, "points", low=0.0)
        return ClosestPoints(*self._run(kernels.closest_points, points))

    def _normal(self, points):
        check_magnitudes(points, "points", low=0.0)
        return self._run(kernels.normals, points)

    def _intersect_segments(self, starts, ends):
        check_magnitudes(starts, "starts", low=0.0)
        check_magnitudes(ends, "ends", low=0.0)
        if starts.shape[0] < _COHERENT_BATCH:
            out = empty_segment_hits(starts.shape[0])
            kernels.first_hits(*self._tree(), starts, ends, out)
            return SegmentHits(*out)
        # in tile order (sequential reads and writes), then back in the callers' order
        low, high = self.level_bounds[self.level_offset[-2]]  # the root block's heights
        rows = kernels.segment_order(self.xs, self.zs, low, high, starts, ends)
        in_order = empty_segment_hits(starts.shape[0])
        kernels.first_hits(*self._tree(), starts[rows], ends[rows], in_order)
        return SegmentHits(*unpermute_segment_hits(rows, *in_order))

    def closed_mesh(self, bottom):
        """The boundary of the solid cut off at height ``bottom``, as a closed mesh.

        Parameters
        ----------
        bottom : float
            Below every height (``bottom < ys.min()``).

        Returns
        -------
        TriangleMesh
            The faces of :meth:`to_mesh` first (same indices), then the vertical walls along
            the footprint's border and a bottom fan, all oriented outward; the walls and the
            bottom use the border vertices of the surface itself, so the mesh is closed.

        Examples
        --------
        >>> import numpy as np, geom
        >>> solid = geom.Heightfield(np.ones((3, 3))).closed_mesh(bottom=-1.0)
        >>> solid.is_closed, solid.n_faces, round(float(solid.to_trimesh().volume), 12)
        (True, 32, 8.0)
        """
        from .mesh import TriangleMesh

        bottom = as_finite_scalar(bottom, "bottom")
        if not bottom < float(self.ys.min()):
            raise ValueError(f"bottom must be below every height ({self.ys.min()}), got {bottom}")
        vertices, faces = self.mesh_arrays()
        v = vertices.shape[0]
        # directed border edges a -> b: those of the top faces whose reverse is no face's
        a = faces.ravel()
        b = faces[:, [1, 2, 0]].ravel()
        border = ~np.isin(a * v + b, b * v + a)
        a, b = a[border], b[border]
        ids = np.unique(np.concatenate([a, b]))
        below = np.full(v, -1, dtype=np.intp)
        below[ids] = v + np.arange(ids.size)  # the bottom copy of each border vertex
        low = vertices[ids].copy()
        low[:, 1] = bottom
        centre = np.array([[0.5 * (self.xs[0] + self.xs[-1]), bottom,
                            0.5 * (self.zs[0] + self.zs[-1])]])
        c = v + ids.size
        # the wall under a -> b runs b -> a (the edge's other side); the bottom fan reverses
        # the walls' lower edges
        walls = np.concatenate([np.stack([b, a, below[a]], axis=1),
                                np.stack([b, below[a], below[b]], axis=1),
                                np.stack([np.full(a.size, c), below[b], below[a]], axis=1)])
        return TriangleMesh(np.concatenate([vertices, low, centre]),
                            np.concatenate([faces, walls]))

    def _segment_crossings(self, starts, ends):
        # the crossings of the closed boundary of the solid cut off below every segment,
        # relabelled by the heightfield's rules (see the class Notes): walls by their
        # indices -2..-5, a crossing on a corner line by the x wall's index, with the unit
        # mean of both walls' normals
        lowest = min(float(starts[:, 1].min()), float(ends[:, 1].min()))
        mesh, wall_of_face = self._solid_below(lowest)
        crossings = mesh._segment_crossings(starts, ends)
        n_top = 2 * (self.heights.shape[0] - 1) * (self.heights.shape[1] - 1)
        on_wall = np.flatnonzero(crossings.index >= n_top)
        if on_wall.size == 0:
            return crossings
        wall = wall_of_face[crossings.index[on_wall] - n_top]
        segment = np.searchsorted(crossings.offsets, on_wall, side="right") - 1
        s, e = starts[segment], ends[segment]
        normal = crossings.normal.copy()
        half = np.sqrt(0.5)
        # The segment crosses the wall's plane once (it does not lie in it), so it crosses
        # at a corner of that wall exactly when its (x, z) projection passes through the
        # corner: an exact orientation test.
        for end in (0, 1):
            x_end = np.where(wall < 2, wall, end)  # the corner's x end (0: xs[0]) ...
            z_end = np.where(wall < 2, end, wall - 2)  # ... and z end
            corner = np.stack([np.where(x_end == 1, self.xs[-1], self.xs[0]),
                               np.where(z_end == 1, self.zs[-1], self.zs[0])], axis=1)
            # (a segment in a wall's plane never enters the solid: it has no crossings)
            at = np.flatnonzero(orient2d(s[:, [0, 2]], e[:, [0, 2]], corner) == 0)
            wall[at] = x_end[at]
            normal[on_wall[at]] = np.stack([np.where(x_end[at] == 1, half, -half),
                                            np.zeros(at.size),
                                            np.where(z_end[at] == 1, half, -half)], axis=1)
        index = crossings.index.copy()
        index[on_wall] = -2 - wall
        return crossings._replace(index=index, normal=normal)

    def _solid_below(self, lowest):
        """The closed mesh of the solid cut off below ``lowest`` and below every height
        (made once, and again only when a segment reaches lower), with the wall (0..3) of
        each of its faces after the top's."""
        bottom = min(float(self.ys.min()), lowest)
        cached = self.__dict__.get("_solid_cache")
        if cached is not None and cached[0] < bottom:
            return cached[1], cached[2]
        bottom -= 1.0 + abs(bottom)
        mesh = self.closed_mesh(bottom)
        nx, nz = self.heights.shape
        n_top = 2 * (nx - 1) * (nz - 1)
        # closed_mesh's faces after the top's: m upper and m lower wall triangles over the
        # border edges b -> a (in the same order; the upper ones start with b, a), then a
        # bottom fan of m (below every segment: never crossed)
        m = (mesh.faces.shape[0] - n_top) // 3
        ia, ka = np.divmod(mesh.faces[n_top:n_top + m, 1], nz)
        ib, kb = np.divmod(mesh.faces[n_top:n_top + m, 0], nz)
        wall = np.select([(ia == 0) & (ib == 0), (ia == nx - 1) & (ib == nx - 1),
                          (ka == 0) & (kb == 0)], [0, 1, 2], 3)
        wall_of_face = np.concatenate([wall, wall, np.full(m, 3)])
        object.__setattr__(self, "_solid_cache", (bottom, mesh, wall_of_face))
        return mesh, wall_of_face

    def __repr__(self):
        nx, nz = self.heights.shape
        return (f"Heightfield({nx} x {nz} samples, spacing={self.spacing.tolist()}, "
                f"origin={self.origin.tolist()})")
