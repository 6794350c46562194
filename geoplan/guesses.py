"""Initial guesses for collocation: the straight-line inverse kinematics and the joint-linear path.

Where the end-effector's straight line from p(start) to p(goal) can be followed inside the joint
limits, its inverse kinematics (continued from the start) is the exact arc-length geodesic, so
starting IPOPT there makes the planner find the straight line whenever it exists.
"""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics

IK_TOLERANCE = 1e-12      # [m] position residual accepted at every sample
SINGULAR_VALUE_MIN = 1e-6  # [m/rad] below it the line passes too close to a singularity


def straight_line_ik(kin: Kinematics, start: np.ndarray, goal: np.ndarray,
                     active: tuple[int, ...], s: np.ndarray) -> np.ndarray | None:
    """Configurations (len(s), n) that put the end-effector on the line at s, or None if there are none.

    Newton's method on the active joints at each s in turn, continued from the previous sample
    (least-squares steps, so redundant joints move as little as possible). None when a sample does
    not converge, leaves the joint limits, comes near a singularity or ends on another inverse
    kinematics branch than the goal's. With redundant joints the end's self-motion to the goal is
    blended in linearly (a guess, no longer exactly on the line).
    """
    a = list(active)
    robot = kin.robot
    p0 = np.asarray(kin.position(start)).ravel()
    p1 = np.asarray(kin.position(goal)).ravel()
    q = np.asarray(start, dtype=float).copy()
    previous = q.copy()
    out = np.empty((len(s), robot.dof))
    inactive = [j for j in range(robot.dof) if j not in active]
    for m, sm in enumerate(s):
        guess = 2 * q - previous if m > 1 else q.copy()
        previous = q
        q = guess
        q[inactive] = start[inactive] + sm * (goal[inactive] - start[inactive])
        target = p0 + sm * (p1 - p0)
        for _ in range(30):
            residual = target - np.asarray(kin.position(q)).ravel()
            if np.linalg.norm(residual) < IK_TOLERANCE:
                break
            jac = np.asarray(kin.jacobian(q))[:, a]
            q[a] += np.linalg.lstsq(jac, residual, rcond=None)[0]
        else:
            return None
        jac = np.asarray(kin.jacobian(q))[:, a]
        if np.linalg.svd(jac, compute_uv=False).min(initial=np.inf) < SINGULAR_VALUE_MIN:
            return None
        if np.any(q < robot.lower) or np.any(q > robot.upper):
            return None
        out[m] = q
    miss = goal - out[-1]
    if len(active) <= 3 and np.abs(miss).max() > 1e-6:
        return None  # the line leads to another inverse-kinematics branch than the goal's
    # Redundant joints: the line's end differs from the goal by a self-motion; blend it in.
    return out + np.asarray(s)[:, None] * miss


def point_ik(kin: Kinematics, seed: np.ndarray, target: np.ndarray,
             active: tuple[int, ...]) -> np.ndarray:
    """A configuration near ``seed`` putting the tool at ``target`` [m] by moving the active
    joints (least-squares Newton steps); ``seed`` itself when Newton fails or leaves the limits."""
    a, robot = list(active), kin.robot
    q = np.asarray(seed, dtype=float).copy()
    for _ in range(50):
        residual = target - np.asarray(kin.position(q)).ravel()
        if np.linalg.norm(residual) < IK_TOLERANCE:
            inside = np.all(q >= robot.lower) and np.all(q <= robot.upper)
            return q if inside else np.asarray(seed, dtype=float)
        step = np.linalg.lstsq(np.asarray(kin.jacobian(q))[:, a], residual, rcond=None)[0]
        q[a] += step / max(1.0, np.abs(step).max() / 0.5)  # at most 0.5 rad a step
    return np.asarray(seed, dtype=float)


def via_point_guesses(start: np.ndarray, goal: np.ndarray, active: tuple[int, ...],
                      lower: np.ndarray, upper: np.ndarray) -> dict[str, "callable"]:
    """Piecewise-linear paths start -> via -> goal, the via point the joint-space midpoint with one
    active joint pushed by +-half of its half-range (clipped to the limits): elbow up or down,
    joint 1 one way or the other. Two guesses per active joint, named 'via_q<j><+|->'."""
    mid = (np.asarray(start, float) + np.asarray(goal, float)) / 2
    guesses = {}
    for j in active:
        for sign, tag in ((1.0, "+"), (-1.0, "-")):
            via = mid.copy()
            via[j] = np.clip(mid[j] + sign * (upper[j] - lower[j]) / 4, lower[j], upper[j])

            def path(s, order=0, via=via):
                s = np.atleast_1d(np.asarray(s, dtype=float))[:, None]
                first, second = s < 0.5, s >= 0.5
                return (first * (start + 2 * s * (via - start)) + second * (via + (2 * s - 1) * (goal - via))
                        if order == 0 else np.zeros((len(s), len(start))))
            guesses[f"via_q{j + 1}{tag}"] = path
    return guesses
