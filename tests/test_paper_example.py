"""The paper example (Sec. IV): the planned end-effector path is the straight line (notes/math.md)."""

import json

import numpy as np
import pytest

import oracle
from geoplan.cli import main

from conftest import PAPER_FILE


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["run", str(PAPER_FILE), "--out", str(out)]) == 0
    table = np.genfromtxt(out / "path.csv", delimiter=",", names=True)
    return json.loads((out / "summary.json").read_text()), table


def test_path_csv_columns_and_rows(written):
    """path.csv has the contract's header and at least 201 rows at uniform s from 0 to 1."""
    _, table = written
    assert table.dtype.names == ("s", "q1", "q2", "q3", "q4", "q5", "x", "y", "z")
    assert len(table) >= 201
    assert np.allclose(np.diff(table["s"]), 1 / (len(table) - 1), atol=1e-14)
    assert table["s"][0] == 0 and table["s"][-1] == 1


def test_numbers_of_notes(written):
    """p(start), p(goal) and the straight line 0.2796568 m as checked in notes/math.md."""
    summary, _ = written
    assert np.allclose(summary["start_position_m"], [0.2125, 0, -0.008766], atol=1e-6)
    assert np.allclose(summary["goal_position_m"], [0.290268, 0.051182, 0.254939], atol=1e-6)
    assert summary["straight_line_m"] == pytest.approx(0.2796568, abs=1e-7)


def test_end_effector_moves_on_the_straight_line(written):
    """length / |dp| - 1 <= 1e-6; every sample within 1e-6 m of the line; sqrt(E) = L."""
    summary, table = written
    assert summary["status"] == "solved"
    assert abs(summary["path_length_m"] / summary["straight_line_m"] - 1) <= 1e-6
    assert abs(summary["sqrt_energy"] / summary["path_length_m"] - 1) <= 1e-6
    xyz = np.column_stack([table["x"], table["y"], table["z"]])
    a, b = oracle.position(oracle.PAPER_START), oracle.position(oracle.PAPER_GOAL)
    assert oracle.distance_to_line(xyz, a, b).max() <= 1e-6


def test_joint_path_is_the_exact_geodesic(written):
    """Every path.csv sample within 1e-6 rad of the line's exact inverse kinematics at the same s
    (the constant-speed geodesic), endpoints exact to 1e-8 rad."""
    _, table = written
    q = np.column_stack([table[f"q{j}"] for j in range(1, 6)])
    exact = oracle.line_ik(oracle.PAPER_START, oracle.PAPER_GOAL, table["s"])
    assert np.abs(q - exact).max() <= 1e-6
    assert np.abs(q[0] - oracle.PAPER_START).max() <= 1e-8
    assert np.abs(q[-1] - oracle.PAPER_GOAL).max() <= 1e-8


def test_xyz_columns_are_the_forward_kinematics(written):
    """x, y, z in path.csv are p(q) of the same row (eq. 14)."""
    _, table = written
    for row in table[::20]:
        q = np.array([row[f"q{j}"] for j in range(1, 6)])
        assert np.allclose([row["x"], row["y"], row["z"]], oracle.position(q), atol=1e-12)


def test_summary_contract_keys(written):
    """summary.json holds at least the core contract's keys."""
    summary, _ = written
    for key in ("status", "straight_line_m", "path_length_m", "sqrt_energy",
                "max_limit_violation_rad", "solve_time_s", "iterations", "solver_status"):
        assert key in summary
    assert summary["solver_status"] == "Solve_Succeeded"
    assert summary["max_limit_violation_rad"] == 0.0


def test_inactive_joints_are_interpolated(paper_result):
    """Joint 4 stays at pi/2 and joint 5 at 0: start and goal agree there (to the rounding of the
    Bernstein basis' partition of unity, a few ulp)."""
    s = np.linspace(0, 1, 101)
    q = paper_result.path(s)
    assert np.abs(q[:, 3] - np.pi / 2).max() <= 1e-15 and np.all(q[:, 4] == 0)


def test_error_shrinks_with_intervals():
    """Convergence: the joint error falls when the mesh is refined (degree 4)."""
    import geoplan
    from conftest import paper_document

    errors = []
    for n in (4, 8):
        doc = paper_document(collocation={"intervals": n}, regularization=0.0)
        result = geoplan.plan(geoplan.problem_from_dict(doc))
        s = np.linspace(0, 1, 101)
        errors.append(np.abs(result.path(s) - oracle.line_ik(oracle.PAPER_START, oracle.PAPER_GOAL, s)).max())
    assert errors[1] < errors[0] / 8  # at least third order: interior error ~ h^(d+1)
