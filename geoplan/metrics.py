"""Riemannian metrics on joint space: G(q) over the active joints.

A metric is anything with a ``name`` and ``inner_product_matrix(robot, q, active)`` returning the
symbolic (k, k) matrix G at the full configuration ``q`` (CasADi SX), k = len(active). It may
also offer ``energy_lower_bound(robot, start, goal, active)``: a number no path's energy can go
below, which lets the planner stop trying initial guesses once one reaches it, and
``embedding(robot, q, active)``: a map phi(q) with G = J_a^T J_a, J_a = dphi/dq_active, from which
the energy's Hessian (geoplan.collocation) and the geodesic equation (geoplan.geodesic) are built
with fewer operations, without G's derivatives. The length of a path in the metric is
int sqrt(q'^T G q') ds and its energy int q'^T G q' ds, of the whole joint velocity q': where a
joint the planner does not plan moves (start != goal there, interpolated linearly), G is taken
over every joint and that joint's prescribed rate counts too; the planned joints' G_aa where
the others are at rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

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

    def embedding(self, robot: Robot, q, active) -> ca.SX:
        """The end-effector position p(q) [m]."""
        return tool_pose(robot, q)[:3, 3]

    def energy_lower_bound(self, robot: Robot, start, goal, active) -> float:
        """|p(goal) - p(start)|^2: no end-effector path is shorter than the straight line [m^2]."""
        from .kinematics import kinematics

        p0, p1 = kinematics(robot).position_many(np.array([start, goal], dtype=float))
        return float(np.sum((p1 - p0) ** 2))


@dataclass(frozen=True)
class JointSpace:
    """The identity metric: geodesics are joint-space straight lines [1]."""

    name: str = "joint_space"

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        return ca.SX.eye(len(active))

    def embedding(self, robot: Robot, q, active) -> ca.SX:
        """q itself: every joint's rate counts (an unplanned joint's too, where it moves)."""
        return q

    def energy_lower_bound(self, robot: Robot, start, goal, active) -> float:
        """|q(goal) - q(start)|^2, the energy of the straight line itself [rad^2] (unplanned
        joints move linearly, so their part of it is theirs on any path)."""
        return float(np.sum((np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)) ** 2))


@dataclass(frozen=True)
class Pose:
    """The gripper frame's motion: G = J^T W J, J the 6 x k body Jacobian (rotation rows first),
    W = diag(w^2 I3, I3), w = ``rotation_weight`` [m/rad]. A rotation of 1 rad weighs as much as
    w metres of travel; w -> 0 gives the arc-length metric (the translation part is Jp^T Jp)."""

    rotation_weight: float = 0.1
    name: str = "pose"

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        g = tool_pose(robot, q)
        rot, p = g[:3, :3], g[:3, 3]
        rows = []
        for j in active:
            w_hat = ca.mtimes(rot.T, ca.reshape(ca.jacobian(ca.vec(rot), q[j]), 3, 3))
            omega = ca.vertcat(w_hat[2, 1], w_hat[0, 2], w_hat[1, 0])
            rows.append(ca.vertcat(self.rotation_weight * omega, ca.mtimes(rot.T, ca.jacobian(p, q[j]))))
        jac = ca.horzcat(*rows)  # the weighted body Jacobian W^(1/2) J
        return ca.mtimes(jac.T, jac)


@dataclass(frozen=True)
class KineticEnergy:
    """Twice the kinetic energy: G = M(q) on the active joints, the joint-space inertia matrix of
    geoplan.dynamics' model (the robot's inertia tensors, or cylinder links at its masses and
    centres of mass: ``robot.dynamics_model``) [kg m^2]."""

    name: str = "kinetic_energy"

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        from .dynamics import mass_matrix_expr

        a = list(active)
        return mass_matrix_expr(robot, q)[a, a]


@dataclass(frozen=True)
class Regularized:
    """G + eps I: the metric collocation actually minimises, for shooting the same problem."""

    metric: object
    eps: float

    @property
    def name(self) -> str:
        return self.metric.name

    def inner_product_matrix(self, robot: Robot, q, active) -> ca.SX:
        return self.metric.inner_product_matrix(robot, q, active) + self.eps * ca.SX.eye(len(active))

    @property
    def embedding(self):
        """(phi, sqrt(eps) q_a), phi the metric's embedding; None where it has none."""
        inner = getattr(self.metric, "embedding", None)
        if inner is None:
            return None
        return lambda robot, q, active: ca.vertcat(inner(robot, q, active), np.sqrt(self.eps) * q[list(active)])


METRICS = {"arc_length": ArcLength(), "joint_space": JointSpace(), "pose": Pose(),
           "kinetic_energy": KineticEnergy()}


@cache
def metric_function(robot: Robot, metric, active: tuple[int, ...]) -> ca.Function:
    """Numeric G: full configuration q (n,) -> (k, k) matrix, built once and compiled."""
    from .compiled import compiled_by, key_of

    return compiled_by(key_of("G", robot, metric, active), lambda: (_metric_expression(robot, metric, active),))[0]


def _metric_expression(robot: Robot, metric, active: tuple[int, ...]) -> ca.Function:
    """G as an SX function of the full configuration q (n,), interpreted."""
    q = ca.SX.sym("q", robot.dof)
    return ca.Function("G", [q], [metric.inner_product_matrix(robot, q, active)])


@cache
def metric_batch(robot: Robot, metric, active: tuple[int, ...]):
    """G at many configurations: call(qs (m, n)) -> [(m, k * k)] (see compiled.batch_function)."""
    from .compiled import batch_function

    return batch_function(metric_function(robot, metric, active))


@cache
def structural_rank(robot: Robot, metric, active: tuple[int, ...]) -> int:
    """The largest rank of G at 8 quasi-random configurations inside the limits (a Kronecker
    sequence, frac(i sqrt(p_j)) for joint j's prime p_j, so that reading a problem does not
    import numpy.random): the rank G has almost everywhere (3 for the youBot's arc length with any
    number of active joints). G is evaluated interpreted: reading a problem compiles nothing."""
    g = _metric_expression(robot, metric, active)
    primes = [p for p in range(2, 1000) if all(p % d for d in range(2, int(p**0.5) + 1))][:robot.dof]
    fractions = np.modf(np.arange(1, 9)[:, None] * np.sqrt(primes)[None, :])[0]
    configs = robot.lower + fractions * (robot.upper - robot.lower)
    return max(int(np.linalg.matrix_rank(np.asarray(g(q)), tol=1e-9)) for q in configs)
