"""The comparison of methods in a run: collocation against the paper's shooting and the joint-linear path.

The geodesic residual of a path is the largest miss of the geodesic equation along it,
max_s |q_a'' + Gamma(q_a', q_a') (+ explicit term)|_inf / max_s |q_a'|_inf^2, sampled at 20 points
inside every interval. It is dimensionless and independent of the speed of the parameterisation;
0 for an exact geodesic.
"""

from __future__ import annotations

import numpy as np

from .geodesic import equation_for
from .kinematics import kinematics
from .measures import SAMPLES_PER_INTERVAL, dense_samples, end_effector_length, limit_violation
from .metrics import Regularized
from .path import joint_linear
from .shooting import solve_shooting

METHODS = ("shooting", "joint_linear")


def interior_samples(intervals: int, per_interval: int = SAMPLES_PER_INTERVAL) -> np.ndarray:
    """s inside every interval (none on the mesh, where q'' jumps)."""
    tau = (np.arange(per_interval) + 0.5) / per_interval
    return ((np.arange(intervals)[:, None] + tau[None, :]) / intervals).ravel()


def geodesic_residual(problem, path) -> float:
    """The scaled geodesic-equation residual of ``path`` (see the module docstring)."""
    p = problem
    eq = equation_for(p.robot, Regularized(p.metric, p.solved_regularization), p.active, p.start, p.goal)
    s = interior_samples(getattr(path, "intervals", p.intervals))
    residual = eq.residual(path, s, p.start, p.goal)
    speed = np.abs(path(s, 1)[:, list(p.active)]).max()
    return float(np.abs(residual).max() / speed**2) if speed > 0 else 0.0


def compare_methods(problem, result) -> tuple[dict, dict]:
    """(the summary's ``methods`` block, the other methods' paths by name) for a collocation result."""
    p = problem
    kin = kinematics(p.robot)
    methods = {"collocation": {
        "status": result.status,
        "path_length_m": result.path_length_m,
        "solve_time_s": sum(start.solve_time_s for start in result.starts),
        "geodesic_residual": geodesic_residual(p, result.path),
    }}
    paths = {}
    if "shooting" in p.compare:
        a = list(p.active)
        # The geodesic of G + eps I, the metric collocation minimises (eps = regularization).
        shot = solve_shooting(p.robot, Regularized(p.metric, p.solved_regularization), p.active,
                              p.start, p.goal, guess=result.path(0.0, 1)[0, a])
        s = dense_samples(p.intervals)
        block = {
            "status": shot.status,
            "message": shot.message,
            "initial_velocity": shot.initial_velocity.tolist(),
            "endpoint_error_rad": shot.endpoint_error_rad,
            "iterations": shot.iterations,
            "solve_time_s": shot.solve_time_s,
        }
        if shot.solved:
            block["max_deviation_rad"] = float(np.abs(shot.path(s) - result.path(s)).max())
            block["path_length_m"] = end_effector_length(kin, shot.path)
            # Shooting knows nothing of joint limits: say whether its geodesic keeps to them.
            block["max_limit_violation_rad"] = limit_violation(p.robot, shot.path)
            paths["shooting"] = shot.path
        methods["shooting"] = block
    if "joint_linear" in p.compare:
        line = joint_linear(p.start, p.goal)
        methods["joint_linear"] = {"path_length_m": end_effector_length(kin, line)}
        paths["joint_linear"] = line
    return methods, paths
