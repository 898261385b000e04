"""Hessians of the signed distance in closed form (vectorised NumPy, no per-point loops).

Every function takes validated query ``points (n, 3) float64`` and the shape's own
parameters and returns ``(n, 3, 3) float64`` symmetric matrices: the derivative of
the outward normal ``n = grad s`` with respect to the point.

The building blocks are the distances to a point, a line and a plane (the three kinds
of feature a distance can be closest to): with ``d`` the distance, ``u`` the unit
direction from the feature to the point and ``a`` a unit line direction,

- point:  ``(I - u u^T) / d``
- line:   ``(I - a a^T - u u^T) / d``
- plane:  ``0``

(the derivative of ``u = (x - c) / |x - c|`` projected on the directions in which the
closest feature point ``c`` does not follow ``x``; e.g. do Carmo, *Differential
Geometry of Curves and Surfaces*, 3.3, for the general rule that the Hessian of a
distance function is the shape operator of its level set). A circle of radius ``R``
adds the hoop term ``(d_r / (d rho)) e_phi e_phi^T`` (the closest point turns with the
point around the axis). Where the Hessian does not exist (on the feature itself,
``d = 0``, e.g. a sphere's centre or a capsule's axis, and across the kinks between
feature regions) a deterministic finite value is returned: 0 for ``d = 0``, the value
of the region the point is classified into at a kink.
"""

import numpy as np

__all__ = [
    "plane_hessian",
    "capsule_hessian",
    "box_hessian",
    "cylinder_hessian",
    "mesh_hessian",
    "node_hessians",
    "grid_hessian",
]


def _outer(a, b):
    return a[:, :, None] * b[:, None, :]


def _to_world(frame, local):
    """``frame @ local[i] @ frame.T`` for ``local (n, 3, 3)``; frame columns = local axes."""
    return np.einsum("ij,njk,lk->nil", frame, local, frame)


def _unit_and_length(vectors):
    """``(u (n, 3), length (n,))`` without overflow or underflow; ``u = 0`` where length 0."""
    scale = np.max(np.abs(vectors), axis=1)
    safe = np.where(scale > 0, scale, 1.0)
    scaled = vectors / safe[:, None]
    norm = np.sqrt(np.sum(scaled * scaled, axis=1))
    unit = scaled / np.where(norm > 0, norm, 1.0)[:, None]
    return unit, scale * norm


def _over(matrices, length):
    """``matrices / length`` per row, 0 where ``length`` is 0 (the feature itself)."""
    with np.errstate(over="ignore"):
        inverse = np.where(length > 0, 1.0 / np.where(length > 0, length, 1.0), 0.0)
    out = matrices * inverse[:, None, None]
    out[~np.isfinite(inverse)] = 0.0  # 1/length overflowed (a subnormal distance)
    return out


def plane_hessian(points, point, unit_normal):
    """Zero: a plane's distance is linear."""
    return np.zeros((points.shape[0], 3, 3))


def capsule_hessian(points, middle, frame, radius, half_length):
    """Capsule (and sphere: ``half_length = 0``): ``|x - q| - r`` with q on the axis.

    Beside the axis segment (``-h < z < h`` strictly) the distance is to the axis line,
    ``(I - a a^T - u u^T) / |x - q|``; beyond its ends to an end point,
    ``(I - u u^T) / |x - q|`` (``u = (x - q) / |x - q|``). The radius does not enter: the
    level sets of a distance to a convex set are parallel.
    """
    local = (points - middle) @ frame
    z = np.clip(local[:, 2], -half_length, half_length)
    offset = local.copy()
    offset[:, 2] -= z
    unit, length = _unit_and_length(offset)
    identity = np.broadcast_to(np.eye(3), (points.shape[0], 3, 3))
    matrices = identity - _outer(unit, unit)
    beside = np.abs(local[:, 2]) < half_length
    matrices[beside, 2, 2] -= 1.0  # the axis is local z
    return _to_world(frame, _over(matrices, length))


def box_hessian(points, center, rotation, half_extents):
    """Oriented box: zero inside and in a face's region; ``(P - u u^T) / d`` outside with P
    the projector on the axes along which the point is beyond the box (two: an edge's
    region, three: a corner's), ``u`` the unit direction from the closest point."""
    local = (points - center) @ rotation
    excess = np.abs(local) - half_extents
    beyond = excess > 0
    offset = np.where(beyond, np.copysign(excess, local), 0.0)
    unit, length = _unit_and_length(offset)
    matrices = np.zeros((points.shape[0], 3, 3))
    axis = np.arange(3)
    matrices[:, axis, axis] = beyond
    matrices -= _outer(unit, unit)  # exactly 0 in a face's region (u a unit axis)
    matrices[beyond.sum(axis=1) <= 1] = 0.0
    return _to_world(rotation, _over(matrices, length))


def cylinder_hessian(points, middle, frame, radius, half_length):
    """Capped cylinder in the radial/axial half plane ``(rho, z)``, ``dr = rho - R``,
    ``dz = |z| - h``.

    - Beyond the rim (``dr > 0`` and ``dz > 0``): distance ``d`` to the rim circle,
      ``(e_rho e_rho^T + e_z e_z^T - u u^T) / d + dr / (d rho) e_phi e_phi^T``.
    - Nearest the side (outside beside it, or inside nearer the side than a cap):
      ``e_phi e_phi^T / rho`` (the distance ``rho - R`` to the axis line, shifted).
    - Nearest a cap: 0 (a plane); ties inside go to the cap, as in ``normal``.
    """
    local = (points - middle) @ frame
    n = points.shape[0]
    radial = np.zeros_like(local)
    radial[:, :2] = local[:, :2]
    e_rho, rho = _unit_and_length(radial)
    e_phi = np.stack([-e_rho[:, 1], e_rho[:, 0], np.zeros(n)], axis=1)
    dr = rho - radius
    dz = np.abs(local[:, 2]) - half_length
    rim = (dr > 0) & (dz > 0)
    side = ~rim & (dr > dz)
    hoop = _outer(e_phi, e_phi)
    matrices = np.zeros((n, 3, 3))
    matrices[side] = _over(hoop[side], rho[side])
    if rim.any():
        e_z = np.zeros((rim.sum(), 3))
        e_z[:, 2] = np.sign(local[rim, 2])
        offset = dr[rim, None] * e_rho[rim] + dz[rim, None] * e_z
        unit, d = _unit_and_length(offset)
        plane = _outer(e_rho[rim], e_rho[rim]) + _outer(e_z, e_z) - _outer(unit, unit)
        turn = (dr[rim] / rho[rim])[:, None, None] * hoop[rim]
        matrices[rim] = _over(plane + turn, d)
    return _to_world(frame, matrices)


def mesh_hessian(points, closest, bary, faces_of, vertices, faces, face_normals, sign):
    """Triangle mesh from the closest-point query.

    Parameters
    ----------
    points : (n, 3) float64
    closest : (n, 3) float64
        Closest surface points.
    bary : (n, 3) float64
        Their barycentric coordinates in the closest face, exactly 0 on the sides the
        point lies on (:func:`geom._kernels.triangle.closest_point_triangle_xyz`).
    faces_of : (n,) intp
        The closest face of each point.
    vertices : (v, 3) float64; faces : (m, 3) intp
    face_normals : (m, 3) float64
        Unit face normals (either orientation).
    sign : (n,) float64
        -1 inside, +1 outside.

    Returns
    -------
    (n, 3, 3) float64
        0 in a face's region (a plane), ``s (I - u u^T - e e^T) / d`` in an edge's region
        (``e`` the unit edge), ``s (I - u u^T) / d`` in a vertex's region, with ``u = (x -
        c) / d`` the unit direction from the closest point and ``s`` the sign.

    Notes
    -----
    A closest point on an edge or a vertex whose direction ``u`` is the closest face's
    own normal (to ``1 - |u . n| <= 1e-10``) lies on the border of that face's region
    and counts as in the face (0): this is the only right answer where the faces around
    the edge or vertex are coplanar (e.g. above the diagonal of a quad split in two),
    whose edge or vertex region has no width.
    """
    n = points.shape[0]
    unit, length = _unit_and_length(points - closest)
    zero = bary == 0.0
    count = zero.sum(axis=1)
    along_face = np.abs(np.sum(unit * face_normals[faces_of], axis=1)) >= 1.0 - 1e-10
    count[along_face] = 0
    matrices = np.zeros((n, 3, 3))
    identity = np.eye(3)
    vertex = count >= 2
    matrices[vertex] = identity - _outer(unit[vertex], unit[vertex])
    edge = count == 1
    if edge.any():
        k = np.argmax(zero[edge], axis=1)  # the corner off the edge
        corners = faces[faces_of[edge]]
        rows = np.arange(k.size)
        a = vertices[corners[rows, (k + 1) % 3]]
        b = vertices[corners[rows, (k + 2) % 3]]
        direction, _ = _unit_and_length(b - a)
        matrices[edge] = (identity - _outer(unit[edge], unit[edge])
                          - _outer(direction, direction))
    return _over(matrices, length) * sign[:, None, None]


def node_hessians(values, spacing, i, j, k):
    """Second differences of grid ``values (nx, ny, nz)`` at nodes ``(i[m], j[m], k[m])``.

    Returns ``(m, 3, 3) float64``: ``(phi[+1] - 2 phi[0] + phi[-1]) / h^2`` along each axis
    (the compact central difference, taken at the neighbour inside on the border, 0 for
    an axis of 2 nodes) and ``(phi[+1,+1] - phi[+1,-1] - phi[-1,+1] + phi[-1,-1]) / (4 h_a
    h_b)`` for the mixed terms (one-sided on the border). Computed from the nodes around
    each query only: no grid-sized arrays.
    """
    counts = values.shape
    index = [i, j, k]
    out = np.zeros((i.size, 3, 3))

    def at(changes):
        node = list(index)
        for axis, value in changes.items():
            node[axis] = value
        return values[node[0], node[1], node[2]]

    for a in range(3):
        if counts[a] >= 3:
            centre = np.clip(index[a], 1, counts[a] - 2)
            out[:, a, a] = (at({a: centre + 1}) - 2.0 * at({a: centre})
                            + at({a: centre - 1})) / (spacing[a] * spacing[a])
        for b in range(a + 1, 3):
            a_up, a_down = np.minimum(index[a] + 1, counts[a] - 1), np.maximum(index[a] - 1, 0)
            b_up, b_down = np.minimum(index[b] + 1, counts[b] - 1), np.maximum(index[b] - 1, 0)
            mixed = (at({a: a_up, b: b_up}) - at({a: a_up, b: b_down})
                     - at({a: a_down, b: b_up}) + at({a: a_down, b: b_down}))
            mixed /= (a_up - a_down) * spacing[a] * (b_up - b_down) * spacing[b]
            out[:, a, b] = out[:, b, a] = mixed
    return out


def grid_hessian(points, values, origin, spacing):
    """Level set: the node Hessians (:func:`node_hessians`) interpolated trilinearly, like
    the values.

    Outside the grid box the value is ``phi(c) + |x - c|`` (c the nearest box point):
    the box distance's Hessian (as in :func:`box_hessian`) plus phi's Hessian at ``c``
    restricted to the axes along which ``c`` follows ``x`` (the unclamped ones).
    """
    counts = np.array(values.shape)
    u = (points - origin) / spacing
    clamped = np.clip(u, 0.0, counts - 1.0)
    cell = np.minimum(np.floor(clamped).astype(np.intp), np.maximum(counts - 2, 0))
    fraction = clamped - cell
    result = np.zeros((points.shape[0], 3, 3))
    for corner in range(8):
        bits = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
        index = np.minimum(cell + bits, counts - 1)
        weight = np.prod(np.where(bits, fraction, 1.0 - fraction), axis=1)
        result += weight[:, None, None] * node_hessians(values, spacing, index[:, 0],
                                                        index[:, 1], index[:, 2])
    beyond = u != clamped
    if beyond.any():
        free = (~beyond).astype(float)
        result *= free[:, :, None] * free[:, None, :]
        offset = np.where(beyond, points - (origin + clamped * spacing), 0.0)
        unit, length = _unit_and_length(offset)
        box = np.zeros_like(result)
        axis = np.arange(3)
        box[:, axis, axis] = beyond
        box -= _outer(unit, unit)
        box[beyond.sum(axis=1) <= 1] = 0.0
        result += _over(box, length)
    return result
