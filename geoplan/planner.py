"""``plan_path(problem)``: the geodesic by direct collocation, from every initial guess, keeping the best."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from .avoidance import dense_clearance, solve_clear
from .collocation import build_nlp
from .errors import whole_count
from .guesses import at_constant_speed, at_target, point_ik, straight_line_ik, via_point_guesses
from .forked import forked_map
from .kinematics import kinematics
from .measures import PathMeasures, limit_violation, path_measures
from .passages import axis_crossing, limit_passage, plan_through
from .path import BezierPath, joint_linear
from .problem import Problem, checked_problem
from .refinement import Mesh, refine
from .result import SOLVER_NAMES, Clearance, PathPlan, Start

# Relative slack on the energy's lower bound that still counts as reaching it: the collocation's
# discretisation and regularisation leave the paper example's energy 1.3e-15 above |dp|^2.
BOUND_SLACK = 1e-9
TIE_SLACK = 1e-9  # relative: lengths this close are one minimum found twice
# The rounding of the length and energy quadratures (sums of 1600 terms and more) that bound_gap
# adds: the paper example's length came out 2e-16 above sqrt(energy), ur5's energy below the bound.
BOUND_ROUNDING = 1e-14
# A start whose energy is this close to the bound (relative) is refined before it is compared
# with it: near a singularity the problem's mesh leaves the line's path 1e-9 to 1e-5 above it,
# and refined it reaches the bound to within 4 collocation.tolerance (the energy's error is about
# twice the length's), so no other start need be tried.
NEAR_BOUND = 1e-4
# A larger regularisation is continued down to this one (see _polish). It lengthens a path by
# about 40 eps^2 relative; going on to smaller eps costs hundreds of iterations a step.
POLISHED_REGULARIZATION = 1e-6
# Relative rise of the length that a polished solve may show and be kept (see _polish): the
# dense quadrature's own tolerance (measures.QUADRATURE_TOL) and rounding.
POLISH_SLACK = 1e-9
# Cold starts are solved on a mesh this coarse first, then refined (see _run_starts): it finds
# the best minimum as often as finer coarse meshes, for less solver time.
COARSE_INTERVALS = 3
DIRECT_BELOW = 20  # meshes of fewer intervals are solved directly: a coarse stage would not pay
# [rad] coarse solutions this close (every control point) are one minimum: starts that reach
# one minimum differ by rounding (1e-8), distinct minima by tenths of a radian.
SAME_COARSE = 1e-4


def plan_path(problem: Problem, jobs: int = 1) -> PathPlan:
    """The geodesic of ``problem`` by collocation: a PathPlan with status "solved" or "failed"
    (never an exception for numerical failure). Compares nothing and retimes nothing.

    Where the arc-length problem's straight line crosses the axis of its first moving joint, the
    passage turning in place there (geoplan.passages) is planned first; the other starts are
    tried only if it does not reach the line's length. With ``jobs`` > 1 the starts after the
    line's are solved in that many forked processes, to the same result."""
    checked_problem("plan_path: problem", problem)
    whole_count("jobs", jobs)
    nlp = build_nlp(*nlp_structure(problem))
    crossing = axis_crossing(problem, nlp)
    through = None
    if crossing is not None:
        through = plan_through(problem, crossing, lambda half, line: _plan_on(half, nlp, {"straight_line_ik": line}))
        if through is not None and through.path_length_m <= through.straight_line_m * (1 + _bound_slack(problem)):
            return through
    regular = _plan_on(problem, nlp, jobs=jobs)
    if through is None and problem.passages and regular.solved:
        # A half ends on the axis by construction: the rank loss there is no unresolved limit.
        through = limit_passage(problem, regular, lambda half_nlp, path, start, goal, loose: refine(
            half_nlp, path, start, goal, problem.regularization, None, problem.tolerance,
            problem.max_intervals, solve=problem.refine, loose_goal=loose))
        return regular if through is None else through
    if through is None:
        return regular
    starts = through.starts + regular.starts
    if not regular.solved or through.path_length_m < regular.path_length_m:
        return replace(through, starts=starts)
    return replace(regular, starts=starts)


def _plan_on(problem: Problem, nlp, guesses: Mapping | None = None, jobs: int = 1) -> PathPlan:
    """:func:`plan_path` on ``nlp`` from ``guesses`` (paths by name; None: initial_guesses), its
    starts' solves in ``jobs`` processes (see _run_starts)."""
    robot, kin = problem.robot, kinematics(problem.robot)
    p, targets = _seeded_ends(problem, kin)  # the NLP's ends; Cartesian ones seeded by IK
    guesses = initial_guesses(p, nlp) if guesses is None else guesses
    bound = getattr(p.metric, "energy_lower_bound", None)
    unreached = [name for i, (name, q) in enumerate((("start", p.start), ("goal", p.goal)))
                 if p.free_ends[i] and not at_target(kin, q, targets[:, i])]  # the IK left its seed
    bound = bound(robot, p.start, p.goal, p.active) if bound and not unreached else None
    if bound is None and not unreached and np.array_equal(p.start, p.goal):
        bound = 0.0  # at rest: no path's energy is below 0 in any metric, and staying attains it
    runs = _run_starts(p, nlp, guesses, targets, bound, jobs)
    starts = [run.start for run in runs]

    # The shortest in the metric, measured on a dense quadrature: the NLP's own objective sees
    # the path only at the Gauss points and can underrate one that swings between them.
    converged = [i for i, start in enumerate(starts) if start.success]
    pool = converged or range(len(starts))
    lengths = {i: runs[i].measures.metric_length if np.isfinite(runs[i].measures.metric_length) else np.inf
               for i in pool}
    shortest = min(lengths.values())
    # Starts that found the same minimum differ in its length by rounding: keep the first of them.
    best = next(i for i in pool if lengths[i] <= shortest * (1 + TIE_SLACK))
    path, chosen, measured, margin = runs[best].path, starts[best], runs[best].measures, runs[best].margin
    final_eps = p.regularization
    if converged and p.regularization > POLISHED_REGULARIZATION:
        path, final_eps, polished, measured = _polish(nlp, p, path, targets, measured)
        margin = polished or margin
    mesh = Mesh(p.intervals, 0, None)  # not estimated: a failed solve, or obstacles
    certified = None if bound is None else bound_gap(measured.energy, bound)
    if converged and p.obstacles is None and p.refine and certified is not None and certified <= p.tolerance:
        mesh = Mesh(path.intervals, runs[best].rounds, certified, True, "lower_bound")  # nothing to refine
    elif converged and p.obstacles is None:
        # Off the straight line, a path next to a rank loss of the metric approximates a limit
        # that no mesh resolves (refinement.NEAR_SINGULAR); the line itself is smooth there.
        on_line = bound is not None and measured.energy <= bound * (1 + NEAR_BOUND)
        path, mesh = refine(nlp, path, p.start, p.goal, final_eps, targets, p.tolerance, p.max_intervals,
                            solve=p.refine, smooth=on_line)
        if mesh.refinements:
            measured = path_measures(kin, p.metric, p.active, path)
        mesh = replace(mesh, refinements=mesh.refinements + runs[best].rounds)
    start = path(0.0)[0] if p.free_ends[0] else p.start  # a Cartesian end: as the planner chose it
    goal = path(1.0)[0] if p.free_ends[1] else p.goal
    if converged and chosen.solver == "at_rest":
        status, message = "solved", "the goal is the start: the path stays there (energy 0, nothing to solve)"
    elif converged:
        status, message = "solved", f"{SOLVER_NAMES[chosen.solver]}: {chosen.status} from the {chosen.guess} guess"
    else:
        status = "failed"
        message = "IPOPT did not converge from any initial guess: " + ", ".join(
            f"{s.guess}: {s.status}" for s in starts)
        message += "".join(f"; no inverse kinematics reached the {name} position {targets[:, i].round(6).tolist()} m "
                           "within the joint limits: it may be out of the arm's reach"
                           for i, name in enumerate(("start", "goal")) if name in unreached)
    clearance = None
    if p.obstacles is not None:
        clearance = Clearance(p.obstacles, robot.collision_radius, dense_clearance(p, path), *margin)
    p0, p1 = kin.position_many(np.array([start, goal]))
    return PathPlan(
        status=status, message=message, path=path, start=start, goal=goal, chosen=chosen,
        starts=tuple(starts), straight_line_m=float(np.linalg.norm(p1 - p0)),
        path_length_m=measured.end_effector_length,
        sqrt_energy=float(np.sqrt(max(measured.energy, 0.0))),
        max_limit_violation_rad=limit_violation(robot, path),
        regularization=p.regularization, final_regularization=final_eps,
        intervals=p.intervals, degree=p.degree, clearance=clearance, mesh=mesh)


def nlp_structure(problem: Problem) -> tuple:
    """The arguments of collocation.build_nlp for ``problem``: robot, metric, active joints,
    mesh, free ends, (obstacles, floor) and whether inactive joints move. Problems that share
    them share one built NLP."""
    obstacles = ((0, False) if problem.obstacles is None
                 else (len(problem.obstacles.radii), problem.obstacles.floor is not None))
    return (problem.robot, problem.metric, problem.active, problem.intervals, problem.degree,
            problem.free_ends, obstacles, moves_inactive(problem))


def _seeded_ends(problem: Problem, kin) -> tuple[Problem, np.ndarray]:
    """(a working copy of ``problem`` whose Cartesian ends are configurations seeded by inverse
    kinematics, the targets (3, 2) [m] of those ends): the NLP frees their active joints."""
    targets, p = np.zeros((3, 2)), problem
    if p.start_position is not None:
        targets[:, 0] = p.start_position
        p = replace(p, start=point_ik(kin, p.start, p.start_position, p.active))
    if p.goal_position is not None:
        targets[:, 1] = p.goal_position
        p = replace(p, goal=point_ik(kin, p.start, p.goal_position, p.active))
    return p, targets


def _run_starts(p: Problem, nlp, guesses: Mapping, targets, bound, jobs: int = 1) -> list[_Run]:
    """Solve from every guess in turn: a _Run per start tried, in the guesses' order.

    The straight line's IK is solved on the problem's mesh directly: where the metric's bound is
    the line's, it already is the geodesic. Every other (cold) start is first solved on a coarse
    mesh of COARSE_INTERVALS intervals, all of them in one joint solve (see
    CollocationNLP.solve_many), and its solution refined on the problem's mesh, set to constant
    speed first (_refine_start); a start whose coarse solution is one an earlier start reached
    (to SAME_COARSE) takes that start's refined solution instead of solving again.
    Stops once a start reaches the metric's lower ``bound`` on the energy (None: no bound
    applies): no other start can do better. The solves on the problem's mesh after the line's
    are independent: with ``jobs`` > 1 they run in that many forked processes (forked_map), to
    the same results; the ones after a start that reaches the bound are then left out."""
    solve = partial(_solve_start, p, nlp, targets, bound)
    names, runs = list(guesses), []
    if names and names[0] == "straight_line_ik":  # first on its own: it may end the search
        runs.append(solve(("straight_line_ik", guesses[names.pop(0)], None)))
        if runs[-1].reached_bound:
            return runs
    coarse = _coarse_nlp(p) if names else None
    firsts = dict.fromkeys(names)
    if coarse is not None:  # the cold starts' coarse solves, all at once
        resampled = [coarse.resample(guesses[name]) for name in names]
        firsts = dict(zip(names, coarse.solve_many(p.start, p.goal, resampled, p.regularization, targets)))
    twins, seen, fine = {}, [], []  # twins: name -> the index (in runs) of the start it repeats
    for k, (name, first) in enumerate(firsts.items()):
        guess = guesses[name]
        if first is not None and first.success:
            twin = next((i for control, i in seen if np.abs(control - first.path.control).max() <= SAME_COARSE), None)
            if twin is not None:
                twins[name] = twin
                continue
            seen.append((first.path.control, len(runs) + k))
            guess = _refine_start(p, nlp, first.path)
        fine.append((name, guess, first))
    solved = forked_map(solve, fine, jobs)
    for name, first in firsts.items():
        if name in twins:  # the same minimum as an earlier start: its refined solution
            other = runs[twins[name]]
            runs.append(replace(other, start=replace(
                other.start, guess=name, iterations=0, solve_time_s=first.solve_time_s,
                coarse_iterations=first.iterations, same_as=other.start.guess)))
        else:
            runs.append(next(solved))
        if runs[-1].reached_bound:
            break  # the lower bound is reached: no other start can do better
    return runs


@dataclass(frozen=True)
class _Run:
    """One start's outcome: its Start, its solution path, (clearance margin, bound) [m], the
    path's measures, the mesh refinements already made, and whether it reached the bound."""

    start: Start
    path: BezierPath
    margin: tuple[float, float]
    measures: PathMeasures
    rounds: int = 0
    reached_bound: bool = False


def _solve_start(p: Problem, nlp, targets, bound, job: tuple) -> _Run:
    """The solve on the problem's mesh of one start, ``job`` = (its name, its guess, its coarse
    solution or None); see _run_starts."""
    name, guess, first = job
    kin = kinematics(p.robot)
    # The straight line's IK is the geodesic itself where the metric's bound is the line's.
    solution, margin, clearance_bound = solve_clear(nlp, p, guess, p.regularization, targets,
                                                    exact_guess=name == "straight_line_ik" and bound is not None)
    measured = path_measures(kin, p.metric, p.active, solution.path)
    coarse_iterations, coarse_time = (0, 0.0) if first is None else (first.iterations, first.solve_time_s)
    start = Start(name, solution.success, solution.status, solution.iterations,
                  coarse_time + solution.solve_time_s, solution.objective,
                  measured.end_effector_length, coarse_iterations, solver=solution.solver)
    path, rounds = solution.path, 0
    if (solution.success and bound is not None and p.refine and p.obstacles is None
            and p.regularization <= POLISHED_REGULARIZATION  # no polish on the problem's mesh follows
            and bound * (1 + BOUND_SLACK) < measured.energy <= bound * (1 + NEAR_BOUND)):
        # Near the bound: refined, a path on the line's IK may reach it (see NEAR_BOUND).
        path, mesh = refine(nlp, path, p.start, p.goal, p.regularization, targets, p.tolerance, p.max_intervals)
        rounds, measured = mesh.refinements, path_measures(kin, p.metric, p.active, path)
    reached = solution.success and bound is not None and measured.energy <= bound * (1 + _bound_slack(p))
    return _Run(start, path, (margin, clearance_bound), measured, rounds, reached)


def bound_gap(energy: float, bound: float) -> float:
    """sqrt(energy / bound) - 1 + BOUND_ROUNDING: the relative length error of a path of this
    energy at most, since its length is at most sqrt(energy) and the shortest path's at least
    sqrt(bound). Of the dense quadrature's energy, whose length it bounds up to the sums' rounding
    (Cauchy-Schwarz on the same points and weights)."""
    if bound > 0:
        return max(float(np.sqrt(energy / bound)) - 1.0, 0.0) + BOUND_ROUNDING
    return BOUND_ROUNDING if energy <= 0 else np.inf  # a bound of 0: only a path at rest reaches it


def _bound_slack(p: Problem) -> float:
    """The relative slack on the lower bound that counts as reaching it: BOUND_SLACK, or, where
    the mesh is refined (no obstacles), 4 collocation.tolerance when larger (see NEAR_BOUND)."""
    return max(BOUND_SLACK, 4 * p.tolerance) if p.refine and p.obstacles is None else BOUND_SLACK


def _refine_start(p: Problem, nlp, coarse: BezierPath) -> BezierPath:
    """A coarse solution on the problem's mesh, at constant speed in the NLP's metric (a
    geodesic has constant speed, so the solver starts nearer the fine solution: fewer iterations)."""
    samples = at_constant_speed(coarse, p.robot, p.metric, p.active, p.regularization,
                                np.linspace(0.0, 1.0, nlp.columns))
    return nlp.resample(coarse) if samples is None else BezierPath.from_samples(samples, p.degree)


def _coarse_nlp(p: Problem):
    """The coarse mesh's NLP for the cold starts, or None where the problem's mesh is solved
    directly: small meshes (under DIRECT_BELOW intervals), and obstacles (whose refined coarse
    solutions took more iterations and found longer paths)."""
    if p.obstacles is not None or p.intervals < DIRECT_BELOW:
        return None
    return build_nlp(p.robot, p.metric, p.active, COARSE_INTERVALS, p.degree, p.free_ends,
                     moving=moves_inactive(p))


def moves_inactive(problem: Problem) -> bool:
    """Whether a joint the planner does not plan moves (start != goal there): then the metric
    sees its prescribed rate too."""
    inactive = [j for j in range(problem.robot.dof) if j not in problem.active]
    return bool(np.any(problem.start[inactive] != problem.goal[inactive]))


def initial_guesses(problem: Problem, nlp) -> Mapping:
    """The starts, in the order tried, as paths on the NLP's mesh: the straight line's inverse
    kinematics (where it exists), the joint-linear path, and (with multistart) the via points.
    Each but the line is resampled onto the mesh when first looked up: a plan that reaches the
    metric's lower bound from the line never looks at the others."""
    p, kin = problem, kinematics(problem.robot)
    makers = {}
    if np.array_equal(p.start, p.goal):  # the line is a point: staying at the start is exact
        makers["straight_line_ik"] = lambda: BezierPath(np.tile(p.start[:, None], (1, nlp.columns)), p.degree)
    elif (line := straight_line_ik(kin, p.start, p.goal, p.active, np.linspace(0.0, 1.0, nlp.columns))) is not None:
        makers["straight_line_ik"] = lambda: BezierPath.from_samples(line, p.degree)
    paths = {"joint_linear": joint_linear(p.start, p.goal)}
    if p.multistart:
        paths.update(via_point_guesses(p.start, p.goal, p.active, p.robot.lower, p.robot.upper))
    makers.update({name: partial(nlp.resample, path) for name, path in paths.items()})
    return _Made(makers)


class _Made(Mapping):
    """A mapping whose values are made by its ``makers`` (name -> function of no arguments) when
    first looked up, and kept."""

    def __init__(self, makers: dict):
        self._makers, self._made = makers, {}

    def __getitem__(self, name):
        if name not in self._made:
            self._made[name] = self._makers[name]()
        return self._made[name]

    def __iter__(self):
        return iter(self._makers)

    def __len__(self) -> int:
        return len(self._makers)


def _polish(nlp, problem: Problem, path, targets, measured: PathMeasures | None = None) -> tuple:
    """Continue the solution to smaller regularisations, eps / 100 at a time down to
    POLISHED_REGULARIZATION, each solve warm-started from the last: a large eps makes a
    rank-deficient problem well posed but bends the path by O(eps); its limit keeps the choice
    of the least joint motion, and a smaller eps shortens the path. A solve is kept only if it
    does: if its length in the metric on the dense quadrature is at most the last path's, up to
    POLISH_SLACK. Where joint motion costs almost nothing (a rank-3 metric on six joints), a
    solve at a small eps can swing the joints by radians between the NLP's Gauss points, where
    its energy does not see them (a random UR5 problem: objective 0.889, dense energy 1.53, and
    1.013 m against 0.951 m before). ``measured``: the given path's measures (None: taken here).
    Returns the last path kept, its eps, its (margin, clearance bound) [m] (None: no polished
    solve was kept) and its measures."""
    kin, eps, clear = kinematics(problem.robot), problem.regularization, None
    if measured is None:
        measured = path_measures(kin, problem.metric, problem.active, path)
    while eps > POLISHED_REGULARIZATION:
        trial = max(eps / 100, POLISHED_REGULARIZATION)
        solution, *margin = solve_clear(nlp, problem, path, trial, targets, warm=True)
        if not solution.success:
            break
        polished = path_measures(kin, problem.metric, problem.active, solution.path)
        if not polished.metric_length <= measured.metric_length * (1 + POLISH_SLACK):
            break  # longer: it swings between the Gauss points; keep the last
        path, eps, clear, measured = solution.path, trial, tuple(margin), polished
    return path, eps, clear, measured
