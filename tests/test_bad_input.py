"""Invalid problem files: exit 2, one line on stderr naming the file and the key, nothing written."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import PAPER_FILE
from geoplan.cli import main

PAPER = PAPER_FILE.read_text()


def edit(old, new):
    assert old in PAPER
    return PAPER.replace(old, new)


BAD = {
    "missing_key": (edit("metric: arc_length", ""), "metric"),
    "unknown_key": (PAPER + "colour: red\n", "colour"),
    "typo_in_nested_key": (edit("intervals: 50", "interval: 50"), "collocation.interval"),
    "wrong_length": (edit("start: [0, pi/6, pi/3, pi/2, 0]", "start: [0, pi/6, pi/3]"), "start"),
    "start_outside_limits": (edit("start: [0, pi/6, pi/3, pi/2, 0]", "start: [0, pi/6, 3, pi/2, 0]"),
                             "start[3]"),
    "bad_expression": (edit("goal: [pi/18,", "goal: [pi/,"), "goal[1]"),
    "function_call": (edit("goal: [pi/18,", "goal: [\"__import__('os').system('touch HACKED')\","),
                      "goal[1]"),
    "unknown_robot": (edit("robot: youbot", "robot: youbat"), "robot"),
    "unknown_metric": (edit("metric: arc_length", "metric: shortest"), "metric"),
    "malformed_yaml": (edit("active: [1, 2, 3]", "active: [1, 2, 3"), "invalid YAML"),
    "python_tag": (edit("name: youbot_paper",
                        "name: !!python/object/apply:os.system ['touch HACKED']"), "invalid YAML"),
    "active_repeated": (edit("active: [1, 2, 3]", "active: [1, 2, 2]"), "active"),
    "active_out_of_range": (edit("active: [1, 2, 3]", "active: [1, 2, 6]"), "active[3]"),
    "intervals_zero": (edit("intervals: 50", "intervals: 0"), "collocation.intervals"),
    "intervals_too_many": (edit("intervals: 50", "intervals: 100000"), "collocation.intervals"),
    "intervals_float": (edit("intervals: 50", "intervals: 50.5"), "collocation.intervals"),
    "tolerance_zero": (edit("intervals: 50", "intervals: 50\n  tolerance: 0"), "collocation.tolerance"),
    "max_intervals_below_intervals": (edit("intervals: 50", "intervals: 50\n  max_intervals: 10"),
                                      "collocation.max_intervals"),
    "refine_not_a_flag": (edit("intervals: 50", "intervals: 50\n  refine: sometimes"), "collocation.refine"),
    "not_finite": (edit("goal: [pi/18,", "goal: [.nan,"), "goal[1]"),
    "duplicate_key": (PAPER + "metric: arc_length\n", "given twice"),
    "not_a_mapping": ("- just\n- a list\n", "expected a mapping"),
    "empty_file": ("", "empty"),
    "bad_name": (edit("name: youbot_paper", "name: ../../etc"), "name"),
    "negative_regularization": (PAPER + "regularization: -1\n", "regularization"),
    "path_tolerance_zero": (edit("  sample_period: 0.01", "  path_tolerance: 0\n  sample_period: 0.01"),
                            "timing.path_tolerance"),
    "path_tolerance_too_large": (edit("  sample_period: 0.01", "  path_tolerance: 1\n  sample_period: 0.01"),
                                 "timing.path_tolerance"),
    # finite but beyond any arm's world: a radius of 1e308 printed an overlap of 309 digits, a
    # centre of 1e308 a numpy overflow warning before the plan
    "obstacle_radius_huge": (PAPER + "obstacles: [{center: [0.3, 0, 0.2], radius: 1.0e+308}]\n",
                             "obstacles[1].radius: got 1e+308: must be <= 100 m"),
    "obstacle_centre_huge": (PAPER + "obstacles: [{center: [1.0e+308, 0, 0], radius: 0.01}]\n",
                             "obstacles[1].center[1]: got 1e+308: must be <= 100 m"),
    "floor_huge": (PAPER + "floor: -1.0e+308\n", "floor: got -1e+308: must be >= -100 m"),
    "position_huge": (edit("goal: [pi/18, pi/12, pi/18, pi/2, 0]", "goal: {position: [1.0e+308, 0, 0]}"),
                      "goal.position[1]: got 1e+308: must be <= 100 m"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_problem_file(case, tmp_path, capsys, monkeypatch):
    """Exit 2, exactly one stderr line naming the file and the key, no numpy warning, and no file
    written."""
    import warnings

    text, key = BAD[case]
    monkeypatch.chdir(tmp_path)
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        code = main(["run", str(path), "--out", str(tmp_path / "out")])
    assert not warned, [str(w.message) for w in warned]
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and key in lines[0]
    assert not (tmp_path / "out").exists() and not (tmp_path / "results").exists()
    assert not (tmp_path / "HACKED").exists()


@pytest.mark.parametrize("encoding", ["utf-16", "latin-1"])
def test_a_file_not_in_utf8_says_so(encoding, tmp_path, capsys):
    """A problem file saved as UTF-16 (its byte-order mark first) or Latin-1 (an é): exit 2, one
    line saying it is not UTF-8 and where (it said 'cannot be read (UnicodeDecodeError)')."""
    path = tmp_path / "p.yaml"
    data = edit("description: ", "description: café ").encode(encoding)
    path.write_bytes(data)
    accent = data.index("é".encode("latin-1"))
    said = "byte 0xff at offset 0" if encoding == "utf-16" else f"byte 0xe9 at offset {accent}"
    assert main(["check", str(path)]) == 2
    assert capsys.readouterr().err.splitlines() == [f"geoplan: error: {path}: not UTF-8 text ({said}): save it as UTF-8"]


def test_missing_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nowhere.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_folder_without_problems(tmp_path, capsys):
    assert main(["run", str(tmp_path)]) == 2
    assert "no problem files" in capsys.readouterr().err


def test_console_script_prints_no_traceback(tmp_path):
    """The installed command itself: exit 2 and no traceback for a bad file."""
    path = tmp_path / "bad.yaml"
    path.write_text(BAD["unknown_key"][0])
    run = subprocess.run([sys.executable, "-m", "geoplan.cli", "run", str(path)],
                         capture_output=True, text=True, cwd=tmp_path, env=dict(os.environ))
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and "colour" in run.stderr


def test_version_is_the_packages(capsys):
    """geoplan --version prints the version summary.json records (geoplan.__version__), exit 0."""
    import geoplan

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out == f"geoplan {geoplan.__version__}\n"


def test_api_raises_the_same_message(tmp_path):
    """geoplan.load_problem raises ProblemError with the CLI's message."""
    import geoplan

    path = tmp_path / "bad.yaml"
    path.write_text(BAD["unknown_metric"][0])
    with pytest.raises(geoplan.ProblemError, match="metric.*shortest.*arc_length"):
        geoplan.load_problem(path)


@pytest.mark.parametrize("call, message", [
    (lambda g, p, plan: g.plan(str(PAPER_FILE)), r"^plan: problem: got '.*youbot_paper\.yaml' \(str\): must be a "
     r"geoplan Problem \(geoplan\.load_problem\(FILE\) or geoplan\.problem_from_dict\(DOC\)\)$"),
    (lambda g, p, plan: g.plan({"robot": "youbot"}), r"^plan: problem: got \{'robot': 'youbot'\} \(dict\)"),
    (lambda g, p, plan: g.plan_path(None), r"^plan_path: problem: got None \(NoneType\): must be a geoplan Problem"),
    (lambda g, p, plan: g.compare_methods(p, None), r"^compare_methods: plan: got None \(NoneType\): must be a "
     r"geoplan PathPlan \(geoplan\.plan_path\(problem\)\)$"),
    (lambda g, p, plan: g.compare_methods(plan, plan), r"^compare_methods: problem: got PathPlan\("),
    (lambda g, p, plan: g.time_path("problem", plan.path), r"^time_path: problem: got 'problem' \(str\)"),
    (lambda g, p, plan: g.write_results(plan, "unwritten"), r"^write_results: result: got PathPlan\(.*\(PathPlan\): "
     r"must be a geoplan Result \(geoplan\.plan\(problem\)\)$"),
])
def test_api_stages_name_a_wrong_argument(call, message, paper_result, tmp_path, monkeypatch):
    """The Python API's stages given something else than a Problem, PathPlan or Result (a file
    name, a dict, None): a TypeError naming the stage, the argument, what it got and how to make
    the right one, and nothing written."""
    import geoplan

    monkeypatch.chdir(tmp_path)
    with pytest.raises(TypeError, match=message):
        call(geoplan, paper_result.problem, paper_result.planned)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("changes, message", [
    ({"start": [float("nan")] * 5}, r"start: got \[nan, .*\]: must be 5 finite numbers \[rad\]$"),
    ({"start": [0.0, 0.5, 1.0]}, r"start: got \[0\.0, 0\.5, 1\.0\]: must be 5 finite numbers \[rad\]$"),
    ({"goal": [0, 0, 0, 0, 9]}, r"goal\[5\]: got 9\.0: outside joint 5's limits \[-2\.92, 2\.92\] rad$"),
    ({"active": ()}, r"active: got \(\): must be distinct joint indices 0\.\.4 \(0-based\), one at least$"),
    ({"active": (1, 5)}, r"active: got \(1, 5\): must be distinct"),
    ({"active": [True]}, r"active: got \[True\]: must be distinct"),
    ({"intervals": 0}, r"intervals: got 0: must be a whole number from 1 to 5000$"),
    ({"max_intervals": 10}, r"max_intervals: got 10: must be a whole number from 50 to 5000$"),
    ({"degree": 2.5}, r"degree: got 2\.5: must be a whole number from 3 to 8$"),
    ({"regularization": -1.0}, r"regularization: got -1\.0: must be a finite number >= 0$"),
    ({"tolerance": float("inf")}, r"tolerance: got inf: must be a finite number > 0$"),
    ({"refine": "yes"}, r"refine: got 'yes': must be True or False$"),
    ({"metric": "arc"}, r"metric: got 'arc': must be one of arc_length, joint_space, pose, kinetic_energy"),
    ({"compare": ["shoot"]}, r"compare: got \['shoot'\]: must be distinct names from: shooting"),
    ({"timing": {}}, r"timing: got \{\}: must be None or a geoplan TimingSettings$"),
    ({"goal_position": [0.1, 0.2]}, r"goal_position: got \[0\.1, 0\.2\]: must be None or 3 finite numbers \[m\]$"),
    ({"obstacles": [[0.2, 0, 0.1]]}, r"obstacles: got \[\[0\.2, 0, 0\.1\]\]: must be None or a geoplan Obstacles$"),
])
def test_a_problem_changed_in_python_checks_its_fields(changes, message, paper_result):
    """A Problem made or changed in Python (dataclasses.replace, the way to vary a loaded problem)
    is checked as the file's reader checks it: a ProblemError naming the problem, the field, the
    value and what is allowed. Before, a NaN start failed inside IPOPT with CasADi's traceback, a
    list start with an IndexError in the planner, and a negative regularisation was planned and
    reported solved."""
    from dataclasses import replace

    import geoplan

    with pytest.raises(geoplan.ProblemError, match=r"^Problem 'youbot_paper': " + message):
        replace(paper_result.problem, **changes)


def test_a_problem_changed_in_python_takes_lists_and_names(paper_result):
    """Lists where the reader makes arrays or tuples, numpy integers, and a metric's name are
    taken as the file's values: the plan is the file's, and the problem's arrays are read-only
    copies (changing one in place would skip the checks)."""
    from dataclasses import replace

    import geoplan

    problem = paper_result.problem
    start = problem.start.tolist()
    changed = replace(problem, start=start, active=[np.int64(0), 1, 2], intervals=np.int64(50),
                      metric="arc_length", compare=[], timing=None)
    assert isinstance(changed.intervals, int) and changed.active == problem.active == (0, 1, 2) and changed.compare == ()
    assert changed.metric is problem.metric and not changed.start.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        changed.start[0] = 1.0
    start[0] = 1.0  # the caller's list is not the problem's
    assert changed.start[0] == problem.start[0]
    plan = geoplan.plan(changed)
    assert plan.status == "solved"
    assert plan.path_length_m == pytest.approx(paper_result.path_length_m, rel=1e-12)


@pytest.mark.parametrize("make, message", [
    (lambda g, o: o(centers=[[0, 0]], radii=[0.1]), r"^Obstacles: centers: got \[\[0, 0\]\]: must be numbers within 100 m"),
    (lambda g, o: o(centers=[[0, 0, 0]], radii=[-0.1]), r"^Obstacles: radii: got .*: must be > 0, one for each of the 1"),
    (lambda g, o: o(centers=[[0, 0, 0]], radii=[0.1, 0.2]), r"^Obstacles: radii: .*one for each of the 1 centres$"),
    (lambda g, o: o(centers=[], radii=[], floor=float("nan")), r"^Obstacles: floor: got nan: must be None or a height within 100 m$"),
    (lambda g, o: o(centers=[[1e308, 0, 0]], radii=[0.1]), r"^Obstacles: centers: got \[\[1e\+308, 0, 0\]\]: must be numbers within 100 m"),
    (lambda g, o: o(centers=[], radii=[]), r"^Obstacles: got no sphere and no floor"),
    (lambda g, o: g.TimingSettings(g.Limits([1] * 5, [1] * 5), sample_period=0.0),
     r"^TimingSettings: sample_period: got 0\.0: must be > 0 and <= 10 s$"),
    (lambda g, o: g.TimingSettings(g.Limits([1] * 5, [1] * 5), path_tolerance=1.0),
     r"^TimingSettings: path_tolerance: got 1\.0: must be > 0 and <= 0\.1 rad$"),
    (lambda g, o: g.TimingSettings(g.Limits([1] * 5, [1] * 5), torque=True),
     r"^TimingSettings: torque: got True: the limits need torque limits$"),
    (lambda g, o: g.TimingSettings({"velocity": 1}), r"^TimingSettings: limits: got \{'velocity': 1\}: must be a geoplan Limits$"),
])
def test_obstacles_and_timing_settings_check_their_fields(make, message):
    """The parts of a Problem made in Python refuse what the file's reader refuses, with a
    ValueError naming the part and the field: before, a negative radius was planned against."""
    import geoplan
    from geoplan.collision import Obstacles

    with pytest.raises(ValueError, match=message):
        make(geoplan, Obstacles)


def _line(s, order=0):
    """A path of 5 joints from 0 to 1 rad, as q(s, order)."""
    s = np.atleast_1d(s)
    return np.outer(s, np.ones(5)) if order == 0 else np.full((len(s), 5), float(order == 1))


def _hole_between_samples(s, order=0):
    """_line with NaN at s = 0.5 + 0.375 / 400, between the spline's first knots 0.5 and 0.5025."""
    q = _line(s, order)
    q[np.abs(np.atleast_1d(s) - 0.5009375) < 1e-6] = np.nan
    return q


@pytest.mark.parametrize("path, limits, message", [
    (np.zeros(5), None, r"^retime: path: got array\(\[0\., 0\., 0\., 0\., 0\.\]\): must be a callable path q\(s\)"),
    (_line, {"velocity": 1}, r"^retime: limits: got \{'velocity': 1\}: must be a geoplan Limits\(velocity, "),
    (lambda s, order=0: np.zeros(5), None, r"^retime: path: path\(s\) of 401 values of s gave an array of shape "
     r"\(5,\): must be \(401, n\)"),
    (lambda s, order=0: np.full((np.size(s), 5), np.nan), None, r"^retime: path: q\(s\) at s = 0 is \[nan, "),
    (_hole_between_samples, None, r"^retime: path: q\(s\) at s = 0\.500938 is \[nan, nan, nan, nan, nan\]: must be "
     r"finite"),
])
def test_retime_refuses_a_path_it_cannot_time(path, limits, message):
    """geoplan.retime of something that is not a path of finite configurations, or without
    Limits: a ValueError naming the argument, as the README promises. Before, a path of NaN (at
    its samples, or only between them, where the spline is checked) came back 'solved'
    ('time-optimal over the limits'), and a non-callable or a flat array with a bare TypeError."""
    import geoplan

    with pytest.raises(ValueError, match=message):
        geoplan.retime(path, geoplan.Limits([1] * 5, [1] * 5) if limits is None else limits)


def test_write_results_into_a_file_is_an_output_error(paper_result, tmp_path):
    """geoplan.write_results where a file is in the way raises the OutputError that `geoplan run`
    reports (errors.py's promise; before, the bare FileExistsError of mkdir), and leaves the file."""
    import geoplan
    from geoplan.errors import OutputError

    (tmp_path / "a_file").write_text("mine")
    for folder in (tmp_path / "a_file", tmp_path / "a_file" / "below"):
        with pytest.raises(OutputError, match=rf"^{folder}: cannot write the results there \((File exists|Not a "
                                              r"directory)\)$"):
            geoplan.write_results(paper_result, folder)
    assert (tmp_path / "a_file").read_text() == "mine"


def test_time_path_of_a_problem_without_timing_says_so(paper_result):
    from dataclasses import replace

    import geoplan

    with pytest.raises(ValueError, match=r"^time_path: problem: it has no timing section \(a problem file's timing: "
                                         r"key; timing: \{\} takes the robot's limits\)$"):
        geoplan.time_path(replace(paper_result.problem, timing=None), paper_result.path)


@pytest.mark.parametrize("command", ["run", "check"])
def test_every_invalid_file_of_a_folder_is_named(command, tmp_path, capsys, monkeypatch):
    """A folder with two invalid files and a valid one: exit 2, one line for each invalid file
    naming it and its key (not only the first), the valid one not named, nothing solved."""
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "sweep"
    folder.mkdir()
    (folder / "a_good.yaml").write_text(PAPER)
    (folder / "b_metric.yaml").write_text(BAD["unknown_metric"][0].replace("youbot_paper", "b"))
    (folder / "c_intervals.yaml").write_text(BAD["intervals_zero"][0].replace("youbot_paper", "c"))
    assert main([command, str(folder), *(["--out", str(tmp_path / "out")] if command == "run" else [])]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 2, captured.err
    assert "b_metric.yaml: metric" in lines[0] and "c_intervals.yaml: collocation.intervals" in lines[1]
    assert captured.out == "" and not (tmp_path / "out").exists() and not (tmp_path / "results").exists()


def test_a_file_named_twice_is_one_problem(capsys):
    """A file given twice (or through its folder and by name) is checked once: not a clash of
    names with itself."""
    assert main(["check", str(PAPER_FILE), str(PAPER_FILE.parent / ".." / "problems" / PAPER_FILE.name),
                 str(PAPER_FILE.parent)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert sum("(youbot_paper)" in line for line in lines) == 1
    assert len(lines) == len(list(PAPER_FILE.parent.glob("*.yaml")))


def test_two_files_with_one_name_are_refused(tmp_path, capsys):
    """Two files of one name would write one results folder: exit 2, the second one named."""
    for copy in ("first.yaml", "second.yaml"):
        (tmp_path / copy).write_text(PAPER)
    assert main(["run", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "second.yaml: name" in err and "also used by" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["run", "check"])
def test_a_file_a_problem_reads_is_skipped_not_refused(command, tmp_path, capsys):
    """A robot file and a MoveIt joint_limits.yaml next to the problem files that read them are
    no problems: each is skipped with a note naming the problem that reads it and as what, the
    problem runs; a file no problem reads is still an error."""
    robot = (Path(__file__).parents[1] / "problems" / "robots" / "youbot.yaml").read_text()
    (tmp_path / "arm.yaml").write_text(robot)
    (tmp_path / "joint_limits.yaml").write_text(
        "joint_limits:\n  joint1: {has_velocity_limits: true, max_velocity: 1.0}\n")
    (tmp_path / "p.yaml").write_text(PAPER.replace("robot: youbot ", "robot: arm.yaml ").replace(
        "  sample_period: 0.01", "  sample_period: 0.01\n  limits_file: joint_limits.yaml"))
    out = ["--out", str(tmp_path / "out")] if command == "run" else []
    assert main([command, str(tmp_path), *out]) == 0
    notes = capsys.readouterr().err.strip().splitlines()
    assert notes == [f"geoplan: note: {tmp_path / name}: not a problem file ({tmp_path / 'p.yaml'} reads it as "
                     f"{key}); skipped" for name, key in (("arm.yaml", "robot"), ("joint_limits.yaml", "timing.limits_file"))]
    (tmp_path / "other.yaml").write_text(robot)
    assert main([command, str(tmp_path), *out]) == 2
    assert "other.yaml: " in capsys.readouterr().err.splitlines()[-1]


def test_check_validates_without_solving(tmp_path, capsys):
    assert main(["check", str(PAPER_FILE)]) == 0
    assert "ok" in capsys.readouterr().out


def test_fast_yaml_reader_reads_what_the_plain_one_reads():
    """Files are read by PyYAML's C parser, falling back to the Python one for messages: both
    give the same document for every shipped problem and robot file."""
    import yaml

    from conftest import ROOT
    from geoplan.documents import _FastUniqueKeyLoader, _UniqueKeyLoader

    if hasattr(yaml, "CSafeLoader"):
        assert issubclass(_FastUniqueKeyLoader, yaml.CSafeLoader)
    files = sorted((ROOT / "problems").rglob("*.yaml"))
    assert len(files) >= 12
    for file in files:
        text = file.read_text()
        assert yaml.load(text, Loader=_FastUniqueKeyLoader) == yaml.load(text, Loader=_UniqueKeyLoader)


@pytest.mark.parametrize("out", ["a_file", "a_file/below"])
@pytest.mark.parametrize("folder_run", [False, True])
def test_results_folder_that_is_a_file_is_refused(out, folder_run, tmp_path, capsys):
    """--out naming a file, or a folder below a file: exit 2 before solving, one line naming the
    results folder and the file in the way, and nothing written (the file is unchanged)."""
    (tmp_path / "a_file").write_text("mine")
    problems = tmp_path / "problems"
    problems.mkdir()
    (problems / "youbot_paper.yaml").write_text(PAPER_FILE.read_text())
    target = problems if folder_run else problems / "youbot_paper.yaml"
    assert main(["run", str(target), "--out", str(tmp_path / out)]) == 2
    said = capsys.readouterr()
    folder = tmp_path / out / "youbot_paper" if folder_run else tmp_path / out
    assert said.err.splitlines() == [f"geoplan: error: {folder}: cannot write the results there "
                                     f"({tmp_path / 'a_file'} is a file, not a folder)"]
    assert said.out == "" and (tmp_path / "a_file").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "problems"]


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_results_that_cannot_be_written_end_the_run_in_one_line(jobs, tmp_path, capsys, monkeypatch):
    """A write that fails after planning (here: no space left on the device, in a worker process
    with --jobs 2): exit 2, one line naming the folder and the system's reason, no traceback."""
    import errno

    from geoplan import outputs

    def full_disk(result, folder):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outputs, "_write_files", full_disk)
    problems = tmp_path / "problems"
    problems.mkdir()
    for name in ("first", "second"):
        (problems / f"{name}.yaml").write_text(edit("name: youbot_paper", f"name: {name}"))
    assert main(["run", str(problems), "--out", str(tmp_path / "out"), "--jobs", jobs]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1, said
    assert said[0] in [f"geoplan: error: {tmp_path / 'out' / name}: cannot write the results there "
                       "(No space left on device)" for name in ("first", "second")]


@pytest.mark.parametrize("command", ["table", "report"])
def test_a_table_or_report_that_cannot_be_written_is_one_line(command, tmp_path, capsys, monkeypatch):
    """`geoplan table` or `report` in a folder it may not write (here: PermissionError on the first
    write, as in a read-only folder): exit 2 and one line naming the file meant and the reason (it
    was an internal error, exit 1)."""
    import errno

    problems = tmp_path / "problems"
    problems.mkdir()
    (problems / "youbot_paper.yaml").write_text(PAPER)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out)]) == 0
    capsys.readouterr()

    def read_only(path, text):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    # patched where the table and the reports look it up; the modules that import it by name
    # (view, animation) are imported first, so that none keeps the patched one after this test
    import geoplan.animation  # noqa: F401
    import geoplan.report
    import geoplan.table
    import geoplan.view  # noqa: F401
    monkeypatch.setattr(geoplan.table, "write_atomic", read_only)
    monkeypatch.setattr(geoplan.report, "write_atomic", read_only)
    assert main([command, str(out)]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: {out}") and said[0].endswith(": Permission denied"), said


def test_a_failed_atomic_write_names_the_file_meant(tmp_path):
    """outputs.write_atomic's errors name the file it was asked to write, not its temporary one,
    and keep their kind (here FileNotFoundError: the folder does not exist)."""
    from geoplan import outputs

    with pytest.raises(FileNotFoundError) as error:
        outputs.write_atomic(tmp_path / "missing" / "summary.csv", "x")
    assert error.value.filename == str(tmp_path / "missing" / "summary.csv")
