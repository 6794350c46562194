"""Inactive joints that move (start != goal there) move in the metric too: it sees the whole velocity."""

import numpy as np
import pytest

import geoplan
import oracle
from conftest import paper_document


def _wrist_turning(goal_4: float, **changes):
    """The paper example with joint 4 (not planned) turning from pi/2 to ``goal_4``."""
    goal = [float(x) for x in oracle.PAPER_GOAL[:3]] + [goal_4, 0.0]
    return geoplan.problem_from_dict(paper_document(goal=goal, **changes))


@pytest.mark.parametrize("goal_4", [1.2, 1.7])
def test_a_moving_wrist_still_gives_the_straight_line(goal_4):
    """Joints 1-3 planned while joint 4 turns linearly: joints 1-3 can still hold the tool on the
    straight line (its inverse kinematics exists for every q4), so the arc-length geodesic is the
    line. The reference is eq. 14 in closed form: the length equals |p(goal) - p(start)| to 1e-9
    relative, every sample lies within 1e-9 m of the line, and sqrt(energy), which the lower
    bound |dp|^2 now truly bounds, equals the length. (With only q_a' in the metric the planner
    returned a path 2.7e-3 longer, and stopped at a 'bound' its energy was below.)"""
    result = geoplan.plan(_wrist_turning(goal_4))
    line = np.linalg.norm(oracle.position(result.planned.goal) - oracle.position(result.planned.start))
    assert result.solved
    assert abs(result.path_length_m / line - 1) <= 1e-9
    assert abs(result.sqrt_energy / line - 1) <= 1e-9
    s, q, _ = result.samples(401)
    p = np.array([oracle.position(row) for row in q])
    assert oracle.distance_to_line(p, p[0], p[-1]).max() <= 1e-9
    assert np.abs(q[:, 3] - (np.pi / 2 + s * (goal_4 - np.pi / 2))).max() <= 1e-12  # joint 4 as given


def test_a_moving_wrist_in_the_kinetic_energy_metric_minimises_the_whole_energy(monkeypatch):
    """kinetic_energy with joint 4 turning: the path is stationary for E = int q'^T M q' ds of the
    whole velocity (joint 4's rate in it; M from the dynamics, the quadrature written here): a
    bump eps sin(pi s) on any planned joint changes E by less than 1e-6 E / rad at first order
    (here 1.3e-9; the minimiser of the active joints' energy alone: 0.13). The ODE shot from collocation's
    q_a'(0) meets the path within 1e-6 rad."""
    import casadi as ca

    from geoplan.dynamics import mass_matrix_expr
    from geoplan.path import gauss_legendre

    # Interpreted (the same numbers, tests/test_compiled.py): compiling the full-M functions,
    # used by this test alone, would add 40 s to a first run of the suite. The functions other
    # tests share (kinematics, inverse kinematics) are built compiled first: they are cached.
    geoplan.plan_path(_wrist_turning(1.2))
    monkeypatch.setenv("GEOPLAN_JIT", "0")
    problem = _wrist_turning(1.2, metric="kinetic_energy", compare=["shooting_from_collocation"])
    result = geoplan.plan(problem)
    check = result.summary()["methods"]["shooting_from_collocation"]
    assert result.solved and check["status"] == "solved", check["message"]
    assert check["max_deviation_rad"] <= 1e-6

    q_sym = ca.SX.sym("q", 5)
    mass = ca.Function("M", [q_sym], [mass_matrix_expr(problem.robot, q_sym)])
    tau, w = gauss_legendre(8)
    pieces = 400  # 8 points on each of 400 pieces, aligned with the path's 50 intervals
    s = ((np.arange(pieces)[:, None] + tau) / pieces).ravel()
    weights = np.tile(w / pieces, pieces)

    def whole_energy(joint, eps):
        bump = np.zeros((len(s), 5))
        bump[:, joint] = eps * np.sin(np.pi * s)
        q, dq = result.path(s) + bump, result.path(s, 1)
        dq[:, joint] += eps * np.pi * np.cos(np.pi * s)
        return sum(wk * dk @ np.asarray(mass(qk)) @ dk for wk, qk, dk in zip(weights, q, dq))

    e0 = whole_energy(0, 0.0)
    for joint in problem.active:
        slope = (whole_energy(joint, 1e-4) - whole_energy(joint, -1e-4)) / 2e-4
        assert abs(slope) <= 1e-6 * e0, (joint, slope / e0)


def test_a_moving_joint_stays_linear_in_s_on_a_refined_mesh():
    """The paper's goal from the stretched arm (q = 0): joint 4, not planned, turns from 0 to
    pi/2, and the mesh is refined where the path leaves the singular start (non-uniform
    intervals). Joint 4 moves linearly in s, as the NLP's energy assumes, to 1e-12 rad on 1001
    samples; the path's end-effector length is within 1e-6 of the straight line, its lower bound
    (measured 7.4e-8 above). The path used to space joint 4's control points evenly by column,
    which only a uniform mesh makes linear: at s = 0.1 it stood at 0.53 rad instead of 0.157,
    and the length was reported 6.8 % above the line."""
    result = geoplan.plan(geoplan.problem_from_dict(paper_document(start=[0.0] * 5, compare=[])))
    assert result.solved and result.summary()["mesh"]["refinements"] > 0
    s, q, _ = result.samples(1001)
    assert np.abs(q[:, 3] - s * np.pi / 2).max() <= 1e-12
    line = np.linalg.norm(oracle.position(result.planned.goal) - oracle.position(result.planned.start))
    assert 1 <= result.path_length_m / line <= 1 + 1e-6


def test_the_joint_space_metric_sees_a_moving_joint_and_its_bound_holds():
    """joint_space with joints 1 and 2 moving unplanned: the geodesic is the joint-space line, of
    energy |q(goal) - q(start)|^2 over every joint (closed form). The planned path is that line
    (1e-9 rad), its energy is the closed form (1e-9 relative), and reaching the lower bound ends
    the search after the first start. The metric's embedding was the planned joints alone and
    its bound theirs: the bound (5.65 rad^2 here) sat below every path's energy (17.14), so no
    start ever reached it and the NLP's objective left the moving joints out."""
    start = np.array([1.49793, -0.825883, 1.97381, 0.846715, -0.941013])
    goal = np.array([-1.649647, 0.431166, 0.401793, -0.749217, -1.737671])
    problem = geoplan.problem_from_dict(paper_document(start=start.tolist(), goal=goal.tolist(), active=[3, 4, 5],
                                                       metric="joint_space", compare=[]))
    result = geoplan.plan(problem)
    s = np.linspace(0, 1, 201)
    closed_form = float(np.sum((goal - start) ** 2))
    assert result.solved and result.summary()["mesh"]["stopped"] == "lower_bound"
    assert np.abs(result.path(s) - (start + np.outer(s, goal - start))).max() <= 1e-9
    assert abs(result.sqrt_energy**2 / closed_form - 1) <= 1e-9
    assert abs(result.planned.chosen.objective / closed_form - 1) <= 1e-9
    assert len(result.starts) == 1
