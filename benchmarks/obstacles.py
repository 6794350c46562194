"""Random obstacle problems: how many plans come out clear, and what they cost, into benchmarks/results.md.

    python benchmarks/obstacles.py   # about 2 minutes on 2 cores

60 paper-like youBot problems (seed 5): joints 2-3 uniform within 95 % of their ranges at start
and goal, joint 4 uniform and the same at both ends, joint 1 at 0 at both ends (active [1, 2, 3]
as in youbot_obstacle), tool lines of at least 0.1 m; one sphere of radius 1-3 cm centred 30-70 %
along the tool's straight line, moved off it by 1 cm (standard deviation, per axis), and
youbot_obstacle's floor and mesh; ends that overlap the sphere are drawn again. Planned one by
one in one process with compare [] and no timing.
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import geoplan  # noqa: E402
from geoplan.collocation import build_nlp  # noqa: E402
from geoplan.errors import ProblemError  # noqa: E402
from geoplan.kinematics import kinematics  # noqa: E402
from geoplan.planner import nlp_structure  # noqa: E402
from run import write_section  # noqa: E402

OBSTACLE = ROOT / "problems" / "youbot_obstacle.yaml"
COUNT = 60


def random_obstacle_problems(count: int, seed: int = 5) -> list:
    """The problems of the module docstring."""
    robot, rng = geoplan.YOUBOT, np.random.default_rng(seed)
    kin, template = kinematics(robot), yaml.safe_load(OBSTACLE.read_text())
    mid, half = (robot.lower + robot.upper) / 2, 0.95 * (robot.upper - robot.lower) / 2
    problems = []
    while len(problems) < count:
        start, goal = np.zeros(robot.dof), np.zeros(robot.dof)
        for j in (1, 2, 3):
            start[j], goal[j] = rng.uniform(mid[j] - half[j], mid[j] + half[j], 2)
        goal[3] = start[3]
        a, b = kin.position_many(np.array([start, goal]))
        if np.linalg.norm(b - a) < 0.1:
            continue
        center = a + rng.uniform(0.3, 0.7) * (b - a) + rng.normal(size=3) * 0.01
        doc = dict(template, name=f"obstacle_{len(problems):02d}", start=start.tolist(), goal=goal.tolist(),
                   compare=[], obstacles=[{"center": center.tolist(), "radius": float(rng.uniform(0.01, 0.03))}],
                   description=f"Random obstacle problem {len(problems)} (benchmarks/obstacles.py, seed {seed})")
        try:
            problems.append(geoplan.problem_from_dict(doc))
        except ProblemError:
            continue  # an end overlaps the sphere
    return problems


def checks_hold(result) -> bool:
    """Whether every clearance row of the plan's path at the NLP's checks holds (margin 0)."""
    p = result.problem
    nlp = build_nlp(*nlp_structure(p))
    return bool(nlp.clearances(p.start, p.goal, result.path, p.obstacles, 0.0).min() >= 0.0)


def main() -> None:
    problems = random_obstacle_problems(COUNT)
    geoplan.plan(problems[0])  # the compiled functions loaded
    times, iterations, results = [], 0, []
    for problem in problems:
        clock = time.perf_counter()
        result = geoplan.plan(problem)
        times.append(time.perf_counter() - clock)
        iterations += sum(start.iterations for start in result.planned.starts)
        results.append(result)
    solved = sum(r.solved for r in results)
    entered = [r for r in results if r.planned.clearance.min_clearance_m < 0]
    between = [r.problem.name for r in entered if checks_hold(r)]
    proven = sum(r.solved and r.planned.clearance.by_construction for r in results)
    rows = [
        ("problems", f"{COUNT}"),
        ("plan() solved (clear on the dense check)", f"{solved}"),
        ("clear by construction (the clearance bound >= 0)", f"{proven}"),
        ("failed: a link capsule enters the sphere (the dense check)", f"{len(entered)}"),
        ("of those, every clearance row at the checks holding (it enters between two checks)",
         f"{len(between)} ({', '.join(between) or 'none'})"),
        ("plan() time: total; median; slowest", f"{sum(times):.1f} s; {statistics.median(times):.2f} s; {max(times):.2f} s"),
        ("IPOPT iterations, all starts", f"{iterations}"),
    ]
    lines = [f"## Random obstacle problems ({platform.processor() or platform.machine()}, {platform.system()}; "
             "`python benchmarks/obstacles.py`)", "",
             "The problems: see the script's docstring. A failed plan says so (status failed, and the depth "
             "it enters by). In the three traced by hand, the arm jumps through the sphere between two "
             "neighbouring checks (joints at about 110 rad per unit s, the tool 20 to 60 times its median "
             "speed), which costs less energy than going round: a known limit of checks at points.", "",
             "| measure | value |", "|---|---|", *(f"| {name} | {value} |" for name, value in rows)]
    write_section("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
