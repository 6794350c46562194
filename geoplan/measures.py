"""Measures of a joint path: end-effector length, energy in a metric, joint-limit violation.

Integrals use Gauss-Legendre quadrature on subintervals; for a piecewise polynomial path they are
aligned with its intervals, where its derivative may jump, so the quadrature stays exact to
rounding on each smooth piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import Kinematics
from .metrics import ArcLength, metric_batch
from .path import BezierPath, derivatives, gauss_legendre, mesh_samples, uniform_mesh

QUADRATURE_POINTS = 8
MIN_PIECES = 200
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


def tool_speeds(kin: Kinematics, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """|Jp(q) dq| for rows of configurations q (m, n) and their derivatives dq (m, n)."""
    return np.linalg.norm(kin.velocity_many(q, dq), axis=1)


def end_effector_speeds(kin: Kinematics, path, s: np.ndarray) -> np.ndarray:
    """|dp/ds| [m per unit s] at s."""
    return tool_speeds(kin, *derivatives(path, s, (0, 1)))


def end_effector_length(kin: Kinematics, path) -> float:
    """int |dp/ds| ds: the end-effector's path length [m]."""
    s, w = quadrature_grid(path)
    return float(w @ end_effector_speeds(kin, path, s))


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
    s, w = quadrature_grid(path)
    return float(w @ squared_speeds(robot, metric, active, *derivatives(path, s, (0, 1))))


@dataclass(frozen=True)
class PathMeasures:
    """The three integrals of one path, from one evaluation of it on the quadrature grid."""

    end_effector_length: float  # [m]
    energy: float               # int q'^T G q' ds, no regularisation
    metric_length: float        # int sqrt(q_a'^T G q_a') ds, the length in the metric


def path_measures(kin: Kinematics, metric, active: tuple[int, ...], path) -> PathMeasures:
    """:func:`end_effector_length`, :func:`energy` and the metric length of ``path`` at once."""
    s, w = quadrature_grid(path)
    q, dq = derivatives(path, s, (0, 1))
    speeds = tool_speeds(kin, q, dq)
    # arc length: q'^T Jp^T Jp q' is the tool's speed squared (no second evaluation of G)
    squared = speeds**2 if isinstance(metric, ArcLength) else squared_speeds(kin.robot, metric, active, q, dq)
    return PathMeasures(float(w @ speeds), float(w @ squared), float(w @ np.sqrt(np.maximum(squared, 0.0))))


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
