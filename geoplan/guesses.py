"""Initial guesses for collocation: the straight-line inverse kinematics and the joint-linear path.

Where the end-effector's straight line from p(start) to p(goal) can be followed inside the joint
limits, its inverse kinematics (continued from the start) is the exact arc-length geodesic, so
starting IPOPT there makes the planner find the straight line whenever it exists.
"""

from __future__ import annotations

import ctypes
from functools import cache

import casadi as ca
import numpy as np

from .compiled import batch_function, compiled_by, key_of, native_call, point_function, upgraded
from .kinematics import Kinematics, tool_pose
from .measures import quadrature_grid, squared_speeds

IK_TOLERANCE = 1e-12      # [m] position residual accepted at every sample
AT_TARGET = 1e-9          # [m] a tool this close to a Cartesian end's target is at it (at_target)
SINGULAR_VALUE_MIN = 1e-6  # [m/rad] below it the line passes too close to a singularity
STILL_LENGTH = 1e-12      # [m or rad, the metric's unit] a path this short does not move
# Every 25th sample is continued from the last, the rest solved at once from the interpolation;
# where that fails (near a singularity, or the line leaves the limits), every 5th. Measured on
# 200 line-feasible youBot lines (tests/test_refinement.py): 25 alone lost 14; both found all
# 200 in 2.2 ms a line where 5 alone took 4.9; the paper example's 1.8 ms instead of 4.3; 200
# random paper-like lines (most leave the limits) 2.5 ms as before.
CONTINUATION = (25, 5)
NEWTON_ITERATIONS = 30    # a sample that needs more has failed

# _knots_in_python's loop in C, around the compiled Newton step ik_newton_step (q, target) ->
# (q_next, |residual at q|). Codes: 0 every knot solved, 1 Newton failed, 2 outside the limits.
_CONTINUATION_LOOP = """
#include <math.h>
CASADI_SYMBOL_EXPORT int geoplan_continue_ik(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, const double* start, const double* goal, const double* p0,
    const double* p1, const double* knots_s, long long n_knots, const int* moved,
    const double* lower, const double* upper, double tolerance, int iterations, double* solved) {{
  double q[{n}], previous[{n}], next[{n}], target[3], residual;
  long long m;
  int i, j, it, converged;
  arg[0] = q; arg[1] = target; res[0] = next; res[1] = &residual;
  for (j = 0; j < {n}; ++j) q[j] = previous[j] = start[j];
  for (m = 0; m < n_knots; ++m) {{
    const double sm = knots_s[m];
    for (j = 0; j < {n}; ++j) {{
      const double guess = m > 1 ? 2 * q[j] - previous[j] : q[j];
      previous[j] = q[j];
      q[j] = moved[j] ? guess : start[j] + sm * (goal[j] - start[j]);
    }}
    for (i = 0; i < 3; ++i) target[i] = p0[i] + sm * (p1[i] - p0[i]);
    converged = 0;
    for (it = 0; it < iterations; ++it) {{
      int finite = 1;
      if (ik_newton_step(arg, res, iw, w, 0)) return 1;
      if (residual < tolerance) {{ converged = 1; break; }}
      for (j = 0; j < {n}; ++j) if (!isfinite(next[j])) finite = 0;
      if (!finite) return 1;
      for (j = 0; j < {n}; ++j) q[j] = next[j];
    }}
    if (!converged) return 1;
    for (j = 0; j < {n}; ++j) {{
      if (q[j] < lower[j] || q[j] > upper[j]) return 2;
      solved[m * {n} + j] = q[j];
    }}
  }}
  return 0;
}}
"""


def straight_line_ik(kin: Kinematics, start: np.ndarray, goal: np.ndarray,
                     active: tuple[int, ...], s: np.ndarray) -> np.ndarray | None:
    """Configurations (len(s), n) that put the end-effector on the line at s, or None if there are none.

    :func:`line_ik` from the start to the goal's end-effector position. None also when the line
    ends on another inverse kinematics branch than the goal's. With redundant joints the end's
    self-motion to the goal is blended in linearly (a guess, no longer exactly on the line).
    """
    s = np.asarray(s, dtype=float)
    out = line_ik(kin, start, kin.position_many(goal[None, :])[0], active, s, goal)
    if out is None:
        return None
    miss = goal - out[-1]
    if len(active) <= 3 and np.abs(miss).max() > 1e-6:
        return None  # the line leads to another inverse-kinematics branch than the goal's
    # Redundant joints: the line's end differs from the goal by a self-motion; blend it in.
    return out + s[:, None] * miss


def line_ik(kin: Kinematics, start: np.ndarray, target: np.ndarray, active: tuple[int, ...],
            s: np.ndarray, goal: np.ndarray | None = None) -> np.ndarray | None:
    """Configurations (len(s), n) putting the end-effector at p(start) + s (target - p(start)),
    continued from the start; the inactive joints move linearly to ``goal``'s (None: they stay).

    Newton's method on the active joints, continued from the start along every CONTINUATION-th
    sample in turn (least-squares steps, so redundant joints move as little as possible); the
    samples between are then solved all at once from the interpolated configurations. Where
    that fails with the longer steps it is done again with the shorter. None when a sample does
    not converge, leaves the joint limits or comes near a singularity.
    """
    s = np.asarray(s, dtype=float)
    goal = start if goal is None else goal
    for spacing in CONTINUATION:
        out = _continued(kin, start, target, tuple(active), s, goal, spacing)
        if out is not None:
            return out
    return None


def _continued(kin: Kinematics, start, target, active: tuple[int, ...], s, goal, spacing: int):
    """:func:`line_ik` continued along every ``spacing``-th sample, or None."""
    robot = kin.robot
    step, steps, loop = _newton_step(robot, active)
    p0, p1 = kin.position_many(start[None, :])[0], np.asarray(target, dtype=float)
    knots = np.unique(np.append(np.arange(0, len(s), spacing), len(s) - 1))
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    solved = (_knots_natively if loop is not None else _knots_in_python)(
        loop or step, robot, active, start, goal, p0, p1, s[knots])
    if solved is None:
        return None  # outside the limits at a knot: the check of every sample below would say so
    guess = np.column_stack([np.interp(s, s[knots], solved[:, j]) for j in range(robot.dof)])
    out = _newton(lambda x, t: [out.reshape(x.shape[0], -1) for out in steps(x, t)], guess,
                  p0 + s[:, None] * (p1 - p0))
    if out is None:
        return None
    if not _singular_values_at_least(kin.jacobian_many(out)[:, :, list(active)], SINGULAR_VALUE_MIN):
        return None
    if np.any(out < robot.lower) or np.any(out > robot.upper):
        return None
    return out


def _knots_in_python(step, robot, active, start, goal, p0, p1, knots_s):
    """The configurations (len(knots_s), n) on the line at ``knots_s``, each Newton's from the
    last two (extrapolated), inactive joints moving linearly to ``goal``'s; None where Newton
    fails or a knot leaves the joint limits."""
    inactive = [j for j in range(robot.dof) if j not in active]
    q = start.copy()
    previous = q.copy()
    solved = np.empty((len(knots_s), robot.dof))
    for m, sm in enumerate(knots_s):
        guess = 2 * q - previous if m > 1 else q.copy()
        previous = q
        q = guess
        q[inactive] = start[inactive] + sm * (goal[inactive] - start[inactive])
        q = _newton(lambda x, t: [out.ravel() for out in step(x, t)], q, p0 + sm * (p1 - p0))
        if q is None or np.any(q < robot.lower) or np.any(q > robot.upper):
            return None
        solved[m] = q
    return solved


def _knots_natively(loop, robot, active, start, goal, p0, p1, knots_s):
    """:func:`_knots_in_python` in C (_CONTINUATION_LOOP around the compiled Newton step): the
    same iterations, without a Python call for each Newton step (42 steps, about 1 ms, on the
    paper example's line)."""
    solved = np.empty((len(knots_s), robot.dof))
    moved = np.array([j in active for j in range(robot.dof)], dtype=np.int32)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (start, goal, p0, p1, knots_s, robot.lower, robot.upper)]
    work = loop.work()
    function = loop.extra("geoplan_continue_ik")
    pointer = lambda a: ctypes.c_void_p(a.ctypes.data)  # noqa: E731
    code = function(work.arg, work.res, pointer(work.iw), pointer(work.w), *map(pointer, arrays[:5]),
                    ctypes.c_longlong(len(knots_s)), pointer(moved), *map(pointer, arrays[5:]),
                    ctypes.c_double(IK_TOLERANCE), ctypes.c_int(NEWTON_ITERATIONS), pointer(solved))
    return solved if code == 0 else None


def _singular_values_at_least(jac: np.ndarray, bound: float) -> bool:
    """Whether every singular value of every Jacobian (m, 3, k) is at least ``bound``: from
    sigma_min^2 >= det(Gram) / trace(Gram)^(r - 1) (r = min(3, k); its other eigenvalues are each
    below the trace), by SVD only where that does not decide (0.13 against 0.9 ms at 251 samples)."""
    gram = np.einsum("mik,mil->mkl", jac, jac) if jac.shape[2] <= 3 else np.einsum("mki,mli->mkl", jac, jac)
    trace = np.einsum("mkk->m", gram)
    with np.errstate(divide="ignore", invalid="ignore"):
        sure = np.linalg.det(gram) / trace ** (gram.shape[1] - 1) >= bound**2
    rest = jac[~sure]
    return not len(rest) or bool(np.linalg.svd(rest, compute_uv=False).min() >= bound)


def _newton(step, q: np.ndarray, target: np.ndarray, iterations: int = NEWTON_ITERATIONS) -> np.ndarray | None:
    """Iterate step(q, target) -> (q_next, |residual at q|) until every residual is below the
    tolerance; q and target one configuration (n,), (3,) or many (m, n), (m, 3). None if not."""
    for _ in range(iterations):
        q_next, residual = step(q, target)
        if np.all(residual < IK_TOLERANCE):
            return q
        if not np.all(np.isfinite(q_next)):
            return None
        q = q_next
    return None


def at_target(kin: Kinematics, q: np.ndarray, target: np.ndarray) -> bool:
    """Whether the tool at ``q`` is within AT_TARGET of ``target`` [m]: whether :func:`point_ik`
    reached it (where it fails it returns its seed)."""
    return bool(np.linalg.norm(np.asarray(kin.position(q)).ravel() - target) < AT_TARGET)


def point_ik(kin: Kinematics, seed: np.ndarray, target: np.ndarray,
             active: tuple[int, ...]) -> np.ndarray:
    """A configuration near ``seed`` putting the tool at ``target`` [m] by moving the active
    joints (least-squares Newton steps); ``seed`` itself when Newton fails or leaves the limits."""
    robot, step = kin.robot, _newton_step(kin.robot, tuple(active))[0]
    q = np.asarray(seed, dtype=float).copy()
    for _ in range(50):
        q_next, residual = step(q, target)
        if residual[0, 0] < IK_TOLERANCE:
            inside = np.all(q >= robot.lower) and np.all(q <= robot.upper)
            return q if inside else np.asarray(seed, dtype=float)
        delta = q_next.ravel() - q
        if not np.all(np.isfinite(delta)):
            break
        q = q + delta / max(1.0, np.abs(delta).max() / 0.5)  # at most 0.5 rad a step
    return np.asarray(seed, dtype=float)


def _newton_step(robot, active: tuple[int, ...]):
    """step(q (n,), target (3,)) -> (q + dq, |target - p(q)|) [rad, m]: a Gauss-Newton step on the
    active joints, the least-norm one when they are redundant; compiled, called natively at one
    point and (the second function) at many; third, for _CONTINUATION_LOOP, a native call of its
    own (the loop repoints its arguments), or None while the step is interpreted: the calls of
    the step as compiled as it is now (geoplan.compiled.upgraded)."""
    return _step_calls(upgraded(_step_function(robot, active)))


@cache  # by the function: the calls of its library's function once the library is there
def _step_calls(function: ca.Function) -> tuple:
    return point_function(function), batch_function(function), native_call(function)


@cache
def _step_function(robot, active: tuple[int, ...]) -> ca.Function:
    """The Newton step of :func:`_newton_step` as a function, compiled (or queued for it)."""
    def build():
        a = list(active)
        q, target = ca.SX.sym("q", robot.dof), ca.SX.sym("target", 3)
        p = tool_pose(robot, q)[:3, 3]
        jac = ca.jacobian(p, q)[:, a]
        residual = target - p
        if len(a) >= 3:
            dq = ca.mtimes(jac.T, ca.solve(ca.mtimes(jac, jac.T), residual))
        else:
            dq = ca.solve(ca.mtimes(jac.T, jac), ca.mtimes(jac.T, residual))
        q_next = ca.vertcat(*[q[j] + dq[a.index(j)] if j in a else q[j] for j in range(robot.dof)])
        return (ca.Function("ik_newton_step", [q, target], [q_next, ca.norm_2(residual)]),)

    loop = _CONTINUATION_LOOP.format(n=robot.dof)
    return compiled_by(key_of("ik_newton_step", robot, active), build, extra_source=loop)[0]


def at_constant_speed(path, robot, metric, active: tuple[int, ...], eps: float, s: np.ndarray,
                      pieces_per_interval: int = 8) -> np.ndarray | None:
    """The points (len(s), n) of ``path`` (a BezierPath) reparameterised to constant speed in the
    metric G + eps I on the active joints, at the parameters s; None for a path that does not
    move (shorter than STILL_LENGTH). A geodesic has constant speed, so a refine of a coarse
    solution starts from it (see planner._refine_start). The length is integrated on
    ``pieces_per_interval`` pieces of each of the path's intervals (measures.quadrature_grid:
    no point where the speed may jump) and interpolated linearly between them."""
    pieces = path.intervals * pieces_per_interval
    points, weights = quadrature_grid(path, pieces)
    dq = path(points, 1)
    squared = (squared_speeds(robot, metric, active, path(points), dq)
               + eps * np.sum(dq[:, list(active)] ** 2, axis=1))
    pace = (weights * np.sqrt(np.maximum(squared, 0.0))).reshape(pieces, -1).sum(axis=1)
    if not pace.sum() > STILL_LENGTH:
        return None
    pace = np.maximum(pace, 1e-9 * pace.max())  # the length strictly increasing along the path
    length = np.concatenate([[0.0], np.cumsum(pace)])  # at the pieces' ends
    ends = np.linspace(0.0, 1.0, pieces + 1)
    return path(np.interp(np.asarray(s, dtype=float) * length[-1], length, ends))


def via_point_guesses(start: np.ndarray, goal: np.ndarray, active: tuple[int, ...],
                      lower: np.ndarray, upper: np.ndarray) -> dict[str, "callable"]:
    """Piecewise-linear paths start -> via -> goal, the via point the joint-space midpoint with one
    active joint pushed by +-half of its half-range (clipped to the limits): elbow up or down,
    joint 1 one way or the other. Two guesses per active joint, named 'via_q<j><+|->'."""
    mid = (np.asarray(start, float) + np.asarray(goal, float)) / 2
    guesses = {}
    for j in active:
        for sign, tag in ((1.0, "+"), (-1.0, "-")):
            via = mid.copy()
            via[j] = np.clip(mid[j] + sign * (upper[j] - lower[j]) / 4, lower[j], upper[j])

            def path(s, order=0, via=via):
                s = np.atleast_1d(np.asarray(s, dtype=float))[:, None]
                first, second = s < 0.5, s >= 0.5
                return (first * (start + 2 * s * (via - start)) + second * (via + (2 * s - 1) * (goal - via))
                        if order == 0 else np.zeros((len(s), len(start))))
            guesses[f"via_q{j + 1}{tag}"] = path
    return guesses
