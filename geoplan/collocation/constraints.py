"""The NLP's constraint rows at one configuration: Cartesian ends and clearance from obstacles."""

from __future__ import annotations

from functools import cache

import casadi as ca

from ..compiled import compiled
from ..robot import Robot
from .energy import full_configuration


@cache  # shared by every mesh's and active set's NLP
def clearance_functions(robot: Robot, active: tuple[int, ...], n_obstacles: int,
                         with_floor: bool) -> tuple[ca.Function, ca.Function, ca.Function, tuple]:
    """Clearances at one configuration, the structural nonzeros of their Jacobian in q_a, the
    Hessian of lam^T clearances in q_a (compiled), and those nonzeros' (rows, columns): a link's
    spheres do not move with the joints after it, nor (on the youBot) the floor's with joint 1."""
    from ..collision import clearances_expr

    n, k = robot.dof, len(active)
    q_a, q_rest = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k)
    obstacles = ca.SX.sym("obstacles", 4, max(n_obstacles, 1))
    floor, margin = ca.SX.sym("floor"), ca.SX.sym("margin")
    q = full_configuration(q_a, q_rest, active, n)
    clear = clearances_expr(robot, q, obstacles, floor, n_obstacles, with_floor, margin)
    lam = ca.SX.sym("lam", clear.shape[0])
    inputs = [q_a, q_rest, ca.vec(obstacles), floor, margin]
    hess = ca.hessian(ca.dot(lam, clear), q_a)[0]
    jac = ca.jacobian(clear, q_a)
    entries = tuple(tuple(e) for e in jac.sparsity().get_triplet())  # hashable: a cache key
    functions = compiled(ca.Function("clearance", inputs, [clear]),
                         ca.Function("clearance_jacobian", inputs, [jac.get_nz(False, slice(None))]),
                         ca.Function("clearance_hessian", inputs + [lam], [ca.densify(hess)]),
                         differentiable=("clearance",))  # the solver's setup asks its reverse mode
    return (*functions, entries)


@cache
def end_functions(robot: Robot, active: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
    """Tool position p(q_a, q_rest) [m] and the Hessian of lam^T p in q_a, for Cartesian ends."""
    from ..kinematics import tool_pose

    n, k = robot.dof, len(active)
    q_a, q_rest, lam = ca.SX.sym("q_a", k), ca.SX.sym("q_rest", n - k), ca.SX.sym("lam", 3)
    q = full_configuration(q_a, q_rest, active, n)
    p = tool_pose(robot, q)[:3, 3]
    hess = ca.hessian(ca.dot(lam, p), q_a)[0]
    return (ca.Function("end_position", [q_a, q_rest], [p]),
            ca.Function("end_hessian", [q_a, q_rest, lam], [ca.densify(hess)]))


