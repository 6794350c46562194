"""Runs of many problems: a pool of workers gives the single process's results; the progress bar."""

import io
import json

import numpy as np
import pytest
import yaml

from conftest import paper_document
from geoplan.cli import main
from geoplan.progress import Progress


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Four paper-like problems with different goals."""
    root = tmp_path_factory.mktemp("batch")
    for i in range(4):
        goal = [np.pi / 18 + 0.05 * i, np.pi / 12, np.pi / 18, np.pi / 2, 0]
        (root / f"b{i}.yaml").write_text(yaml.safe_dump(paper_document(name=f"b{i}", goal=goal)))
    return root


def _summaries(out):
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(out.glob("*/summary.json"))}


def test_pool_equals_one_process(folder, tmp_path, capsys):
    """--jobs 2 and --jobs 1 write the same paths (1e-12 m) and print a line per problem."""
    assert main(["run", str(folder), "--out", str(tmp_path / "one"), "--jobs", "1"]) == 0
    assert main(["run", str(folder), "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    one, two = _summaries(tmp_path / "one"), _summaries(tmp_path / "two")
    assert sorted(one) == sorted(two) == [f"b{i}" for i in range(4)]
    for name in one:
        assert abs(one[name]["path_length_m"] - two[name]["path_length_m"]) <= 1e-12
        a, b = (np.genfromtxt(tmp_path / run / name / "path.csv", delimiter=",", skip_header=1)
                for run in ("one", "two"))
        assert np.abs(a - b).max() <= 1e-12
    out = capsys.readouterr().out.splitlines()
    assert sum(": solved" in line for line in out) == 8 and out[-1] == "4 solved, 0 failed"


@pytest.mark.parametrize("value", ["0", "-1", "two"])
def test_bad_jobs_is_one_line(value, folder, capsys):
    """--jobs must be a whole number >= 1: exit 2 with the value named."""
    with pytest.raises(SystemExit) as stop:
        main(["run", str(folder), "--jobs", value])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"'{value}'" in err and "--jobs" in err


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_only(capsys):
    """On a terminal the bar counts problems and failures and is cleared at the end; elsewhere
    nothing is drawn; the lines themselves are printed either way."""
    terminal = _Terminal()
    with Progress(3, stream=terminal) as bar:
        bar.advance(["p0: solved"], [], 0)
        bar.advance([], ["geoplan: p1: failed"], 1)
    drawn = terminal.getvalue()
    assert "[" + "#" * 10 + "." * 20 + "] 1/3 problems, 0 failed" in drawn
    assert "2/3 problems, 1 failed" in drawn and drawn.endswith("\r\033[K")
    quiet = io.StringIO()
    with Progress(3, stream=quiet) as bar:
        bar.advance(["p0: solved"], [], 0)
    assert quiet.getvalue() == ""
    captured = capsys.readouterr()
    assert captured.out.splitlines() == ["p0: solved", "p0: solved"]
    assert captured.err.splitlines() == ["geoplan: p1: failed"]


def test_a_killed_worker_is_one_line_not_a_hang(folder, tmp_path, monkeypatch, capsys):
    """A worker killed mid-problem (as the OOM killer does) ends the run with one line and exit 1
    instead of waiting forever for its result; the other problems' files are whole."""
    import os
    import signal

    from geoplan import batch

    solve = batch.solve

    def dies_on_b2(problem, out, report):
        if problem.name == "b2":
            os.kill(os.getpid(), signal.SIGKILL)
        return solve(problem, out, report)

    monkeypatch.setattr(batch, "solve", dies_on_b2)  # the forked workers inherit it
    assert main(["run", str(folder), "--out", str(tmp_path), "--jobs", "2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "worker process died" in err[0]
    assert not (tmp_path / "b2").exists()
    for summary in tmp_path.glob("*/summary.json"):
        json.loads(summary.read_text())


def test_forked_map_is_map_in_other_processes():
    """forked_map gives map's results in order, computed in ``jobs`` forked processes that
    inherit what cannot be pickled (a lock here; the NLP's CasADi functions in the planner),
    and raises a worker's exception here; with one job it is map itself, lazily."""
    import os
    import threading
    import time

    from geoplan.forked import forked_map

    lock = threading.Lock()

    def square_where(x):
        with lock:
            time.sleep(0.02)  # long enough that both workers take some
            return x * x, os.getpid()

    out = list(forked_map(square_where, list(range(8)), 2))
    assert [value for value, _ in out] == [x * x for x in range(8)]
    assert len({pid for _, pid in out}) == 2 and os.getpid() not in {pid for _, pid in out}

    def fails_on_3(x):
        if x == 3:
            raise ValueError("three")
        return x

    with pytest.raises(ValueError, match="three"):
        list(forked_map(fails_on_3, list(range(5)), 2))
    called = []
    lazy = forked_map(called.append, [1, 2, 3], 1)
    next(lazy)
    assert called == [1]


def test_an_interrupt_kills_forked_maps_workers_at_once():
    """A KeyboardInterrupt here (an alarm 0.3 s in) while forked_map's workers are in 30 s tasks:
    it is raised at once, not after the tasks, and the workers are gone."""
    import os
    import signal
    import time

    from geoplan.forked import forked_map

    def alarm(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, alarm)
    started = time.monotonic()
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with pytest.raises(KeyboardInterrupt):
            list(forked_map(lambda x: time.sleep(30), [1, 2, 3], 2))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert time.monotonic() - started < 10
    assert _children(os.getpid(), b"") == []


def _children(pid, command=b"geoplan.cli"):
    """The live processes whose parent is ``pid`` and whose command line holds ``command``
    (geoplan's CLI: forked from it)."""
    from pathlib import Path

    found = []
    for folder in Path("/proc").glob("[0-9]*"):
        try:
            state, parent = _state_and_parent(folder)
            command_line = (folder / "cmdline").read_bytes()
        except OSError:
            continue
        if parent == pid and state != "Z" and command in command_line:
            found.append(int(folder.name))
    return found


def _state_and_parent(folder) -> tuple[str, int]:
    """(the state letter, the parent's pid) of the process whose /proc folder is ``folder``."""
    fields = (folder / "stat").read_text().rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


@pytest.mark.parametrize("ctrl_c", [True, False])
def test_an_interrupt_stops_one_problems_start_processes(tmp_path, ctrl_c):
    """geoplan run FILE --jobs 2 solves a multistart obstacle problem's starts in two forked
    processes. Ctrl-C (SIGINT to the whole process group) or SIGTERM to geoplan alone while
    they run: exit 130 with one line on stderr, no results written, no process left behind."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT

    doc = yaml.safe_load((ROOT / "problems" / "youbot_obstacle.yaml").read_text())
    (tmp_path / "multi.yaml").write_text(yaml.safe_dump({**doc, "multistart": True}))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "geoplan.cli", "run", str(tmp_path / "multi.yaml"),
                             "--out", str(out), "--jobs", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(children := _children(proc.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert len(children) == 2, "the starts' processes never ran"
    if ctrl_c:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
    assert not (out / "summary.json").exists()
    deadline = time.monotonic() + 5
    while any(map(_alive, children)) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not any(map(_alive, children))


def _alive(pid) -> bool:
    """Whether process ``pid`` runs (exists, and is no zombie)."""
    from pathlib import Path

    try:
        return _state_and_parent(Path(f"/proc/{pid}"))[0] != "Z"
    except OSError:
        return False
