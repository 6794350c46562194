"""Solving many problems: one at a time or in a pool of worker processes, with clean interrupts.

Each problem is planned, its files written (with interrupts held off while they are written, so
a folder is never left with a new path.csv beside an old summary.json) and, if asked, its report
drawn. Ctrl-C or SIGTERM stops the run: the problems in progress are abandoned before their
files are written, the queued ones are skipped, and every folder holds complete files only.
"""

from __future__ import annotations

import os
import signal
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass(frozen=True)
class Outcome:
    """What became of one problem: its lines for stdout and stderr, and whether it was solved."""

    name: str
    solved: bool = False
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)
    interrupted: bool = False


@contextmanager
def signals_deferred():
    """Hold Ctrl-C and SIGTERM until the block is done (they are delivered after it)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def solve(problem, folder: Path, report: bool, jobs: int = 1) -> Outcome:
    """Plan ``problem`` (its starts in ``jobs`` processes), write its results into ``folder`` and
    (with ``report``) its report."""
    from .outputs import write_results
    from .pipeline import plan

    result = plan(problem, jobs)
    _raise_if_interrupted()  # a solver may have eaten the KeyboardInterrupt: never write then
    with signals_deferred():
        write_results(result, folder)  # OutputError: a full disk, a folder made read-only mid-run
    summary = result.summary()
    outcome = Outcome(problem.name, result.solved)
    if result.solved:
        outcome.stdout.append(
            f"{problem.name}: solved, end-effector path {summary['path_length_m']:.6f} m "
            f"(straight line {summary['straight_line_m']:.6f} m, ratio {summary['length_ratio']:.6f}), "
            f"solve {1e3 * summary['solve_time_s']:.1f} ms -> {folder}/")
    else:
        outcome.stderr.append(f"geoplan: {problem.name}: failed: {result.message} -> {folder}/summary.json")
    shooting = summary.get("methods", {}).get("shooting", {})
    if shooting.get("status") == "failed":  # a comparison, not the plan: the exit code stays
        outcome.stderr.append(f"geoplan: {problem.name}: note: ODE shooting failed "
                              f"({shooting['message']}); the collocation result stands")
    if report:
        from .report import problem_report
        with signals_deferred():
            problem_report(folder)
    return outcome


def solve_all(tasks: list[tuple], jobs: int):
    """Outcomes of ``tasks`` (problem, folder, report), in order with one job, else as they
    finish in min(``jobs``, len(tasks)) worker processes; a single task's planner solves its starts
    in ``jobs`` processes instead (see plan_path). A KeyboardInterrupt (Ctrl-C, or SIGTERM through the
    caller's handler) stops the workers before they write and is raised again here."""
    if jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield solve(*task, jobs=jobs)
        return
    import multiprocessing  # here, not at the top: a run of one problem does without the pool's imports
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods()
                                          else None)
    stop = context.Event()
    pool = ProcessPoolExecutor(min(jobs, len(tasks)), mp_context=context, initializer=_worker_setup, initargs=(stop,))
    try:
        for future in as_completed([pool.submit(_worker_solve, task) for task in tasks]):
            outcome = future.result()
            if outcome.interrupted:  # a worker was stopped by a signal: so is the run
                raise KeyboardInterrupt
            yield outcome
    except BrokenProcessPool:  # a worker was killed (the OOM killer, kill -9): say so, stop
        stop.set()
        raise RuntimeError("a worker process died (killed by a signal, out of memory?); the "
                           "problems whose summary.json is missing were not solved") from None
    except BaseException:  # interrupted (or a bug): abandon what runs, skip what waits
        stop.set()
        for child in multiprocessing.active_children():
            os.kill(child.pid, signal.SIGINT)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


_interrupted: list[int] = []  # signals received: a solver may swallow the KeyboardInterrupt


def install_interrupt_handlers() -> dict:
    """Ctrl-C and SIGTERM raise KeyboardInterrupt (SIGTERM cleans up like Ctrl-C) and are
    remembered; returns the previous handlers."""
    return {sig: signal.signal(sig, _interrupt) for sig in SIGNALS}


def _interrupt(signum, frame) -> None:
    _interrupted.append(signum)
    raise KeyboardInterrupt


def _raise_if_interrupted() -> None:
    if interrupted():
        raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether Ctrl-C or SIGTERM came (an exception raised then may be a mangled interrupt:
    a KeyboardInterrupt raised inside a C call can surface as SystemError)."""
    return bool(_interrupted)


# --- inside a worker process -------------------------------------------------------------

_worker = {"stop": None, "busy": False}


def _worker_setup(stop) -> None:
    _worker["stop"] = stop
    for sig in SIGNALS:
        signal.signal(sig, _worker_signal)


def _worker_signal(signum, frame) -> None:
    """In a task: stop it (KeyboardInterrupt, caught by _worker_solve); between tasks: ignore."""
    if _worker["busy"]:
        _interrupted.append(signum)
        raise KeyboardInterrupt


def _worker_solve(task: tuple) -> Outcome:
    problem = task[0]
    if _worker["stop"].is_set():
        return Outcome(problem.name, interrupted=True)
    _worker["busy"] = True
    try:
        return solve(*task)
    except Exception:
        if not _interrupted:
            raise
        return Outcome(problem.name, interrupted=True)  # raised in C code, it came out mangled
    except KeyboardInterrupt:
        return Outcome(problem.name, interrupted=True)
    finally:
        _worker["busy"] = False
