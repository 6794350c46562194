"""The arm as link capsules, for obstacles, and the spheres along them that the NLP constrains.

Link i is the segment from joint i's point to the next joint's point (the last one to the tool),
and the arm is the union of the capsules of radius r = ``robot.collision_radius`` around its
moving links (links that never move, on the base, are left out: the base stands where it stands).

:func:`clearance` is the exact clearance of those capsules: from an obstacle sphere (centre o,
radius R) the distance from o to the segment, less R + r; from the floor z = h the segment's
lowest end, less r + h [m]. The NLP constrains centres c along each link, no further apart than
r (delta), at its check points: where two neighbours have |c - o| >= sqrt(rho^2 + (delta / 2)^2),
the segment between them keeps rho = R + r + margin from o (its nearest point to o is within
delta / 2 of one of them), so the whole capsule clears the obstacle by the margin
(:func:`sphere_offsets` gives delta / 2). The floor needs no such term: the segment's ends are
centres. Links that never move are left out, and a centre that never moves is not constrained
(it stays where the validated start put it), so the stretch of a link between it and its moving
neighbour (on the youBot, the shoulder end of link 2) is covered by the exact check alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .kinematics import apply, joint_frames, tool_pose
from .path import read_only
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
    return _spheres(robot)[:2]


def sphere_offsets(robot: Robot) -> np.ndarray:
    """(m,) half the spacing of each link sphere to its neighbours [m] (the larger of its two
    links' for a sphere at a joint point): see the module docstring."""
    return _spheres(robot)[2]


@cache
def _spheres(robot: Robot) -> tuple[ca.Function, int, np.ndarray]:
    q = ca.SX.sym("q", robot.dof)
    chain = chain_expr(robot, q)
    rest = np.vstack([robot.points, robot.home[:3, 3]])
    r = robot.collision_radius
    lengths = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    counts = [max(2, int(np.ceil(length / r)) + 1) for length in lengths]
    spacing = [length / (count - 1) for length, count in zip(lengths, counts)] + [0.0]
    centres, offsets = [], []
    for i in range(len(chain) - 1):
        for t in np.linspace(0.0, 1.0, counts[i]):
            c = (1 - t) * chain[i] + t * chain[i + 1]
            if i and t == 0.0:
                continue  # the previous segment's last sphere
            if not ca.depends_on(c, q):
                continue  # never moves
            centres.append(c)
            # half the spacing to its neighbours: on both links for a sphere at a joint point
            offsets.append(0.5 * (max(spacing[i], spacing[i + 1]) if t == 1.0 else spacing[i]))
    return ca.Function("link_spheres", [q], [ca.horzcat(*centres)]), len(centres), read_only(np.array(offsets))


@cache
def _chain_points(robot: Robot) -> tuple[ca.Function, tuple[int, ...]]:
    """(q -> (3, L + 1) joint points and the tool, the links (segment starts) that move)."""
    q = ca.SX.sym("q", robot.dof)
    chain = chain_expr(robot, q)
    moving = tuple(i for i in range(len(chain) - 1)
                   if ca.depends_on(chain[i], q) or ca.depends_on(chain[i + 1], q))
    return ca.Function("chain_points", [q], [ca.horzcat(*chain)]), moving
def clearances_expr(robot: Robot, q, obstacles_param, floor_param, n_obstacles: int,
                    with_floor: bool, margin) -> ca.SX:
    """The clearance rows at q, symbolic, each >= 0 where the capsule keeps ``margin`` clear: one per
    link sphere and obstacle, |c - o| - sqrt((R + r + margin)^2 + (delta / 2)^2) (see the module
    docstring), and per link sphere and the floor, c_z - r - h - margin [m]."""
    centres_fn, m = link_spheres(robot)
    centres, offsets = centres_fn(q), sphere_offsets(robot)
    r = robot.collision_radius
    out = []
    for o in range(n_obstacles):
        o_c, o_r = obstacles_param[:3, o], obstacles_param[3, o]
        for j in range(m):
            reach = o_r + r + margin  # every point of the segment this far from the centre
            out.append(ca.sqrt(ca.sumsqr(centres[:, j] - o_c)) - ca.sqrt(reach**2 + offsets[j] ** 2))
    if with_floor:
        for j in range(m):
            out.append(centres[2, j] - r - floor_param - margin)
    return ca.vertcat(*out)


def sphere_centres(robot: Robot, qs: np.ndarray) -> np.ndarray:
    """Centres (3, len(qs), m) [m] of the moving link spheres at configurations qs (len, n)."""
    centres_fn, m = link_spheres(robot)
    return np.asarray(centres_fn(np.asarray(qs).T)).reshape(3, len(qs), m)


def clearance(robot: Robot, obstacles: Obstacles, qs: np.ndarray) -> np.ndarray:
    """The exact clearance [m] of the link capsules at each configuration of qs (m, n): the
    smallest over the moving links of (distance from an obstacle sphere's centre to the link's
    segment - R - r) and (the segment's lowest end - r - floor); +inf without obstacles."""
    if obstacles.count == 0:
        return np.full(len(qs), np.inf)
    points_of, links = _chain_points(robot)
    points = np.asarray(points_of(np.asarray(qs, dtype=float).T)).reshape(3, len(qs), -1)
    a, b = points[:, :, list(links)], points[:, :, [i + 1 for i in links]]  # (3, m, links)
    r = robot.collision_radius
    worst = np.full(len(qs), np.inf)
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=0), 1e-300)
    for o_c, o_r in zip(obstacles.centers, obstacles.radii):
        t = np.clip(np.sum((o_c[:, None, None] - a) * ab, axis=0) / length2, 0.0, 1.0)
        nearest = a + t * ab
        d = np.linalg.norm(nearest - o_c[:, None, None], axis=0) - o_r - r
        worst = np.minimum(worst, d.min(axis=1))
    if obstacles.floor is not None:
        worst = np.minimum(worst, (np.minimum(a[2], b[2]) - r - obstacles.floor).min(axis=1))
    return worst


def speed_bound(robot: Robot, path) -> float:
    """An upper bound on the speed |dx/ds| [m per unit s] of every point x of every link segment
    along a BezierPath: sum_j rho_j max_s |q_j'(s)|, rho_j the chain's length from joint j's
    point to the tool (no point beyond joint j is further from its axis) and max |q_j'| the
    largest of the derivative's Bezier control points (the convex hull property). The
    clearance changes no faster."""
    chain = np.vstack([robot.points, robot.home[:3, 3]])
    links = np.linalg.norm(np.diff(chain, axis=0), axis=1)
    rho = np.cumsum(links[::-1])[::-1][:robot.dof]  # from each joint's point to the tool
    rates = np.abs(np.diff(path.control, axis=1)).max(axis=1) * path.degree * path.intervals
    return float(rho @ rates)
