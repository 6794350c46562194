"""Inverse dynamics: Newton-Euler against the Lagrangian of the mass matrix, and statics by hand."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from geoplan.dynamics import GRAVITY, dynamics, mass_matrix_expr
from geoplan.kinematics import apply, joint_frames
from geoplan.robot import YOUBOT
from geoplan.robot_file import load_robot

_UR5 = load_robot("problems/robots/ur5.yaml")
# The UR5's six skew axes, with Modern Robotics' link masses and made-up off-axis centres of mass.
UR5_WITH_MASSES = replace(_UR5, masses=np.array([3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]),
                          centers_of_mass=_UR5.points + np.array([0.02, -0.03, 0.05]))
ROBOTS = {"youbot": YOUBOT, "ur5": UR5_WITH_MASSES}


def lagrangian_torques(robot):
    """tau = M q'' + (dM/dt) q' - 1/2 grad(q'^T M q') + grad V, by AD: an independent derivation."""
    n = robot.dof
    q, qd, qdd, w = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd", "w"))
    m = mass_matrix_expr(robot, q)
    potential = sum(GRAVITY * robot.masses[i] * apply(g, robot.centers_of_mass[i])[2]
                    for i, g in enumerate(joint_frames(robot, q)))
    coriolis = ca.substitute(ca.jtimes(ca.mtimes(m, w), q, qd) - 0.5 * ca.gradient(ca.bilin(m, w, w), q),
                             w, qd)
    tau = ca.mtimes(m, qdd) + coriolis + ca.gradient(potential, q)
    return ca.Function("lagrangian", [q, qd, qdd], [tau])


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_newton_euler_equals_lagrangian(name):
    """500 random states: the two derivations agree to 1e-12 of the torques' scale."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-2, 2, size=(500, robot.dof)) for _ in range(3))
    expected = np.asarray(lagrangian_torques(robot)(q.T, qd.T, qdd.T)).T
    got = dynamics(robot).torques(q, qd, qdd)
    assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_torque_coefficients_give_the_torques_along_a_path(name):
    """tau = a sddot + b sdot^2 + c is the inverse dynamics of q, qd = q' sdot, qdd = q'' sdot^2
    + q' sddot (the chain rule; a and c do not depend on sdot, b is quadratic in it): at 500
    random path states and path speeds, to 1e-12 of the torques' scale."""
    robot, dyn = ROBOTS[name], dynamics(ROBOTS[name])
    rng = np.random.default_rng(4)
    q, dq, ddq = (rng.uniform(-2, 2, size=(500, robot.dof)) for _ in range(3))
    sd, sdd = rng.uniform(0, 3, size=(500, 1)), rng.uniform(-5, 5, size=(500, 1))
    a, b, c = dyn.torque_coefficients(q, dq, ddq)
    expected = dyn.torques(q, dq * sd, ddq * sd**2 + dq * sdd)
    assert np.abs(a * sdd + b * sd**2 + c - expected).max() <= 1e-12 * np.abs(expected).max()


def test_mass_matrix_columns_are_torques_of_unit_accelerations():
    """M e_j = tau(q, 0, e_j) - tau(q, 0, 0); M symmetric positive definite."""
    robot, dyn = YOUBOT, dynamics(YOUBOT)
    q = np.array([0.3, 0.5, -0.7, 1.1, 0.2])
    eye = np.eye(robot.dof)
    gravity = dyn.torques(q[None], np.zeros((1, 5)), np.zeros((1, 5)))
    columns = dyn.torques(np.repeat(q[None], 5, 0), np.zeros((5, 5)), eye) - gravity
    m = np.asarray(dyn.mass_matrix(q))
    assert np.abs(columns.T - m).max() <= 1e-14
    assert np.abs(m - m.T).max() <= 1e-15 and np.linalg.eigvalsh(m).min() > 0


def test_gravity_torque_of_the_horizontal_arm_by_hand():
    """theta2 = pi/2 lays the arm beyond joint 2 horizontal: joint 2 holds sum m_i g (z_i - z_2),
    each CoM's height above joint 2 at home become its lever arm; joint 1 and 5 hold nothing."""
    robot = YOUBOT
    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0])
    tau = dynamics(robot).torques(q[None], np.zeros((1, 5)), np.zeros((1, 5)))[0]
    levers = robot.centers_of_mass[1:, 2] - robot.points[1, 2]
    by_hand = GRAVITY * np.dot(robot.masses[1:], levers)
    assert abs(abs(tau[1]) - by_hand) <= 1e-12 * by_hand
    assert abs(tau[0]) <= 1e-14 and abs(tau[4]) <= 1e-14
