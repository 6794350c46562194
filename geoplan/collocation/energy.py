"""The path energy's per-point and per-interval functions, with their gradients and Hessians.

phi(q, v) = v^T (G(q) + eps I) v at one Gauss point; an interval's energy is h sum_g w_g phi_g with
(q_a, v) at each point linear in the interval's d + 1 control points. The Hessian comes out as
per-interval dense blocks, which the NLP sums into its sparse Hessian (see .sparsity).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..compiled import compiled_by, key_of
from ..path import bezier_basis, gauss_legendre
from ..robot import Robot
from .newton import BAND_SOLVE

# The energy's quadrature has d + QUADRATURE_EXTRA Gauss points per interval: with the d
# collocation points alone the optimiser exploited the rule where G changes within millimetres
# (the tool passing the joint-1 axis), and the NLP's energy fell below the path's.
QUADRATURE_EXTRA = 3


def point_functions(robot: Robot, metric, active: tuple[int, ...],
                    moving: bool = False) -> tuple[ca.Function, ...]:
    """phi = q'^T G q' + eps |v|^2 at one point, its gradient and its Hessian in (q_a, v), and
    the three at once (``point_terms``), each a function of (q_a, q_rest, v, eps), and with
    ``moving`` of the inactive joints' rates too (q_rest' = goal - start: the metric sees the
    whole joint velocity q' = (v, rate)). Without ``moving`` the inactive joints are at rest
    and phi = v^T (G_aa + eps I) v."""
    n, k = robot.dof, len(active)
    q_a, q_rest, v, eps = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k), ca.SX.sym("v", k), ca.SX.sym("eps")
    q = full_configuration(q_a, q_rest, active, n)
    z = ca.vertcat(q_a, v)
    inputs = [q_a, q_rest, v, eps]
    rate = ca.SX.sym("rate", n - k)
    if moving:
        inputs.append(rate)
    embedding = getattr(metric, "embedding", None)
    if embedding is None:
        q_sym = ca.SX.sym("q", n)
        if moving:  # the whole velocity in the whole metric
            q_dot = ca.SX.sym("q_dot", n)
            speed_of = ca.Function("squared_speed", [q_sym, q_dot], [ca.bilin(
                metric.inner_product_matrix(robot, q_sym, tuple(range(n))), q_dot, q_dot)])
            phi = speed_of(q, full_configuration(v, rate, active, n)) + eps * ca.dot(v, v)
        else:
            speed_of = ca.Function("squared_speed", [q_sym, v],
                                   [ca.bilin(metric.inner_product_matrix(robot, q_sym, active), v, v)])
            phi = speed_of(q, v) + eps * ca.dot(v, v)
        hess, grad = ca.hessian(phi, z)
    else:
        # phi = |u|^2 + eps |v|^2 with u = J q', J the embedding's Jacobian (a forward
        # derivative): the Hessian 2 Du^T Du + 2 sum_i u_i d2u_i, the second part by AD of the
        # sum with the u_i held as weights: far fewer operations than the Hessian of phi by AD.
        if moving:
            along = full_configuration(v, rate, active, n)
        else:
            along = ca.SX.zeros(n)
            along[list(active)] = v
        u = ca.jtimes(embedding(robot, q, active), q, along)
        du = ca.jacobian(u, z)
        weights = ca.SX.sym("weights", u.numel())
        curvature = ca.substitute(ca.hessian(ca.dot(weights, u), z)[0], weights, u)
        on_v = ca.vertcat(ca.DM.zeros(k), ca.DM.ones(k))
        phi = ca.sumsqr(u) + eps * ca.dot(v, v)
        grad = ca.gradient(phi, z)
        hess = 2 * ca.mtimes(du.T, du) + 2 * curvature + 2 * eps * ca.diag(on_v)
    hess = ca.densify(hess)
    # ca.cse merges repeated subexpressions (the youBot's 3 joints: 9 % fewer operations in the
    # Hessian); point_terms takes 22 % more operations than the Hessian alone, three calls 45 %
    return (ca.Function("point_value", inputs, [ca.cse(phi)]),
            ca.Function("point_gradient", inputs, [ca.cse(grad)]),
            ca.Function("point_hessian", inputs, [ca.cse(hess)]),
            ca.Function("point_terms", inputs, ca.cse([phi, grad, hess])))


@cache  # shared by every mesh's and active set's NLP
def interval_functions(robot: Robot, metric, active: tuple[int, ...], d: int,
                       moving: bool = False) -> tuple[ca.Function, ...]:
    """One interval's energy h sum_g w_g phi_g, its gradient (k, d + 1) and its Hessian
    (k (d + 1), k (d + 1), upper triangle: the NLP uses no other) in the interval's control
    points c, and the three at once (``interval_terms``, for Newton's steps and the error
    estimate: the point functions evaluated once), each a function of (c (k, d + 1), q_rest
    (n - k, m) at its m = d + QUADRATURE_EXTRA Gauss points, eps, h its length, and with
    ``moving`` the inactive joints' rates (n - k,)). The Hessian is sum_g h w_g B_g^T H_g B_g with
    B_g the map from c to (q_a, v) at point g: per-interval dense blocks, so the NLP's Hessian is
    a plain sum of overlapping blocks. Compiled, with .newton's BAND_SOLVE in their library."""
    def build():
        value_of, gradient_of, hessian_of, terms_of = point_functions(robot, metric, active, moving)
        n, k = robot.dof, len(active)
        m = d + QUADRATURE_EXTRA
        tau, weights = gauss_legendre(m)
        to_points, gradient_sum, hessian_sum = _interval_sums(k, d)
        c, rest = ca.MX.sym("c", k, d + 1), ca.MX.sym("q_rest", n - k, m)
        eps, h = ca.MX.sym("eps"), ca.MX.sym("h")
        q_a, v = to_points(c, h)
        args = (q_a, rest, v, ca.repmat(eps, 1, m))
        inputs = [c, rest, eps, h]
        if moving:
            rate = ca.MX.sym("rate", n - k)
            args += (ca.repmat(rate, 1, m),)
            inputs.append(rate)
        weigh = lambda values: h * ca.mtimes(values, ca.DM(weights))  # noqa: E731
        value, gradient, hessian = terms_of.map(m)(*args)
        return (ca.Function("interval_value", inputs, [weigh(value_of.map(m)(*args))]),
                ca.Function("interval_gradient", inputs, [gradient_sum(gradient_of.map(m)(*args), h)]),
                ca.Function("interval_hessian", inputs, [hessian_sum(hessian_of.map(m)(*args), h)]),
                ca.Function("interval_terms", inputs,
                            [weigh(value), gradient_sum(gradient, h), hessian_sum(hessian, h)]))

    return compiled_by(key_of("interval_functions", robot, metric, active, d, moving), build,
                       differentiable=("interval_value",), extra_source=BAND_SOLVE)


def _interval_sums(k: int, d: int) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The linear maps around the Gauss points' functions, written out in scalar operations (the
    Bezier lifts are mostly zeros, which generic sparse products handle slowly):
    (c, h) -> (q_a, v) at the points, v = c b1 / h; (point gradients (2k, m), h) -> the
    gradient in c; (point Hessians (2k, 2k m), h) -> the upper triangle of the Hessian in c."""
    m = d + QUADRATURE_EXTRA
    tau, weights = gauss_legendre(m)
    b0, b1 = bezier_basis(d, tau, 0), bezier_basis(d, tau, 1)  # (m, d + 1), b1 per unit tau
    c, h = ca.SX.sym("c", k, d + 1), ca.SX.sym("h")
    to_points = ca.Function("to_points", [c, h], [ca.mtimes(c, ca.DM(b0.T)), ca.mtimes(c, ca.DM(b1.T)) / h])
    g = ca.SX.sym("point_gradients", 2 * k, m)                      # d/dq_a, d/dv
    grad = (h * ca.mtimes(g[:k, :], ca.DM(weights[:, None] * b0))
            + ca.mtimes(g[k:, :], ca.DM(weights[:, None] * b1)))
    stacked = ca.SX.sym("point_hessians", 2 * k, 2 * k * m)
    scale = ca.vertcat(ca.DM.ones(k), ca.DM.ones(k) / h)
    hess = ca.SX.zeros(k * (d + 1), k * (d + 1))
    for point in range(m):
        lift = ca.DM(np.vstack([np.kron(b0[point], np.eye(k)), np.kron(b1[point], np.eye(k))]))
        block = stacked[:, 2 * k * point: 2 * k * (point + 1)] * ca.mtimes(scale, scale.T)
        hess += h * weights[point] * ca.mtimes([lift.T, block, lift])
    return (to_points, ca.Function("gradient_sum", [g, h], [grad]),
            ca.Function("hessian_sum", [stacked, h], [ca.densify(ca.triu(hess))]))


def full_configuration(q_a, q_rest, active: tuple[int, ...], n: int):
    """The n joints in order, from the active ones (q_a, in the order of ``active``) and the rest."""
    rest = [j for j in range(n) if j not in active]
    return ca.vertcat(*[q_a[active.index(j)] if j in active else q_rest[rest.index(j)]
                        for j in range(n)])


def moving_linearly(start, goal, joints, s: np.ndarray):
    """Rows of ``joints`` moving linearly from start to goal, at the columns s (MX)."""
    rows = [start[j] + ca.DM(s).T * (goal[j] - start[j]) for j in joints]
    return ca.vertcat(*rows) if rows else ca.MX(0, len(s))


