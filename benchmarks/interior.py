"""The box interior point (geoplan/collocation/interior.py) against IPOPT on every shipped robot
and metric: random problems planned both ways, statuses, lengths and times compared.

    python benchmarks/interior.py [--count 15] [--seed 5]

For each shipped problem file without obstacles or Cartesian ends (those NLPs have constraint
rows, which only IPOPT solves), ``count`` problems with its settings and a random start and goal
(its active joints uniform within 90 % of their limits, the others as the file has them; no
comparisons, no retiming) are planned with the box interior point and with it switched off, in
turns. Writes the table to benchmarks/results.md.
"""

from __future__ import annotations

import argparse
import contextlib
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
from run import ipopt_only, write_section  # noqa: E402

FAMILIES = ("youbot_paper", "youbot_all_joints", "youbot_pose", "youbot_kinetic_energy", "planar3r", "ur5",
            "ur5_urdf", "panda")


def random_problems(name: str, count: int, seed: int) -> list:
    path = ROOT / "problems" / f"{name}.yaml"
    data, base = yaml.safe_load(path.read_text()), geoplan.load_problem(path)
    robot, rng = base.robot, np.random.default_rng(seed)
    inactive = [j for j in range(robot.dof) if j not in base.active]
    problems = []
    for _ in range(count):
        start, goal = (rng.uniform(robot.lower * 0.9, robot.upper * 0.9) for _ in range(2))
        start[inactive], goal[inactive] = base.start[inactive], base.goal[inactive]
        doc = {key: value for key, value in data.items() if key != "timing"}
        problems.append(geoplan.problem_from_dict(dict(doc, start=start.tolist(), goal=goal.tolist(), compare=[]),
                                                  file=str(path)))
    return problems


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=15)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for name in FAMILIES:
        problems = random_problems(name, args.count, args.seed)
        geoplan.plan(problems[0])  # compiled functions loaded
        times, plans = {"box": [], "ipopt": []}, {"box": [], "ipopt": []}
        for problem in problems:
            for key, switch in (("box", contextlib.nullcontext), ("ipopt", ipopt_only)):
                with switch():
                    clock = time.perf_counter()
                    plans[key].append(geoplan.plan(problem).summary())
                    times[key].append(time.perf_counter() - clock)
        pairs = list(zip(plans["box"], plans["ipopt"]))
        same = sum(a["status"] == b["status"] for a, b in pairs)
        solved = [(a, b) for a, b in pairs if a["status"] == b["status"] == "solved"]
        rel = np.array([(a["path_length_m"] - b["path_length_m"]) / b["path_length_m"] for a, b in solved])
        by_box = sum(a["solver"] == "interior_point" for a, _ in pairs)
        ratio = statistics.median(t / u for t, u in zip(times["box"], times["ipopt"]))
        rows.append(f"| {name} | {len(problems)} | {same} | {by_box} | {np.abs(rel).max():.1e} | "
                    f"{(rel < -1e-9).sum()}, {(rel > 1e-9).sum()} | "
                    f"{max(a['max_limit_violation_rad'] for a, _ in pairs):.1e} rad | "
                    f"{sum(times['box']):.2f} s, {sum(times['ipopt']):.2f} s; {ratio:.2f} |")
        print(rows[-1], flush=True)
    text = (f"## Box interior point against IPOPT ({args.count} random problems per shipped file, seed {args.seed}; "
            "`python benchmarks/interior.py`)\n\n"
            "Each problem planned twice, in turns: with the box interior point, and with it switched off (IPOPT "
            "solves). Lengths: the end-effector's, (box - IPOPT) / IPOPT.\n\n"
            "| problems like | planned | same status | chosen start solved by the box interior point | "
            "largest relative length difference | shorter, longer by over 1e-9 | largest limit violation (box) | "
            "plan() time in all: box, IPOPT; median ratio of a problem |\n|---|---|---|---|---|---|---|---|\n"
            + "\n".join(rows) + "\n")
    write_section(text)


if __name__ == "__main__":
    main()
