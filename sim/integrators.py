"""``sim.step``: one time step of a first- or second-order system.

Methods
-------
forward_euler
    x1 = x0 + dt v(x0) (first order); x1 = x0 + dt v0, v1 = v0 + dt a(x0, v0)
    (second order).
symplectic_euler
    Second order only: v1 = v0 + dt a(x0, v0), then x1 = x0 + dt v1.
backward_euler
    The implicit equations solved by Newton's method with the analytic
    Jacobians: x1 = x0 + dt v(x1, t1), or v1 = v0 + dt a(x0 + dt v1, v1, t1).
simplified_backward_euler
    Exactly the first Newton iteration of ``backward_euler``: one sparse solve,
    (I - dt dv/dx) dx = dt v(x0) for first order and Baraff & Witkin 1998
    (eq. 6): (M - dt dF/dv - dt^2 dF/dx) dv = dt (F0 + dt dF/dx v0) for second
    order, with F and its Jacobians evaluated at (x0, v0).
"""

import warnings

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import MatrixRankWarning, spsolve

from geom.validation import as_positive

from .collide import Collider, resolve_collisions
from .moving import pose_at, resolve_all
from .state import FirstOrder, SecondOrder, State, nonfinite_particles, particle_list

__all__ = ["step", "METHODS"]

METHODS = ("forward_euler", "symplectic_euler", "backward_euler", "simplified_backward_euler")


def _solve(matrix, rhs, free):
    """Solve ``matrix @ y = rhs`` on the free degrees of freedom; pinned ones get 0.

    matrix : (N, N) scipy.sparse; rhs : (N,) float64; free : (N,) bool.
    A diagonal system is divided; otherwise a sparse LU solve (SuperLU through
    scipy.sparse.linalg.spsolve).
    """
    result = np.zeros_like(rhs)
    index = np.flatnonzero(free)
    if index.size == 0:
        return result
    matrix = sparse.csr_matrix(matrix)
    if index.size != rhs.size:
        matrix = matrix[index][:, index]
    b = rhs[index]
    if not (np.isfinite(matrix.data).all() and np.isfinite(b).all()):
        result[index] = np.nan  # an overflowed system (e.g. dt**2 = inf): step reports it
        return result
    rows = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))
    if np.all(matrix.indices == rows):  # diagonal
        with np.errstate(divide="ignore", invalid="ignore"):
            y = b / matrix.diagonal()  # a zero pivot (singular) gives inf/NaN: step reports it
    else:
        with warnings.catch_warnings():
            # a singular matrix gives NaN, which step reports with the particles
            warnings.simplefilter("ignore", MatrixRankWarning)
            y = spsolve(sparse.csc_matrix(matrix), b)
    result[index] = y
    return result


def _first_order(system, state, dt, method, tolerance, max_iterations):
    x0, t1 = state.x, state.t + dt
    free = ~state.pinned
    iterations, residuals = 0, []
    if method == "forward_euler":
        x1 = x0 + dt * system.evaluate(x0, state.t) * free[:, None]
        return x1, iterations, residuals
    # Newton on g(x1) = x1 - x0 - dt v(x1, t1) = 0 starting from x1 = x0; the
    # first iteration is the seed's (I - dt dv/dx) dx = dt v(x0).
    dofs = np.repeat(free, state.dim)
    identity = sparse.identity(x0.size, format="csr")
    scale = 1.0 + float(np.max(np.abs(x0), initial=0.0))
    x1 = x0.copy()
    residual = -dt * system.evaluate(x1, t1).ravel()
    for _ in range(max_iterations):
        matrix = identity - dt * system.velocity_jacobian(x1, t1)
        x1 = x1 + _solve(matrix, -residual, dofs).reshape(x0.shape)
        if method == "simplified_backward_euler" or not np.isfinite(x1).all():
            return x1, 0, []  # an overflowed iterate is reported by step
        residual = (x1 - x0 - dt * system.evaluate(x1, t1)).ravel()
        residuals.append(float(np.max(np.abs(residual[dofs]), initial=0.0)))
        if residuals[-1] <= tolerance * scale:
            break
    return x1, len(residuals), residuals


def _second_order(system, state, dt, method, tolerance, max_iterations):
    x0, v0, mass, t0 = state.x, state.v, state.mass, state.t
    free = ~state.pinned
    if not free.all():
        v0 = v0 * free[:, None]
    if method in ("forward_euler", "symplectic_euler"):
        v1 = v0 + dt * system.acceleration(x0, v0, t0, mass)
        x1 = x0 + dt * (v0 if method == "forward_euler" else v1)
        return x1, v1, 0, []
    t1 = t0 + dt
    dofs = np.repeat(free, state.dim)
    masses = sparse.diags(np.repeat(np.where(free, mass, 1.0), state.dim))
    # Iteration 1: Baraff & Witkin 1998, eq. (6), linearised at (x0, v0).
    force = system.force(x0, v0, t1, mass)
    stiffness, damping = system.jacobians(x0, v0, t1)
    matrix = masses.copy()
    rhs = dt * force.ravel()
    if damping is not None:
        matrix = matrix - dt * damping
    if stiffness is not None:
        matrix = matrix - dt * dt * stiffness
        rhs = rhs + dt * dt * (stiffness @ v0.ravel())
    v1 = v0 + _solve(matrix, rhs, dofs).reshape(v0.shape)
    x1 = x0 + dt * v1
    if method == "simplified_backward_euler" or not (np.isfinite(x1).all()
                                                     and np.isfinite(v1).all()):
        return x1, v1, 0, []  # an overflowed iterate is reported by step
    # Newton on r(v1) = M (v1 - v0) - dt F(x0 + dt v1, v1, t1), Jacobian
    # M - dt dF/dv - dt^2 dF/dx at the current iterate.
    iterations, residuals = 1, []
    scale = 1.0 + float(np.max(np.abs(v0), initial=0.0))
    while True:
        residual = (v1 - v0) - dt * system.acceleration(x1, v1, t1, mass)  # velocity units
        norm = float(np.max(np.abs(residual[free]), initial=0.0))
        residuals.append(norm)
        if norm <= tolerance * max(scale, float(np.max(np.abs(v1), initial=0.0))):
            break
        if iterations >= max_iterations:
            break
        stiffness, damping = system.jacobians(x1, v1, t1)
        matrix = masses.copy()
        if damping is not None:
            matrix = matrix - dt * damping
        if stiffness is not None:
            matrix = matrix - dt * dt * stiffness
        rhs = -(residual * np.where(free, mass, 0.0)[:, None]).ravel()
        v1 = v1 + _solve(matrix, rhs, dofs).reshape(v0.shape)
        x1 = x0 + dt * v1
        iterations += 1
        if not (np.isfinite(x1).all() and np.isfinite(v1).all()):
            break  # overflowed: reported by step (forces are not evaluated at inf)
    return x1, v1, iterations, residuals


def _contributions(system, state, dt):
    """``"Gravity 9.8e+300, Springs 3.1"``: for each force (or the velocity field) the
    largest ``|dt * a|`` it adds at the start of the step (a = F/m; velocity units for
    second-order systems, position units for first-order ones)."""
    x, v, t = state.x, state.v, state.t
    free = ~state.pinned
    with np.errstate(over="ignore", invalid="ignore"):
        if isinstance(system, FirstOrder):
            terms = [("velocity", dt * system.evaluate(x, t))]
        else:
            terms = []
            for f in system.forces:
                one = SecondOrder([f]).acceleration(x, v, t, state.mass)
                terms.append((type(f).__name__, dt * one))
        return ", ".join(f"{name} {float(np.max(np.abs(term[free]), initial=0.0)):.3g}"
                         for name, term in terms)


def _check_finite(system, state, dt, x1, v1, stage):
    """Raise ``ValueError`` when ``x1`` or ``v1 (n, d)`` hold NaN or inf.

    Forces, velocity fields and Jacobians are checked as they are evaluated (their
    errors name them); what is left here is a step whose terms are finite but whose
    sums or products are not: an overflowing ``dt``, or a diverging Newton iteration.
    The message names the particles and each force's share of the step.
    """
    bad = np.union1d(nonfinite_particles(x1), nonfinite_particles(v1)) if x1.size else ()
    if len(bad) == 0:
        return
    raise ValueError(
        f"sim.step {stage} non-finite positions or velocities for particles "
        f"{particle_list(bad)} (dt={dt:g}, t={state.t:g}); every force and velocity value "
        f"was finite, so the step overflowed (dt is too large for these values), Newton "
        f"diverged, or its linear system was singular. Largest |dt * F/m| per force at "
        f"the start of the step: "
        f"{_contributions(system, state, dt)}. The input state is unchanged."
    )


def step(system, state, dt, method="symplectic_euler", colliders=(), *, tolerance=1e-12,  # noqa: PLR0912
         max_iterations=25):
    """Advance ``state`` by one time step; the input is never mutated.

    Parameters
    ----------
    system : sim.FirstOrder or sim.SecondOrder
    state : sim.State
        Positions ``x (n, d)``, velocities ``v (n, d)``, masses ``(n,)``.
    dt : float
        Time step > 0.
    method : str
        ``"forward_euler"``, ``"symplectic_euler"`` (second order only),
        ``"backward_euler"`` or ``"simplified_backward_euler"``.
    colliders : sequence of sim.Collider
        Shapes the particles must stay out of (d = 3); see :mod:`sim.collide`.
    tolerance : float, keyword-only
        Newton stops when the residual's max-norm is at most
        ``tolerance * (1 + max|x0|)`` (first order) or
        ``tolerance * (1 + max|v|)`` (second order, velocity units).
    max_iterations : int, keyword-only
        Newton's iteration cap; the last iterate is returned (check
        ``residuals``) when it is reached.

    Returns
    -------
    sim.State
        At time ``t + dt``. ``iterations`` and ``residuals`` report Newton's
        progress for ``backward_euler`` (0 and empty otherwise). For a
        first-order system ``v`` is the step's displacement divided by dt
        (after collisions, the colliders' response velocity). Pinned particles
        keep their positions and get zero velocity.

    Notes
    -----
    Implicit methods evaluate the velocity field, the forces and their
    Jacobians at the new time ``t + dt`` (also in the first, linearised
    iteration). Newton has no line search: for strongly nonlinear forces and
    large steps it may need the iteration cap; ``simplified_backward_euler``
    is always exactly one linear solve. Linear systems are sparse
    (scipy.sparse); the pinned particles' rows and columns are removed.

    Examples
    --------
    A ball dropped onto a floor: one step of 0.1 s under gravity, then many.

    >>> import geom, sim
    >>> system = sim.SecondOrder([sim.Gravity([0, -10.0, 0])])
    >>> state = sim.State([[0, 1.0, 0]])
    >>> after = sim.step(system, state, 0.1)  # symplectic Euler: v first, then x
    >>> after.v, after.x, after.t
    (array([[ 0., -1.,  0.]]), array([[0. , 0.9, 0. ]]), 0.1)
    >>> floor = sim.Collider(geom.Plane([0, 0, 0], [0, 1, 0]), restitution=0.0)
    >>> for _ in range(20):
    ...     state = sim.step(system, state, 0.1, colliders=[floor])
    >>> bool(state.x[0, 1] >= 0)  # the floor is never crossed
    True
    """
    if not isinstance(system, (FirstOrder, SecondOrder)):
        raise ValueError(f"system must be sim.FirstOrder or sim.SecondOrder, got {system!r}")
    if not isinstance(state, State):
        raise ValueError(f"state must be a sim.State, got {state!r}")
    dt = as_positive(dt, "dt")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method == "symplectic_euler" and isinstance(system, FirstOrder):
        raise ValueError("method 'symplectic_euler' needs a SecondOrder system (it updates "
                         "velocities first); use forward_euler or backward_euler")
    if isinstance(colliders, Collider):
        colliders = (colliders,)
    colliders = tuple(colliders)
    for c in colliders:
        if not isinstance(c, Collider):
            raise ValueError(f"colliders must be sim.Collider objects, got {c!r}")
    if colliders and state.dim != 3:
        raise ValueError(f"colliders need 3-D particles, got state.x of shape {state.x.shape}")
    if not np.isfinite(state.t + dt):
        raise ValueError(f"dt={dt:g} overflows the time: t + dt = {state.t + dt} "
                         f"(t={state.t:g})")
    moving = [c for c in colliders if c.motion is not None]
    for c in moving:  # validated before anything is computed: a bad motion changes nothing
        pose_at(c, state.t)
        pose_at(c, state.t + dt)
    tolerance = as_positive(tolerance, "tolerance")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations must be at least 1, got {max_iterations}")

    free = ~state.pinned
    pinned = not free.all()
    # overflow is reported by _check_finite below, with the particles it hit
    with np.errstate(over="ignore", invalid="ignore"):
        if isinstance(system, FirstOrder):
            x1, iterations, residuals = _first_order(
                system, state, dt, method, tolerance, int(max_iterations))
            if pinned:
                x1 = np.where(free[:, None], x1, state.x)
            v1 = (x1 - state.x) / dt
        else:
            x1, v1, iterations, residuals = _second_order(
                system, state, dt, method, tolerance, int(max_iterations))
            if pinned:
                x1 = np.where(free[:, None], x1, state.x)
                v1 = np.where(free[:, None], v1, 0.0)
    x1, v1 = np.ascontiguousarray(x1), np.ascontiguousarray(v1)
    _check_finite(system, state, dt, x1, v1, "produced")
    if colliders:
        known_clear = all(any(c is k for k in state._clear_of) for c in colliders)
        if moving:
            x1, v1 = resolve_all(colliders, state.t, dt, state.x, x1, v1, free, known_clear)
        else:
            x1, v1 = resolve_collisions(colliders, state.x, x1, v1, free, known_clear)
        _check_finite(system, state, dt, x1, v1, "produced (after the collision response)")
    return State._make(np.ascontiguousarray(x1), np.ascontiguousarray(v1), state.mass,
                       state.t + dt, iterations, residuals, colliders)
