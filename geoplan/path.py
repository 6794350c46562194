"""Joint paths q(s), s in [0, 1]: callables ``path(s, order)`` returning (len(s), n) arrays.

:class:`BezierPath` is the piecewise polynomial that collocation optimises: N intervals (uniform,
or between given breakpoints after mesh refinement), each a Bezier curve of degree d whose control
points lie inside the joint limits, so by the convex hull property the whole path does too, not
only its nodes. The quadrature rules that integrate
along such paths (:func:`gauss_legendre`) live here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from math import comb, factorial

import numpy as np

from .errors import in_one_line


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
    """C0 piecewise Bezier path: ``control`` (n, N d + 1), interval k uses columns kd..kd+d and
    spans [breaks[k], breaks[k + 1]] (``breaks`` None: the uniform mesh k / N)."""

    control: np.ndarray
    degree: int
    breaks: np.ndarray | None = None

    @property
    def intervals(self) -> int:
        return (self.control.shape[1] - 1) // self.degree

    @property
    def dof(self) -> int:
        return self.control.shape[0]

    @property
    def at_rest(self) -> bool:
        """Every control point the same: the path does not move (its derivatives are exactly 0,
        though their evaluation rounds to 1e-16 of the angles)."""
        return not np.ptp(self.control, axis=1).any()

    @property
    def mesh(self) -> np.ndarray:
        """The breakpoints (N + 1,), 0 to 1."""
        return uniform_mesh(self.intervals) if self.breaks is None else self.breaks

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """d^order q / ds^order at s (scalar or array in [0, 1]; an s outside is taken at the
        nearer end), shape (len(s), n)."""
        return self.derivatives(s, (order,))[0]

    def derivatives(self, s, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[path(s, order) for order in orders], gathering the control points once."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        if np.isnan(s).any():
            raise ValueError(f"s: got {in_one_line(s)}: must be numbers (in [0, 1])")
        mesh = None if self.breaks is None else self.breaks.tobytes()
        out, points = [], None
        for order in orders:
            basis, columns = _evaluation(s.tobytes(), self.intervals, self.degree, order, mesh)
            if points is None:  # the samples' pieces, so their columns, are the same for every order
                # The control points (m, d + 1, n) each sample weights, by one take (indexing the
                # columns by a 2-D array took 5 times as long).
                points = np.ascontiguousarray(self.control.T).take(columns, axis=0).reshape(*basis.shape, -1)
            out.append(np.einsum("mr,mrn->mn", basis, points))
        return out

    @classmethod
    def from_samples(cls, samples: np.ndarray, degree: int, breaks=None) -> "BezierPath":
        """The path through samples (N d + 1, n) taken at ``mesh_samples(mesh, degree)`` of the
        mesh (``breaks``; None: uniform, s = m / (N d)), interpolating on each interval."""
        samples = np.asarray(samples, dtype=float)
        n_int = (len(samples) - 1) // degree
        blocks = samples[np.arange(n_int)[:, None] * degree + np.arange(degree + 1)]  # (N, d + 1, n)
        per_interval = _to_control(degree) @ blocks
        # Each interval's first d control points, then the last interval's end (an interval's
        # end point is the next one's start).
        control = np.vstack([per_interval[:, :degree].reshape(-1, samples.shape[1]),
                             per_interval[-1, degree]])
        return cls(control.T.copy(), degree, None if breaks is None else read_only(np.asarray(breaks, float)))

    def __setstate__(self, state: dict) -> None:
        """Unpickled (a forked worker's result, see geoplan.forked): ``breaks`` read-only again,
        as every constructor leaves them (pickle makes arrays writable)."""
        if state.get("breaks") is not None:
            state = dict(state, breaks=read_only(state["breaks"]))
        self.__dict__.update(state)

    def split(self, intervals: np.ndarray) -> "BezierPath":
        """The same path with each of ``intervals`` (indices) halved, exactly (de Casteljau)."""
        d, mesh, marked = self.degree, self.mesh, set(np.asarray(intervals, dtype=int).tolist())
        columns, breaks = [self.control[:, :1]], [mesh[:1]]
        for k in range(self.intervals):
            block = self.control[:, k * d: k * d + d + 1]
            if k in marked:
                left, right = halving(d)
                columns += [(block @ left.T)[:, 1:], (block @ right.T)[:, 1:]]
                breaks.append([(mesh[k] + mesh[k + 1]) / 2, mesh[k + 1]])
            else:
                columns.append(block[:, 1:])
                breaks.append(mesh[k + 1:k + 2])
        return BezierPath(np.hstack(columns), d, read_only(np.concatenate(breaks).astype(float)))


def derivatives(path, s: np.ndarray, orders: tuple[int, ...]) -> list[np.ndarray]:
    """[path(s, order) for order in orders], at once where ``path`` can (its ``derivatives``:
    BezierPath, timing.Spline, integrator.Flow; toppra's SplineInterpolator, which tests pass,
    cannot)."""
    if hasattr(path, "derivatives"):
        return path.derivatives(s, orders)
    return [path(s, order) for order in orders]


def joined(pieces: list[BezierPath], widths) -> BezierPath:
    """One path running through ``pieces`` (BezierPaths of one degree, each on [0, 1], each
    starting where the one before ends) in turn, piece k on a share widths[k] of s (the shares
    sum to 1): its mesh is theirs, scaled, and q' may jump where two pieces meet."""
    degree = pieces[0].degree
    ends = np.concatenate([[0.0], np.cumsum(widths)])
    ends[-1] = 1.0
    breaks = [np.zeros(1)] + [ends[k] + (ends[k + 1] - ends[k]) * piece.mesh[1:] for k, piece in enumerate(pieces)]
    breaks[-1][-1] = 1.0
    control = [pieces[0].control[:, :1]] + [piece.control[:, 1:] for piece in pieces]
    return BezierPath(np.hstack(control), degree, read_only(np.concatenate(breaks)))


def sections(path: BezierPath, stops) -> list[BezierPath]:
    """``path`` cut at ``stops`` (breakpoints of its mesh): the pieces between, each a
    BezierPath on [0, 1] of its own."""
    mesh, d = path.mesh, path.degree
    cuts = [0, *(int(np.argmin(np.abs(mesh - stop))) for stop in stops), path.intervals]
    pieces = []
    for first, last in zip(cuts[:-1], cuts[1:]):
        breaks = (mesh[first:last + 1] - mesh[first]) / (mesh[last] - mesh[first])
        breaks[-1] = 1.0
        pieces.append(BezierPath(path.control[:, first * d:last * d + 1], d, read_only(breaks)))
    return pieces


@cache
def halving(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Matrices (d + 1, d + 1) from a Bezier curve's control points to its two halves' (de
    Casteljau at 1/2): left_r = sum_i C(r, i) / 2^r b_i, the right half the mirror image."""
    left = np.array([[comb(r, i) / 2**r if i <= r else 0.0 for i in range(degree + 1)]
                     for r in range(degree + 1)])
    return read_only(left), read_only(left[::-1, ::-1].copy())


@cache
def uniform_mesh(intervals: int) -> np.ndarray:
    """The breakpoints k / N, k = 0..N (read-only)."""
    return read_only(np.linspace(0.0, 1.0, intervals + 1))


def mesh_samples(mesh: np.ndarray, per_interval: int, interior: bool = False) -> np.ndarray:
    """``per_interval`` evenly spaced s in every interval of ``mesh``: with its nodes (and 1), or
    only inside (midpoints of per_interval equal parts: none on a node, where q' may jump)."""
    local = (np.arange(per_interval) + 0.5 * interior) / per_interval
    s = (mesh[:-1, None] + np.diff(mesh)[:, None] * local[None, :]).ravel()
    return s if interior else np.append(s, mesh[-1])


@cache
def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (read-only: computed once for each count)."""
    x, w = np.polynomial.legendre.leggauss(points)
    return read_only((x + 1) / 2), read_only(w / 2)


@lru_cache(maxsize=64)
def _evaluation(s: bytes, intervals: int, degree: int, order: int,
                mesh: bytes | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For the samples s (float64 bytes) of a path of ``intervals`` Bezier pieces of ``degree``
    (between the breakpoints ``mesh``, float64 bytes; None: uniform): the basis (m, d + 1) of
    d^order/ds^order at each and the control columns it weights, flat (m (d + 1),). Kept for
    the grids every path is evaluated on (quadrature, dense checks, the mesh)."""
    s = np.frombuffer(s)
    if mesh is None:
        k = np.minimum((s * intervals).astype(int), intervals - 1)
        basis = bezier_basis(degree, s * intervals - k, order) * intervals**order
    else:
        breaks = np.frombuffer(mesh)
        k = np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, intervals - 1)
        width = breaks[k + 1] - breaks[k]
        basis = bezier_basis(degree, (s - breaks[k]) / width, order) / width[:, None] ** order
    return read_only(basis), read_only((k[:, None] * degree + np.arange(degree + 1)).ravel())


def read_only(array: np.ndarray) -> np.ndarray:
    """``array``, made read-only: for arrays computed once and shared by every caller."""
    array.flags.writeable = False
    return array


@cache
def _to_control(degree: int) -> np.ndarray:
    """The map from d + 1 equally spaced samples of a Bezier curve to its control points."""
    return np.linalg.inv(bernstein(degree, np.linspace(0, 1, degree + 1)))


def joint_linear(start: np.ndarray, goal: np.ndarray, degree: int = 1) -> BezierPath:
    """The joint-space straight line from start to goal, one Bezier interval of ``degree``
    (evenly spaced control points): the paper's traditional baseline."""
    weights = np.linspace(0.0, 1.0, degree + 1)[None, :]
    start, goal = np.asarray(start, float)[:, None], np.asarray(goal, float)[:, None]
    return BezierPath((1 - weights) * start + weights * goal, degree)  # both ends exact
