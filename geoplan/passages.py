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

With ``collocation.passages`` (:func:`limit_passage`), a plan off the straight line (joint limits
in the way) that passes next to the axis is replaced by the limit it approximates: both halves
planned to a point on the axis with joint j free there, the point moved along the axis towards
where the halves' unit tangents balance (the first variation of the length) or the arm reaches
no further, and the shortest of the points tried kept.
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
# A path off the line this close to the axis [m] approximates a turn in place there (see
# refinement.NEAR_SINGULAR) and is tried as a passage, with collocation.passages.
AXIS_NEAR = 1e-3
NEAR_SAMPLES = 16   # samples per interval where the path's nearest approach is sought
ON_LINE = 1e-9      # a plan this close to the straight line's length (relative) is the line
Z_STEP = 1e-3       # [m] the first moves of the axis point
Z_STEPS = 12        # half pairs planned at most in the search along the axis (see _search)
BALANCED = 1e-8     # |d length / dz| [1] at which the axis point is the best
Z_TOLERANCE = 1e-10  # [m] a smaller move of the axis point ends the search


@dataclass(frozen=True)
class Passage:
    """Where a path turns in place on a joint's axis (summary.json's ``passages``)."""

    joint: int                    # 1-based, as in the problem file's ``active``
    point_m: tuple                # (3,) the tool's point on the axis [m]
    s: tuple                      # (begin, end): the path parameters of the turn
    turn_rad: float               # the joint's turn, signed [rad]
    line_fraction: float          # where along the straight line it comes closest to the axis (0 to 1 when it crosses)
    miss_m: float                 # the straight line's distance from the axis there [m]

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
    t, miss = _closest_approach(p0, p1, axis, through)
    if t is None:
        return None  # the line runs along the axis
    d = p1 - p0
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
    halves = []
    for start, line in ((problem.start, crossing.before), (problem.goal, crossing.after)):
        plan = plan_half(replace(problem, start=start, goal=line[-1]), BezierPath.from_samples(line, problem.degree))
        if not plan.solved:
            return None
        halves.append(Half(plan.path, plan.path_length_m, plan.mesh, plan.chosen.status, plan.chosen.iterations,
                           plan.solve_time_s, plan.chosen.objective, plan.final_regularization,
                           plan.chosen.solver))
    message = (f"{_solver_words(halves)}: {halves[0].status} on both halves of the straight line, from its inverse "
               f"kinematics; joint {crossing.joint + 1} turns in place on its axis between them")
    return _joined_plan(problem, halves, crossing, message)


def limit_passage(problem, plan, refine_half):
    """Where ``plan`` (a PathPlan off the straight line) brings the tool within AXIS_NEAR of the
    first active joint's axis, the limit it approximates: both halves planned to the axis point
    (the joint left free there, see CollocationNLP.solve's ``loose_goal``), the point moved
    along the axis towards the shortest sum (see _search, on its derivative: _balance), joined
    by the turn in place. ``refine_half(nlp, path, start, goal,
    loose_goal)`` -> (path, Mesh) refines a half. None where it does not apply or is not shorter.
    """
    from .collocation import build_nlp
    from .measures import end_effector_length
    from .planner import POLISHED_REGULARIZATION, moves_inactive

    p = problem
    # A moving inactive joint would move the axis; no path is shorter than the line; the halves
    # are solved at the problem's regularisation, not polished to a smaller one as plans are.
    if (not isinstance(p.metric, ArcLength) or p.obstacles is not None or any(p.free_ends)
            or moves_inactive(p) or not plan.solved or plan.passages
            or plan.path_length_m <= plan.straight_line_m * (1 + ON_LINE)
            or p.regularization > POLISHED_REGULARIZATION):
        return None
    kin, j = kinematics(p.robot), min(p.active)
    axis, through = _axis(p.robot, p.start, j)
    s = np.linspace(0.0, 1.0, NEAR_SAMPLES * plan.path.intervals + 1)
    offsets = kin.position_many(plan.path(s)) - through
    distance = np.linalg.norm(offsets - np.outer(offsets @ axis, axis), axis=1)
    nearest = int(np.argmin(distance))
    s_axis = float(s[nearest])
    if distance[nearest] > AXIS_NEAR or not END_MARGIN <= s_axis <= 1 - END_MARGIN:
        return None
    nlp = build_nlp(p.robot, p.metric, p.active, max(p.intervals // 2, 4), p.degree)
    others = tuple(a for a in p.active if a != j)
    seed = plan.path(s_axis)[0]
    sections = (lambda u: plan.path(np.asarray(u) * s_axis), lambda u: plan.path(1 - np.asarray(u) * (1 - s_axis)))
    warm = [None, None]
    spent = np.zeros((2, 2))  # per half: IPOPT iterations and seconds over every axis point tried

    def on_axis(z):
        """The configuration with the tool on the axis at z [m], or None (outside the limits)."""
        return _at_point(kin, seed, through + z * axis, others)

    def halves(z):
        """(both halves' paths to the axis point at z, their length [m], its derivative in z), or None."""
        q_axis = on_axis(z)
        if q_axis is None:
            return None
        out = []
        for side, end in enumerate((p.start, p.goal)):
            guess = warm[side] or nlp.resample(sections[side])
            control = guess.control.copy()
            control[list(others), -1] = q_axis[list(others)]
            goal = control[:, -1].copy()
            solution = nlp.solve(end, goal, BezierPath(control, guess.degree, guess.breaks), p.regularization,
                                 refined=warm[side] is not None, loose_goal=j)
            spent[side] += solution.iterations, solution.solve_time_s
            if not solution.success:
                return None
            out.append(solution)
        for side in (0, 1):
            warm[side] = out[side].path
        paths = [solution.path for solution in out]
        length = sum(end_effector_length(kin, path) for path in paths)
        return out, length, _balance(kin, paths, axis)

    nearest_z = float(offsets[nearest] @ axis)
    # The first axis point inside the limits, at or next to the nearest approach's.
    z = next((z for z in nearest_z + Z_STEP * np.array([0, -0.1, 0.1, -0.3, 0.3, -1, 1])
              if on_axis(z) is not None), None)
    if z is None:
        return None
    found = _search(halves, on_axis, z)
    if found is None:
        return None
    z, (solutions, _, balance), at_end, moves = found
    half_plans = []
    for side, end in enumerate((p.start, p.goal)):
        solution = solutions[side]
        path, mesh = refine_half(nlp, solution.path, end, solution.path(1.0)[0], j)
        half_plans.append(Half(path, end_effector_length(kin, path), mesh, solution.status, int(spent[side, 0]),
                               float(spent[side, 1]), solution.objective, p.regularization, solution.solver))
    point = through + z * axis
    fraction, miss = _closest_approach(*kin.position_many(np.stack([p.start, p.goal])), axis, through)
    crossing = Crossing(j, point, fraction, miss, half_plans[0].path(1.0)[0], half_plans[1].path(1.0)[0])
    where = ("where the halves' tangents balanced" if abs(balance) <= BALANCED else
             "the last the arm reaches on it within its limits" if at_end else
             f"the shortest of {moves} tried on it")
    refined = _balance(kin, [half.path for half in half_plans], axis)  # d length / dz of the refined halves
    message = (f"{_solver_words(half_plans)}: {half_plans[0].status} on both halves to joint {j + 1}'s axis, "
               f"where it turns in place; the axis point {where} (d length / dz {refined:.1e} once refined)")
    through_plan = _joined_plan(p, half_plans, crossing, message)
    if not through_plan.path_length_m < plan.path_length_m:
        return None
    return replace(through_plan, starts=plan.starts + through_plan.starts)


def _closest_approach(p0, p1, axis, through) -> tuple[float | None, float | None]:
    """(t, distance [m]): where the line p0 + t (p1 - p0) comes closest to the axis (unit
    direction, a point), unclipped, and how close; (None, None) for a line along the axis."""
    d, e = p1 - p0, p0 - through
    d_normal, e_normal = d - (d @ axis) * axis, e - (e @ axis) * axis
    if not d_normal @ d_normal > 0:
        return None, None
    t = float(-(e_normal @ d_normal) / (d_normal @ d_normal))
    return t, float(np.linalg.norm(e_normal + t * d_normal))


def _search(halves, on_axis, z: float):
    """The axis point of the shortest halves, from z [m]: steps downhill in d length / dz,
    doubling while its sign holds, then the sign change bracketed by false position (Illinois),
    or the last point the arm reaches when the steps get there first. Of the points tried, the
    shortest (near a singularity the halves' discretisation blurs d length / dz by about 1e-5):
    (z, halves(z), whether z is that last point, the pairs planned), or None when the halves at
    z cannot be planned."""
    result = halves(z)
    if result is None:
        return None
    step, tried = Z_STEP, [(z, result, False)]
    ends = {np.sign(result[2]): (z, result[2])}  # the latest point where the balance is < 0, > 0
    last = np.sign(result[2])
    while len(tried) < Z_STEPS and abs(result[2]) > BALANCED:
        if len(ends) == 2:
            (za, ga), (zb, gb) = ends[-1], ends[1]
            z_new = (za * gb - zb * ga) / (gb - ga)
        else:
            z_new = z - np.sign(result[2]) * step
            step *= 2
        end_reached = on_axis(z_new) is None
        if end_reached:  # beyond the axis points the arm reaches: the last of them
            z_new = _last_inside(on_axis, z, z_new)
        if abs(z_new - z) <= Z_TOLERANCE:
            tried[-1] = (z, result, tried[-1][2] or end_reached)  # z itself may be the last point
            break
        trial = halves(z_new)
        if trial is None:
            break
        z, result = z_new, trial
        tried.append((z, result, end_reached))
        side = np.sign(result[2])
        if side == last and -side in ends:  # the same end moved twice: halve the other's weight
            other = ends[-side]
            ends[-side] = (other[0], other[1] / 2)
        ends[side], last = (z, result[2]), side
    return (*min(tried, key=lambda point: point[1][1]), len(tried))


def _last_inside(on_axis, inside: float, outside: float) -> float:
    """The last z [m] from ``inside`` towards ``outside`` where ``on_axis`` finds a configuration,
    by bisection to Z_TOLERANCE."""
    while abs(outside - inside) > Z_TOLERANCE:
        middle = (inside + outside) / 2
        if on_axis(middle) is None:
            outside = middle
        else:
            inside = middle
    return inside


def _balance(kin, paths: list[BezierPath], axis: np.ndarray) -> float:
    """d(length)/dz of two halves meeting on the axis at z: the first variation of a length is
    the unit tangent at its moving end, so the two arrivals' unit tool velocities along the axis,
    summed (the second half runs from the goal, so its arrival is the passage's departure reversed)."""
    total = 0.0
    for path in paths:
        q, dq = path(1.0)[0], path(1.0, 1)[0]
        velocity = kin.velocity_many(q, dq)[0]
        total += float(velocity @ axis / np.linalg.norm(velocity))
    return total


@dataclass(frozen=True)
class Half:
    """One side of a passage, planned from its end of the problem to the axis."""

    path: BezierPath              # from the problem's start or goal to the axis
    path_length_m: float
    mesh: Mesh
    status: str                   # IPOPT's (see result.Start)
    iterations: int
    solve_time_s: float
    objective: float
    final_regularization: float   # eps of the path
    solver: str = "ipopt"         # see result.Start


def _solver_words(halves: list[Half]) -> str:
    """Who solved the halves, in words ("IPOPT", or "IPOPT and projected Newton")."""
    from .result import SOLVER_NAMES
    return " and ".join(dict.fromkeys(SOLVER_NAMES[half.solver] for half in halves))


def _joined_plan(problem, halves: list[Half], crossing: Crossing, message: str):
    """The PathPlan of the two halves (the second planned from the goal) joined by the turn."""
    from .measures import limit_violation, path_measures
    from .result import PathPlan, Start

    first, second = halves[0], replace(halves[1], path=_reversed(halves[1].path))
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
    estimates = [h.mesh.error_estimate for h in halves]
    estimate = None if None in estimates else float(np.dot(estimates, lengths) / lengths.sum())
    stops = [h.mesh.stopped for h in halves]
    met = None if estimate is None else bool(estimate <= problem.tolerance) and "limit_contact" not in stops
    mesh = Mesh(path.intervals, sum(h.mesh.refinements for h in halves), estimate, met,
                next((why for why in stops if why != "tolerance"), stops[0]))  # the halves' worse
    chosen = Start("axis_passage", True, f"{first.status}, {second.status}",
                   sum(h.iterations for h in halves), sum(h.solve_time_s for h in halves),
                   sum(h.objective for h in halves), measured.end_effector_length,
                   solver=f"{first.solver}, {second.solver}")
    p0, p1 = kin.position_many(np.stack([problem.start, problem.goal]))
    return PathPlan(
        status="solved", message=message, path=path, start=problem.start, goal=problem.goal,
        chosen=chosen, starts=(chosen,), straight_line_m=float(np.linalg.norm(p1 - p0)),
        path_length_m=measured.end_effector_length, sqrt_energy=float(np.sqrt(max(measured.energy, 0.0))),
        max_limit_violation_rad=limit_violation(problem.robot, path),
        regularization=problem.regularization, final_regularization=min(h.final_regularization for h in halves),
        intervals=problem.intervals, degree=problem.degree, mesh=mesh, passages=passages)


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
    end = _at_point(kin, seed, point, tuple(a for a in active if a != j))
    return None if end is None else np.vstack([out, end])


def _at_point(kin, seed: np.ndarray, point: np.ndarray, joints: tuple[int, ...]) -> np.ndarray | None:
    """A configuration near ``seed`` putting the tool within IN_PLACE of ``point`` [m] by moving
    ``joints`` (guesses.point_ik), inside the limits; None where there is none."""
    q = point_ik(kin, seed, point, joints)
    robot = kin.robot
    inside = np.all(q >= robot.lower) and np.all(q <= robot.upper)
    return q if inside and np.linalg.norm(kin.position_many(q[None, :])[0] - point) <= IN_PLACE else None


def _reversed(path: BezierPath) -> BezierPath:
    """A half planned from the goal to the axis, run the other way."""
    control = path.control[:, ::-1].copy()
    breaks = None if path.breaks is None else (1.0 - path.breaks[::-1]).copy()
    return BezierPath(control, path.degree, breaks)


def _joint_travel(path: BezierPath, active: list[int]) -> float:
    """The joint-space length of ``path`` over the active joints [rad], on 64 samples a piece."""
    q = path(np.linspace(0.0, 1.0, 64 * path.intervals + 1))[:, active]
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
