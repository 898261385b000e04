"""Deterministic test meshes with exactly known answers (no hypothesis needed).

Integer-grid cubes and cones whose every coordinate is exact, random rotations, and
watertight solids from manifold3d (an optional dependency, in the ``testing`` extra).
Each builder returns plain arrays ``vertices (v, 3) float64, faces (m, 3) intp``; wrap
them in :class:`geom.TriangleMesh`.
"""

import numpy as np

__all__ = ["grid_cube", "cone", "random_rotation", "manifold_arrays", "manifold_solid",
           "euler_characteristic"]


def grid_cube(n=2):
    """The cube [0, n]^3 with every face split into unit squares, each into two triangles.

    All vertices are integers, so every coordinate below is exact. Outward orientation; the
    squares' diagonals alternate like a chequerboard, so vertices have different valences.

    Returns
    -------
    vertices : ((n+1)^3 - (n-1)^3, 3) float64
    faces : (12 n^2, 3) intp
    """
    vertices = {}
    faces = []

    def vid(p):
        p = tuple(int(x) for x in p)
        if p not in vertices:
            vertices[p] = len(vertices)
        return vertices[p]

    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for side in (0, n):
            for i in range(n):
                for j in range(n):
                    corners = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0, 0, 0]
                        p[axis], p[u], p[w] = side, i + di, j + dj
                        corners.append(vid(p))
                    a, b, c, d = corners
                    # (u, w, axis) is right-handed: counter-clockwise in (u, w) points to +axis
                    quad = [(a, b, c), (a, c, d)] if (i + j) % 2 == 0 else [(a, b, d), (b, c, d)]
                    for tri in quad:
                        faces.append(tri if side == n else tri[::-1])
    v = np.array(sorted(vertices, key=vertices.get), dtype=np.float64)
    return v, np.array(faces, dtype=np.intp)


def cone(k, height=1.0, radius=1.0):
    """A closed cone: apex (0, 0, height) shared by k faces, base polygon fanned from its centre.

    One base vertex lies on +x, so a +x ray from the axis goes exactly through a lateral edge.
    Vertex ``k`` is the apex, ``k + 1`` the base centre.
    """
    angle = 2 * np.pi * np.arange(k) / k
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(k)], axis=1)
    ring[0] = [radius, 0.0, 0.0]
    vertices = np.vstack([ring, [[0.0, 0.0, height], [0.0, 0.0, 0.0]]])
    apex, centre = k, k + 1
    faces = []
    for i in range(k):
        j = (i + 1) % k
        faces.append((i, j, apex))
        faces.append((j, i, centre))
    return vertices, np.array(faces, dtype=np.intp)


def random_rotation(rng):
    """A uniformly random proper rotation (QR of a Gaussian matrix, signs fixed).

    Parameters
    ----------
    rng : numpy.random.Generator

    Returns
    -------
    (3, 3) float64, orthonormal with determinant +1 (to rounding)
    """
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def manifold_arrays(solid):
    """``(vertices (v, 3) float64, faces (m, 3) intp)`` of a ``manifold3d.Manifold``."""
    mesh = solid.to_mesh()
    vertices = np.ascontiguousarray(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3])
    return vertices, np.ascontiguousarray(np.asarray(mesh.tri_verts, dtype=np.intp))


def manifold_solid(seed):
    """A random watertight CSG solid from manifold3d (cubes and spheres), float64 vertices."""
    import manifold3d as mf

    rng = np.random.default_rng(seed)
    solid = mf.Manifold.cube(rng.uniform(0.5, 1.5, 3).tolist(), True)
    for _ in range(int(rng.integers(1, 4))):
        if rng.random() < 0.5:
            other = mf.Manifold.sphere(float(rng.uniform(0.2, 0.7)), int(rng.integers(8, 20)))
        else:
            other = mf.Manifold.cube(rng.uniform(0.2, 1.0, 3).tolist(), True).rotate(
                rng.uniform(0, 90, 3).tolist())
        other = other.translate(rng.uniform(-0.6, 0.6, 3).tolist())
        solid = solid + other if rng.random() < 0.5 else solid - other
    return manifold_arrays(solid)


def euler_characteristic(faces):
    """``V - E + F`` of a triangle mesh, counting only the vertices the faces use.

    A closed connected orientable surface of genus ``g`` has ``2 - 2 g``.
    """
    faces = np.asarray(faces, dtype=np.intp)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    n_edges = np.unique(edges, axis=0).shape[0]
    return np.unique(faces).size - n_edges + faces.shape[0]
