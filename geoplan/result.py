"""The outcome of :func:`geoplan.plan`: the planned path, its measures and the solver's account."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kinematics import kinematics
from .problem import Problem


@dataclass(frozen=True)
class Start:
    """One solve of the collocation NLP from one initial guess (``iterations`` and ``status`` on
    the problem's mesh; ``solve_time_s`` includes the coarse mesh's)."""

    guess: str              # "straight_line_ik", "joint_linear" or "via_q<j><+|->"
    success: bool
    status: str             # IPOPT's return status
    iterations: int
    solve_time_s: float     # [s]
    objective: float        # discrete energy
    path_length_m: float    # end-effector length of this start's solution [m]
    # IPOPT iterations on the coarse mesh first (0: solved directly); the cold starts are solved
    # there together, so they share the count, and each has an equal share of its time
    coarse_iterations: int = 0
    same_as: str | None = None   # its coarse solution was this earlier start's: that solution


@dataclass(frozen=True)
class Result:
    """A planned path (always present: on failure, the solver's last iterate) and its measures."""

    problem: Problem
    status: str                       # "solved" or "failed"
    message: str
    path: object                      # callable path(s, order) of the full configuration [rad]
    chosen: Start                     # the start whose solution is ``path``
    starts: tuple[Start, ...]
    straight_line_m: float            # |p(goal) - p(start)| [m]
    path_length_m: float              # end-effector length of ``path`` [m]
    sqrt_energy: float                # sqrt(int q'^T G q' ds), = length at constant speed
    max_limit_violation_rad: float    # on a dense resample [rad]
    extras: dict = field(default_factory=dict)  # blocks added by later stages (methods, timing)
    alternatives: dict = field(default_factory=dict)  # other methods' paths: shooting, joint_linear
    trajectory: object = None         # timing.Trajectory when the problem asks for retiming

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    def samples(self, count: int | None = None, path=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, q, xyz) of ``path`` (default the planned one) at ``count`` uniform s (default: the
        problem's ``samples``) [rad], [m]."""
        s = np.linspace(0.0, 1.0, count or self.problem.samples)
        q = (path or self.path)(s)
        return s, q, kinematics(self.problem.robot).position_many(q)

    def summary(self) -> dict:
        """The dict written to summary.json (plain JSON types)."""
        p = self.problem
        kin = kinematics(p.robot)
        total_time = sum(start.solve_time_s for start in self.starts)
        ratio = self.path_length_m / self.straight_line_m if self.straight_line_m > 0 else 1.0
        out = {
            "name": p.name,
            "status": self.status,
            "message": self.message,
            "robot": p.robot.name,
            "robot_file": p.robot.notes.get("file"),  # as resolved from the problem file
            "metric": p.metric.name,
            "active": [j + 1 for j in p.active],
            "start": p.start.tolist(),
            "goal": p.goal.tolist(),
            "start_position_m": np.asarray(kin.position(p.start)).ravel().tolist(),
            "goal_position_m": np.asarray(kin.position(p.goal)).ravel().tolist(),
            "straight_line_m": self.straight_line_m,
            "path_length_m": self.path_length_m,
            "length_ratio": ratio,
            "sqrt_energy": self.sqrt_energy,
            "max_limit_violation_rad": self.max_limit_violation_rad,
            "solve_time_s": total_time,
            "iterations": self.chosen.iterations,
            "solver_status": self.chosen.status,
            "initial_guess": self.chosen.guess,
            "starts_tried": len(self.starts),
            "starts_converged": sum(start.success for start in self.starts),
            "starts": [vars(start) for start in self.starts],
            "collocation": {"intervals": p.intervals, "degree": p.degree,
                            "regularization": p.regularization,
                            "final_regularization": p.solved_regularization},
        }
        for key, target in (("start_target_m", p.start_position), ("goal_target_m", p.goal_position)):
            if target is not None:
                out[key] = target.tolist()
        out.update(self.extras)
        return out
