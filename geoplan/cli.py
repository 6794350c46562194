"""The ``geoplan`` command: ``run`` problems, ``check`` them without solving, ``report`` and ``table`` results.

Exit codes: 0 every problem solved; 2 invalid input (one line on stderr per invalid file,
nothing written), results that cannot be written, or `report` of one result whose files are
damaged; 3 a solver failed (its summary.json says
how); 130 interrupted.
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
    from .batch import install_interrupt_handlers, interrupted
    from .errors import OutputError

    previous = install_interrupt_handlers()
    try:
        return args.command(args)
    except KeyboardInterrupt:
        return _say_interrupted()
    except OutputError as error:
        print(f"geoplan: error: {error}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as error:
        if error.filename is None or os.environ.get("GEOPLAN_DEBUG"):
            return _say_internal_error(error)
        # a file the command reads or writes (a table or report in a read-only folder)
        print(f"geoplan: error: {error.filename}: {error.strerror or error}", file=sys.stderr)
        return EXIT_INVALID
    except Exception as error:  # a bug: say so in one line unless debugging
        if interrupted():
            return _say_interrupted()
        return _say_internal_error(error)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _say_internal_error(error: Exception) -> int:
    """A bug: one line, or with GEOPLAN_DEBUG the traceback (raised again)."""
    if os.environ.get("GEOPLAN_DEBUG"):
        raise error
    print(f"geoplan: internal error: {error.__class__.__name__}: {error} "
          "(set GEOPLAN_DEBUG=1 for the traceback)", file=sys.stderr)
    return 1


def _say_interrupted() -> int:
    print("geoplan: interrupted; files already written are complete, none is partial", file=sys.stderr)
    return EXIT_INTERRUPTED


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="geoplan", description="Plan shortest robot-arm paths as geodesics.")
    parser.add_argument("--version", action="version", version=f"geoplan {__version__}")
    sub = parser.add_subparsers(required=True, metavar="COMMAND")
    run = sub.add_parser("run", help="solve problem files and write their results")
    run.add_argument("paths", nargs="+", metavar="PROBLEM",
                     help="problem files (.yaml), or folders of them")
    run.add_argument("--out", metavar="DIR",
                     help="for one problem file: its results folder (default results/<name>); "
                          "otherwise the folder that receives <name>/ for each (default results)")
    run.add_argument("--report", action="store_true",
                     help="also write each problem's report.md with figures, and the index")
    run.add_argument("--jobs", type=_positive_int, default=_cores(), metavar="N",
                     help=f"worker processes for several problems, or for one problem's starts "
                          f"(default: all {_cores()} cores)")
    run.add_argument("--resume", action="store_true",
                     help="skip every problem whose results are complete and come from the same "
                          "problem file (and robot file) content and geoplan version")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="solve on a dask.distributed cluster: a scheduler's address "
                          "(tcp://host:port), or 'local' for a local cluster of --jobs workers "
                          "(needs geoplan[cluster]); workers write the results, so they must see "
                          "the output folder")
    run.set_defaults(command=_run)
    table = sub.add_parser("table", help="rebuild RESULTS_DIR/summary.csv from the summaries")
    table.add_argument("results", nargs="?", default="results", metavar="RESULTS_DIR")
    table.set_defaults(command=_table)
    rep = sub.add_parser("report", help="write reports from the results of earlier runs")
    rep.add_argument("results", nargs="?", default="results", metavar="RESULTS_DIR",
                     help="folder of <name>/summary.json folders (default results), or one "
                          "problem's results folder")
    rep.set_defaults(command=_report)
    check = sub.add_parser("check", help="validate problem files without solving")
    check.add_argument("paths", nargs="+", metavar="PROBLEM")
    check.set_defaults(command=_check)
    return parser


def _cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number of at least 1")
    return value


def _problem_files(paths: list[str]) -> tuple[list[Path], list]:
    """(the problem files named, folders expanded to their .yaml/.yml files (sorted), each file
    once however often it is named; a ProblemError for each folder that holds none)."""
    from .errors import ProblemError

    files, errors = [], []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix in PROBLEM_SUFFIXES and p.is_file())
            if not found:
                errors.append(ProblemError("folder holds no problem files (*.yaml, *.yml)", file=text))
            files.extend(found)
        else:
            files.append(path)
    named = {}
    for file in files:
        named.setdefault(file.resolve(), file)
    return list(named.values()), errors


def _load_all(paths: list[str]) -> tuple[list, list, list[str]]:
    """(every valid problem, a ProblemError for every invalid file or folder, a note for every
    file skipped): all are validated before anything is solved, so a sweep's broken files are
    named at once. Names must be distinct. A file that is no problem but that a problem reads (a
    robot file or MoveIt limits file next to the problem files) is skipped, with a note."""
    from .errors import ProblemError
    from .problem import load_problem

    files, errors = _problem_files(paths)
    problems, seen, failed = [], {}, []  # failed: (the file that is no problem, or None; why), in order
    for file in files:
        try:
            problem = load_problem(file)
        except ProblemError as error:
            failed.append((file.resolve(), error))
            continue
        if problem.name in seen:
            failed.append((None, ProblemError(f"name '{problem.name}' is also used by {seen[problem.name]}; "
                                              "each problem needs its own results folder",
                                              file=problem.source, key="name")))
            continue
        seen[problem.name] = problem.source
        problems.append(problem)
    read = {Path(path).resolve(): (problem.source, key)
            for problem in problems for key, path in problem.files_read}
    skipped = [f"{error.file}: not a problem file ({read[file][0]} reads it as {read[file][1]}); skipped"
               for file, error in failed if file in read]
    return problems, errors + [error for file, error in failed if file not in read], skipped


def _load_or_say(paths: list[str]):
    """Every problem, or None after one line on stderr for each file that is invalid (and a note
    for each file skipped)."""
    problems, errors, skipped = _load_all(paths)
    for line in skipped:
        print(f"geoplan: note: {line}", file=sys.stderr)
    for error in errors:
        print(f"geoplan: error: {error}", file=sys.stderr)
    return None if errors else problems


def _check(args) -> int:
    problems = _load_or_say(args.paths)
    if problems is None:
        return EXIT_INVALID
    for problem in problems:
        print(f"{problem.source}: ok ({problem.name})")
    return EXIT_OK


def _report(args) -> int:
    from .errors import ResultsError
    from .outputs import complete_summary
    from .report import problem_report, report

    results = Path(args.results)
    if (results / "summary.json").is_file():  # one problem's results (geoplan run FILE --out DIR)
        summary, why = complete_summary(results)
        if summary is None:
            print(f"geoplan: error: {results / 'summary.json'}: {why}; run 'geoplan run' again",
                  file=sys.stderr)
            return EXIT_INVALID
        try:
            page = problem_report(results)
        except ResultsError as error:  # a damaged CSV file
            print(f"geoplan: error: {error}; run 'geoplan run' again", file=sys.stderr)
            return EXIT_INVALID
        print(f"report {page}")
        return EXIT_OK
    if not any(results.glob("*/summary.json")):
        print(f"geoplan: error: {results}: no results to report (no <name>/summary.json); "
              "run 'geoplan run' first", file=sys.stderr)
        return EXIT_INVALID
    pages, left_out = report(results)
    _say_left_out(left_out, "the reports")
    print(f"{len(pages)} reports, index {results / 'README.md'}")
    return EXIT_OK


def _say_left_out(lines: list[str], where: str) -> None:
    """A note on stderr for each result left out of ``where``, with why."""
    for line in lines:
        print(f"geoplan: note: {line}; left out of {where}", file=sys.stderr)


def _run(args) -> int:
    from .batch import solve_all
    from .progress import Progress

    problems = _load_or_say(args.paths)
    if problems is None:
        return EXIT_INVALID
    single = len(problems) == 1 and not Path(args.paths[0]).is_dir()
    tasks = [(problem, Path(args.out) if single and args.out
              else Path(args.out or "results") / problem.name, args.report) for problem in problems]
    unwritable = {why for _, folder, _ in tasks if (why := _unwritable(folder))}
    for why in sorted(unwritable):
        print(f"geoplan: error: {why}", file=sys.stderr)
    if unwritable:
        return EXIT_INVALID
    failed = 0
    if args.resume:
        tasks, failed = _resume(tasks, args.report)
    if args.scheduler is not None:
        from .cluster import solve_on_cluster, ClusterError

        try:
            outcomes, where = solve_on_cluster(tasks, args.scheduler, args.jobs)
        except ClusterError as error:
            print(f"geoplan: error: --scheduler {args.scheduler or repr('')}: {error}", file=sys.stderr)
            return EXIT_INVALID
        print(f"dask: {where}", flush=True)
    else:
        outcomes = solve_all(tasks, args.jobs)
    with Progress(len(tasks) if len(problems) > 1 else 0) as progress:
        for outcome in outcomes:
            failed += not outcome.solved
            progress.advance(outcome.stdout, outcome.stderr, failed)
    if not (single and args.out):
        from .table import write_table

        out = Path(args.out or "results")
        _, _, left_out = write_table(out)
        _say_left_out(left_out, "summary.csv")
        if args.report:
            from .report import write_index
            print(f"reports: {write_index(out)}")
    if len(problems) > 1:
        print(f"{len(problems) - failed} solved, {failed} failed")
    return EXIT_FAILED if failed else EXIT_OK


def _unwritable(folder: Path) -> str | None:
    """Why results cannot be written into ``folder`` (one line), or None: a file where a folder
    must be, or a folder this process may not write in."""
    there = folder
    while not there.exists() and there != there.parent:
        there = there.parent
    if not there.is_dir():
        return f"{folder}: cannot write the results there ({there} is a file, not a folder)"
    if not os.access(there, os.W_OK | os.X_OK):
        return f"{folder}: cannot write the results there ({there} is not writable)"
    return None


def _resume(tasks: list[tuple], report: bool) -> tuple[list[tuple], int]:
    """(the tasks whose results are not current, how many of the skipped ones failed); says how
    many it skipped."""
    from .outputs import current_summary

    todo, failed = [], 0
    for task in tasks:
        problem, folder, _ = task
        if (summary := current_summary(folder, problem, report)) is not None:
            failed += summary["status"] != "solved"
        else:
            todo.append(task)
    print(f"resume: skipped {len(tasks) - len(todo)} of {len(tasks)} problems (complete results of the "
          "same problem file, robot and limits files, and geoplan version)")
    return todo, failed


def _table(args) -> int:
    from .table import write_table

    results = Path(args.results)
    if not any(results.glob("*/summary.json")):
        one = ("; it holds one problem's results, and a table is of a folder of them, as "
               "'geoplan run DIR' writes") if (results / "summary.json").is_file() else ""
        print(f"geoplan: error: {results}: no results to tabulate (no <name>/summary.json){one}",
              file=sys.stderr)
        return EXIT_INVALID
    path, rows, left_out = write_table(results)
    _say_left_out(left_out, "the table")
    print(f"{path}: {rows} row{'' if rows == 1 else 's'}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
