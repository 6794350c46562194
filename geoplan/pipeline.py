"""``plan(problem)``: the run a problem file asks for, composed of the stages, and its status.

    plan_path (planner)  ->  compare_methods (compare)  ->  time_path (timing)  ->  Result

Each stage takes what it needs and returns a frozen record (geoplan.result); this function only
composes them and decides the status of the whole: the path's, unless the path enters an
obstacle between the NLP's checks, its retiming fails, or the retimed trajectory enters an
obstacle. A failed comparison never fails the run. Before the stages, compare.prepare builds
the comparisons' compiled functions, so that a first run's compiler has them first.
"""

from __future__ import annotations

from .compare import compare_methods, comparison_durations, prepare
from .errors import whole_count
from .planner import plan_path
from .problem import Problem, checked_problem
from .result import Result


def plan(problem: Problem, jobs: int = 1) -> Result:
    """Plan, compare and (with a ``timing`` section) retime ``problem``, as its file asks: a Result
    with status "solved" or "failed", never an exception for numerical failure. With ``jobs`` > 1
    the planner's starts are solved in that many forked processes (see plan_path)."""
    checked_problem("plan: problem", problem)
    whole_count("jobs", jobs)  # before prepare, which may set the compiler going
    prepare(problem)
    planned = plan_path(problem, jobs)
    comparison = compare_methods(problem, planned)
    status, message = planned.status, planned.message
    clearance = planned.clearance
    if status == "solved" and clearance is not None and clearance.min_clearance_m < 0:
        status, message = "failed", (f"a link capsule enters an obstacle by {-clearance.min_clearance_m:.3g} m "
                                     "on the dense check")
    timing = None
    if problem.timing is not None:
        from .timing import time_path

        timing = time_path(problem, planned.path, planned.stops)
        trajectory = timing.trajectory
        durations = comparison_durations(problem, comparison, trajectory, planned.stops)
        comparison = comparison.with_durations({**durations, "collocation": trajectory.duration_s})
        if status == "solved" and not trajectory.solved:
            status, message = "failed", f"retiming failed: {trajectory.message}"
        gap = timing.min_clearance_m
        if status == "solved" and gap is not None and gap < 0:
            status, message = "failed", (
                f"the retimed trajectory, within {trajectory.path_tolerance_rad:g} rad of the path "
                f"(timing.path_tolerance), brings a link capsule {-gap:.3g} m into an obstacle")
    return Result(problem, status, message, planned, comparison, timing)
