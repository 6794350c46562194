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
    residual, where, condition = residual_and_where(problem, plan)
    rows = {"collocation": CollocationMethod(plan.status, plan.path_length_m, plan.solve_time_s, residual,
                                             geodesic_residual_s=where, metric_condition_at_residual=condition)}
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
    return residual_and_where(problem, plan)[0]


def residual_and_where(problem, plan) -> tuple[float, float | None, float | None]:
    """(:func:`geodesic_residual`, the s where it is largest, the condition number of the
    active joints' G + eps I there; for a path at rest 0, None, None). The equation's
    acceleration solves with G + eps I, so where that is ill-conditioned (near a singular
    configuration) it magnifies the path's discretisation error: the residual is large there
    though the path and its length converge."""
    from .geodesic import equation_for
    from .metrics import Regularized, metric_batch

    p, path, eps = problem, plan.path, plan.final_regularization
    if path.at_rest:  # q' = q'' = 0 solves the equation: it peaks nowhere
        return 0.0, None, None
    eq = equation_for(p.robot, Regularized(p.metric, eps), p.active, plan.start, plan.goal)
    s = mesh_samples(path.mesh, SAMPLES_PER_INTERVAL, interior=True)  # none on a node, where q'' jumps
    residual = np.abs(eq.residual(path, s, plan.start, plan.goal)).max(axis=1)
    speed = np.abs(path(s, 1)[:, list(p.active)]).max()
    worst = int(np.argmax(residual))
    k = len(p.active)
    g = metric_batch(p.robot, p.metric, p.active)(path(s[worst:worst + 1]))[0].reshape(k, k) + eps * np.eye(k)
    return (float(residual[worst] / speed**2) if speed > 0 else 0.0, float(s[worst]),
            float(np.linalg.cond(g)))
