"""plan() here against another git revision's, one call at a time in turn, into results.md.

    python benchmarks/against.py 3afc6fb               # the paper example, 200 calls each
    python benchmarks/against.py 3afc6fb --random 50   # 50 random problems (sweeps.py's), each
                                                       # call planning all of them, 10 calls
    python benchmarks/against.py HEAD --calls 100 --problem problems/ur5.yaml --no-write

This machine's speed drifts by up to 1.9 times within minutes (plan() of the paper example read
32 ms and 61 ms in the same hour), so medians taken minutes apart compare the machine, not the
code. Here two worker processes, one importing this tree's geoplan and one the revision's (a
temporary git worktree), each keep a warm process and time one plan() whenever asked; the calls
alternate, in a random order within each pair, so both see the same drift. Reported: each
side's median, and the median of the pairs' ratios (here / there). ``--problem`` may be a
folder: each timed call then plans every problem file in it, in turn.
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

WARM_PLANS = 20  # plan() calls (at least one per problem) before timing: libraries loaded, caches filled

# The worker: plan() of the problems once per line read; written back, its wall time [s] and the
# summaries' solve_time_s summed (IPOPT's, the collocation solve's), each side's own measure.
WORKER = """
import pathlib, sys, time
sys.path.insert(0, sys.argv[1])
import geoplan
assert geoplan.__file__.startswith(sys.argv[1]), geoplan.__file__  # not the installed one
given = pathlib.Path(sys.argv[2])
problems = [geoplan.load_problem(f) for f in (sorted(given.glob("*.yaml")) if given.is_dir() else [given])]
for _ in range(max(1, round(int(sys.argv[3]) / len(problems)))):
    for problem in problems:
        geoplan.plan(problem)
print("ready", flush=True)
for _ in sys.stdin:
    clock = time.perf_counter()
    results = [geoplan.plan(problem) for problem in problems]
    wall = time.perf_counter() - clock
    print(wall, sum(result.summary()["solve_time_s"] for result in results), flush=True)
"""


def worker(tree: Path, problem: Path) -> subprocess.Popen:
    # Libraries missing from the compile cache are built before the warm-up's calls return: no
    # call is timed while the background builder runs, interpreted functions in its stead.
    process = subprocess.Popen([sys.executable, "-c", WORKER, str(tree), str(problem), str(WARM_PLANS)],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tree,
                               env=dict(os.environ, GEOPLAN_COMPILE="wait"))
    if process.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker on {tree} did not start (see its error above)")
    return process


def timed(process: subprocess.Popen) -> tuple[float, float]:
    """(wall time of a call, its collocation solve time: IPOPT's or Newton's steps') [s]."""
    process.stdin.write("\n")
    process.stdin.flush()
    wall, solve = process.stdout.readline().split()
    return float(wall), float(solve)


def compare(revision: str, problem: Path, calls: int) -> dict:
    """{'here': [(wall, solve) s], 'there': [...]}: alternating calls of this tree and of ``revision``."""
    with tempfile.TemporaryDirectory(prefix="geoplan-against-") as folder:
        there_tree = Path(folder) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", "--quiet", str(there_tree), revision],
                       cwd=ROOT, check=True)
        try:
            sides = {"here": worker(ROOT, problem), "there": worker(there_tree, problem)}
            times = {"here": [], "there": []}
            order = random.Random(1)
            for _ in range(calls):
                for name in order.sample(list(sides), 2):
                    times[name].append(timed(sides[name]))
            for process in sides.values():
                process.stdin.close()
                process.wait()
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(there_tree)], cwd=ROOT, check=False)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("revision", help="a git revision (commit, tag, branch)")
    parser.add_argument("--problem", type=Path, default=ROOT / "problems" / "youbot_paper.yaml")
    parser.add_argument("--random", type=int, metavar="N",
                        help="instead of --problem: N random paper-like problems (sweeps.py's, seed 1)")
    parser.add_argument("--calls", type=int, help="timed calls on each side (default 200; 10 with --random)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave results.md")
    args = parser.parse_args()
    calls = args.calls or (10 if args.random else 200)
    commit = subprocess.run(["git", "rev-parse", "--short", args.revision], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.strip()
    here = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                            ":!benchmarks/results.md"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="geoplan-against-problems-") as folder:
        if args.random:
            from sweeps import random_files
            problem, name = random_files(Path(folder) / "problems", args.random), f"{args.random} random problems"
        else:
            problem = args.problem.resolve()
            name = problem.relative_to(ROOT) if problem.is_relative_to(ROOT) else problem
        times = compare(args.revision, problem, calls)
    unit, scale = ("s", 1) if args.random else ("ms", 1e3)
    label = f"here ({here}{' with changes' if dirty else ''})"
    rows = []
    for what, column in (("plan() call", 0), ("solve time of a call (summary solve_time_s: IPOPT, or Newton's steps from a4d9eca on)", 1)):
        ours, theirs = ([pair[column] for pair in times[side]] for side in ("here", "there"))
        ratios = [a / b for a, b in zip(ours, theirs)]
        quartiles = statistics.quantiles(ratios, n=4)
        rows += [f"| {what}: median {label}; at {commit} | {scale * statistics.median(ours):.4g} {unit}; "
                 f"{scale * statistics.median(theirs):.4g} {unit} |",
                 f"| {what}: the pairs' ratio here / {commit}, median; middle half | "
                 f"{statistics.median(ratios):.3f}; {quartiles[0]:.3f} to {quartiles[2]:.3f} |"]
    walls = [pair[0] for side in times.values() for pair in side]
    rows.append(f"| plan() calls of either side: fastest; slowest (the machine's drift) | "
                f"{scale * min(walls):.4g} {unit}; {scale * max(walls):.4g} {unit} |")
    text = (f"## Against {commit}: {name}, calls alternating ({platform.machine()}, {platform.system()}; "
            f"`python benchmarks/against.py {' '.join(sys.argv[1:])}`, {calls} alternating calls each)\n\n"
            "| measure | value |\n|---|---|\n" + "\n".join(rows) + "\n")
    print(text)
    if not args.no_write:
        from run import write_section
        write_section(text)


if __name__ == "__main__":
    main()
