"""What mesh refinement costs and gains: medians into benchmarks/results.md.

    python benchmarks/refinement.py   # about 3 minutes on 2 cores

The paper example's plan() with refinement on and off, the error estimate alone, and 200 random
paper-like problems (joints 1-3 uniform within 90 % of their ranges, seed 0: benchmarks/run.py's
random problems; multistart false, compare [], no timing) planned in one process with
refinement on and off: total time, and how many refine and meet the tolerance.
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import geoplan  # noqa: E402
from geoplan.collocation import build_nlp  # noqa: E402
from geoplan.planner import nlp_structure  # noqa: E402
from geoplan.refinement import interval_errors  # noqa: E402
from run import median_time, paper, random_ends, write_section  # noqa: E402

REPEATS = 20


def main() -> None:
    rows = []
    problem = paper()
    cases = {}
    for label, changes in (("complete (shooting, torque retiming)", {}),
                           ("with compare [] and no timing", {"compare": [], "timing": None})):
        for refine in (True, False):
            p = paper(collocation={"intervals": 50, "refine": refine}, **changes)
            geoplan.plan(p)  # every case warm before any is timed: the first timed ran slower
            cases[f"plan() of the paper example, {label}, refine {str(refine).lower()}"] = p
    for label, p in cases.items():
        rows.append((label, f"{1e3 * median_time(lambda: geoplan.plan(p), REPEATS):.1f} ms"))
    fixed = replace(problem, refine=False)
    result = geoplan.plan(fixed)
    nlp = build_nlp(*nlp_structure(fixed))
    estimate = median_time(lambda: interval_errors(nlp, result.path, fixed.start, fixed.goal, 1e-10), REPEATS)
    rows.append(("the error estimate of the paper example's 50-interval path", f"{1e3 * estimate:.1f} ms"))
    axis = geoplan.load_problem(ROOT / "problems" / "youbot_through_axis.yaml")
    geoplan.plan(axis)
    rows.append(("plan_path() of youbot_through_axis (the line's halves and the turn in place)",
                 f"{1e3 * median_time(lambda: geoplan.plan_path(axis), REPEATS):.1f} ms"))
    rows.append(("plan() of youbot_through_axis (with shooting, and torque retiming rest to rest)",
                 f"{1e3 * median_time(lambda: geoplan.plan(axis), REPEATS):.1f} ms"))

    totals, lengths = {}, {}
    for refine, passages in ((True, False), (False, False), (True, True)):
        times, refined, met, lengths[passages, refine], through = [], 0, 0, [], 0
        for start, goal in random_ends(geoplan.YOUBOT, 200, seed=0):
            p = paper(start=start.tolist(), goal=goal.tolist(), compare=[], timing=None, multistart=False,
                      collocation={"intervals": 50, "refine": refine, "passages": passages})
            clock = time.perf_counter()
            planned = geoplan.plan(p).planned
            times.append(time.perf_counter() - clock)
            refined += planned.mesh.refinements > 0
            met += bool(planned.mesh.tolerance_met)
            through += bool(planned.passages)
            lengths[passages, refine].append(planned.path_length_m)
        totals[passages, refine] = sum(times)
        label = "collocation.passages true" if passages else f"refine {str(refine).lower()}"
        rows.append((f"200 random problems, {label}: total; median; refined; estimate within 1e-9"
                     + ("; turning in place on the axis" if passages else ""),
                     f"{sum(times):.2f} s; {1e3 * statistics.median(times):.1f} ms; {refined}; {met}"
                     + (f"; {through}" if passages else "")))
    rows.append(("200 random problems: refine true over refine false",
                 f"{totals[False, True] / totals[False, False]:.2f} x"))
    gain = 1 - np.array(lengths[True, True]) / np.array(lengths[False, True])
    shorter = gain[gain > 0]
    rows.append(("200 random problems: collocation.passages true over false (time); paths shorter; by (min, median, max)",
                 f"{totals[True, True] / totals[False, True]:.2f} x; {len(shorter)}; "
                 + ", ".join(f"{x:.1e}" for x in np.percentile(shorter, [0, 50, 100]))
                 if len(shorter) else "none"))
    lines = [f"## Mesh refinement ({platform.machine()}, {platform.system()}, medians of {REPEATS} "
             "unless said; `python benchmarks/refinement.py`)", "",
             "| measure | value |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]
    write_section("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
