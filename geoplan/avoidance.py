"""Collocation solves that keep the arm's link capsules clear of obstacles for every s, by construction.

The NLP imposes clearance only at its check points (every mesh node and Gauss point), where its
rows keep every link capsule a margin m clear (geoplan.collision). Between two checks c, c + 1,
h apart, the clearance g falls no faster than a bound L_c on the speed of every link point
there (collision.gap_speed_bounds), so on the whole gap g >= (G_c + G_c+1 - L_c h) / 2, G the
clearance the link spheres prove at the checks (collision.proven_clearance). The smallest of
these over the gaps, ``clearance_bound``, is a lower bound on the capsules' clearance for every
s: where it is >= 0 the path is clear by construction (the dense exact check confirms it). The
margin is max L_c h / 2 over the gaps (at a fixed end, whose rows are constants and not
imposed, L h - G_end for its gap), from the guess, then from each solution, grown and the solve
repeated while the bound is negative. A round that fails to converge (with a larger margin,
say) leaves the last converged one. Only the clearance rows near the margin are imposed (an
active set), which keeps each IPOPT iteration small; the rows left out are checked after each
solve.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .collocation import CollocationSolution, subset_nlp
from .guesses import at_target
from .kinematics import kinematics
from .measures import dense_samples


MARGIN_ROUNDS = 6
# each round gives the margin the last solution asks for and this much more, so that the next
# solution, which bends a little further round the obstacle, usually needs no more
MARGIN_GROWTH = 1.1
# [m] clearance rows (one link sphere and obstacle at one check point) within this of their
# margin are imposed; the rest are left out of the NLP while they stay clear by half of it.
ACTIVE_DISTANCE = 0.01
ACTIVE_ROUNDS = 8


def solve_clear(nlp, problem, guess, eps: float, targets, exact_guess: bool = False,
                warm: bool = False):
    """Solve ``nlp`` from ``guess``, keeping every link capsule clear of the obstacles for every
    s (see the module docstring); without obstacles, a plain solve.

    Returns (solution, the margin imposed [m], the solution's clearance bound [m], a lower bound
    on its capsules' clearance for every s; +inf without obstacles). ``exact_guess`` (see
    CollocationNLP.solve) holds only without obstacles: the straight line may cross them;
    ``warm``: the guess solves the problem at a larger eps (see CollocationNLP.solve)."""
    if _stays_at_the_start(nlp, problem, guess, targets):
        # The goal is the start, and the guess stays there: energy 0, the least there is, its
        # gradient exactly 0 and every row met (the ends at their targets, the start's clearance),
        # a KKT point with multipliers 0 that a solve would only blur (by 1e-11 rad).
        solution = CollocationSolution(path=guess, success=True, status="Solve_Succeeded", iterations=0,
                                       solve_time_s=0.0, objective=0.0, solver="at_rest")
        bound = float("inf") if problem.obstacles is None else clearance_bound(problem, guess, nlp)
        return solution, 0.0, bound
    if problem.obstacles is None:
        return nlp.solve(problem.start, problem.goal, guess, eps, targets, exact_guess=exact_guess,
                         warm=warm), 0.0, float("inf")
    margin, path, solves, kept = required_margin(problem, guess, nlp), guess, [], None
    for _ in range(MARGIN_ROUNDS):
        solves += solve_active(nlp, problem, path, eps, targets, margin, warm,
                               solves[-1].multipliers if solves else None)
        if not solves[-1].success:
            break  # keep the last converged round, if any
        path = solves[-1].path
        kept = solves[-1], margin, clearance_bound(problem, path, nlp)
        if kept[2] >= 0.0:
            break
        margin = max(MARGIN_GROWTH * required_margin(problem, path, nlp), margin)
    solution, margin, bound = kept or (solves[-1], margin, -float("inf"))
    return replace(solution, iterations=sum(s.iterations for s in solves),
                   solve_time_s=sum(s.solve_time_s for s in solves)), float(margin), float(bound)


def _stays_at_the_start(nlp, problem, guess, targets) -> bool:
    """Whether the goal is the start, ``guess`` stays there, and the tool is at each free end's
    target there (guesses.at_target: not where its inverse kinematics failed)."""
    if not (np.array_equal(problem.start, problem.goal) and guess.at_rest):
        return False
    kin = kinematics(problem.robot)
    return all(at_target(kin, problem.start, targets[:, end]) for end in (0, 1) if nlp.free_ends[end])


def solve_active(nlp, problem, guess, eps: float, targets, margin: float,
                 warm: bool = False, multipliers: dict | None = None) -> list:
    """The solves of ``nlp`` from ``guess`` with an active set of clearance rows, the last one
    its solution: the rows within ACTIVE_DISTANCE of their ``margin`` on the current path are
    imposed, and the solve is repeated from its solution with the rows it brought that near,
    until every row left out clears its margin by ACTIVE_DISTANCE / 2 there. Those rows are
    inactive, so the last solution solves the whole NLP (after ACTIVE_ROUNDS repeats it may not,
    and the caller's dense clearance check still catches a path that enters an obstacle).
    Each repeat starts from its solution's multipliers, the first from ``multipliers`` (those
    of ``guess``, a solution at another margin; None: a cold start)."""
    p, path, solves = problem, guess, []
    varies = _varying_rows(nlp)  # the rows of a fixed end are constants: never imposed
    clear = nlp.clearances(p.start, p.goal, guess, p.obstacles, margin)
    rows = np.intersect1d(np.flatnonzero(clear < ACTIVE_DISTANCE), varies)
    for _ in range(ACTIVE_ROUNDS):
        solves.append(subset_nlp(nlp, tuple(rows.tolist())).solve(
            p.start, p.goal, path, eps, targets, p.obstacles, margin, warm=warm,
            multipliers=solves[-1].multipliers if solves else multipliers))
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


def _gaps(problem, path, nlp) -> tuple[np.ndarray, np.ndarray]:
    """(the most the clearance can fall across each gap between two checks, L_c h_c [m], the
    clearance the link spheres prove at each check, G [m]) along ``path``."""
    from .collision import gap_speed_bounds, proven_clearance
    from .collocation.sparsity import check_points

    s = check_points(nlp.intervals, nlp.degree)[1]
    fall = gap_speed_bounds(problem.robot, path, s) * np.diff(s)
    return fall, proven_clearance(problem.robot, problem.obstacles, path(s))


def required_margin(problem, path, nlp) -> float:
    """The margin [m] that proves ``path`` clear for every s (see the module docstring)."""
    fall, proven = _gaps(problem, path, nlp)
    needed = fall / 2
    for end, gap in enumerate((0, -1)):  # a fixed end's gap: its own clearance stands in
        if not nlp.free_ends[end]:
            needed[gap] = fall[gap] - proven[gap if end == 0 else -1]
    return float(max(needed.max(), 0.0))


def clearance_bound(problem, path, nlp) -> float:
    """A lower bound [m] on the clearance of ``path``'s capsules for every s: the smallest
    (G_c + G_c+1 - L_c h_c) / 2 over the gaps between the checks (see the module docstring)."""
    fall, proven = _gaps(problem, path, nlp)
    return float(np.min((proven[:-1] + proven[1:] - fall) / 2))


def dense_clearance(problem, path) -> float:
    """Smallest exact clearance [m] of the link capsules on 20 samples per interval (+inf: no
    obstacles)."""
    from .collision import clearance

    if problem.obstacles is None:
        return float("inf")
    s = dense_samples(problem.intervals)
    return float(clearance(problem.robot, problem.obstacles, path(s)).min())
