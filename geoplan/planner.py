"""``plan(problem)``: the geodesic by direct collocation, from every initial guess, keeping the best."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .collocation import build_nlp
from .compare import compare_methods
from .dynamics import dynamics
from .guesses import point_ik, straight_line_ik
from .kinematics import kinematics
from .measures import end_effector_length, energy, limit_violation
from .path import BezierPath, joint_linear
from .problem import Problem
from .result import Result, Start
from .timing import Trajectory, retime


# Relative slack on the energy's lower bound that still counts as reaching it: the collocation's
# discretisation and regularisation leave the paper example's energy 1.3e-15 above |dp|^2.
BOUND_SLACK = 1e-9


def plan(problem: Problem) -> Result:
    """Plan the geodesic of ``problem``: a Result with status "solved" or "failed", never an exception."""
    p = problem
    robot, kin = p.robot, kinematics(p.robot)
    nlp = build_nlp(robot, p.metric, p.active, p.intervals, p.degree, p.free_ends)
    targets = np.zeros((3, 2))
    if p.start_position is not None:  # Cartesian ends: seed their configurations by IK
        targets[:, 0] = p.start_position
        p = replace(p, start=point_ik(kin, p.start, p.start_position, p.active))
    if p.goal_position is not None:
        targets[:, 1] = p.goal_position
        p = replace(p, goal=point_ik(kin, p.start, p.goal_position, p.active))

    guesses = {}
    nodes = np.linspace(0.0, 1.0, nlp.columns)
    line = straight_line_ik(kin, p.start, p.goal, p.active, nodes)
    if line is not None:
        guesses["straight_line_ik"] = BezierPath.from_samples(line, p.degree)
    guesses["joint_linear"] = nlp.resample(joint_linear(p.start, p.goal))

    bound = getattr(p.metric, "energy_lower_bound", None)
    seeded = [np.linalg.norm(np.asarray(kin.position(q)).ravel() - targets[:, i]) < 1e-9
              for i, q in enumerate((p.start, p.goal)) if p.free_ends[i]]
    bound = bound(robot, p.start, p.goal, p.active) if bound and all(seeded) else None
    starts, paths = [], []
    for name, guess in guesses.items():
        solution = nlp.solve(p.start, p.goal, guess, p.regularization, targets)
        starts.append(Start(name, solution.success, solution.status, solution.iterations,
                            solution.solve_time_s, solution.objective))
        paths.append(solution.path)
        if (solution.success and bound is not None
                and energy(robot, p.metric, p.active, solution.path) <= bound * (1 + BOUND_SLACK)):
            break  # the lower bound is reached: no other start can do better

    converged = [i for i, start in enumerate(starts) if start.success]
    pool = converged or range(len(starts))
    best = min(pool, key=lambda i: starts[i].objective if np.isfinite(starts[i].objective) else np.inf)
    path, chosen = paths[best], starts[best]
    if any(p.free_ends):  # the planner chose these: every later stage uses them
        p = replace(p, start=path(0.0)[0], goal=path(1.0)[0])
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
        path_length_m=end_effector_length(kin, path),
        sqrt_energy=float(np.sqrt(max(energy(robot, p.metric, p.active, path), 0.0))),
        max_limit_violation_rad=limit_violation(robot, path),
    )
    methods, paths = compare_methods(p, result)
    extras, trajectory = {"methods": methods}, None
    if p.timing is not None:
        trajectory = retime_problem_path(p, path)
        extras["timing"] = trajectory.summary()
        for name, other in paths.items():
            methods[name]["duration_s"] = retime_problem_path(p, other).duration_s
        methods["collocation"]["duration_s"] = trajectory.duration_s
        if result.solved and not trajectory.solved:
            status, message = "failed", f"retiming failed: {trajectory.message}"
            result = replace(result, status=status, message=message)
    return replace(result, extras=extras, alternatives=paths, trajectory=trajectory)


def retime_problem_path(problem: Problem, path) -> Trajectory:
    """Retime ``path`` under the problem's ``timing`` section (torques by the robot's dynamics)."""
    settings = problem.timing
    torques = dynamics(problem.robot).torques if settings.torque else None
    return retime(path, settings.limits, settings.sample_period, torques)
