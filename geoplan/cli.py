"""The ``geoplan`` command: ``run`` problems, ``check`` them without solving.

Exit codes: 0 every problem solved; 2 invalid input (one line on stderr, nothing written);
3 a solver failed (its summary.json says how); 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

EXIT_OK, EXIT_INVALID, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130
PROBLEM_SUFFIXES = (".yaml", ".yml")


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return args.command(args)
    except KeyboardInterrupt:
        print("geoplan: interrupted; files already written are complete, none is partial",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # a bug: say so in one line unless debugging
        if os.environ.get("GEOPLAN_DEBUG"):
            raise
        print(f"geoplan: internal error: {error.__class__.__name__}: {error} "
              "(set GEOPLAN_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


_interrupted = []  # a signal came: CasADi may swallow the KeyboardInterrupt raised inside IPOPT


def _interrupt(signum, frame):
    """Ctrl-C and kill: stop cleanly (SIGTERM like Ctrl-C), even when a solver ate the exception."""
    _interrupted.append(signum)
    raise KeyboardInterrupt


def _stop_if_interrupted() -> None:
    if _interrupted:
        raise KeyboardInterrupt


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="geoplan", description="Plan shortest robot-arm paths as geodesics.")
    sub = parser.add_subparsers(required=True, metavar="COMMAND")
    run = sub.add_parser("run", help="solve problem files and write their results")
    run.add_argument("paths", nargs="+", metavar="PROBLEM",
                     help="problem files (.yaml), or folders of them")
    run.add_argument("--out", metavar="DIR",
                     help="for one problem file: its results folder (default results/<name>); "
                          "otherwise the folder that receives <name>/ for each (default results)")
    run.add_argument("--report", action="store_true",
                     help="also write each problem's report.md with figures, and the index")
    run.set_defaults(command=_run)
    rep = sub.add_parser("report", help="write reports from the results of earlier runs")
    rep.add_argument("results", nargs="?", default="results", metavar="RESULTS_DIR",
                     help="folder of <name>/summary.json folders (default results)")
    rep.set_defaults(command=_report)
    check = sub.add_parser("check", help="validate problem files without solving")
    check.add_argument("paths", nargs="+", metavar="PROBLEM")
    check.set_defaults(command=_check)
    return parser


def _problem_files(paths: list[str]) -> list[Path]:
    """The problem files named, folders expanded to their .yaml/.yml files (sorted)."""
    from .errors import ProblemError

    files = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix in PROBLEM_SUFFIXES and p.is_file())
            if not found:
                raise ProblemError("folder holds no problem files (*.yaml, *.yml)", file=text)
            files.extend(found)
        else:
            files.append(path)
    return files


def _load_all(paths: list[str]):
    """Every problem, validated before anything is solved; names must be distinct."""
    from .errors import ProblemError
    from .problem import load_problem

    problems = [load_problem(f) for f in _problem_files(paths)]
    seen = {}
    for problem in problems:
        if problem.name in seen:
            raise ProblemError(f"name '{problem.name}' is also used by {seen[problem.name]}; "
                               "each problem needs its own results folder",
                               file=problem.source, key="name")
        seen[problem.name] = problem.source
    return problems


def _load_or_say(paths: list[str]):
    """Every problem, or None after one line on stderr naming what is invalid."""
    from .errors import ProblemError

    try:
        return _load_all(paths)
    except ProblemError as error:
        print(f"geoplan: error: {error}", file=sys.stderr)
        return None


def _check(args) -> int:
    problems = _load_or_say(args.paths)
    if problems is None:
        return EXIT_INVALID
    for problem in problems:
        print(f"{problem.source}: ok ({problem.name})")
    return EXIT_OK


def _report(args) -> int:
    from .report import report

    results = Path(args.results)
    if not any(results.glob("*/summary.json")):
        print(f"geoplan: error: {results}: no results to report (no <name>/summary.json); "
              "run 'geoplan run' first", file=sys.stderr)
        return EXIT_INVALID
    pages = report(results)
    print(f"{len(pages)} reports, index {results / 'README.md'}")
    return EXIT_OK


def _run(args) -> int:
    from .outputs import write_results
    from .planner import plan

    problems = _load_or_say(args.paths)
    if problems is None:
        return EXIT_INVALID
    single = len(problems) == 1 and not Path(args.paths[0]).is_dir()
    failed = 0
    for problem in problems:
        if single and args.out:
            folder = Path(args.out)
        else:
            folder = Path(args.out or "results") / problem.name
        result = plan(problem)
        _stop_if_interrupted()  # never write a result whose solve was cut short
        write_results(result, folder)
        summary = result.summary()
        if result.solved:
            print(f"{problem.name}: solved, end-effector path {summary['path_length_m']:.6f} m "
                  f"(straight line {summary['straight_line_m']:.6f} m, ratio "
                  f"{summary['length_ratio']:.6f}), IPOPT {1e3 * summary['solve_time_s']:.1f} ms "
                  f"-> {folder}/")
        else:
            failed += 1
            print(f"geoplan: {problem.name}: failed: {result.message} -> {folder}/summary.json",
                  file=sys.stderr)
        shooting = summary.get("methods", {}).get("shooting", {})
        if shooting.get("status") == "failed":  # a comparison, not the plan: the exit code stays
            print(f"geoplan: {problem.name}: note: ODE shooting failed ({shooting['message']}); "
                  "the collocation result stands", file=sys.stderr)
        if args.report:
            from .report import problem_report
            problem_report(folder)
    if args.report and not (single and args.out):
        from .report import write_index
        print(f"reports: {write_index(Path(args.out or 'results'))}")
    if len(problems) > 1:
        print(f"{len(problems) - failed} solved, {failed} failed")
    return EXIT_FAILED if failed else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
