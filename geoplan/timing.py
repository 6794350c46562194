"""Time parameterisation by TOPP-RA: from a path q(s) to a time-optimal trajectory q(t).

The path is sampled densely and made a C2 cubic spline in s (toppra's; within 1e-4 rad of the
path, see path_spline), with joint velocity and acceleration limits (and optionally joint
torque limits through the inverse dynamics) and zero path velocity at both ends. TOPP-RA's
passes are geoplan.reachability's (compiled, or the same in numpy; checked against toppra's
own), and the output is toppra's "ParametrizeConstAccel" (evaluated here,
vectorised), which keeps to the limits where toppra's default overshoots them. Every output is
verified and the largest ratio of |value| / limit is reported: velocity and acceleration exactly,
from their closed forms on each piece (see kinematic_extremes), torque at samples (see
torque_check; between them, 200001 samples found it up to 4.9e-4 higher where it binds). The
limits hold at the gridpoints, so where a path turns sharply (riding a joint limit) they can be
exceeded between them: the grid segments where a limit is exceeded by more than
LIMIT_SLACK are quartered and TOPP-RA is run again, as are those where TOPP-RA's speed stalls
near a corner of the path. Segments where the path turns fast are quartered beforehand, since
there the discretisation is conservative (see CURVED). The velocity and acceleration limits
then hold everywhere, and the torque limits at the check's samples: what remains of an excess
(at most LIMIT_SLACK once the grid is fine enough) is removed by slowing the whole trajectory
uniformly (see SLOWED), which lengthens it by about as much (Trajectory.slowdown; more for a
torque that gravity nearly fills); where MAX_GRIDPOINTS cannot resolve the path (one leaving its
start as s^(1/4)), by what it takes, and the message says so. How far the
spline strays from the path is reported.
An infeasible problem becomes a status.
"""

from __future__ import annotations

import logging
import time
from numbers import Real

import numpy as np

from .errors import in_one_line
from .path import derivatives
from .problem import PATH_TOLERANCE as SPLINE_TOLERANCE, Limits, TimingSettings  # noqa: F401 (public here too)
from .trajectory import ConstantAcceleration, Trajectory

SPLINE_KNOTS = 401      # evenly spaced samples of the path that the C2 spline interpolates first
SPLINE_ROUNDS, MAX_KNOTS = 16, 8001
CHECK_FRACTIONS = np.array([0.125, 0.375, 0.625, 0.875])  # of a knot interval, where it is checked
GRIDPOINTS = 201        # TOPP-RA's first discretisation of s (refined below where needed)
# Evenly spaced s per grid segment at which the torque limits are verified: a quick check and,
# once it passes, a fine one where the quick one came within FINE_MARGIN of a limit (a path can
# exceed the quick check's largest ratio between its samples). The first segments' midpoints are
# the spline's other knots, where q''' jumps.
QUICK_CHECK, FINE_CHECK, FINE_MARGIN = 8, 32, 0.05
LIMIT_SLACK = 1e-3      # a larger excess of a limit (see slowed_ratios) refines the grid there
# A trajectory slowed uniformly by k (path speed / k) has velocities / k and accelerations / k^2,
# exactly: k = max(velocity ratio, sqrt(acceleration ratio)) times this (for the rounding of the
# ratios recomputed) brings both to at most 1, and torques their dynamic part / k^2 (gravity
# does not scale; see _torque_slowdown).
SLOWED = 1 + 1e-12
REFINEMENTS = 16        # rounds of quartering grid segments (a limit exceeded, a stall)
# A segment whose path speed at both ends is below STALL times the largest has stalled: near a
# corner of the path (a geodesic passing the joint-1 axis turns joint 1 in a sliver of s) the
# discretised constraints can leave only 0 there, an infinite duration. It is quartered too. A
# larger STALL would quarter the merely slow stretches of sharp paths again and again.
STALL = 1e-6
MAX_GRIDPOINTS = 20001  # no refinement grows the grid beyond this
# TOPP-RA's first-order discretisation is conservative by about delta |q''| / |q'| on a segment:
# where that exceeds CURVED the segment is quartered first (up to CURVED_ROUNDS times), so paths
# that ride a joint limit are not timed much slower than a far finer grid would time them.
CURVED, CURVED_ROUNDS = 0.1, 3
STILL = 1e-12           # [rad] a path that moves no joint further is not moving
MAX_ROWS = 1_000_000    # trajectory samples at most (2.8 h at 10 ms): longer is a path that stalls


def retime(path, limits: Limits, sample_period: float = 0.01, torques=None,
           tolerance: float = SPLINE_TOLERANCE, stops=()) -> Trajectory:
    """Time-optimal trajectory along ``path`` (callable q(s), s in [0, 1]) under ``limits``,
    within ``tolerance`` [rad] of the path (see path_spline).

    ``torques(q, qd, qdd) -> tau``, all (m, n) arrays [rad, rad/s, rad/s^2 -> N m], is the inverse
    dynamics, needed when ``limits.torque`` is given (for instance ``dynamics(robot).torques``).
    ``stops``: breakpoints of a BezierPath's mesh where q' jumps (where the path turns in place on
    an axis): no finite acceleration turns q' there, so the trajectory comes to rest at each, and
    the pieces between are timed one by one, rest to rest.
    Never raises for an infeasible problem: the Trajectory's status is "failed" with the reason.
    """
    if not isinstance(limits, Limits):
        raise ValueError(f"retime: limits: got {in_one_line(limits)}: must be a geoplan Limits(velocity, "
                         "acceleration[, torque])")
    if limits.torque is not None and torques is None:
        raise ValueError("retime: torque limits need the inverse dynamics, torques(q, qd, qdd) -> tau "
                         "(for instance geoplan.dynamics.dynamics(robot).torques)")
    for name, value, unit in (("sample_period", sample_period, "s"), ("tolerance", tolerance, "rad")):
        if not (isinstance(value, Real) and np.isfinite(value) and value > 0):
            raise ValueError(f"retime: {name}: got {value!r}: must be a positive number [{unit}]")
    if not callable(path):
        raise ValueError(f"retime: path: got {in_one_line(path)}: must be a callable path q(s) [rad], "
                         "s in [0, 1] (such as a result's path)")
    clock = time.perf_counter()  # retime_time_s counts sampling the path too
    s = np.linspace(0.0, 1.0, SPLINE_KNOTS)
    waypoints = _finite_samples(path, s)
    joints = waypoints.shape[1]
    if limits.velocity.size != joints:
        raise ValueError(f"retime: limits: got the limits of {limits.velocity.size} joints: the path has {joints}")
    if len(stops):
        return _rest_to_rest(path, limits, sample_period, torques, tolerance, stops)
    if np.abs(waypoints - waypoints[0]).max() <= STILL:  # start = goal: nothing to move
        return _still(waypoints[0], limits, tolerance, clock)
    spline, knots, deviation = path_spline(path, waypoints, tolerance)
    # The knots added where the path turns sharply are gridpoints too: q'' changes fast there.
    short = np.flatnonzero(np.diff(knots) < 0.99 / (SPLINE_KNOTS - 1))
    grid = np.union1d(np.linspace(0, 1, GRIDPOINTS), knots[np.union1d(short, short + 1)])
    grid = _curvature_refined(spline, grid)
    for refinement in range(REFINEMENTS + 1):
        path_speed, reason = path_speeds(spline, grid, limits, torques)
        if path_speed is None:
            return Trajectory("failed", f"TOPP-RA: {reason}", path_tolerance_rad=tolerance,
                              retime_time_s=time.perf_counter() - clock, limits=limits)
        stalled = np.flatnonzero(np.maximum(path_speed[:-1], path_speed[1:]) < STALL * path_speed.max())
        if len(stalled) and refinement < REFINEMENTS and _room(grid, stalled):
            grid = _quartered(grid, stalled)
            continue
        evaluate = ConstantAcceleration(spline, grid, path_speed)
        if np.isfinite(evaluate.duration):  # (a stalled path fails below)
            evaluate, in_segment, excess, slowdown = slowed_ratios(evaluate, spline, limits, torques)
        duration = evaluate.duration
        if not duration / sample_period < MAX_ROWS:  # also catches an infinite duration
            return Trajectory("failed", _too_long(spline, grid, evaluate.speed, duration, sample_period),
                              path_tolerance_rad=tolerance, retime_time_s=time.perf_counter() - clock,
                              limits=limits)
        ratios = tuple(float(r) for r in in_segment.max(axis=1)) + (0.0,) * (3 - len(in_segment))
        over = np.flatnonzero(excess > 1 + LIMIT_SLACK)
        if not len(over):
            break
        if not _room(grid, over):
            break  # as fine as allowed: the slow-down keeps the limits, the message says at what cost
        grid = _quartered(grid, over)  # the limits hold at the gridpoints only
    times = sample_times(duration, sample_period)
    positions, velocities, accelerations = evaluate.states(times)
    notes = []
    if slowdown > 1 + LIMIT_SLACK:  # more than a refined grid needs, or torques that gravity nearly fills
        why = f", as {len(grid):,} gridpoints could not resolve the path where it turns sharpest" if len(over) else ""
        notes.append(f"slowed down uniformly by {100 * (slowdown - 1):.3g} % from the time-optimal timing "
                     f"to keep them{why}")
    if max(ratios) > 1:  # a torque that gravity alone takes past its limit: no slow-down helps
        notes.append(f"the check still exceeds them by {max(ratios) - 1:.2%}")
    if deviation > tolerance:
        notes.append(f"the spline it follows strays from the path by up to {deviation:.2g} rad where it "
                     f"turns sharply (tolerance {tolerance:g} rad)")
    return Trajectory(
        status="solved",
        message="; ".join([_head(slowdown, max(ratios)), *notes]),
        duration_s=duration,
        times=times,
        positions=positions,
        velocities=velocities,
        accelerations=accelerations,
        max_velocity_ratio=ratios[0],
        max_acceleration_ratio=ratios[1],
        max_torque_ratio=ratios[2] if limits.torque is not None else None,
        path_deviation_rad=deviation,
        path_tolerance_rad=tolerance,
        retime_time_s=time.perf_counter() - clock,
        evaluate=evaluate,
        limits=limits,
        spline=spline,
        knots=knots,
        slowdown=slowdown,
    )


def _rest_to_rest(path, limits: Limits, sample_period: float, torques, tolerance: float,
                  stops) -> Trajectory:
    """:func:`retime` of ``path`` at rest at ``stops``: its sections timed one after another."""
    from dataclasses import replace

    from .path import sections

    parts = [retime(section, limits, sample_period, torques, tolerance) for section in sections(path, stops)]
    spent = sum(part.retime_time_s for part in parts)
    failed = next((part for part in parts if not part.solved), None)
    if failed is not None:
        return replace(failed, retime_time_s=spent)
    offsets = np.concatenate([[0.0], np.cumsum([part.duration_s for part in parts])])
    ends = np.concatenate([[0.0], np.asarray(stops, float), [1.0]])
    duration = float(offsets[-1])
    times = sample_times(duration, sample_period)
    evaluate = Sequence([part.evaluate for part in parts], offsets, scaled=False)
    notes = sorted({note for part in parts for note in part.message.split("; ")[1:]})
    ratio = (lambda name: None if getattr(parts[0], name) is None
             else max(getattr(part, name) for part in parts))
    slowdown = ratio("slowdown")
    largest = max(ratio(name) or 0.0 for name in ("max_velocity_ratio", "max_acceleration_ratio", "max_torque_ratio"))
    return Trajectory(
        "solved", "; ".join([_head(slowdown, largest) + ", at rest at s = "
                             + ", ".join(f"{stop:.4f}" for stop in stops)] + notes),
        duration, times, *evaluate.derivatives(times),
        ratio("max_velocity_ratio"), ratio("max_acceleration_ratio"), ratio("max_torque_ratio"),
        path_deviation_rad=max(part.path_deviation_rad for part in parts), path_tolerance_rad=tolerance,
        retime_time_s=spent, evaluate=evaluate, limits=limits,
        spline=Sequence([part.spline for part in parts], ends, scaled=True),
        knots=np.unique(np.concatenate([a + (b - a) * part.knots for a, b, part in zip(ends, ends[1:], parts)])),
        slowdown=slowdown)


class Sequence:
    """Functions f_k(x, order) of consecutive ranges [ends[k], ends[k + 1]] as one: each called
    at x - ends[k], or (``scaled``) at (x - ends[k]) / (ends[k + 1] - ends[k]), which divides
    the order-th derivative by that width^order."""

    def __init__(self, parts: list, ends: np.ndarray, scaled: bool):
        self.parts, self.ends, self.scaled = parts, np.asarray(ends, float), scaled

    def __call__(self, x, order: int = 0) -> np.ndarray:
        return self.derivatives(x, (order,))[0]

    def derivatives(self, x, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[self(x, order) for order in orders], each part evaluated once for all of them."""
        x = np.clip(np.atleast_1d(np.asarray(x, dtype=float)), self.ends[0], self.ends[-1])
        k = np.clip(np.searchsorted(self.ends, x, side="right") - 1, 0, len(self.parts) - 1)
        outs = None
        for i, part in enumerate(self.parts):
            rows = np.flatnonzero(k == i)
            if not len(rows):
                continue
            width = self.ends[i + 1] - self.ends[i]
            local = (x[rows] - self.ends[i]) / width if self.scaled else x[rows] - self.ends[i]
            values = derivatives(part, local, tuple(orders))
            if outs is None:
                outs = [np.empty((len(x), np.shape(v)[1])) for v in values]
            for out, v, order in zip(outs, values, orders):
                out[rows] = np.asarray(v) / (width**order if self.scaled else 1.0)
        return outs


def sample_times(duration: float, sample_period: float) -> np.ndarray:
    """The rows of trajectory.csv: every sample period [s], and the last one at the duration
    (a sample within 1e-9 s before it dropped)."""
    times = np.append(np.arange(0.0, duration, sample_period), duration)
    if len(times) > 1 and duration - times[-2] < 1e-9:
        times = np.delete(times, -2)
    return times


def _head(slowdown: float, ratio: float) -> str:
    """A solved trajectory's message: time-optimal, unless slowed down more than a refined grid
    needs (see SLOWED; its note says by how much), under the limits where its largest |value| /
    limit ``ratio`` is at most 1 (else its note says by how much it is over)."""
    return ("TOPP-RA: " + ("time-optimal " if slowdown <= 1 + LIMIT_SLACK else "")
            + ("under the limits" if ratio <= 1 else "over the limits"))


def _still(q: np.ndarray, limits: Limits, tolerance: float, clock: float) -> Trajectory:
    """The trajectory of a path that does not move: one sample at q, duration 0."""
    zeros = np.zeros((1, len(q)))
    return Trajectory("solved", "zero-length path", 0.0, np.zeros(1), q[None, :], zeros, zeros,
                      0.0, 0.0, 0.0 if limits.torque is not None else None,
                      path_deviation_rad=0.0, path_tolerance_rad=tolerance,
                      retime_time_s=time.perf_counter() - clock,
                      evaluate=lambda t, order=0: np.repeat(
                          q[None, :] if order == 0 else zeros, len(np.atleast_1d(t)), 0),
                      limits=limits)


def _too_long(spline, grid, path_speed, duration: float, sample_period: float) -> str:
    """The message of a duration too long to sample, naming where the path is slowest."""
    slowest = int(np.argmin(path_speed[1:-1])) + 1
    return (f"TOPP-RA: the time-optimal duration {duration:.3g} s would take more than {MAX_ROWS:,} "
            f"samples of {sample_period:g} s; the path is slowest at s = {grid[slowest]:.3f} "
            f"(path speed {path_speed[slowest]:.2g} per s, |q''| up to "
            f"{np.abs(spline(grid[slowest:slowest + 1], 2)).max():.3g} rad per unit s^2 there)")


def path_spline(path, waypoints: np.ndarray | None = None,
                tolerance: float = SPLINE_TOLERANCE) -> tuple[object, np.ndarray, float]:
    """(the C2 cubic :class:`Spline` through samples of ``path``, its knots, its largest deviation
    from the path [rad]): SPLINE_KNOTS knots evenly spaced (their samples the
    ``waypoints``, if given), then knot intervals quartered, with their neighbours, where the
    spline strays more than ``tolerance`` [rad] at 4 points between two knots (SPLINE_ROUNDS
    times at most, MAX_KNOTS in all). The trajectory follows this spline.

    Where the path turns sharply within a knot spacing (paths riding a joint limit, or passing
    the joint-1 axis; its C0 mesh nodes, where q' jumps), an evenly spaced spline strays by
    hundredths to tenths of a radian; the added knots keep it within the tolerance there. A larger tolerance
    cuts those turns, for shorter durations."""
    s = np.linspace(0.0, 1.0, SPLINE_KNOTS)
    q = path(s) if waypoints is None else waypoints
    for round_ in range(SPLINE_ROUNDS + 1):
        spline = Spline(s, q)
        check = (s[:-1, None] + np.diff(s)[:, None] * CHECK_FRACTIONS).ravel()
        strays = np.abs(spline(check) - _finite_samples(path, check)).max(axis=1).reshape(len(s) - 1, -1).max(axis=1)
        far = np.flatnonzero(strays > tolerance)
        far = np.unique(np.clip(np.concatenate([far - 1, far, far + 1]), 0, len(s) - 2))
        if not len(far) or round_ == SPLINE_ROUNDS or len(s) + 3 * len(far) > MAX_KNOTS:
            break
        s = _quartered(s, far)
        q = _finite_samples(path, s)
    return spline, s, float(strays.max())


def _finite_samples(path, s: np.ndarray) -> np.ndarray:
    """``path(s)``, checked: (len(s), n) finite values, else a ValueError naming the first bad s
    (retime's promise: a path of the wrong shape or with NaN is refused, never timed)."""
    q = np.asarray(path(s), dtype=float)
    if q.ndim != 2 or q.shape[0] != len(s) or q.shape[1] < 1:
        raise ValueError(f"retime: path: path(s) of {len(s)} values of s gave an array of shape {q.shape}: "
                         f"must be ({len(s)}, n), one configuration [rad] a value")
    bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
    if len(bad):
        raise ValueError(f"retime: path: q(s) at s = {s[bad[0]]:.6g} is {in_one_line(q[bad[0]].tolist())}: "
                         "must be finite [rad]")
    return q


class Spline:
    """The C2 cubic spline through (s, q) with not-a-knot ends, called as spline(s, order): what
    toppra's SplineInterpolator computes (scipy's CubicSpline, its derivatives), without
    importing toppra and the matplotlib it pulls in (0.4 s of a run's start), or scipy (see
    geoplan.spline)."""

    def __init__(self, s: np.ndarray, q: np.ndarray):
        from .spline import CubicSpline

        self.ss_waypoints = np.asarray(s)
        self._spline = CubicSpline(s, q)

    def __call__(self, s, order: int = 0) -> np.ndarray:
        return self._spline(s, order)

    def derivatives(self, s, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[self(s, order) for order in orders], finding the pieces of s once."""
        return self._spline.derivatives(s, orders)

    knots = property(lambda self: self._spline.s)
    coefficients = property(lambda self: self._spline.coefficients)  # (4, pieces, n), see CubicSpline

    @property
    def dof(self) -> int:
        return self._spline.dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.ss_waypoints[0], self.ss_waypoints[-1]])


def _curvature_refined(spline, grid: np.ndarray) -> np.ndarray:
    """``grid`` with every segment where the path's direction turns fast (delta max|q''| >
    CURVED max|q'| at its start) quartered, repeatedly (see CURVED)."""
    for _ in range(CURVED_ROUNDS):
        d1, d2 = derivatives(spline, grid[:-1], (1, 2))
        curved = np.flatnonzero(np.diff(grid) * np.abs(d2).max(axis=1) > CURVED * np.abs(d1).max(axis=1))
        if not len(curved) or not _room(grid, curved):
            break
        grid = _quartered(grid, curved)
    return grid


def _room(grid: np.ndarray, segments: np.ndarray) -> bool:
    """Whether quartering ``segments`` keeps the grid within MAX_GRIDPOINTS."""
    return len(grid) + 3 * len(segments) <= MAX_GRIDPOINTS


def _quartered(grid: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``grid`` with each of ``segments`` (indices of its intervals) split into four."""
    split = grid[segments, None] + np.diff(grid)[segments, None] * np.array([0.25, 0.5, 0.75])
    return np.sort(np.concatenate([grid, split.ravel()]))


def slowed_ratios(evaluate, spline, limits: Limits, torques=None) -> tuple:
    """(``evaluate`` (a ConstantAcceleration along ``spline``) slowed uniformly just enough for its
    velocity and acceleration limits to hold, and its torque limits at the torque check's samples
    (see SLOWED and _torque_slowdown; itself where they do), its largest
    |value| / limit on each grid segment (kinds, segments), the largest excess on each segment
    that a finer grid would cut (the same before the slow-down; torque's after the velocity and
    acceleration part of it), the slow-down k >= 1). Velocity and acceleration exactly
    (:func:`kinematic_extremes`) and, with ``torques`` and torque limits, torque
    (:func:`torque_check`)."""
    velocity, acceleration = kinematic_extremes(evaluate, spline)
    kinematic = np.array([(velocity / limits.velocity).max(axis=1),
                          (acceleration / limits.acceleration).max(axis=1)])
    excess = kinematic.max(axis=0)
    slow = max(1.0, float(kinematic[0].max()), float(np.sqrt(kinematic[1].max())))
    if slow > 1.0:
        slow *= SLOWED
        evaluate, kinematic = _slowed(evaluate, kinematic, slow)
    if torques is None or limits.torque is None:
        return evaluate, kinematic, excess, slow
    q, tau, torque = _checked_torques(evaluate, limits, torques)
    excess = np.maximum(excess, torque)
    more = _torque_slowdown(q, tau, limits, torques) if torque.max() > 1 else 1.0
    if more > 1.0:
        slow *= more
        evaluate, kinematic = _slowed(evaluate, kinematic, more)
        torque = torque_check(evaluate, limits, torques)
    return evaluate, np.vstack([kinematic, torque]), excess, slow


def _slowed(evaluate, kinematic: np.ndarray, k: float) -> tuple:
    """(``evaluate`` at its path speed / k, its velocity and acceleration ratios ``kinematic``
    (2, segments) then: / k and / k^2, exactly)."""
    return (ConstantAcceleration(evaluate.path, evaluate.s, evaluate.speed / k),
            kinematic / np.array([[k], [k**2]]))


def torque_check(evaluate, limits: Limits, torques) -> np.ndarray:
    """The largest |torque| / limit on each grid segment of ``evaluate``: at QUICK_CHECK evenly
    spaced s per segment, and at FINE_CHECK where that comes within FINE_MARGIN of it."""
    return _checked_torques(evaluate, limits, torques)[2]


def _checked_torques(evaluate, limits: Limits, torques) -> tuple[np.ndarray, ...]:
    """(q, tau) at the samples of :func:`torque_check` [rad, N m], and its result."""
    def largest(segment, tau):
        return _by_segment(segment, np.abs(tau) / limits.torque, len(evaluate.accel))

    segment, q, qd, qdd = evaluate.check_states(QUICK_CHECK)
    tau = torques(q, qd, qdd)
    ratios = largest(segment, tau)
    near = np.flatnonzero(ratios >= 1 - FINE_MARGIN)
    if not len(near):
        return q, tau, ratios
    fine_segment, fine_q, fine_qd, fine_qdd = evaluate.check_states(FINE_CHECK, near)
    fine_tau = torques(fine_q, fine_qd, fine_qdd)
    return np.vstack([q, fine_q]), np.vstack([tau, fine_tau]), np.maximum(ratios, largest(fine_segment, fine_tau))


def _by_segment(segment: np.ndarray, ratio: np.ndarray, segments: int) -> np.ndarray:
    """The largest of each sample's ``ratio`` (samples, n) on each segment (0 where unchecked)."""
    largest = np.zeros(segments)
    np.maximum.at(largest, segment, ratio.max(axis=1))
    return largest


def _torque_slowdown(q: np.ndarray, tau: np.ndarray, limits: Limits, torques) -> float:
    """The uniform slow-down k >= 1 (see SLOWED) that brings the torques ``tau`` at the samples
    ``q`` of :func:`torque_check` [rad, N m] within their limits. Slowed by k, tau = (tau - g) /
    k^2 + g with g = tau(q, 0, 0), gravity, which does not scale (TOPP-RA's torques are quadratic
    in the path speed too); a torque that gravity alone takes past its limit is left to the
    check: no slow-down helps there."""
    gravity = torques(q, np.zeros_like(q), np.zeros_like(q))
    limit = np.broadcast_to(limits.torque, tau.shape)
    over = (np.abs(tau) > limit) & (np.abs(gravity) < limit)
    if not over.any():
        return 1.0
    # |(tau - g) u + g| <= limit for u = 1 / k^2 up to this, which is in (0, 1)
    u = (np.sign(tau[over]) * limit[over] - gravity[over]) / (tau[over] - gravity[over])
    return SLOWED / float(np.sqrt(u.min()))


def kinematic_extremes(evaluate, spline) -> tuple[np.ndarray, np.ndarray]:
    """(max |qd|, max |qdd|) over each grid segment of ``evaluate`` (a ConstantAcceleration along
    the cubic ``spline``), (segments, n) [rad/s, rad/s^2], exact to rounding.

    Between a gridpoint or knot and the next, sdot^2 = X is linear in s and q' quadratic, so
    qdd = q'' X + q' sddot is a quadratic in s: its largest |value| is at an end or its vertex,
    and that of qd = q' sqrt(X), whose time derivative qdd is, at an end or a root of qdd."""
    knots, coefficients = spline.knots, spline.coefficients  # (m,), (4, m - 1, n)
    grid = evaluate.s
    ends = np.union1d(grid, knots[(knots > grid[0]) & (knots < grid[-1])])
    a, b = ends[:-1], ends[1:]
    segment = np.clip(np.searchsorted(grid, a, side="right") - 1, 0, len(grid) - 2)
    piece = np.clip(np.searchsorted(knots, a, side="right") - 1, 0, len(knots) - 2)
    c3, c2, c1, _ = coefficients.take(piece, axis=1)  # q = c3 x^3 + c2 x^2 + c1 x + c0, x = s - knot
    u = evaluate.accel[segment][:, None]
    x0 = (evaluate.speed[segment] ** 2 + 2 * evaluate.accel[segment] * (knots[piece] - grid[segment]))[:, None]
    # qdd = (6 c3 x + 2 c2)(x0 + 2 u x) + (3 c3 x^2 + 2 c2 x + c1) u = A x^2 + B x + C
    qa, qb, qc = 15 * c3 * u, 6 * (c3 * x0 + c2 * u), 2 * c2 * x0 + c1 * u
    lo, hi = (a - knots[piece])[:, None], (b - knots[piece])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = -qb / (2 * qa)
        root = np.sqrt(qb**2 - 4 * qa * qc)
        roots = [(-qb - root) / (2 * qa), (-qb + root) / (2 * qa), -qc / qb]  # the last: A = 0

    def inside(x):
        return np.where(np.isfinite(x) & (x > lo) & (x < hi), x, lo)

    def qdd(x):
        return np.abs((qa * x + qb) * x + qc)

    def qd(x):
        return np.abs(((3 * c3 * x + 2 * c2) * x + c1) * np.sqrt(np.maximum(x0 + 2 * u * x, 0.0)))

    acceleration = np.maximum.reduce([qdd(lo), qdd(hi), qdd(inside(vertex))])
    velocity = np.maximum.reduce([qd(lo), qd(hi)] + [qd(inside(x)) for x in roots])
    by_segment = [np.zeros((len(grid) - 1, values.shape[1])) for values in (velocity, acceleration)]
    for out, values in zip(by_segment, (velocity, acceleration)):
        np.maximum.at(out, segment, values)
    return tuple(by_segment)


def path_speeds(spline, grid: np.ndarray, limits: Limits, torques=None) -> tuple[np.ndarray | None, str]:
    """(sdot at the gridpoints, "") of the time-optimal parameterisation from rest to rest, or
    (None, the reason). toppra's discretisation: velocity limits bound sdot^2 at each gridpoint,
    acceleration limits hold at both ends of each segment, torque limits at each gridpoint. The
    passes are geoplan.reachability's (compiled, or in numpy without a compiler)."""
    from .reachability import passes

    *q, dq, ddq = derivatives(spline, grid, (0, 1, 2) if limits.torque is not None else (1, 2))  # q: for torques
    delta = np.diff(grid)
    with np.errstate(divide="ignore", over="ignore"):  # a joint at rest: no bound
        xhi = np.min((limits.velocity / np.abs(dq)) ** 2, axis=1)[:-1]
    acc = np.broadcast_to(limits.acceleration, dq.shape)
    rows = [(dq[:-1], ddq[:-1], np.zeros_like(dq[:-1]), -acc[:-1], acc[:-1]),   # at s_i
            (dq[1:] + 2 * delta[:, None] * ddq[1:], ddq[1:], np.zeros_like(dq[1:]), -acc[1:], acc[1:])]
    if limits.torque is not None:
        a, b, c = torque_coefficients(torques, q[0], dq, ddq)
        tau = np.broadcast_to(limits.torque, a.shape)
        rows.append((a[:-1], b[:-1], c[:-1], -tau[:-1], tau[:-1]))
    a, b, c, lo, hi = (np.hstack(parts) for parts in zip(*rows))
    return passes(a, b, c, lo, hi, np.zeros(len(delta)), xhi, delta)


def torque_coefficients(torques, q, dq, ddq) -> tuple[np.ndarray, ...]:
    """tau(s) = a(s) sddot + b(s) sdot^2 + c(s) along the path: c = ID(q, 0, 0),
    a = ID(q, 0, q') - c and b = ID(q, q', q'') - c, from three vectorised calls [N m] (one, where
    ``torques`` is a Dynamics' own: its compiled Dynamics.torque_coefficients)."""
    compiled = getattr(getattr(torques, "__self__", None), "torque_coefficients", None)
    if compiled is not None:
        return compiled(q, dq, ddq)
    zero = np.zeros_like(q)
    c = torques(q, zero, zero)
    return torques(q, zero, dq) - c, torques(q, dq, ddq) - c, c


def _toppra_speeds(spline, grid, limits: Limits, torques) -> tuple[np.ndarray | None, str]:
    """:func:`path_speeds` by toppra's own passes: the reference the tests check ours against."""
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    constraints = [
        constraint.JointVelocityConstraint(np.column_stack([-limits.velocity, limits.velocity])),
        constraint.JointAccelerationConstraint(
            np.column_stack([-limits.acceleration, limits.acceleration])),
    ]
    if limits.torque is not None:
        constraints.append(_torque_constraint(torques, limits.torque))
    solver = algorithm.TOPPRA(constraints, spline, gridpoints=grid, solver_wrapper="seidel")
    try:
        path_speed = solver.compute_parameterization(0, 0)[1]
    except Exception as error:  # toppra signals some infeasibilities by raising
        return None, f"{error.__class__.__name__}: {error}"
    if path_speed is None or not np.all(np.isfinite(path_speed)):
        return None, "no feasible parameterisation under these limits"
    return np.maximum(path_speed, 0.0), ""


def _torque_constraint(torques, limit: np.ndarray):
    """toppra's joint-torque constraint, its coefficients from :func:`torque_coefficients`
    (what toppra's JointTorqueConstraint computes point by point)."""
    from toppra.constraint import JointTorqueConstraint

    class VectorisedTorqueConstraint(JointTorqueConstraint):
        def compute_constraint_params(self, path, gridpoints):
            q, dq, ddq = path(gridpoints), path(gridpoints, 1), path(gridpoints, 2)
            a, b, c = torque_coefficients(torques, q, dq, ddq)
            n = q.shape[1]
            f = np.vstack([np.eye(n), -np.eye(n)])
            return a, b, c, f, np.concatenate([limit, limit]), None, None

    return VectorisedTorqueConstraint(None, np.column_stack([-limit, limit]), np.zeros(len(limit)))


def time_path(problem, path, stops=()):
    """The timing stage: ``path`` retimed under the problem's ``timing`` section (at rest at
    ``stops``, see :func:`retime`), as a result.Timing with the checks of the spline the
    trajectory follows (joint limits, and clearance with obstacles) when it is solved."""
    from .problem import checked_problem
    from .result import Timing

    if checked_problem("time_path: problem", problem).timing is None:
        raise ValueError("time_path: problem: it has no timing section (a problem file's timing: key; "
                         "timing: {} takes the robot's limits)")
    trajectory = retime_for(problem, path, stops)
    if not trajectory.solved:
        return Timing(trajectory)
    return Timing(trajectory, *trajectory_checks(problem, trajectory))


def retime_for(problem, path, stops=()) -> Trajectory:
    """:func:`retime` of ``path`` under the problem's ``timing`` section (torques by the robot's dynamics)."""
    settings = problem.timing
    if settings.torque:
        from .dynamics import dynamics
        torques = dynamics(problem.robot).torques
    else:
        torques = None
    return retime(path, settings.limits, settings.sample_period, torques, settings.path_tolerance, stops)


def trajectory_checks(problem, trajectory: Trajectory) -> tuple[float, float | None]:
    """(largest excursion beyond a joint limit [rad], smallest clearance of any link sphere [m]
    or None without obstacles) along the spline a solved ``trajectory`` follows, at 20 samples
    per mesh interval and at every knot of the spline and midpoint between two. Where the path
    rides a joint limit the spline may overshoot it."""
    from .collision import clearance
    from .measures import dense_samples, limit_excess

    if trajectory.spline is None:  # a path that does not move
        q = trajectory.positions
    else:
        knots = trajectory.knots
        q = trajectory.spline(np.union1d(dense_samples(problem.intervals),
                                         np.append(knots, knots[:-1] + np.diff(knots) / 2)))
    gap = None if problem.obstacles is None else float(clearance(problem.robot, problem.obstacles, q).min())
    return limit_excess(problem.robot, q), gap
