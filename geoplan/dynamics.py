"""Rigid-body dynamics of a serial arm from its bodies' masses, centres of mass and inertias, by CasADi AD.

Each body's inertia about its centre of mass is ``robot.inertias`` where the robot gives them
(a URDF's inertials). Otherwise (an assumption: the paper's Table I gives no inertia tensors) the
body moved by joint i is a uniform solid cylinder of mass m_i, radius ``robot.link_radius`` and
the length of its segment (from joint i's point to the next joint's point, or to the tool), whose
axis is that segment and whose centre of mass is the given one. ``robot.dynamics_model`` says
which. Gravity is 9.81 m/s^2 along -z of the base frame.

M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i (the kinetic-energy metric). The inverse
dynamics are the recursive Newton-Euler algorithm in the base frame: about 1,000 operations
against 10,900 for the same torques from the Lagrangian of M (the tests check one against the other).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .compiled import batch_function, compiled_by, key_of
from .kinematics import apply, joint_frames
from .robot import Robot

GRAVITY = 9.81  # [m/s^2], along -z


@dataclass(frozen=True)
class Dynamics:
    """Numeric dynamics functions of one robot (see :func:`dynamics`)."""

    robot: Robot
    mass_matrix: ca.Function        # q -> M (n, n) [kg m^2]
    inverse_dynamics: ca.Function   # (q, qd, qdd) -> tau (n,) [N m]
    coefficients: ca.Function       # (q, q', q'') -> (a, b, c) (n, 3) [N m]: see torque_coefficients

    def __post_init__(self):
        object.__setattr__(self, "_torques", batch_function(self.inverse_dynamics))
        object.__setattr__(self, "_coefficients", batch_function(self.coefficients))

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (m, n) [N m] along samples (m, n) of position, velocity, acceleration."""
        return self._torques(q, qd, qdd)[0]

    def torque_coefficients(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> tuple[np.ndarray, ...]:
        """(a, b, c), each (m, n) [N m], with tau = a sddot + b sdot^2 + c along a path through
        samples q (m, n) with q' = dq and q'' = ddq: c = ID(q, 0, 0), a = ID(q, 0, q') - c and
        b = ID(q, q', q'') - c (see timing.torque_coefficients), the three in one compiled call
        whose kinematics they share (3 times faster than three calls)."""
        out = self._coefficients(q, dq, ddq)[0].reshape(len(q), 3, -1)
        return out[:, 0], out[:, 1], out[:, 2]


def body_inertia(robot: Robot, i: int) -> np.ndarray:
    """Body i's inertia about its CoM in base axes at q = 0 (3, 3) [kg m^2]: the robot's, or
    its cylinder's (:func:`link_inertia`)."""
    return robot.inertias[i] if robot.inertias is not None else link_inertia(robot, i)[1]


def link_inertia(robot: Robot, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(unit axis (3,), inertia about the CoM in base axes at q = 0 (3, 3) [kg m^2]) of body i
    modelled as a uniform cylinder along its link."""
    chain = np.vstack([robot.points, robot.home[:3, 3]])
    segment = chain[i + 1] - chain[i]
    length = float(np.linalg.norm(segment))
    axis = segment / length if length > 0 else robot.axes[i]
    m, r = robot.masses[i], robot.link_radius
    along, across = m * r**2 / 2, m * (3 * r**2 + length**2) / 12
    inertia = across * np.eye(3) + (along - across) * np.outer(axis, axis)
    return axis, inertia


def mass_matrix_expr(robot: Robot, q: ca.SX) -> ca.SX:
    """M(q), symbolic (q must be a pure symbol)."""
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
        inertia = ca.mtimes([rot, ca.DM(body_inertia(robot, i)), rot.T])
        m_total += robot.masses[i] * ca.mtimes(jv.T, jv) + ca.mtimes([jw.T, inertia, jw])
    return m_total


def inverse_dynamics_expr(robot: Robot, q, qd, qdd) -> ca.SX:
    """Joint torques tau(q, q', q'') [N m] by recursive Newton-Euler, in base-frame coordinates.

    Outward: body i's twist V_i = (w, v) (v the velocity of the body point at the base origin)
    is V_(i-1) + S_i q'_i with S_i the joint's current screw, and its acceleration is
    A_(i-1) + S_i q''_i + [V_(i-1), S_i q'_i]. Each body's wrench about the base origin is
    Newton's and Euler's equations at its centre of mass, gravity included. Inward: tau_i is
    S_i . (the wrench of bodies i..n)."""
    frames = joint_frames(robot, q)
    before = [ca.SX.eye(4)] + frames[:-1]
    omega, v, alpha, a = (ca.SX.zeros(3) for _ in range(4))
    screws, wrenches = [], []
    for i in range(robot.dof):
        s_w = ca.mtimes(before[i][:3, :3], ca.DM(robot.axes[i]))
        s_v = -ca.cross(s_w, apply(before[i], robot.points[i]))
        x_w, x_v = s_w * qd[i], s_v * qd[i]
        alpha = alpha + s_w * qdd[i] + ca.cross(omega, x_w)
        a = a + s_v * qdd[i] + ca.cross(omega, x_v) + ca.cross(v, x_w)
        omega, v = omega + x_w, v + x_v
        rot, c = frames[i][:3, :3], apply(frames[i], robot.centers_of_mass[i])
        inertia = ca.mtimes([rot, ca.DM(body_inertia(robot, i)), rot.T])
        c_acc = a + ca.cross(alpha, c) + ca.cross(omega, v + ca.cross(omega, c))
        force = robot.masses[i] * (c_acc + ca.DM([0.0, 0.0, GRAVITY]))
        moment = ca.mtimes(inertia, alpha) + ca.cross(omega, ca.mtimes(inertia, omega))
        screws.append((s_w, s_v))
        wrenches.append((moment + ca.cross(c, force), force))
    tau, moment, force = [], ca.SX.zeros(3), ca.SX.zeros(3)
    for (s_w, s_v), (m_i, f_i) in reversed(list(zip(screws, wrenches))):
        moment, force = moment + m_i, force + f_i
        tau.append(ca.dot(s_w, moment) + ca.dot(s_v, force))
    return ca.vertcat(*reversed(tau))


@cache
def dynamics(robot: Robot) -> Dynamics:
    """The dynamics functions of ``robot``, built once (compiled, see geoplan.compiled)."""
    if robot.masses is None or robot.centers_of_mass is None:
        raise ValueError(f"robot '{robot.name}' has no masses and centres of mass")
    def build():
        n = robot.dof
        q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
        zero = ca.SX.zeros(n)
        rest = inverse_dynamics_expr(robot, q, zero, zero)
        coefficients = ca.horzcat(inverse_dynamics_expr(robot, q, zero, qd) - rest,
                                  inverse_dynamics_expr(robot, q, qd, qdd) - rest, rest)
        return (ca.Function("mass_matrix", [q], [mass_matrix_expr(robot, q)]),
                ca.Function("inverse_dynamics", [q, qd, qdd], [inverse_dynamics_expr(robot, q, qd, qdd)]),
                # ca.cse merges the three copies' kinematics: 1170 instructions instead of 1779
                ca.Function("torque_coefficients", [q, qd, qdd], [ca.cse(coefficients)]))

    return Dynamics(robot, *compiled_by(key_of("dynamics", robot), build))
