"""``plan(problem)``: the geodesic by direct collocation, from every initial guess, keeping the best."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .collocation import build_nlp, subset_nlp
from .compare import compare_methods
from .dynamics import dynamics
from .guesses import at_constant_speed, point_ik, straight_line_ik, via_point_guesses
from .kinematics import kinematics
from .measures import dense_samples, limit_excess, limit_violation, path_measures
from .path import BezierPath, joint_linear
from .problem import Problem
from .result import Result, Start
from .timing import Trajectory, retime


# Relative slack on the energy's lower bound that still counts as reaching it: the collocation's
# discretisation and regularisation leave the paper example's energy 1.3e-15 above |dp|^2.
BOUND_SLACK = 1e-9
TIE_SLACK = 1e-9  # relative: lengths this close are one minimum found twice
# A larger regularisation is continued down to this one (see _polish). It lengthens a path by
# about 40 eps^2 relative (4.6e-11 on youbot_grasp_point). Continuing on to 1e-8 took 100-400
# iterations a step on random 5-joint youBot problems at 50 intervals, 3.7 times the planning.
POLISHED_REGULARIZATION = 1e-6
# Cold starts are solved on this mesh first, then refined (see _run_starts). On 300 random youBot
# problems 3 intervals reached the best minimum known (the least of 3, 4, 5 and 8 intervals') in
# 201, 5 in 204, with mean excesses 3.0e-4 and 3.2e-4, for 18 % less IPOPT time.
COARSE_INTERVALS = 3
DIRECT_BELOW = 20  # meshes of fewer intervals are solved directly: a coarse stage would not pay
# [rad] coarse solutions this close (every control point) are one minimum: on 200 random youBot
# problems, pairs of starts reaching one minimum differed by <= 1e-8 (solved jointly; <= 1e-6
# solved one by one), distinct ones by >= 0.38.
SAME_COARSE = 1e-4


def plan(problem: Problem) -> Result:
    """Plan the geodesic of ``problem``: a Result with status "solved" or "failed", never an exception."""
    p = problem
    robot, kin = p.robot, kinematics(p.robot)
    structure = (0, False) if p.obstacles is None else (len(p.obstacles.radii), p.obstacles.floor is not None)
    nlp = build_nlp(robot, p.metric, p.active, p.intervals, p.degree, p.free_ends, structure)
    targets = np.zeros((3, 2))
    if p.start_position is not None:  # Cartesian ends: seed their configurations by IK
        targets[:, 0] = p.start_position
        p = replace(p, start=point_ik(kin, p.start, p.start_position, p.active))
    if p.goal_position is not None:
        targets[:, 1] = p.goal_position
        p = replace(p, goal=point_ik(kin, p.start, p.goal_position, p.active))

    guesses = initial_guesses(p, nlp)
    bound = getattr(p.metric, "energy_lower_bound", None)
    seeded = [np.linalg.norm(np.asarray(kin.position(q)).ravel() - targets[:, i]) < 1e-9
              for i, q in enumerate((p.start, p.goal)) if p.free_ends[i]]
    bound = bound(robot, p.start, p.goal, p.active) if bound and all(seeded) else None
    starts, paths, margins, measures = _run_starts(p, nlp, guesses, targets, bound)

    # The shortest in the metric, measured on a dense quadrature: the NLP's own objective sees
    # the path only at the Gauss points and can underrate one that swings between them.
    converged = [i for i, start in enumerate(starts) if start.success]
    pool = converged or range(len(starts))
    lengths = {i: measures[i].metric_length if np.isfinite(measures[i].metric_length) else np.inf
               for i in pool}
    shortest = min(lengths.values())
    # Starts that found the same minimum differ in its length by rounding: keep the first of them.
    best = next(i for i in pool if lengths[i] <= shortest * (1 + TIE_SLACK))
    path, chosen, measured = paths[best], starts[best], measures[best]
    final_eps = p.regularization
    if converged and p.regularization > POLISHED_REGULARIZATION:
        path, final_eps = _polish(nlp, p, path, targets)
        measured = path_measures(kin, p.metric, p.active, path)
    if any(p.free_ends):  # the planner chose these: every later stage uses them
        p = replace(p, start=path(0.0)[0], goal=path(1.0)[0])
    p = replace(p, final_regularization=final_eps)
    obstacle_block = None
    if p.obstacles is not None:
        obstacle_block = {"count": len(p.obstacles.radii), "floor_m": p.obstacles.floor,
                          "spheres": [{"center_m": c.tolist(), "radius_m": float(r)}
                                      for c, r in zip(p.obstacles.centers, p.obstacles.radii)],
                          "min_clearance_m": dense_clearance(p, path), "margin_m": margins[best],
                          "collision_radius_m": robot.collision_radius}
    if converged:
        status, message = "solved", f"IPOPT: {chosen.status} from the {chosen.guess} guess"
    else:
        status = "failed"
        message = "IPOPT did not converge from any initial guess: " + ", ".join(
            f"{s.guess}: {s.status}" for s in starts)

    p0 = np.asarray(kin.position(p.start)).ravel()
    p1 = np.asarray(kin.position(p.goal)).ravel()
    result = Result(
        problem=p,
        status=status,
        message=message,
        path=path,
        chosen=chosen,
        starts=tuple(starts),
        straight_line_m=float(np.linalg.norm(p1 - p0)),
        path_length_m=measured.end_effector_length,
        sqrt_energy=float(np.sqrt(max(measured.energy, 0.0))),
        max_limit_violation_rad=limit_violation(robot, path),
    )
    methods, others = compare_methods(p, result)
    extras, trajectory = {"methods": methods}, None
    if obstacle_block is not None:
        extras["obstacles"] = obstacle_block
        if result.solved and obstacle_block["min_clearance_m"] < 0:
            result = replace(result, status="failed", message=(
                f"a link sphere enters an obstacle by {-obstacle_block['min_clearance_m']:.3g} m "
                "on the dense check"))
    if p.timing is not None:
        trajectory = retime_problem_path(p, path)
        extras["timing"] = trajectory.summary()
        for name, other in others.items():
            methods[name]["duration_s"] = retime_problem_path(p, other).duration_s
        methods["collocation"]["duration_s"] = trajectory.duration_s
        if result.solved and not trajectory.solved:
            status, message = "failed", f"retiming failed: {trajectory.message}"
            result = replace(result, status=status, message=message)
        if trajectory.solved:  # it follows a spline within timing.path_tolerance: check it too
            excess, gap = trajectory_checks(p, trajectory)
            extras["timing"]["max_limit_violation_rad"] = excess
            if gap is not None:
                obstacle_block["trajectory_min_clearance_m"] = gap
            if result.solved and gap is not None and gap < 0:
                result = replace(result, status="failed", message=(
                    f"the retimed trajectory, within {trajectory.path_tolerance_rad:g} rad of the path "
                    f"(timing.path_tolerance), brings a link sphere {-gap:.3g} m into an obstacle"))
    return replace(result, extras=extras, alternatives=others, trajectory=trajectory)


def _run_starts(p: Problem, nlp, guesses: dict, targets, bound) -> tuple[list, list, list, list]:
    """Solve from every guess in turn: (starts, paths, clearance margins, path measures).

    The straight line's IK is solved on the problem's mesh directly: where the metric's bound is
    the line's, it already is the geodesic. Every other (cold) start is first solved on a coarse
    mesh of COARSE_INTERVALS intervals, all of them in one joint IPOPT solve (on 60 random
    problems 12 ms instead of 20 ms for the seven; see CollocationNLP.solve_many), and its
    solution refined on the problem's mesh, set to constant speed first (_refine_start); a start
    whose coarse solution is one an earlier start reached (to SAME_COARSE) takes that start's
    refined solution instead of solving again.
    Stops once a start reaches the metric's lower ``bound`` on the energy (None: no bound
    applies): no other start can do better."""
    kin = kinematics(p.robot)
    starts, paths, margins, measures, seen, firsts = [], [], [], [], [], {}
    for name, guess in guesses.items():
        first, twin = None, None
        coarse = _coarse_nlp(p) if name != "straight_line_ik" else None  # built once, when needed
        if coarse is not None:
            if name not in firsts:  # the cold starts' coarse solves, all at once
                cold = [other for other in guesses if other != "straight_line_ik"]
                resampled = [coarse.resample(guesses[other]) for other in cold]
                firsts = dict(zip(cold, coarse.solve_many(p.start, p.goal, resampled, p.regularization, targets)))
            first = firsts[name]
            if first.success:
                twin = next((i for control, i in seen
                             if np.abs(control - first.path.control).max() <= SAME_COARSE), None)
                if twin is None:
                    seen.append((first.path.control, len(starts)))
                    guess = _refine_start(p, nlp, first.path)
        coarse_iterations = first.iterations if first is not None else 0
        coarse_time = first.solve_time_s if first is not None else 0.0
        if twin is not None:  # the same minimum as an earlier start: its refined solution
            other = starts[twin]
            starts.append(replace(other, guess=name, iterations=0, solve_time_s=coarse_time,
                                  coarse_iterations=coarse_iterations, same_as=other.guess))
            paths.append(paths[twin])
            margins.append(margins[twin])
            measures.append(measures[twin])
            continue
        # The straight line's IK is the geodesic itself where the metric's bound is the line's.
        solution, margin = _solve_clear(nlp, p, guess, p.regularization, targets,
                                        exact_guess=name == "straight_line_ik" and bound is not None)
        measures.append(path_measures(kin, p.metric, p.active, solution.path))
        starts.append(Start(name, solution.success, solution.status, solution.iterations,
                            coarse_time + solution.solve_time_s, solution.objective,
                            measures[-1].end_effector_length, coarse_iterations))
        paths.append(solution.path)
        margins.append(margin)
        if (solution.success and bound is not None
                and measures[-1].energy <= bound * (1 + BOUND_SLACK)):
            break  # the lower bound is reached: no other start can do better
    return starts, paths, margins, measures


def _refine_start(p: Problem, nlp, coarse: BezierPath) -> BezierPath:
    """A coarse solution on the problem's mesh, at constant speed in the NLP's metric: on 108
    refines of random youBot problems 17.3 IPOPT iterations instead of 19.3 (0.2 ms to compute).
    On 3 x 300 random problems (seeds 1, 11, 13) the planner's energies (the NLP's objective)
    ended lower in 71-81, higher in 22-28, the same in the rest; the path lengths moved as often
    up as down (151 and 152 problems, by up to 2e-3 relative, 1.4e-5 on average): other local
    minima near the joint-1 axis."""
    samples = at_constant_speed(coarse, p.robot, p.metric, p.active, p.regularization,
                                np.linspace(0.0, 1.0, nlp.columns))
    return nlp.resample(coarse) if samples is None else BezierPath.from_samples(samples, p.degree)


def _coarse_nlp(p: Problem):
    """The coarse mesh's NLP for the cold starts, or None where the problem's mesh is solved
    directly: small meshes (under DIRECT_BELOW intervals) and obstacles (on
    youbot_obstacle the joint-linear start refined from a coarse solution took 137 iterations
    instead of 102 and found a longer path)."""
    if p.obstacles is not None or p.intervals < DIRECT_BELOW:
        return None
    return build_nlp(p.robot, p.metric, p.active, COARSE_INTERVALS, p.degree, p.free_ends)


def initial_guesses(problem: Problem, nlp) -> dict:
    """The starts, in the order tried, as paths on the NLP's mesh: the straight line's inverse
    kinematics (where it exists), the joint-linear path, and (with multistart) the via points."""
    p, kin = problem, kinematics(problem.robot)
    guesses = {}
    line = straight_line_ik(kin, p.start, p.goal, p.active, np.linspace(0.0, 1.0, nlp.columns))
    if line is not None:
        guesses["straight_line_ik"] = BezierPath.from_samples(line, p.degree)
    guesses["joint_linear"] = nlp.resample(joint_linear(p.start, p.goal))
    if p.multistart:
        vias = via_point_guesses(p.start, p.goal, p.active, p.robot.lower, p.robot.upper)
        guesses.update({name: nlp.resample(via) for name, via in vias.items()})
    return guesses


MARGIN_ROUNDS = 4
# [m] clearance rows (one link sphere and obstacle at one check point) within this of their
# margin are imposed; the rest are left out of the NLP while they stay clear by half of it.
ACTIVE_DISTANCE = 0.05
ACTIVE_ROUNDS = 8


def _solve_clear(nlp, problem: Problem, guess, eps: float, targets, exact_guess: bool = False,
                 warm: bool = False):
    """Solve, keeping every link sphere clear of the obstacles between the check points too.

    Between two checks Delta s apart a sphere centre moves at most v Delta s (v its largest speed
    |dc/ds|), so a clearance of margin = v Delta s / 2 at the checks keeps it >= 0 in between.
    v comes from the previous path (the guess first); after each solve the clearance is checked
    on a dense resample (20 points per interval) and, while it is negative, the margin grows and
    the solve is repeated from the last solution. Returns (solution, margin [m]). ``exact_guess``
    (see CollocationNLP.solve) holds only without obstacles: the straight line may cross them;
    ``warm``: the guess solves the problem at a larger eps (see CollocationNLP.solve)."""
    if problem.obstacles is None:
        return nlp.solve(problem.start, problem.goal, guess, eps, targets, exact_guess=exact_guess,
                         warm=warm), 0.0
    from .collision import clearance

    ends = clearance(problem.robot, problem.obstacles, np.stack([problem.start, problem.goal]))
    cap = 0.9 * max(float(ends.min()), 0.0)  # the fixed ends must satisfy their own checks
    margin, path, solves = min(_margin(problem, guess, nlp), cap), guess, []
    for _ in range(MARGIN_ROUNDS):
        solves += _solve_active(nlp, problem, path, eps, targets, margin, warm)
        solution = solves[-1]
        worst = dense_clearance(problem, solution.path)
        if not solution.success or worst >= 0.0:
            break
        path = solution.path
        margin = min(max(_margin(problem, path, nlp), margin) - worst, cap)
    return replace(solution, iterations=sum(s.iterations for s in solves),
                   solve_time_s=sum(s.solve_time_s for s in solves)), margin


def _solve_active(nlp, problem: Problem, guess, eps: float, targets, margin: float,
                  warm: bool = False) -> list:
    """The solves of ``nlp`` from ``guess`` with an active set of clearance rows, the last one
    its solution: the rows within ACTIVE_DISTANCE of their ``margin`` on the current path are
    imposed, and the solve is repeated from its solution with the rows it brought that near,
    until every row left out clears its margin by ACTIVE_DISTANCE / 2 there. Those rows are
    inactive, so the last solution solves the whole NLP (after ACTIVE_ROUNDS repeats it may not;
    at most 2 were needed on 24 random obstacle problems, and the caller's dense clearance check
    still catches a path that enters an obstacle). youbot_obstacle's two starts impose
    766 and 633 of its 4530 rows: 3.4 ms per IPOPT iteration instead of 16 ms, and fewer
    iterations."""
    p, path, solves = problem, guess, []
    clear = nlp.clearances(p.start, p.goal, guess, p.obstacles, margin)
    rows = np.flatnonzero(clear < ACTIVE_DISTANCE)
    for _ in range(ACTIVE_ROUNDS):
        solves.append(subset_nlp(nlp, tuple(rows.tolist())).solve(
            p.start, p.goal, path, eps, targets, p.obstacles, margin, warm=warm))
        clear = nlp.clearances(p.start, p.goal, solves[-1].path, p.obstacles, margin)
        left_out = np.setdiff1d(np.flatnonzero(clear < ACTIVE_DISTANCE / 2), rows)
        if not solves[-1].success or not len(left_out):
            break
        rows, path = np.union1d(rows, np.flatnonzero(clear < ACTIVE_DISTANCE)), solves[-1].path
    return solves


def _margin(problem: Problem, path, nlp) -> float:
    """v_max * (largest gap between clearance checks) / 2 along ``path`` [m]."""
    from .collision import sphere_centres

    s = dense_samples(problem.intervals)
    c = sphere_centres(problem.robot, path(s))
    speed = np.linalg.norm(np.diff(c, axis=1), axis=0).max() / (s[1] - s[0])
    gap = 1.0 / (problem.intervals * (nlp.degree + 1)) * 1.5  # Gauss points are not uniform
    return 0.5 * speed * gap


def dense_clearance(problem: Problem, path) -> float:
    """Smallest clearance [m] of any link sphere on 20 samples per interval (+inf: no obstacles)."""
    from .collision import clearance

    if problem.obstacles is None:
        return float("inf")
    s = dense_samples(problem.intervals)
    return float(clearance(problem.robot, problem.obstacles, path(s)).min())


def trajectory_checks(problem: Problem, trajectory) -> tuple[float, float | None]:
    """(largest excursion beyond a joint limit [rad], smallest clearance of any link sphere [m]
    or None without obstacles) along the spline a solved ``trajectory`` follows, at 20 samples
    per mesh interval and at every knot of the spline and midpoint between two. Where the path
    rides a joint limit the spline may overshoot it (at most 4e-5 rad on 41 random paths)."""
    from .collision import clearance

    spline = getattr(trajectory.evaluate, "path", None)
    if spline is None:  # a path that does not move
        q = trajectory.positions
    else:
        knots = spline.knots
        q = spline(np.union1d(dense_samples(problem.intervals),
                              np.append(knots, knots[:-1] + np.diff(knots) / 2)))
    gap = None if problem.obstacles is None else float(clearance(problem.robot, problem.obstacles, q).min())
    return limit_excess(problem.robot, q), gap


def _polish(nlp, problem: Problem, path, targets) -> tuple[object, float]:
    """Continue the solution to smaller regularisations, eps / 100 at a time down to
    POLISHED_REGULARIZATION, each solve warm-started from the last: a large eps makes a
    rank-deficient problem well posed but bends the path by O(eps) (4e-5 m for the planar arm at
    1e-4); its limit keeps the choice of the least joint motion. Returns the last converged path
    and its eps."""
    eps = problem.regularization
    while eps > POLISHED_REGULARIZATION:
        trial = max(eps / 100, POLISHED_REGULARIZATION)
        solution, _ = _solve_clear(nlp, problem, path, trial, targets, warm=True)
        if not solution.success:
            break
        path, eps = solution.path, trial
    return path, eps


def retime_problem_path(problem: Problem, path) -> Trajectory:
    """Retime ``path`` under the problem's ``timing`` section (torques by the robot's dynamics)."""
    settings = problem.timing
    torques = dynamics(problem.robot).torques if settings.torque else None
    return retime(path, settings.limits, settings.sample_period, torques, settings.path_tolerance)
