"""Error-controlled mesh refinement of a collocation solution.

The collocation is a Ritz method: it minimises the energy E over piecewise polynomials. Its error
estimate is hierarchical, as in finite elements (Bank & Smith, "A posteriori error estimates
based on hierarchical bases", 1993; Deuflhard's Newton decrease): for each interval, the energy
that halving it would save, its two halves' interior control points free and every other one
held, by one Newton step from the current solution, eta_k = g^T H^-1 g / 2 (g, H the energy's
gradient and Hessian in those points; the halves hold the solution exactly). Where the path
rides a joint limit the control points there that the gradient pushes outward are held, and so
is each point that the step would take past a limit, on it, the others' step solved again until
none crosses (the minimum of the quadratic model inside the limits: within 10 % of what a
re-solve saves on youbot_joint_limit, where cutting the step short at the first limit crossed
left 1/7000 of it). The control points bound the path, so it leaves a limit at a mesh node; the
gain of moving that point off the node is no halving's, and there the estimate can understate
the error (a random problem's refined mesh: 1.1e-11 estimated, 9.1e-10 true; youbot_joint_limit
refined once: 9.5e-17 and 4.8e-9), so a path on a limit never counts as within the tolerance
(Mesh.stopped "limit_contact"). Degree-d paths converge as E_h - E* ~ h^(2d), so
E_h - E* ~ sum eta_k / (1 - 4^-d), and since E >= L^2 with equality at constant speed, the
relative error of the length in the metric is at most about half the relative error of the
energy:

    error_estimate = sum eta_k / ((1 - 4^-d) 2 E_h).

Refining splits the intervals that hold half of the estimate (Doerfler marking), grades them
towards the worst (GRADING_PASSES) and re-solves from the split solution, which is the same path
(so IPOPT starts at it), until the estimate is within the tolerance, the mesh has
``max_intervals``, MAX_ROUNDS re-solves are done or a re-solve stagnates (STAGNATION). Where the
worst intervals meet a joint limit (see _at_limits) or, off the straight line, come next to a rank
loss of the metric (see _near_singular) it is not tried: the estimate is reported, and ``Mesh.stopped``
says why. Meshes with obstacles are left uniform: the clearance proofs (geoplan.collision) are
written for uniform gaps.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
import numpy as np

from .compiled import batch_function
from .collocation.energy import interval_functions
from .path import BezierPath, halving

MARKED_SHARE = 0.5    # Doerfler's theta: split the fewest intervals holding this share of the estimate
AT_LIMIT = 1e-9       # [rad] a control point this close to a joint limit is held there
MAX_ROUNDS = 12       # re-solves at most
# A re-solve that cut the estimate by less than this factor stops refining: the error sits where
# the path meets a joint limit (q'' jumps there), and halving converges too slowly to pay.
STAGNATION = 1 / 4
GRADING_PASSES = 2    # further halvings of the marked intervals' halves before each re-solve
# Where the worst intervals come this close to a rank loss of the metric (the r-th eigenvalue of
# G over the largest, r its rank almost everywhere) and the path is not known to be smooth, the
# path approximates a limit that is not: a turn in place on the joint-1 axis, a stretched elbow
# touching the workspace's boundary. Halving gains 1.5-3 a re-solve there. Measured on 200
# random paper-like problems: of the 142 paths whose worst intervals reach below 1e-4, 82 were
# refined (planning the 200 took 2.2 times as long) and 6 met 1e-9 only through it; above,
# 36 of 47 met it.
NEAR_SINGULAR = 1e-4
SINGULAR_SAMPLES = 17  # configurations per interval where that is checked


@dataclass(frozen=True)
class Mesh:
    """The mesh a plan ended on and how it got there (summary.json's ``mesh``)."""

    intervals: int
    refinements: int                # re-solves on a refined mesh that converged
    error_estimate: float | None    # estimated relative error of the metric length (a bound of it:
                                    # stopped "lower_bound"); None: not estimated
    # error_estimate <= collocation.tolerance, where the estimate sees the whole error (not
    # stopped "limit_contact")
    tolerance_met: bool | None = None
    # Why refinement ended: "tolerance", "max_intervals", "max_rounds", "stagnation" (a re-solve
    # gained less than 1 / STAGNATION), "joint_limit", "singular" (see _at_limits, _near_singular),
    # "limit_contact" (the estimate is within the tolerance, but the path rides a joint limit:
    # see _rides_a_limit),
    # "solve_failed", "not_refined" (collocation.refine false), "lower_bound" (the energy came
    # within the tolerance of the metric's lower bound: the estimate is then planner.bound_gap,
    # a bound of the error, and nothing is refined); None: not estimated.
    stopped: str | None = None


def interval_errors(nlp, path: BezierPath, start: np.ndarray, goal: np.ndarray, eps: float,
                    which: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(eta_k: the energy halving each interval would save, for the intervals ``which`` (None:
    all (N,)), the path's discrete energy E_h), in the NLP's regularised metric, for ``path`` on
    its own mesh (the NLP's robot, metric, active joints and degree are used, not its mesh)."""
    robot, active, d = nlp.robot, list(nlp.active), nlp.degree
    value_of, terms_of = _batched(robot, nlp.metric, nlp.active, d, nlp.moving)
    k, n_int, mesh = len(active), path.intervals, path.mesh
    which = np.arange(n_int) if which is None else np.asarray(which, dtype=int)
    count, size = len(which), k * (d + 1)
    blocks = path.control[active][:, np.arange(n_int)[:, None] * d + np.arange(d + 1)]  # (k, N, d + 1)
    energy = float(np.sum(value_of(*_arguments(nlp, start, goal, blocks, mesh[:-1], np.diff(mesh), eps))[0]))

    left, right = halving(d)
    halves = np.stack([blocks[:, which] @ left.T, blocks[:, which] @ right.T], axis=2)  # (k, n, 2, d + 1)
    width = np.repeat(np.diff(mesh)[which] / 2, 2)
    lower = np.repeat(mesh[which], 2) + np.tile([0.0, 1.0], count) * width
    args = _arguments(nlp, start, goal, halves.reshape(k, 2 * count, d + 1), lower, width, eps)
    # Per half: the gradient and the Hessian's upper triangle in its control points, joint fastest.
    _, grad, hess = terms_of(*args)
    hess = hess.reshape(2 * count, size, size).transpose(0, 2, 1)
    hess = hess + np.transpose(np.triu(hess, 1), (0, 2, 1))
    full = k * (2 * d + 1)  # both halves' control points, joint fastest
    h_split = np.zeros((count, full, full))
    g_split = np.zeros((count, full))
    h_split[:, :size, :size] += hess[0::2]
    h_split[:, k * d:, k * d:] += hess[1::2]
    g_split[:, :size] += grad[0::2]
    g_split[:, k * d:] += grad[1::2]
    interior = np.arange(k, full - k)
    h_in, g_in = h_split[:, interior][:, :, interior], g_split[:, interior]
    points = halves.transpose(1, 2, 3, 0)  # (n, 2, d + 1, k)
    values = np.concatenate([points[:, 0, :], points[:, 1, 1:]], axis=1).reshape(count, full)[:, interior]
    lo = np.tile(robot.lower[active], 2 * d + 1)[interior]
    hi = np.tile(robot.upper[active], 2 * d + 1)[interior]
    # The energy the halves' quadratic model saves at its minimum inside the limits (the new
    # control points values - step): a point that a step would take past a limit is fixed there,
    # and the others' step solved again, until no point crosses (an active set; a point at a
    # limit that the gradient pushes outward starts fixed where it is).
    low, high = values - hi, values - lo  # the steps that keep each point inside its limits
    fixed = ((values - lo <= AT_LIMIT) & (g_in > 0)) | ((hi - values <= AT_LIMIT) & (g_in < 0))
    bound = np.zeros_like(values)  # the step of a fixed point: 0, or onto the limit it crossed
    for _ in range(len(interior) + 1):
        step = _step_with_fixed(h_in, g_in, fixed, bound)
        crossing = ((step > high) | (step < low)) & ~fixed
        if not crossing.any():
            break
        bound = np.where(crossing, np.clip(step, low, high), bound)
        fixed = fixed | crossing
    step = np.clip(step, low, high)  # (should the active set not have settled)
    saved = np.einsum("ni,ni->n", g_in, step) - 0.5 * np.einsum("ni,nij,nj->n", step, h_in, step)
    return np.maximum(saved, 0.0), energy


def _step_with_fixed(h: np.ndarray, g: np.ndarray, fixed: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """Each interval's Newton step H^-1 g with the ``fixed`` points' steps set to ``bound``."""
    free = ~fixed
    rhs = np.where(free, g - np.einsum("nij,nj->ni", h, np.where(fixed, bound, 0.0)), bound)
    system = np.where(free[:, :, None] & free[:, None, :], h, 0.0) + np.einsum(
        "ij,ni->nij", np.eye(h.shape[1]), fixed.astype(float))
    try:
        return np.linalg.solve(system, rhs[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        return np.einsum("nij,nj->ni", np.linalg.pinv(system), rhs)


def error_estimate(errors: np.ndarray, energy: float, degree: int) -> float:
    """The estimated relative error of the metric length (see the module docstring)."""
    if not energy > 0:
        return 0.0
    return float(errors.sum() / ((1 - 4.0**-degree) * 2 * energy))


def marked(errors: np.ndarray, room: int) -> np.ndarray:
    """The intervals to halve: the fewest holding MARKED_SHARE of the estimate, at most ``room``."""
    order = np.argsort(errors)[::-1]
    count = int(np.searchsorted(np.cumsum(errors[order]), MARKED_SHARE * errors.sum()) + 1)
    return np.sort(order[:max(1, min(count, room))])


def refine(nlp, path: BezierPath, start, goal, eps: float, targets, tolerance: float,
           max_intervals: int, solve: bool = True, smooth: bool = True,
           loose_goal: int | None = None) -> tuple[BezierPath, Mesh]:
    """Refine ``path`` (a solution on ``nlp``'s mesh) until its error estimate is within
    ``tolerance`` or the mesh has ``max_intervals``: (the last converged path, its Mesh).
    ``solve`` False only estimates. ``smooth`` False: the path is not known to be smooth next to
    a rank loss of the metric (see NEAR_SINGULAR). ``loose_goal``: see CollocationNLP.solve."""
    from .collocation import CollocationNLP

    refinements, previous = 0, np.inf
    for _ in range(MAX_ROUNDS + 1):
        errors, energy = interval_errors(nlp, path, start, goal, eps)
        estimate = error_estimate(errors, energy, nlp.degree)
        stopped = _stop(nlp, path, errors, estimate, previous, refinements, solve, tolerance,
                        max_intervals, smooth)
        if stopped:
            break
        split = _graded_split(nlp, path, errors, start, goal, eps, max_intervals)
        finer = CollocationNLP(nlp.robot, nlp.metric, nlp.active, split.intervals, nlp.degree,
                               nlp.free_ends, moving=nlp.moving, mesh=tuple(split.mesh.tolist()))
        solution = finer.solve(start, goal, split, eps, targets, refined=True, loose_goal=loose_goal)
        if not solution.success:
            stopped = "solve_failed"
            break
        nlp, path, refinements, previous = finer, solution.path, refinements + 1, estimate
    met = bool(estimate <= tolerance) and stopped != "limit_contact"
    return path, Mesh(path.intervals, refinements, estimate, met, stopped)


def _stop(nlp, path, errors, estimate, previous, refinements, solve, tolerance, max_intervals,
          smooth) -> str | None:
    """Why refinement ends here (see Mesh.stopped), or None to go on."""
    if estimate <= tolerance:
        return "limit_contact" if _rides_a_limit(nlp, path) else "tolerance"
    if not solve:
        return "not_refined"
    if path.intervals >= max_intervals:
        return "max_intervals"
    if refinements == MAX_ROUNDS:
        return "max_rounds"
    if estimate > STAGNATION * previous:
        return "stagnation"
    worst = marked(errors, path.intervals)  # and their neighbours:
    near = np.unique(np.clip(np.concatenate([worst - 1, worst, worst + 1]), 0, path.intervals - 1))
    if _at_limits(nlp, path, near):
        return "joint_limit"
    if not smooth and _near_singular(nlp, path, near):
        return "singular"
    return None


def _at_limits(nlp, path: BezierPath, intervals: np.ndarray) -> bool:
    """Whether a control point of ``intervals`` is at a joint limit: there the error sits where
    the path meets the limit (q'' jumps), halving gains about a factor 2 a time (measured: 1e-4
    to 1e-7 took 12 re-solves), and refining is not tried."""
    d = path.degree
    return _any_at_a_limit(nlp, path, (intervals[:, None] * d + np.arange(d + 1)).ravel())


def _rides_a_limit(nlp, path: BezierPath) -> bool:
    """Whether a control point of ``path`` other than its ends' is at a joint limit: the path
    then leaves the limit at a mesh node (the control points bound it), an error of the node's
    place that no halving's estimate sees (see the module docstring)."""
    return _any_at_a_limit(nlp, path, np.arange(1, path.control.shape[1] - 1))


def _any_at_a_limit(nlp, path: BezierPath, columns: np.ndarray) -> bool:
    """Whether an active joint's control point in ``columns`` is within AT_LIMIT of a limit."""
    active = list(nlp.active)
    points = path.control[active][:, columns]
    lower, upper = nlp.robot.lower[active, None], nlp.robot.upper[active, None]
    return bool(np.any((points - lower <= AT_LIMIT) | (upper - points <= AT_LIMIT)))


def _near_singular(nlp, path: BezierPath, intervals: np.ndarray) -> bool:
    """Whether ``intervals`` come within NEAR_SINGULAR of a rank loss of G."""
    from .metrics import metric_batch, structural_rank

    k, rank = len(nlp.active), structural_rank(nlp.robot, nlp.metric, nlp.active)
    if nlp.moving or rank == 0:
        return False  # G alone does not tell: the inactive joints' rates count too
    s = (path.mesh[intervals, None] + np.diff(path.mesh)[intervals, None]
         * np.linspace(0.0, 1.0, SINGULAR_SAMPLES)).ravel()
    g = metric_batch(nlp.robot, nlp.metric, nlp.active)(path(s))[0].reshape(-1, k, k)
    eigenvalues = np.linalg.eigvalsh(g)[:, ::-1]  # descending
    return bool(np.min(eigenvalues[:, rank - 1] / eigenvalues[:, 0]) < NEAR_SINGULAR)


def _graded_split(nlp, path: BezierPath, errors: np.ndarray, start, goal, eps: float,
                  max_intervals: int) -> BezierPath:
    """``path`` with the marked intervals halved, then (GRADING_PASSES times) the marked ones of
    those halves again, by the estimate of the split path: where the error sits at a point (the
    path passing near a singularity, where q' grows like a root), each pass puts a finer piece
    next to it, so one re-solve gains several halvings."""
    candidates = np.arange(path.intervals)
    for grading in range(GRADING_PASSES + 1):
        room = max_intervals - path.intervals
        if room <= 0:
            break
        chosen = candidates[marked(errors, room)]
        path = path.split(chosen)
        halves = chosen + np.arange(len(chosen))  # the first half of each, in the split mesh
        candidates = np.sort(np.concatenate([halves, halves + 1]))
        if grading < GRADING_PASSES:  # nlp: only its robot and metric are used
            errors = interval_errors(nlp, path, start, goal, eps, which=candidates)[0]
    return path


@cache
def _batched(robot, metric, active: tuple[int, ...], degree: int, moving: bool) -> tuple:
    """The batch calls (see compiled.batch_function) of the interval functions that the error
    estimate uses: the energy, and the energy, gradient and Hessian at once."""
    value, _, _, terms = interval_functions(robot, metric, active, degree, moving)
    return batch_function(value), batch_function(terms)


def _arguments(nlp, start, goal, control, lower, width, eps) -> tuple:
    """The interval functions' batch inputs (one row per interval, see compiled.batch_function)
    for intervals [lower, lower + width] with ``control`` (k, intervals, d + 1)."""
    inputs = nlp.interval_inputs(start, goal, lower, width, eps)
    return (control.transpose(1, 2, 0).reshape(len(width), -1), *inputs)
