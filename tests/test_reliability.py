"""Reliability: determinism, interrupted runs, and property-based tests of valid and invalid input."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import geoplan
from conftest import PAPER_FILE, ROOT, paper_document
from geoplan.robot import YOUBOT

PROPERTY = settings(max_examples=200, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def test_same_problem_same_path():
    """Two runs of one problem give the same path (1e-12 rad) and the same summary numbers."""
    problem = geoplan.load_problem(PAPER_FILE)
    s = np.linspace(0, 1, 1001)
    first, second = geoplan.plan(problem), geoplan.plan(problem)
    assert np.abs(first.path(s) - second.path(s)).max() <= 1e-12
    assert first.path_length_m == second.path_length_m


def _complete(folder):
    """Every file in a results folder is whole: JSON parses, CSVs have their full row count."""
    names = {p.name for p in folder.iterdir()}
    assert not [n for n in names if n.endswith(".tmp")], names
    if "summary.json" in names:
        json.loads((folder / "summary.json").read_text())
    for name in ("path.csv", "shooting.csv"):
        if name in names:
            table = np.genfromtxt(folder / name, delimiter=",", skip_header=1)
            assert table.shape == (201, 9)
    if "trajectory.csv" in names:
        table = np.genfromtxt(folder / "trajectory.csv", delimiter=",", skip_header=1)
        assert table.shape[1] == 16 and np.all(np.isfinite(table))


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_leaves_no_partial_file(tmp_path, sig, jobs):
    """geoplan run DIR interrupted mid-run, in one process or a pool of two: exit 130, one line
    on stderr, every file left whole."""
    problems = tmp_path / "problems"
    problems.mkdir()
    count = 40  # a plan takes a fraction of a second: enough of them to be caught mid-run
    for i in range(count):
        doc = paper_document(name=f"p{i}", timing={"torque": True})
        (problems / f"p{i}.yaml").write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "geoplan.cli", "run", str(problems), "--out", str(out),
                             "--jobs", str(jobs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    deadline = time.monotonic() + 120
    while not (out / "p1" / "summary.json").exists() and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(sig)  # somewhere inside the next problems
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err
    assert not (out / f"p{count - 1}" / "summary.json").exists()  # it did stop early
    for folder in out.iterdir():
        _complete(folder)


@st.composite
def youbot_problems(draw):
    """Start and goal anywhere inside the joint limits, 1 to 4 active joints."""
    unit = st.floats(0.0, 1.0, allow_nan=False)
    start = [float(min(hi, lo + draw(unit) * (hi - lo))) for lo, hi in zip(YOUBOT.lower, YOUBOT.upper)]
    goal = [float(min(hi, lo + draw(unit) * (hi - lo))) for lo, hi in zip(YOUBOT.lower, YOUBOT.upper)]
    active = draw(st.sampled_from([[1, 2, 3], [2, 3], [1, 2, 3, 4], [1]]))
    return paper_document(start=start, goal=goal, active=active, compare=[], multistart=False,
                          collocation={"intervals": 10})


@PROPERTY
@given(youbot_problems())
def test_random_valid_problems_never_crash(doc):
    """Solved with its properties verified, or failed with a status; never an exception."""
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    summary = result.summary()
    assert summary["status"] in ("solved", "failed")
    assert summary["solver_status"]
    if summary["status"] == "solved":
        assert result.max_limit_violation_rad <= 1e-9
        ends = result.path(np.array([0.0, 1.0]))
        assert np.abs(ends[0] - doc_vector(doc["start"])).max() <= 1e-8
        assert np.abs(ends[1] - doc_vector(doc["goal"])).max() <= 1e-8
        assert result.path_length_m >= result.straight_line_m * (1 - 1e-9)


def doc_vector(values):
    return np.array(values, dtype=float)


GARBAGE = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.lists(st.integers(-5, 5), max_size=6), st.dictionaries(st.text(max_size=5), st.integers(), max_size=3))


@st.composite
def broken_documents(draw):
    """The paper document with keys removed, replaced by garbage, or added."""
    doc = paper_document(timing={"torque": True})
    keys = sorted(doc)
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["drop", "replace", "add", "nested"]))
        key = draw(st.sampled_from(keys))
        if action == "drop":
            doc.pop(key, None)
        elif action == "replace":
            doc[key] = draw(GARBAGE)
        elif action == "add":
            doc[draw(st.text(min_size=1, max_size=8))] = draw(GARBAGE)
        else:
            doc["timing" if draw(st.booleans()) else "collocation"] = {
                draw(st.sampled_from(["velocity", "intervals", "torque", "degree", "sample_period", "x"])): draw(GARBAGE)}
    return doc


@PROPERTY
@given(broken_documents())
def test_random_invalid_documents_never_raise_anything_else(doc):
    """Any document is either a valid Problem or a one-line ProblemError; nothing else escapes."""
    try:
        problem = geoplan.problem_from_dict(doc, file="doc.yaml")
    except geoplan.ProblemError as error:
        assert "\n" not in str(error) and str(error).startswith("doc.yaml")
    else:
        assert isinstance(problem, geoplan.Problem)


@PROPERTY
@given(text=st.text(max_size=200))
def test_random_yaml_text_never_raises_anything_else(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("yaml") / "p.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        geoplan.load_problem(path)
    except geoplan.ProblemError as error:
        assert "\n" not in str(error)


SHIPPED_TEXTS = [path.read_text() for path in sorted((ROOT / "problems").glob("*.yaml"))]


def _alias_bomb(levels: int) -> str:
    """start: an alias of an alias ... 9 wide at each level (9^levels values if expanded)."""
    rows = ["bomb0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"]
    rows += [f"bomb{i}: &b{i} [" + ", ".join([f"*b{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(rows + [f"start: *b{levels - 1}"])


MALFORMED = st.one_of(
    st.sampled_from(["[1, 2]: 3", "? {a: 1}\n: 3", "? [name]\n: x", "start: [0, 1, 1", "\tname: x",
                     "name: !!python/object/apply:os.system [ls]", "goal: *nowhere", "name: &a x\nrobot: *a",
                     "timing: {velocity: [1, 2, 3, 4, 5], velocity: [1]}", "collocation: {{intervals: 3}: 1}",
                     "name: x\n  robot: y", "- a\n- b", "...", "---\n---", "%YAML 9.9\n---\na: 1"]),
    # deeper than libyaml's and Python's recursion limits let PyYAML build (RecursionError)
    st.sampled_from([3, 25, 300, 1200]).map(lambda depth: "start: " + "[" * depth + "]" * depth),
    st.integers(1, 400).map(lambda depth: "timing:\n" + "".join("  " * i + "k:\n" for i in range(1, depth))),
    st.integers(2, 12).map(_alias_bomb),
    st.text(max_size=30))


@st.composite
def malformed_texts(draw):
    """A shipped problem file with 1-3 lines replaced by, or with the insertion of, malformed YAML."""
    lines = draw(st.sampled_from(SHIPPED_TEXTS)).splitlines()
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(lines)))
        lines[at:at + draw(st.integers(0, 1))] = [draw(MALFORMED)]
    return "\n".join(lines) + "\n"


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(text=malformed_texts())
def test_malformed_yaml_is_exit_2_with_one_line(text, tmp_path_factory):
    """`geoplan check` on any such file exits 0, or 2 with one line on stderr: never 1."""
    import contextlib
    import io

    from geoplan.cli import main

    path = tmp_path_factory.mktemp("malformed") / "p.yaml"
    path.write_text(text, encoding="utf-8")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["check", str(path)])
    assert code in (0, 2), err.getvalue()
    assert code == 0 or len(err.getvalue().strip().splitlines()) == 1, err.getvalue()


def test_ctrl_c_inside_ipopt_raises_keyboard_interrupt(monkeypatch):
    """CasADi stops IPOPT on a KeyboardInterrupt and only warns; the NLP raises it again (a
    status "NonIpopt_Exception_Thrown" would pass for a solver failure). An alarm 2 ms into a
    ~50 ms solve lands inside IPOPT (the box interior point, which would solve this NLP first,
    switched off); tries until one does (the traceback says where it was)."""
    import traceback

    from geoplan import collocation
    from geoplan.path import joint_linear

    problem = geoplan.load_problem(PAPER_FILE)
    nlp = collocation.build_nlp(problem.robot, problem.metric, problem.active, 100, problem.degree)
    guess = nlp.resample(joint_linear(problem.start, problem.goal))
    nlp.solver  # built before the alarms: each would land in the build (milliseconds) instead
    monkeypatch.setattr(collocation.nlp.CollocationNLP, "_interior_point", lambda *args: None)

    def alarm(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, alarm)
    try:
        for _ in range(20):
            signal.setitimer(signal.ITIMER_REAL, 0.002)
            try:
                nlp.solve(problem.start, problem.goal, guess, problem.regularization)
            except KeyboardInterrupt as error:
                where = traceback.extract_tb(error.__traceback__)[-1]
                if Path(where.filename).parts[-2:] == ("collocation", "nlp.py") and where.line.startswith("raise KeyboardInterrupt"):
                    break
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
        else:
            pytest.fail("no alarm landed inside IPOPT in 20 tries")
    finally:
        signal.signal(signal.SIGALRM, previous)


def test_a_rewrite_that_fails_leaves_no_summary_beside_new_files(tmp_path, monkeypatch, paper_result):
    """Rewriting a results folder removes its earlier summary.json first: a write that fails
    half-way (here on trajectory.csv, as on a full disk) leaves the folder without one, so resume,
    the table and the reports take it as incomplete (the old summary used to stay, beside the new
    path.csv)."""
    import errno

    from geoplan import outputs

    folder = tmp_path / "out"
    outputs.write_results(paper_result, folder)
    assert outputs.complete_summary(folder)[0] is not None
    (folder / "path.csv").write_text("an earlier run's\n")
    written = outputs.write_atomic

    def full_disk(path, text):
        if path.name == "trajectory.csv":
            raise OSError(errno.ENOSPC, "No space left on device")
        written(path, text)

    monkeypatch.setattr(outputs, "write_atomic", full_disk)
    with pytest.raises(OSError):
        outputs.write_results(paper_result, folder)
    assert (folder / "path.csv").read_text() != "an earlier run's\n"  # the new one was written
    assert not (folder / "summary.json").exists()
    assert outputs.complete_summary(folder) == (None, "incomplete (no summary.json)")
