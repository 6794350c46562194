"""``forked_map(function, items, jobs)``: a map over forked worker processes, for independent solves.

The workers are forked, so they inherit ``function`` and ``items`` (an NLP's CasADi functions
cannot be pickled); only each result travels back, pickled. Without fork, with one job or one
item, or inside a daemonic process (which may not start children), it is the built-in map.
"""

from __future__ import annotations

import multiprocessing
import signal
from concurrent.futures import ProcessPoolExecutor

from .batch import SIGNALS, signals_deferred

_work: tuple = ()  # (function, items) in a worker: set by _inherit, before its first task


def forked_map(function, items: list, jobs: int):
    """function(item) for every item, in order: lazily here, or at once in min(jobs, len(items))
    forked processes. An exception in a worker is raised here; one raised here while the
    workers run (Ctrl-C, which the workers ignore) kills them before it goes on."""
    if jobs <= 1 or len(items) <= 1 or not _can_fork():
        return map(function, items)
    pool = ProcessPoolExecutor(min(jobs, len(items)), mp_context=multiprocessing.get_context("fork"),
                               initializer=_inherit, initargs=(function, items))
    try:
        with signals_deferred():  # while the workers are forked: until each ignores Ctrl-C (_inherit)
            waiting = pool.map(_call, range(len(items)))
        results = list(waiting)
    except BaseException:
        for process in list((pool._processes or {}).values()):  # a solve in progress is not waited for
            process.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return iter(results)


def _can_fork() -> bool:
    """Whether this process can fork workers: fork exists, and it is not daemonic."""
    return "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon


def _inherit(function, items) -> None:
    """A worker's start: it keeps ``function`` and ``items``, and leaves Ctrl-C to the parent,
    which kills it (caught here, between two tasks, it would print a traceback)."""
    global _work
    _work = (function, items)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def _call(index: int):
    function, items = _work
    return function(items[index])
