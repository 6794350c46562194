"""The stages: each a function returning a frozen record, the input left as given, reading light."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import geoplan
from conftest import ROOT, paper_document
from geoplan import compare
from geoplan.kinematics import kinematics
from geoplan.result import Method


def test_reading_a_problem_imports_no_solver_and_compiles_nothing(tmp_path):
    """load_problem of every shipped problem, on an empty compile cache: no toppra, matplotlib,
    collocation, shooting or integrator module is imported and the cache stays empty."""
    files = sorted(str(p) for p in (ROOT / "problems").glob("*.yaml"))
    code = ("import sys, json, geoplan\n"
            f"for f in {files!r}: geoplan.load_problem(f)\n"
            "print(json.dumps(sorted(sys.modules)))")
    cache = tmp_path / "cache"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, GEOPLAN_CACHE=str(cache)))
    modules = set(json.loads(out.stdout))
    heavy = {"toppra", "matplotlib", "geoplan.collocation", "geoplan.shooting", "geoplan.integrator",
             "geoplan.planner", "geoplan.timing"}
    assert not modules & heavy, modules & heavy
    assert not cache.exists() or not any(cache.iterdir())


def test_planning_leaves_the_problem_as_given():
    """A Cartesian goal (youbot_grasp_point, polished from eps 1e-4): the Result's problem is the
    one passed in, unchanged; the chosen goal configuration and the final eps are the plan's,
    and summary.json reports those."""
    problem = geoplan.load_problem(ROOT / "problems" / "youbot_grasp_point.yaml")
    before = dataclasses.replace(problem, start=problem.start.copy(), goal=problem.goal.copy())
    result = geoplan.plan(problem)
    assert result.problem is problem
    assert np.array_equal(problem.start, before.start) and np.array_equal(problem.goal, before.goal)
    plan = result.planned
    assert plan.final_regularization < problem.regularization
    assert not np.allclose(plan.goal, problem.goal)  # the guess was moved onto the target
    tool = np.asarray(kinematics(problem.robot).position(plan.goal)).ravel()
    assert np.abs(tool - problem.goal_position).max() <= 1e-9
    summary = result.summary()
    assert summary["goal"] == plan.goal.tolist()
    assert summary["collocation"]["final_regularization"] == plan.final_regularization


def test_the_records_are_frozen(paper_result):
    """Result, PathPlan, Comparison, its rows and Timing cannot be assigned to."""
    records = [paper_result, paper_result.planned, paper_result.comparison,
               *paper_result.comparison.methods.values(), paper_result.timing]
    for record in records:
        field = dataclasses.fields(record)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, field, None)


def test_stages_compose_to_plan(paper_result):
    """plan_path, compare_methods and time_path called one by one give plan()'s summary blocks."""
    problem = paper_result.problem
    planned = geoplan.plan_path(problem)
    assert planned.path_length_m == paper_result.path_length_m
    comparison = geoplan.compare_methods(problem, planned)
    timing = geoplan.time_path(problem, planned.path)
    methods = paper_result.summary()["methods"]
    for name, row in comparison.summary().items():
        for key, value in row.items():
            if not key.endswith("time_s"):
                assert methods[name][key] == value, (name, key)
    assert timing.trajectory.duration_s == paper_result.trajectory.duration_s


def test_a_method_is_one_registered_function(monkeypatch, write_problem):
    """A method added to compare.METHODS is accepted in a problem's ``compare`` and gets its row."""
    @dataclasses.dataclass(frozen=True)
    class Straight(Method):
        path_length_m: float

    monkeypatch.setitem(compare.METHODS, "straight", lambda problem, plan: Straight(plan.straight_line_m))
    problem = geoplan.load_problem(write_problem(paper_document(compare=["straight", "joint_linear"])))
    methods = geoplan.plan(problem).summary()["methods"]
    assert list(methods) == ["collocation", "straight", "joint_linear"]
    assert methods["straight"] == {"path_length_m": pytest.approx(0.2796568, abs=1e-7)}


def test_unknown_method_is_refused(write_problem, capsys):
    """compare: [nonsense] is exit 2 with one line naming the key and the methods allowed."""
    from geoplan.cli import main

    assert main(["check", str(write_problem(paper_document(compare=["nonsense"])))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "compare" in err and "joint_linear" in err


def test_a_result_prints_as_one_line_of_its_figures(paper_result):
    """repr(result) is one line with the name, status, lengths, duration and message (it was 76 kB
    of arrays, what a notebook cell shows); a trajectory's leaves out its samples and spline, and
    a shooting flow its steps (the comparison's repr was 14 kB)."""
    line = repr(paper_result)
    assert "\n" not in line and len(line) < 300, line
    assert line.startswith("Result(name='youbot_paper', status='solved', path_length_m=0.27965677")
    assert f"duration_s={paper_result.trajectory.duration_s:.6g}" in line
    trajectory = repr(paper_result.trajectory)
    assert len(trajectory) < 1000 and "max_acceleration_ratio=" in trajectory and "times=" not in trajectory
    comparison = repr(paper_result.comparison)
    assert len(comparison) < 3000 and "success=True, message='reached s = 1'" in comparison
