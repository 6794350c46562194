"""Direct collocation of the geodesic boundary-value problem, in CasADi, solved by IPOPT.

The transcription: minimise the path energy E = int_0^1 q_a'^T (G(q) + eps I) q_a' ds over C0
piecewise polynomials of degree d on N uniform intervals, with q_a(0) = start and q_a(1) = goal.
The energy is integrated by Gauss-Legendre quadrature with d + QUADRATURE_EXTRA points per
interval (with the d Gauss points alone this would be Legendre-Gauss collocation of q_a' = u;
the extra points keep the optimiser from exploiting the quadrature where G changes fast). The
polynomials are written in the Bernstein (Bezier) basis and their control points carry the joint
limits as plain bounds: by the convex hull property the path then stays inside the limits
everywhere, not only at the nodes (slightly conservative where a limit is active).

eps is a tiny joint-space regularisation that keeps the problem well posed where G is singular
(the end-effector on the joint-1 axis); it is a parameter of the NLP, like start and goal, so one
built NLP serves every problem with the same robot, metric, active joints and mesh.
"""

from __future__ import annotations

import contextlib
import io
import sys
from dataclasses import dataclass
from functools import cache, cached_property, lru_cache

import casadi as ca
import numpy as np

from .collision import link_spheres
from .compiled import compiled
from .path import BezierPath, bezier_basis, gauss_legendre
from .robot import Robot

# The energy's quadrature has d + QUADRATURE_EXTRA Gauss points per interval. With d, the
# collocation's own points, the optimiser exploited the rule where G changes within millimetres
# (the tool passing the joint-1 axis): on an elbow flip there (tests/test_planner.py) the NLP's
# energy was 2-14 % below the path's, joint 1 swung back and forth, and the paths of 50, 100 and
# 200 intervals differed by 0.9 %; on 100 random youBot problems the paths were up to 11 %
# longer than the shortest found (37 within 1e-4 of it, 97 now), and planning took 50 % longer.
QUADRATURE_EXTRA = 3
IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-9,
    "ipopt.max_iter": 500,
    "ipopt.bound_relax_factor": 0.0,  # never step outside a joint limit, not even by 1e-8
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-6,            # starts are good guesses: begin near the solution
    "ipopt.mumps_scaling": 0,         # MUMPS's scalings of the KKT matrix cost 12 % of an
    "ipopt.mumps_permuting_scaling": 0,  # iteration; without them 40 cold solves ran the same iterates
    # The fixed ends' bound multipliers are not used; computing them doubled the gradient calls
    # (same iterates on 40 cold solves, 6 % less time per iteration).
    "ipopt.fixed_variable_treatment": "make_parameter_nodual",
    # MUMPS's default 1000 % headroom on its workspace made every factorization of an obstacle
    # problem's KKT system allocate and clear pages: a quarter of youbot_obstacle's solve time went
    # to the kernel (same iterates with 100 %; IPOPT enlarges it if ever too small).
    "ipopt.mumps_mem_percent": 100,
    # IPOPT refines every linear solve once by default; it checks the residual either way and
    # refines while it is too large. Without the compulsory step: the same iterates on 60 fine
    # refines and 322 coarse solves of random problems, 6-7 % less time.
    "ipopt.min_refinement_steps": 0,
    # Nor is the residual computed to check a step (MUMPS's solves were accurate: the same
    # iterates on 60 fine refines and 322 coarse solves, and youbot_obstacle's and the free-end
    # youbot_grasp_point's lengths unchanged to 1e-11), 6 % less time.
    "ipopt.fast_step_computation": "yes",
    # Each barrier problem is solved to 100 mu instead of 10 mu before mu falls (tol, the final
    # test, is unchanged): fine refines took 19.4 iterations instead of 20.9, to the same minima
    # (objectives within 2e-10); on 300 random problems the best minimum known was reached in
    # 203 instead of 201.
    "ipopt.barrier_tol_factor": 100,
    "print_time": False,
    "record_time": True,
    "calc_lam_x": False,              # multipliers are not used: saves a gradient of the graph
    "calc_lam_p": False,
}
# With obstacles the start is not near the solution in its thousands of clearance rows: from the
# monotone barrier at 1e-6 youbot_obstacle's starts took 144 and 102 iterations, with IPOPT's
# adaptive barrier 51 and 62, to the same minima (lengths equal to 1e-10). Not from a solution
# at a larger regularisation (solve's ``warm``): there, with 5 active joints and 50 intervals,
# the adaptive barrier fell to 1e-11 with the dual infeasibility stuck at 7e-4 for 3000
# iterations; the monotone one converged in 91.
OBSTACLE_OPTIONS = {"ipopt.mu_strategy": "adaptive"}
EXACT_GUESS_MU = 1e-9  # initial barrier from a guess that already solves the problem (see solve)


@dataclass(frozen=True)
class CollocationSolution:
    """What IPOPT returned: the full-configuration path and the solver's own account."""

    path: BezierPath        # full configuration, inactive joints included
    success: bool
    status: str             # IPOPT's return status
    iterations: int
    solve_time_s: float     # IPOPT's wall time [s]
    objective: float        # discrete energy, regularisation included


class CollocationNLP:
    """The parametric NLP for one robot, metric, set of active joints and mesh (see :func:`build_nlp`).

    The energy is a weighted sum over the quadrature's Gauss points of phi(q, v) =
    v^T (G(q) + eps I) v, each point's (q_a, v) linear in the control points. Its gradient and
    Hessian are assembled from one compiled per-interval function (value, gradient, Hessian in
    the interval's d + 1 control points) mapped over the intervals: the Hessian's nonzeros are
    the sum of these overlapping dense blocks, a fixed sparse map. This costs a fraction of CasADi's Hessian of the whole
    expression, to build and to evaluate.
    """

    def __init__(self, robot: Robot, metric, active: tuple[int, ...], intervals: int, degree: int,
                 free_ends: tuple[bool, bool] = (False, False), obstacles: tuple[int, bool] = (0, False),
                 rows: tuple[int, ...] | None = None):
        self.robot, self.metric, self.active = robot, metric, tuple(active)
        self.free_ends = tuple(free_ends)
        self.obstacle_structure = tuple(obstacles)
        self.intervals, self.degree = intervals, degree
        self.inactive = tuple(i for i in range(robot.dof) if i not in self.active)
        n, k, d = robot.dof, len(self.active), degree
        columns = intervals * d + 1
        tau, weights = gauss_legendre(d + QUADRATURE_EXTRA)
        h = 1.0 / intervals

        s_points = ((np.arange(intervals)[:, None] + tau[None, :]) * h).ravel()

        value_of, gradient_of, hessian_of = _interval_functions(robot, metric, self.active, d)
        control = ca.MX.sym("control", k, columns)
        start, goal, eps = ca.MX.sym("start", n), ca.MX.sym("goal", n), ca.MX.sym("eps")
        blocks = (np.arange(intervals)[:, None] * d + np.arange(d + 1)[None, :]).ravel()
        args = (control[:, blocks.tolist()], _moving_linearly(start, goal, self.inactive, s_points),
                ca.repmat(eps, 1, intervals), ca.DM.ones(1, intervals) * h)
        energy = ca.sum2(value_of.map(intervals)(*args))
        # Each interval's gradient (k, d + 1) added into the control columns it uses.
        gather = _sparse_map(blocks, np.arange(len(blocks)), np.ones(len(blocks)),
                             (columns, len(blocks)))
        grad_control = ca.mtimes(gradient_of.map(intervals)(*args), gather.T)
        scatter, pattern = _hessian_scatter(k, d, intervals)
        hess = hessian_of.map(intervals)(*args)

        # Cartesian ends: an end whose configuration is free must put the tool at its target.
        targets = ca.MX.sym("targets", 3, 2)
        n_obstacles, with_floor = self.obstacle_structure
        obstacle_par = ca.MX.sym("obstacles", 4, max(n_obstacles, 1))
        floor, margin = ca.MX.sym("floor"), ca.MX.sym("margin")
        x = ca.vec(control)
        p = ca.vertcat(start, goal, eps, ca.vec(targets), ca.vec(obstacle_par), floor, margin)
        lam_f = ca.MX.sym("lam_f")
        constraints, jacobians, hessian_terms = [], [], []
        end_position, end_hessian = _end_functions(robot, self.active)
        # Clearance from obstacles at every mesh node and Gauss point.
        check_value, s_check = _check_points(intervals, d)
        n_conditions = link_spheres(robot)[1] * (n_obstacles + with_floor)
        self.check_points = len(s_check)
        # The clearance rows imposed (condition i at check c is row i + n_conditions c): all of
        # them, or the ``rows`` of an active set (see avoidance.solve_active).
        every_row = np.arange(n_conditions * len(s_check))
        self.rows = every_row if rows is None else np.asarray(rows, dtype=int)
        self.obstacle_constraints = len(self.rows)
        lam_g = ca.MX.sym("lam_g", 3 * sum(self.free_ends) + self.obstacle_constraints)
        for end, (column, fixed) in enumerate(((0, start), (columns - 1, goal))):
            if not self.free_ends[end]:
                continue
            rest_end = fixed[list(self.inactive)] if self.inactive else ca.MX(0, 1)
            constraints.append(end_position(control[:, column], rest_end) - targets[:, end])
            jacobians.append(ca.jacobian(constraints[-1], x))
            lam = lam_g[3 * (len(constraints) - 1): 3 * len(constraints)]
            block = end_hessian(control[:, column], rest_end, lam)
            hessian_terms.append(ca.MX(pattern, ca.mtimes(_block_scatter(pattern, k * column, k),
                                                          ca.vec(block))))
        if n_conditions:
            clear_value, clear_jacobian, clear_hessian, entries = _clearance_functions(
                robot, self.active, n_obstacles, with_floor)
            q_check = ca.mtimes(control, _sparse(check_value))
            rest_check = _moving_linearly(start, goal, self.inactive, s_check)
            shared = (ca.repmat(ca.vec(obstacle_par), 1, len(s_check)), ca.repmat(floor, 1, len(s_check)),
                      ca.repmat(margin, 1, len(s_check)))
            every = ca.vec(clear_value.map(len(s_check))(q_check, rest_check, *shared))
            self._clearances = ca.Function("clearances", [x, p], [every])
        if n_conditions and len(self.rows):
            kept = self.rows.tolist()
            constraints.append(every[kept] if rows is not None else every)
            spread, jacobian_pattern, value_scatter = _clearance_maps(k, d, intervals, n_conditions,
                                                                      entries)
            per_check = clear_jacobian.map(len(s_check))(q_check, rest_check, *shared)
            jacobian = ca.MX(jacobian_pattern, ca.mtimes(spread, ca.vec(per_check)))
            jacobians.append(jacobian[kept, :] if rows is not None else jacobian)
            lam = lam_g[3 * sum(self.free_ends):]
            if rows is not None:  # the multipliers of the rows left out are 0
                lam = ca.mtimes(_sparse_map(self.rows, np.arange(len(kept)), np.ones(len(kept)),
                                            (len(every_row), len(kept))), lam)
            blocks = clear_hessian.map(len(s_check))(q_check, rest_check, *shared,
                                                      ca.reshape(lam, n_conditions, len(s_check)))
            hessian_terms.append(ca.MX(pattern, ca.mtimes(value_scatter, ca.vec(blocks))))
        hessian = lam_f * ca.MX(pattern, ca.mtimes(scatter, ca.vec(hess))) + sum(hessian_terms)
        options = dict(IPOPT_OPTIONS, **(OBSTACLE_OPTIONS if n_conditions else {}))
        options["grad_f"] = ca.Function("grad_f", [x, p], [energy, ca.vec(grad_control)])
        options["hess_lag"] = ca.Function("hess_lag", [x, p, lam_f, lam_g], [hessian])
        self.columns = columns
        self.problem_definition = {"x": x, "p": p, "f": energy}
        if constraints:
            self.problem_definition["g"] = ca.vertcat(*constraints)
            options["jac_g"] = ca.Function("jac_g", [x, p], [self.problem_definition["g"],
                                                             ca.vertcat(*jacobians)])
        self.options = options
        self._joint_solvers = {}
        lower, upper = robot.lower[list(self.active)], robot.upper[list(self.active)]
        self._lbx = np.repeat(lower[:, None], columns, axis=1)
        self._ubx = np.repeat(upper[:, None], columns, axis=1)

    def solve(self, start: np.ndarray, goal: np.ndarray, guess: BezierPath,
              regularization: float, targets: np.ndarray | None = None,
              obstacles=None, margin: float = 0.0, exact_guess: bool = False,
              warm: bool = False) -> CollocationSolution:
        """Solve from ``guess`` (a path of this mesh's intervals and degree) [rad].

        A free end (see ``free_ends``) ignores the active joints of its configuration and puts
        the tool at its column of ``targets`` (3, 2) [m] instead; its inactive joints stay given.
        ``obstacles`` (a collision.Obstacles of this NLP's structure) must clear every link sphere
        by ``margin`` [m] at every mesh node and Gauss point. ``exact_guess``: the guess solves
        the problem up to rounding (the straight line's IK, for arc length), so IPOPT's barrier
        starts at EXACT_GUESS_MU instead of 1e-6 (the paper example: 2 iterations instead of 3).
        ``warm``: the guess is the solution of a nearby problem (a larger regularisation), so the
        monotone barrier serves obstacle NLPs too (see OBSTACLE_OPTIONS).
        """
        solver = (self._exact_guess_solver if exact_guess else self._warm_solver if warm
                  else self.solver)
        a = list(self.active)
        lbx, ubx = self._bounds(start, goal)
        x0 = np.clip(guess.control[a], lbx, ubx)
        ends = 3 * sum(self.free_ends)
        params = self._parameters(start, goal, regularization, targets, obstacles, margin)
        lbg = np.zeros(ends + self.obstacle_constraints)
        ubg = np.concatenate([np.zeros(ends), np.full(self.obstacle_constraints, np.inf)])
        out, stats = self._call(solver, x0=x0.ravel(order="F"), p=params, lbx=lbx.ravel(order="F"),
                                ubx=ubx.ravel(order="F"), lbg=lbg, ubg=ubg)
        return self._solution(np.asarray(out["x"]).ravel(), start, goal, guess, stats, float(out["f"]))

    def solve_many(self, start: np.ndarray, goal: np.ndarray, guesses: list, regularization: float,
                   targets: np.ndarray | None = None) -> list[CollocationSolution]:
        """Solve from each of ``guesses`` at once: one IPOPT solve of the NLP of as many
        independent copies (their Hessian block-diagonal), sharing IPOPT's work per iteration.
        The copies share its step lengths, barrier and status, so each may end in another local
        minimum than its own solve would (17 of 420 coarse starts of 60 random problems, lower
        or higher; as planner starts, on 300 other random problems the best minimum known was
        reached as often, in 201, and the mean excess over it fell from 3.0e-4 to 2.6e-4).
        Every solution reports the shared status and iterations and an equal share of
        the time. Without constraints only (no free end, no obstacle); otherwise, or if the
        joint solve fails, the guesses are solved one by one (``targets``: see solve)."""
        def one_by_one():
            return [self.solve(start, goal, guess, regularization, targets) for guess in guesses]

        if len(guesses) < 2 or "g" in self.problem_definition:
            return one_by_one()
        a, count = list(self.active), len(guesses)
        lbx, ubx = self._bounds(start, goal)
        x0 = np.concatenate([np.clip(guess.control[a], lbx, ubx).ravel(order="F") for guess in guesses])
        params = self._parameters(start, goal, regularization, None, None, 0.0)
        lower, upper = np.tile(lbx.ravel(order="F"), count), np.tile(ubx.ravel(order="F"), count)
        out, stats = self._call(self._joint_solver(count), x0=x0, p=params, lbx=lower, ubx=upper)
        if not stats["success"]:
            return one_by_one()
        share = dict(stats, t_wall_total=stats["t_wall_total"] / count)
        blocks = np.asarray(out["x"]).reshape(count, -1)
        energies = np.asarray(self._energy.map(count)(blocks.T, params)).ravel()
        return [self._solution(x, start, goal, guess, share, float(energy))
                for x, guess, energy in zip(blocks, guesses, energies)]

    def _bounds(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The active joints' bounds (k, columns): the limits, the fixed ends pinned [rad]."""
        a = list(self.active)
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        if not self.free_ends[0]:
            lbx[:, 0] = ubx[:, 0] = start[a]
        if not self.free_ends[1]:
            lbx[:, -1] = ubx[:, -1] = goal[a]
        return lbx, ubx

    @staticmethod
    def _call(solver, **arguments) -> tuple[dict, dict]:
        """(outputs, stats) of one IPOPT solve; a Ctrl-C inside it is raised again."""
        with contextlib.redirect_stderr(io.StringIO()) as said:  # CasADi writes through sys.stderr
            out = solver(**arguments)
        if "KeyboardInterruptException" in said.getvalue():
            raise KeyboardInterrupt  # Ctrl-C inside IPOPT: CasADi stopped the solve and ate it
        sys.stderr.write(said.getvalue())
        return out, solver.stats()

    def _solution(self, x: np.ndarray, start, goal, guess: BezierPath, stats: dict,
                  objective: float) -> CollocationSolution:
        """The CollocationSolution of IPOPT's x (the active joints' control points)."""
        a = list(self.active)
        control = np.empty((self.robot.dof, self.columns))
        control[a] = x.reshape((len(a), self.columns), order="F")
        for j in self.inactive:
            control[j] = np.linspace(start[j], goal[j], self.columns)
        if not np.all(np.isfinite(control)):  # a diverged iterate: keep a finite path
            control = guess.control.copy()
        return CollocationSolution(
            path=BezierPath(control, self.degree),
            success=bool(stats["success"]),
            status=str(stats["return_status"]),
            iterations=int(stats["iter_count"]),
            solve_time_s=float(stats["t_wall_total"]),
            objective=objective,
        )

    def _joint_solver(self, count: int):
        """IPOPT on ``count`` independent copies of this NLP (see solve_many), built once."""
        if count not in self._joint_solvers:
            x, p = self.problem_definition["x"], self.problem_definition["p"]
            n = x.numel()
            xs = ca.MX.sym("x", n * count)
            ps, lam_f, lam_g = ca.MX.sym("p", p.numel()), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 0)
            copies = ca.vertsplit(xs, list(range(0, n * count + 1, n)))
            values, gradients = zip(*(self.options["grad_f"](c, ps) for c in copies))
            hessian = ca.diagcat(*(self.options["hess_lag"](c, ps, lam_f, lam_g) for c in copies))
            options = dict(self.options,
                           grad_f=ca.Function("grad_f", [xs, ps], [sum(values), ca.vertcat(*gradients)]),
                           hess_lag=ca.Function("hess_lag", [xs, ps, lam_f, lam_g], [hessian]))
            problem = {"x": xs, "p": ps, "f": sum(self._energy(c, ps) for c in copies)}
            self._joint_solvers[count] = ca.nlpsol(f"geodesic_{count}", "ipopt", problem, options)
        return self._joint_solvers[count]

    @cached_property
    def _energy(self) -> ca.Function:
        """(x, p) -> the NLP's objective."""
        return ca.Function("energy", [self.problem_definition["x"], self.problem_definition["p"]],
                           [self.problem_definition["f"]])

    @cached_property
    def solver(self):
        return ca.nlpsol("geodesic", "ipopt", self.problem_definition, self.options)

    @cached_property
    def _warm_solver(self):
        if not self.obstacle_structure[0] and not self.obstacle_structure[1]:
            return self.solver  # the same options
        options = dict(self.options, **{key: IPOPT_OPTIONS[key] for key in OBSTACLE_OPTIONS})
        return ca.nlpsol("geodesic_warm", "ipopt", self.problem_definition, options)

    @cached_property
    def _exact_guess_solver(self):
        options = dict(self.options, **{"ipopt.mu_init": EXACT_GUESS_MU})
        return ca.nlpsol("geodesic_exact_guess", "ipopt", self.problem_definition, options)

    def _parameters(self, start, goal, regularization: float, targets, obstacles,
                    margin: float) -> np.ndarray:
        """The NLP's parameter vector p."""
        targets = np.zeros((3, 2)) if targets is None else np.asarray(targets, dtype=float)
        obstacle_par = np.zeros((4, max(self.obstacle_structure[0], 1)))
        floor = 0.0
        if obstacles is not None:
            obstacle_par[:, :len(obstacles.radii)] = np.vstack([obstacles.centers.T, obstacles.radii])
            floor = obstacles.floor if obstacles.floor is not None else 0.0
        return np.concatenate([start, goal, [regularization], targets.ravel(order="F"),
                               obstacle_par.ravel(order="F"), [floor, margin]])

    def clearances(self, start: np.ndarray, goal: np.ndarray, path: BezierPath, obstacles,
                   margin: float = 0.0) -> np.ndarray:
        """Every clearance condition at the check points of ``path`` (this mesh) less ``margin``
        [m], in the order of the constraint rows (an NLP with obstacles only)."""
        x = path.control[list(self.active)].ravel(order="F")
        params = self._parameters(start, goal, 0.0, None, obstacles, margin)
        return np.asarray(self._clearances(x, params)).ravel()

    def resample(self, path) -> BezierPath:
        """``path`` (any callable path) as a Bezier path on this mesh, interpolating it."""
        s = np.linspace(0.0, 1.0, self.columns)
        return BezierPath.from_samples(path(s), self.degree)


def _point_functions(robot: Robot, metric, active: tuple[int, ...]) -> tuple[ca.Function, ...]:
    """phi = v^T (G + eps I) v at one point, its gradient and its Hessian in (q_a, v), each a
    function of (q_a, q_rest, v, eps)."""
    n, k = robot.dof, len(active)
    q_a, q_rest, v, eps = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k), ca.SX.sym("v", k), ca.SX.sym("eps")
    q = full_configuration(q_a, q_rest, active, n)
    z = ca.vertcat(q_a, v)
    inputs = [q_a, q_rest, v, eps]
    embedding = getattr(metric, "embedding", None)
    if embedding is None:
        q_sym = ca.SX.sym("q", n)
        speed_of = ca.Function("squared_speed", [q_sym, v],
                               [ca.bilin(metric.inner_product_matrix(robot, q_sym, active), v, v)])
        phi = speed_of(q, v) + eps * ca.dot(v, v)
        hess, grad = ca.hessian(phi, z)
    else:
        # phi = |u|^2 + eps |v|^2 with u = J_a v, J the embedding's Jacobian (a forward
        # derivative): the Hessian 2 Du^T Du + 2 sum_i u_i d2u_i, the second part by AD of the
        # sum with the u_i held as weights. The arc length's: 1472 operations instead of 2403.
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
    return (ca.Function("point_value", inputs, [phi]),
            ca.Function("point_gradient", inputs, [grad]),
            ca.Function("point_hessian", inputs, [ca.densify(hess)]))


@cache  # shared by every mesh's and active set's NLP
def _interval_functions(robot: Robot, metric, active: tuple[int, ...], d: int) -> tuple[ca.Function, ...]:
    """One interval's energy h sum_g w_g phi_g, its gradient (k, d + 1) and its Hessian
    (k (d + 1), k (d + 1), upper triangle: the NLP uses no other) in the interval's control
    points c, each a function of (c (k, d + 1), q_rest (n - k, m) at its m = d + QUADRATURE_EXTRA
    Gauss points, eps, h its length). The Hessian is sum_g h w_g B_g^T H_g B_g with B_g the map
    from c to (q_a, v) at point g: per-interval dense blocks, so the NLP's Hessian is a plain sum
    of overlapping blocks. Compiled."""
    value_of, gradient_of, hessian_of = _point_functions(robot, metric, active)
    n, k = robot.dof, len(active)
    m = d + QUADRATURE_EXTRA
    tau, weights = gauss_legendre(m)
    to_points, gradient_sum, hessian_sum = _interval_sums(k, d)
    c, rest = ca.MX.sym("c", k, d + 1), ca.MX.sym("q_rest", n - k, m)
    eps, h = ca.MX.sym("eps"), ca.MX.sym("h")
    q_a, v = to_points(c, h)
    args = (q_a, rest, v, ca.repmat(eps, 1, m))
    energy = h * ca.mtimes(value_of.map(m)(*args), ca.DM(weights))
    inputs = [c, rest, eps, h]
    return compiled(ca.Function("interval_value", inputs, [energy]),
                    ca.Function("interval_gradient", inputs, [gradient_sum(gradient_of.map(m)(*args), h)]),
                    ca.Function("interval_hessian", inputs, [hessian_sum(hessian_of.map(m)(*args), h)]),
                    differentiable=("interval_value",))


def _interval_sums(k: int, d: int) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The linear maps around the Gauss points' functions, written out in scalar operations (the
    Bezier lifts are mostly zeros: generic sparse products of them took 37 % of the Hessian):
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


def _moving_linearly(start, goal, joints, s: np.ndarray):
    """Rows of ``joints`` moving linearly from start to goal, at the columns s (MX)."""
    rows = [start[j] + ca.DM(s).T * (goal[j] - start[j]) for j in joints]
    return ca.vertcat(*rows) if rows else ca.MX(0, len(s))


def _sparse(matrix: np.ndarray) -> ca.DM:
    """A constant matrix with its zeros left out of the sparsity pattern (ca.DM(array) keeps
    them, which makes every product with it look dense to CasADi's derivatives)."""
    return ca.sparsify(ca.DM(matrix))


@cache
def _check_points(intervals: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Value basis (columns, checks) and s of the clearance checks: every mesh node and Gauss
    point (the path there is linear in the control points)."""
    tau, h, columns = gauss_legendre(d)[0], 1.0 / intervals, intervals * d + 1
    value = np.zeros((columns, intervals * d))  # at every Gauss point
    for i in range(intervals):
        value[i * d: i * d + d + 1, i * d: i * d + d] = bezier_basis(d, tau, 0).T
    basis, s_check = [], []
    for i in range(intervals + 1):
        node = np.zeros(columns)
        node[min(i * d, columns - 1)] = 1.0
        basis.append(node)
        s_check.append(i * h)
        if i < intervals:
            basis.extend(value[:, i * d: i * d + d].T)
            s_check.extend((i + tau) * h)
    return np.array(basis).T, np.array(s_check)


@cache  # shared by every mesh's and active set's NLP
def _clearance_functions(robot: Robot, active: tuple[int, ...], n_obstacles: int,
                         with_floor: bool) -> tuple[ca.Function, ca.Function, ca.Function, tuple]:
    """Clearances at one configuration, the structural nonzeros of their Jacobian in q_a, the
    Hessian of lam^T clearances in q_a (compiled), and those nonzeros' (rows, columns): a link's
    spheres do not move with the joints after it, nor (on the youBot) the floor's with joint 1."""
    from .collision import clearances_expr

    n, k = robot.dof, len(active)
    q_a, q_rest = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k)
    obstacles = ca.SX.sym("obstacles", 4, max(n_obstacles, 1))
    floor, margin = ca.SX.sym("floor"), ca.SX.sym("margin")
    q = full_configuration(q_a, q_rest, active, n)
    clear = clearances_expr(robot, q, obstacles, floor, n_obstacles, with_floor, margin)
    lam = ca.SX.sym("lam", clear.shape[0])
    inputs = [q_a, q_rest, ca.vec(obstacles), floor, margin]
    hess = ca.hessian(ca.dot(lam, clear), q_a)[0]
    jac = ca.jacobian(clear, q_a)
    entries = tuple(tuple(e) for e in jac.sparsity().get_triplet())  # hashable: a cache key
    functions = compiled(ca.Function("clearance", inputs, [clear]),
                         ca.Function("clearance_jacobian", inputs, [jac.get_nz(False, slice(None))]),
                         ca.Function("clearance_hessian", inputs + [lam], [ca.densify(hess)]),
                         differentiable=("clearance",))  # the solver's setup asks its reverse mode
    return (*functions, entries)


@cache
def _clearance_maps(k: int, d: int, intervals: int, n_conditions: int,
                    entries: tuple) -> tuple[ca.DM, ca.Sparsity, ca.DM]:
    """:func:`_jacobian_scatter` and :func:`_value_scatter` of a mesh's clearance checks: the
    same for every active set of rows, so built once."""
    check_value = _check_points(intervals, d)[0]
    spread, pattern = _jacobian_scatter(check_value, k, n_conditions, entries)
    return spread, pattern, _value_scatter(check_value, k, _hessian_scatter(k, d, intervals)[1])


def _jacobian_scatter(check_value: np.ndarray, k: int, n_conditions: int,
                      entries: tuple) -> tuple[ca.DM, ca.Sparsity]:
    """The map from the stacked per-check Jacobian nonzeros (at (rows, columns) ``entries`` of
    the n_conditions x k Jacobian in q_a), check after check, to the nonzeros of the clearance
    constraints' Jacobian in vec(control), and its sparsity.

    Constraint (condition i, check c) is row i + n_conditions c; variable (joint a, column m) is
    a + k m; q_a at check c is sum_m control[:, m] check_value[m, c], so that entry is
    check_value[m, c] times the check's d clearance_i / d q_a."""
    columns, checks = check_value.shape
    m, c = np.nonzero(check_value)
    i, a = (np.asarray(e)[None, :] for e in entries)
    per_check = i.shape[1]
    rows, cols, sources, coefs = np.broadcast_arrays(
        i + n_conditions * c[:, None], a + k * m[:, None],
        np.arange(per_check)[None, :] + per_check * c[:, None], check_value[m, c][:, None])
    rows, cols = rows.ravel(), cols.ravel()
    pattern = ca.Sparsity.triplet(n_conditions * checks, k * columns, rows.tolist(), cols.tolist())
    targets = np.searchsorted(_pattern_keys(pattern), cols * pattern.size1() + rows)
    return _sparse_map(targets, sources.ravel(), coefs.ravel(), (pattern.nnz(), per_check * checks)), pattern


def _value_scatter(check_value: np.ndarray, k: int, pattern: ca.Sparsity) -> ca.DM:
    """Map from stacked k x k Hessians in q_a at the checks into the pattern's nonzeros."""
    size, keys_p = pattern.size1(), _pattern_keys(pattern)
    targets, sources, coefs = [], [], []
    for c in range(check_value.shape[1]):
        m = np.flatnonzero(check_value[:, c])
        coef = check_value[m, c]
        a = np.arange(k)
        rows, cols, source, value = np.broadcast_arrays(
            a[:, None, None, None] + k * m[None, None, :, None],          # (a, b, r, t)
            a[None, :, None, None] + k * m[None, None, None, :],
            (a[:, None] + k * (c * k + a[None, :]))[:, :, None, None],
            np.outer(coef, coef)[None, None])
        keep = rows <= cols
        targets.append(np.searchsorted(keys_p, cols[keep] * size + rows[keep]))
        sources.append(source[keep])
        coefs.append(value[keep])
    return _sparse_map(np.concatenate(targets), np.concatenate(sources), np.concatenate(coefs),
                       (pattern.nnz(), k * k * check_value.shape[1]))


def _end_functions(robot: Robot, active: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
    """Tool position p(q_a, q_rest) [m] and the Hessian of lam^T p in q_a, for Cartesian ends."""
    from .kinematics import tool_pose

    n, k = robot.dof, len(active)
    q_a, q_rest, lam = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k), ca.SX.sym("lam", 3)
    q = full_configuration(q_a, q_rest, active, n)
    p = tool_pose(robot, q)[:3, 3]
    hess = ca.hessian(ca.dot(lam, p), q_a)[0]
    return (ca.Function("end_position", [q_a, q_rest], [p]),
            ca.Function("end_hessian", [q_a, q_rest, lam], [ca.densify(hess)]))


def _block_scatter(pattern: ca.Sparsity, offset: int, k: int) -> ca.DM:
    """Map from a dense k x k block at rows and columns offset..offset+k (column-major) into the
    nonzeros of the upper-triangular ``pattern`` (its lower half dropped)."""
    size, keys_p = pattern.size1(), _pattern_keys(pattern)
    rows, cols = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    rows, cols = rows.ravel(order="F"), cols.ravel(order="F")
    keep = rows <= cols
    targets = np.searchsorted(keys_p, (cols[keep] + offset) * size + rows[keep] + offset)
    return _sparse_map(targets, np.flatnonzero(keep), np.ones(keep.sum()), (pattern.nnz(), k * k))


def _sparse_map(targets: np.ndarray, sources: np.ndarray, coefs: np.ndarray,
                shape: tuple[int, int]) -> ca.DM:
    """The sparse matrix with entries coefs at (targets, sources), duplicates summed."""
    keys, inverse = np.unique(sources * shape[0] + targets, return_inverse=True)  # column-major
    data = np.bincount(inverse.ravel(), weights=coefs)
    rows, cols = keys % shape[0], keys // shape[0]
    colind = np.searchsorted(cols, np.arange(shape[1] + 1))
    return ca.DM(ca.Sparsity(shape[0], shape[1], colind.tolist(), rows.tolist()), data)


def _pattern_keys(pattern: ca.Sparsity) -> np.ndarray:
    """col * size + row of each nonzero, in nonzero order (sorted): searchsorted finds a pair."""
    rows, cols = pattern.get_triplet()
    return np.array(cols) * pattern.size1() + np.array(rows)


@cache
def _hessian_scatter(k: int, d: int, intervals: int) -> tuple[ca.DM, ca.Sparsity]:
    """The map from the stacked interval Hessian blocks (m x m, m = k (d + 1), column-major,
    interval after interval) to the nonzeros of the NLP Hessian's upper triangle, and that
    triangle's sparsity pattern.

    Variables are vec(control): variable j is joint j mod k at column j // k, and interval I
    owns the m consecutive variables from k d I. So column j of the pattern holds exactly the
    rows lo_j..j, lo_j the first variable of the earliest interval using j's column: the
    pattern and every entry's place in it follow without sorting."""
    m, size = k * (d + 1), k * (intervals * d + 1)
    column = np.arange(size) // k
    lo = k * d * np.maximum((column - 1) // d, 0)
    counts = np.arange(size) - lo + 1
    colptr = np.concatenate([[0], np.cumsum(counts)])
    rows = np.arange(colptr[-1]) - np.repeat(colptr[:-1] - lo, counts)
    pattern = ca.Sparsity(size, size, colptr.tolist(), rows.tolist())
    l1, l2 = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    upper = (l1 <= l2).ravel(order="F")                      # sources in column-major order
    offset = (k * d * np.arange(intervals))[:, None]
    row, col = offset + l1.ravel(order="F")[upper], offset + l2.ravel(order="F")[upper]
    targets = (colptr[col] + row - lo[col]).ravel()
    sources = (np.arange(intervals)[:, None] * m * m + np.flatnonzero(upper)[None, :]).ravel()
    colind = np.searchsorted(sources, np.arange(intervals * m * m + 1))  # one entry a source at most
    shape = (pattern.nnz(), intervals * m * m)
    return ca.DM(ca.Sparsity(*shape, colind.tolist(), targets.tolist()), ca.DM(np.ones(len(targets)))), pattern


@cache
def build_nlp(robot: Robot, metric, active: tuple[int, ...], intervals: int, degree: int,
              free_ends: tuple[bool, bool] = (False, False),
              obstacles: tuple[int, bool] = (0, False)) -> CollocationNLP:
    """The NLP for this robot, metric, active joints, mesh, Cartesian ends and number of
    obstacles (and floor), built once and then reused for every start, goal and obstacle place."""
    return CollocationNLP(robot, metric, active, intervals, degree, free_ends, obstacles)


@lru_cache(maxsize=16)
def subset_nlp(nlp: CollocationNLP, rows: tuple[int, ...]) -> CollocationNLP:
    """``nlp`` with only the clearance ``rows`` imposed (an active set); the last few are kept."""
    return CollocationNLP(nlp.robot, nlp.metric, nlp.active, nlp.intervals, nlp.degree, nlp.free_ends,
                          nlp.obstacle_structure, rows)
