"""The C2 cubic spline with not-a-knot ends through (s, q): scipy's CubicSpline, written here.

Importing scipy.interpolate takes 0.4 s, 40 % of a warm `geoplan run` of the paper example
(measured: 0.94 s with it); this is the one function of it that geoplan used. The spline is
scipy's (the same slopes, the same polynomial pieces, to rounding: tests/test_timing.py), its
tridiagonal system solved by cyclic reduction, vectorised over the samples.
"""

from __future__ import annotations

import numpy as np

DIRECT = 32  # systems this small are solved as dense matrices (LAPACK's LU): fewer numpy calls


class CubicSpline:
    """q(s) for sorted s (m,) and q (m, n), m >= 2; called as spline(s, order) -> (len(s), n),
    order 0 to 3. Pieces beyond the ends are extrapolated, as scipy's are."""

    def __init__(self, s: np.ndarray, q: np.ndarray):
        s, q = np.asarray(s, dtype=float), np.asarray(q, dtype=float)
        q = q.reshape(len(s), -1)
        self.s, self.dof = s, q.shape[1]
        h = np.diff(s)[:, None]
        slope = np.diff(q, axis=0) / h
        slopes = _slopes(h[:, 0], slope)
        t = (slopes[:-1] + slopes[1:] - 2 * slope) / h
        # Per piece (4, m - 1, n), the coefficients of (s - s_i)^3, ^2, ^1, ^0.
        self.coefficients = np.stack([t / h, (slope - slopes[:-1]) / h - t, slopes[:-1], q[:-1]])

    def __call__(self, s, order: int = 0) -> np.ndarray:
        return self.derivatives(s, (order,))[0]

    def derivatives(self, s, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[spline(s, order) for order in orders], finding the pieces of s once."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        piece = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        x = (s - self.s[piece])[:, None]
        coefficients = self.coefficients.take(piece, axis=1)
        return [_horner(order, x, *coefficients) for order in orders]


# d^k/dx^k of the terms x^3, x^2, x, 1 (the constant factors of those that remain), k = 0 to 3.
DERIVATIVE_FACTORS = ((1, 1, 1, 1), (3, 2, 1), (6, 2), (6,))


def _horner(order: int, x, *coefficients) -> np.ndarray:
    """The order-th derivative of c3 x^3 + c2 x^2 + c1 x + c0 by Horner's rule, in place."""
    factors = DERIVATIVE_FACTORS[order]
    out = factors[0] * coefficients[0]
    for factor, coefficient in zip(factors[1:], coefficients[1:]):
        out *= x
        out += coefficient if factor == 1 else factor * coefficient
    return out


def _slopes(h: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """The spline's slopes at the knots (m, n): scipy's not-a-knot system, with its first and
    last rows eliminated into their neighbours (the rest is diagonally dominant)."""
    m = len(h) + 1
    if m == 2:
        return np.vstack([slope, slope])
    if m == 3:  # not-a-knot on 3 points: the parabola through them
        c = (slope[1] - slope[0]) / (h[0] + h[1])
        return np.vstack([slope[0] - c * h[0], slope[0] + c * h[0], slope[1] + c * h[1]])
    # Interior rows i = 1 .. m-2: h_i d_{i-1} + 2 (h_{i-1} + h_i) d_i + h_{i-1} d_{i+1}
    # = 3 (h_i slope_{i-1} + h_{i-1} slope_i).
    lower, diagonal, upper = h[1:].copy(), 2 * (h[:-1] + h[1:]), h[:-1].copy()
    rhs = 3 * (h[1:, None] * slope[:-1] + h[:-1, None] * slope[1:])
    # First row: h_1 d_0 + (h_0 + h_1) d_1 = ((h_0 + 2 (h_0 + h_1)) h_1 slope_0 + h_0^2 slope_1) / (h_0 + h_1).
    first_b, first_c = h[1], h[0] + h[1]
    first_d = ((h[0] + 2 * first_c) * h[1] * slope[0] + h[0] ** 2 * slope[1]) / first_c
    last_a, last_b = h[-1] + h[-2], h[-2]
    last_d = (h[-1] ** 2 * slope[-2] + (2 * last_a + h[-1]) * h[-2] * slope[-1]) / last_a
    # d_0 = (first_d - first_c d_1) / first_b into row 1; d_{m-1} likewise into row m-2.
    ratio = lower[0] / first_b
    diagonal[0] -= ratio * first_c
    rhs[0] -= ratio * first_d
    ratio = upper[-1] / last_b
    diagonal[-1] -= ratio * last_a
    rhs[-1] -= ratio * last_d
    lower[0] = upper[-1] = 0.0
    inner = _tridiagonal(lower, diagonal, upper, rhs)
    return np.vstack([(first_d - first_c * inner[0]) / first_b, inner,
                      (last_d - last_a * inner[-1]) / last_b])


def _tridiagonal(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """x with a_i x_{i-1} + b_i x_i + c_i x_{i+1} = d_i (a_0 = c_{-1} = 0), diagonally dominant,
    by cyclic reduction: the odd rows eliminated into the even ones, recursively, down to DIRECT."""
    k = len(b)
    if k <= DIRECT:
        return np.linalg.solve(np.diag(b) + np.diag(a[1:], -1) + np.diag(c[:-1], 1), d)
    even, odd = slice(0, None, 2), slice(1, None, 2)
    a_o, b_o, c_o, d_o = a[odd], b[odd], c[odd], d[odd]
    e = k - k // 2  # the even rows
    # Row 2j takes its odd neighbours 2j - 1 and 2j + 1 (where they exist) out.
    alpha = np.zeros(e)
    gamma = np.zeros(e)
    alpha[1:] = -a[even][1:] / b_o[: e - 1]
    gamma[: len(b_o)] = -c[even][: len(b_o)] / b_o
    a_e = np.zeros(e)
    c_e = np.zeros(e)
    a_e[1:] = alpha[1:] * a_o[: e - 1]
    c_e[: len(b_o)] = gamma[: len(b_o)] * c_o
    b_e = b[even].copy()
    d_e = d[even].copy()
    b_e[1:] += alpha[1:] * c_o[: e - 1]
    d_e[1:] += alpha[1:, None] * d_o[: e - 1]
    b_e[: len(b_o)] += gamma[: len(b_o)] * a_o
    d_e[: len(b_o)] += gamma[: len(b_o), None] * d_o
    x = np.empty_like(d)
    x[even] = _tridiagonal(a_e, b_e, c_e, d_e)
    after = np.zeros_like(d_o)
    after[: k // 2 - (k % 2 == 0)] = x[2::2]  # x_{2j + 2} for odd row 2j + 1, if any
    x[odd] = (d_o - a_o[:, None] * x[0::2][: len(b_o)] - c_o[:, None] * after) / b_o[:, None]
    return x
