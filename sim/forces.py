"""Forces for :class:`sim.SecondOrder`: each gives its value and its Jacobians.

Every force has ``force(x, v, t) -> (n, d)`` and ``jacobians(x, v, t) ->
(dF/dx, dF/dv)``, each an ``(n*d, n*d)`` scipy.sparse matrix (row/column
``i*d + a`` for particle i, axis a) or None where it is zero. Forces that store
energy also have ``energy(x, mass) -> float`` (used by the demos).
"""

import numpy as np
import scipy.sparse as sparse
from numpy.typing import ArrayLike

from geom import Shape
from geom.validation import as_array, as_indices, as_nonnegative, as_positive, as_vector

__all__ = ["Gravity", "Springs", "Drag", "Repulsion", "ParticleContacts", "neighbour_pairs"]


def _per_item(value, name, m, positive=False):
    """A scalar or ``(m,)`` parameter as an ``(m,)`` float64 array (finite, >= 0)."""
    scalar = np.ndim(value) == 0
    array = as_array(value, name)
    if scalar:
        array = np.full(m, float(array.reshape(-1)[0]))
    elif array.shape != (m,):
        raise ValueError(f"{name} must be a scalar or have shape ({m},), got {array.shape}")
    if np.any(array < 0) or (positive and np.any(array == 0)):
        raise ValueError(f"{name} must be {'positive' if positive else 'non-negative'}")
    return array


def _block_matrix(rows, cols, blocks, n, d):
    """Sum of ``d x d`` blocks at block positions ``(rows[k], cols[k])``: CSR ``(n*d, n*d)``.

    rows, cols : (m,) intp; blocks : (m, d, d) float64.
    """
    axis = np.arange(d)
    r = (rows[:, None, None] * d + axis[None, :, None]) + np.zeros((1, 1, d), dtype=np.intp)
    c = (cols[:, None, None] * d + axis[None, None, :]) + np.zeros((1, d, 1), dtype=np.intp)
    return sparse.coo_matrix(
        (blocks.ravel(), (r.ravel(), c.ravel())), shape=(n * d, n * d)
    ).tocsr()


def _pair_geometry(x, pairs):
    """Unit directions ``u (m, d)`` from ``pairs[:, 0]`` to ``pairs[:, 1]`` and lengths ``(m,)``.

    A zero-length pair gets ``u = 0`` (no direction; see :class:`Springs`).
    """
    delta = x[pairs[:, 1]] - x[pairs[:, 0]]
    length = np.sqrt(np.sum(delta * delta, axis=1))
    safe = np.where(length > 0, length, 1.0)
    return delta / safe[:, None], length


def _spring_force(x, v, pairs, stiffness, rest, damping):
    """Force ``(n, d)`` of springs ``pairs (m, 2)`` with per-spring parameters ``(m,)``."""
    u, length = _pair_geometry(x, pairs)
    relative = v[pairs[:, 1]] - v[pairs[:, 0]]
    magnitude = stiffness * (length - rest) + damping * np.sum(relative * u, axis=1)
    magnitude = np.where(length > 0, magnitude, 0.0)
    on_first = magnitude[:, None] * u  # force on pairs[:, 0], pulled towards pairs[:, 1]
    force = np.zeros_like(x)
    np.add.at(force, pairs[:, 0], on_first)
    np.add.at(force, pairs[:, 1], -on_first)
    return force


def _spring_jacobians(x, v, pairs, stiffness, rest, damping):
    """dF/dx and dF/dv of :func:`_spring_force` as CSR matrices.

    With u the unit vector from i to j, l the length, L the rest length,
    P = I - u u^T and w = v_j - v_i, the force on i is
    f = k (l - L) u + c (w . u) u, and (Baraff & Witkin 1998, section 4.5;
    Choi & Ko 2002, eq. 10 for the elastic part)

        df/dx_j = k [(1 - L/l) P + u u^T] + (c / l) [u w^T P + (w . u) P],
        df/dv_j = c u u^T,

    with df/dx_i = -df/dx_j, df/dv_i = -df/dv_j and f_j = -f. The damping term's
    position derivative (the second bracket) is included, so the Jacobian is
    exact (it is not symmetric when c > 0 and particles move relative to each
    other). A zero-length spring has no direction: its force is zero and its
    stiffness block is taken as ``k I``.
    """
    n, d = x.shape
    m = pairs.shape[0]
    u, length = _pair_geometry(x, pairs)
    relative = v[pairs[:, 1]] - v[pairs[:, 0]]
    identity = np.eye(d)[None]
    uu = u[:, :, None] * u[:, None, :]
    projector = identity - uu
    safe = np.where(length > 0, length, 1.0)
    elastic = stiffness[:, None, None] * ((1.0 - rest / safe)[:, None, None] * projector + uu)
    elastic[length == 0] = stiffness[length == 0, None, None] * np.eye(d)
    along = np.sum(relative * u, axis=1)
    w_projected = relative - along[:, None] * u  # P w (P symmetric)
    viscous = (damping / safe)[:, None, None] * (
        u[:, :, None] * w_projected[:, None, :] + along[:, None, None] * projector
    )
    viscous[length == 0] = 0.0
    block_x = elastic + viscous
    block_v = damping[:, None, None] * uu
    i, j = pairs[:, 0], pairs[:, 1]
    rows = np.concatenate([i, i, j, j])
    cols = np.concatenate([i, j, i, j])
    dfdx = _block_matrix(rows, cols, np.concatenate([-block_x, block_x, block_x, -block_x]), n, d)
    dfdv = None
    if np.any(damping > 0) and m:
        dfdv = _block_matrix(rows, cols,
                             np.concatenate([-block_v, block_v, block_v, -block_v]), n, d)
    return dfdx, dfdv


class Gravity:
    """A uniform gravitational field: force ``m g`` on each particle.

    Parameters
    ----------
    g : array_like, (d,) float64
        Acceleration, e.g. ``(0, -9.81, 0)``.

    Notes
    -----
    ``force`` returns the force on a unit mass (``g`` for every particle) and
    ``per_unit_mass`` is True, so :class:`sim.SecondOrder` multiplies it by each
    particle's mass (pinned particles get zero). Both Jacobians are zero.

    Examples
    --------
    >>> import numpy as np, sim
    >>> sim.Gravity([0, -9.81, 0]).force(np.zeros((2, 3)), np.zeros((2, 3)), 0.0)
    array([[ 0.  , -9.81,  0.  ],
           [ 0.  , -9.81,  0.  ]])
    """

    per_unit_mass = True

    def __init__(self, g: ArrayLike) -> None:
        array = as_array(g, "g", ndim=1)
        self.g = as_vector(array, "g", array.shape[0])

    def force(self, x, v, t):
        """Force on a unit mass, ``g`` for every particle ``(n, d) float64``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Gravity([0, -9.81]).force(np.zeros((1, 2)), np.zeros((1, 2)), 0.0)
        array([[ 0.  , -9.81]])
        """
        if x.shape[1] != self.g.shape[0]:
            raise ValueError(f"g has {self.g.shape[0]} components but x has {x.shape[1]}")
        return np.broadcast_to(self.g, x.shape).copy()

    def jacobians(self, x, v, t):
        """``(dF/dx, dF/dv)``: both zero, returned as ``(None, None)``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Gravity([0, -9.81]).jacobians(np.zeros((1, 2)), np.zeros((1, 2)), 0.0)
        (None, None)
        """
        return None, None

    def energy(self, x, mass):
        """Potential energy ``-sum m (g . x)`` of the free particles.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Gravity([0, -10.0, 0]).energy(np.array([[0, 2.0, 0]]), np.array([3.0]))
        60.0
        """
        free = ~np.isinf(mass)
        return -float(np.sum(mass[free] * (x[free] @ self.g)))


class Springs:
    """A network of linear springs with damping along each spring.

    Parameters
    ----------
    pairs : array_like, (m, 2) intp
        Particle indices joined by each spring.
    stiffness : float or array_like (m,)
        Spring constants k >= 0.
    rest_length : float or array_like (m,)
        Rest lengths L >= 0.
    damping : float or array_like (m,)
        Damping c >= 0 of the relative velocity along the spring.

    Notes
    -----
    The force on ``pairs[:, 0]`` is ``k (l - L) u + c ((v_j - v_i) . u) u``
    with ``u`` the unit vector towards ``pairs[:, 1]`` (Baraff & Witkin 1998);
    the other end gets the opposite force. Jacobians: see
    :func:`_spring_jacobians`. Indices are checked against ``n`` on first use.

    Examples
    --------
    >>> import numpy as np, sim
    >>> spring = sim.Springs([[0, 1]], stiffness=10.0, rest_length=1.0)
    >>> spring.force(np.array([[0.0, 0, 0], [2, 0, 0]]), np.zeros((2, 3)), 0.0)
    array([[ 10.,   0.,   0.],
           [-10.,   0.,   0.]])
    """

    def __init__(self, pairs: ArrayLike, stiffness: ArrayLike, rest_length: ArrayLike,
                 damping: ArrayLike = 0.0) -> None:
        pairs = as_array(pairs, "pairs", dtype=np.intp)
        if pairs.ndim == 1 and pairs.size == 0:
            pairs = pairs.reshape(0, 2)
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise ValueError(f"pairs must have shape (m, 2), got {pairs.shape}")
        if pairs.size and pairs.min() < 0:
            raise ValueError("pairs holds a negative index")
        if np.any(pairs[:, 0] == pairs[:, 1]):
            raise ValueError("pairs joins a particle to itself")
        m = pairs.shape[0]
        self.pairs = pairs
        self.stiffness = _per_item(stiffness, "stiffness", m)
        self.rest_length = _per_item(rest_length, "rest_length", m)
        self.damping = _per_item(damping, "damping", m)

    def _check(self, x):
        as_indices(self.pairs, "pairs", 2, x.shape[0])

    def force(self, x, v, t):
        """Spring and damping forces ``(n, d) float64`` on every particle.

        Examples
        --------
        A stretched spring pulls its ends together; damping resists the ends' separation:

        >>> import numpy as np, sim
        >>> spring = sim.Springs([[0, 1]], stiffness=10.0, rest_length=1.0, damping=1.0)
        >>> spring.force(np.array([[0.0, 0], [2, 0]]), np.array([[0.0, 0], [1, 0]]), 0.0)
        array([[ 11.,   0.],
               [-11.,   0.]])
        """
        self._check(x)
        return _spring_force(x, v, self.pairs, self.stiffness, self.rest_length, self.damping)

    def jacobians(self, x, v, t):
        """``(dF/dx, dF/dv)``, sparse ``(n d, n d)`` (``dF/dv`` None without damping).

        Examples
        --------
        >>> import numpy as np, sim
        >>> spring = sim.Springs([[0, 1]], stiffness=10.0, rest_length=1.0)
        >>> dfdx, dfdv = spring.jacobians(np.array([[0.0, 0, 0], [2, 0, 0]]),
        ...                               np.zeros((2, 3)), 0.0)
        >>> dfdx.toarray()[0, :4]  # along the spring: -k
        array([-10.,   0.,   0.,  10.])
        """
        self._check(x)
        return _spring_jacobians(x, v, self.pairs, self.stiffness, self.rest_length, self.damping)

    def energy(self, x, mass=None):
        """Elastic energy ``sum k (l - L)^2 / 2``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Springs([[0, 1]], 10.0, 1.0).energy(np.array([[0.0, 0, 0], [2, 0, 0]]))
        5.0
        """
        _, length = _pair_geometry(x, self.pairs)
        return 0.5 * float(np.sum(self.stiffness * (length - self.rest_length) ** 2))


class Drag:
    """Linear drag ``F = -c v``.

    Parameters
    ----------
    c : float
        Drag coefficient >= 0.

    Notes
    -----
    ``dF/dv = -c I``, ``dF/dx = 0``: the implicit integrators treat the drag exactly.
    It has no potential energy.

    Examples
    --------
    >>> import numpy as np, sim
    >>> sim.Drag(0.5).force(np.zeros((1, 3)), np.array([[2.0, 0, -4]]), 0.0)
    array([[-1., -0.,  2.]])
    """

    def __init__(self, c: float) -> None:
        self.c = as_nonnegative(c, "c")

    def force(self, x, v, t):
        """Drag forces ``-c v``, ``(n, d) float64``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Drag(2.0).force(np.zeros((1, 2)), np.array([[1.0, -3.0]]), 0.0)
        array([[-2.,  6.]])
        """
        return -self.c * v

    def jacobians(self, x, v, t):
        """``(None, -c I)``: no position dependence, ``dF/dv`` sparse ``(n d, n d)``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.Drag(0.5).jacobians(np.zeros((1, 3)), np.zeros((1, 3)), 0.0)[1].diagonal()
        array([-0.5, -0.5, -0.5])
        """
        size = x.size
        return None, sparse.identity(size, format="csr") * (-self.c)


class Repulsion:
    """A penalty field pushing particles out of a shape's thickness layer.

    Parameters
    ----------
    shape : geom.Shape
    stiffness : float
        k > 0: force per unit penetration of the layer.
    thickness : float
        Layer thickness h > 0 outside the surface where the force acts.
    damping : float, optional
        c >= 0: damping of the normal velocity while approaching.
    curvature : bool, optional, keyword-only
        Include the curvature terms (with the shape's Hessian) in ``dF/dx``
        (default True, the exact Jacobian); False keeps ``-k n n^T`` only (see Notes).

    Notes
    -----
    With signed distance s and outward normal n at a particle (d = 3):
    ``F = k (h - s) n - c min(v . n, 0) n`` where ``s < h`` and zero elsewhere,
    so the force grows linearly as the particle sinks below the layer (and keeps
    growing inside the shape); the damping only acts while the particle moves
    towards the surface (``v . n < 0``), so it never holds a particle back as it
    leaves. Jacobians: with H the Hessian of the signed distance (``dn/dx``,
    :meth:`geom.Shape.signed_distance_hessian`),

    ``dF/dx = -k n n^T + k (h - s) H - c [n (H v)^T + (v . n) H]`` (the last term
    only while approaching) and ``dF/dv = -c n n^T`` on the approaching particles
    in the layer. For shapes without a Hessian (``has_distance_hessian`` False:
    implicit functions and their CSG, heightfields) the terms with H are
    dropped (the documented approximation ``dF/dx ~ -k n n^T``): exact for
    planes and small while the penetration is small against the radius of
    curvature, but Newton's method then converges only linearly near curved
    surfaces. Across the kinks of the distance (medial surfaces, region
    boundaries of edges and corners) neither is a derivative.

    Around convex features the curvature term is positive semidefinite, with
    eigenvalues up to ``k (h - s) / d`` (``d`` the distance to the feature: the
    radius of a sphere, a mesh edge's or corner's distance, unbounded as ``d ->
    0``), so the one-solve ``simplified_backward_euler`` matrix ``M - dt^2 dF/dx``
    loses definiteness where ``dt^2 k h / d`` nears the mass: measured on a
    meshed cube (k = 1e4, h = 0.05, dt = 0.01, particles sliding over its edges)
    the largest speed after 50 steps was 43.8 with the exact Jacobian against
    8.3 without the curvature term (backward Euler, Newton: 7.3 and 7.0). Use
    ``curvature=False`` with the one-solve method near sharp convex edges, or
    ``backward_euler``, whose Newton iteration converges to the implicit
    solution (quadratically with the exact Jacobian).

    Examples
    --------
    >>> import numpy as np, geom, sim
    >>> floor = sim.Repulsion(geom.Plane([0, 0, 0], [0, 1, 0]), stiffness=100.0, thickness=0.1)
    >>> floor.force(np.array([[0, 0.05, 0], [0, 1, 0]]), np.zeros((2, 3)), 0.0)
    array([[0., 5., 0.],
           [0., 0., 0.]])
    """

    def __init__(self, shape: Shape, stiffness: float, thickness: float, damping: float = 0.0,
                 *, curvature: bool = True) -> None:
        if not isinstance(shape, Shape):
            raise ValueError(f"shape must be a geom.Shape, got {shape!r}")
        if not isinstance(curvature, (bool, np.bool_)):
            raise ValueError(f"curvature must be True or False, got {curvature!r}")
        self.shape = shape
        self.stiffness = as_positive(stiffness, "stiffness")
        self.thickness = as_positive(thickness, "thickness")
        self.damping = as_nonnegative(damping, "damping")
        self.curvature = bool(curvature)

    def _layer(self, x, v):
        if x.shape[1] != 3:
            raise ValueError(f"Repulsion needs 3-D positions, got x of shape {x.shape}")
        distance = self.shape.signed_distance(x)
        active = distance < self.thickness
        normal = np.zeros_like(x)
        if np.any(active):
            normal[active] = self.shape.normal(x[active])
        approach = np.minimum(np.sum(v * normal, axis=1), 0.0)
        return distance, active, normal, approach

    def force(self, x, v, t):
        """Penalty forces ``(n, 3) float64``: zero outside the layer (see the Examples above).

        Examples
        --------
        >>> import numpy as np, geom, sim
        >>> ball = sim.Repulsion(geom.Sphere([0, 0, 0], 1.0), stiffness=10.0, thickness=0.5)
        >>> ball.force(np.array([[0, 0, 1.25], [0, 0, 3.0]]), np.zeros((2, 3)), 0.0)
        array([[0. , 0. , 2.5],
               [0. , 0. , 0. ]])
        """
        distance, active, normal, approach = self._layer(x, v)
        magnitude = np.where(active, self.stiffness * (self.thickness - distance), 0.0)
        magnitude = magnitude - self.damping * approach
        return magnitude[:, None] * normal

    def jacobians(self, x, v, t):
        """``(dF/dx, dF/dv)``, sparse ``(3 n, 3 n)`` (``dF/dv`` None without damping).

        Examples
        --------
        >>> import numpy as np, geom, sim
        >>> floor = sim.Repulsion(geom.Plane([0, 0, 0], [0, 1, 0]), 100.0, 0.1)
        >>> dfdx, dfdv = floor.jacobians(np.array([[0, 0.05, 0]]), np.zeros((1, 3)), 0.0)
        >>> float(dfdx.toarray()[1, 1]), dfdv is None  # -k along the normal; a flat plane
        (-100.0, True)
        """
        n = x.shape[0]
        distance, active, normal, approach = self._layer(x, v)
        nn = normal[:, :, None] * normal[:, None, :]
        approaching = (approach < 0)[:, None, None]
        blocks = -self.stiffness * nn
        if self.curvature and self.shape.has_distance_hessian and active.any():
            hessian = self.shape.signed_distance_hessian(x[active])
            # d/dx of k (h - s) n and of -c (v . n) n: the normal turns by H dx
            curvature = (self.stiffness * (self.thickness - distance[active]))[:, None, None] \
                * hessian
            if self.damping > 0:
                along = np.sum(v[active] * normal[active], axis=1)
                turned = np.einsum("nij,nj->ni", hessian, v[active])
                viscous = normal[active][:, :, None] * turned[:, None, :] \
                    + along[:, None, None] * hessian
                curvature -= np.where(approaching[active], self.damping * viscous, 0.0)
            blocks[active] += curvature
        index = np.arange(n)
        dfdx = _block_matrix(index, index, blocks, n, 3)
        dfdv = None
        if self.damping > 0:
            dfdv = _block_matrix(index, index, np.where(approaching, -self.damping * nn, 0.0),
                                 n, 3)
        return dfdx, dfdv

    def energy(self, x, mass=None):
        """Penalty energy ``sum k (h - s)^2 / 2`` over the layer.

        Examples
        --------
        >>> import numpy as np, geom, sim
        >>> floor = sim.Repulsion(geom.Plane([0, 0, 0], [0, 1, 0]), 100.0, 0.1)
        >>> round(floor.energy(np.array([[0, 0.05, 0]])), 12)
        0.125
        """
        distance = self.shape.signed_distance(x)
        depth = np.maximum(self.thickness - distance, 0.0)
        return 0.5 * self.stiffness * float(np.sum(depth * depth))


def neighbour_pairs(points, radius):
    """Index pairs ``(m, 2) intp`` (i < j, rows sorted) of points at distance <= ``radius``.

    Parameters
    ----------
    points : (n, d) float64
    radius : float

    Notes
    -----
    3-D points use ``geom.KDTree.query_pairs``; other dimensions scipy's cKDTree.
    """
    if points.shape[1] == 3:
        from geom import KDTree

        pairs = KDTree(points).query_pairs(radius)
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
        pairs = np.sort(pairs, axis=1)
        if pairs.shape[0]:
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return np.asarray(pairs, dtype=np.intp).reshape(-1, 2)


class ParticleContacts:
    """Penalty contacts between particles of the same radius.

    Parameters
    ----------
    radius : float
        Particle radius r > 0: two particles touch when closer than 2r.
    stiffness : float
        k > 0.

    Notes
    -----
    Each touching pair (found with :func:`neighbour_pairs`, i.e.
    ``geom.KDTree.query_pairs(2r)``) acts as a compressed spring of rest length
    2r: force ``k (2r - l)`` pushing the two apart, with the spring Jacobian of
    :class:`Springs`. The pair set is recomputed at every call, so the force is
    piecewise smooth; the Jacobian ignores pairs about to touch.

    Examples
    --------
    >>> import numpy as np, sim
    >>> contacts = sim.ParticleContacts(radius=0.5, stiffness=100.0)
    >>> x = np.array([[0.0, 0, 0], [0.8, 0, 0], [5, 0, 0]])  # the first two overlap by 0.2
    >>> contacts.force(x, np.zeros((3, 3)), 0.0)
    array([[-20.,   0.,   0.],
           [ 20.,   0.,   0.],
           [  0.,   0.,   0.]])
    >>> round(contacts.energy(x), 12)
    2.0
    """

    def __init__(self, radius: float, stiffness: float) -> None:
        self.radius = as_positive(radius, "radius")
        self.stiffness = as_positive(stiffness, "stiffness")

    def _springs(self, x):
        pairs = neighbour_pairs(x, 2.0 * self.radius)
        _, length = _pair_geometry(x, pairs)
        pairs = pairs[length < 2.0 * self.radius]
        m = pairs.shape[0]
        return pairs, np.full(m, self.stiffness), np.full(m, 2.0 * self.radius), np.zeros(m)

    def force(self, x, v, t):
        """Contact forces ``(n, d) float64`` (see the Examples above).

        Examples
        --------
        >>> import numpy as np, sim
        >>> x = np.array([[0.0, 0, 0], [0, 0.5, 0]])  # overlapping by 0.5
        >>> sim.ParticleContacts(radius=0.5, stiffness=10.0).force(x, np.zeros((2, 3)), 0.0)
        array([[ 0., -5.,  0.],
               [ 0.,  5.,  0.]])
        """
        return _spring_force(x, v, *self._springs(x))

    def jacobians(self, x, v, t):
        """``(dF/dx, dF/dv)`` of the touching pairs' springs, sparse ``(n d, n d)``.

        Examples
        --------
        >>> import numpy as np, sim
        >>> x = np.array([[0.0, 0, 0], [0.8, 0, 0]])
        >>> dfdx, _ = sim.ParticleContacts(0.5, 100.0).jacobians(x, np.zeros((2, 3)), 0.0)
        >>> dfdx.shape
        (6, 6)
        """
        return _spring_jacobians(x, v, *self._springs(x))

    def energy(self, x, mass=None):
        """Penalty energy ``sum k (2r - l)^2 / 2`` of the touching pairs (see above).

        Examples
        --------
        >>> import numpy as np, sim
        >>> x = np.array([[0.0, 0, 0], [0, 0.5, 0]])
        >>> sim.ParticleContacts(radius=0.5, stiffness=10.0).energy(x)
        1.25
        """
        pairs, k, rest, _ = self._springs(x)
        _, length = _pair_geometry(x, pairs)
        return 0.5 * float(np.sum(k * (length - rest) ** 2))
