"""Particle state and the two kinds of system the stepper integrates.

- :class:`State` holds positions ``x (n, d)``, velocities ``v (n, d)``, masses
  ``(n,)`` (``np.inf`` pins a particle) and the time ``t``.
- :class:`FirstOrder` is dx/dt = velocity(x, t): the state's velocities are
  only reported (the displacement of the last step divided by dt).
- :class:`SecondOrder` is dx/dt = v, dv/dt = F(x, v, t) / m with F the sum of
  its forces (see :mod:`sim.forces`).
"""

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sparse
from numpy.typing import ArrayLike

from geom.validation import as_array, as_finite_scalar

__all__ = ["State", "FirstOrder", "SecondOrder"]


def _as_mass(mass, n):
    """Masses as an ``(n,)`` float64 array; ``inf`` allowed (a pinned particle)."""
    scalar = np.ndim(mass) == 0
    array = as_array(mass, "mass", finite=False)
    if scalar:
        array = np.full(n, float(array.reshape(-1)[0]))
    elif array.shape != (n,):
        raise ValueError(f"mass must be a scalar or have shape ({n},), got shape {array.shape}")
    if np.any(np.isnan(array)) or np.any(array <= 0):
        raise ValueError("mass must be positive (np.inf pins a particle), got NaN or a value <= 0")
    return np.ascontiguousarray(array)


def _frozen(array):
    """``array`` made read-only (NumPy raises ``ValueError`` on any write into it)."""
    array.flags.writeable = False
    return array


class State:
    """Positions, velocities, masses and time of ``n`` particles in ``d`` dimensions.

    Parameters
    ----------
    x : array_like, (n, d) float64
        Positions (finite).
    v : array_like, (n, d) float64, optional
        Velocities (finite); zeros when omitted.
    mass : float or array_like (n,) float64
        Positive masses; ``np.inf`` pins a particle (it never moves and its
        velocity is reported as zero after a step).
    t : float
        Time.

    Attributes
    ----------
    x, v : (n, d) float64
        Read-only (``flags.writeable`` is False): the state's own copies.
    mass : (n,) float64
        Read-only.
    t : float
    iterations : int
        Newton iterations taken by the ``backward_euler`` step that produced
        this state; 0 otherwise.
    residuals : (iterations,) float64
        Max-norm of the Newton residual after each iteration (velocity units
        for second-order systems, position units for first-order ones); empty
        unless produced by ``backward_euler``.

    Notes
    -----
    :func:`sim.step` never mutates a state; it returns a new one. A state
    is immutable: the constructor copies ``x``, ``v`` and ``mass`` (later
    changes to the caller's arrays do not reach it) and every state's arrays
    are read-only, so writing into them raises NumPy's ``ValueError``. A state
    made by ``step`` remembers which colliders it was checked against, so the
    next step can skip the "starts inside" test; the read-only arrays keep that
    record true. To move particles by hand, make a new ``State`` (e.g.
    ``State(state.x + offset, state.v, state.mass, state.t)``).

    Examples
    --------
    >>> import numpy as np, sim
    >>> state = sim.State(np.zeros((2, 3)), v=[[1, 0, 0], [0, 1, 0]], mass=[1.0, np.inf])
    >>> state.x.shape, state.x.flags.writeable
    ((2, 3), False)
    """

    def __init__(self, x: ArrayLike, v: ArrayLike | None = None, mass: ArrayLike = 1.0,
                 t: float = 0.0) -> None:
        x = as_array(x, "x", ndim=2)
        if v is None:
            v = np.zeros_like(x)
        else:
            v = as_array(v, "v", ndim=2)
            if v.shape != x.shape:
                raise ValueError(f"v must have the shape of x {x.shape}, got {v.shape}")
        # as_array returns the caller's own array when it is already float64 and
        # contiguous: copy, so that the caller cannot change the state later
        self.x = _frozen(np.array(x, copy=True))
        self.v = _frozen(np.array(v, copy=True))
        self.mass = _frozen(np.array(_as_mass(mass, x.shape[0]), copy=True))
        self.t = as_finite_scalar(t, "t")
        self.iterations = 0
        self.residuals = np.zeros(0)
        self._clear_of = ()

    @classmethod
    def _make(cls, x, v, mass, t, iterations=0, residuals=None, clear_of=()):
        """A state from already validated arrays that nothing else holds (used by the
        stepper); they are made read-only."""
        state = cls.__new__(cls)
        state.x = _frozen(x)
        state.v = _frozen(v)
        state.mass = _frozen(mass)
        state.t = float(t)
        state.iterations = int(iterations)
        state.residuals = np.zeros(0) if residuals is None else np.asarray(residuals, float)
        state._clear_of = tuple(clear_of)
        return state

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.x.shape[0]

    @property
    def dim(self) -> int:
        """Number of space dimensions ``d``."""
        return self.x.shape[1]

    @property
    def pinned(self) -> np.ndarray:
        """``(n,) bool``: particles with infinite mass."""
        return np.isinf(self.mass)

    @property
    def inverse_mass(self) -> np.ndarray:
        """``(n,) float64``: 1/mass, 0 for pinned particles."""
        return np.where(self.pinned, 0.0, 1.0 / self.mass)

    def kinetic_energy(self) -> float:
        """Total kinetic energy of the free particles, a float.

        Examples
        --------
        >>> import sim
        >>> state = sim.State([[0, 0, 0], [1, 0, 0]], v=[[3, 4, 0], [1, 0, 0]], mass=[2, 1])
        >>> state.kinetic_energy()
        25.5
        """
        free = ~self.pinned
        return 0.5 * float(np.sum(self.mass[free] * np.sum(self.v[free] ** 2, axis=1)))

    def copy(self) -> "State":
        """A copy with its own (read-only) arrays.

        Examples
        --------
        >>> import sim
        >>> state = sim.State([[0.0, 1.0, 2.0]])
        >>> twin = state.copy()
        >>> bool((twin.x == state.x).all()), twin.x is state.x, twin.x.flags.writeable
        (True, False, False)
        """
        return State._make(
            self.x.copy(), self.v.copy(), self.mass.copy(), self.t, self.iterations,
            self.residuals.copy(), self._clear_of,
        )

    def __repr__(self):
        return f"State(n={self.n}, d={self.dim}, t={self.t:g})"


def particle_list(rows, limit=10):
    """``"[3, 7, 12]"`` (at most ``limit`` indices, then ``", ... (n in all)"``)."""
    rows = np.asarray(rows).tolist()
    shown = ", ".join(str(r) for r in rows[:limit])
    if len(rows) > limit:
        shown += f", ... ({len(rows)} in all)"
    return f"[{shown}]"


def nonfinite_particles(array):
    """Indices ``(k,) intp`` of the rows of ``array (n, d)`` holding NaN or inf."""
    with np.errstate(over="ignore", invalid="ignore"):
        # fast path (one pass, no boolean arrays): a sum is finite only if every term is
        if np.isfinite(np.sum(array)):
            return np.zeros(0, dtype=np.intp)
    return np.flatnonzero(~np.all(np.isfinite(array.reshape(array.shape[0], -1)), axis=1))


def _check_output(value, shape, what):
    """A user function's output as float64 of the expected shape, else ValueError.

    Non-finite values are rejected here, where they appear, so that the error
    names the function that made them (``what``) and the particles.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} returned something that is not a float array: {error}") \
            from None
    if array.shape != shape:
        raise ValueError(f"{what} returned shape {array.shape}, expected {shape}")
    bad = nonfinite_particles(array) if array.size else ()
    if len(bad):
        raise ValueError(f"{what} returned non-finite values (NaN or inf) for particles "
                         f"{particle_list(bad)}")
    return array


def as_jacobian(value, n, d, name="jacobian"):
    """A Jacobian as an ``(n*d, n*d)`` scipy.sparse CSR matrix.

    Parameters
    ----------
    value : (n, d, d) array (per-particle blocks), (n*d, n*d) array or scipy.sparse matrix
    n, d : int
    name : str
        Used in error messages.
    """
    size = n * d
    if sparse.issparse(value):
        if value.shape != (size, size):
            raise ValueError(f"{name} returned a sparse matrix of shape {value.shape}, "
                             f"expected ({size}, {size})")
        matrix = sparse.csr_matrix(value, dtype=np.float64)
    else:
        array = np.asarray(value, dtype=np.float64)
        if array.shape == (n, d, d):
            blocks = np.ascontiguousarray(array)
            matrix = sparse.bsr_matrix(
                (blocks, np.arange(n), np.arange(n + 1)), shape=(size, size)
            ).tocsr()
        elif array.shape == (size, size):
            matrix = sparse.csr_matrix(array)
        else:
            raise ValueError(f"{name} returned shape {array.shape}, expected ({n}, {d}, {d}) "
                             f"blocks or an ({size}, {size}) matrix")
    finite = np.isfinite(matrix.data)
    if not finite.all():
        rows = np.repeat(np.arange(size), np.diff(matrix.indptr))[~finite]
        raise ValueError(f"{name} returned non-finite entries (NaN or inf) in the rows of "
                         f"particles {particle_list(np.unique(rows // d))}")
    return matrix


class FirstOrder:
    """The first-order system dx/dt = velocity(x, t).

    Parameters
    ----------
    velocity : callable
        ``velocity(x, t) -> (n, d)`` float64 for positions ``x (n, d)``.
    jacobian : callable, optional
        ``jacobian(x, t)`` giving dv/dx either as per-particle blocks
        ``(n, d, d)`` (block ``[i, a, b]`` = d v_ia / d x_ib; each particle's
        velocity depends on its own position only) or as an ``(n*d, n*d)``
        dense or scipy.sparse matrix (row/column ``i*d + a``).

    Notes
    -----
    With ``jacobian=None`` the implicit methods use central finite differences
    of ``velocity`` that assume the field acts on each particle independently
    (particle i's velocity depends on x_i only): each of the ``2d`` extra
    calls displaces every particle at once along one axis by
    ``h = eps**(1/3) * max(1, |x_ia|)``. The error is O(h^2) for smooth fields
    (exact to rounding for linear ones). Fields that couple particles need an
    explicit ``jacobian``.

    Examples
    --------
    >>> import numpy as np, sim
    >>> decay = sim.FirstOrder(lambda x, t: -x)
    >>> sim.step(decay, sim.State(np.array([[1.0, 2.0]])), 0.5, method="backward_euler").x
    array([[0.66666667, 1.33333333]])
    """

    order = 1

    def __init__(self, velocity: Callable[[np.ndarray, float], ArrayLike],
                 jacobian: Callable[[np.ndarray, float], Any] | None = None) -> None:
        if not callable(velocity):
            raise ValueError(f"velocity must be callable, got {velocity!r}")
        if jacobian is not None and not callable(jacobian):
            raise ValueError(f"jacobian must be callable or None, got {jacobian!r}")
        self.velocity = velocity
        self.jacobian = jacobian

    def evaluate(self, x, t):
        """The velocity field at ``x (n, d)``, checked: ``(n, d)`` float64.

        Examples
        --------
        >>> import numpy as np, sim
        >>> sim.FirstOrder(lambda x, t: -x).evaluate(np.array([[1.0, 2.0]]), 0.0)
        array([[-1., -2.]])
        """
        return _check_output(self.velocity(x, t), x.shape, f"velocity (at t={t:g})")

    def velocity_jacobian(self, x, t):
        """dv/dx at ``x`` as an ``(n*d, n*d)`` CSR matrix (analytic or finite differences).

        Examples
        --------
        Without an analytic Jacobian, central differences (exact to rounding for a linear field):

        >>> import numpy as np, sim
        >>> spin = sim.FirstOrder(lambda x, t: np.stack([-x[:, 1], x[:, 0]], axis=1))
        >>> np.round(spin.velocity_jacobian(np.array([[1.0, 2.0]]), 0.0).toarray(), 9)
        array([[ 0., -1.],
               [ 1.,  0.]])
        """
        n, d = x.shape
        if self.jacobian is not None:
            return as_jacobian(self.jacobian(x, t), n, d)
        # Central differences, all particles displaced along one axis at once.
        h = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
        blocks = np.empty((n, d, d))
        for axis in range(d):  # d (not n) iterations
            plus = x.copy()
            minus = x.copy()
            plus[:, axis] += h[:, axis]
            minus[:, axis] -= h[:, axis]
            step = plus[:, axis] - minus[:, axis]  # the representable difference
            blocks[:, :, axis] = (self.evaluate(plus, t) - self.evaluate(minus, t)) / step[:, None]
        return as_jacobian(blocks, n, d)


class SecondOrder:
    """The second-order system dx/dt = v, dv/dt = F(x, v, t) / m.

    Parameters
    ----------
    forces : sequence of forces (or one force)
        Objects with ``force(x, v, t) -> (n, d)`` and
        ``jacobians(x, v, t) -> (dF/dx, dF/dv)`` (each an ``(n*d, n*d)``
        scipy.sparse matrix or None where zero), e.g. :class:`sim.Gravity`,
        :class:`sim.Springs`. A force with the attribute ``per_unit_mass = True``
        (gravity) returns the force on a unit mass; the system multiplies it by
        each particle's mass.

    Examples
    --------
    >>> import numpy as np, sim
    >>> falling = sim.SecondOrder([sim.Gravity([0, -10, 0])])
    >>> state = sim.step(falling, sim.State(np.array([[0.0, 1.0, 0.0]])), 0.1)
    >>> state.x, state.v, state.t
    (array([[0. , 0.9, 0. ]]), array([[ 0., -1.,  0.]]), 0.1)
    """

    order = 2

    def __init__(self, forces: Sequence[Any]) -> None:
        if hasattr(forces, "force") and hasattr(forces, "jacobians"):
            forces = (forces,)
        try:
            forces = tuple(forces)
        except TypeError:
            raise ValueError(f"forces must be a sequence of forces, got {forces!r}") from None
        for f in forces:
            methods = (getattr(f, "force", None), getattr(f, "jacobians", None))
            if not all(callable(method) for method in methods):
                raise ValueError(f"forces must have force() and jacobians() methods, got {f!r}")
        self.forces = forces

    def _split(self, x, v, t):
        """Sums of the per-unit-mass fields and of the other forces, ``(n, d)`` or None."""
        fields = forces = None
        for f in self.forces:
            value = _check_output(f.force(x, v, t), x.shape,
                                  f"force {type(f).__name__} (at t={t:g})")
            if getattr(f, "per_unit_mass", False):
                fields = value if fields is None else fields + value
            else:
                forces = value if forces is None else forces + value
        return fields, forces

    def force(self, x, v, t, mass):
        """Total force ``(n, d)`` on particles of ``mass (n,)``; pinned ones get zero.

        Examples
        --------
        >>> import numpy as np, sim
        >>> system = sim.SecondOrder([sim.Gravity([0, -10.0])])
        >>> system.force(np.zeros((2, 2)), np.zeros((2, 2)), 0.0, np.array([2.0, np.inf]))
        array([[  0., -20.],
               [  0.,   0.]])
        """
        fields, forces = self._split(x, v, t)
        total = np.zeros_like(x) if forces is None else np.array(forces, dtype=np.float64)
        if fields is not None:
            total += fields * np.where(np.isinf(mass), 0.0, mass)[:, None]
        if forces is not None and np.isinf(mass).any():
            total[np.isinf(mass)] = 0.0
        return total

    def acceleration(self, x, v, t, mass):
        """``F / m`` ``(n, d)``; per-unit-mass fields are added as they are (no m g / m
        rounding); pinned particles get zero.

        Examples
        --------
        >>> import numpy as np, sim
        >>> system = sim.SecondOrder([sim.Gravity([0, -10.0]), sim.Drag(1.0)])
        >>> system.acceleration(np.zeros((1, 2)), np.array([[2.0, 0]]), 0.0, np.array([4.0]))
        array([[ -0.5, -10. ]])
        """
        fields, forces = self._split(x, v, t)
        pinned = np.isinf(mass)
        if forces is None:
            total = np.zeros_like(x) if fields is None else np.array(fields, dtype=np.float64)
        else:
            total = forces / mass[:, None]  # 0 for pinned (inf mass)
            if fields is not None:
                total += fields
        if pinned.any():
            total[pinned] = 0.0
        return total

    def jacobians(self, x, v, t):
        """Summed ``(dF/dx, dF/dv)``: CSR ``(n*d, n*d)`` matrices or None where zero.

        Examples
        --------
        >>> import numpy as np, sim
        >>> dfdx, dfdv = sim.SecondOrder([sim.Drag(0.5)]).jacobians(np.zeros((1, 2)),
        ...                                                        np.zeros((1, 2)), 0.0)
        >>> dfdx, dfdv.toarray()
        (None, array([[-0.5,  0. ],
               [ 0. , -0.5]]))
        """
        n, d = x.shape
        stiffness = damping = None
        for f in self.forces:
            if getattr(f, "per_unit_mass", False):
                continue  # a uniform field per unit mass: zero Jacobians
            dfdx, dfdv = f.jacobians(x, v, t)
            if dfdx is not None:
                dfdx = as_jacobian(dfdx, n, d, f"{type(f).__name__}.jacobians (dF/dx)")
                stiffness = dfdx if stiffness is None else stiffness + dfdx
            if dfdv is not None:
                dfdv = as_jacobian(dfdv, n, d, f"{type(f).__name__}.jacobians (dF/dv)")
                damping = dfdv if damping is None else damping + dfdv
        return stiffness, damping

    def potential_energy(self, x, mass):
        """Sum of the forces' ``energy(x, mass)`` where they define one (a float).

        Examples
        --------
        >>> import numpy as np, sim
        >>> system = sim.SecondOrder([sim.Gravity([0, -10.0]), sim.Springs([[0, 1]], 4.0, 1.0)])
        >>> system.potential_energy(np.array([[0, 1.0], [0, 3.0]]), np.array([1.0, 1.0]))
        42.0
        """
        total = 0.0
        for f in self.forces:
            energy = getattr(f, "energy", None)
            if energy is not None:
                total += float(energy(x, mass))
        return total
