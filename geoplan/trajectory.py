"""A retimed path: the :class:`Trajectory` record and its evaluation q(t) (toppra's output stage)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .path import derivatives
from .problem import PATH_TOLERANCE, Limits


@dataclass(frozen=True)
class Trajectory:
    """A retimed path: ``status`` "solved" or "failed"; on success, samples and dense evaluation."""

    status: str
    message: str
    duration_s: float = float("nan")
    # the samples: (m,) at the sample period, last one at the duration [s]; (m, n) [rad], [rad/s],
    # [rad/s^2] (left out of the repr, as are the evaluation and the spline below)
    times: np.ndarray | None = field(default=None, repr=False)
    positions: np.ndarray | None = field(default=None, repr=False)
    velocities: np.ndarray | None = field(default=None, repr=False)
    accelerations: np.ndarray | None = field(default=None, repr=False)
    max_velocity_ratio: float = float("nan")
    max_acceleration_ratio: float = float("nan")
    max_torque_ratio: float | None = None
    path_deviation_rad: float = float("nan")  # largest |spline - path| at 4 points per knot interval
    path_tolerance_rad: float = PATH_TOLERANCE  # the deviation allowed
    retime_time_s: float = 0.0
    evaluate: object = field(default=None, repr=False)  # evaluate(t, order) -> (len(t), n), dense
    limits: Limits | None = None
    spline: object = field(default=None, repr=False)    # the C2 spline path(s, order) it follows
    knots: np.ndarray | None = field(default=None, repr=False)  # its knots in s
    # k >= 1: TOPP-RA's solution on its grid slowed uniformly by k (velocities / k, accelerations
    # / k^2) so that the velocity and acceleration limits hold between the gridpoints too
    slowdown: float = 1.0

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    def summary(self) -> dict:
        out = {"status": self.status, "message": self.message, "duration_s": self.duration_s,
               "max_velocity_ratio": self.max_velocity_ratio,
               "max_acceleration_ratio": self.max_acceleration_ratio,
               "path_deviation_rad": self.path_deviation_rad,
               "path_tolerance_rad": self.path_tolerance_rad, "retime_time_s": self.retime_time_s}
        if self.max_torque_ratio is not None:
            out["max_torque_ratio"] = self.max_torque_ratio
        if self.limits is not None:
            out["velocity_limits"] = self.limits.velocity.tolist()
            out["acceleration_limits"] = self.limits.acceleration.tolist()
            if self.limits.torque is not None:
                out["torque_limits"] = self.limits.torque.tolist()
        return out


class ConstantAcceleration:
    """q(t) along a path whose speed sdot(s) is given at gridpoints, with sddot constant between
    them: toppra's "ParametrizeConstAccel" output, which keeps to the limits where its default
    overshoots them, here vectorised. Called as evaluate(t, order) -> (len(t), n), t clipped to
    [0, duration]."""

    def __init__(self, path, s: np.ndarray, speed: np.ndarray):
        self.path, self.s, self.speed = path, s, speed
        ds = np.diff(s)
        self.accel = (speed[1:] ** 2 - speed[:-1] ** 2) / (2 * ds)     # sddot on each segment
        # A segment at rest at both ends takes forever: retime reports that duration as a failure.
        with np.errstate(divide="ignore"):
            self.t = np.concatenate([[0.0], np.cumsum(2 * ds / (speed[:-1] + speed[1:]))])
        self.duration = float(self.t[-1])

    def check_states(self, per_segment: int, segments: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """(segment, q, qd, qdd) at ``per_segment`` evenly spaced s in each of ``segments``
        (default every grid segment, and the end): sdot^2 = sdot_i^2 + 2 sddot (s - s_i) there
        [rad, rad/s, rad/s^2]."""
        last = len(self.accel) - 1
        chosen = np.arange(last + 1) if segments is None else segments
        segment = np.repeat(chosen, per_segment)
        fractions = np.tile(np.arange(per_segment) / per_segment, len(chosen))
        s = self.s[segment] + np.diff(self.s)[segment] * fractions
        if segments is None:
            segment, s = np.append(segment, last), np.append(s, self.s[-1])
        u = self.accel[segment]
        sd = np.sqrt(np.maximum(self.speed[segment] ** 2 + 2 * u * (s - self.s[segment]), 0.0))[:, None]
        q, d1, d2 = self.path.derivatives(s, (0, 1, 2))
        return segment, q, d1 * sd, d2 * sd**2 + d1 * u[:, None]

    def __call__(self, t, order: int = 0) -> np.ndarray:
        return self.states(t, (order,))[0]

    def states(self, t, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[self(t, order) for order in orders], evaluating the path once at the s of t."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.accel) - 1)
        dt, u = t - self.t[i], self.accel[i]
        s = self.s[i] + dt * self.speed[i] + 0.5 * dt**2 * u
        sd = (self.speed[i] + dt * u)[:, None]
        needs = {0: (0,), 1: (1,), 2: (1, 2)}  # the path's derivatives each order takes
        needed = sorted({d for order in orders for d in needs[order]})
        q = dict(zip(needed, derivatives(self.path, s, tuple(needed))))
        by_order = {0: lambda: q[0], 1: lambda: q[1] * sd, 2: lambda: q[2] * sd**2 + q[1] * u[:, None]}
        return [by_order[order]() for order in orders]

    derivatives = states  # the name geoplan.path.derivatives looks for
