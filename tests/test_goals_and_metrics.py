"""Beyond the paper, part 1: Cartesian goals, all five joints, the pose and kinetic-energy metrics."""


import numpy as np
import pytest

import geoplan
import oracle
from conftest import ROOT, MatrixOnly, paper_document
from geoplan.cli import main
from geoplan.kinematics import kinematics
from geoplan.measures import energy, quadrature_grid
from geoplan.metrics import ArcLength, JointSpace, KineticEnergy, Pose, metric_function
from geoplan.path import joint_linear
from geoplan.robot import YOUBOT

PAPER_TARGET = oracle.position(oracle.PAPER_GOAL)


def plan(**changes):
    """Plan the paper document with ``changes``; one start unless asked (metric properties do not
    depend on the multi-start, which test_robots covers)."""
    changes.setdefault("multistart", False)
    return geoplan.plan(geoplan.problem_from_dict(paper_document(**changes)))


def joint_motion(path):
    """int |q'(s)| ds, the joint-space length of a path [rad]."""
    s, w = quadrature_grid(path)
    return float(w @ np.linalg.norm(path(s, 1), axis=1))


def test_cartesian_goal_is_reached_on_the_straight_line():
    """goal: {position: p(paper goal)}: the tool ends within 1e-8 m of it, on the straight line."""
    result = plan(goal={"position": PAPER_TARGET.tolist()})
    summary = result.summary()
    assert summary["status"] == "solved"
    assert np.abs(np.array(summary["goal_position_m"]) - PAPER_TARGET).max() <= 1e-8
    assert summary["length_ratio"] <= 1 + 1e-6
    assert summary["goal_target_m"] == pytest.approx(PAPER_TARGET.tolist(), abs=1e-15)


def test_cartesian_start_and_goal():
    """Both ends as positions (the start with a guess): both reached, straight line between."""
    start = oracle.position(oracle.PAPER_START)
    result = plan(start={"position": start.tolist(), "guess": [0, 0.4, 1.2, "pi/2", 0]},
                  goal={"position": PAPER_TARGET.tolist()})
    ends = kinematics(YOUBOT).position_many(result.path(np.array([0.0, 1.0])))
    assert np.abs(ends - np.stack([start, PAPER_TARGET])).max() <= 1e-8
    assert result.summary()["length_ratio"] <= 1 + 1e-6


def test_target_beyond_reach_exits_2(write_problem, capsys):
    """A target 0.625 m from the shoulder (reach 0.508 m): exit 2, the reach stated."""
    path = write_problem(paper_document(goal={"position": [0.0, 0.0, 0.7]}))
    assert main(["run", str(path), "--out", str(path.parent / "out")]) == 2
    err = capsys.readouterr().err
    assert "goal.position" in err and "0.5080 m" in err


def test_unreachable_target_inside_the_ball_exits_3(write_problem, capsys):
    """Below the base, within 0.508 m of the shoulder but out of the joint limits: exit 3, and the
    message says that no inverse kinematics reached the target (before: only IPOPT's statuses)."""
    path = write_problem(paper_document(goal={"position": [0.0, 0.0, -0.3]}))
    assert main(["run", str(path), "--out", str(path.parent / "out")]) == 3
    err = capsys.readouterr().err
    assert "Infeasible" in err and ("; no inverse kinematics reached the goal position [0.0, 0.0, -0.3] m within "
                                    "the joint limits: it may be out of the arm's reach") in err


def test_five_active_joints_shortest_with_least_motion():
    """All five joints with arc_length: ratio <= 1 + 1e-4, and no more joint motion than three."""
    five, three = plan(active=[1, 2, 3, 4, 5]), plan(active=[1, 2, 3])
    assert five.problem.regularization == 1e-4  # the documented default for a rank-3 metric
    assert five.summary()["length_ratio"] <= 1 + 1e-4
    assert joint_motion(five.path) <= joint_motion(three.path)


def test_five_active_joints_are_polished_to_1e_6_in_few_iterations(monkeypatch):
    """A rank-3 metric on five joints is solved at eps 1e-4 and continued to 1e-6, where the path
    is the straight line to 1e-10 in length (the regularisation lengthens it by about 40 eps^2:
    4e-7 at 1e-4, 4.6e-11 here). Continuing on to 1e-8 took 167 iterations in that last step
    here (100 to 400 on random 5-joint problems at 50 intervals, 3.7 times the planning time)
    for those 1.3e-11 m."""
    from geoplan.collocation import CollocationNLP
    from geoplan.planner import POLISHED_REGULARIZATION

    iterations, solve = [], CollocationNLP.solve

    def counted(nlp, *args, **kwargs):
        solution = solve(nlp, *args, **kwargs)
        if kwargs.get("warm"):
            iterations.append(solution.iterations)
        return solution

    monkeypatch.setattr(CollocationNLP, "solve", counted)
    problem = geoplan.load_problem(ROOT / "problems" / "youbot_grasp_point.yaml")
    result = geoplan.plan_path(problem)
    assert result.final_regularization == POLISHED_REGULARIZATION == 1e-6
    assert abs(result.path_length_m / result.straight_line_m - 1) <= 1e-10
    assert len(iterations) == 1 and iterations[0] <= 30, iterations


GOAL_TURNING = [np.pi / 18, np.pi / 12, np.pi / 18, 1.2, 0.8]


def test_pose_metric_tends_to_arc_length(monkeypatch):
    """As the rotation weight w falls, the pose geodesic's end-effector length falls towards the
    arc-length geodesic's (the translation part of G is Jp^T Jp)."""
    with monkeypatch.context() as interpreted:
        # The same numbers interpreted (tests/test_compiled.py): each weight is a function of its
        # own, and compiling the three would add 35 s to a first run of the suite.
        interpreted.setenv("GEOPLAN_JIT", "0")
        lengths = [plan(metric="pose", rotation_weight=w, active=[1, 2, 3, 4, 5], goal=GOAL_TURNING,
                        compare=[]).path_length_m for w in (1.0, 0.3, 0.1)]
    arc = plan(active=[1, 2, 3, 4, 5], goal=GOAL_TURNING, compare=[]).path_length_m
    gaps = [length - arc for length in lengths]
    assert gaps[0] > gaps[1] > gaps[2] > -1e-9
    assert gaps[2] < 0.02 * gaps[0]


def test_pose_metric_positive_definite_and_shooting_agrees():
    """The shipped pose problem: G positive definite along the path (w > 0); shooting seeded by
    collocation (the paper's seed, the joint-linear slope, fails here) within 1e-6 rad of it."""
    result = geoplan.plan(geoplan.load_problem(ROOT / "problems" / "youbot_pose.yaml"))
    g = metric_function(YOUBOT, Pose(0.1), (0, 1, 2, 3, 4))
    for q in result.path(np.linspace(0, 1, 41)):
        assert np.linalg.eigvalsh(np.asarray(g(q))).min() > 1e-8
    shooting = result.summary()["methods"]["shooting_from_collocation"]
    assert shooting["status"] == "solved" and shooting["max_deviation_rad"] <= 1e-6


def test_kinetic_energy_geodesic_has_least_energy():
    """int q'^T M q' ds of the kinetic-energy geodesic is below that of the joint-linear path and
    of the arc-length geodesic between the same poses; shooting agrees within 1e-6 rad."""
    kinetic = plan(metric="kinetic_energy")
    arc = plan()
    active = (0, 1, 2)
    e_kinetic = energy(YOUBOT, KineticEnergy(), active, kinetic.path)
    e_linear = energy(YOUBOT, KineticEnergy(), active, joint_linear(oracle.PAPER_START, oracle.PAPER_GOAL))
    e_arc = energy(YOUBOT, KineticEnergy(), active, arc.path)
    assert e_kinetic < e_linear and e_kinetic < e_arc
    shooting = kinetic.summary()["methods"]["shooting"]
    assert shooting["status"] == "solved" and shooting["max_deviation_rad"] <= 1e-6


def test_metrics_share_one_pipeline():
    """Each metric is only its G: the same planner, comparison and summary keys for all."""
    keys = None
    for metric in ("arc_length", "joint_space", "kinetic_energy"):
        summary = plan(metric=metric).summary()
        assert summary["status"] == "solved"
        keys = keys or set(summary)
        assert set(summary) == keys


def test_rotation_weight_needs_pose_metric(write_problem, capsys):
    path = write_problem(paper_document(rotation_weight=0.1))
    assert main(["check", str(path)]) == 2
    assert "rotation_weight" in capsys.readouterr().err


def test_arc_length_is_pose_translation_part():
    """G_pose(w = 0) equals G_arc exactly at random configurations (1e-14)."""
    rng = np.random.default_rng(5)
    active = (0, 1, 2, 3, 4)
    for q in rng.uniform(YOUBOT.lower, YOUBOT.upper, size=(5, 5)):
        g0 = np.asarray(metric_function(YOUBOT, Pose(0.0), active)(q))
        ga = np.asarray(metric_function(YOUBOT, ArcLength(), active)(q))
        assert np.abs(g0 - ga).max() <= 1e-14


@pytest.mark.parametrize("metric, active", [(ArcLength(), (0, 1, 2, 3)), (JointSpace(), (1, 2))])
def test_energy_from_the_embedding_is_the_metric_one(metric, active):
    """Collocation's energy at a point, its gradient and its Hessian in (q_a, v), built from the
    metric's embedding equal those built from G, at 50 random states (1e-13 relative)."""
    from geoplan.collocation.energy import point_functions

    fast, plain = point_functions(YOUBOT, metric, active), point_functions(YOUBOT, MatrixOnly(metric), active)
    rng = np.random.default_rng(7)
    k = len(active)
    for _ in range(50):
        args = (rng.uniform(-2, 2, k), rng.uniform(-2, 2, 5 - k), rng.normal(size=k), 1e-3)
        for function, reference in zip(fast, plain):  # each output of each function
            for got, expected in zip(function.call(args), reference.call(args)):
                expected = np.asarray(expected)
                assert np.abs(np.asarray(got) - expected).max() <= 1e-13 * np.abs(expected).max()
