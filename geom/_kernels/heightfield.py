"""Numba kernels of :class:`geom.Heightfield`.

Grid and triangulation
----------------------
A field of ``nx x nz`` samples has vertex coordinates ``xs (nx,)``, ``zs (nz,)`` (strictly
increasing float64) and vertex heights ``ys (nx, nz)`` float64 (world y). Cell ``(i, k)``,
``0 <= i < nx - 1``, ``0 <= k < nz - 1``, has corners ``v00 = (i, k)``, ``v10 = (i+1, k)``,
``v01 = (i, k+1)``, ``v11 = (i+1, k+1)`` and is split by the diagonal ``v00 - v11`` into

- triangle 0 ``(v00, v11, v10)``: the half on the ``x`` side (x-fraction >= z-fraction);
- triangle 1 ``(v00, v01, v11)``: the half on the ``z`` side.

Both are counter-clockwise seen from above (``+y``), so their normals ``(b - a) x (c - a)``
point up, out of the solid. Triangle ``t`` of cell ``(i, k)`` has the global index
``2 * (i * (nz - 1) + k) + t``, the face index of :meth:`geom.Heightfield.to_mesh`.

The closed solid (issue 16)
--------------------------
The solid is the open region strictly below the top over the open footprint
``(xs[0], xs[-1]) x (zs[0], zs[-1])``; its surface is the top and four vertical walls along
the footprint's border, each the part of its plane strictly below the rim (the top's
heights along the border, linear between border vertices), reaching down without end.
Wall ``w`` is 0 at ``x = xs[0]``, 1 at ``x = xs[-1]``, 2 at ``z = zs[0]``, 3 at
``z = zs[-1]``, with index ``-2 - w`` in results (-1 stays "nothing"). The rim and the
corner vertices belong to the top's triangles; the corner lines below the footprint's
corners to the x walls (0, 1). Walls are few and simple, so the queries test them directly
(see "walls" below) before the pyramid descent, and their answers bound it.

Min/max pyramid (the hierarchy of cell blocks)
-----------------------------------------------
Level 0 holds, per cell, the minimum and maximum of its four corner heights; level ``m``
holds them for blocks of ``2**m x 2**m`` cells (partial blocks at the far edges), up to a
single ``1 x 1`` root block at level ``levels - 1``. Flat storage: ``level_dims (levels, 2)``
intp are the blocks per axis; ``level_bounds (total, 2)`` float64 holds each block's minimum
and maximum side by side, in 2 x 2 tiles: block ``(bi, bk)`` of level ``m`` is row
``level_offset[m] + 4 * ((bi // 2) * ceil(level_dims[m, 1] / 2) + bk // 2) + 2 * (bi % 2)
+ bk % 2`` (:func:`_entry`), so the four children of a block share one 64-byte cache line
(a random walk over a large field is bound by cache misses, not arithmetic). This is
the maximum mipmap of Tevs, Ihrke & Seidel 2008 ("Maximum mipmaps for fast, accurate, and
scalable dynamic height field rendering", I3D), kept with the minimum as well so that it
bounds the surface from both sides. A block's box is ``[xs[i0], xs[i1]] x [min, max] x
[zs[k0], zs[k1]]`` with exact float bounds: it contains its triangles exactly.

Traversals
----------
Both queries descend the pyramid depth first, children in order of their key (squared box
distance for closest points, conservative box entry parameter for segments), and prune
blocks whose key exceeds the best answer so far (strictly, so ties are all visited and the
smallest triangle index wins, the same answer as a brute force over all triangles; for
segments the bound is the best t plus ``_T_SLACK`` of :mod:`geom._kernels.mesh`, the
rounding bound of a reported t, so a block whose exact entry lies just after a rounded best
t is still searched).

For segments this descent takes the place of a cell-by-cell 2-D grid walk along the
segment's xz projection (Amanatides & Woo 1987, "A fast voxel traversal algorithm for ray
tracing") combined with the level jumps of Tevs et al. 2008: children are visited in the
order the segment enters them, so cells come in the order such a walk would visit them, and
a block whose height interval the segment passes above or below is skipped whole. It starts
at the smallest block holding the segment's xz bounding box (found with exact comparisons),
so a vertical segment starts at its own cell. Robustness: a block is skipped only when the
widened slab test :func:`geom._kernels.slab.slab_entry` proves that the segment misses its
closed box, so a segment along a grid line, through a grid vertex, along a diagonal,
vertical (zero xz projection) or partly off the footprint reaches every cell it touches,
with no tie rules to get wrong; exact orient3d signs decide
(:func:`geom._kernels.triangle.segment_triangle_t`, the decision and t of
``segment_triangle_hit`` without its barycentric coordinates; a zero-length segment hits
where its point lies on the surface).
"""

import numpy as np

from geom._jit import njit, pjit, prange
from geom._kernels.bvh import box_distance2_scalar
from geom._kernels.kdtree import spatial_order
from geom._kernels.mesh import _T_SLACK
from geom._kernels.predicates import orient2d, orient3d, orient3d_xyz
from geom._kernels.results import store_segment_hit
from geom._kernels.slab import segment_direction, slab_entry
from geom._kernels.triangle import closest_point_triangle_xyz, segment_triangle_t

__all__ = [
    "build_pyramid",
    "locate",
    "locate_triangle",
    "heights_at",
    "contains_points",
    "closest_points",
    "signed_distances",
    "normals",
    "first_hits",
]

# Relative distance below which a point counts as on the surface for `normals`: there the
# direction p - q is rounding noise (q carries errors of a few ulps of its coordinates), so
# the pseudonormal of the surface feature under the point is used instead.
_ON_SURFACE = 1e-12
# the smallest positive float64 (subnormal): the magnitude of the signed distance of a point
# that is exactly inside but whose computed distance rounds to 0
_SMALLEST = 5e-324


# ----------------------------------------------------------------------------------------
# build


def build_pyramid(ys):
    """Min/max pyramid of cell blocks (see the module docstring for the layout).

    Parameters
    ----------
    ys : (nx, nz) float64
        Vertex heights, ``nx, nz >= 2``.

    Returns
    -------
    level_bounds : (total, 2) float64
        Minimum and maximum height of each block; the padding entries of levels with an odd
        number of blocks along an axis hold ``(inf, -inf)`` and are never read.
    level_offset : (levels + 1,) intp
    level_dims : (levels, 2) intp
    """
    dims = [(ys.shape[0] - 1, ys.shape[1] - 1)]
    while dims[-1] != (1, 1):
        a, b = dims[-1]
        dims.append(((a + 1) // 2, (b + 1) // 2))
    level_dims = np.array(dims, dtype=np.intp)
    level_offset = np.zeros(len(dims) + 1, dtype=np.intp)
    # 2 x 2 tiles: every level is padded to an even number of blocks along each axis
    level_offset[1:] = np.cumsum(4 * ((level_dims[:, 0] + 1) // 2) * ((level_dims[:, 1] + 1) // 2))
    level_bounds = np.empty((level_offset[-1], 2))
    level_bounds[:, 0] = np.inf
    level_bounds[:, 1] = -np.inf
    _fill_pyramid(ys, level_bounds, level_offset, level_dims)
    return level_bounds, level_offset, level_dims


@njit(inline="always")
def _entry(level_offset, level_dims, level, bi, bk):
    """Row of block ``(bi, bk)`` of ``level`` in ``level_bounds`` (2 x 2 tiles, see above)."""
    tiles_z = (level_dims[level, 1] + 1) >> 1
    return level_offset[level] + 4 * ((bi >> 1) * tiles_z + (bk >> 1)) + 2 * (bi & 1) + (bk & 1)


@pjit
def _fill_pyramid(ys, level_bounds, level_offset, level_dims):
    """Fill the pyramid's levels: cells from their corners, then each level from the last."""
    cells_x, cells_z = level_dims[0, 0], level_dims[0, 1]
    for i in prange(cells_x):
        for k in range(cells_z):
            a, b, c, d = ys[i, k], ys[i + 1, k], ys[i, k + 1], ys[i + 1, k + 1]
            entry = _entry(level_offset, level_dims, 0, i, k)
            level_bounds[entry, 0] = min(min(a, b), min(c, d))
            level_bounds[entry, 1] = max(max(a, b), max(c, d))
    for level in range(1, level_dims.shape[0]):
        below_x, below_z = level_dims[level - 1, 0], level_dims[level - 1, 1]
        size_z = level_dims[level, 1]
        for bi in prange(level_dims[level, 0]):
            for bk in range(size_z):
                low = np.inf
                high = -np.inf
                for ci in range(2 * bi, min(2 * bi + 2, below_x)):
                    for ck in range(2 * bk, min(2 * bk + 2, below_z)):
                        entry = _entry(level_offset, level_dims, level - 1, ci, ck)
                        low = min(low, level_bounds[entry, 0])
                        high = max(high, level_bounds[entry, 1])
                entry = _entry(level_offset, level_dims, level, bi, bk)
                level_bounds[entry, 0] = low
                level_bounds[entry, 1] = high


# ----------------------------------------------------------------------------------------
# location on the grid (exact)


@njit
def locate(coords, x):
    """Cell ``c`` along one axis with ``coords[c] <= x <= coords[c + 1]``, or -1 off the grid.

    ``coords (n,)`` float64 strictly increasing, ``n >= 2``. Exact comparisons; a value on an
    interior grid line belongs to both neighbouring cells and either may be returned.
    """
    n = coords.shape[0]
    first = coords[0]
    last = coords[n - 1]
    if not (x >= first and x <= last):
        return -1
    guess = (x - first) / (last - first) * (n - 1)
    if guess < 0.0:
        guess = 0.0
    if guess > n - 2:
        guess = n - 2
    c = int(guess)
    while c > 0 and x < coords[c]:
        c -= 1
    while c < n - 2 and x > coords[c + 1]:
        c += 1
    return c


@njit
def locate_triangle(xs, zs, x, z):
    """Triangle whose closed xz footprint holds ``(x, z)``: ``(i, k, t)``, ``i = -1`` off it.

    ``t`` is decided by the exact sign of ``orient2d`` against the diagonal; points on the
    diagonal get triangle 0.
    """
    i = locate(xs, x)
    k = locate(zs, z)
    if i < 0 or k < 0:
        return -1, -1, 0
    # orient2d(v00, v11, p) < 0 on the x side (triangle 0), > 0 on the z side (triangle 1)
    side = orient2d(xs[i], zs[k], xs[i + 1], zs[k + 1], x, z)
    return i, k, 1 if side > 0 else 0


@njit
def _corner(i, k, t, corner):
    """Grid vertex ``(vi, vk)`` of corner 0, 1 or 2 of triangle ``t`` of cell ``(i, k)``."""
    if corner == 0:
        return i, k
    if t == 0:
        return (i + 1, k + 1) if corner == 1 else (i + 1, k)
    return (i, k + 1) if corner == 1 else (i + 1, k + 1)


@njit
def _fill_triangle(xs, zs, ys, i, k, t, tri):
    """Write the vertices of triangle ``t`` of cell ``(i, k)`` into the rows of ``tri (3, 3)``."""
    for corner in range(3):
        vi, vk = _corner(i, k, t, corner)
        tri[corner, 0] = xs[vi]
        tri[corner, 1] = ys[vi, vk]
        tri[corner, 2] = zs[vk]


@njit(inline="always")
def _closest_on_triangle(xs, zs, ys, i, k, t, p):
    """:func:`geom._kernels.triangle.closest_point_triangle_xyz` of ``p (3,)`` on triangle
    ``t`` of cell ``(i, k)``, the corners read as scalars (no scratch rows)."""
    # corner 0 is (i, k); triangle 0 is (v00, v11, v10), triangle 1 is (v00, v01, v11)
    if t == 0:
        bi, bk, ci, ck = i + 1, k + 1, i + 1, k
    else:
        bi, bk, ci, ck = i, k + 1, i + 1, k + 1
    return closest_point_triangle_xyz(p[0], p[1], p[2], xs[i], ys[i, k], zs[k], xs[bi],
                                      ys[bi, bk], zs[bk], xs[ci], ys[ci, ck], zs[ck])


@njit
def _unit_normal(tri):
    """Unit normal ``(b - a) x (c - a)`` of the triangle in the rows of ``tri`` (points up)."""
    ux = tri[1, 0] - tri[0, 0]
    uy = tri[1, 1] - tri[0, 1]
    uz = tri[1, 2] - tri[0, 2]
    vx = tri[2, 0] - tri[0, 0]
    vy = tri[2, 1] - tri[0, 1]
    vz = tri[2, 2] - tri[0, 2]
    nx = uy * vz - uz * vy
    ny = uz * vx - ux * vz
    nz = ux * vy - uy * vx
    # ny = dx * dz > 0 for every grid triangle: the norm is never zero
    scale = max(abs(nx), abs(ny), abs(nz))
    nx /= scale
    ny /= scale
    nz /= scale
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / norm, ny / norm, nz / norm


# ----------------------------------------------------------------------------------------
# height and inside test


@njit
def _height_one(xs, zs, ys, x, z):
    """Barycentric height of the surface over ``(x, z)``; NaN off the footprint."""
    i, k, t = locate_triangle(xs, zs, x, z)
    if i < 0:
        return np.nan
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fz = (z - zs[k]) / (zs[k + 1] - zs[k])
    y00 = ys[i, k]
    y11 = ys[i + 1, k + 1]
    if t == 0:
        y10 = ys[i + 1, k]
        return y00 + fx * (y10 - y00) + fz * (y11 - y10)
    y01 = ys[i, k + 1]
    return y00 + fz * (y01 - y00) + fx * (y11 - y01)


@pjit
def heights_at(xs, zs, ys, x, z):
    """Surface heights over ``x (n,)``, ``z (n,)`` float64 -> ``(n,)`` float64 (NaN off it)."""
    n = x.shape[0]
    out = np.empty(n)
    for j in prange(n):
        out[j] = _height_one(xs, zs, ys, x[j], z[j])
    return out


@njit
def _contains_one(xs, zs, ys, p, tri):
    """Exact: ``p (3,)`` lies over the open footprint and strictly below the surface.

    Points on the footprint's border lie on a wall (or on the rim above it): not inside.
    """
    if not (xs[0] < p[0] and p[0] < xs[xs.shape[0] - 1] and zs[0] < p[2]
            and p[2] < zs[zs.shape[0] - 1]):
        return False
    i, k, t = locate_triangle(xs, zs, p[0], p[2])
    _fill_triangle(xs, zs, ys, i, k, t, tri)
    # Shewchuk's orient3d is positive when p lies on the side opposite the (upward) normal
    return orient3d(tri[0], tri[1], tri[2], p) > 0


@pjit
def contains_points(xs, zs, ys, points):
    """``(n,)`` bool: ``points (n, 3)`` strictly inside the closed solid (below the top, over
    the open footprint)."""
    n = points.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for j in prange(n):
        tri = np.empty((3, 3))
        out[j] = _contains_one(xs, zs, ys, points[j], tri)
    return out


# ----------------------------------------------------------------------------------------
# walls
#
# The four vertical walls of the closed solid (module docstring). In a wall's own frame
# ``(a, y, b)`` the coordinate ``a`` runs across it (x for walls 0 and 1, z for 2 and 3)
# and ``b`` along it; the frame is a permutation of world coordinates, so a determinant
# taken in it has a fixed sign relation to the world one and exact predicates stay exact.


@njit(inline="always")
def _wall(xs, zs, wall):
    """``(plane, outward, along)``: the wall's ``a`` coordinate, the sign of its outward
    normal along ``a``, and the grid coordinates along it."""
    if wall == 0:
        return xs[0], -1.0, zs
    if wall == 1:
        return xs[xs.shape[0] - 1], 1.0, zs
    if wall == 2:
        return zs[0], -1.0, xs
    return zs[zs.shape[0] - 1], 1.0, xs


@njit(inline="always")
def _rim(ys, wall, node):
    """Height of the border vertex ``node`` along ``wall``."""
    if wall == 0:
        return ys[0, node]
    if wall == 1:
        return ys[ys.shape[0] - 1, node]
    if wall == 2:
        return ys[node, 0]
    return ys[node, ys.shape[1] - 1]


@njit(inline="always")
def _local(x, y, z, wall):
    """World ``(x, y, z)`` in the wall's frame ``(a, y, b)`` (and back: it is its own
    inverse)."""
    if wall < 2:
        return x, y, z
    return z, y, x


@njit(inline="always")
def _wall_normal(wall):
    """Outward unit normal of ``wall`` (horizontal)."""
    if wall == 0:
        return -1.0, 0.0, 0.0
    if wall == 1:
        return 1.0, 0.0, 0.0
    if wall == 2:
        return 0.0, 0.0, -1.0
    return 0.0, 0.0, 1.0


@njit
def _below_rim(along, ys, wall, y, b):
    """Exact: the point ``(y, b)`` of the wall's plane, ``along[0] <= b <= along[-1]``, lies
    strictly below the rim (orient2d in the plane's ``(y, b)`` coordinates against the rim
    segment over ``b``, positive below; at a border vertex both neighbouring segments give
    the same sign). Points on the rim belong to the top's triangles (their closed edges)."""
    k = locate(along, b)
    return orient2d(_rim(ys, wall, k), along[k], _rim(ys, wall, k + 1), along[k + 1], y,
                    b) > 0


@njit
def _closest_on_walls(xs, zs, ys, p, bound):
    """Nearest point to ``p (3,)`` of the walls strictly below the rim, if strictly nearer
    than ``bound`` (a squared distance): ``(qx, qy, qz, d2, index)``, ``index = -1`` if none.

    A wall is the region ``W = {(b, y): along[0] <= b <= along[-1], y <= rim(b)}`` of its
    plane, and ``|p - q|^2`` is the squared offset from the plane plus the squared distance
    in the plane. So the nearest point of ``W`` is the foot of the perpendicular when that
    lies in ``W``, else a point of ``W``'s boundary: the rim (edges of the top triangles,
    found by the triangle search) or one of the two corner lines ``b = along[0]``,
    ``b = along[-1]``, ``y <= rim``, below the footprint's corners. A corner line is shared
    by an x wall and a z wall; it is tested here once, after the x walls, and carries the x
    wall's index. Walls are tested in order and only a strictly smaller distance replaces a
    found one, so exact ties go to the triangles (the bound), then to the lower wall number.
    """
    best_d2 = bound
    best_index = -1
    qx = qy = qz = 0.0
    nx = xs.shape[0]
    nz = zs.shape[0]
    for wall in range(4):
        plane, _, along = _wall(xs, zs, wall)
        a, y, b = _local(p[0], p[1], p[2], wall)
        offset = a - plane
        d2 = offset * offset
        if (d2 < best_d2 and along[0] <= b and b <= along[along.shape[0] - 1]
                and _below_rim(along, ys, wall, y, b)):
            best_d2 = d2
            best_index = -2 - wall
            qx, qy, qz = _local(plane, y, b, wall)
        if wall == 1:
            for corner in range(4):
                ci = 0 if corner % 2 == 0 else nx - 1
                ck = 0 if corner < 2 else nz - 1
                # at or above the corner's height the nearest point of the line is the
                # corner vertex, a vertex of the top
                if p[1] < ys[ci, ck]:
                    dx = p[0] - xs[ci]
                    dz = p[2] - zs[ck]
                    d2 = dx * dx + dz * dz
                    if d2 < best_d2:
                        best_d2 = d2
                        best_index = -2 - corner % 2
                        qx, qy, qz = xs[ci], p[1], zs[ck]
    return qx, qy, qz, best_d2, best_index


@njit
def _wall_angle(along, ys, wall, b):
    """Angle of the wall at the rim point over ``b``: pi inside a border edge; at a border
    vertex the sum over its rim edges of the angle between the edge and straight down (the
    angle the wall's faces subtend there, Baerentzen & Aanaes 2005)."""
    k = locate(along, b)
    if along[k] == b:
        node = k
    elif along[k + 1] == b:
        node = k + 1
    else:
        return np.pi
    y = _rim(ys, wall, node)
    angle = 0.0
    for other in (node - 1, node + 1):
        if 0 <= other and other < along.shape[0]:
            angle += np.arctan2(abs(along[other] - b), y - _rim(ys, wall, other))
    return angle


@njit
def _wall_hit(xs, zs, ys, wall, s, e):
    """Where ``s -> e`` first meets ``wall``: ``(t, corner)``, ``t = inf`` if not.

    ``corner`` is -1, or 0 / 1 when the crossing lies exactly on the corner line at
    ``along[0]`` / ``along[-1]``. The decision is exact; ``t = (plane - s_a) / (e_a -
    s_a)`` is rounded once per operation, in ``[0, 1]`` (exactly 0 or 1 when an end lies on
    the plane). With ``c`` the crossing of the wall's plane (``s`` and ``e`` on opposite
    sides or on it, not both):

    - ``c`` lies over the border edge: in the plane's ``(a, b)`` projection, ``orient2d(s,
      e, n)`` of a border vertex ``n`` is ``(e_a - s_a) (n_b - c_b)`` (expand the
      determinant and use ``(c_b - s_b) (e_a - s_a) = (e_b - s_b) (plane - s_a)``), so
      comparing ``c_b`` with the grid coordinates is exact;
    - ``c`` lies strictly below the rim segment ``AB`` (``A_b < B_b``) over ``c_b``: with
      ``w = orient2d(A_y, A_b, B_y, B_b, c_y, c_b)`` (> 0 below), ``orient3d(A, B, s, e) =
      det[A - e, B - e, s - e] = -w (e_a - plane) / (1 - t)`` in the frame ``(a, y, b)``
      (``s - e = (c - e) / (1 - t)`` and ``(A - c) x (B - c)`` is ``w`` along ``a``), so
      the sign of ``w`` is that of ``-orient3d * sign(e_a - plane)``, with
      ``-sign(s_a - plane)`` in place of the latter when ``e`` lies on the plane.

    Tie rules, so that each crossing is found by one feature: a crossing exactly on the rim
    (``w = 0``) is the top's (the closed triangle test finds it, unless the segment lies in
    the top's plane there and so only touches the solid); one exactly on a corner line
    below the rim is the x wall's (walls 0, 1), which finds it unless the segment lies in
    that wall's plane: only then does the z wall (2, 3) report it. A segment lying in the
    wall's plane does not hit it (the solid is open, so such a segment never enters it),
    except a zero-length one strictly below the rim (t = 0).
    """
    plane, _, along = _wall(xs, zs, wall)
    sa, sy, sb = _local(s[0], s[1], s[2], wall)
    ea, ey, eb = _local(e[0], e[1], e[2], wall)
    last = along.shape[0] - 1
    if sa == plane and ea == plane:
        if (sy == ey and sb == eb and along[0] <= sb and sb <= along[last]
                and _below_rim(along, ys, wall, sy, sb)):
            corner = 0 if sb == along[0] else (1 if sb == along[last] else -1)
            return 0.0, corner
        return np.inf, -1
    if (sa < plane and ea < plane) or (sa > plane and ea > plane):
        return np.inf, -1
    t = (plane - sa) / (ea - sa)
    forward = 1 if ea > sa else -1
    # sign(n_b - c_b) of a border vertex at b = n_b: orient2d(s, e, n) * forward
    first = orient2d(sa, sb, ea, eb, plane, along[0]) * forward
    if first > 0:
        return np.inf, -1
    final = orient2d(sa, sb, ea, eb, plane, along[last]) * forward
    if final < 0:
        return np.inf, -1
    corner = 0 if first == 0 else (1 if final == 0 else -1)
    if corner >= 0 and wall >= 2:
        # the corner line's x wall (0 at xs[0] = along[0], 1 at xs[-1]) reports it, unless
        # the segment lies in that wall's plane
        x_plane = along[0] if corner == 0 else along[last]
        if not (s[0] == x_plane and e[0] == x_plane):
            return np.inf, -1
    cb = min(max(sb + t * (eb - sb), along[0]), along[last])
    k = locate(along, cb)
    while k > 0 and orient2d(sa, sb, ea, eb, plane, along[k]) * forward > 0:
        k -= 1
    while k < last - 1 and orient2d(sa, sb, ea, eb, plane, along[k + 1]) * forward < 0:
        k += 1
    side = orient3d_xyz(plane, _rim(ys, wall, k), along[k], plane, _rim(ys, wall, k + 1),
                        along[k + 1], sa, sy, sb, ea, ey, eb)
    if ea != plane:
        across = 1 if ea > plane else -1
    else:
        across = 1 if sa < plane else -1
    # strictly below the rim: w > 0, i.e. side * across < 0 (on the rim, side = 0: the top's)
    if side * across < 0:
        return t, corner
    return np.inf, -1


# ----------------------------------------------------------------------------------------
# pyramid blocks


@njit
def _block_box(xs, zs, level_bounds, level_offset, level_dims, level, bi, bk):
    """Closed box of block ``(bi, bk)`` of ``level``: ``(lo_x, lo_y, lo_z, hi_x, hi_y, hi_z)``."""
    size = 1 << level
    cells_x = xs.shape[0] - 1
    cells_z = zs.shape[0] - 1
    entry = _entry(level_offset, level_dims, level, bi, bk)
    return (xs[bi * size], level_bounds[entry, 0], zs[bk * size],
            xs[min((bi + 1) * size, cells_x)], level_bounds[entry, 1],
            zs[min((bk + 1) * size, cells_z)])


@njit
def _push_children(scratch, top, level, count):
    """Push ``count`` children of one level so that the smallest key is popped first
    (``scratch`` from :func:`_scratch`: the children's keys and blocks onto its stack)."""
    _, stack_level, stack_bi, stack_bk, stack_key, keys, child_bi, child_bk = scratch
    # insertion sort by decreasing key (at most four entries)
    for a in range(1, count):
        key, ci, ck = keys[a], child_bi[a], child_bk[a]
        b = a - 1
        while b >= 0 and keys[b] < key:
            keys[b + 1] = keys[b]
            child_bi[b + 1] = child_bi[b]
            child_bk[b + 1] = child_bk[b]
            b -= 1
        keys[b + 1] = key
        child_bi[b + 1] = ci
        child_bk[b + 1] = ck
    for a in range(count):
        stack_level[top] = level
        stack_bi[top] = child_bi[a]
        stack_bk[top] = child_bk[a]
        stack_key[top] = keys[a]
        top += 1
    return top


# ----------------------------------------------------------------------------------------
# closest point


# queries per parallel work item: the scratch arrays are allocated once per chunk
_CHUNK = 64


@njit
def _scratch(levels):
    """Scratch arrays of one traversal, one tuple: a triangle ``tri (3, 3)``, the depth-first
    stack ``stack_level, stack_bi, stack_bk`` (intp) and ``stack_key`` (float64), and the
    children of one block ``keys (4,)``, ``child_bi, child_bk (4,)`` intp.

    The stack holds at most 3 entries per level below the start plus one (each expansion
    pops one block and pushes at most four children), so ``4 * levels + 4`` is enough.
    """
    capacity = 4 * levels + 4
    return (np.empty((3, 3)), np.empty(capacity, np.intp), np.empty(capacity, np.intp),
            np.empty(capacity, np.intp), np.empty(capacity), np.empty(4), np.empty(4, np.intp),
            np.empty(4, np.intp))


@njit
def _closest_one(xs, zs, ys, level_bounds, level_offset, level_dims, p, scratch):
    """Closest point of the solid's surface (top triangles and walls) to ``p (3,)``.

    Returns ``(qx, qy, qz, u, v, w, d2, index)``: the point, its barycentric coordinates in
    triangle ``index`` (exact zeros on the clipped sides, from ``closest_point_triangle``)
    and the squared distance; on a wall ``index`` is the wall's (``-2 - w``) and ``u = v =
    w = 0``. Ties go to the triangle with the smallest index, then to a wall. The walls are
    tried first (a few comparisons unless ``p`` is nearer to one than to the triangle under
    it), so that their distance prunes the descent. ``scratch`` is the tuple of scratch
    arrays of :func:`_scratch`.
    """
    _, stack_level, stack_bi, stack_bk, stack_key, keys, child_bi, child_bk = scratch
    levels = level_dims.shape[0]
    cells_z = zs.shape[0] - 1

    best_d2 = np.inf
    best = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    best_index = -1
    # seed the bound with the triangle under p: blocks farther than it are pruned at once
    i, k, t = locate_triangle(xs, zs, p[0], p[2])
    if i >= 0:
        qx, qy, qz, u, v, w, best_d2 = _closest_on_triangle(xs, zs, ys, i, k, t, p)
        best = (qx, qy, qz, u, v, w)
        best_index = 2 * (i * cells_z + k) + t
    wx, wy, wz, wall_d2, wall_index = _closest_on_walls(xs, zs, ys, p, best_d2)
    if wall_index != -1:
        best_d2 = wall_d2
        best = (wx, wy, wz, 0.0, 0.0, 0.0)
        best_index = wall_index
    stack_level[0] = levels - 1
    stack_bi[0] = 0
    stack_bk[0] = 0
    stack_key[0] = 0.0
    top = 1
    while top > 0:
        top -= 1
        if stack_key[top] > best_d2:
            continue
        level = stack_level[top]
        bi = stack_bi[top]
        bk = stack_bk[top]
        if level == 0:
            for t in range(2):
                qx, qy, qz, u, v, w, d2 = _closest_on_triangle(xs, zs, ys, bi, bk, t, p)
                index = 2 * (bi * cells_z + bk) + t
                # a tie with a wall (on the rim) goes to the triangle
                if d2 < best_d2 or (d2 == best_d2 and (best_index < 0 or index < best_index)):
                    best_d2 = d2
                    best = (qx, qy, qz, u, v, w)
                    best_index = index
            continue
        child = level - 1
        count = 0
        for a in range(2):
            ci = 2 * bi + a
            if ci >= level_dims[child, 0]:
                continue
            for b in range(2):
                ck = 2 * bk + b
                if ck >= level_dims[child, 1]:
                    continue
                lx, ly, lz, hx, hy, hz = _block_box(xs, zs, level_bounds, level_offset,
                                                    level_dims, child, ci, ck)
                key = box_distance2_scalar(p[0], p[1], p[2], lx, ly, lz, hx, hy, hz)
                if key <= best_d2:
                    keys[count] = key
                    child_bi[count] = ci
                    child_bk[count] = ck
                    count += 1
        top = _push_children(scratch, top, child, count)
    qx, qy, qz, u, v, w = best
    return qx, qy, qz, u, v, w, best_d2, best_index


@pjit
def closest_points(xs, zs, ys, level_bounds, level_offset, level_dims, points):
    """Closest surface points to ``points (n, 3)``.

    Returns ``closest (n, 3)`` float64, ``distance (n,)`` float64, ``index (n,)`` intp.
    """
    n = points.shape[0]
    closest = np.empty((n, 3))
    distance = np.empty(n)
    index = np.empty(n, np.intp)
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        scratch = _scratch(level_dims.shape[0])
        for j in range(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n)):
            qx, qy, qz, _, _, _, d2, face = _closest_one(
                xs, zs, ys, level_bounds, level_offset, level_dims, points[j], scratch
            )
            closest[j, 0] = qx
            closest[j, 1] = qy
            closest[j, 2] = qz
            distance[j] = np.sqrt(d2)
            index[j] = face
    return closest, distance, index


@pjit
def signed_distances(xs, zs, ys, level_bounds, level_offset, level_dims, points):
    """``(n,)`` float64: distance to the surface, negative where ``contains`` is True.

    A point inside whose distance rounds to 0 gets ``-5e-324``, so that ``contains`` and
    ``signed_distance < 0`` always agree.
    """
    n = points.shape[0]
    out = np.empty(n)
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        scratch = _scratch(level_dims.shape[0])
        tri = scratch[0]
        for j in range(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n)):
            d2 = _closest_one(
                xs, zs, ys, level_bounds, level_offset, level_dims, points[j], scratch
            )[6]
            distance = np.sqrt(d2)
            if _contains_one(xs, zs, ys, points[j], tri):
                # strictly inside but nearer than float resolution: keep the sign (-5e-324)
                distance = -max(distance, _SMALLEST)
            out[j] = distance
    return out


# ----------------------------------------------------------------------------------------
# normals


@njit
def _pseudonormal(xs, zs, ys, x, z, tri):
    """Angle-weighted pseudonormal of the surface over ``(x, z)`` on the closed footprint.

    Baerentzen & Aanaes 2005, "Signed distance computation using the angle weighted
    pseudonormal" (IEEE TVCG 11(3)): inside a face its normal; on an edge the sum of the
    normals of the faces sharing it (each subtends the angle pi there); at a vertex the sum of
    the incident faces' normals weighted by their angles at the vertex. Which faces hold the
    point, and whether it is on an edge or a vertex, is decided exactly with ``orient2d`` in
    the xz plane (the grid triangles are clockwise there: the normal is up and (x, z, y) is
    left-handed). On the footprint's border the point is on the rim, an edge (or vertex) of
    the closed solid shared with the walls, whose horizontal normals join the sum with their
    angles (:func:`_wall_angle`): the pseudonormal of the closed surface, the same as that of
    a closed triangle mesh of the top and the walls. The result is a unit vector with a
    positive y component.
    """
    i0 = locate(xs, x)
    k0 = locate(zs, z)
    sx = 0.0
    sy = 0.0
    sz = 0.0
    for i in range(max(i0 - 1, 0), min(i0 + 2, xs.shape[0] - 1)):
        if not (xs[i] <= x and x <= xs[i + 1]):
            continue
        for k in range(max(k0 - 1, 0), min(k0 + 2, zs.shape[0] - 1)):
            if not (zs[k] <= z and z <= zs[k + 1]):
                continue
            for t in range(2):
                _fill_triangle(xs, zs, ys, i, k, t, tri)
                zeros = 0
                outside = False
                for corner in range(3):
                    a = corner
                    b = (corner + 1) % 3
                    side = orient2d(tri[a, 0], tri[a, 2], tri[b, 0], tri[b, 2], x, z)
                    if side > 0:
                        outside = True
                    elif side == 0:
                        zeros += 1
                if outside:
                    continue
                nx, ny, nz = _unit_normal(tri)
                if zeros == 0:
                    return nx, ny, nz
                weight = np.pi
                if zeros >= 2:
                    # the vertex is the corner shared by both zero edges
                    vertex = _shared_corner(tri, x, z)
                    weight = _corner_angle(tri, vertex)
                sx += weight * nx
                sy += weight * ny
                sz += weight * nz
    # on the border (the rim): the walls through it, with their angles there
    for wall in range(4):
        plane, _, along = _wall(xs, zs, wall)
        a, _, b = _local(x, 0.0, z, wall)
        if a == plane:
            weight = _wall_angle(along, ys, wall, b)
            nx, ny, nz = _wall_normal(wall)
            sx += weight * nx
            sz += weight * nz
    norm = np.sqrt(sx * sx + sy * sy + sz * sz)
    return sx / norm, sy / norm, sz / norm


@njit
def _shared_corner(tri, x, z):
    """Corner of ``tri`` located at ``(x, z)`` in the xz plane (exact comparison)."""
    for corner in range(3):
        if tri[corner, 0] == x and tri[corner, 2] == z:
            return corner
    return 0


@njit
def _corner_angle(tri, corner):
    """Interior angle of the triangle in the rows of ``tri`` at ``corner`` (radians)."""
    a = corner
    b = (corner + 1) % 3
    c = (corner + 2) % 3
    ux = tri[b, 0] - tri[a, 0]
    uy = tri[b, 1] - tri[a, 1]
    uz = tri[b, 2] - tri[a, 2]
    vx = tri[c, 0] - tri[a, 0]
    vy = tri[c, 1] - tri[a, 1]
    vz = tri[c, 2] - tri[a, 2]
    cx = uy * vz - uz * vy
    cy = uz * vx - ux * vz
    cz = ux * vy - uy * vx
    # atan2(|u x v|, u . v) is accurate for every angle (Kahan)
    return np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * vx + uy * vy + uz * vz)


@njit
def _wall_surface_normal(xs, zs, wall, qx, qz):
    """Normal at the wall point ``q`` below the rim: the wall's, or on a corner line of the
    footprint (``q`` exactly over a corner) the unit mean of both walls' normals."""
    on_x = qx == xs[0] or qx == xs[xs.shape[0] - 1]
    on_z = qz == zs[0] or qz == zs[zs.shape[0] - 1]
    if on_x and on_z:
        half = np.sqrt(0.5)
        return (-half if qx == xs[0] else half), 0.0, (-half if qz == zs[0] else half)
    return _wall_normal(wall)


@pjit
def normals(xs, zs, ys, level_bounds, level_offset, level_dims, points):
    """``(n, 3)`` unit outward normals (gradient of the signed distance) at ``points (n, 3)``.

    The gradient is ``s (p - q) / |p - q|`` with ``s`` the sign of the signed distance; where
    the closest point ``q`` is inside a face this is computed as ``+-`` that face's normal
    (accurate however close ``p`` is). Where ``|p - q|`` is below ``1e-12`` times the
    coordinates' magnitude (``p`` on the surface to rounding), the angle-weighted
    pseudonormal of the surface feature under ``p`` (clamped onto the footprint) is used: the
    face normal inside a face, on the rim the pseudonormal of the closed surface (top and
    walls, :func:`_pseudonormal`). Nearest to a wall below the rim: on it its outward normal,
    on a corner line of the footprint the mean of the two walls' normals (the pseudonormal of
    that edge); off it ``+-(p - q) / |p - q|``, horizontal.
    """
    n = points.shape[0]
    out = np.empty((n, 3))
    x_first, x_last = xs[0], xs[xs.shape[0] - 1]
    z_first, z_last = zs[0], zs[zs.shape[0] - 1]
    cells_z = zs.shape[0] - 1
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        scratch = _scratch(level_dims.shape[0])
        tri = scratch[0]
        for j in range(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n)):
            p = points[j]
            qx, qy, qz, u, v, w, d2, face = _closest_one(
                xs, zs, ys, level_bounds, level_offset, level_dims, p, scratch
            )
            distance = np.sqrt(d2)
            scale = max(abs(p[0]), abs(p[1]), abs(p[2]), abs(qx), abs(qy), abs(qz))
            on_surface = distance <= _ON_SURFACE * scale
            if u > 0.0 and v > 0.0 and w > 0.0:
                # inside a face: p - q is along the face normal, on the side p lies
                cell = face // 2
                _fill_triangle(xs, zs, ys, cell // cells_z, cell % cells_z, face % 2, tri)
                nx, ny, nz = _unit_normal(tri)
                if not on_surface:
                    side = nx * (p[0] - qx) + ny * (p[1] - qy) + nz * (p[2] - qz)
                    inside = _contains_one(xs, zs, ys, p, tri)
                    if (side < 0.0) != inside:
                        nx, ny, nz = -nx, -ny, -nz
            elif not on_surface:
                sign = -1.0 if _contains_one(xs, zs, ys, p, tri) else 1.0
                nx = sign * (p[0] - qx) / distance
                ny = sign * (p[1] - qy) / distance
                nz = sign * (p[2] - qz) / distance
            elif face < -1:
                nx, ny, nz = _wall_surface_normal(xs, zs, -2 - face, qx, qz)
            else:
                x = min(max(p[0], x_first), x_last)
                z = min(max(p[2], z_first), z_last)
                nx, ny, nz = _pseudonormal(xs, zs, ys, x, z, tri)
            out[j, 0] = nx
            out[j, 1] = ny
            out[j, 2] = nz
    return out


# ----------------------------------------------------------------------------------------
# segments


@njit
def _first_cell(coords, x):
    """Lowest cell along one axis whose closed range reaches ``x`` (0 below the grid)."""
    if x <= coords[0]:
        return 0
    c = locate(coords, x)
    if c < 0:
        return coords.shape[0] - 2
    if coords[c] == x and c > 0:
        c -= 1
    return c


@njit
def _last_cell(coords, x):
    """Highest cell along one axis whose closed range reaches ``x`` (the last above the grid)."""
    n = coords.shape[0]
    if x >= coords[n - 1]:
        return n - 2
    c = locate(coords, x)
    if c < 0:
        return 0
    if coords[c + 1] == x and c < n - 2:
        c += 1
    return c


@njit
def _start_block(xs, zs, levels, s, e):
    """Smallest pyramid block holding every cell the segment's xz bounding box touches.

    Returns ``(level, bi, bk)``, or ``level = -1`` when the box misses the footprint. Exact:
    the cells come from exact comparisons of the end points' coordinates with the grid lines
    (closed cells, so a coordinate on a grid line takes the cells on both sides).
    """
    x_low, x_high = min(s[0], e[0]), max(s[0], e[0])
    z_low, z_high = min(s[2], e[2]), max(s[2], e[2])
    if x_high < xs[0] or x_low > xs[xs.shape[0] - 1]:
        return -1, 0, 0
    if z_high < zs[0] or z_low > zs[zs.shape[0] - 1]:
        return -1, 0, 0
    i0 = _first_cell(xs, x_low)
    i1 = _last_cell(xs, x_high)
    k0 = _first_cell(zs, z_low)
    k1 = _last_cell(zs, z_high)
    level = 0
    while level < levels - 1 and ((i0 >> level) != (i1 >> level)
                                  or (k0 >> level) != (k1 >> level)):
        level += 1
    return level, i0 >> level, k0 >> level


@njit
def _first_hit_one(xs, zs, ys, level_bounds, level_offset, level_dims, s, e, scratch):
    """First crossing of the segment ``s -> e`` with the surface: ``(t, index, corner)``.

    ``t = inf`` and ``index = -1`` on a miss; ``corner`` is :func:`_wall_hit`'s for a wall
    crossing (``index = -2 - wall``), else -1. Each crossing point is reported by one
    feature (the tie rules of :func:`_wall_hit`: the rim is the top's, a corner line the x
    wall's).

    The order of wall and top crossings is exact, not decided by the rounded ``t``: the
    segment is over the closed footprint on one interval of its parameter, and it meets a
    wall strictly below the rim only at an end of that interval, while every crossing of
    the top lies within it. So a wall crossing that enters the footprint (the segment
    moves against the wall's outward normal; the sign of a float difference is exact)
    comes before every crossing of the top and is the answer without a descent, and one
    that leaves it comes after all of them and is the answer only if the top is not hit.
    Among the triangles the smallest ``t`` wins, then the smallest index. The descent starts
    at the smallest block holding the segment's xz bounding box (a vertical segment starts
    at its cell), so short segments skip the upper levels. ``scratch`` is
    the tuple of scratch arrays of :func:`_scratch`.
    """
    _, stack_level, stack_bi, stack_bk, stack_key, keys, child_bi, child_bk = scratch
    levels = level_dims.shape[0]
    cells_z = zs.shape[0] - 1
    leave_t = np.inf
    leave_index = -1
    leave_corner = -1
    enter_t = np.inf
    enter_index = -1
    enter_corner = -1
    for wall in range(4):
        th, corner = _wall_hit(xs, zs, ys, wall, s, e)
        if th == np.inf:
            continue
        outward = _wall(xs, zs, wall)[1]
        across = 0 if wall < 2 else 2
        if (e[across] - s[across]) * outward > 0:  # leaving the footprint
            if th < leave_t:
                leave_t, leave_index, leave_corner = th, -2 - wall, corner
        elif th < enter_t:  # entering (or a zero-length segment on the wall)
            enter_t, enter_index, enter_corner = th, -2 - wall, corner
    if enter_index != -1:
        return enter_t, enter_index, enter_corner
    best_t = np.inf
    best_index = -1
    s0, s1, s2 = s[0], s[1], s[2]
    e0, e1, e2 = e[0], e[1], e[2]
    d0, d1, d2, i0, i1, i2, regular = segment_direction(s0, s1, s2, e0, e1, e2)
    level, bi, bk = _start_block(xs, zs, levels, s, e)
    if level < 0:
        return leave_t, leave_index, leave_corner
    lx, ly, lz, hx, hy, hz = _block_box(xs, zs, level_bounds, level_offset, level_dims,
                                        level, bi, bk)
    entry = slab_entry(s0, s1, s2, d0, d1, d2, i0, i1, i2, regular, lx, ly, lz, hx, hy, hz, 1.0)
    if entry == np.inf:
        return leave_t, leave_index, leave_corner
    stack_level[0] = level
    stack_bi[0] = bi
    stack_bk[0] = bk
    stack_key[0] = entry
    top = 1
    while top > 0:
        top -= 1
        # a block entered after best_t + _T_SLACK cannot hold a smaller or tied reported t
        # (the reported t is within 2**-39 of the exact crossing: see geom._kernels.mesh)
        if stack_key[top] > best_t + _T_SLACK:
            continue
        level = stack_level[top]
        bi = stack_bi[top]
        bk = stack_bk[top]
        if level == 0:
            x0 = xs[bi]
            x1 = xs[bi + 1]
            z0 = zs[bk]
            z1 = zs[bk + 1]
            y00 = ys[bi, bk]
            y11 = ys[bi + 1, bk + 1]
            for t in range(2):
                # triangle 0 is (v00, v11, v10), triangle 1 is (v00, v01, v11)
                if t == 0:
                    bx, by, bz, cx, cy, cz = x1, y11, z1, x1, ys[bi + 1, bk], z0
                else:
                    bx, by, bz, cx, cy, cz = x0, ys[bi, bk + 1], z1, x1, y11, z1
                th = segment_triangle_t(s0, s1, s2, e0, e1, e2, x0, y00, z0, bx, by, bz, cx, cy,
                                        cz)
                if th < np.inf:
                    index = 2 * (bi * cells_z + bk) + t
                    if th < best_t or (th == best_t and index < best_index):
                        best_t = th
                        best_index = index
            continue
        child = level - 1
        count = 0
        for a in range(2):
            ci = 2 * bi + a
            if ci >= level_dims[child, 0]:
                continue
            for b in range(2):
                ck = 2 * bk + b
                if ck >= level_dims[child, 1]:
                    continue
                lx, ly, lz, hx, hy, hz = _block_box(xs, zs, level_bounds, level_offset,
                                                    level_dims, child, ci, ck)
                key = slab_entry(s0, s1, s2, d0, d1, d2, i0, i1, i2, regular, lx, ly, lz, hx, hy,
                                 hz, 1.0)
                # inf: the segment certainly misses the box (even while best_t is inf)
                if key < np.inf and key <= best_t + _T_SLACK:
                    keys[count] = key
                    child_bi[count] = ci
                    child_bk[count] = ck
                    count += 1
        top = _push_children(scratch, top, child, count)
    if best_index == -1:
        return leave_t, leave_index, leave_corner
    return best_t, best_index, -1


@pjit
def first_hits(xs, zs, ys, level_bounds, level_offset, level_dims, starts, ends, out):
    """First crossings of the segments ``starts (n, 3) -> ends (n, 3)``, written to the
    arrays ``out = (hit, t_out, point, normal, index_out)`` of
    :class:`geom.results.SegmentHits`
    (:func:`geom._kernels.results.empty_segment_hits`): ``hit (n,)`` bool, ``t_out (n,)``
    float64 (inf on a miss), ``point (n, 3)``, ``normal (n, 3)`` (the triangle's upward
    unit normal, or the wall's horizontal outward one, on a corner line the unit mean of both
    walls' normals; NaN on a miss) and ``index_out (n,)`` intp (the triangle, ``-2 - w`` on
    wall ``w``, -1 on a miss). A wall's point has its plane coordinate exactly (on a corner
    line both horizontal coordinates).
    """
    hit, t_out, point, normal, index_out = out
    n = starts.shape[0]
    cells_z = zs.shape[0] - 1
    half = np.sqrt(0.5)
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        scratch = _scratch(level_dims.shape[0])
        tri = scratch[0]
        for j in range(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n)):
            t, index, corner = _first_hit_one(xs, zs, ys, level_bounds, level_offset,
                                              level_dims, starts[j], ends[j], scratch)
            nx = ny = nz = 0.0
            if index >= 0:
                cell = index // 2
                _fill_triangle(xs, zs, ys, cell // cells_z, cell % cells_z, index % 2, tri)
                nx, ny, nz = _unit_normal(tri)
                store_segment_hit(j, j, starts, ends, t, index, nx, ny, nz, hit, t_out, point,
                                  normal, index_out)
            elif index == -1:
                store_segment_hit(j, j, starts, ends, t, index, nx, ny, nz, hit, t_out, point,
                                  normal, index_out)
            else:
                wall = -2 - index
                plane, outward, along = _wall(xs, zs, wall)
                across = 0 if wall < 2 else 2  # the coordinate fixed by the wall's plane
                other = 0.0
                if corner >= 0:
                    # on a corner line: the other wall's plane too, and its normal joins
                    other = along[0] if corner == 0 else along[along.shape[0] - 1]
                    other_outward = -1.0 if corner == 0 else 1.0
                    if wall < 2:
                        nx, nz = outward * half, other_outward * half
                    else:
                        nx, nz = other_outward * half, outward * half
                else:
                    nx, ny, nz = _wall_normal(wall)
                # stored as a hit (a non-negative item), then given the wall's index
                store_segment_hit(j, j, starts, ends, t, 0, nx, ny, nz, hit, t_out, point,
                                  normal, index_out)
                index_out[j] = index
                point[j, across] = plane
                if corner >= 0:
                    point[j, 2 - across] = other


# ----------------------------------------------------------------------------------------
# query order


@njit
def _footprint_order(xs, zs, xz):
    # Morton order of the points xz (n, 2) over the footprint (geom._kernels.kdtree)
    lower = np.array([xs[0], zs[0]])
    upper = np.array([xs[xs.shape[0] - 1], zs[zs.shape[0] - 1]])
    return spatial_order(xz, lower, upper)


@njit
def point_order(xs, zs, points):
    """Processing order ``(n,)`` intp of queries at ``points (n, 3)``: Morton order of their
    x and z over the footprint, so queries near each other run one after the other and
    share cached pyramid blocks and heights. Only the order of the work changes."""
    xz = np.empty((points.shape[0], 2))
    for i in range(points.shape[0]):
        xz[i, 0] = points[i, 0]
        xz[i, 1] = points[i, 2]
    return _footprint_order(xs, zs, xz)


@njit
def segment_order(xs, zs, low, high, starts, ends):
    """Processing order ``(n,)`` intp of the segments ``starts, ends (n, 3)``.

    By the middle of the part of each segment within the heights ``[low, high]`` of the
    field: only there can it hit, so consecutive segments then read the same cells.
    """
    n = starts.shape[0]
    xz = np.empty((n, 2))
    for i in range(n):
        enter = 0.0
        leave = 1.0
        rise = ends[i, 1] - starts[i, 1]
        if rise != 0.0:
            at_low = (low - starts[i, 1]) / rise
            at_high = (high - starts[i, 1]) / rise
            enter = min(max(min(at_low, at_high), 0.0), 1.0)
            leave = min(max(max(at_low, at_high), 0.0), 1.0)
        middle = 0.5 * (enter + leave)
        xz[i, 0] = starts[i, 0] + middle * (ends[i, 0] - starts[i, 0])
        xz[i, 1] = starts[i, 2] + middle * (ends[i, 2] - starts[i, 2])
    return _footprint_order(xs, zs, xz)
