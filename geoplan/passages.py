"""Singular passages: the end-effector's straight line through the axis of the first moving joint.

The arc-length metric loses rank in joint j where the tool is on joint j's axis (g_jj = H^2 = 0,
H the tool's distance from the axis). When no joint before j moves, that axis is a fixed line in
space. Where the straight line from p(start) to p(goal) crosses it and the goal lies on the far
side's branch (joint j turned, by pi for the youBot), no smooth path follows the line: the
shortest motion is the limit in which the tool follows the line to the axis, stops while joint
j turns in place, and goes on. geoplan plans that limit in three pieces: the line's two halves,
each a geodesic problem of its own (collocation from the line's inverse kinematics, refined),
ending on the axis; and the turn between them, joint-linear, which keeps the tool on the axis.
They are joined into one path whose mesh breaks at the turn (see path.joined).

A line that misses the axis by delta is planned as a passage through the axis point nearest to
it when that detour, delta^2 / (2 L^2 t (1 - t)) relative (t where along the line), is within
``collocation.tolerance``: a path that shortcuts the axis would need joint j to turn by pi
within delta of it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from .guesses import line_ik, point_ik
from .kinematics import joint_frames, kinematics
from .metrics import ArcLength
from .path import BezierPath, joined, joint_linear
from .refinement import Mesh

END_MARGIN = 1e-3   # the crossing is this far (a share of the line) from both ends at least
IN_PLACE = 1e-9     # [m] the turn keeps the tool this close to the axis point, or it is no passage
TURN_SAMPLES = 33   # where that is checked along the turn
STILL = 1e-12       # [rad] a smaller turn is no turn: the line crosses the axis on one branch


@dataclass(frozen=True)
class Passage:
    """Where a path turns in place on a joint's axis (summary.json's ``passages``)."""

    joint: int                    # 1-based, as in the problem file's ``active``
    point_m: tuple                # (3,) the tool's point on the axis [m]
    s: tuple                      # (begin, end): the path parameters of the turn
    turn_rad: float               # the joint's turn, signed [rad]
    line_fraction: float          # where along the straight line the axis is crossed, 0 to 1
    miss_m: float                 # the straight line's distance from the axis [m]

    def summary(self) -> dict:
        return {"joint": self.joint, "point_m": list(self.point_m), "s": list(self.s),
                "turn_rad": self.turn_rad, "line_fraction": self.line_fraction, "miss_m": self.miss_m}


@dataclass(frozen=True)
class Crossing:
    """The straight line's crossing of a fixed joint axis, and the configurations on it."""

    joint: int                    # 0-based index of the joint whose axis is crossed
    point: np.ndarray             # (3,) [m]
    fraction: float               # where along the line
    miss: float                   # [m]
    before: np.ndarray            # (n,) arriving on the axis, continued from the start [rad]
    after: np.ndarray             # (n,) leaving it, continued back from the goal [rad]


def axis_crossing(problem, nlp) -> Crossing | None:
    """The crossing of the arc-length problem's straight line with the axis of its first active
    joint, where the line's inverse kinematics reaches that axis from both ends (on ``nlp``'s
    columns) and the turn between them keeps the tool in place; None where there is none (other
    metrics, obstacles, Cartesian ends, moving inactive joints, or no such crossing)."""
    p = problem
    if not isinstance(p.metric, ArcLength) or p.obstacles is not None or any(p.free_ends) or nlp.moving:
        return None
    kin, j = kinematics(p.robot), min(p.active)  # no joint before j moves
    axis, through = _axis(p.robot, p.start, j)
    p0, p1 = kin.position_many(np.stack([p.start, p.goal]))
    length = float(np.linalg.norm(p1 - p0))
    d, e = p1 - p0, p0 - through
    d_normal, e_normal = d - (d @ axis) * axis, e - (e @ axis) * axis
    if not d_normal @ d_normal > 0:
        return None  # the line runs along the axis
    t = float(-(e_normal @ d_normal) / (d_normal @ d_normal))
    miss = float(np.linalg.norm(e_normal + t * d_normal))
    if not END_MARGIN <= t <= 1 - END_MARGIN or miss**2 > 2 * length**2 * t * (1 - t) * p.tolerance:
        return None
    point = through + ((p0 + t * d - through) @ axis) * axis
    s = np.linspace(0.0, 1.0, nlp.columns)
    before = _onto_axis(kin, p.start, point, p.active, j, s)
    after = _onto_axis(kin, p.goal, point, p.active, j, s)
    if before is None or after is None:
        return None
    turn = np.linspace(0.0, 1.0, TURN_SAMPLES)[:, None]
    tool = kin.position_many(before[-1] + turn * (after[-1] - before[-1]))
    if np.abs(tool - point).max() > IN_PLACE:
        return None  # the two ends reach the axis on different branches: no turn in place joins them
    return Crossing(j, point, t, miss, before, after)


def plan_through(problem, crossing: Crossing, plan_half):
    """The passage's plan (a result.PathPlan): both halves planned by ``plan_half(problem,
    guess)`` -> PathPlan, joined by the turn; None when a half is not solved."""
    from .measures import limit_violation, path_measures
    from .result import Start

    halves = []
    for start, line in ((problem.start, crossing.before), (problem.goal, crossing.after)):
        plan = plan_half(replace(problem, start=start, goal=line[-1]), BezierPath.from_samples(line, problem.degree))
        if not plan.solved:
            return None
        halves.append(plan)
    first, second = halves[0], _reversed(halves[1])
    before, after = first.path(1.0)[0], second.path(0.0)[0]
    pieces, lengths = [first.path, second.path], np.array([first.path_length_m, second.path_length_m])
    active, turn = list(problem.active), after - before
    turned = np.abs(turn).max() > STILL
    # The turn's share of s is its share of the joint travel; the halves share the rest as the
    # tool's length, so the tool keeps one speed on both.
    travel = sum(_joint_travel(piece, active) for piece in pieces)
    share = float(np.linalg.norm(turn[active]) / (np.linalg.norm(turn[active]) + travel)) if turned else 0.0
    widths = list((1 - share) * lengths / lengths.sum())
    passages = ()
    if turned:
        pieces.insert(1, joint_linear(before, after, problem.degree))
        widths.insert(1, share)
        passages = (Passage(crossing.joint + 1, tuple(float(x) for x in crossing.point),
                            (float(widths[0]), float(widths[0] + share)), float(turn[crossing.joint]),
                            crossing.fraction, crossing.miss),)
    path = joined(pieces, widths)
    kin = kinematics(problem.robot)
    measured = path_measures(kin, problem.metric, problem.active, path)
    estimates = [m.error_estimate for m in (first.mesh, second.mesh)]
    estimate = None if None in estimates else float(np.dot(estimates, lengths) / lengths.sum())
    stops = [m.stopped for m in (first.mesh, second.mesh)]
    mesh = Mesh(path.intervals, first.mesh.refinements + second.mesh.refinements, estimate,
                None if estimate is None else bool(estimate <= problem.tolerance),
                next((why for why in stops if why != "tolerance"), stops[0]))  # the halves' worse
    chosen = Start("axis_passage", True, f"{first.chosen.status}, {second.chosen.status}",
                   first.chosen.iterations + second.chosen.iterations,
                   first.solve_time_s + second.solve_time_s,
                   first.chosen.objective + second.chosen.objective, measured.end_effector_length)
    p0, p1 = kin.position_many(np.stack([problem.start, problem.goal]))
    return replace(
        first, message=f"IPOPT: {first.chosen.status} on both halves of the straight line, from its inverse "
                       f"kinematics; joint {crossing.joint + 1} turns in place on its axis between them",
        path=path, start=problem.start, goal=problem.goal, chosen=chosen,
        starts=(chosen,), straight_line_m=float(np.linalg.norm(p1 - p0)),
        path_length_m=measured.end_effector_length, sqrt_energy=float(np.sqrt(max(measured.energy, 0.0))),
        max_limit_violation_rad=limit_violation(problem.robot, path), mesh=mesh, passages=passages)


def _axis(robot, q: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint j's axis in space at q: (unit direction, a point on it) [m]; fixed while no joint
    before j moves."""
    axis, point = np.asarray(robot.axes[j], float), np.asarray(robot.points[j], float)
    if j == 0:
        return axis / np.linalg.norm(axis), point
    g = np.asarray(ca.evalf(joint_frames(robot, ca.DM(q))[j - 1]))
    direction = g[:3, :3] @ axis
    return direction / np.linalg.norm(direction), g[:3, :3] @ point + g[:3, 3]


def _onto_axis(kin, start: np.ndarray, point: np.ndarray, active, j: int, s: np.ndarray) -> np.ndarray | None:
    """Configurations (len(s), n) along the line from p(start) to ``point`` on joint j's axis:
    the line's inverse kinematics up to the last sample, and there (where joint j is free) the
    others solved with joint j kept where the line brings it. None where that fails."""
    out = line_ik(kin, start, point, active, s[:-1])
    if out is None:
        return None
    seed = 2 * out[-1] - out[-2]  # extrapolated to the axis
    others = tuple(a for a in active if a != j)
    end = point_ik(kin, seed, point, others)
    if np.linalg.norm(kin.position_many(end[None, :])[0] - point) > IN_PLACE:
        return None
    return np.vstack([out, end])


def _reversed(plan):
    """A half planned from the goal to the axis, run the other way."""
    path = plan.path
    d = path.degree
    control = path.control[:, ::-1].copy()
    breaks = None if path.breaks is None else (1.0 - path.breaks[::-1]).copy()
    return replace(plan, path=BezierPath(control, d, breaks), start=plan.goal, goal=plan.start)


def _joint_travel(path: BezierPath, active: list[int]) -> float:
    """The joint-space length of ``path`` over the active joints [rad], on 64 samples a piece."""
    q = path(np.linspace(0.0, 1.0, 64 * path.intervals + 1))[:, active]
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
