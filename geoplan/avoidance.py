"""Collocation solves that keep the arm's link capsules clear of obstacles between the checks too.

The NLP imposes clearance only at its check points (every mesh node and Gauss point), where its
rows keep every link capsule clear by a margin (geoplan.collision). Between two checks at most
Delta s apart (the largest gap of the check points) a link point moving at speed v loses at most
v Delta s / 2 of clearance before the nearer check, so the margin is v Delta s / 2 with v the
largest link-sphere speed on a dense resample (of the guess, then of each solution), and the
solve is repeated with a larger margin while the exact clearance on the dense resample is
negative. That v is sampled, not a bound: the result says "by construction" only where the
margin also covers collision.speed_bound, which holds for every s (a margin driven by that
bound grew without end on youbot_obstacle). Only the clearance rows near their margin are
imposed (an active set), which keeps each IPOPT iteration small; the rows left out are checked
after each solve.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .collocation import subset_nlp
from .measures import dense_samples


MARGIN_ROUNDS = 4
# [m] clearance rows (one link sphere and obstacle at one check point) within this of their
# margin are imposed; the rest are left out of the NLP while they stay clear by half of it.
ACTIVE_DISTANCE = 0.05
ACTIVE_ROUNDS = 8


def solve_clear(nlp, problem, guess, eps: float, targets, exact_guess: bool = False,
                warm: bool = False):
    """Solve ``nlp`` from ``guess``, keeping every link capsule clear of the obstacles between
    the check points too (see the module docstring); without obstacles, a plain solve.

    The margin is v Delta s / 2 with v the largest speed of a link sphere's centre on a dense
    resample of the guess, then of each solution while its exact clearance on the dense resample
    is negative (the margin grows by the shortfall and the solve is repeated). Returns
    (solution, margin [m], whether that margin also covers collision.speed_bound, a speed bound
    that holds: then the capsules clear the obstacles for every s by construction).
    ``exact_guess`` (see CollocationNLP.solve) holds only without obstacles: the straight line
    may cross them; ``warm``: the guess solves the problem at a larger eps (see CollocationNLP.solve)."""
    if problem.obstacles is None:
        return nlp.solve(problem.start, problem.goal, guess, eps, targets, exact_guess=exact_guess,
                         warm=warm), 0.0, True
    margin, path, solves = required_margin(problem, guess, nlp), guess, []
    for _ in range(MARGIN_ROUNDS):
        solves += solve_active(nlp, problem, path, eps, targets, margin, warm)
        solution = solves[-1]
        worst = dense_clearance(problem, solution.path)
        if not solution.success or worst >= 0.0:
            break
        path = solution.path
        margin = max(required_margin(problem, path, nlp), margin) - worst
    guaranteed = bool(solution.success and margin >= required_margin(problem, solution.path, nlp, bound=True))
    return replace(solution, iterations=sum(s.iterations for s in solves),
                   solve_time_s=sum(s.solve_time_s for s in solves)), float(margin), guaranteed


def solve_active(nlp, problem, guess, eps: float, targets, margin: float,
                 warm: bool = False) -> list:
    """The solves of ``nlp`` from ``guess`` with an active set of clearance rows, the last one
    its solution: the rows within ACTIVE_DISTANCE of their ``margin`` on the current path are
    imposed, and the solve is repeated from its solution with the rows it brought that near,
    until every row left out clears its margin by ACTIVE_DISTANCE / 2 there. Those rows are
    inactive, so the last solution solves the whole NLP (after ACTIVE_ROUNDS repeats it may not,
    and the caller's dense clearance check still catches a path that enters an obstacle)."""
    p, path, solves = problem, guess, []
    varies = _varying_rows(nlp)  # the rows of a fixed end are constants: never imposed
    clear = nlp.clearances(p.start, p.goal, guess, p.obstacles, margin)
    rows = np.intersect1d(np.flatnonzero(clear < ACTIVE_DISTANCE), varies)
    for _ in range(ACTIVE_ROUNDS):
        solves.append(subset_nlp(nlp, tuple(rows.tolist())).solve(
            p.start, p.goal, path, eps, targets, p.obstacles, margin, warm=warm))
        clear = nlp.clearances(p.start, p.goal, solves[-1].path, p.obstacles, margin)
        left_out = np.setdiff1d(np.intersect1d(np.flatnonzero(clear < ACTIVE_DISTANCE / 2), varies), rows)
        if not solves[-1].success or not len(left_out):
            break
        rows = np.union1d(rows, np.intersect1d(np.flatnonzero(clear < ACTIVE_DISTANCE), varies))
        path = solves[-1].path
    return solves


def _varying_rows(nlp) -> np.ndarray:
    """The clearance rows that depend on the path: all but the checks at a fixed end."""
    checks = np.arange(nlp.check_points)
    keep = np.ones(len(checks), bool)
    keep[0], keep[-1] = nlp.free_ends[0], nlp.free_ends[1]
    return (checks[keep][:, None] * nlp.n_conditions + np.arange(nlp.n_conditions)).ravel()


def required_margin(problem, path, nlp, bound: bool = False) -> float:
    """The margin [m] that keeps the capsules clear between the checks along ``path``: v Delta s / 2,
    Delta s the largest gap between two checks, v the largest speed of a link sphere's centre on
    a dense resample or (``bound``) collision.speed_bound, which holds for every point of every
    link; with ``bound``, also v Delta s_1 - g(end) for the first and last gaps at a fixed end,
    whose rows are not imposed (g its exact clearance)."""
    from .collision import clearance, speed_bound, sphere_centres
    from .collocation.sparsity import check_points

    gaps = np.diff(check_points(nlp.intervals, nlp.degree)[1])
    if not bound:
        s = dense_samples(problem.intervals)
        c = sphere_centres(problem.robot, path(s))
        v = np.linalg.norm(np.diff(c, axis=1), axis=0).max() / (s[1] - s[0])
        return float(0.5 * v * gaps.max())
    v = speed_bound(problem.robot, path)
    needed = [0.5 * v * gaps.max()]
    for end, (q, gap) in enumerate(((path(0.0)[0], gaps[0]), (path(1.0)[0], gaps[-1]))):
        if not nlp.free_ends[end]:
            needed.append(v * gap - float(clearance(problem.robot, problem.obstacles, q[None, :])[0]))
    return float(max(needed))


def dense_clearance(problem, path) -> float:
    """Smallest exact clearance [m] of the link capsules on 20 samples per interval (+inf: no
    obstacles)."""
    from .collision import clearance

    if problem.obstacles is None:
        return float("inf")
    s = dense_samples(problem.intervals)
    return float(clearance(problem.robot, problem.obstacles, path(s)).min())
