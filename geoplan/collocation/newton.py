"""Projected Newton steps on the joint-limit box: the solve of a collocation NLP without
constraint rows from a guess that already nearly solves it.

Such guesses are the straight line's IK, a coarser mesh's solution split, and the solution at a
larger regularisation (CollocationNLP.solve's exact_guess, refined and warm). From them IPOPT
takes 2 to 20 iterations, and its fixed cost per solve and per iteration (MUMPS's factorizations
of the KKT system, its bookkeeping) is most of the time. Newton's method on the energy with its
exact Hessian, which is banded (a banded Cholesky, O(n b^2)), converges there in a few steps.
The joint limits are the box of Bertsekas' projected Newton method: a variable at a limit (or
within AT_LIMIT of it) that the gradient pushes out is held there, the others take the Newton
step, and every step is projected back onto the box.

The answer is certified as IPOPT's is: the projected gradient (IPOPT's dual infeasibility and
complementarity at the same point, with IPOPT's gradient scaling of the objective) is at most
``tol``, and the Hessian on the free variables is positive definite there (a strict local
minimum). Anything else (a Hessian that is not positive definite on the way, a step that does
not lower the energy, no convergence within MAX_STEPS) returns None, and the caller solves
with IPOPT from the same guess. From a cold guess this fails on the first Hessian, which is
indefinite there: IPOPT's inertia correction is the tool for those. Our own code because it is
measured worth its lines: the paper example's solve from the line's IK takes about half of
IPOPT's time (benchmarks/results.md). The banded Cholesky is BAND_SOLVE, C compiled with the
energy's interval functions: LAPACK's dpbtrf through scipy cost 0.27-0.30 s of importing
scipy.linalg in every process and 0.4-1.2 ms a factorization (OpenBLAS threads on a 17-wide band).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

MAX_STEPS = 8
# [rad] a variable this close to a limit (or closer than the projected gradient's size, which
# is smaller near a solution) counts as at it, if the gradient pushes it out (Bertsekas' eps)
AT_LIMIT = 1e-8
# IPOPT's nlp_scaling_max_gradient: an objective whose gradient at the start exceeds this is
# scaled down to it, and its tolerance holds for the scaled objective
MAX_GRADIENT = 100.0
# an energy this much above the last (relative) is rounding, not an increase: accepted
ROUNDING = 1e-13
HALVINGS = 4

# The Cholesky factorization of a symmetric band matrix in place, then the solve of L L^T x = b
# in place of b: band (n, w + 1) row-major, band[j][i] = A[j + i][j]. Returns 0, or j + 1 where
# the pivot of column j is not positive (A not positive definite).
BAND_SOLVE = """
#include <math.h>
int geoplan_band_solve(double* band, long long n, long long w, double* b) {
  for (long long j = 0; j < n; ++j) {
    double* column = band + j * (w + 1);
    if (!(column[0] > 0.0)) return (int) (j + 1);
    double pivot = sqrt(column[0]);
    long long below = n - 1 - j < w ? n - 1 - j : w;
    column[0] = pivot;
    for (long long i = 1; i <= below; ++i) column[i] /= pivot;
    for (long long c = 1; c <= below; ++c) {
      double* next = band + (j + c) * (w + 1);
      for (long long i = c; i <= below; ++i) next[i - c] -= column[i] * column[c];
    }
  }
  for (long long j = 0; j < n; ++j) {
    double* column = band + j * (w + 1);
    long long below = n - 1 - j < w ? n - 1 - j : w;
    b[j] /= column[0];
    for (long long i = 1; i <= below; ++i) b[j + i] -= column[i] * b[j];
  }
  for (long long j = n - 1; j >= 0; --j) {
    double* column = band + j * (w + 1);
    long long below = n - 1 - j < w ? n - 1 - j : w;
    for (long long i = 1; i <= below; ++i) b[j] -= column[i] * b[j + i];
    b[j] /= column[0];
  }
  return 0;
}
"""


@dataclass(frozen=True)
class NewtonResult:
    """A converged solve of Newton's steps here, or of .interior's iterations."""

    x: np.ndarray       # the solution (n,)
    objective: float    # its energy
    steps: int          # Newton steps (or interior-point iterations) taken
    status: str = "Solve_Succeeded"  # in IPOPT's words; .interior may end "Solved_To_Acceptable_Level"


def projected_newton(terms, pattern: BandPattern, x0: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, tol: float, band_solve) -> NewtonResult | None:
    """The minimum of f on the box [lower, upper] from ``x0``, or None (see the module docstring).

    ``terms(x)`` returns (f, its gradient (n,), its Hessian's upper-triangle entries at the
    places of ``pattern``, those at the same place summed); variables whose bounds are equal are
    fixed. ``band_solve``: see :func:`band_solver`."""
    x = np.clip(x0, lower, upper)
    fixed = lower == upper
    f, g, h = terms(x)
    scale = min(1.0, MAX_GRADIENT / max(np.abs(np.where(fixed, 0.0, g)).max(), 1e-300))
    for steps in range(MAX_STEPS + 1):
        residual = np.abs(np.where(fixed, 0.0, x - np.clip(x - g, lower, upper))).max()
        near = min(AT_LIMIT, residual)
        out = ((x <= lower + near) & (g > 0)) | ((x >= upper - near) & (g < 0))
        free = ~(fixed | out)
        newton = band_solve(pattern.band(h, free), -g[free])
        if newton is None:  # not a strict minimum here, or not near one: IPOPT's work
            return None
        if scale * residual <= tol:
            return NewtonResult(x, float(f), steps)
        if steps == MAX_STEPS:
            return None
        step = np.where(g > 0, lower, upper) - x  # the variables held: onto their limit
        step[~out] = 0.0
        step[free] = newton
        for _ in range(HALVINGS):  # the full step, else halved: a step that lowers the energy
            trial = np.clip(x + step, lower, upper)
            f_trial, g_trial, h_trial = terms(trial)
            if f_trial <= f + ROUNDING * abs(f):
                break
            step /= 2
        else:
            return None
        x, f, g, h = trial, f_trial, g_trial, h_trial
    return None


class BandPattern:
    """Where a Hessian's upper-triangle entries (``rows``, ``cols``: flat) go in BAND_SOLVE's band
    of the free variables, entries at one place (overlapping blocks) summed. The layout of the
    last set of free variables is kept: it seldom changes between steps, nor between solves."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray):
        self.rows, self.cols = rows, cols
        self._last = None  # (free, layout): one attribute, so that threads never see a mixed pair

    def band(self, h: np.ndarray, free: np.ndarray) -> np.ndarray:
        """The band (free variables, width + 1) of the entries ``h`` on the ``free`` variables."""
        last = self._last
        if last is None or not np.array_equal(last[0], free):
            index, size = np.cumsum(free) - 1, int(free.sum())
            keep = free[self.rows] & free[self.cols]
            r, c = index[self.rows[keep]], index[self.cols[keep]]
            width = int((c - r).max(initial=0))
            last = self._last = (free.copy(), (keep, r * (width + 1) + c - r, size, width))
        keep, place, size, width = last[1]
        return np.bincount(place, h[keep], size * (width + 1)).reshape(size, width + 1)


def band_solver(native):
    """(band, b) -> the solution of band x = b, or None where band is not positive definite:
    the BAND_SOLVE compiled with ``native`` (a compiled.native_call)."""
    function = native.extra("geoplan_band_solve")

    def solve(band: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        band, x = np.ascontiguousarray(band, dtype=float), np.array(b, dtype=float)
        if band.ndim != 2 or band.shape[0] != x.shape[0]:  # the C would read past the arrays
            raise ValueError(f"band of shape {band.shape} for a right-hand side of {x.shape[0]}")
        code = function(ctypes.c_void_p(band.ctypes.data), ctypes.c_longlong(band.shape[0]),
                        ctypes.c_longlong(band.shape[1] - 1), ctypes.c_void_p(x.ctypes.data))
        return x if code == 0 else None

    return solve
