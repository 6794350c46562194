"""The paper's method: the geodesic from initial conditions, and the boundary-value problem by shooting.

:func:`shoot` integrates the geodesic equation from q(0) and q_a'(0), as the paper does with ODE45.
:func:`solve_shooting` finds q_a'(0) so that the geodesic reaches the goal, by Newton's method on
q_a(1; v0) - goal_a with the exact sensitivity dq_a(1)/dv0 of the computed flow, halving the step
while the miss does not shrink. The sensitivity costs about three plain integrations, so it is
kept for the next step (a chord step) while each step cuts the miss to CHORD_CONTRACTION of it or less.
"""

from __future__ import annotations

import operator
import time
from dataclasses import dataclass

import numpy as np

from .errors import in_one_line
from .geodesic import equation_for
from .metrics import METRICS
from .integrator import Flow, integrate, steps_of

ENDPOINT_TOLERANCE = 1e-11   # [rad] miss at s = 1 accepted by Newton
# [rad] a smaller miss that no step reduces is accepted too: it is the flow's rounding noise,
# which can exceed ENDPOINT_TOLERANCE where G + eps I is ill-conditioned (a redundant arm).
STALLED_TOLERANCE = 1e-9
MAX_ITERATIONS = 30
STEP_BUDGET = 4000           # integration steps over all of Newton's attempts (~50 per attempt)
# A step that cuts the miss less than this renews the Jacobian. The paper example's chord steps
# cut it 28-fold: at 0.1 Newton took 9 iterations (9 plain flows and 3 with the sensitivity, 631
# and 992 steps), at 0.03 6 (6 and 4; 430 and 1059 steps).
CHORD_CONTRACTION = 0.03


@dataclass(frozen=True)
class ShootingResult:
    """The shooting solution of a boundary-value problem (``path`` is the last flow tried)."""

    status: str                  # "solved" or "failed"
    message: str
    path: Flow
    initial_velocity: np.ndarray  # (k,) q_a'(0) [rad per unit s], in the order of ``active``
    endpoint_error_rad: float    # |q_a(1) - goal_a|, infinity norm [rad]
    iterations: int
    solve_time_s: float
    seed_velocity: np.ndarray | None = None  # (k,) Newton's first q_a'(0): the guess, or its default

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def shoot(robot, metric, active, start, velocity, goal=None, rtol: float = 1e-10,
          atol: float = 1e-12) -> Flow:
    """The geodesic of ``metric`` from q(0) = start [rad] with q_a'(0) = velocity [rad per unit s].

    ``metric`` is a metric object or its problem-file name (geoplan.metrics.METRICS); ``active``
    are 0-based joint indices; inactive joints move linearly from start to ``goal`` (default: stay
    at start). The returned Flow is a callable path ``flow(s, order)`` on [0, 1] with
    ``success`` and ``message``. Arguments of the wrong kind or shape raise ValueError.
    """
    metric, active, start, goal = _checked(robot, metric, active, start, goal)
    velocity = _vector("velocity", velocity, len(active), "[rad per unit s]")
    eq = equation_for(robot, metric, active, start, start if goal is None else goal)
    return integrate(eq, start, velocity, goal, rtol=rtol, atol=atol)


def _checked(robot, metric, active, start, goal) -> tuple:
    """(metric, active, start, goal) as shoot and solve_shooting use them: the metric looked up
    by name, active a tuple, the configurations float arrays; a ValueError naming the argument."""
    if isinstance(metric, str):
        if metric not in METRICS:
            raise ValueError(f"metric: got {metric!r}: must be one of {', '.join(METRICS)}, or a metric object")
        metric = METRICS[metric]
    try:
        active = tuple(operator.index(j) for j in active)
    except TypeError:
        raise ValueError(f"active: got {active!r}: must be joint indices (0-based)") from None
    if not active or len(set(active)) != len(active) or not all(0 <= j < robot.dof for j in active):
        raise ValueError(f"active: got {list(active)}: must be distinct joint indices in 0..{robot.dof - 1}")
    return (metric, active, _vector("start", start, robot.dof),
            None if goal is None else _vector("goal", goal, robot.dof))


def _vector(name: str, value, size: int, unit: str = "[rad]") -> np.ndarray:
    """``value`` as ``size`` finite floats, or a ValueError naming it."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: got {in_one_line(value)}: must be {size} finite numbers {unit}")
    return array


def solve_shooting(robot, metric, active, start, goal, guess=None, rtol: float = 1e-10,
                   atol: float = 1e-12) -> ShootingResult:
    """Find the geodesic from start to goal (full configurations [rad]) by Newton shooting.

    ``guess`` is the initial q_a'(0); default goal_a - start_a, the slope of the joint-linear path.
    ``metric`` and ``active`` as in :func:`shoot`.
    A guess whose geodesic fails to integrate (it runs into a singularity) is halved until it
    integrates, then Newton continues from there. Never raises for numerical trouble: a failed
    result says why. ``solve_time_s`` is the solve's: compiling the equation's steps on a
    machine's first use is not counted.
    """
    metric, active, start, goal = _checked(robot, metric, active, start, goal)
    if goal is None:
        raise ValueError("goal: got None: must be a configuration [rad]")
    guess = None if guess is None else _vector("guess", guess, len(active), "[rad per unit s]")
    a = list(active)
    eq = equation_for(robot, metric, active, start, goal)
    steps_of(eq).native_steps  # built (and compiled) before the clock starts
    clock = time.perf_counter()
    v0 = seed = np.asarray(goal[a] - start[a] if guess is None else guess, dtype=float)
    k = len(a)

    budget = [STEP_BUDGET]

    def attempt(velocity, sensitivity=False):
        flow = integrate(eq, start, velocity, goal, rtol=rtol, atol=atol, max_steps=budget[0],
                         sensitivity=sensitivity)
        budget[0] -= len(flow.knots) - 1
        miss = flow.states[-1][:k] - goal[a] if flow.success else np.full(k, np.inf)
        return flow, miss

    flow, miss = attempt(v0, sensitivity=True)
    for _ in range(10):  # a guess that runs into a singularity: shorten it until it integrates
        if flow.success or budget[0] <= 0:
            break
        v0 = v0 / 2
        flow, miss = attempt(v0, sensitivity=True)
    iterations, message, jac = 0, "", flow.sensitivity[:k] if flow.success else None
    while True:
        error = float(np.abs(miss).max())
        if flow.success and error <= ENDPOINT_TOLERANCE:
            status, message = "solved", f"Newton converged in {_count(iterations)}"
            break
        if not flow.success and budget[0] <= 0:
            status, message = "failed", _gave_up(iterations)
            break
        if not flow.success:
            status, message = "failed", f"integration failed: {flow.message}"
            break
        if iterations >= MAX_ITERATIONS:
            status, message = "failed", f"Newton did not converge in {MAX_ITERATIONS} iterations"
            break
        if jac is None:  # the same flow again, with its sensitivity
            flow, miss = attempt(v0, sensitivity=True)
            if not flow.success:
                continue
            jac = flow.sensitivity[:k]
        try:
            step = np.linalg.solve(jac, miss)
        except np.linalg.LinAlgError:
            status, message = "failed", "the flow's sensitivity is singular (conjugate point?)"
            break
        iterations += 1
        for _ in range(10):  # backtracking: halve the step until the miss shrinks
            trial_flow, trial_miss = attempt(v0 - step)
            if trial_flow.success and np.abs(trial_miss).max() < error or budget[0] <= 0:
                break
            step = step / 2
        else:
            if error <= STALLED_TOLERANCE:
                iterations -= 1  # the step not taken
                status, message = "solved", (f"Newton converged in {_count(iterations)} to "
                                             f"{error:.1e} rad, the flow's rounding noise")
            else:
                status, message = "failed", "Newton's step did not reduce the miss (diverging)"
            break
        if budget[0] <= 0:
            status, message = "failed", _gave_up(iterations)
            break
        if np.abs(trial_miss).max() > CHORD_CONTRACTION * error:
            jac = None
        v0, flow, miss = v0 - step, trial_flow, trial_miss
    return ShootingResult(status, message, flow, v0, float(np.abs(miss).max()), iterations,
                          time.perf_counter() - clock, seed)


def _gave_up(iterations: int) -> str:
    return (f"gave up after {STEP_BUDGET} integration steps in {_count(iterations, 'Newton iteration')} "
            "(the geodesic equation is stiff or singular near this path)")


def _count(n: int, noun: str = "iteration") -> str:
    """'1 iteration', '2 iterations'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"
