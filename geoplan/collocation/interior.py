"""IPOPT's primal-dual interior point restricted to a box: the solve of a collocation NLP
without constraint rows (no obstacles, no free ends), on banded Newton systems.

Such an NLP minimises the energy over the joint-limit box. IPOPT (Wachter & Biegler 2006) solves
it with a primal-dual barrier method, and without constraints its filter line search is an
Armijo search on the barrier function. This module takes the same steps with IPOPT's rules and
constants: the starting point pushed into the box (bound_push, bound_frac), bound multipliers
starting at 1, the monotone barrier update (mu_init, barrier_tol_factor, kappa_mu 0.2,
theta_mu 1.5), the fraction to the boundary max(0.99, 1 - mu), the multipliers' own step and
their kappa_sigma safeguard, IPOPT's inertia correction (a multiple of the identity added until
the Newton matrix is positive definite: from 1e-4, raised 100-fold, or 8-fold once a shift has
been needed, and a third of the last shift first in the next iteration), the objective scaled
by its largest gradient entry (nlp_scaling_max_gradient 100), and its convergence tests (dual
infeasibility and complementarity, scaled by the multipliers' size, at most ``tol``; or at most
acceptable_tol in acceptable_iter iterations in a row, which IPOPT reports as
Solved_To_Acceptable_Level). Its iterates follow IPOPT's: on 20 random problems the same
iteration counts in 17 (within 10 % in the others) and the same minima, to 6e-8 rad
(tests/test_interior.py).

Our own code because it is measured worth its lines: the Newton matrix of the box problem is the
energy's Hessian, banded, plus a diagonal, and its banded Cholesky (newton.BAND_SOLVE) costs
microseconds, while IPOPT's general machinery (MUMPS, its bookkeeping, CasADi's callbacks) costs
a third or more of each solve: a random problem's fine and coarse solves take 0.6 to 0.67 of
IPOPT's time, and a 1000-problem sweep 0.81 of it (benchmarks/results.md). Anything that is not
a converged solve (a line search that finds no lower barrier value, steps cut short in
STALL_ITERATIONS iterations in a row, no convergence within max_iter) returns None, and the
caller solves with IPOPT from the same guess.
"""

from __future__ import annotations

import numpy as np

from .newton import NewtonResult

KAPPA_MU, THETA_MU = 0.2, 1.5              # the barrier's decrease: min(kappa mu, mu^theta)
TAU_MIN = 0.99                             # fraction to the boundary, at least
KAPPA_SIGMA = 1e10                         # how far a multiplier may leave mu / slack
FIRST_SHIFT, MIN_SHIFT, MAX_SHIFT = 1e-4, 1e-20, 1e40  # inertia correction's shifts of the diagonal
SHIFT_UP_FIRST, SHIFT_UP, SHIFT_DOWN = 100.0, 8.0, 1 / 3
ETA_PHI = 1e-8                             # Armijo's sufficient decrease
MULTIPLIER_SCALE = 100.0                   # IPOPT's s_max: multipliers above it scale the test
MAX_GRADIENT = 100.0                       # nlp_scaling_max_gradient
HALVINGS = 40                              # backtracking steps before the search gives up
# Steps cut this often (to 1/1024 of the longest) in this many iterations in a row: stalled. Seen
# next to the solution (the optimality error 2e-11, tol 1e-12), where the log barrier of a
# variable 1e-13 from its limit rises by more than the step saves: IPOPT moves such a bound out
# by 1.8e-12 (its slack_move) and goes on; here IPOPT takes over.
STALL_HALVINGS, STALL_ITERATIONS = 10, 5
ACCEPTABLE_ITER = 15                       # IPOPT's default acceptable_iter


def box_interior_point(terms, value, pattern, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                       band_solve, options: dict) -> NewtonResult | None:
    """The minimum of f on the box [lower, upper] (finite) from ``x0``, or None (see the module
    docstring). ``terms(x)`` returns (f, its gradient, its Hessian's entries at ``pattern``'s
    places), ``value(x)`` f alone; variables whose bounds are equal are fixed. ``options``: IPOPT's
    (tol, acceptable_tol, acceptable_iter, max_iter, mu_init, bound_push, bound_frac,
    barrier_tol_factor, with their "ipopt." prefix)."""
    tol, max_iter = options["ipopt.tol"], options["ipopt.max_iter"]
    acceptable_tol = options.get("ipopt.acceptable_tol", 1e-6)
    acceptable_iter = options.get("ipopt.acceptable_iter", ACCEPTABLE_ITER)
    mu, barrier_factor = options.get("ipopt.mu_init", 0.1), options.get("ipopt.barrier_tol_factor", 10.0)
    push, frac = options.get("ipopt.bound_push", 1e-2), options.get("ipopt.bound_frac", 1e-2)
    free = lower < upper
    lo, up = lower[free], upper[free]
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    width = up - lo
    y = np.clip(x[free], lo + np.minimum(push * np.maximum(1.0, np.abs(lo)), frac * width),
                up - np.minimum(push * np.maximum(1.0, np.abs(up)), frac * width))
    x[free] = y
    f, g, h = terms(x)
    scale = min(1.0, MAX_GRADIENT / max(np.abs(g[free]).max(initial=0.0), 1e-300))
    z_lo, z_up = np.ones_like(y), np.ones_like(y)
    inside = np.nextafter(lo, np.inf), np.nextafter(up, -np.inf)
    s_lo, s_up = y - lo, up - y
    logs = np.log(s_lo).sum() + np.log(s_up).sum()
    shift_last, stalled, acceptable = 0.0, 0, 0
    for iteration in range(max_iter + 1):
        gradient = scale * g[free]
        size = max(MULTIPLIER_SCALE, (z_lo.sum() + z_up.sum()) / max(2 * y.size, 1)) / MULTIPLIER_SCALE
        dual = np.abs(gradient - z_lo + z_up).max(initial=0.0)
        products = s_lo * z_lo, s_up * z_up

        def error(barrier: float) -> float:
            complementarity = max(np.abs(products[0] - barrier).max(initial=0.0),
                                  np.abs(products[1] - barrier).max(initial=0.0))
            return max(dual, complementarity) / size

        optimality = error(0.0)
        if optimality <= tol:
            return NewtonResult(x, float(f), iteration)
        acceptable = acceptable + 1 if optimality <= acceptable_tol else 0
        if acceptable == acceptable_iter:
            return NewtonResult(x, float(f), iteration, "Solved_To_Acceptable_Level")
        if iteration == max_iter:
            return None
        while mu > tol / 10 and error(mu) <= barrier_factor * mu:
            mu = max(tol / 10, min(KAPPA_MU * mu, mu ** THETA_MU))
        tau = max(TAU_MIN, 1.0 - mu)
        matrix = pattern.band(h, free) * scale
        matrix[:, 0] += z_lo / s_lo + z_up / s_up
        barrier_gradient = gradient - mu / s_lo + mu / s_up
        step, shift_last = _shifted_solve(band_solve, matrix, -barrier_gradient, shift_last)
        if step is None:
            return None
        dz_lo = mu / s_lo - z_lo - z_lo / s_lo * step
        dz_up = mu / s_up - z_up + z_up / s_up * step
        # the slack a step shrinks: the lower one where it falls, else the upper one
        alpha = _to_boundary(np.where(step < 0, s_lo, s_up), -np.abs(step), tau)
        alpha_z = min(_to_boundary(z_lo, dz_lo, tau), _to_boundary(z_up, dz_up, tau))
        phi = scale * f - mu * logs
        slope = barrier_gradient @ step
        for halving in range(HALVINGS):
            # strictly inside: a slack the fraction to the boundary leaves positive can round to 0
            trial_y = np.clip(y + alpha * step, *inside)
            trial = x.copy()
            trial[free] = trial_y
            full = halving == 0  # the first trial is usually taken: its derivatives are the next step's
            f_trial, *derivatives = terms(trial) if full else (value(trial),)
            trial_s = trial_y - lo, up - trial_y
            trial_logs = np.log(trial_s[0]).sum() + np.log(trial_s[1]).sum()
            phi_trial = scale * f_trial - mu * trial_logs
            if phi_trial <= phi + ETA_PHI * alpha * slope + 10 * np.finfo(float).eps * abs(phi):
                break
            alpha /= 2
        else:
            return None
        stalled = stalled + 1 if halving >= STALL_HALVINGS else 0
        if stalled == STALL_ITERATIONS:
            return None
        x, y, f, (s_lo, s_up), logs = trial, trial_y, f_trial, trial_s, trial_logs
        g, h = derivatives if full else terms(x)[1:]
        z_lo = np.clip(z_lo + alpha_z * dz_lo, mu / (KAPPA_SIGMA * s_lo), KAPPA_SIGMA * mu / s_lo)
        z_up = np.clip(z_up + alpha_z * dz_up, mu / (KAPPA_SIGMA * s_up), KAPPA_SIGMA * mu / s_up)
    return None


def _shifted_solve(band_solve, matrix: np.ndarray, rhs: np.ndarray, shift_last: float) -> tuple:
    """(the solution of (matrix + shift I) x = rhs for the least shift that IPOPT's inertia
    correction tries and that makes it positive definite, the last positive shift), or
    (None, shift_last) past MAX_SHIFT. ``matrix``: band_solve's band, left unchanged."""
    solution = band_solve(matrix.copy(), rhs)
    if solution is not None:
        return solution, shift_last
    shift = FIRST_SHIFT if shift_last == 0.0 else max(MIN_SHIFT, SHIFT_DOWN * shift_last)
    while shift <= MAX_SHIFT:
        shifted = matrix.copy()
        shifted[:, 0] += shift
        solution = band_solve(shifted, rhs)
        if solution is not None:
            return solution, shift
        shift *= SHIFT_UP_FIRST if shift_last == 0.0 else SHIFT_UP
    return None, shift_last


def _to_boundary(slack: np.ndarray, step: np.ndarray, tau: float) -> float:
    """The largest step length in (0, 1] that keeps slack + alpha step >= (1 - tau) slack."""
    falling = step < 0
    return float(min(1.0, (-tau * slack[falling] / step[falling]).min(initial=np.inf)))
