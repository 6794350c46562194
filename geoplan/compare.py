"""Comparing methods: collocation against the paper's ODE shooting and the joint-linear path.

:func:`compare_methods` gives collocation's row and one row per method the problem names in
``compare``. A method is one function ``(problem, plan) -> Method`` registered in :data:`METHODS`;
its solver is imported when it runs, so reading a problem (which checks the names) imports none.

The geodesic residual of a path is the largest miss of the geodesic equation along it,
max_s |q_a'' + Gamma(q_a', q_a') (+ explicit term)|_inf / max_s |q_a'|_inf^2, sampled at 20 points
inside every interval. It is dimensionless and independent of the speed of the parameterisation;
0 for an exact geodesic.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .measures import SAMPLES_PER_INTERVAL, dense_samples, end_effector_length, limit_violation
from .path import mesh_samples
from .result import CollocationMethod, Comparison, JointLinearMethod, ShootingMethod


def shooting(problem, plan) -> ShootingMethod:
    """The paper's method, independent of collocation: Newton shooting between the plan's ends
    from q_a'(0) = goal_a - start_a, the joint-linear path's slope (the paper gives no seed)."""
    return _shooting(problem, plan, "joint_linear_slope", None)


def shooting_from_collocation(problem, plan) -> ShootingMethod:
    """A verification, not a comparison: shooting seeded with collocation's own q_a'(0)."""
    return _shooting(problem, plan, "collocation", plan.path(0.0, 1)[0, list(problem.active)])


def _shooting(problem, plan, seed: str, guess) -> ShootingMethod:
    """Newton shooting for the geodesic of G + eps I (eps the plan's final regularisation: the
    metric collocation minimised) from ``guess`` (None: the joint-linear slope)."""
    from .kinematics import kinematics
    from .metrics import Regularized
    from .shooting import solve_shooting

    p = problem
    shot = solve_shooting(p.robot, Regularized(p.metric, plan.final_regularization), p.active,
                          plan.start, plan.goal, guess=guess)
    row = ShootingMethod(shot.status, shot.message, shot.initial_velocity, shot.endpoint_error_rad,
                         shot.iterations, shot.solve_time_s, seed=seed, seed_velocity=shot.seed_velocity)
    if not shot.solved:
        return row
    s = dense_samples(plan.path)
    return replace(row, max_deviation_rad=float(np.abs(shot.path(s) - plan.path(s)).max()),
                   path_length_m=end_effector_length(kinematics(p.robot), shot.path),
                   # shooting knows nothing of joint limits or obstacles: say whether its
                   # geodesic keeps to them
                   max_limit_violation_rad=limit_violation(p.robot, shot.path),
                   min_clearance_m=_clearance(p, shot.path), path=shot.path)


def joint_linear(problem, plan) -> JointLinearMethod:
    """The joint-space straight line between the plan's ends."""
    from .kinematics import kinematics
    from .path import joint_linear as line

    path = line(plan.start, plan.goal)
    return JointLinearMethod(end_effector_length(kinematics(problem.robot), path),
                             min_clearance_m=_clearance(problem, path), path=path)


def _clearance(problem, path) -> float | None:
    """The smallest clearance [m] of ``path``'s link capsules on the dense check (None: no obstacles)."""
    from .avoidance import dense_clearance

    return None if problem.obstacles is None else dense_clearance(problem, path)


# [rad] a compared path this close to collocation's at every dense sample is the same path: retimed
# on its own, its duration differs from collocation's by rounding (the paper example's shooting:
# 2e-11 rad apart, durations 1.2e-7 relative apart, most of it the slow-down that keeps the
# limits between gridpoints; see timing.SLOWED), so it takes collocation's duration.
SAME_PATH = 1e-9

# The methods a problem's ``compare`` may name, and those it compares when it names none.
METHODS = {"shooting": shooting, "shooting_from_collocation": shooting_from_collocation,
           "joint_linear": joint_linear}
DEFAULT_METHODS = ("shooting", "joint_linear")


def prepare(problem) -> None:
    """Build the shooting's compiled steps before the plan is computed, where ``problem``
    compares with shooting. On a machine's first run this queues them for the background
    compiler first, so that it builds them while collocation runs. Their metric is G + eps I
    with eps as the planner will leave it (a plan that fails leaves another, and its shooting
    then builds its own steps)."""
    if not any(METHODS[name] in (shooting, shooting_from_collocation) for name in problem.compare):
        return
    from .geodesic import equation_for
    from .integrator import steps_of
    from .metrics import Regularized
    from .planner import POLISHED_REGULARIZATION

    p = problem
    eps = min(p.regularization, POLISHED_REGULARIZATION)
    steps = steps_of(equation_for(p.robot, Regularized(p.metric, eps), p.active, p.start, p.goal))
    steps.native(True)  # the sensitivity step, Newton's; the plain step is built when first used


def compare_methods(problem, plan) -> Comparison:
    """collocation's row for the PathPlan ``plan``, and a row for each method in ``problem.compare``."""
    from .errors import instance_of
    from .problem import checked_problem
    from .result import PathPlan

    checked_problem("compare_methods: problem", problem)
    instance_of("compare_methods: plan", plan, PathPlan, "geoplan.plan_path(problem)")
    rows = {"collocation": CollocationMethod(plan.status, plan.path_length_m, plan.solve_time_s,
                                             geodesic_residual(problem, plan))}
    for name in problem.compare:
        rows[name] = METHODS[name](problem, plan)
    return Comparison(rows)


def comparison_durations(problem, comparison: Comparison, trajectory, stops=()) -> dict:
    """The duration [s] of every compared path (name -> duration_s), retimed under the problem's
    ``timing`` section as collocation's path was into ``trajectory``. Without ``stops`` (rest
    points of collocation's path), a path within SAME_PATH of collocation's takes its duration."""
    from .timing import retime_for

    def same_path(name) -> bool:
        deviation = getattr(comparison.methods[name], "max_deviation_rad", None)
        return not len(stops) and deviation is not None and deviation <= SAME_PATH

    return {name: trajectory.duration_s if same_path(name) else retime_for(problem, path).duration_s
            for name, path in comparison.paths.items()}


def geodesic_residual(problem, plan) -> float:
    """The scaled geodesic-equation residual of a PathPlan's path (see the module docstring), in
    the metric it minimised, G + eps I with eps its final regularisation."""
    from .geodesic import equation_for
    from .metrics import Regularized

    p, path = problem, plan.path
    eq = equation_for(p.robot, Regularized(p.metric, plan.final_regularization), p.active, plan.start, plan.goal)
    s = mesh_samples(path.mesh, SAMPLES_PER_INTERVAL, interior=True)  # none on a node, where q'' jumps
    residual = eq.residual(path, s, plan.start, plan.goal)
    speed = np.abs(path(s, 1)[:, list(p.active)]).max()
    return float(np.abs(residual).max() / speed**2) if speed > 0 else 0.0
