"""TOPP-RA's two passes (Pham & Pham, 2018) in C: controllable sets backward, greedy forward.

toppra runs the same algorithm with a Python loop over the gridpoints (about 25 us each); here
the loop is compiled, which makes the passes a few hundred microseconds. Stage i of N carries
rows lo <= a u + b x + c <= hi in u = sddot and x = sdot^2, and bounds x in [xlo, xhi]; the
path moves by x_(i+1) = x_i + 2 delta_i u_i. Each stage's set of feasible x is found exactly:
for fixed x the rows bound u between lines, and x is feasible while the highest lower line stays
below the lowest upper one, one linear inequality in x per pair of lines. The tests check the
result against toppra's own passes. Without a C compiler (see geoplan.compiled) the same
arithmetic runs in numpy (:func:`passes_in_python`), a stage at a time, with the same results:
toppra's own passes are no substitute, since near a sharp corner of the path its LP solver leaves
the path speed 1e5 times higher than these passes, and the trajectory then exceeds the limits.
"""

from __future__ import annotations

import ctypes
from functools import cache

import numpy as np

from .compiled import compiled_source

TOLERANCE = 1e-10  # feasibility slack in the passes (x in (rad/s)^2-like units of sdot^2)

SOURCE = r"""
#include <math.h>

/* Feasible x of one stage: lines u <= p - q x (upper) and u >= p - q x (lower) from the rows,
   plus x + 2 delta u in [klo, khi]; writes [*xmin, *xmax] (before the x bounds). */
static int stage_lines(int m, const double* a, const double* b, const double* c,
                       const double* lo, const double* hi, double two_delta, double klo, double khi,
                       double* up_p, double* up_q, double* low_p, double* low_q,
                       int* n_up, int* n_low, double* xmin, double* xmax, double tol) {
  int j, side;
  *n_up = 0; *n_low = 0; *xmin = -INFINITY; *xmax = INFINITY;
  for (j = 0; j < m + 1; ++j) {
    for (side = 0; side < 2; ++side) {
      double alpha, beta, gamma;   /* alpha u + beta x <= gamma */
      if (j < m) {
        alpha = side ? a[j] : -a[j];
        beta = side ? b[j] : -b[j];
        gamma = side ? hi[j] - c[j] : c[j] - lo[j];
        if (isinf(gamma)) continue;
      } else {
        alpha = side ? two_delta : -two_delta;
        beta = side ? 1.0 : -1.0;
        gamma = side ? khi : -klo;
      }
      if (fabs(alpha) > 1e-12 * (fabs(beta) + 1.0)) {
        if (alpha > 0) { up_p[*n_up] = gamma / alpha; up_q[*n_up] = beta / alpha; ++*n_up; }
        else { low_p[*n_low] = gamma / alpha; low_q[*n_low] = beta / alpha; ++*n_low; }
      } else if (beta > 0) { if (gamma / beta < *xmax) *xmax = gamma / beta; }
      else if (beta < 0) { if (gamma / beta > *xmin) *xmin = gamma / beta; }
      else if (gamma < -tol) return 1;
    }
  }
  return 0;
}

int geoplan_toppra(int n, int m, const double* a, const double* b, const double* c,
                   const double* lo, const double* hi, const double* xlo, const double* xhi,
                   const double* delta, double tol, double* k_lo, double* k_hi, double* x,
                   double* work) {
  double* up_p = work; double* up_q = work + (2 * m + 2);
  double* low_p = work + 2 * (2 * m + 2); double* low_q = work + 3 * (2 * m + 2);
  int i, p, q, n_up, n_low;
  k_lo[n] = 0.0; k_hi[n] = 0.0;                       /* at rest at the end */
  for (i = n - 1; i >= 0; --i) {                      /* controllable sets, backward */
    double xmin, xmax;
    const int r = i * m;
    if (stage_lines(m, a + r, b + r, c + r, lo + r, hi + r, 2 * delta[i], k_lo[i + 1], k_hi[i + 1],
                    up_p, up_q, low_p, low_q, &n_up, &n_low, &xmin, &xmax, tol)) return i + 1;
    if (xlo[i] > xmin) xmin = xlo[i];
    if (xhi[i] < xmax) xmax = xhi[i];
    for (p = 0; p < n_low; ++p) for (q = 0; q < n_up; ++q) {
      const double A = up_q[q] - low_q[p], B = up_p[q] - low_p[p];   /* A x <= B */
      if (A > 1e-300) { if (B / A < xmax) xmax = B / A; }
      else if (A < -1e-300) { if (B / A > xmin) xmin = B / A; }
      else if (B < -tol) return i + 1;
    }
    if (xmin < 0.0) xmin = 0.0;
    if (xmin > xmax + tol) return i + 1;
    k_lo[i] = xmin; k_hi[i] = xmax > xmin ? xmax : xmin;
  }
  if (k_lo[0] > tol) return n + 1;                    /* cannot start from rest */
  x[0] = 0.0;
  for (i = 0; i < n; ++i) {                           /* greedy: the largest sddot, forward */
    double xmin, xmax, u = INFINITY, next;
    const int r = i * m;
    if (stage_lines(m, a + r, b + r, c + r, lo + r, hi + r, 2 * delta[i], k_lo[i + 1], k_hi[i + 1],
                    up_p, up_q, low_p, low_q, &n_up, &n_low, &xmin, &xmax, tol)) return i + 1;
    for (q = 0; q < n_up; ++q) { const double v = up_p[q] - up_q[q] * x[i]; if (v < u) u = v; }
    next = x[i] + 2 * delta[i] * u;
    if (next > k_hi[i + 1]) next = k_hi[i + 1];
    if (next < k_lo[i + 1]) next = k_lo[i + 1];
    x[i + 1] = next > 0.0 ? next : 0.0;
  }
  return 0;
}
"""


def _library():
    """The passes' library, or None (without a compiler, or while it is built: see compiled_source)."""
    library = compiled_source("geoplan_toppra", SOURCE)
    return None if library is None else _typed(library)


@cache  # by the loaded library: its function's signature, set once
def _typed(library: ctypes.CDLL) -> ctypes.CDLL:
    library.geoplan_toppra.restype = ctypes.c_int
    library.geoplan_toppra.argtypes = ([ctypes.c_int] * 2 + [ctypes.c_void_p] * 8
                                       + [ctypes.c_double] + [ctypes.c_void_p] * 4)
    return library


def passes(a, b, c, lo, hi, xlo, xhi, delta) -> tuple[np.ndarray | None, str]:
    """(path speeds sdot (N + 1,), "") or (None, the reason), from N stages of m rows
    (a, b, c, lo, hi: (N, m); xlo, xhi, delta: (N,)): compiled, or in numpy without a compiler."""
    library = _library()
    if library is None:
        return passes_in_python(a, b, c, lo, hi, xlo, xhi, delta)
    n, m = a.shape
    arrays = [np.ascontiguousarray(v, dtype=float) for v in (a, b, c, lo, hi, xlo, xhi, delta)]
    k_lo, k_hi, x = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    work = np.empty(4 * (2 * m + 2))
    code = library.geoplan_toppra(n, m, *(v.ctypes.data for v in arrays), TOLERANCE, k_lo.ctypes.data,
                                  k_hi.ctypes.data, x.ctypes.data, work.ctypes.data)
    return _outcome(code, n, x)


def _outcome(code: int, n: int, x: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The passes' result from their code: 0 solved, n + 1 no start from rest, else the stage + 1."""
    if code == 0:
        return np.sqrt(x), ""
    if code == n + 1:
        return None, "the path cannot start from rest under these limits"
    return None, f"no feasible path velocity at gridpoint {code - 1} of {n}"


def passes_in_python(a, b, c, lo, hi, xlo, xhi, delta, tol: float = TOLERANCE) -> tuple[np.ndarray | None, str]:
    """:func:`passes` in numpy: SOURCE's arithmetic, operation for operation."""
    n = a.shape[0]
    k_lo, k_hi, x = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    for i in range(n - 1, -1, -1):
        lines = _stage_lines(a[i], b[i], c[i], lo[i], hi[i], 2 * delta[i], k_lo[i + 1], k_hi[i + 1], tol)
        if lines is None:
            return _outcome(i + 1, n, x)
        up_p, up_q, low_p, low_q, xmin, xmax = lines
        xmin, xmax = max(xmin, xlo[i]), min(xmax, xhi[i])
        big_a = up_q[None, :] - low_q[:, None]  # A x <= B for each (lower, upper) pair of lines
        big_b = up_p[None, :] - low_p[:, None]
        above, below = big_a > 1e-300, big_a < -1e-300
        if above.any():
            xmax = min(xmax, float((big_b[above] / big_a[above]).min()))
        if below.any():
            xmin = max(xmin, float((big_b[below] / big_a[below]).max()))
        if (big_b[~above & ~below] < -tol).any():
            return _outcome(i + 1, n, x)
        xmin = max(xmin, 0.0)
        if xmin > xmax + tol:
            return _outcome(i + 1, n, x)
        k_lo[i], k_hi[i] = xmin, max(xmax, xmin)
    if k_lo[0] > tol:
        return _outcome(n + 1, n, x)
    for i in range(n):  # greedy: the largest sddot, forward
        lines = _stage_lines(a[i], b[i], c[i], lo[i], hi[i], 2 * delta[i], k_lo[i + 1], k_hi[i + 1], tol)
        if lines is None:
            return _outcome(i + 1, n, x)
        up_p, up_q = lines[:2]
        u = float((up_p - up_q * x[i]).min()) if len(up_p) else np.inf
        x[i + 1] = _clip(x[i] + 2 * delta[i] * u, k_lo[i + 1], k_hi[i + 1])
    return _outcome(0, n, x)


def _clip(value: float, low: float, high: float) -> float:
    """SOURCE's clipping of the next stage's x: to high, then to low, then to >= 0."""
    value = high if value > high else value
    value = low if value < low else value
    return value if value > 0.0 else 0.0


def _stage_lines(a, b, c, lo, hi, two_delta, klo, khi, tol):
    """SOURCE's stage_lines in numpy: (upper lines' p, q, lower lines' p, q, xmin, xmax), the
    lines u <= p - q x and u >= p - q x; None where a row can hold for no u and x."""
    finite_lo, finite_hi = np.isfinite(c - lo), np.isfinite(hi - c)
    alpha = np.concatenate([-a[finite_lo], a[finite_hi], [-two_delta, two_delta]])
    beta = np.concatenate([-b[finite_lo], b[finite_hi], [-1.0, 1.0]])
    gamma = np.concatenate([(c - lo)[finite_lo], (hi - c)[finite_hi], [-klo, khi]])
    line = np.abs(alpha) > 1e-12 * (np.abs(beta) + 1.0)
    up, low = line & (alpha > 0), line & ~(alpha > 0)
    bound = ~line
    if (gamma[bound & (beta == 0)] < -tol).any():
        return None
    upper, lower = bound & (beta > 0), bound & (beta < 0)
    xmax = float((gamma[upper] / beta[upper]).min()) if upper.any() else np.inf
    xmin = float((gamma[lower] / beta[lower]).max()) if lower.any() else -np.inf
    return (gamma[up] / alpha[up], beta[up] / alpha[up], gamma[low] / alpha[low], beta[low] / alpha[low],
            xmin, xmax)
