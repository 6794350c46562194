"""The geodesic equation (eqs. 1-2) by automatic differentiation.

Christoffel symbols come from G by CasADi AD, never from hand-derived formulas:
Gamma^i_kj = 1/2 g^im (d_k g_jm + d_j g_km - d_m g_kj). The geodesic equation is the first-order
system y = (q_a, v), y' = (v, -Gamma(q)[v, v] - G^-1 (dG/ds)_explicit v) in s, where the last term
appears only when inactive joints move (they are interpolated linearly in s, which makes G depend
on s explicitly); with inactive joints at rest it is exactly eq. 1. Its flow is integrated by
:mod:`geoplan.integrator`.
"""

from __future__ import annotations

from functools import cache, cached_property

import casadi as ca
import numpy as np

from .compiled import batch_function, compiled_by, key_of
from .path import derivatives
from .robot import Robot


def christoffel_symbols(robot: Robot, metric, active: tuple[int, ...], q) -> list[ca.SX]:
    """Gamma[i] = the (k, k) matrix Gamma^i_kj at the full configuration q (eq. 2), symbolic."""
    a = list(active)
    g = metric.inner_product_matrix(robot, q, active)
    k = len(a)
    dg = [ca.jacobian(g[:, m], q)[:, a] for m in range(k)]  # dg[m][j, l] = d_l g_jm
    g_inv = ca.inv(g) if k <= 3 else ca.solve(g, ca.SX.eye(k))
    # first[m][l, j] = 1/2 (d_l g_jm + d_j g_lm - d_m g_lj): Christoffel symbols of the first kind.
    dgm = [_matrix_derivative(g, q[a[m]]) for m in range(k)]  # dgm[m] = d_m g
    first = [0.5 * (dg[m].T + dg[m] - dgm[m]) for m in range(k)]
    return [sum(g_inv[i, m] * first[m] for m in range(k)) for i in range(k)]


def _matrix_derivative(g: ca.SX, x: ca.SX) -> ca.SX:
    """dG/dx of a square matrix G with respect to a scalar x."""
    k = g.shape[0]
    return ca.reshape(ca.jacobian(ca.vec(g), x), k, k)


class GeodesicEquation:
    """Numeric functions of one robot, metric and set of active joints (see :func:`geodesic_equation`).

    ``rhs(y (2k,), s, start (n,), goal (n,)) -> y'``, compiled (see geoplan.compiled), the
    Christoffel symbols and the variational equation are built when first used. With
    ``moving`` False the inactive joints stay at ``start`` whatever ``goal`` says: the equation of
    eq. 1 itself, a third cheaper (see :func:`equation_for`)."""

    def __init__(self, robot: Robot, metric, active: tuple[int, ...], moving: bool = True):
        self.robot, self.metric, self.active, self.moving = robot, metric, tuple(active), moving

    @cached_property
    def rhs(self) -> ca.Function:
        """The right-hand side, compiled where it can be."""
        return compiled_by(self.key("rhs"), lambda: (self.rhs_expression,))[0]

    def key(self, *what) -> tuple | None:
        """The geoplan.compiled.compiled_by key of functions built from this equation."""
        return key_of("geodesic", self.robot, self.metric, self.active, self.moving, *what)

    @cached_property
    def rhs_expression(self) -> ca.Function:
        """The right-hand side as an SX function, for integrators to build on."""
        return _rhs_expression(self.robot, self.metric, self.active, self.moving)

    @cached_property
    def christoffel(self) -> ca.Function:
        """q (n,) -> (k, k*k): [Gamma^1 | Gamma^2 | ...]."""
        q = ca.SX.sym("q", self.robot.dof)
        symbols = christoffel_symbols(self.robot, self.metric, self.active, q)
        return ca.Function("christoffel", [q], [ca.horzcat(*symbols)])

    @cached_property
    def tangent(self) -> ca.Function:
        """(y, S (2k, k), s, start, goal) -> (y', (dy'/dy) S): the right-hand side and that of
        the variational equation, together (fewer operations than apart)."""
        dim, n = self.rhs_expression.size1_in(0), self.rhs_expression.size1_in(2)
        y, sens, s = ca.SX.sym("y", dim), ca.SX.sym("S", dim, dim // 2), ca.SX.sym("s")
        start, goal = ca.SX.sym("start", n), ca.SX.sym("goal", n)
        f = self.rhs_expression(y, s, start, goal)
        return ca.Function("rhs_tangent", [y, sens, s, start, goal], [f, ca.mtimes(ca.jacobian(f, y), sens)])

    def christoffel_array(self, q: np.ndarray) -> np.ndarray:
        """Gamma[i, k, j] = Gamma^i_kj at q, shape (k, k, k)."""
        k = len(self.active)
        return np.asarray(self.christoffel(q)).reshape(k, k, k).transpose(1, 0, 2)

    def residual(self, path, s: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """q_a'' - (the geodesic equation's acceleration) along ``path`` at s, (len(s), k)."""
        a = list(self.active)
        q, dq, ddq = derivatives(path, s, (0, 1, 2))
        acc = self._rhs_batch(np.hstack([q[:, a], dq[:, a]]), s[:, None], start, goal)[0][:, len(a):]
        return ddq[:, a] - acc

    @cached_property
    def _rhs_batch(self):
        return batch_function(self.rhs)


@cache
def geodesic_equation(robot: Robot, metric, active: tuple[int, ...], moving: bool = True) -> GeodesicEquation:
    """The geodesic equation of ``metric`` on ``active`` joints, built once (``moving``: see
    GeodesicEquation)."""
    return GeodesicEquation(robot, metric, active, moving)


def equation_for(robot: Robot, metric, active: tuple[int, ...], start, goal) -> GeodesicEquation:
    """The geodesic equation between full configurations ``start`` and ``goal`` [rad]: the one
    with the inactive joints at rest where they do not move (a smaller right-hand side: the
    terms of their motion drop out)."""
    inactive = [j for j in range(robot.dof) if j not in active]
    moving = bool(np.any(np.asarray(start)[inactive] != np.asarray(goal)[inactive]))
    return geodesic_equation(robot, metric, tuple(active), moving)


def _rhs_expression(robot: Robot, metric, active: tuple[int, ...], moving: bool) -> ca.Function:
    """y' = (v, q_a'') of the geodesic equation as an SX function of (y, s, start, goal); the
    inactive joints move linearly from start to goal, or (``moving`` False) stay at start."""
    a = list(active)
    n, k = robot.dof, len(a)
    acceleration = _acceleration(robot, metric, active, moving)
    qa, v, s = ca.SX.sym("q", k), ca.SX.sym("v", k), ca.SX.sym("s")
    start, goal = ca.SX.sym("start", n), ca.SX.sym("goal", n)
    rate = goal - start if moving else ca.SX.zeros(n)  # zeros drop the terms of their motion
    q = ca.vertcat(*[qa[a.index(j)] if j in a else start[j] + s * rate[j] for j in range(n)])
    velocity = ca.vertcat(*[v[a.index(j)] if j in a else rate[j] for j in range(n)])
    y = ca.vertcat(qa, v)
    return ca.Function("geodesic_rhs", [y, s, start, goal], [ca.vertcat(v, acceleration(q, v, velocity))])


def _acceleration(robot: Robot, metric, active: tuple[int, ...], moving: bool = False) -> ca.Function:
    """q_a'' of eq. 1 as an SX function of (q (n,), v = q_a' (k,), q' (n,)), in its
    Euler-Lagrange form: the same equation at a fraction of the cost of all k^3 symbols. With
    ``moving`` the Lagrangian is 1/2 q'^T G q' of the whole velocity (the inactive joints' rates
    in q'), else 1/2 v^T G_aa v with the inactive joints at rest (tests check both forms against
    -Gamma(q_a', q_a') and against each other)."""
    a = list(active)
    n, k = robot.dof, len(a)
    q, w, q_dot = ca.SX.sym("q", n), ca.SX.sym("w", k), ca.SX.sym("q_dot", n)
    embedding = getattr(metric, "embedding", None)
    if embedding is None and moving:
        # G_aa q_a'' = -(dG_a:/ds) q' + 1/2 grad_a(q'^T G q'), G over every joint.
        full = metric.inner_product_matrix(robot, q, tuple(range(n)))
        force = (-ca.jtimes(ca.mtimes(full[a, :], q_dot), q, q_dot)
                 + 0.5 * ca.gradient(ca.bilin(full, q_dot, q_dot), q)[a])
        g = full[a, a]
    elif embedding is None:
        # G q_a'' = -(dG/ds) q_a' + 1/2 grad_a(q_a'^T G q_a').
        g = metric.inner_product_matrix(robot, q, active)
        force = -ca.jtimes(ca.mtimes(g, w), q, q_dot) + 0.5 * ca.gradient(ca.bilin(g, w, w), q)[a]
    else:
        # G = J^T J, J = dphi/dq of the metric's embedding phi(q), so no derivative of G is
        # needed. With U = J q' (the whole velocity), J_a^T J_a q_a'' = -J_a^T (dU/ds)|_(q'' = 0):
        # the terms of d(J_a)/ds and of grad_a cancel, J's second derivatives being symmetric.
        # With the inactive joints at rest in the metric (not ``moving``), u = J_a q_a' and
        # G q_a'' = -J_a^T (dJ_a/ds) q_a' - (d(J r')/dq_a)^T u, r' their rates.
        phi = embedding(robot, q, active)
        jac = ca.jacobian(phi, q)[:, a]
        if moving:
            force = -ca.mtimes(jac.T, ca.jtimes(ca.jtimes(phi, q, q_dot), q, q_dot))
        else:
            along = ca.SX.zeros(n)
            along[a] = w
            u = ca.jtimes(phi, q, along)
            force = (-ca.mtimes(jac.T, ca.jtimes(u, q, q_dot))
                     - ca.jtimes(ca.jtimes(phi, q, q_dot - along), q, u, True)[a])
        g = ca.mtimes(jac.T, jac)
    return ca.Function("acceleration", [q, w, q_dot], [ca.solve(g, force)])
