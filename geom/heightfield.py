"""Terrain: ``Heightfield(heights, spacing, origin)`` and ``Heightfield.from_image(path, ...)``."""

from pathlib import Path

import numpy as np

from ._array import as_array, as_finite_scalar, as_points, as_positive, as_vector, frozen, unbatch
from ._kernels import heightfield as kernels
from ._kernels.results import empty_segment_hits, unpermute_segment_hits
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Heightfield"]

# full-scale pixel value of each accepted Pillow image mode (PNG bit depths 1, 8 and 16)
_MODE_MAX = {"1": 1.0, "L": 255.0, "I;16": 65535.0, "I;16B": 65535.0, "I;16L": 65535.0,
             "I": 65535.0}


# batches at least this large are run in the tile order of kernels.point_order / segment_order
_COHERENT_BATCH = 4096


class Heightfield(Shape):
    """The solid under a triangulated height map.

    The surface is ``y = origin[1] + heights[i, k]`` at ``x = origin[0] + i * dx``,
    ``z = origin[2] + k * dz``; each grid cell is split along the diagonal from ``(i, k)``
    to ``(i + 1, k + 1)`` into two triangles. The solid is what lies strictly below the
    surface over the footprint ``[x_0, x_last] x [z_0, z_last]`` (closed edges).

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

    Policy (DESIGN.md): ``contains`` is False off the footprint; ``signed_distance`` is the
    Euclidean distance to the triangulated patch (not the vertical distance), negative where
    ``contains`` is True; ``intersect_segments`` reports crossings of the patch only, never of
    the vertical sides of the footprint; :meth:`height` is NaN off the footprint.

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
    zero-length segment hits (t = 0) where its point lies on the surface.
    ``closest_point`` is the minimum over the triangles of the point-triangle distance
    (computed in floating point); blocks are pruned by a lower bound, ties between equally
    near triangles go to the smallest index. ``height`` interpolates barycentrically on the
    triangle chosen exactly (the interpolation itself rounds).

    Normals. Where the closest point lies inside a face, ``normal`` is that face's normal;
    on an edge or vertex it is ``+-(p - q) / |p - q|`` (the gradient of the signed distance),
    and within ``1e-12`` relative of the surface the angle-weighted pseudonormal of the
    feature under the point (Baerentzen & Aanaes 2005). Hit normals of
    ``intersect_segments`` are the normals of the triangle hit. All point up (y > 0) on the
    surface; never NaN.

    Coordinates must be such that ``origin + i * spacing`` is strictly increasing in floats
    (a spacing below the resolution of the origin raises ``ValueError``).
    """

    def __init__(self, heights, spacing=(1.0, 1.0), origin=(0.0, 0.0, 0.0)):
        source, heights = heights, as_array(heights, "heights")
        if heights.ndim != 2:
            raise ValueError(f"heights must be a 2-D array (nx, nz), got shape {heights.shape}")
        if heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f"heights needs at least 2 x 2 samples, got shape {heights.shape}")
        if np.ndim(spacing) == 0:
            spacing = (spacing, spacing)
        spacing_array = as_array(spacing, "spacing")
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
        """The same triangulation as a :class:`geom.TriangleMesh` (open; same face order)."""
        from .mesh import TriangleMesh

        return TriangleMesh(*self.mesh_arrays())

    # ---- the Shape protocol ---------------------------------------------------------------

    def _tree(self):
        return (self.xs, self.zs, self.ys, self.level_bounds, self.level_offset,
                self.level_dims)

    def bounds(self):
        return np.array([[self.xs[0], self.ys.min(), self.zs[0]],
                         [self.xs[-1], self.ys.max(), self.zs[-1]]])

    def _contains(self, points):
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
        return self._run(kernels.signed_distances, points)

    def _closest_point(self, points):
        return ClosestPoints(*self._run(kernels.closest_points, points))

    def _normal(self, points):
        return self._run(kernels.normals, points)

    def _intersect_segments(self, starts, ends):
        if starts.shape[0] < _COHERENT_BATCH:
            out = empty_segment_hits(starts.shape[0])
            kernels.first_hits(*self._tree(), starts, ends, *out)
            return SegmentHits(*out)
        # in tile order (sequential reads and writes), then back in the callers' order
        low, high = self.level_bounds[self.level_offset[-2]]  # the root block's heights
        rows = kernels.segment_order(self.xs, self.zs, low, high, starts, ends)
        in_order = empty_segment_hits(starts.shape[0])
        kernels.first_hits(*self._tree(), starts[rows], ends[rows], *in_order)
        return SegmentHits(*unpermute_segment_hits(rows, *in_order))

    def __repr__(self):
        nx, nz = self.heights.shape
        return (f"Heightfield({nx} x {nz} samples, spacing={self.spacing.tolist()}, "
                f"origin={self.origin.tolist()})")
