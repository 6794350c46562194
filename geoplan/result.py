"""What the stages return: frozen, typed records, and the run's :class:`Result` with its summary.json.

:func:`~geoplan.planner.plan_path` returns a :class:`PathPlan`, :func:`~geoplan.compare.compare_methods`
a :class:`Comparison` of :class:`Method` rows, :func:`~geoplan.timing.time_path` a :class:`Timing`;
:func:`~geoplan.pipeline.plan` composes them into a :class:`Result` and decides its status. Each record's
``summary()`` is its block of summary.json, in plain JSON types.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from . import __version__
from .errors import whole_count
from .kinematics import kinematics

if TYPE_CHECKING:
    from .problem import Problem


@dataclass(frozen=True)
class Start:
    """One solve of the collocation NLP from one initial guess (``iterations`` and ``status`` on
    the problem's mesh; ``solve_time_s`` includes the coarse mesh's)."""

    guess: str              # "straight_line_ik", "joint_linear" or "via_q<j><+|->"
    success: bool
    status: str             # IPOPT's return status (Newton's steps: "Solve_Succeeded", IPOPT's test met)
    iterations: int         # IPOPT's iterations, or Newton's steps
    solve_time_s: float     # [s]
    objective: float        # discrete energy
    path_length_m: float    # end-effector length of this start's solution [m]
    # IPOPT iterations on the coarse mesh first (0: solved directly); the cold starts are solved
    # there together, so they share the count, and each has an equal share of its time
    coarse_iterations: int = 0
    same_as: str | None = None   # its coarse solution was this earlier start's: that solution
    solver: str = "ipopt"        # on the problem's mesh: "ipopt", "newton" (collocation.newton),
    #                              "interior_point" (collocation.interior) or "at_rest"


# Start.solver -> words; "at_rest": a goal equal to the start, whose path stays there unsolved
SOLVER_NAMES = {"ipopt": "IPOPT", "newton": "projected Newton", "interior_point": "box interior point",
                "at_rest": "at rest (the goal is the start)"}


@dataclass(frozen=True)
class Clearance:
    """How a path keeps clear of the problem's obstacles and floor: the ``obstacles`` block."""

    obstacles: object                 # collision.Obstacles
    collision_radius_m: float         # [m] of the link capsules
    min_clearance_m: float            # [m] exact capsule clearance, smallest on the dense check
    margin_m: float                   # [m] the margin the NLP imposed at its check points
    # [m] a lower bound on the capsules' clearance for every s, from the clearance the link
    # spheres prove at the checks and a bound on its fall between them (avoidance)
    clearance_bound_m: float = float("-inf")

    @property
    def by_construction(self) -> bool:
        """Whether the capsules clear every obstacle for every s, proven, not only sampled."""
        return bool(self.clearance_bound_m >= 0.0)

    def summary(self) -> dict:
        o = self.obstacles
        out = {"count": len(o.radii), "floor_m": o.floor,
               "spheres": [{"center_m": c.tolist(), "radius_m": float(r)} for c, r in zip(o.centers, o.radii)],
               "min_clearance_m": self.min_clearance_m, "margin_m": self.margin_m,
               "collision_radius_m": self.collision_radius_m, "by_construction": self.by_construction,
               "clearance_bound_m": self.clearance_bound_m}
        return out


@dataclass(frozen=True)
class PathPlan:
    """The geodesic by collocation, and everything the planner decided on the way."""

    status: str                       # "solved" or "failed"
    message: str
    path: object                      # BezierPath of the full configuration [rad]; on failure the last iterate
    start: np.ndarray                 # (n,) the path's first configuration [rad] (chosen for a Cartesian start)
    goal: np.ndarray                  # (n,) its last [rad]
    chosen: Start                     # the start whose solution is ``path``
    starts: tuple[Start, ...]
    straight_line_m: float            # |p(goal) - p(start)| [m]
    path_length_m: float              # end-effector length of ``path`` [m]
    sqrt_energy: float                # sqrt(int q_a'^T G q_a' ds), = the metric length at constant speed
    max_limit_violation_rad: float    # on a dense resample [rad]
    regularization: float             # eps the solves started from
    final_regularization: float       # eps of the returned path (smaller after polishing)
    intervals: int                    # the initial mesh (collocation.intervals) and polynomial degree
    degree: int
    clearance: Clearance | None = None  # with obstacles
    mesh: object = None               # refinement.Mesh: the final mesh and its error estimate
    passages: tuple = ()              # passages.Passage: where the path turns in place on an axis

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def stops(self) -> tuple[float, ...]:
        """The path parameters where the path is at rest: both ends of every turn in place."""
        return tuple(s for passage in self.passages for s in passage.s)

    @property
    def solve_time_s(self) -> float:
        """IPOPT's wall time, summed over the starts [s] (those solved side by side, with
        plan_path's ``jobs``, overlap in time)."""
        return sum(start.solve_time_s for start in self.starts)


@dataclass(frozen=True)
class Method:
    """A row of the comparison; ``summary()`` gives every field but ``path``, leaving out None."""

    def summary(self) -> dict:
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "path" and value is not None:
                out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


@dataclass(frozen=True)
class CollocationMethod(Method):
    status: str
    path_length_m: float              # [m]
    solve_time_s: float               # [s] IPOPT, all starts
    geodesic_residual: float          # see compare.geodesic_residual
    duration_s: float | None = None   # [s] retimed, with a timing section
    geodesic_residual_s: float | None = None  # where along the path the residual is largest
    # the condition number of the active joints' G + eps I there (see compare.residual_and_where)
    metric_condition_at_residual: float | None = None


@dataclass(frozen=True)
class ShootingMethod(Method):
    """The paper's method: Newton shooting on the geodesic equation (see geoplan.shooting)."""

    status: str
    message: str
    initial_velocity: np.ndarray      # (k,) q_a'(0) [rad per unit s]
    endpoint_error_rad: float         # [rad]
    iterations: int
    solve_time_s: float               # [s]
    max_deviation_rad: float | None = None        # from collocation's path, when solved [rad]
    path_length_m: float | None = None            # [m] when solved
    max_limit_violation_rad: float | None = None  # [rad] shooting ignores the limits
    duration_s: float | None = None   # [s] retimed (collocation's, where the same path: compare.SAME_PATH)
    seed: str | None = None                       # "joint_linear_slope" or "collocation"
    seed_velocity: np.ndarray | None = None       # (k,) Newton's first q_a'(0) [rad per unit s]
    # [m] with obstacles, when solved: the smallest exact clearance of the link capsules on the
    # dense check (avoidance.dense_clearance; < 0: it enters one, as shooting ignores them)
    min_clearance_m: float | None = None
    path: object = field(default=None, compare=False)


@dataclass(frozen=True)
class JointLinearMethod(Method):
    """The joint-space straight line, the traditional baseline."""

    path_length_m: float              # [m]
    duration_s: float | None = None
    min_clearance_m: float | None = None  # [m] with obstacles, as ShootingMethod's
    path: object = field(default=None, compare=False)


@dataclass(frozen=True)
class Comparison:
    """collocation's row and every compared method's, in the order of the problem's ``compare``."""

    methods: dict                     # name -> Method

    @property
    def paths(self) -> dict:
        """The other methods' paths by name (a failed shooting has none)."""
        return {name: m.path for name, m in self.methods.items() if getattr(m, "path", None) is not None}

    def with_durations(self, durations: dict) -> "Comparison":
        """This comparison with ``duration_s`` set from ``durations`` (name -> [s])."""
        return Comparison({name: replace(m, duration_s=durations[name]) if name in durations else m
                           for name, m in self.methods.items()})

    def summary(self) -> dict:
        return {name: m.summary() for name, m in self.methods.items()}


@dataclass(frozen=True)
class Timing:
    """A retimed path (timing.Trajectory) and its checks along the spline that it follows."""

    trajectory: object
    max_limit_violation_rad: float | None = None  # [rad] solved trajectories only
    min_clearance_m: float | None = None          # [m] with obstacles, solved only

    def summary(self) -> dict:
        out = self.trajectory.summary()
        if self.max_limit_violation_rad is not None:
            out["max_limit_violation_rad"] = self.max_limit_violation_rad
        return out


@dataclass(frozen=True)
class Result:
    """A run of a problem: its path plan, the comparison, the timing, and the status of the whole.

    ``problem`` is the problem exactly as given; what the planner chose is in ``planned``."""

    problem: Problem
    status: str                       # "solved" or "failed"
    message: str
    planned: PathPlan
    comparison: Comparison
    timing: Timing | None = None      # with a timing section

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    def __repr__(self) -> str:
        """One line of the figures a run is judged by (the records themselves hold the arrays)."""
        duration = None if self.trajectory is None else self.trajectory.duration_s
        return (f"Result(name={self.problem.name!r}, status={self.status!r}, path_length_m="
                f"{self.path_length_m:.9g}, straight_line_m={self.straight_line_m:.9g}, duration_s="
                f"{duration if duration is None else format(duration, '.6g')}, message={self.message!r})")

    # The path plan's figures, as attributes of the result.
    path = property(lambda self: self.planned.path)
    chosen = property(lambda self: self.planned.chosen)
    starts = property(lambda self: self.planned.starts)
    straight_line_m = property(lambda self: self.planned.straight_line_m)
    path_length_m = property(lambda self: self.planned.path_length_m)
    sqrt_energy = property(lambda self: self.planned.sqrt_energy)
    max_limit_violation_rad = property(lambda self: self.planned.max_limit_violation_rad)

    @property
    def alternatives(self) -> dict:
        """The other methods' paths by name: shooting (when solved), joint_linear."""
        return self.comparison.paths

    @property
    def trajectory(self):
        """The timing.Trajectory, or None without a timing section."""
        return None if self.timing is None else self.timing.trajectory

    @property
    def extras(self) -> dict:
        """The summary's blocks after the path's own keys: methods, obstacles, timing."""
        out = {"methods": self.comparison.summary()}
        if self.planned.clearance is not None:
            out["obstacles"] = self.planned.clearance.summary()
            if self.timing is not None and self.timing.min_clearance_m is not None:
                out["obstacles"]["trajectory_min_clearance_m"] = self.timing.min_clearance_m
        if self.timing is not None:
            out["timing"] = self.timing.summary()
        return out

    def samples(self, count: int | None = None, path=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, q, xyz) of ``path`` (default the planned one) at ``count`` uniform s (default: the
        problem's ``samples``) [rad], [m]."""
        s = np.linspace(0.0, 1.0, self.problem.samples if count is None else whole_count("count", count))
        q = (path or self.path)(s)
        return s, q, kinematics(self.problem.robot).position_many(q)

    def summary(self) -> dict:
        """The dict written to summary.json, in strict JSON: a number that is not finite (a
        failed stage's: a NaN duration, an infinite miss) is None, and ``non_finite`` maps its key
        to what it was; the stage's status and message say why."""
        p, plan = self.problem, self.planned
        kin = kinematics(p.robot)
        ratio = plan.path_length_m / plan.straight_line_m if plan.straight_line_m > 0 else 1.0
        out = {
            "name": p.name,
            "description": p.description,
            "status": self.status,
            "message": self.message,
            "robot": p.robot.name,
            "robot_file": p.robot.notes.get("file"),  # as resolved from the problem file
            **({"urdf": p.robot.notes["urdf"]} if "urdf" in p.robot.notes else {}),  # base, tip links
            "joint_names": list(p.robot.names),
            "collision_radius_m": p.robot.collision_radius,  # of the capsules round each link
            "robot_geometry_sha256": p.robot.geometry_sha256,  # the arm a report may draw (report._robot)
            **p.input_sha256,  # problem_sha256, robot_sha256, limits_sha256: --resume compares them
            "geoplan_version": __version__,
            "dynamics_model": p.robot.dynamics_model,  # inertia tensors, uniform cylinders or None
            "metric": p.metric.name,
            "active": [j + 1 for j in p.active],
            "start": plan.start.tolist(),
            "goal": plan.goal.tolist(),
            "start_position_m": np.asarray(kin.position(plan.start)).ravel().tolist(),
            "goal_position_m": np.asarray(kin.position(plan.goal)).ravel().tolist(),
            "straight_line_m": plan.straight_line_m,
            "path_length_m": plan.path_length_m,
            "length_ratio": ratio,
            "sqrt_energy": plan.sqrt_energy,
            "max_limit_violation_rad": plan.max_limit_violation_rad,
            "solve_time_s": plan.solve_time_s,
            "iterations": plan.chosen.iterations,
            "solver_status": plan.chosen.status,
            "solver": plan.chosen.solver,
            "initial_guess": plan.chosen.guess,
            "starts_tried": len(plan.starts),
            "starts_converged": sum(start.success for start in plan.starts),
            "starts": [vars(start) for start in plan.starts],
            "collocation": {"intervals": plan.intervals, "degree": plan.degree,
                            "regularization": plan.regularization,
                            "final_regularization": plan.final_regularization,
                            "refine": p.refine, "tolerance": p.tolerance, "max_intervals": p.max_intervals,
                            "passages": p.passages},
        }
        if plan.mesh is not None:
            out["mesh"] = vars(plan.mesh).copy()
        out["passages"] = [passage.summary() for passage in plan.passages]
        for key, target in (("start_target_m", p.start_position), ("goal_target_m", p.goal_position)):
            if target is not None:
                out[key] = target.tolist()
        out.update(self.extras)
        replaced = {}
        out = _strict(out, "", replaced)
        if replaced:
            out["non_finite"] = replaced
        return out


def _strict(value, key: str, replaced: dict):
    """``value`` with every float that is not finite replaced by None, its key path (such as
    ``timing.duration_s``) and former value ('nan', 'inf', '-inf') recorded in ``replaced``."""
    if isinstance(value, dict):
        return {k: _strict(v, f"{key}.{k}" if key else str(k), replaced) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v, f"{key}[{i}]", replaced) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        replaced[key] = repr(float(value))
        return None
    return value
