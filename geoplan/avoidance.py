"""Collocation solves that keep the arm clear of obstacles between its check points too.

The NLP imposes clearance only at its check points (every mesh node and Gauss point). Between
two checks Delta s apart a sphere centre moves at most v Delta s (v its largest speed |dc/ds|),
so a clearance of margin = v Delta s / 2 at the checks keeps it >= 0 in between. Only the
clearance rows near their margin are imposed (an active set), which keeps each IPOPT iteration
small; the rows left out are checked after each solve.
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
    """Solve ``nlp`` from ``guess``, keeping every link sphere clear of the obstacles between the
    check points too (see the module docstring); without obstacles, a plain solve.

    v comes from the previous path (the guess first); after each solve the clearance is checked
    on a dense resample (20 points per interval) and, while it is negative, the margin grows and
    the solve is repeated from the last solution. Returns (solution, margin [m]). ``exact_guess``
    (see CollocationNLP.solve) holds only without obstacles: the straight line may cross them;
    ``warm``: the guess solves the problem at a larger eps (see CollocationNLP.solve)."""
    if problem.obstacles is None:
        return nlp.solve(problem.start, problem.goal, guess, eps, targets, exact_guess=exact_guess,
                         warm=warm), 0.0
    from .collision import clearance

    ends = clearance(problem.robot, problem.obstacles, np.stack([problem.start, problem.goal]))
    cap = 0.9 * max(float(ends.min()), 0.0)  # the fixed ends must satisfy their own checks
    margin, path, solves = min(_margin(problem, guess, nlp), cap), guess, []
    for _ in range(MARGIN_ROUNDS):
        solves += solve_active(nlp, problem, path, eps, targets, margin, warm)
        solution = solves[-1]
        worst = dense_clearance(problem, solution.path)
        if not solution.success or worst >= 0.0:
            break
        path = solution.path
        margin = min(max(_margin(problem, path, nlp), margin) - worst, cap)
    return replace(solution, iterations=sum(s.iterations for s in solves),
                   solve_time_s=sum(s.solve_time_s for s in solves)), margin


def solve_active(nlp, problem, guess, eps: float, targets, margin: float,
                 warm: bool = False) -> list:
    """The solves of ``nlp`` from ``guess`` with an active set of clearance rows, the last one
    its solution: the rows within ACTIVE_DISTANCE of their ``margin`` on the current path are
    imposed, and the solve is repeated from its solution with the rows it brought that near,
    until every row left out clears its margin by ACTIVE_DISTANCE / 2 there. Those rows are
    inactive, so the last solution solves the whole NLP (after ACTIVE_ROUNDS repeats it may not,
    and the caller's dense clearance check still catches a path that enters an obstacle)."""
    p, path, solves = problem, guess, []
    clear = nlp.clearances(p.start, p.goal, guess, p.obstacles, margin)
    rows = np.flatnonzero(clear < ACTIVE_DISTANCE)
    for _ in range(ACTIVE_ROUNDS):
        solves.append(subset_nlp(nlp, tuple(rows.tolist())).solve(
            p.start, p.goal, path, eps, targets, p.obstacles, margin, warm=warm))
        clear = nlp.clearances(p.start, p.goal, solves[-1].path, p.obstacles, margin)
        left_out = np.setdiff1d(np.flatnonzero(clear < ACTIVE_DISTANCE / 2), rows)
        if not solves[-1].success or not len(left_out):
            break
        rows, path = np.union1d(rows, np.flatnonzero(clear < ACTIVE_DISTANCE)), solves[-1].path
    return solves


def _margin(problem, path, nlp) -> float:
    """v_max * (largest gap between clearance checks) / 2 along ``path`` [m]."""
    from .collision import sphere_centres

    s = dense_samples(problem.intervals)
    c = sphere_centres(problem.robot, path(s))
    speed = np.linalg.norm(np.diff(c, axis=1), axis=0).max() / (s[1] - s[0])
    gap = 1.0 / (problem.intervals * (nlp.degree + 1)) * 1.5  # Gauss points are not uniform
    return 0.5 * speed * gap


def dense_clearance(problem, path) -> float:
    """Smallest clearance [m] of any link sphere on 20 samples per interval (+inf: no obstacles)."""
    from .collision import clearance

    if problem.obstacles is None:
        return float("inf")
    s = dense_samples(problem.intervals)
    return float(clearance(problem.robot, problem.obstacles, path(s)).min())
