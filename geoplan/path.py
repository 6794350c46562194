"""Joint paths q(s), s in [0, 1]: callables ``path(s, order)`` returning (len(s), n) arrays.

:class:`BezierPath` is the piecewise polynomial that collocation optimises: N uniform intervals,
each a Bezier curve of degree d whose control points lie inside the joint limits, so by the convex
hull property the whole path does too, not only its nodes. The quadrature rules that integrate
along such paths (:func:`gauss_legendre`) live here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from math import comb, factorial

import numpy as np


def bernstein(degree: int, tau: np.ndarray) -> np.ndarray:
    """Bernstein basis B_{r,d}(tau), shape (len(tau), d + 1)."""
    tau = np.asarray(tau, dtype=float)[:, None]
    r = np.arange(degree + 1)[None, :]
    binom = np.array([comb(degree, k) for k in range(degree + 1)], dtype=float)
    return binom * tau**r * (1 - tau) ** (degree - r)


def bezier_basis(degree: int, tau: np.ndarray, order: int = 0) -> np.ndarray:
    """Matrix A with A @ b = d^order/dtau^order of the Bezier curve with control points b."""
    if order > degree:
        return np.zeros((len(np.atleast_1d(tau)), degree + 1))
    difference = np.diff(np.eye(degree + 1), n=order, axis=0)
    scale = factorial(degree) / factorial(degree - order)
    return scale * bernstein(degree - order, tau) @ difference


@dataclass(frozen=True)
class BezierPath:
    """C0 piecewise Bezier path: ``control`` (n, N d + 1), interval k uses columns kd..kd+d."""

    control: np.ndarray
    degree: int

    @property
    def intervals(self) -> int:
        return (self.control.shape[1] - 1) // self.degree

    @property
    def dof(self) -> int:
        return self.control.shape[0]

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """d^order q / ds^order at s (scalar or array in [0, 1]), shape (len(s), n)."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        basis, columns = _evaluation(s.tobytes(), self.intervals, self.degree, order)
        return np.einsum("mr,nmr->mn", basis, self.control[:, columns])

    @classmethod
    def from_samples(cls, samples: np.ndarray, degree: int) -> "BezierPath":
        """The path through samples (N d + 1, n) taken at s = m / (N d), interpolating on each interval."""
        samples = np.asarray(samples, dtype=float)
        n_int = (len(samples) - 1) // degree
        blocks = samples[np.arange(n_int)[:, None] * degree + np.arange(degree + 1)]  # (N, d + 1, n)
        per_interval = _to_control(degree) @ blocks
        # Each interval's first d control points, then the last interval's end (an interval's
        # end point is the next one's start).
        control = np.vstack([per_interval[:, :degree].reshape(-1, samples.shape[1]),
                             per_interval[-1, degree]])
        return cls(control.T.copy(), degree)


@cache
def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (read-only: computed once for each count)."""
    x, w = np.polynomial.legendre.leggauss(points)
    return read_only((x + 1) / 2), read_only(w / 2)


@lru_cache(maxsize=64)
def _evaluation(s: bytes, intervals: int, degree: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """For the samples s (float64 bytes) of a path of ``intervals`` Bezier pieces of ``degree``:
    the basis (m, d + 1) of d^order/ds^order at each and the control columns (m, d + 1) it
    weights. Kept for the grids every path is evaluated on (quadrature, dense checks, the mesh)."""
    s = np.frombuffer(s)
    k = np.minimum((s * intervals).astype(int), intervals - 1)
    basis = bezier_basis(degree, s * intervals - k, order) * intervals**order
    return read_only(basis), read_only(k[:, None] * degree + np.arange(degree + 1))


def read_only(array: np.ndarray) -> np.ndarray:
    """``array``, made read-only: for arrays computed once and shared by every caller."""
    array.flags.writeable = False
    return array


@cache
def _to_control(degree: int) -> np.ndarray:
    """The map from d + 1 equally spaced samples of a Bezier curve to its control points."""
    return np.linalg.inv(bernstein(degree, np.linspace(0, 1, degree + 1)))


def joint_linear(start: np.ndarray, goal: np.ndarray) -> BezierPath:
    """The joint-space straight line from start to goal: the paper's traditional baseline."""
    return BezierPath(np.stack([np.asarray(start, float), np.asarray(goal, float)], axis=1), 1)
