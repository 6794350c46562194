"""Riemannian metrics on joint space: G(q) over the active joints.

A metric is anything with a ``name`` and ``inner_product_matrix(robot, q, active)`` returning the
symbolic (k, k) matrix G at the full configuration ``q`` (CasADi SX), k = len(active). The length
of a path in the metric is int sqrt(q_a'^T G q_a') ds; its energy int q_a'^T G q_a' ds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca

from .kinematics import tool_pose
from .robot import Robot


@dataclass(frozen=True)
class ArcLength:
    """End-effector arc length: G = Jp^T Jp, Jp = dp/dq_active (eq. 15) [m^2/rad^2]."""

    name: str = "arc_length"

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        p = tool_pose(robot, q)[:3, 3]
        jp = ca.jacobian(p, q)[:, list(active)]
        return ca.mtimes(jp.T, jp)


@dataclass(frozen=True)
class JointSpace:
    """The identity metric: geodesics are joint-space straight lines [1]."""

    name: str = "joint_space"

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        return ca.SX.eye(len(active))


METRICS = {"arc_length": ArcLength(), "joint_space": JointSpace()}


@cache
def metric_function(robot: Robot, metric, active: tuple[int, ...]) -> ca.Function:
    """Numeric G: full configuration q (n,) -> (k, k) matrix, built once."""
    q = ca.SX.sym("q", robot.dof)
    return ca.Function("G", [q], [metric.inner_product_matrix(robot, q, active)])
