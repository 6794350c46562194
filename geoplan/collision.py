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
(it stays where it is): the stretch of a link between it and its moving neighbour (on the
youBot, the shoulder end of link 2) is covered by its own constant clearance, which
:func:`proven_clearance` includes. Between the check points, :func:`gap_speed_bounds` bounds how
fast the clearance can fall (geoplan.avoidance turns it into the margin and a proof).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from .compiled import batch_function, compiled
from .errors import in_one_line, is_number
from .kinematics import apply, joint_frames, tool_pose
from .path import read_only
from .robot import MAX_LENGTH, Robot


# clearance evaluates this few configurations (a problem's ends, checked as it is read) through
# CasADi's interpreter, so that reading a problem compiles nothing; more through compiled code
INTERPRETED_UP_TO = 2
# gap_speed_bounds bounds each gap between two checks on this many parts: 8 brings the bound
# within 1.3 times the largest sampled speed on youbot_obstacle's gaps (1 part: up to 2.8 times)
PIECES = 8


@dataclass(frozen=True)
class Obstacles:
    """Sphere obstacles (centres (m, 3), radii (m,)) [m] and an optional floor height [m]."""

    centers: np.ndarray
    radii: np.ndarray
    floor: float | None = None

    def __post_init__(self):
        """A ValueError naming the field where a value is of the wrong shape or not allowed;
        the arrays become read-only float copies."""
        def array(name, shape, how):
            value = getattr(self, name)
            try:
                a = np.array(value, dtype=float).reshape(shape)
            except (TypeError, ValueError):
                a = np.full(1, np.nan)
            if not np.all(np.isfinite(a) & (np.abs(a) <= MAX_LENGTH)):
                raise ValueError(f"Obstacles: {name}: got {in_one_line(value)}: must be numbers within "
                                 f"{MAX_LENGTH:g} m, {how}")
            object.__setattr__(self, name, read_only(a))

        array("centers", (-1, 3), "(m, 3): a centre a sphere")
        array("radii", (-1,), "one a sphere")
        if len(self.radii) != len(self.centers) or np.any(self.radii <= 0):
            raise ValueError(f"Obstacles: radii: got {in_one_line(self.radii)}: must be > 0, one for each "
                             f"of the {len(self.centers)} centres")
        floor = self.floor
        if floor is not None and not (is_number(floor) and abs(floor) <= MAX_LENGTH):
            raise ValueError(f"Obstacles: floor: got {in_one_line(floor)}: must be None or a height within "
                             f"{MAX_LENGTH:g} m")
        if floor is not None:
            object.__setattr__(self, "floor", float(floor))
        if not self.count:
            raise ValueError("Obstacles: got no sphere and no floor: must have one at least (or be None)")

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
def _spheres(robot: Robot) -> tuple[ca.Function, int, np.ndarray, tuple]:
    q = ca.SX.sym("q", robot.dof)
    chain = chain_expr(robot, q)
    rest = np.vstack([robot.points, robot.home[:3, 3]])
    r = robot.collision_radius
    lengths = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    counts = [max(2, int(np.ceil(length / r)) + 1) for length in lengths]
    spacing = [length / (count - 1) for length, count in zip(lengths, counts)] + [0.0]
    centres, offsets, fixed = [], [], []
    moves = [ca.depends_on(ca.vertcat(chain[i], chain[i + 1]), q) for i in range(len(chain) - 1)] + [False]
    for i in range(len(chain) - 1):
        for t in np.linspace(0.0, 1.0, counts[i]):
            c = (1 - t) * chain[i] + t * chain[i + 1]
            if i and t == 0.0:
                continue  # the previous segment's last sphere
            # half the spacing to its neighbours: on both links for a sphere at a joint point
            offset = 0.5 * (max(spacing[i], spacing[i + 1]) if t == 1.0 else spacing[i])
            if not ca.depends_on(c, q):  # never moves: not in the NLP
                if moves[i] or (t == 1.0 and moves[i + 1]):  # but ends a stretch of a moving link
                    fixed.append((np.asarray(ca.evalf(c)).ravel(), offset))
                continue
            centres.append(c)
            offsets.append(offset)
    return (ca.Function("link_spheres", [q], [ca.horzcat(*centres)]), len(centres),
            read_only(np.array(offsets)), tuple(fixed))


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
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    return _batched(_numeric(robot)[0], qs)


def clearance(robot: Robot, obstacles: Obstacles, qs: np.ndarray) -> np.ndarray:
    """The exact clearance [m] of the link capsules at each configuration of qs (m, n): the
    smallest over the moving links of (distance from an obstacle sphere's centre to the link's
    segment - R - r) and (the segment's lowest end - r - floor); +inf without obstacles."""
    if obstacles.count == 0:
        return np.full(len(qs), np.inf)
    points_of, links = _chain_points(robot)
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    if len(qs) <= INTERPRETED_UP_TO:
        points = np.asarray(points_of(qs.T)).reshape(3, len(qs), -1)
    else:
        points = _batched(_numeric(robot)[1], qs)  # (3, len, L + 1)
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


def gap_speed_bounds(robot: Robot, path, s: np.ndarray, pieces: int = PIECES) -> np.ndarray:
    """(len(s) - 1,) bounds [m per unit s] on the speed |dx/ds| of every point x of every moving
    link on each gap [s_c, s_c+1] of the increasing s (each gap inside one interval of the
    BezierPath ``path``), that hold for every s of the gap.

    A link's velocity field is affine along it, so its points move no faster than its ends e,
    whose speed is |J_e(q) q'| (J_e the joint Jacobian of e's position). About the gap's left
    end c, with h its length: |J_e(q_c) q'(s)| <= |J_e(q_c) q'_c| + h sum_j M2_j |J_e,j(q_c)|,
    and |(J_e(q(s)) - J_e(q_c)) q'(s)| <= h sum_ij M1_i M1_j l(max(i, j), e), since
    |d^2 e / dq_i dq_j| <= l(max(i, j), e), a bound on e's distance from that joint's axis (a
    column J_e,j = w_j x (e - p_j) turns rigidly with the joints before j, and e with those
    after; see _axis_reach). M1_j, M2_j are the largest |q_j'|, |q_j''| on the interval: the
    largest of their Bezier control points (convex hull property). The clearance changes no
    faster. Each gap is bounded as the largest of its bounds on ``pieces`` equal parts (the h
    terms shrink with them)."""
    s = np.asarray(s, dtype=float)
    fine = (s[:-1, None] + np.diff(s)[:, None] * np.arange(pieces) / pieces).ravel()
    return _piece_bounds(robot, path, np.append(fine, s[-1])).reshape(-1, pieces).max(axis=1)


def _piece_bounds(robot: Robot, path, s: np.ndarray) -> np.ndarray:
    """gap_speed_bounds of each gap of s in one piece (see there)."""
    ends = _chain_jacobian(robot)[1]
    h = np.diff(s)
    n, m = robot.dof, len(h)
    k = np.minimum(((s[:-1] + s[1:]) / 2 * path.intervals).astype(int), path.intervals - 1)
    m1, m2 = (bounds[:, k] for bounds in _rate_bounds(path))  # (n, gaps)
    q, rate = path(s[:-1]), path(s[:-1], 1)  # (gaps, n)
    jac = _batched(_numeric(robot)[2], q, 3 * (n + 1)).reshape(-1, 3, m, n)  # (chain points, 3, gaps, n)
    reach = _axis_reach(robot)
    bound = np.zeros(m)
    for e in ends:
        speed = np.linalg.norm(np.einsum("xgn,gn->xg", jac[e], rate), axis=0)
        columns = np.linalg.norm(jac[e], axis=0)  # (gaps, n)
        turn = reach[np.maximum.outer(np.arange(n), np.arange(n)), e]
        bound = np.maximum(bound, speed + h * np.sum(m2.T * columns, axis=1)
                           + h * np.einsum("ig,ij,jg->g", m1, turn, m1))
    return bound


@cache
def _axis_reach(robot: Robot) -> np.ndarray:
    """(n, L + 1) l(j, e) >= the distance [m] of chain point e from joint j's axis in every
    configuration: the chain's length from joint j's point to e, or, with no joint between them,
    that distance itself (it is constant then; 0 where e lies on the axis); 0 where j does not
    move e."""
    chain = np.vstack([robot.points, robot.home[:3, 3]])
    links = np.linalg.norm(np.diff(chain, axis=0), axis=1)
    reach = np.zeros((robot.dof, len(chain)))
    for j in range(robot.dof):
        for e in range(j + 1, len(chain)):
            reach[j, e] = links[j:e].sum()
        reach[j, j + 1] = np.linalg.norm(np.cross(chain[j + 1] - robot.points[j], robot.axes[j]))
    return read_only(reach)


def _rate_bounds(path) -> tuple[np.ndarray, np.ndarray]:
    """(n, intervals) bounds on |q'| and |q''| on each interval of a BezierPath: the largest of
    their Bezier control points."""
    n, N, d = path.dof, path.intervals, path.degree
    first = np.diff(path.control, axis=1).reshape(n, N, d) * (d * N)
    second = np.diff(first, axis=2) * ((d - 1) * N) if d > 1 else np.zeros((n, N, 1))
    return np.abs(first).max(axis=2), np.abs(second).max(axis=2)


@cache
def _chain_jacobian(robot: Robot) -> tuple[ca.Function, tuple[int, ...]]:
    """(q -> (3 (L + 1), n) Jacobian of the chain's points, the points that end a moving link)."""
    q = ca.SX.sym("q", robot.dof)
    points = ca.vertcat(*chain_expr(robot, q))
    links = _chain_points(robot)[1]
    ends = tuple(sorted({e for i in links for e in (i, i + 1)}))
    return ca.Function("chain_jacobian", [q], [ca.jacobian(points, q)]), ends


@cache
def _numeric(robot: Robot) -> tuple:
    """Batch calls (see compiled.batch_function) of the link spheres' centres, the chain's
    points and their Jacobian, compiled: the symbolic ones serve the NLP's rows."""
    q = ca.SX.sym("q", robot.dof)
    functions = (link_spheres(robot)[0], _chain_points(robot)[0], _chain_jacobian(robot)[0])
    numeric = compiled(*(ca.Function(f"{f.name()}_numeric", [q], [f(q)]) for f in functions))
    return tuple(batch_function(f) for f in numeric)


def _batched(call, qs: np.ndarray, rows: int = 3) -> np.ndarray:
    """A batch ``call`` of a (rows, cols) matrix at qs (m, n), as (rows, m, cols)."""
    return call(qs)[0].reshape(len(qs), -1, rows).transpose(2, 0, 1)


def proven_clearance(robot: Robot, obstacles: Obstacles, qs: np.ndarray) -> np.ndarray:
    """(len(qs),) the clearance [m] that the link spheres prove for the capsules at each
    configuration: the largest margin m with |c - o| >= sqrt((R + r + m)^2 + (delta / 2)^2) for
    every sphere (those that never move, left out of the NLP, included) and c_z >= r + h + m
    (see the module docstring); at most the exact clearance."""
    _, _, offsets, fixed = _spheres(robot)
    centres = sphere_centres(robot, qs)  # (3, len, m)
    if fixed:
        still = np.array([c for c, _ in fixed]).T[:, None, :].repeat(len(qs), axis=1)
        centres = np.concatenate([centres, still], axis=2)
        offsets = np.concatenate([offsets, [delta for _, delta in fixed]])
    r = robot.collision_radius
    worst = np.full(len(qs), np.inf)
    for o_c, o_r in zip(obstacles.centers, obstacles.radii):
        d2 = np.sum((centres - o_c[:, None, None]) ** 2, axis=0)
        worst = np.minimum(worst, (np.sqrt(np.maximum(d2 - offsets**2, 0.0)) - o_r - r).min(axis=1))
    if obstacles.floor is not None:
        worst = np.minimum(worst, (centres[2] - r - obstacles.floor).min(axis=1))
    return worst
