"""The planner on many problems: the straight line whenever it is reachable, limits always kept."""

import re

import numpy as np
import pytest

import geoplan
import oracle
from conftest import ROOT, needs_compiler, paper_document
from geoplan.kinematics import kinematics
from geoplan.measures import end_effector_length
from geoplan.path import joint_linear
from geoplan.robot import YOUBOT


def reachable_pairs(count, seed=7):
    """Seeded start/goal pairs whose straight line's exact IK stays inside the limits (5 % margin)
    and away from both singularities (|H| > 0.03 m, |sin gamma| > 0.1), and ends at the goal."""
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < count:
        start = rng.uniform(oracle.LOWER * 0.95, oracle.UPPER * 0.95)
        start[3], start[4] = np.pi / 2, 0.0
        target = oracle.position(start) + rng.uniform(-0.2, 0.2, 3)
        goal, margin = oracle.ik(target, oracle.branch(start), start[0])
        if np.isnan(goal).any() or margin < 0.1:
            continue
        inside, margin, ends = oracle.line_margin(start, goal, samples=401)
        if inside and ends and margin > 0.03 and np.linalg.norm(target - oracle.position(start)) > 0.02:
            pairs.append((start, goal))
    return pairs


def problem(start, goal, **changes):
    doc = paper_document(start=[float(x) for x in start], goal=[float(x) for x in goal], **changes)
    return geoplan.problem_from_dict(doc)


@pytest.mark.parametrize("start,goal", reachable_pairs(20))
def test_reachable_straight_line_is_found(start, goal):
    """Whenever the straight line is reachable inside the limits, the planner returns it:
    length ratio <= 1 + 1e-6 and the end-effector within 1e-6 m of the line."""
    result = geoplan.plan(problem(start, goal))
    summary = result.summary()
    assert summary["status"] == "solved"
    assert summary["length_ratio"] <= 1 + 1e-6
    assert summary["length_ratio"] >= 1 - 1e-9  # no path is shorter than the line
    _, _, xyz = result.samples()
    a, b = oracle.position(start), oracle.position(goal)
    assert oracle.distance_to_line(xyz, a, b).max() <= 1e-6


@needs_compiler
def test_the_line_ik_continuation_in_c_is_the_python_one():
    """guesses._knots_natively (the knots' Newton continuation in C) against _knots_in_python,
    on 40 reachable lines and 60 uniformly random ones (most leave the limits), knots every 25th
    and every 5th of 251 samples: the same configurations bit for bit, and None for the same lines."""
    from geoplan import guesses

    kin = kinematics(YOUBOT)
    step, _, loop = guesses._newton_step(YOUBOT, (0, 1, 2))
    rng = np.random.default_rng(11)
    lines = reachable_pairs(40, seed=3)
    for _ in range(60):
        start, goal = (rng.uniform(oracle.LOWER, oracle.UPPER) for _ in range(2))
        start[3:], goal[3:] = (np.pi / 2, 0.0), (np.pi / 2, 0.0)
        lines.append((start, goal))
    failed = 0
    for start, goal in lines:
        p0, p1 = kin.position_many(np.stack([start, goal]))
        for spacing in (25, 5):
            knots = np.linspace(0, 1, 251)[np.unique(np.append(np.arange(0, 251, spacing), 250))]
            native = guesses._knots_natively(loop, YOUBOT, (0, 1, 2), start, goal, p0, p1, knots)
            python = guesses._knots_in_python(step, YOUBOT, (0, 1, 2), start, goal, p0, p1, knots)
            assert (native is None) == (python is None)
            failed += native is None
            assert native is None or np.array_equal(native, python)
    assert 40 <= failed <= 160  # both outcomes are exercised


LIMIT_START = np.array([-1.566, -0.401, 0.139, np.pi / 2, 0.0])
LIMIT_GOAL = np.array([-1.066, 0.039, 1.704, np.pi / 2, 0.0])


def test_limit_example_really_breaks_a_limit():
    """The straight line of the next test leaves joint 2's limits (so that test is not vacuous)."""
    q = oracle.line_ik(LIMIT_START, LIMIT_GOAL, np.linspace(0, 1, 401))
    assert np.allclose(q[-1], LIMIT_GOAL, atol=1e-9)
    assert (oracle.LOWER[1] - q[:, 1]).max() > 0.3


def test_the_axis_out_of_reach_line_leaves_joint_2s_limits():
    """youbot_axis_out_of_reach's straight line (closed-form IK on the start's branch) needs joint 2
    below its lower limit near the axis (-2.0 rad at s = 0.5; limit -1.13), so no plan can be the
    line: the committed plan rides that limit (to 1e-9 rad) and is longer than the line."""
    import json

    problem = geoplan.load_problem(ROOT / "problems" / "youbot_axis_out_of_reach.yaml")
    line = oracle.line_ik(problem.start, problem.goal, np.linspace(0, 1, 201))
    assert line[:, 1].min() < -1.9 < YOUBOT.lower[1] and abs(line[100, 1] + 2.0) < 0.01
    rows = np.genfromtxt(ROOT / "results" / "youbot_axis_out_of_reach" / "path.csv", delimiter=",", names=True)
    assert abs(rows["q2"].min() - YOUBOT.lower[1]) <= 1e-9
    summary = json.loads((ROOT / "results" / "youbot_axis_out_of_reach" / "summary.json").read_text())
    assert summary["length_ratio"] > 1.1


def test_limits_kept_on_the_whole_path(tmp_path):
    """Where the straight line breaks a limit: every path.csv sample within the limits (1e-9 rad),
    the path longer than the line and shorter than the joint-space straight line's."""
    from geoplan.cli import main

    path = tmp_path / "limit.yaml"
    import yaml
    doc = paper_document(name="limit", start=LIMIT_START.tolist(), goal=LIMIT_GOAL.tolist())
    path.write_text(yaml.safe_dump(doc))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    table = np.genfromtxt(tmp_path / "out" / "path.csv", delimiter=",", skip_header=1)
    q = table[:, 1:6]
    assert (q - oracle.UPPER).max() <= 1e-9 and (oracle.LOWER - q).max() <= 1e-9
    result = geoplan.plan(problem(LIMIT_START, LIMIT_GOAL))
    linear = end_effector_length(kinematics(YOUBOT), joint_linear(LIMIT_START, LIMIT_GOAL))
    assert result.straight_line_m < result.path_length_m < linear
    # The dense check of the limits, between samples too (20 per interval).
    assert result.max_limit_violation_rad <= 1e-9


def test_result_on_failure_is_data(monkeypatch):
    """IPOPT stopped after one iteration (and Newton's steps not converging): status 'failed'
    with IPOPT's own status, the last iterate kept as the path, no exception."""
    from geoplan import collocation

    monkeypatch.setitem(collocation.IPOPT_OPTIONS, "ipopt.max_iter", 1)
    monkeypatch.setattr(collocation.nlp, "projected_newton", lambda *args: None)
    collocation.build_nlp.cache_clear()
    try:
        result = geoplan.plan(problem(oracle.PAPER_START, oracle.PAPER_GOAL, compare=[]))
    finally:
        collocation.build_nlp.cache_clear()
    summary = result.summary()
    assert summary["status"] == "failed"
    assert summary["solver_status"] == "Maximum_Iterations_Exceeded"
    assert summary["starts_converged"] == 0 and summary["starts_tried"] == len(summary["starts"]) >= 2
    assert np.isfinite(summary["path_length_m"])


def test_one_minimum_found_twice_keeps_the_first_start():
    """The kinetic-energy metric has no lower bound to stop at, so every start runs; several reach
    the straight line's minimum, their lengths equal to rounding. The first of them is chosen
    (the straight line's IK), not whichever rounding favoured."""
    result = geoplan.plan(geoplan.problem_from_dict(paper_document(metric="kinetic_energy")))
    first = result.starts[0]
    assert first.guess == "straight_line_ik" and first.success
    twins = [s for s in result.starts[1:]
             if s.success and abs(s.path_length_m - first.path_length_m) <= 1e-9 * first.path_length_m]
    assert twins, "no other start found the same minimum: the test shows nothing"
    assert result.chosen.guess == "straight_line_ik"


def test_cold_starts_share_a_coarse_minimum():
    """Cold starts are solved on the coarse mesh first, together. A start whose coarse solution is an
    earlier start's (re-solved here) takes that start's refined solution, says so, and costs no
    iteration on the fine mesh; starts with another coarse solution are refined. The coarse
    solutions of one minimum agree to 1e-6 rad and distinct minima differ by 1e-2 rad or more,
    so SAME_COARSE (1e-4) tells them apart with room either side."""
    from geoplan import collocation, planner

    p = geoplan.load_problem(ROOT / "problems" / "youbot_several_minima.yaml")
    result = geoplan.plan_path(p)
    by_name = {s.guess: s for s in result.starts}
    coarse = collocation.build_nlp(p.robot, p.metric, p.active, planner.COARSE_INTERVALS, p.degree)
    fine = collocation.build_nlp(p.robot, p.metric, p.active, p.intervals, p.degree)
    guesses = planner.initial_guesses(p, fine)
    names = list(guesses)
    joint = coarse.solve_many(p.start, p.goal, [coarse.resample(guesses[n]) for n in names], p.regularization)
    solutions = {name: solution.path.control for name, solution in zip(names, joint)}
    assert names == [s.guess for s in result.starts] and "straight_line_ik" not in names
    for i, start in enumerate(result.starts):
        assert start.coarse_iterations > 0
        gaps = {n: np.abs(solutions[n] - solutions[start.guess]).max() for n in names[:i]
                if by_name[n].same_as is None}
        assert all(gap <= 1e-6 or gap >= 1e-2 for gap in gaps.values())
        earlier = [n for n, gap in gaps.items() if gap <= 1e-6]
        assert start.same_as == (earlier[0] if earlier else None)
        if start.same_as is not None:
            twin = by_name[start.same_as]
            assert start.iterations == 0
            assert (start.path_length_m, start.objective, start.status) == (
                twin.path_length_m, twin.objective, twin.status)
    shared = sum(s.same_as is not None for s in result.starts)
    assert 0 < shared < len(result.starts) - 1, "none shared, or only one refined: the test shows nothing"



def coarse_case(**changes):
    """(coarse NLP, problem, its cold starts resampled on the coarse mesh) of the paper document."""
    from geoplan import collocation, planner

    p = geoplan.problem_from_dict(paper_document(**changes))
    moving = planner.moves_inactive(p)
    coarse = collocation.build_nlp(p.robot, p.metric, p.active, planner.COARSE_INTERVALS, p.degree, p.free_ends,
                                   moving=moving)
    fine = collocation.build_nlp(p.robot, p.metric, p.active, p.intervals, p.degree, p.free_ends, moving=moving)
    guesses = [coarse.resample(g) for n, g in planner.initial_guesses(p, fine).items() if n != "straight_line_ik"]
    return coarse, p, guesses


@pytest.mark.parametrize("wrist", [np.pi / 2, 1.2], ids=["inactive_at_rest", "inactive_moving"])
def test_a_joint_solve_of_copies_is_the_solve_of_one(wrist):
    """Four copies of one start solved together take the steps of that start's own solve: each
    ends within 1e-9 rad of it, after as many iterations, and the four share IPOPT's status and
    split its time; also where an inactive joint moves (the metric sees its rate)."""
    coarse, p, guesses = coarse_case(start=[0.4, 0.9, -1.2, np.pi / 2, 0], goal=[2.6, 0.3, -2.0, wrist, 0])
    assert coarse.moving == (wrist != np.pi / 2)
    alone = coarse.solve(p.start, p.goal, guesses[0], p.regularization)
    together = coarse.solve_many(p.start, p.goal, [guesses[0]] * 4, p.regularization)
    assert alone.success and alone.iterations > 5
    for solution in together:
        assert np.abs(solution.path.control - alone.path.control).max() <= 1e-9
        assert (solution.success, solution.status, solution.iterations) == (True, alone.status, alone.iterations)
        assert solution.objective == pytest.approx(alone.objective, rel=1e-12)
    assert len({s.solve_time_s for s in together}) == 1


def test_a_joint_solve_that_fails_is_solved_one_by_one():
    """Where the joint solve does not converge (here: 3 iterations allowed), every start is
    solved on its own: its own status, iterations and objective."""
    from geoplan import collocation

    coarse, p, guesses = coarse_case(start=[0.4, 0.9, -1.2, np.pi / 2, 0], goal=[2.6, 0.3, -2.0, np.pi / 2, 0])
    limited = collocation.CollocationNLP(p.robot, p.metric, p.active, coarse.intervals, p.degree)
    limited.options = dict(limited.options, **{"ipopt.max_iter": 3})
    together = limited.solve_many(p.start, p.goal, guesses, p.regularization)
    for guess, solution in zip(guesses, together):
        alone = limited.solve(p.start, p.goal, guess, p.regularization)
        assert not solution.success and solution.iterations == 3
        assert solution.objective == alone.objective


def test_free_ends_are_solved_one_by_one(monkeypatch):
    """An NLP with constraints (a Cartesian goal) is never solved jointly."""
    from geoplan import collocation

    coarse, p, guesses = coarse_case(goal={"position": [0.290268, 0.051182, 0.254939]})
    monkeypatch.setattr(collocation.CollocationNLP, "_joint_solver",
                        lambda *args: pytest.fail("a joint solve of an NLP with constraints"))
    assert len(coarse.solve_many(p.start, p.goal, guesses, p.regularization)) == len(guesses)


def test_the_nlps_energy_is_the_paths_where_the_tool_passes_the_joint_1_axis():
    """On fixed meshes (refine false), an elbow flip whose tool passes 0.5 mm from the joint-1
    axis, where G changes within millimetres. The NLP's energy is the planned path's, int |dp/ds|^2 ds on a 32000 x 8-point
    Gauss grid, to 1e-5 (the 8-point rule's error here is about 1e-6), and the shortest path
    hardly depends on the mesh: 50, 100 and 200 intervals agree to 3e-4 in length (they are
    0.59900, 0.59894 and 0.59901 m: the 200-interval refine stops in a local minimum 4e-4 above
    the 100-interval path's energy, which its mesh contains). With the energy integrated at the
    d = 5 collocation points only, the NLP's energy was 2 to 14 % below the path's, the paths
    were 0.6008, 0.6064 and 0.6047 m long, and joint 1 swung back and forth near the axis."""
    from geoplan.measures import end_effector_speeds, quadrature_grid

    start, goal = [-1.8924, 0.0598, 1.2967, np.pi / 2, 0], [-2.467, -0.1436, -1.6144, np.pi / 2, 0]
    kin, lengths = kinematics(YOUBOT), []
    for intervals in (50, 100, 200):
        result = geoplan.plan(problem(start, goal, compare=[], collocation={"intervals": intervals, "refine": False}))
        s, w = quadrature_grid(result.path, 32000)
        energy = w @ end_effector_speeds(kin, result.path, s) ** 2
        assert result.solved and abs(result.chosen.objective / energy - 1) <= 1e-5
        lengths.append(result.path_length_m)
    assert max(lengths) / min(lengths) - 1 <= 3e-4, lengths


def test_small_meshes_are_solved_directly():
    """Under DIRECT_BELOW intervals there is no coarse stage."""
    from geoplan import planner

    result = geoplan.plan(problem(LIMIT_START, LIMIT_GOAL, compare=[],
                                  collocation={"intervals": planner.DIRECT_BELOW - 1}))
    assert result.solved and len(result.starts) > 1
    assert all(s.coarse_iterations == 0 and s.same_as is None for s in result.starts)


def test_the_singular_value_check_of_the_line_is_numpys_svd():
    """guesses._singular_values_at_least (a determinant bound, SVD where it does not decide)
    agrees with numpy's SVD on 4000 random 3 x k Jacobians one by one, k = 1 to 5, built from
    their singular values: the smallest within a factor 2 of the threshold, the others up to 10."""
    from geoplan.guesses import _singular_values_at_least

    rng = np.random.default_rng(1)
    for k in range(1, 6):
        r = min(3, k)
        for bound in (1e-6, 1e-3, 1e-2, 0.1):
            u = np.linalg.qr(rng.normal(size=(200, 3, 3)))[0][:, :, :r]
            v = np.linalg.qr(rng.normal(size=(200, k, k)))[0][:, :, :r]
            sigma = np.exp(rng.uniform(np.log(bound), np.log(10), size=(200, r)))
            sigma[:, -1] = bound * rng.uniform(0.5, 2, size=200)
            for jac in np.einsum("mir,mr,mjr->mij", u, sigma, v)[:, None]:
                smallest = np.linalg.svd(jac, compute_uv=False).min()
                assert _singular_values_at_least(jac, bound) == (smallest >= bound), (k, bound, smallest)


def _problem_file(name, **changes):
    """A shipped problem file, with ``changes`` to its keys."""
    import yaml

    path = ROOT / "problems" / f"{name}.yaml"
    return geoplan.problem_from_dict({**yaml.safe_load(path.read_text()), **changes}, file=str(path))


def _without_times(starts):
    from dataclasses import replace

    return [replace(start, solve_time_s=0.0) for start in starts]


@pytest.mark.parametrize("name", ["youbot_obstacle", "youbot_several_minima"])
def test_starts_in_two_processes_give_the_one_process_plan(name, monkeypatch):
    """With multistart, plan_path(jobs=2) solves the starts after the line's in two forked
    processes (every one of them: forked_map is asked for all) and returns the one-process plan
    exactly: every start's record but its time, and the chosen path's control points. Obstacles:
    seven independent solves; several minima: cold starts, some of them twins of earlier ones."""
    from geoplan import planner

    p = _problem_file(name, multistart=True)
    one = geoplan.plan_path(p)
    asked = []
    real = planner.forked_map
    monkeypatch.setattr(planner, "forked_map", lambda f, items, jobs: asked.append((len(items), jobs)) or real(f, items, jobs))
    two = geoplan.plan_path(p, jobs=2)
    fine = sum(s.same_as is None for s in one.starts if s.guess != "straight_line_ik")
    assert asked == [(fine, 2)] and fine >= 2
    assert _without_times(two.starts) == _without_times(one.starts)
    assert np.array_equal(two.path.control, one.path.control)
    assert two.path_length_m == one.path_length_m


def test_starts_after_one_at_the_bound_are_left_out_in_parallel_too(monkeypatch):
    """A start that reaches the metric's bound ends the search: solved in parallel, the starts
    after it are dropped, as in one process, where they are never solved."""
    from dataclasses import replace

    from geoplan import planner

    real = planner._solve_start

    def at_bound_from_the_second(*args):
        run = real(*args)
        return replace(run, reached_bound=run.start.guess == "via_q1+")

    monkeypatch.setattr(planner, "_solve_start", at_bound_from_the_second)
    p = _problem_file("youbot_obstacle", multistart=True, collocation={"intervals": 10})
    one, two = geoplan.plan_path(p), geoplan.plan_path(p, jobs=2)
    assert [s.guess for s in one.starts] == ["straight_line_ik", "joint_linear", "via_q1+"]
    assert _without_times(two.starts) == _without_times(one.starts)


@pytest.mark.parametrize("jobs", [0, -2, 2.5, "2", True, None])
def test_jobs_that_are_not_a_count_of_processes_are_refused(jobs):
    """plan and plan_path take jobs >= 1, a whole number: anything else is a ValueError naming it
    (0 and -2 ran in one process, 2.5 reached the process pool, "2" raised a TypeError)."""
    problem = geoplan.problem_from_dict(paper_document())
    for verb in (geoplan.plan_path, geoplan.plan):
        with pytest.raises(ValueError, match=rf"^jobs: got {re.escape(repr(jobs))}: must be a whole number of at least 1$"):
            verb(problem, jobs=jobs)


def test_plan_refuses_jobs_before_it_prepares_anything(monkeypatch):
    """plan(jobs=0) raises before compare.prepare, which may set the background compiler going."""
    from geoplan import pipeline

    monkeypatch.setattr(pipeline, "prepare", lambda problem: pytest.fail("prepared for a refused call"))
    with pytest.raises(ValueError, match="^jobs: got 0"):
        geoplan.plan(geoplan.problem_from_dict(paper_document()), jobs=0)


def test_polishing_never_lengthens_the_path():
    """All six UR5 joints by arc length (rank 3: eps 1e-4, polished towards 1e-6). At eps 1e-6 this
    problem's solve swings the joints by up to 5.9 rad between the NLP's Gauss points (objective
    0.889, energy on the dense quadrature 1.53) and lengthens the path from 0.951 to 1.013 m; a
    polished solve is kept only if it does not lengthen the path, so the plan is at most as long
    as its chosen start's solution before polishing."""
    doc = {"name": "ur5_six_joints", "robot": {"urdf": str(ROOT / "problems" / "robots" / "ur5.urdf"), "tip": "tool0"},
           "metric": "arc_length", "active": [1, 2, 3, 4, 5, 6], "compare": [], "multistart": False,
           "start": [0.7249860371262928, -0.7308754819569286, 2.9678590549779478, 3.021177535771528,
                     1.1657946707540436, 0.9453635139748175],
           "goal": [1.1840457287093609, -0.6979272767969258, -2.1781184642727256, 1.391652284819048,
                    0.15930590645297404, -1.1922854594059253]}
    problem = geoplan.problem_from_dict(doc)
    assert problem.regularization == 1e-4
    plan = geoplan.plan_path(problem)
    assert plan.solved
    assert plan.path_length_m <= plan.chosen.path_length_m * (1 + 1e-9), (plan.path_length_m, plan.chosen.path_length_m)


AT_REST = [0.0, 0.5, 1.0, 1.5, 0.0]


@pytest.mark.parametrize("changes", [
    {"metric": "kinetic_energy"}, {},
    {"goal": {"position": None}},  # p(AT_REST), set below: its IK is the start
    {"obstacles": [{"center": [0.3, 0.3, 0.3], "radius": 0.05}]}], ids=["kinetic", "arc", "cartesian", "obstacle"])
def test_a_goal_equal_to_the_start_stays_there(changes):
    """start == goal (a Cartesian goal at the start's tool, whose IK is the start, too): the plan
    is the path at rest, of length and energy exactly 0 (the least in any metric), from the first
    start with nothing to solve, and its trajectory one row at rest. It was a path wiggling by
    1e-11 rad after 8 starts (and 2 refinements to 203 intervals, an estimate of 2e-5 'not within
    the tolerance'), retimed at the acceleration limit for 0.4 ms; with the Cartesian goal its
    ratio to the straight line (1e-16 m) was 223682."""
    doc = paper_document(**{"start": AT_REST, "goal": AT_REST, "timing": {}, **changes})
    if "position" in doc["goal"]:  # exactly the start's tool
        doc["goal"] = {"position": np.asarray(kinematics(YOUBOT).position(np.array(AT_REST))).ravel().tolist()}
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    plan = result.planned
    assert result.solved and plan.path_length_m == 0.0 and plan.sqrt_energy == 0.0 and plan.straight_line_m == 0.0
    assert np.all(plan.path.control == np.array(AT_REST)[:, None]) and result.summary()["length_ratio"] == 1.0
    assert len(plan.starts) == 1 and plan.chosen.solver == "at_rest"
    assert "obstacles" in changes or (plan.mesh.stopped == "lower_bound" and plan.mesh.tolerance_met)
    trajectory = result.trajectory
    assert trajectory.duration_s == 0.0 and len(trajectory.times) == 1
    assert np.all(trajectory.velocities == 0) and np.all(trajectory.accelerations == 0)
