"""Direct collocation of the geodesic boundary-value problem, in CasADi, solved by IPOPT.

The transcription: minimise the path energy E = int_0^1 q_a'^T (G(q) + eps I) q_a' ds over C0
piecewise polynomials of degree d on N uniform intervals, with q_a(0) = start and q_a(1) = goal.
This is Legendre-Gauss collocation of q_a' = u with u collocated at the d Gauss points of each
interval (the quadrature of the energy uses the same points), which converges at order 2d at the
interval ends. The polynomials are written in the Bernstein (Bezier) basis and their control
points carry the joint limits as plain bounds: by the convex hull property the path then stays
inside the limits everywhere, not only at the nodes (slightly conservative where a limit is active).

eps is a tiny joint-space regularisation that keeps the problem well posed where G is singular
(the end-effector on the joint-1 axis); it is a parameter of the NLP, like start and goal, so one
built NLP serves every problem with the same robot, metric, active joints and mesh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .path import BezierPath, bezier_basis
from .robot import Robot

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-9,
    "ipopt.max_iter": 500,
    "ipopt.bound_relax_factor": 0.0,  # never step outside a joint limit, not even by 1e-8
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-6,            # starts are good guesses: begin near the solution
    "print_time": False,
    "record_time": True,
}


@dataclass(frozen=True)
class CollocationSolution:
    """What IPOPT returned: the full-configuration path and the solver's own account."""

    path: BezierPath        # full configuration, inactive joints included
    success: bool
    status: str             # IPOPT's return status
    iterations: int
    solve_time_s: float     # IPOPT's wall time [s]
    objective: float        # discrete energy, regularisation included


def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(points)
    return (x + 1) / 2, w / 2


class CollocationNLP:
    """The parametric NLP for one robot, metric, set of active joints and mesh (see :func:`build_nlp`)."""

    def __init__(self, robot: Robot, metric, active: tuple[int, ...], intervals: int, degree: int):
        self.robot, self.metric, self.active = robot, metric, tuple(active)
        self.intervals, self.degree = intervals, degree
        self.inactive = tuple(i for i in range(robot.dof) if i not in self.active)
        n, k, d = robot.dof, len(self.active), degree
        columns = intervals * d + 1
        tau, weights = gauss_legendre(d)
        h = 1.0 / intervals

        # Values and s-derivatives at every Gauss point, linear in the control points.
        value = np.zeros((columns, intervals * d))
        slope = np.zeros((columns, intervals * d))
        b0, b1 = bezier_basis(d, tau, 0), bezier_basis(d, tau, 1) / h
        for i in range(intervals):
            value[i * d: i * d + d + 1, i * d: i * d + d] = b0.T
            slope[i * d: i * d + d + 1, i * d: i * d + d] = b1.T
        s_points = ((np.arange(intervals)[:, None] + tau[None, :]) * h).ravel()

        control = ca.SX.sym("control", k, columns)
        start, goal, eps = ca.SX.sym("start", n), ca.SX.sym("goal", n), ca.SX.sym("eps")
        q_active = ca.mtimes(control, ca.DM(value))
        v_active = ca.mtimes(control, ca.DM(slope))
        rows = []
        s_row = ca.DM(s_points).T
        for j in range(n):
            if j in self.active:
                rows.append(q_active[self.active.index(j), :])
            else:
                rows.append(start[j] + s_row * (goal[j] - start[j]))
        q_all = ca.vertcat(*rows)

        q, v = ca.SX.sym("q", n), ca.SX.sym("v", k)
        g = metric.inner_product_matrix(robot, q, self.active)
        density = ca.Function("density", [q, v, eps], [ca.bilin(g, v, v) + eps * ca.dot(v, v)])
        quad = ca.DM(np.tile(weights * h, intervals)).T
        energy = ca.dot(quad, density.map(intervals * d)(q_all, v_active, eps))

        self.columns = columns
        self.problem_definition = {"x": ca.vec(control), "p": ca.vertcat(start, goal, eps),
                                   "f": energy}
        self.solver = ca.nlpsol("geodesic", "ipopt", self.problem_definition, IPOPT_OPTIONS)
        lower, upper = robot.lower[list(self.active)], robot.upper[list(self.active)]
        self._lbx = np.repeat(lower[:, None], columns, axis=1)
        self._ubx = np.repeat(upper[:, None], columns, axis=1)

    def solve(self, start: np.ndarray, goal: np.ndarray, guess: BezierPath,
              regularization: float) -> CollocationSolution:
        """Solve from ``guess`` (a path of this mesh's intervals and degree) [rad]."""
        a = list(self.active)
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[:, 0] = ubx[:, 0] = start[a]
        lbx[:, -1] = ubx[:, -1] = goal[a]
        x0 = np.clip(guess.control[a], lbx, ubx)
        clock = time.perf_counter()
        out = self.solver(x0=x0.ravel(order="F"), p=np.concatenate([start, goal, [regularization]]),
                          lbx=lbx.ravel(order="F"), ubx=ubx.ravel(order="F"))
        wall = time.perf_counter() - clock
        stats = self.solver.stats()
        control = np.empty((self.robot.dof, self.columns))
        control[a] = np.asarray(out["x"]).reshape((len(a), self.columns), order="F")
        for j in self.inactive:
            control[j] = np.linspace(start[j], goal[j], self.columns)
        return CollocationSolution(
            path=BezierPath(control, self.degree),
            success=bool(stats["success"]),
            status=str(stats["return_status"]),
            iterations=int(stats["iter_count"]),
            solve_time_s=float(stats.get("t_wall_total", wall)),
            objective=float(out["f"]),
        )

    def resample(self, path) -> BezierPath:
        """``path`` (any callable path) as a Bezier path on this mesh, interpolating it."""
        s = np.linspace(0.0, 1.0, self.columns)
        return BezierPath.from_samples(path(s), self.degree)


@cache
def build_nlp(robot: Robot, metric, active: tuple[int, ...], intervals: int,
              degree: int) -> CollocationNLP:
    """The NLP for this robot, metric, active joints and mesh, built once and then reused."""
    return CollocationNLP(robot, metric, active, intervals, degree)
