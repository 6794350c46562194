"""Measures of a joint path: end-effector length, energy in a metric, joint-limit violation.

Integrals use Gauss-Legendre quadrature on pieces aligned with a piecewise polynomial path's
intervals, where its derivative may jump, and split where the rule has not converged: the
tool's speed |dp/ds| can turn sharply inside an interval (a path riding a joint limit), where
200 fixed pieces left lengths up to 1.6e-5 relative off (24 of 200 random youBot problems
above 1e-7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import Kinematics
from .metrics import ArcLength, metric_batch
from .path import BezierPath, derivatives, gauss_legendre, mesh_samples, uniform_mesh

QUADRATURE_POINTS = 8
MIN_PIECES = 200  # of quadrature_grid's fixed grid
# Adaptive integrals: at least START_PIECES pieces (one per mesh interval or more), each split
# (in 2, then in SPLIT) while its integral and its parts' differ by more than QUADRATURE_TOL of
# the total per unit s, down to MIN_WIDTH [unit s]. The integrands' rounding, relative 1e-11 on
# the mesh's shortest intervals (derivatives of their control points), floors the tolerance.
START_PIECES, SPLIT, QUADRATURE_TOL, MIN_WIDTH = 50, 8, 1e-10, 1e-6
MAX_PIECES = 20000  # split no further beyond (300 random problems and their comparisons: at most 576)
SAMPLES_PER_INTERVAL = 20  # dense checks (limits, clearance, deviation, residual) per mesh interval
RATE_AT_REST = 1e-12       # [rad per unit s] an inactive joint slower than this is at rest


def quadrature_grid(path, pieces: int = MIN_PIECES) -> tuple[np.ndarray, np.ndarray]:
    """Points s and weights w with sum(w f(s)) ~ int_0^1 f ds, aligned with a Bezier path's
    intervals (each split into equal pieces, at least ``pieces`` in all)."""
    mesh = path.mesh if isinstance(path, BezierPath) else uniform_mesh(1)
    per_interval = -(-pieces // (len(mesh) - 1))
    ends = mesh_samples(mesh, per_interval)
    tau, w = gauss_legendre(QUADRATURE_POINTS)
    width = np.diff(ends)
    s = (ends[:-1, None] + width[:, None] * tau[None, :]).ravel()
    return s, (width[:, None] * w[None, :]).ravel()


def integrals(values, path) -> np.ndarray:
    """int_0^1 values(s) ds (k,) of each column of values(s) (len(s), k), all on the same points
    and positive weights: 8-point Gauss-Legendre on pieces aligned with a BezierPath's intervals,
    each split (in 2, then in SPLIT) until its parts' sum agrees with its own (see
    QUADRATURE_TOL), and then the parts' sum."""
    mesh = path.mesh if isinstance(path, BezierPath) else uniform_mesh(1)
    ends = mesh_samples(mesh, -(-START_PIECES // (len(mesh) - 1)))
    tau, w = gauss_legendre(QUADRATURE_POINTS)

    def rule(lo, hi):  # (pieces, k) Gauss sums on [lo, hi]
        f = values((lo[:, None] + (hi - lo)[:, None] * tau[None, :]).ravel())
        return (hi - lo)[:, None] * np.tensordot(f.reshape(len(lo), len(tau), -1), w, axes=([1], [0]))

    def split(lo, hi, parts):  # the pieces' parts (pieces * parts,), piece by piece
        cut = lo[:, None] + (hi - lo)[:, None] * np.arange(parts + 1)[None, :] / parts
        return cut[:, :-1].ravel(), cut[:, 1:].ravel()

    lo, hi = ends[:-1], ends[1:]
    part_lo, part_hi = split(lo, hi, 2)
    sums = rule(np.concatenate([lo, part_lo]), np.concatenate([hi, part_hi]))  # one call of values
    whole, parts, count = sums[:len(lo)], sums[len(lo):], 2
    total, scale = 0.0, np.abs(parts.sum(axis=0))
    while True:
        together = parts.reshape(len(lo), count, -1).sum(axis=1)
        done = (np.all(np.abs(together - whole) <= QUADRATURE_TOL * scale * (hi - lo)[:, None], axis=1)
                | (hi - lo <= MIN_WIDTH) | ~np.all(np.isfinite(together), axis=1))  # NaN: the path's own
        if SPLIT * (~done).sum() > MAX_PIECES:
            done[:] = True
        total = total + together[done].sum(axis=0)
        if done.all():
            return total
        keep = np.repeat(~done, count)  # the parts of the pieces left become the pieces
        lo, hi, whole = part_lo[keep], part_hi[keep], parts[keep]
        count = SPLIT
        part_lo, part_hi = split(lo, hi, count)
        parts = rule(part_lo, part_hi)


def tool_speeds(kin: Kinematics, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """|Jp(q) dq| for rows of configurations q (m, n) and their derivatives dq (m, n)."""
    return np.linalg.norm(kin.velocity_many(q, dq), axis=1)


def end_effector_speeds(kin: Kinematics, path, s: np.ndarray) -> np.ndarray:
    """|dp/ds| [m per unit s] at s."""
    return tool_speeds(kin, *derivatives(path, s, (0, 1)))


def end_effector_length(kin: Kinematics, path) -> float:
    """int |dp/ds| ds: the end-effector's path length [m]."""
    return float(integrals(lambda s: end_effector_speeds(kin, path, s)[:, None], path)[0])


def squared_speeds(robot, metric, active, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """q'^T G(q) q' at rows of configurations q and their derivatives dq: of the whole velocity
    where an inactive joint moves, else q_a'^T G_aa q_a' (the same number, fewer operations).
    Inactive rates under RATE_AT_REST are the rounding of a resampled path at rest."""
    inactive = [j for j in range(robot.dof) if j not in active]
    moving = bool(inactive) and float(np.abs(dq[:, inactive]).max()) > RATE_AT_REST
    joints = tuple(range(robot.dof)) if moving else tuple(active)
    k = len(joints)
    g = metric_batch(robot, metric, joints)(q)[0].reshape(len(q), k, k)  # symmetric: order moot
    v = dq[:, list(joints)]
    return np.einsum("mi,mij,mj->m", v, g, v)


def energy(robot, metric, active: tuple[int, ...], path) -> float:
    """int q'^T G(q) q' ds, the path energy in the metric (no regularisation; see squared_speeds)."""
    return float(integrals(lambda s: squared_speeds(robot, metric, active, *derivatives(path, s, (0, 1)))[:, None],
                           path)[0])


@dataclass(frozen=True)
class PathMeasures:
    """The three integrals of one path, from one evaluation of it on the quadrature grid."""

    end_effector_length: float  # [m]
    energy: float               # int q'^T G q' ds, no regularisation
    metric_length: float        # int sqrt(q_a'^T G q_a') ds, the length in the metric


def path_measures(kin: Kinematics, metric, active: tuple[int, ...], path) -> PathMeasures:
    """:func:`end_effector_length`, :func:`energy` and the metric length of ``path`` at once, on
    the same points and weights (so the length is at most sqrt(energy), Cauchy-Schwarz). A
    Bezier path at rest (every control point the same) measures 0: its derivatives' rounding
    would sum to 1e-14 m."""
    if isinstance(path, BezierPath) and path.at_rest:
        return PathMeasures(0.0, 0.0, 0.0)

    def values(s):
        q, dq = derivatives(path, s, (0, 1))
        speeds = tool_speeds(kin, q, dq)
        # arc length: q'^T Jp^T Jp q' is the tool's speed squared (no second evaluation of G)
        squared = speeds**2 if isinstance(metric, ArcLength) else squared_speeds(kin.robot, metric, active, q, dq)
        return np.stack([speeds, squared, np.sqrt(np.maximum(squared, 0.0))], axis=1)

    return PathMeasures(*(float(x) for x in integrals(values, path)))


def dense_samples(intervals) -> np.ndarray:
    """s of the dense checks: SAMPLES_PER_INTERVAL per mesh interval, both ends included; of a
    uniform mesh of ``intervals``, or of a path's own mesh (a BezierPath)."""
    if isinstance(intervals, BezierPath):
        return mesh_samples(intervals.mesh, SAMPLES_PER_INTERVAL)
    return np.linspace(0.0, 1.0, intervals * SAMPLES_PER_INTERVAL + 1)


def limit_violation(robot, path, per_interval: int = SAMPLES_PER_INTERVAL) -> float:
    """Largest excursion beyond a joint limit on a dense resample [rad]; 0 inside."""
    mesh = path.mesh if isinstance(path, BezierPath) else uniform_mesh(100)
    return limit_excess(robot, path(mesh_samples(mesh, per_interval)))


def limit_excess(robot, q: np.ndarray) -> float:
    """Largest excursion of configurations q (m, n) beyond a joint limit [rad]; 0 inside."""
    return float(max(0.0, np.max(robot.lower - q), np.max(q - robot.upper)))
