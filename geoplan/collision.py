"""The arm as spheres, for obstacles: spheres of ``robot.collision_radius`` along every link.

Link i is the segment from joint i's point to the next joint's point (the last one to the tool);
spheres sit along it no further apart than their radius, so together they cover a capsule of
that radius around the segment. Spheres that never move (on the base, before the first joint
that displaces them) are left out: the base stands where it stands.

Clearance of a sphere from an obstacle sphere (centre o, radius R): |c - o| - R - r; from the
floor z = h: c_z - r - h. Both must stay >= 0 [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .kinematics import apply, joint_frames, tool_pose
from .robot import Robot


@dataclass(frozen=True)
class Obstacles:
    """Sphere obstacles (centres (m, 3), radii (m,)) [m] and an optional floor height [m]."""

    centers: np.ndarray
    radii: np.ndarray
    floor: float | None = None

    @property
    def count(self) -> int:
        """Number of clearance conditions per link sphere."""
        return len(self.radii) + (self.floor is not None)


def chain_expr(robot: Robot, q) -> list:
    """Positions of every joint's point and of the tool, symbolic in q."""
    frames = joint_frames(robot, q)
    points = [ca.DM(robot.points[0])]
    points += [apply(frames[i - 1], robot.points[i]) for i in range(1, robot.dof)]
    return points + [tool_pose(robot, q)[:3, 3]]


@cache
def link_spheres(robot: Robot) -> tuple[ca.Function, int]:
    """(q -> (3, m) centres of the moving link spheres, m)."""
    q = ca.SX.sym("q", robot.dof)
    chain = chain_expr(robot, q)
    rest = np.vstack([robot.points, robot.home[:3, 3]])
    r = robot.collision_radius
    centres = []
    for i in range(len(chain) - 1):
        length = float(np.linalg.norm(rest[i + 1] - rest[i]))
        count = max(2, int(np.ceil(length / r)) + 1)
        for t in np.linspace(0.0, 1.0, count):
            c = (1 - t) * chain[i] + t * chain[i + 1]
            if i and t == 0.0:
                continue  # the previous segment's last sphere
            if not ca.depends_on(c, q):
                continue  # never moves
            centres.append(c)
    return ca.Function("link_spheres", [q], [ca.horzcat(*centres)]), len(centres)


def clearances_expr(robot: Robot, q, obstacles_param, floor_param, n_obstacles: int,
                    with_floor: bool, margin) -> ca.SX:
    """All clearances minus ``margin`` at q, symbolic: one per link sphere and obstacle (and floor)."""
    centres_fn, m = link_spheres(robot)
    centres = centres_fn(q)
    r = robot.collision_radius
    out = []
    for o in range(n_obstacles):
        o_c, o_r = obstacles_param[:3, o], obstacles_param[3, o]
        for j in range(m):
            out.append(ca.sqrt(ca.sumsqr(centres[:, j] - o_c)) - o_r - r - margin)
    if with_floor:
        for j in range(m):
            out.append(centres[2, j] - r - floor_param - margin)
    return ca.vertcat(*out)


def sphere_centres(robot: Robot, qs: np.ndarray) -> np.ndarray:
    """Centres (3, len(qs), m) [m] of the moving link spheres at configurations qs (len, n)."""
    centres_fn, m = link_spheres(robot)
    return np.asarray(centres_fn(np.asarray(qs).T)).reshape(3, len(qs), m)


def clearance(robot: Robot, obstacles: Obstacles, qs: np.ndarray) -> np.ndarray:
    """Smallest clearance [m] at each configuration of qs (m, n); +inf without obstacles."""
    if obstacles.count == 0:
        return np.full(len(qs), np.inf)
    c = sphere_centres(robot, qs)
    r = robot.collision_radius
    worst = np.full(len(qs), np.inf)
    for o_c, o_r in zip(obstacles.centers, obstacles.radii):
        d = np.linalg.norm(c - o_c[:, None, None], axis=0) - o_r - r
        worst = np.minimum(worst, d.min(axis=1))
    if obstacles.floor is not None:
        worst = np.minimum(worst, (c[2] - r - obstacles.floor).min(axis=1))
    return worst
