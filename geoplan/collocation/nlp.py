"""The collocation NLP of one robot, metric, set of active joints and mesh, and its IPOPT solves.

The transcription: minimise the path energy E = int_0^1 q_a'^T (G(q) + eps I) q_a' ds over C0
piecewise polynomials of degree d on N intervals (uniform, or a refined mesh), with q_a(0) = start and q_a(1) = goal.
The energy is integrated by Gauss-Legendre quadrature with d + QUADRATURE_EXTRA points per
interval (see .energy). The polynomials are written in the Bernstein (Bezier) basis and their
control points carry the joint limits as plain bounds: by the convex hull property the path then
stays inside the limits everywhere, not only at the nodes (slightly conservative where a limit is
active).

eps is a tiny joint-space regularisation that keeps the problem well posed where G is singular
(the end-effector on the joint-1 axis); it is a parameter of the NLP, like start and goal, so one
built NLP serves every problem with the same robot, metric, active joints and mesh.
"""

from __future__ import annotations

import io
import sys
import time
from dataclasses import dataclass, field, replace
from functools import cache, cached_property, lru_cache
from types import SimpleNamespace

import casadi as ca
import numpy as np

from ..collision import link_spheres
from ..compiled import batch_function, native_call, upgraded
from ..path import BezierPath, gauss_legendre, mesh_samples, uniform_mesh
from ..robot import Robot
from .constraints import clearance_functions, end_functions
from .energy import QUADRATURE_EXTRA, interval_functions, moving_linearly
from .interior import box_interior_point
from .newton import BandPattern, NewtonResult, band_solver, projected_newton
from .sparsity import (block_scatter, check_points, clearance_maps, clearance_maps_at, hessian_scatter,
                       sparse_constant, sparse_map)

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-9,
    "ipopt.max_iter": 500,
    "ipopt.bound_relax_factor": 0.0,  # never step outside a joint limit, not even by 1e-8
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-6,            # starts are good guesses: begin near the solution
    # The options below change no iterate that we have seen and make each iteration cheaper.
    "ipopt.mumps_scaling": 0,         # MUMPS's scalings of the KKT matrix
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.fixed_variable_treatment": "make_parameter_nodual",  # the fixed ends' multipliers are unused
    # MUMPS's default 1000 % workspace headroom made every factorization of an obstacle problem's
    # KKT system allocate and clear pages (IPOPT enlarges it if ever too small).
    "ipopt.mumps_mem_percent": 100,
    "ipopt.min_refinement_steps": 0,  # IPOPT still refines a linear solve whose residual is large
    "ipopt.fast_step_computation": "yes",
    # Each barrier problem is solved to 100 mu instead of 10 mu before mu falls (tol, the final
    # test, is unchanged): fewer iterations to the same minima.
    "ipopt.barrier_tol_factor": 100,
    "print_time": False,
    "record_time": True,
    "calc_lam_x": False,              # multipliers are not used: saves a gradient of the graph
    "calc_lam_p": False,
}
# With obstacles the start is not near the solution in its thousands of clearance rows: IPOPT's
# adaptive barrier takes far fewer iterations there than the monotone one from 1e-6. Not from a
# solution at a larger regularisation (solve's ``warm``), where the adaptive barrier stalled.
OBSTACLE_OPTIONS = {"ipopt.mu_strategy": "adaptive"}
EXACT_GUESS_MU = 1e-9  # initial barrier from a guess that already solves the problem (see solve)
EXACT_GUESS_OPTIONS = {"ipopt.mu_init": EXACT_GUESS_MU}
REFINED_OPTIONS = {"ipopt.mu_init": 1e-9, "ipopt.bound_push": 1e-10, "ipopt.bound_frac": 1e-10}
# A re-solve from the solution of nearby rows (an active set grown, a margin raised: see
# avoidance) starts from that solution's multipliers too (solve's ``multipliers``): it reaches
# the same minimum in well under half the iterations (figures in commit 29c583f).
MULTIPLIER_OPTIONS = {"ipopt.warm_start_init_point": "yes"}
# An active set whose rows lie at more than this share of the checks is evaluated at all of them,
# through the mesh's maps (built once): maps of its own cost most of its NLP's build, in every
# process that solves it, and obstacle active sets span most checks (figures in commit 9d5cde6).
EVERY_CHECK = 0.75


@dataclass(frozen=True)
class CollocationSolution:
    """What IPOPT returned: the full-configuration path and the solver's own account."""

    path: BezierPath        # full configuration, inactive joints included
    success: bool
    status: str             # IPOPT's return status, or where Newton's steps solved it "Solve_Succeeded"
    iterations: int         # IPOPT's iterations, or Newton's steps
    solve_time_s: float     # wall time [s], of Newton's attempt too
    objective: float        # discrete energy, regularisation included
    solver: str = "ipopt"   # "newton" where projected Newton steps met IPOPT's test (see .newton)
    # IPOPT's multipliers of the constraint rows, by row (a clearance row's number, the ends'
    # rows -1, -2, ...), where there are any: a re-solve's start (see CollocationNLP.solve)
    multipliers: dict | None = field(default=None, compare=False, repr=False)


class CollocationNLP:
    """The parametric NLP for one robot, metric, set of active joints and mesh (see :func:`build_nlp`).

    The energy is a weighted sum over the quadrature's Gauss points of phi(q, v) =
    v^T (G(q) + eps I) v, each point's (q_a, v) linear in the control points. Its gradient and
    Hessian are assembled from one compiled per-interval function (value, gradient, Hessian in
    the interval's d + 1 control points) mapped over the intervals: the Hessian's nonzeros are
    the sum of these overlapping dense blocks, a fixed sparse map. This costs a fraction of
    CasADi's Hessian of the whole expression, to build and to evaluate.

    Its parameter vector p is (start, goal, eps, targets (3, 2), obstacles (4, m), floor, margin).
    The constraint rows are the Cartesian ends' (3 each) and the clearance rows: condition i
    (a link sphere and an obstacle or the floor) at check point c is row i + n_conditions c, all
    of them or only ``rows`` (an active set, see avoidance.solve_active).
    """

    def __init__(self, robot: Robot, metric, active: tuple[int, ...], intervals: int, degree: int,
                 free_ends: tuple[bool, bool] = (False, False), obstacles: tuple[int, bool] = (0, False),
                 rows: tuple[int, ...] | None = None, moving: bool = False,
                 mesh: tuple[float, ...] | None = None):
        self.robot, self.metric, self.active = robot, metric, tuple(active)
        # The breakpoints (N + 1,) from 0 to 1; None: uniform. Obstacles' proofs need a uniform mesh.
        self.mesh_breaks = mesh
        if mesh is not None and (len(mesh) != intervals + 1 or obstacles != (0, False)):
            raise ValueError("a refined mesh needs intervals + 1 breakpoints and no obstacles")
        self.moving = moving  # inactive joints move (start != goal there): the metric sees their rates
        self.free_ends = tuple(free_ends)
        self.obstacle_structure = tuple(obstacles)
        self.intervals, self.degree = intervals, degree
        self.inactive = tuple(i for i in range(robot.dof) if i not in self.active)
        self.columns = intervals * degree + 1
        n_obstacles, with_floor = self.obstacle_structure
        # (no obstacles: the link spheres, symbolic work of a process's first NLP, are not built)
        self.n_conditions = link_spheres(robot)[1] * (n_obstacles + with_floor) if n_obstacles + with_floor else 0
        self.check_points = len(check_points(intervals, degree)[1]) if self.n_conditions else 0
        every_row = np.arange(self.n_conditions * self.check_points)
        self.rows = every_row if rows is None else np.asarray(rows, dtype=int)
        self.obstacle_constraints = len(self.rows) if self.n_conditions else 0
        sym = self._symbols()
        self._functions: list[ca.Function] = []  # the compiled functions it is built from (superseded)
        energy, grad, energy_hessian = self._energy_terms(sym)
        constraints, jacobians, hessians = self._end_rows(sym)
        for parts, more in zip((constraints, jacobians, hessians), self._clearance_rows(sym, rows is not None)):
            parts.extend(more)
        options = dict(IPOPT_OPTIONS, **(OBSTACLE_OPTIONS if self.n_conditions else {}))
        x, p = sym.x, sym.p
        options["grad_f"] = ca.Function("grad_f", [x, p], [energy, grad])
        options["hess_lag"] = ca.Function("hess_lag", [x, p, sym.lam_f, sym.lam_g],
                                          [sym.lam_f * energy_hessian + sum(hessians)])
        self.problem_definition = {"x": x, "p": p, "f": energy}
        if constraints:
            self.problem_definition["g"] = ca.vertcat(*constraints)
            options["jac_g"] = ca.Function("jac_g", [x, p], [self.problem_definition["g"],
                                                             ca.vertcat(*jacobians)])
        self.options = options
        self._joint_solvers, self._copy_patterns = {}, {}
        lower, upper = robot.lower[list(self.active)], robot.upper[list(self.active)]
        self._lbx = np.repeat(lower[:, None], self.columns, axis=1)
        self._ubx = np.repeat(upper[:, None], self.columns, axis=1)

    def _compiled(self, functions) -> list:
        """``functions`` as compiled as they are now (geoplan.compiled.upgraded), remembered."""
        functions = [upgraded(f) for f in functions]
        self._functions.extend(functions)
        return functions

    def superseded(self) -> bool:
        """Whether a function this NLP was built from has been compiled since (on a machine's
        first use, it was built interpreted while the background compiler built them)."""
        return any(upgraded(f) is not f for f in self._functions)

    def _symbols(self, copies: int = 1) -> SimpleNamespace:
        """The NLP's symbols: variables x = vec(control), parameters p and multipliers; the
        control points of ``copies`` paths side by side (see solve_many)."""
        n, k = self.robot.dof, len(self.active)
        sym = SimpleNamespace(control=ca.MX.sym("control", k, copies * self.columns), start=ca.MX.sym("start", n),
                              goal=ca.MX.sym("goal", n), eps=ca.MX.sym("eps"), targets=ca.MX.sym("targets", 3, 2),
                              obstacles=ca.MX.sym("obstacles", 4, max(self.obstacle_structure[0], 1)),
                              floor=ca.MX.sym("floor"), margin=ca.MX.sym("margin"), lam_f=ca.MX.sym("lam_f"))
        sym.x = ca.vec(sym.control)
        sym.p = ca.vertcat(sym.start, sym.goal, sym.eps, ca.vec(sym.targets), ca.vec(sym.obstacles),
                           sym.floor, sym.margin)
        sym.lam_g = ca.MX.sym("lam_g", 3 * sum(self.free_ends) + self.obstacle_constraints)
        sym.pattern = hessian_scatter(k, self.degree, self.intervals)[1]  # the Hessian's upper triangle
        return sym

    def _energy_terms(self, sym, copies: int = 1) -> tuple:
        """(energy, its gradient in x, its Hessian's upper triangle) from the compiled interval
        functions, each mapped once over the intervals of all ``copies`` (see solve_many)."""
        k, d, intervals = len(self.active), self.degree, self.intervals
        h, s_points = self._gauss_points
        functions = self._compiled(interval_functions(self.robot, self.metric, self.active, d, self.moving))
        value_of, gradient_of, hessian_of, self._interval_terms = functions
        self._interval_value = value_of
        pieces = copies * intervals
        firsts = (np.arange(copies)[:, None] * self.columns + np.arange(intervals)[None, :] * d).ravel()
        blocks = (firsts[:, None] + np.arange(d + 1)[None, :]).ravel()
        inactive = moving_linearly(sym.start, sym.goal, self.inactive, s_points.ravel())
        args = (sym.control[:, blocks.tolist()], ca.repmat(inactive, 1, copies),
                ca.repmat(sym.eps, 1, pieces), ca.DM(np.tile(h, copies)[None, :]))
        if self.moving:
            rest = list(self.inactive)
            args += (ca.repmat(sym.goal[rest] - sym.start[rest], 1, pieces),)
        energy = ca.sum2(value_of.map(pieces)(*args))
        # Each interval's gradient (k, d + 1) added into the control columns it uses.
        gather = sparse_map(blocks, np.arange(len(blocks)), np.ones(len(blocks)), (copies * self.columns, len(blocks)))
        grad = ca.vec(ca.mtimes(gradient_of.map(pieces)(*args), gather.T))
        scatter, pattern = hessian_scatter(k, d, intervals)
        if copies > 1:  # block-diagonal: copy after copy, in the nonzeros' column-major order too
            scatter, pattern = ca.diagcat(*[scatter] * copies), ca.diagcat(*[pattern] * copies)
        hess = ca.MX(pattern, ca.mtimes(scatter, ca.vec(hessian_of.map(pieces)(*args))))
        return energy, grad, hess

    @cached_property
    def _gauss_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(the intervals' lengths (N,), the energy quadrature's points s (N, d + QUADRATURE_EXTRA))."""
        mesh = self.mesh
        h = np.diff(mesh)
        return h, mesh[:-1, None] + h[:, None] * gauss_legendre(self.degree + QUADRATURE_EXTRA)[0][None, :]

    def _end_rows(self, sym) -> tuple[list, list, list]:
        """(constraints, Jacobians, Hessian terms) of the free ends: each puts the tool at its target."""
        k = len(self.active)
        constraints, jacobians, hessians = [], [], []
        if not any(self.free_ends):
            return constraints, jacobians, hessians
        end_position, end_hessian = self._compiled(end_functions(self.robot, self.active))
        for end, (column, fixed) in enumerate(((0, sym.start), (self.columns - 1, sym.goal))):
            if not self.free_ends[end]:
                continue
            rest_end = fixed[list(self.inactive)] if self.inactive else ca.MX(0, 1)
            constraints.append(end_position(sym.control[:, column], rest_end) - sym.targets[:, end])
            jacobians.append(ca.jacobian(constraints[-1], sym.x))
            lam = sym.lam_g[3 * (len(constraints) - 1): 3 * len(constraints)]
            block = end_hessian(sym.control[:, column], rest_end, lam)
            hessians.append(ca.MX(sym.pattern, ca.mtimes(block_scatter(sym.pattern, k * column, k), ca.vec(block))))
        return constraints, jacobians, hessians

    def _clearance_rows(self, sym, subset: bool) -> tuple[list, list, list]:
        """(constraints, Jacobians, Hessian terms) of the clearance rows imposed, at every mesh
        node and Gauss point (``subset``: only ``self.rows``, evaluated at the checks that hold
        them); the whole NLP also sets ``_clearances``, all of them."""
        if not self.n_conditions:
            return [], [], []
        k, d, intervals, n_conditions = len(self.active), self.degree, self.intervals, self.n_conditions
        *functions, entries = clearance_functions(self.robot, self.active, *self.obstacle_structure)
        clear_value, clear_jacobian, clear_hessian = self._compiled(functions)
        check_value, s_check = check_points(intervals, d)
        checks = np.unique(self.rows // n_conditions) if subset else np.arange(len(s_check))
        m = len(checks)
        if not m:
            return [], [], []
        if m > EVERY_CHECK * len(s_check):  # evaluated at every check: the mesh's maps, built once
            checks, m = np.arange(len(s_check)), len(s_check)
        q_check = ca.mtimes(sym.control, _check_basis(intervals, d, tuple(checks.tolist())))
        rest_check = moving_linearly(sym.start, sym.goal, self.inactive, s_check[checks])
        shared = (ca.repmat(ca.vec(sym.obstacles), 1, m), ca.repmat(sym.floor, 1, m), ca.repmat(sym.margin, 1, m))
        values = ca.vec(clear_value.map(m)(q_check, rest_check, *shared))
        if not subset:
            self._clearances = ca.Function("clearances", [sym.x, sym.p], [values])
        if m == len(s_check):
            spread, jacobian_pattern, value_scatter = clearance_maps(k, d, intervals, n_conditions, entries)
        else:
            spread, jacobian_pattern, value_scatter = clearance_maps_at(
                check_value[:, checks], k, n_conditions, entries, sym.pattern)
        per_check = clear_jacobian.map(m)(q_check, rest_check, *shared)
        jacobian = ca.MX(jacobian_pattern, ca.mtimes(spread, ca.vec(per_check)))
        lam = sym.lam_g[3 * sum(self.free_ends):]
        if subset:  # the rows, numbered at the checks evaluated; the other rows' multipliers are 0
            local = (self.rows % n_conditions + n_conditions * np.searchsorted(checks, self.rows // n_conditions))
            kept = local.tolist()
            lam = ca.mtimes(sparse_map(local, np.arange(len(kept)), np.ones(len(kept)),
                                       (n_conditions * m, len(kept))), lam)
        blocks = clear_hessian.map(m)(q_check, rest_check, *shared, ca.reshape(lam, n_conditions, m))
        hessian = ca.MX(sym.pattern, ca.mtimes(value_scatter, ca.vec(blocks)))
        return ([values[kept] if subset else values], [jacobian[kept, :] if subset else jacobian], [hessian])

    def solve(self, start: np.ndarray, goal: np.ndarray, guess: BezierPath,
              regularization: float, targets: np.ndarray | None = None,
              obstacles=None, margin: float = 0.0, exact_guess: bool = False,
              warm: bool = False, refined: bool = False, loose_goal: int | None = None,
              multipliers: dict | None = None) -> CollocationSolution:
        """Solve from ``guess`` (a path of this mesh's intervals and degree) [rad].

        A free end (see ``free_ends``) ignores the active joints of its configuration and puts
        the tool at its column of ``targets`` (3, 2) [m] instead; its inactive joints stay given.
        ``obstacles`` (a collision.Obstacles of this NLP's structure) must clear every link sphere
        by ``margin`` [m] at every mesh node and Gauss point. ``exact_guess``: the guess solves
        the problem up to rounding (the straight line's IK, for arc length), so IPOPT's barrier
        starts at EXACT_GUESS_MU instead of 1e-6 (fewer iterations).
        ``warm``: the guess is the solution of a nearby problem (a larger regularisation), so the
        monotone barrier serves obstacle NLPs too (see OBSTACLE_OPTIONS). ``refined``: the guess
        is a solution on a coarser mesh, split (see REFINED_OPTIONS). ``loose_goal``: a joint
        whose goal value is free within its limits (the others' are the goal's).
        An NLP without constraint rows is solved by IPOPT's method on the box (see .interior),
        from a guess of these three kinds by projected Newton steps (see .newton) first; IPOPT
        solves where they do not converge.
        ``multipliers``: where ``guess`` is the solution of this NLP with other clearance rows or
        another margin, its CollocationSolution.multipliers: IPOPT starts from them (rows they
        lack at 0; see MULTIPLIER_OPTIONS), unless one of the three flags above is set.
        """
        rows = self._row_keys
        start_multipliers = multipliers is not None and bool(rows) and not (exact_guess or refined or warm)
        solver = (self._exact_guess_solver if exact_guess else self._refined_solver if refined
                  else self._warm_solver if warm else self._multiplier_solver if start_multipliers
                  else self.solver)
        a = list(self.active)
        lbx, ubx = self._bounds(start, goal)
        if loose_goal is not None:
            row = a.index(loose_goal)
            lbx[row, -1], ubx[row, -1] = self.robot.lower[loose_goal], self.robot.upper[loose_goal]
        x0 = np.clip(guess.control[a], lbx, ubx).ravel(order="F")
        lbx, ubx = lbx.ravel(order="F"), ubx.ravel(order="F")
        attempts_time = 0.0
        if "g" not in self.problem_definition:  # box constraints only
            # a guess near the solution: Newton's steps first (see .newton); then IPOPT's
            # method on the box (see .interior), with the options of the IPOPT it stands for
            clock = time.perf_counter()
            box = self._box_terms(start, goal, regularization)
            variant = EXACT_GUESS_OPTIONS if exact_guess else REFINED_OPTIONS if refined else {}
            options = dict(self.options, **variant)
            methods = [("newton", self._newton)] if exact_guess or refined or warm else []
            for name, method in methods + [("interior_point", self._interior_point)]:
                found = method(box, x0, lbx, ubx, options)
                if found is not None:
                    return self._solution(found.x, start, goal, guess, _found_stats(found, name, clock),
                                          found.objective)
            attempts_time = time.perf_counter() - clock
        ends = 3 * sum(self.free_ends)
        params = self._parameters(start, goal, regularization, targets, obstacles, margin)
        lbg = np.zeros(ends + self.obstacle_constraints)
        ubg = np.concatenate([np.zeros(ends), np.full(self.obstacle_constraints, np.inf)])
        warm_start = {"lam_g0": [multipliers.get(row, 0.0) for row in rows]} if start_multipliers else {}
        out, stats = self._call(solver, x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm_start)
        stats = dict(stats, t_wall_total=stats["t_wall_total"] + attempts_time)  # the box solvers' attempts too
        solution = self._solution(np.asarray(out["x"]).ravel(), start, goal, guess, stats, float(out["f"]))
        if not rows:
            return solution
        return replace(solution, multipliers=dict(zip(rows, np.asarray(out["lam_g"]).ravel().tolist())))

    def solve_many(self, start: np.ndarray, goal: np.ndarray, guesses: list, regularization: float,
                   targets: np.ndarray | None = None) -> list[CollocationSolution]:
        """Solve from each of ``guesses`` at once: one solve of the NLP of as many independent
        copies (their Hessian block-diagonal), sharing the solver's work per iteration: the box
        interior point (.interior), else IPOPT. The copies share its step lengths, barrier and
        status, so each may end in another local minimum than its own solve would (as often
        lower as higher: the planner finds the best minimum known as often as with separate
        solves). Every solution reports the shared status and iterations and an equal share of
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
        clock = time.perf_counter()
        found = self._interior_point(self._box_terms(start, goal, regularization, count), x0, lower, upper,
                                     self.options)
        if found is not None:
            x, stats = found.x, _found_stats(found, "interior_point", clock)
        else:
            out, stats = self._call(self._joint_solver(count), x0=x0, p=params, lbx=lower, ubx=upper)
            if not stats["success"]:
                return one_by_one()
            x = np.asarray(out["x"])
            stats = dict(stats, t_wall_total=stats["t_wall_total"] + time.perf_counter() - clock)
        share = dict(stats, t_wall_total=stats["t_wall_total"] / count)
        blocks = x.reshape(count, -1)
        energies = np.asarray(self._energy.map(count)(blocks.T, params)).ravel()
        return [self._solution(x, start, goal, guess, share, float(energy))
                for x, guess, energy in zip(blocks, guesses, energies)]

    def _newton(self, box: tuple | None, x0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                options: dict) -> NewtonResult | None:
        """Projected Newton steps from ``x0`` (vec of the active joints' control points) on the
        box [lbx, ubx], to IPOPT's tolerance (see .newton), or None; without constraint rows,
        and where the interval functions are compiled (``box``, the _box_terms, not None)."""
        if box is None:
            return None
        terms, _, pattern, band_solve = box
        return projected_newton(terms, pattern, x0, lbx, ubx, options["ipopt.tol"], band_solve)

    def _interior_point(self, box: tuple | None, x0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                        options: dict) -> NewtonResult | None:
        """IPOPT's method with ``options`` on the box [lbx, ubx] (see .interior) from ``x0``, on
        ``box``, the _box_terms (of one path, or of copies side by side: see solve_many), or None;
        where the interval functions are compiled."""
        return None if box is None else box_interior_point(*box[:3], x0, lbx, ubx, box[3], options)

    def _box_terms(self, start: np.ndarray, goal: np.ndarray, eps: float, copies: int = 1) -> tuple | None:
        """(terms, value, the Hessian's BandPattern, the band solver) of the energy of ``copies``
        paths side by side: ``terms(x)`` its value, gradient and Hessian entries, ``value(x)``
        the value alone; None where the interval functions are interpreted."""
        if self._newton_layout is None:
            return None
        terms_of, band_solve, (windows, pattern, upper) = self._newton_layout
        size = len(self.active) * self.columns
        if copies > 1:
            windows = np.concatenate([windows + size * copy for copy in range(copies)])
            pattern = self._copies_pattern(copies)
        lower, width = self.mesh[:-1], self._gauss_points[0]
        shared = self.interval_inputs(start, goal, np.tile(lower, copies), np.tile(width, copies), eps)
        value_of, size = batch_function(self._interval_value), size * copies

        def terms(x):
            # each interval's control points (intervals, k (d + 1)), column-major
            energy, gradient, hessian = terms_of(x[windows], *shared)
            return (float(energy.sum()), np.bincount(windows.ravel(), gradient.ravel(), size),
                    hessian[:, upper].ravel())

        def value(x):
            return float(value_of(x[windows], *shared)[0].sum())

        return terms, value, pattern, band_solve

    def _copies_pattern(self, copies: int) -> BandPattern:
        """The BandPattern of ``copies`` block-diagonal copies of the Hessian, made once."""
        if copies not in self._copy_patterns:
            pattern, size = self._newton_layout[2][1], len(self.active) * self.columns
            self._copy_patterns[copies] = BandPattern(
                np.concatenate([pattern.rows + size * copy for copy in range(copies)]),
                np.concatenate([pattern.cols + size * copy for copy in range(copies)]))
        return self._copy_patterns[copies]

    def interval_inputs(self, start: np.ndarray, goal: np.ndarray, lower: np.ndarray, width: np.ndarray,
                        eps: float) -> list[np.ndarray]:
        """The interval functions' batch inputs after the control points (see
        .energy.interval_functions, compiled.batch_function), one row per interval [lower, lower +
        width]: the inactive joints, moving linearly from ``start`` to ``goal``, at its Gauss
        points, eps, the width, and where they move, their rates."""
        inactive = list(self.inactive)
        s = lower[:, None] + width[:, None] * gauss_legendre(self.degree + QUADRATURE_EXTRA)[0][None, :]
        rest = start[inactive, None, None] + (goal - start)[inactive, None, None] * s[None]  # (n - k, N, m)
        inputs = [rest.transpose(1, 2, 0).reshape(len(width), -1), np.array([eps]), width[:, None]]
        if self.moving:
            inputs.append((goal - start)[inactive])
        return inputs

    @cached_property
    def _newton_layout(self) -> tuple[object, object, tuple[np.ndarray, ...]] | None:
        """(the interval terms' batch call, the band solver of their library, (each interval's
        variables (intervals, k (d + 1)), the BandPattern of the Hessian blocks' upper-triangle
        entries, and those entries' mask in a column-major block)); None where
        they are interpreted."""
        native = native_call(self._interval_terms)
        if native is None:
            return None
        k, d, intervals = len(self.active), self.degree, self.intervals
        m = k * (d + 1)
        windows = k * d * np.arange(intervals)[:, None] + np.arange(m)[None, :]
        l1, l2 = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        upper = (l1 <= l2).ravel(order="F")
        rows = windows[:, l1.ravel(order="F")[upper]].ravel()
        cols = windows[:, l2.ravel(order="F")[upper]].ravel()
        return (batch_function(self._interval_terms), band_solver(native),
                (windows, BandPattern(rows, cols), upper))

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
        # CasADi writes through sys.stderr. Swapped inside try (not contextlib.redirect_stderr,
        # whose __enter__ a Ctrl-C can interrupt after the swap and before the with block, and
        # so leave sys.stderr on the buffer: the "interrupted" line was then lost, seen once in CI).
        said, stderr = io.StringIO(), sys.stderr
        try:
            sys.stderr = said
            out = solver(**arguments)
        finally:
            sys.stderr = stderr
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
        # the inactive joints linear in s: a Bezier piece's control points are then its values at
        # the control points' s (evenly spaced within each interval, which a refined mesh is not)
        s = mesh_samples(self.mesh, self.degree)
        for j in self.inactive:
            control[j] = start[j] + (goal[j] - start[j]) * s
        if not np.all(np.isfinite(control)):  # a diverged iterate: keep a finite path
            control = guess.control.copy()
        return CollocationSolution(
            path=BezierPath(control, self.degree, None if self.mesh_breaks is None else self.mesh),
            success=bool(stats["success"]),
            status=str(stats["return_status"]),
            solver=stats.get("solver", "ipopt"),
            iterations=int(stats["iter_count"]),
            solve_time_s=float(stats["t_wall_total"]),
            objective=objective,
        )

    def _joint_solver(self, count: int):
        """IPOPT on ``count`` independent copies of this NLP (see solve_many), built once: its
        interval functions are mapped once over all the copies' intervals."""
        if count not in self._joint_solvers:
            sym = self._symbols(count)
            energy, grad, hessian = self._energy_terms(sym, count)
            x, p = sym.x, sym.p
            options = dict(self.options,
                           grad_f=ca.Function("grad_f", [x, p], [energy, grad]),
                           hess_lag=ca.Function("hess_lag", [x, p, sym.lam_f, sym.lam_g], [sym.lam_f * hessian]))
            problem = {"x": x, "p": p, "f": energy}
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

    def _variant(self, name: str, options: dict):
        """IPOPT on this NLP with ``options`` over its own."""
        return ca.nlpsol(f"geodesic_{name}", "ipopt", self.problem_definition, dict(self.options, **options))

    @cached_property
    def _warm_solver(self):
        if not self.obstacle_structure[0] and not self.obstacle_structure[1]:
            return self.solver  # the same options
        return self._variant("warm", {key: IPOPT_OPTIONS[key] for key in OBSTACLE_OPTIONS})

    @cached_property
    def _row_keys(self) -> list[int]:
        """The constraint rows in order, as CollocationSolution.multipliers names them."""
        ends = list(range(-1, -3 * sum(self.free_ends) - 1, -1))
        return ends + (self.rows.tolist() if self.obstacle_constraints else [])

    @cached_property
    def _multiplier_solver(self):
        """For a guess that is a solution with nearby rows, from its multipliers (see solve)."""
        return self._variant("multipliers", MULTIPLIER_OPTIONS)

    @cached_property
    def _refined_solver(self):
        """For a guess that is the solution on a coarser mesh, split: the barrier starts small
        and the guess is kept where it is, at its limits too (IPOPT's default pushes it 1 %
        into the box, which undoes the warm start)."""
        return self._variant("refined", REFINED_OPTIONS)

    @cached_property
    def _exact_guess_solver(self):
        return self._variant("exact_guess", EXACT_GUESS_OPTIONS)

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
        [m], in the order of the constraint rows (the whole NLP with obstacles, not an active
        set's, which evaluates only its own rows)."""
        x = path.control[list(self.active)].ravel(order="F")
        params = self._parameters(start, goal, 0.0, None, obstacles, margin)
        return np.asarray(self._clearances(x, params)).ravel()

    @property
    def mesh(self) -> np.ndarray:
        """The breakpoints (N + 1,) [unit s]."""
        return uniform_mesh(self.intervals) if self.mesh_breaks is None else np.asarray(self.mesh_breaks)

    def resample(self, path) -> BezierPath:
        """``path`` (any callable path) as a Bezier path on this mesh, interpolating it."""
        return BezierPath.from_samples(path(mesh_samples(self.mesh, self.degree)), self.degree,
                                       self.mesh_breaks)


def build_nlp(robot: Robot, metric, active: tuple[int, ...], intervals: int, degree: int,
              free_ends: tuple[bool, bool] = (False, False),
              obstacles: tuple[int, bool] = (0, False), moving: bool = False,
              mesh: tuple[float, ...] | None = None) -> CollocationNLP:
    """The NLP for this robot, metric, active joints, mesh (``intervals``, uniform, or the
    breakpoints ``mesh``), Cartesian ends, number of obstacles (and floor) and whether inactive
    joints move, built once and then reused for every start, goal and obstacle place; built
    again once, where it was built interpreted and its functions have been compiled since."""
    structure = (robot, metric, active, intervals, degree, free_ends, obstacles, moving, mesh)
    nlp = _built_nlp(*structure)
    if nlp.superseded():
        _built_nlp.cache_clear()  # the others were built in the same minutes: interpreted too
        nlp = _built_nlp(*structure)
    return nlp


def _found_stats(found: NewtonResult, solver: str, clock: float) -> dict:
    """The solve statistics, as IPOPT's read, of ``solver``'s converged ``found``, timed from ``clock``."""
    return {"success": True, "return_status": found.status, "iter_count": found.steps,
            "t_wall_total": time.perf_counter() - clock, "solver": solver}


@cache
def _built_nlp(robot, metric, active, intervals, degree, free_ends, obstacles, moving, mesh) -> CollocationNLP:
    return CollocationNLP(robot, metric, active, intervals, degree, free_ends, obstacles, moving=moving,
                          mesh=mesh)


build_nlp.cache_clear = _built_nlp.cache_clear  # as when build_nlp itself was the cached function


@lru_cache(maxsize=64)
def _check_basis(intervals: int, degree: int, checks: tuple[int, ...]) -> ca.DM:
    """The map (columns, len(checks)) from the control points to the path at those checks."""
    return sparse_constant(check_points(intervals, degree)[0][:, list(checks)])


@lru_cache(maxsize=16)
def subset_nlp(nlp: CollocationNLP, rows: tuple[int, ...]) -> CollocationNLP:
    """``nlp`` with only the clearance ``rows`` imposed (an active set); the last few are kept."""
    return CollocationNLP(nlp.robot, nlp.metric, nlp.active, nlp.intervals, nlp.degree, nlp.free_ends,
                          nlp.obstacle_structure, rows, nlp.moving)
