"""geoplan benchmarks: medians of repeated runs, written to benchmarks/results.md.

    python benchmarks/run.py            # every figure (about 20 minutes on 2 cores)
    python benchmarks/run.py --quick    # fewer repeats and problems (about 10 minutes)

Targets are those of the performance issue; each row says whether the median meets it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import geoplan  # noqa: E402
from geoplan import collocation  # noqa: E402
from geoplan.path import joint_linear  # noqa: E402
from geoplan.planner import initial_guesses  # noqa: E402
from geoplan.timing import retime_for  # noqa: E402
from geoplan.shooting import solve_shooting  # noqa: E402

PAPER = ROOT / "problems" / "youbot_paper.yaml"
RESULTS = ROOT / "benchmarks" / "results.md"
# The processes measured here (and by sweeps.py, which imports this) cache geoplan's bytecode as
# a user's installation does: with PYTHONDONTWRITEBYTECODE set (as in some shells and CI) every
# run compiled geoplan's modules anew, 0.13 s of a warm `geoplan run` of the paper example.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        clock = time.perf_counter()
        fn()
        times.append(time.perf_counter() - clock)
    return statistics.median(times)


# This machine runs for seconds at a time at one of two speeds: a fixed pure-Python loop
# (reference_loop) took 1.05 to 1.13 ms in one and 1.7 to 2.0 ms in the other, and plan() of the
# paper example, timed in turn with it, 20.6 to 21.3 ms and 29 to 38 ms (same process and code).
FULL_SPEED = 1.25  # the loop within this factor of its fastest: the machine runs at full speed


def reference_loop() -> int:
    """A fixed piece of work whose time tells the machine's speed of the moment."""
    total = 0
    for i in range(20000):
        total += i * i
    return total


def full_speed_median(fn, calls: int) -> tuple[float, float, int]:
    """(median time of ``fn`` [s] over the calls made at full speed, its median over all
    ``calls``, how many were at full speed): each call follows a timing of reference_loop, and
    counts as at full speed where that loop took at most FULL_SPEED times its fastest time."""
    loops, times = [], []
    for _ in range(calls):
        clock = time.perf_counter()
        reference_loop()
        loops.append(time.perf_counter() - clock)
        clock = time.perf_counter()
        fn()
        times.append(time.perf_counter() - clock)
    fast = [t for t, loop in zip(times, loops) if loop <= FULL_SPEED * min(loops)]
    return statistics.median(fast), statistics.median(times), len(fast)


def paper(**changes):
    """The paper example with ``changes`` to its top-level keys; a key changed to None is left
    out (``timing=None``: no retiming; in a problem file ``timing:`` alone means the defaults)."""
    import yaml
    data = yaml.safe_load(PAPER.read_text())
    data.update(changes)
    data = {key: value for key, value in data.items() if value is not None}
    return geoplan.problem_from_dict(data, file=str(PAPER))


def first_build_ms() -> float:
    """Time [ms] to build the paper example's NLP and its solver in a fresh process (compiled
    code cached on disk, as after any first run)."""
    code = ("import time, geoplan; from geoplan import collocation;"
            f"p = geoplan.load_problem(r'{PAPER}'); clock = time.perf_counter();"
            "collocation.build_nlp(p.robot, p.metric, p.active, 50, p.degree).solver;"
            "print(1e3 * (time.perf_counter() - clock))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return float(out.stdout.strip())


def first_run_seconds(problem_file: Path) -> float:
    """Wall time [s] of `geoplan run` on a machine's first use: an empty compile cache, so every
    compiled function is generated and compiled by `cc` (see geoplan.compiled)."""
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="geoplan-cold-"))
    clock = time.perf_counter()
    subprocess.run([sys.executable, "-m", "geoplan.cli", "run", str(problem_file), "--out", str(folder / "out")],
                   capture_output=True, cwd=ROOT, check=True, env=dict(_user_environment(), GEOPLAN_CACHE=str(folder / "cache")))
    seconds = time.perf_counter() - clock
    shutil.rmtree(folder)
    return seconds


def _user_environment() -> dict:
    """The environment of a user's run: without main()'s GEOPLAN_COMPILE=wait."""
    return {name: value for name, value in os.environ.items() if name != "GEOPLAN_COMPILE"}


def random_ends(robot, count: int, seed: int):
    """(start, goal) pairs like the paper's: joints 1-3 uniform in 90 % of their ranges, joint 4
    at pi/2, joint 5 at 0."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        start = rng.uniform(robot.lower * 0.9, robot.upper * 0.9)
        goal = rng.uniform(robot.lower * 0.9, robot.upper * 0.9)
        start[3:], goal[3:] = (np.pi / 2, 0), (np.pi / 2, 0)
        yield start, goal


def batch_seconds(robot, count: int, changes: dict) -> tuple[float, float]:
    """(wall time, CPU time of all its processes) [s] of `geoplan run DIR --jobs 2` over
    ``count`` random paper-like problem files."""
    import resource
    import shutil
    import tempfile

    import yaml
    template = yaml.safe_load(PAPER.read_text())
    folder = Path(tempfile.mkdtemp(prefix="geoplan-batch-"))
    (folder / "problems").mkdir()
    for i, (start, goal) in enumerate(random_ends(robot, count, seed=1)):
        doc = dict(template, name=f"random_{i:04d}", start=start.tolist(), goal=goal.tolist(), **changes)
        doc = {key: value for key, value in doc.items() if value is not None}
        (folder / "problems" / f"random_{i:04d}.yaml").write_text(yaml.safe_dump(doc))
    def cpu() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    clock, cpu_before = time.perf_counter(), cpu()
    subprocess.run([sys.executable, "-m", "geoplan.cli", "run", str(folder / "problems"), "--out",
                    str(folder / "out"), "--jobs", "2"], capture_output=True, cwd=ROOT)
    seconds, cpu_seconds = time.perf_counter() - clock, cpu() - cpu_before
    shutil.rmtree(folder)
    return seconds, cpu_seconds


def stage_times(robot, count: int) -> dict:
    """Mean wall time [s] per problem of each stage of planning ``count`` random paper-like
    problems with the paper's settings in this process, their files written as `geoplan run`
    writes them: where a sweep's time goes. The stages are timed by wrapping their functions."""
    import tempfile

    import yaml
    from geoplan import outputs, planner, shooting, timing

    template = yaml.safe_load(PAPER.read_text())
    problems = [geoplan.problem_from_dict(dict(template, name=f"random_{i:04d}", start=s.tolist(),
                                               goal=g.tolist()), file=str(PAPER))
                for i, (s, g) in enumerate(random_ends(robot, count, seed=2))]
    coarse, fine = "coarse solves", "fine solves (the box interior point, or Newton's steps)"
    spent = dict.fromkeys((coarse, fine, "shooting", "retiming",
                           "writing the files", "total"), 0.0)

    inside = []  # a timed call running: calls within it (solve_many's one-by-one solves) are its own

    def timed(function, stage_of):
        def wrapper(*args, **kwargs):
            if inside:
                return function(*args, **kwargs)
            clock = time.perf_counter()
            inside.append(True)
            try:
                return function(*args, **kwargs)
            finally:
                inside.pop()
                spent[stage_of(*args)] += time.perf_counter() - clock
        return wrapper

    nlp_class = collocation.CollocationNLP
    saved = (nlp_class.solve, nlp_class.solve_many, shooting.solve_shooting, timing.retime_for)
    nlp_class.solve = timed(saved[0], lambda nlp, *_: coarse if nlp.intervals == planner.COARSE_INTERVALS else fine)
    nlp_class.solve_many = timed(saved[1], lambda *_: coarse)
    shooting.solve_shooting = timed(saved[2], lambda *_: "shooting")
    timing.retime_for = timed(saved[3], lambda *_: "retiming")
    write = timed(outputs.write_results, lambda *_: "writing the files")
    try:
        geoplan.plan(problems[0])  # builds and loads the compiled functions
        spent.update(dict.fromkeys(spent, 0.0))
        with tempfile.TemporaryDirectory() as folder:
            for problem in problems:
                clock = time.perf_counter()
                write(geoplan.plan(problem), Path(folder) / problem.name)
                spent["total"] += time.perf_counter() - clock
    finally:
        nlp_class.solve, nlp_class.solve_many, shooting.solve_shooting, timing.retime_for = saved
    spent["everything else"] = spent["total"] - sum(v for k, v in spent.items() if k != "total")
    return {stage: seconds / count for stage, seconds in spent.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    # The rows measure compiled code: a function not yet in the compile cache is compiled before
    # it is timed, not run interpreted while the background builder compiles it (on a new
    # machine's cache the shooting row timed the interpreted integrator). The first-run rows set
    # their own empty cache and the default behaviour.
    os.environ["GEOPLAN_COMPILE"] = "wait"
    repeats = 5 if args.quick else 20
    rows = []

    def row(name, value, unit, target=None):
        ok = "" if target is None else ("yes" if value <= target else "no")
        rows.append((name, f"{value:.4g} {unit}", "" if target is None else f"<= {target:g} {unit}", ok))
        print(rows[-1], flush=True)

    paper_rows(row, repeats)
    scaling_rows(row, repeats)
    random_rows(row, args.quick)
    sweep_rows(row, args.quick)
    startup_rows(row)
    write_table(rows, repeats)


@contextlib.contextmanager
def ipopt_only():
    """The NLPs solve by IPOPT (or Newton's steps), the box interior point switched off."""
    saved = collocation.CollocationNLP._interior_point
    collocation.CollocationNLP._interior_point = lambda *args: None
    try:
        yield
    finally:
        collocation.CollocationNLP._interior_point = saved


def paper_rows(row, repeats: int) -> None:
    """Building and solving the paper example, its plan, retiming and shooting."""
    problem = paper()
    robot, metric, active = problem.robot, problem.metric, problem.active
    row("build the NLP and its IPOPT solver, first time in a process (50 intervals; median of 5 processes)",
        statistics.median(first_build_ms() for _ in range(5)), "ms", 100)
    nlp = collocation.build_nlp(robot, metric, active, 50, problem.degree)
    guess = nlp.resample(joint_linear(problem.start, problem.goal))
    result = geoplan.plan(problem)
    line = initial_guesses(problem, nlp)["straight_line_ik"]  # the planner's first start, as it runs it
    solves = [nlp.solve(problem.start, problem.goal, line, problem.regularization, exact_guess=True)
              for _ in range(repeats)]
    row(f"collocation solve, paper example, 50 intervals (IK guess; solved by {solves[0].solver}: "
        "projected Newton steps where they converge, else the box interior point, else IPOPT)",
        1e3 * statistics.median(s.solve_time_s for s in solves), "ms", 5)
    cold = [nlp.solve(problem.start, problem.goal, guess, problem.regularization) for _ in range(repeats)]
    row(f"collocation solve, paper example, 50 intervals (joint-linear guess; solved by {cold[0].solver})",
        1e3 * statistics.median(s.solve_time_s for s in cold), "ms")
    with ipopt_only():
        cold = [nlp.solve(problem.start, problem.goal, guess, problem.regularization) for _ in range(repeats)]
    row(f"the same by {cold[0].solver} (the box interior point switched off)",
        1e3 * statistics.median(s.solve_time_s for s in cold), "ms")
    row("geoplan.plan() complete (collocation, shooting, retiming with torques)",
        1e3 * median_time(lambda: geoplan.plan(problem), repeats), "ms", 30)
    row("TOPP-RA retiming, paper example (torques on)",
        1e3 * median_time(lambda: retime_for(problem, result.path), repeats), "ms", 10)
    row("shooting BVP, paper example",
        1e3 * median_time(lambda: solve_shooting(robot, metric, active, problem.start, problem.goal,
                                                 guess=result.path(0.0, 1)[0, :3]), repeats), "ms", 20)


def scaling_rows(row, repeats: int) -> None:
    """The solve's time against the mesh, and the obstacle example."""
    problem = paper()
    robot, metric, active = problem.robot, problem.metric, problem.active
    for n in (25, 50, 100, 200, 400, 800):
        p = paper(collocation={"intervals": n}, compare=[])
        clock = time.perf_counter()
        mesh = collocation.build_nlp(robot, metric, active, n, p.degree)
        build = time.perf_counter() - clock
        start_path = mesh.resample(geoplan.plan(p).path)
        solves = [mesh.solve(p.start, p.goal, start_path, p.regularization) for _ in range(max(3, repeats // 4))]
        row(f"collocation solve, {n} intervals (solved by {solves[0].solver}; build {build:.2f} s)",
            1e3 * statistics.median(s.solve_time_s for s in solves), "ms", 100 if n == 800 else None)

    obstacle = geoplan.load_problem(ROOT / "problems" / "youbot_obstacle.yaml")
    row("geoplan.plan() of youbot_obstacle (1 sphere, floor; 2 starts; median of 3)",
        median_time(lambda: geoplan.plan(obstacle), 3), "s")


def random_rows(row, quick: bool) -> None:
    """Collocation and the paper's shooting on random problems."""
    robot = geoplan.YOUBOT
    problem = paper()
    metric, active = problem.metric, problem.active
    count = 20 if quick else 200
    ok_c, ok_s, t_c, t_s = 0, 0, [], []
    for start, goal in random_ends(robot, count, seed=0):
        p = paper(start=start.tolist(), goal=goal.tolist(), compare=[], multistart=False)
        clock = time.perf_counter()
        planned = geoplan.plan(p)
        t_c.append(time.perf_counter() - clock)
        ok_c += planned.solved
        shot = solve_shooting(robot, metric, active, p.start, p.goal)
        t_s.append(shot.solve_time_s)
        ok_s += shot.solved
    row(f"collocation on {count} random problems: solved", 100 * ok_c / count, "%")
    row(f"collocation on {count} random problems: median plan time", 1e3 * statistics.median(t_c), "ms")
    row(f"shooting (joint-linear guess) on {count} random problems: solved", 100 * ok_s / count, "%")
    row(f"shooting on {count} random problems: median time", 1e3 * statistics.median(t_s), "ms")


def sweep_rows(row, quick: bool) -> None:
    """`geoplan run DIR` over random problem files, and where a problem's time goes."""
    robot = geoplan.YOUBOT
    # A sweep takes 15-60 s and this shared machine's speed drifts by 10-50 % within minutes, so
    # the settings take turns (each sees the same stretches) and each is timed a few times.
    batch, sweeps = (100, 1) if quick else (1000, 3)
    settings = (("the paper's settings: shooting, torque retiming", {}),
                ("the paper's settings with multistart false", {"multistart": False}),
                ("a problem file's defaults: multistart, shooting and joint-linear comparisons, "
                 "no timing", {"timing": None}),
                ("planning only: compare [], no timing, multistart false",
                 {"compare": [], "timing": None, "multistart": False}))
    timings = {label: [] for label, _ in settings}
    for _ in range(sweeps):
        for label, changes in settings:
            timings[label].append(batch_seconds(robot, batch, changes))
    for label, _ in settings:
        walls, cpus = zip(*timings[label])
        row(f"geoplan run DIR, {batch} random problems, --jobs 2 ({label}; median of {sweeps}; "
            f"runs {', '.join(f'{w:.1f}' for w in walls)} s; CPU {statistics.median(cpus):.1f} s)",
            statistics.median(walls), "s", 30 if batch == 1000 else None)

    # Where the time of a paper's-settings problem goes (1000 of them in 30 s on 2 cores leave
    # 60 ms of CPU each).
    stages = 20 if quick else 200
    for stage, seconds in stage_times(robot, stages).items():
        row(f"paper's settings, {stage}: mean per problem of {stages} random problems in one process",
            1e3 * seconds, "ms")


def startup_rows(row) -> None:
    """First runs on an empty compile cache, start-up time and peak memory."""
    for name in ("youbot_paper", "youbot_pose"):
        row(f"first geoplan run of problems/{name}.yaml on a machine (empty compile cache; one run)",
            first_run_seconds(ROOT / "problems" / f"{name}.yaml"), "s")

    for label, code in (("import geoplan", "import geoplan"),
                        ("import geoplan and load_problem(problems/youbot_paper.yaml)",
                         f"import geoplan; geoplan.load_problem(r'{PAPER}')")):
        times = []
        for _ in range(10):
            clock = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], capture_output=True, check=True, cwd=ROOT)
            times.append(time.perf_counter() - clock)
        row(f"{label}, a fresh process (median of 10)", statistics.median(times), "s")
    help_times = []
    for _ in range(5):
        clock = time.perf_counter()
        subprocess.run([sys.executable, "-m", "geoplan.cli", "--help"], capture_output=True, check=True)
        help_times.append(time.perf_counter() - clock)
    row("geoplan --help", statistics.median(help_times), "s", 0.5)
    run = subprocess.run([sys.executable, "-c", (
        "import resource, subprocess, sys;"
        f"subprocess.run([sys.executable, '-m', 'geoplan.cli', 'run', r'{PAPER}', '--out', '/tmp/geoplan-bench'], check=True, capture_output=True);"
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")], capture_output=True, text=True)
    row("peak memory of geoplan run problems/youbot_paper.yaml", int(run.stdout.strip()) / 1024, "MB", 300)


def write_table(rows: list, repeats: int) -> None:
    """results.md: the machine, the table, and the other sections kept."""
    from importlib.metadata import version

    from geoplan.compiled import _compiler
    packages = ", ".join(f"{name} {version(name)}" for name in ("numpy", "casadi", "toppra", "pyyaml"))
    compiler = _compiler()
    compiler = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.splitlines()[0] \
        if compiler else "none (interpreted)"
    lines = ["# geoplan benchmarks", "",
             f"Machine: {platform.processor() or platform.machine()}, {platform.system()}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()}; {packages}; compiler: "
             f"{compiler}. Medians of {repeats} runs unless said. Regenerate: `python benchmarks/run.py`.", "",
             "| measure | median | target | met |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    sections = RESULTS.read_text().split("\n## ")[1:] if RESULTS.exists() else []
    RESULTS.write_text("\n\n## ".join(["\n".join(lines)] + [s.rstrip() for s in sections]) + "\n")


def write_section(text: str) -> None:
    """Put ``text`` (a section that starts '## <title> (') into results.md, replacing the section
    of that title; the main table written by main() stays."""
    title = text.split("(")[0]
    parts = RESULTS.read_text().rstrip().split("\n\n## ")
    parts = [p for p in parts if not ("## " + p).startswith(title)] + [text[3:]]
    RESULTS.write_text("\n\n## ".join(parts) + "\n")


if __name__ == "__main__":
    main()
