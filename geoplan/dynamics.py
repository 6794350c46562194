"""Rigid-body dynamics of a serial arm from its link masses and centres of mass, by CasADi AD.

The inertia model (an assumption: Table I gives no inertia tensors): the body moved by joint i is
a uniform solid cylinder of mass m_i, radius ``robot.link_radius`` and the length of its segment
(from joint i's point to the next joint's point, or to the tool), whose axis is that segment and
whose centre of mass is the given one. Gravity is 9.81 m/s^2 along -z of the base frame.

M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i, and the inverse dynamics follow from the
Lagrangian: tau = M q'' + (dM/dt) q' - 1/2 grad_q(q'^T M q') + grad_q V.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .kinematics import apply, joint_frames
from .robot import Robot

GRAVITY = 9.81  # [m/s^2], along -z


@dataclass(frozen=True)
class Dynamics:
    """Numeric dynamics functions of one robot (see :func:`dynamics`)."""

    robot: Robot
    mass_matrix: ca.Function        # q -> M (n, n) [kg m^2]
    inverse_dynamics: ca.Function   # (q, qd, qdd) -> tau (n,) [N m]

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (m, n) [N m] along samples (m, n) of position, velocity, acceleration."""
        return np.asarray(self.inverse_dynamics(q.T, qd.T, qdd.T)).T


def link_inertia(robot: Robot, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(unit axis (3,), inertia about the CoM in base axes at q = 0 (3, 3) [kg m^2]) of body i."""
    chain = np.vstack([robot.points, robot.home[:3, 3]])
    segment = chain[i + 1] - chain[i]
    length = float(np.linalg.norm(segment))
    axis = segment / length if length > 0 else robot.axes[i]
    m, r = robot.masses[i], robot.link_radius
    along, across = m * r**2 / 2, m * (3 * r**2 + length**2) / 12
    inertia = across * np.eye(3) + (along - across) * np.outer(axis, axis)
    return axis, inertia


def mass_matrix_expr(robot: Robot, q: ca.SX) -> ca.SX:
    """M(q) of the cylinder model, symbolic (q must be a pure symbol)."""
    if robot.masses is None or robot.centers_of_mass is None:
        raise ValueError(f"robot '{robot.name}' has no masses and centres of mass")
    frames = joint_frames(robot, q)
    m_total = ca.SX.zeros(robot.dof, robot.dof)
    for i, g in enumerate(frames):
        rot = g[:3, :3]
        jv = ca.jacobian(apply(g, robot.centers_of_mass[i]), q)
        # Spatial angular velocity w = vee(dR/dt R^T): column j is vee(dR/dq_j R^T).
        jw = []
        for j in range(robot.dof):
            w_hat = ca.mtimes(ca.jacobian(ca.vec(rot), q[j]).reshape((3, 3)), rot.T)
            jw.append(ca.vertcat(w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]))
        jw = ca.horzcat(*jw)
        inertia = ca.mtimes([rot, ca.DM(link_inertia(robot, i)[1]), rot.T])
        m_total += robot.masses[i] * ca.mtimes(jv.T, jv) + ca.mtimes([jw.T, inertia, jw])
    return m_total


def potential_expr(robot: Robot, q: ca.SX) -> ca.SX:
    """Gravitational potential energy V(q) [J]."""
    frames = joint_frames(robot, q)
    return sum(GRAVITY * robot.masses[i] * apply(g, robot.centers_of_mass[i])[2]
               for i, g in enumerate(frames))


@cache
def dynamics(robot: Robot) -> Dynamics:
    """The dynamics functions of ``robot``, built once."""
    n = robot.dof
    q, qd, qdd, w = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n), ca.SX.sym("w", n)
    m = mass_matrix_expr(robot, q)
    coriolis = (ca.jtimes(ca.mtimes(m, w), q, qd)
                - 0.5 * ca.gradient(ca.bilin(m, w, w), q))
    coriolis = ca.substitute(coriolis, w, qd)
    tau = ca.mtimes(m, qdd) + coriolis + ca.gradient(potential_expr(robot, q), q)
    return Dynamics(robot, ca.Function("M", [q], [m]),
                    ca.Function("inverse_dynamics", [q, qd, qdd], [tau]))
