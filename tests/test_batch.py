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
