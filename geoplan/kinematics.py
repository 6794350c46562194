"""Forward kinematics by the product of exponentials, as CasADi expressions (eqs. 4-7, 12).

Everything is symbolic (``casadi.SX``), so Jacobians and Christoffel symbols come by automatic
differentiation. :func:`kinematics` builds the numeric functions of a robot once, compiled (see
:mod:`geoplan.compiled`), and caches them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .compiled import batch_function, compiled_by, key_of
from .robot import Robot


def skew(w) -> ca.SX:
    """The 3x3 matrix w^ with w^ x = w x x (eq. 7)."""
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]),
                      ca.horzcat(w[2], 0, -w[0]),
                      ca.horzcat(-w[1], w[0], 0))


def twist_exp(axis: np.ndarray, point: np.ndarray, theta) -> ca.SX:
    """exp(xi^ theta) of a revolute joint about ``axis`` through ``point`` (eqs. 5-6), 4x4."""
    w = ca.DM(axis)
    v = -ca.cross(w, ca.DM(point))
    wh = skew(w)
    rot = ca.SX.eye(3) + wh * ca.sin(theta) + ca.mtimes(wh, wh) * (1 - ca.cos(theta))
    trans = ca.mtimes(ca.SX.eye(3) - rot, ca.cross(w, v)) + ca.mtimes(w, ca.mtimes(w.T, v)) * theta
    return ca.vertcat(ca.horzcat(rot, trans), ca.DM([[0, 0, 0, 1]]))


def joint_frames(robot: Robot, q) -> list[ca.SX]:
    """Products exp(xi_1 q_1) ... exp(xi_i q_i) for i = 1..n: the motion of the body after joint i."""
    frames, g = [], ca.SX.eye(4)
    for i in range(robot.dof):
        g = ca.mtimes(g, twist_exp(robot.axes[i], robot.points[i], q[i]))
        frames.append(g)
    return frames


def tool_pose(robot: Robot, q) -> ca.SX:
    """g_st(q) = exp(xi_1 q_1) ... exp(xi_n q_n) g_st(0) (eq. 4), 4x4."""
    return ca.mtimes(joint_frames(robot, q)[-1], ca.DM(robot.home))


def apply(g, p) -> ca.SX:
    """The point p [m] moved by the rigid motion g."""
    return ca.mtimes(g[:3, :3], ca.DM(p)) + g[:3, 3]


@dataclass(frozen=True)
class Kinematics:
    """Numeric CasADi functions of one robot, built once (see :func:`kinematics`)."""

    robot: Robot
    position: ca.Function       # q -> p [m], (3,)
    jacobian: ca.Function       # q -> dp/dq, (3, n)
    pose: ca.Function           # q -> g_st, (4, 4)
    chain: ca.Function          # q -> (3, n + 1) joint points then tool point [m], for drawing
    velocity: ca.Function       # (q, dq) -> Jp(q) dq, (3,) [m per unit of dq's parameter]

    def __post_init__(self):
        object.__setattr__(self, "_positions", batch_function(self.position))
        object.__setattr__(self, "_jacobians", batch_function(self.jacobian))
        object.__setattr__(self, "_velocities", batch_function(self.velocity))

    def position_many(self, qs: np.ndarray) -> np.ndarray:
        """End-effector positions (m, 3) [m] of configurations qs (m, n)."""
        return self._positions(np.atleast_2d(qs))[0]

    def jacobian_many(self, qs: np.ndarray) -> np.ndarray:
        """Position Jacobians dp/dq (m, 3, n) [m/rad] at configurations qs (m, n)."""
        qs = np.atleast_2d(qs)
        return self._jacobians(qs)[0].reshape(len(qs), -1, 3).transpose(0, 2, 1)

    def velocity_many(self, qs: np.ndarray, dqs: np.ndarray) -> np.ndarray:
        """Tool velocities Jp(q) dq (m, 3) at configurations qs (m, n) moving at dqs (m, n): one
        forward derivative of p each (cheaper than the Jacobian and a product)."""
        return self._velocities(np.atleast_2d(qs), np.atleast_2d(dqs))[0]

    def chain_points(self, q: np.ndarray) -> np.ndarray:
        """(n + 1, 3) positions of every joint's point and of the tool [m] at q."""
        return np.asarray(self.chain(q)).T


@cache
def kinematics(robot: Robot) -> Kinematics:
    """The kinematics functions of ``robot``, built once per robot."""
    def build():
        q, dq = ca.SX.sym("q", robot.dof), ca.SX.sym("dq", robot.dof)
        g = tool_pose(robot, q)
        p = g[:3, 3]
        frames = joint_frames(robot, q)
        # Joint i's point moves with the joints before it.
        chain = [ca.DM(robot.points[0])] + [apply(frames[i - 1], robot.points[i])
                                            for i in range(1, robot.dof)] + [p]
        return (ca.Function("position", [q], [p]), ca.Function("jacobian", [q], [ca.jacobian(p, q)]),
                ca.Function("pose", [q], [g]), ca.Function("chain", [q], [ca.horzcat(*chain)]),
                ca.Function("tool_velocity", [q, dq], [ca.jtimes(p, q, dq)]))

    return Kinematics(robot, *compiled_by(key_of("kinematics", robot), build))
