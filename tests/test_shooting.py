"""The paper's method: Christoffel symbols by AD, ODE shooting, and its agreement with collocation."""

import casadi as ca
import numpy as np
import pytest

import geoplan
import oracle
from conftest import ROOT, MatrixOnly, needs_compiler, paper_document
from geoplan.cli import main
from geoplan.compare import geodesic_residual
from geoplan.geodesic import equation_for, geodesic_equation
from geoplan.kinematics import kinematics
from geoplan.metrics import ArcLength, JointSpace, Regularized
from geoplan.robot import YOUBOT

RNG = np.random.default_rng(3)
CONFIGS = RNG.uniform(YOUBOT.lower, YOUBOT.upper, size=(20, 5))
CONFIGS[:, 3] = np.pi / 2


def exact_initial_velocity():
    """theta'(0) = Jp(start)^-1 (p(goal) - p(start)), notes/math.md."""
    jac = np.asarray(kinematics(YOUBOT).jacobian(oracle.PAPER_START))[:, :3]
    return np.linalg.solve(jac, oracle.position(oracle.PAPER_GOAL) - oracle.position(oracle.PAPER_START))


@pytest.mark.parametrize("q", CONFIGS)
def test_christoffel_symbols_match_notes(q):
    """Gamma^1_13 and Gamma^1_12 (and their symmetric twins) equal the corrected closed forms (1e-10)."""
    gamma = geodesic_equation(YOUBOT, ArcLength(), (0, 1, 2)).christoffel_array(q)
    assert gamma[0, 0, 2] == pytest.approx(oracle.christoffel_1_13(q), abs=1e-10)
    assert gamma[0, 2, 0] == pytest.approx(oracle.christoffel_1_13(q), abs=1e-10)
    assert gamma[0, 0, 1] == pytest.approx(oracle.christoffel_1_12(q), abs=1e-10)


@pytest.mark.parametrize("q", CONFIGS[:8])
def test_integrated_form_is_eq1(q):
    """The right-hand side the integrator uses is -Gamma(v, v) of eq. 2 (1e-12)."""
    eq = geodesic_equation(YOUBOT, ArcLength(), (0, 1, 2))
    v = RNG.normal(size=3)
    acc = np.asarray(eq.rhs(np.concatenate([q[:3], v]), 0.0, q, q)).ravel()[3:]
    expected = -np.einsum("ikj,k,j->i", eq.christoffel_array(q), v, v)
    assert np.abs(acc - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())



EMBEDDED = [(ArcLength(), (0, 1, 2)), (Regularized(ArcLength(), 1e-3), (0, 1, 2, 3)),
            (Regularized(JointSpace(), 1e-3), (1, 3))]


@pytest.mark.parametrize("metric, active", EMBEDDED)
def test_embedding_pulls_back_to_the_metric(metric, active):
    """J_a^T J_a of a metric's embedding phi (J_a = dphi/dq_a) is its G, at 20 random
    configurations (1e-13 relative)."""
    q = ca.SX.sym("q", 5)
    jac = ca.jacobian(metric.embedding(YOUBOT, q, active), q)[:, list(active)]
    pulled = ca.Function("pulled", [q], [ca.mtimes(jac.T, jac)])
    plain = ca.Function("plain", [q], [metric.inner_product_matrix(YOUBOT, q, active)])
    for config in CONFIGS:
        g = np.asarray(plain(config))
        assert np.abs(np.asarray(pulled(config)) - g).max() <= 1e-13 * np.abs(g).max()


@pytest.mark.parametrize("metric, active", EMBEDDED)
def test_embedded_geodesic_equation_is_the_metric_one(metric, active):
    """The geodesic equation built from the embedding equals the one built from G and its
    derivatives, with the inactive joints moving (the metric then depends on s), at 20 random
    states (1e-11 relative): the same equation, two formulas."""
    k = len(active)
    fast = geodesic_equation(YOUBOT, metric, active).rhs
    generic = geodesic_equation(YOUBOT, MatrixOnly(metric), active).rhs
    ends = RNG.uniform(YOUBOT.lower, YOUBOT.upper, size=(10, 2, 5))  # joints 4 and 5 moving too
    for start, goal in ends:
        for s in (0.0, 0.7):
            y = np.concatenate([start[list(active)], RNG.normal(size=k)])
            expected = np.asarray(generic(y, s, start, goal)).ravel()
            got = np.asarray(fast(y, s, start, goal)).ravel()
            assert np.abs(got - expected).max() <= 1e-11 * max(1.0, np.abs(expected).max())



@pytest.mark.parametrize("metric, active", [EMBEDDED[0], (MatrixOnly(ArcLength()), (0, 1, 2))])
def test_equation_at_rest_is_the_moving_one_at_rest(metric, active):
    """Where the inactive joints do not move, equation_for takes the equation built for them at
    rest; it equals the general one there at 20 random states (1e-12 relative), and the general
    one is taken as soon as one inactive joint moves."""
    inactive = [j for j in range(5) if j not in active]
    general = geodesic_equation(YOUBOT, metric, active).rhs
    for config in CONFIGS:
        goal = config.copy()
        goal[list(active)] = RNG.uniform(YOUBOT.lower, YOUBOT.upper)[list(active)]
        eq = equation_for(YOUBOT, metric, active, config, goal)
        assert not eq.moving
        y = np.concatenate([config[list(active)], RNG.normal(size=len(active))])
        expected = np.asarray(general(y, 0.3, config, goal)).ravel()
        got = np.asarray(eq.rhs(y, 0.3, config, goal)).ravel()
        assert np.abs(got - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())
    goal[inactive[0]] += 0.1
    assert equation_for(YOUBOT, metric, active, CONFIGS[-1], goal).moving


def test_initial_value_shooting_traces_a_straight_line():
    """From any initial conditions (away from singularities) the arc-length geodesic moves the
    end-effector on a straight line at constant speed: p(s) = p(0) + s Jp(q0) v0 (1e-9 m)."""
    kin, rng = kinematics(YOUBOT), np.random.default_rng(0)  # its own: RNG's draws depend on test order
    checked = 0
    for q0 in CONFIGS[:10]:
        direction = rng.normal(size=3)
        jac = np.asarray(kin.jacobian(q0))[:, :3]
        v0 = np.linalg.solve(jac, 0.05 * direction / np.linalg.norm(direction))
        flow = geoplan.shoot(YOUBOT, ArcLength(), (0, 1, 2), q0, v0)
        if not flow.success:  # a start 6 mm from a singularity, or a line into one: the flow stops
            continue
        s = np.linspace(0, 1, 41)
        p = kin.position_many(flow(s))
        expected = oracle.position(q0) + np.outer(s, jac @ v0)
        assert np.abs(p - expected).max() <= 1e-9
        checked += 1
    assert checked >= 9, f"only {checked} of 10 flows integrated: the test shows too little"


def test_shooting_recovers_exact_initial_velocity(paper_result):
    """Paper example: v0 to 1e-8, endpoint error <= 1e-9 rad, within 1e-6 rad of collocation,
    equal lengths to 1e-9 m."""
    shooting = paper_result.summary()["methods"]["shooting"]
    assert shooting["status"] == "solved"
    assert np.abs(np.array(shooting["initial_velocity"]) - exact_initial_velocity()).max() <= 1e-8
    assert shooting["endpoint_error_rad"] <= 1e-9
    assert shooting["max_deviation_rad"] <= 1e-6
    assert abs(shooting["path_length_m"] - paper_result.path_length_m) <= 1e-9


def test_shooting_without_collocation_guess():
    """Started from the documented default (the joint-linear slope) Newton still converges."""
    shot = geoplan.solve_shooting(YOUBOT, ArcLength(), (0, 1, 2), oracle.PAPER_START, oracle.PAPER_GOAL)
    assert shot.solved and shot.iterations >= 2
    assert np.abs(shot.initial_velocity - exact_initial_velocity()).max() <= 1e-8


def test_geodesic_residual_is_small_and_shrinks():
    """Residual of eq. 1 on the collocation path <= 1e-5 at 50 intervals, decreasing with N."""
    residuals = []
    for n in (25, 50, 100):
        problem = geoplan.problem_from_dict(paper_document(collocation={"intervals": n}))
        residuals.append(geodesic_residual(problem, geoplan.plan_path(problem)))
    assert residuals[1] <= 1e-5
    assert residuals[0] > residuals[1] > residuals[2]


def test_the_residual_says_where_it_peaks_and_how_ill_conditioned_the_metric_is_there():
    """youbot_pose's residual (0.018 at 50 intervals, while its length has converged to 1e-12
    and shooting from collocation's slope stays within 1e-7 rad of its path) peaks next to the
    goal, where G + eps I is ill-conditioned and magnifies the path's discretisation error:
    the reported s is where the residual peaks, and the condition number there is that of the
    pose metric from central differences of the tool pose (to 1e-4; the differences' error in G
    is 1e-10 against its smallest eigenvalue, 2e-5)."""
    from geoplan.compare import residual_and_where
    from geoplan.kinematics import tool_pose
    from geoplan.path import mesh_samples

    problem = geoplan.load_problem(ROOT / "problems" / "youbot_pose.yaml")
    plan = geoplan.plan_path(problem)
    residual, s, condition = residual_and_where(problem, plan)
    samples = mesh_samples(plan.path.mesh, 20, interior=True)
    eq = equation_for(YOUBOT, Regularized(problem.metric, plan.final_regularization), problem.active,
                      plan.start, plan.goal)
    profile = np.abs(eq.residual(plan.path, samples, plan.start, plan.goal)).max(axis=1)
    assert s == samples[np.argmax(profile)] and s > 0.99 and residual > 1e-3
    q_sym = ca.SX.sym("q", 5)
    pose = ca.Function("pose", [q_sym], [tool_pose(YOUBOT, q_sym)])
    q, h, w = plan.path(s)[0], 1e-6, problem.metric.rotation_weight
    rotation, columns = np.asarray(pose(q))[:3, :3], []
    for j in range(5):
        plus, minus = (np.asarray(pose(q + sign * h * np.eye(5)[j])) for sign in (1, -1))
        omega = rotation.T @ (plus[:3, :3] - minus[:3, :3]) / (2 * h)  # skew: the body rate
        columns.append(np.r_[w * omega[2, 1], w * omega[0, 2], w * omega[1, 0], (plus[:3, 3] - minus[:3, 3]) / (2 * h)])
    jacobian = np.array(columns).T
    g = jacobian.T @ jacobian + plan.final_regularization * np.eye(5)
    assert condition == pytest.approx(np.linalg.cond(g), rel=1e-4) and condition > 1e4


def test_identity_metric_gives_joint_linear_path():
    """With G = I both collocation and shooting give the joint-space straight line (1e-9 rad)."""
    doc = paper_document(metric="joint_space")
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    s = np.linspace(0, 1, 101)
    line = oracle.PAPER_START + np.outer(s, oracle.PAPER_GOAL - oracle.PAPER_START)
    assert np.abs(result.path(s) - line).max() <= 1e-9
    assert result.summary()["methods"]["shooting"]["status"] == "solved"
    assert np.abs(result.alternatives["shooting"](s) - line).max() <= 1e-9


def test_shooting_failure_near_joint1_axis_is_a_result(tmp_path, capsys):
    """A straight line through the joint-1 axis, where theta1 must flip by pi (g11 = 0 there):
    shooting fails with a reason, collocation is solved, exit code 0, no shooting.csv."""
    start, _ = oracle.ik(np.array([0.15, 0.05, 0.2]), (1, 1), 0.3)
    goal, _ = oracle.ik(np.array([-0.15, -0.05, 0.25]), (1, 1), -2.8)
    p0, p1 = oracle.position(start), oracle.position(goal)
    axis_s = -p0[0] / (p1[0] - p0[0])
    assert np.hypot(*(p0 + axis_s * (p1 - p0))[:2]) < 1e-12  # the line meets the axis
    import yaml
    path = tmp_path / "axis.yaml"
    path.write_text(yaml.safe_dump(paper_document(name="axis", start=start.tolist(), goal=goal.tolist())))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "ODE shooting failed" in err and len(err.strip().splitlines()) == 1
    import json
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "solved"
    assert summary["methods"]["shooting"]["status"] == "failed"
    assert summary["methods"]["shooting"]["message"]
    assert not (tmp_path / "out" / "shooting.csv").exists()


def test_shooting_csv_has_path_columns(tmp_path):
    """shooting.csv: the columns of path.csv, and it ends at the goal (1e-9 rad)."""
    from conftest import PAPER_FILE
    assert main(["run", str(PAPER_FILE), "--out", str(tmp_path)]) == 0
    table = np.genfromtxt(tmp_path / "shooting.csv", delimiter=",", names=True)
    assert table.dtype.names == ("s", "q1", "q2", "q3", "q4", "q5", "x", "y", "z")
    end = np.array([table[f"q{j}"][-1] for j in range(1, 6)])
    assert np.abs(end - oracle.PAPER_GOAL).max() <= 1e-9


def test_compare_can_be_switched_off():
    result = geoplan.plan(geoplan.problem_from_dict(paper_document(compare=[])))
    assert set(result.summary()["methods"]) == {"collocation"}


@pytest.mark.parametrize("sensitivity", [False, True])
def test_native_loop_integrates_like_the_python_loop(monkeypatch, sensitivity):
    """The adaptive loop compiled around the step and the Python one implement the same control;
    their error norms differ in the last bits (summation order), and the error estimate is a
    difference of nearly equal stages, so step sizes drift apart by ~1e-9. They agree to the
    tolerance: the same number of steps (+-1) and both flows within 1e-9 rad on 201 points."""
    from geoplan.integrator import integrate, steps_of

    eq = geodesic_equation(YOUBOT, ArcLength(), (0, 1, 2))
    if steps_of(eq).native(sensitivity) is None:
        pytest.skip("no C compiler (or GEOPLAN_JIT=0): only the Python loop exists")
    kin, start = kinematics(YOUBOT), oracle.PAPER_START
    dp = np.diff(kin.position_many(np.stack([start, oracle.PAPER_GOAL])), axis=0)[0]
    v0 = np.linalg.solve(kin.jacobian_many(start)[0][:, :3], dp)  # the line's initial velocity
    native = integrate(eq, start, v0, sensitivity=sensitivity)
    monkeypatch.setattr(steps_of(eq), "native", lambda sensitivity: None)  # no native loop
    python = integrate(eq, start, v0, sensitivity=sensitivity)
    assert native.success and python.success and abs(len(native.knots) - len(python.knots)) <= 1
    s = np.linspace(0, 1, 201)
    for order in (0, 1):
        assert np.abs(native(s, order) - python(s, order)).max() <= 1e-9
    if sensitivity:
        assert np.abs(native.sensitivity - python.sensitivity).max() <= 1e-8


@needs_compiler
def test_a_flow_swaps_to_the_compiled_step_built_while_it_runs(monkeypatch, tmp_path):
    """On a machine's first use the step runs interpreted while the background compiler builds
    it; the Python loop takes the library when it appears (here: built after 3 looks, so
    mid-flow) and goes on with it. The flow is the interpreted flow, bit for bit."""
    from geoplan import compiled as jit
    from geoplan import integrator
    from geoplan.geodesic import GeodesicEquation

    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("GEOPLAN_COMPILE")
    monkeypatch.setattr(jit, "_builder_running", lambda cache: True)  # no builder: the test builds
    kin, start = kinematics(YOUBOT), oracle.PAPER_START
    dp = np.diff(kin.position_many(np.stack([start, oracle.PAPER_GOAL])), axis=0)[0]
    v0 = np.linalg.solve(kin.jacobian_many(start)[0][:, :3], dp)

    def flow(after=None):
        eq = GeodesicEquation(YOUBOT, ArcLength(), (0, 1, 2))  # not cached: steps of its own
        looks = []  # whether each look found the step compiled

        def upgraded(function):
            if len(looks) + 1 == after:
                jit._build_queue(tmp_path)
            function = jit.upgraded(function)
            looks.append(id(function) in jit._LIBRARY_OF)
            return function

        monkeypatch.setattr(integrator, "upgraded", upgraded)
        return integrator.integrate(eq, start, v0, sensitivity=True), looks

    interpreted, looks = flow()
    assert not any(looks)  # nothing was built
    for library in tmp_path.glob("*.so"):
        library.unlink()
    swapped, looks = flow(after=3)
    assert looks == [False, False] + [True] * (len(looks) - 2) and len(looks) >= 4, looks
    for name in ("knots", "states", "stages", "sensitivity"):
        assert np.array_equal(getattr(swapped, name), getattr(interpreted, name)), name


def test_redundant_arm_shooting_reaches_the_rounding_floor():
    """The planar 3R (three joints for a point in the plane; metric G + 1e-6 I after polishing):
    shooting reaches the goal to 1e-9 rad (the stall tolerance, should Newton stall on the
    flow's rounding noise), and its tool runs the straight line (length to 1e-9 m)."""
    result = geoplan.plan(geoplan.load_problem(ROOT / "problems" / "planar3r.yaml"))
    shooting = result.summary()["methods"]["shooting"]
    assert shooting["status"] == "solved", shooting["message"]
    assert shooting["endpoint_error_rad"] <= 1e-9
    assert abs(shooting["path_length_m"] - result.straight_line_m) <= 1e-9


def test_shooting_messages_count_in_words():
    """'1 iteration', '3 iterations': the messages users read in summary.json and on stderr."""
    from geoplan.shooting import _count, _gave_up

    assert _count(1) == "1 iteration" and _count(0) == "0 iterations" and _count(3) == "3 iterations"
    assert " in 1 Newton iteration (" in _gave_up(1) and " in 2 Newton iterations (" in _gave_up(2)


def test_the_papers_shooting_does_not_use_collocation(paper_result):
    """`shooting` starts from the joint-linear slope goal_a - start_a and says so: given a plan
    whose path is replaced by another, its row is the same to the bit; `shooting_from_collocation`
    starts from the plan's own q_a'(0), and both reach the exact initial velocity (1e-8)."""
    from dataclasses import replace

    from geoplan.compare import shooting, shooting_from_collocation
    from geoplan.path import joint_linear

    problem, planned = paper_result.problem, paper_result.planned
    a = list(problem.active)
    ours = shooting(problem, planned)
    assert ours.seed == "joint_linear_slope"
    assert np.array_equal(ours.seed_velocity, planned.goal[a] - planned.start[a])
    other = shooting(problem, replace(planned, path=joint_linear(planned.start, planned.start + 0.1)))
    assert np.array_equal(other.initial_velocity, ours.initial_velocity) and other.iterations == ours.iterations
    check = shooting_from_collocation(problem, planned)
    assert check.seed == "collocation" and np.array_equal(check.seed_velocity, planned.path(0.0, 1)[0, a])
    assert check.iterations < ours.iterations  # it starts next to the answer
    for row in (ours, check):
        assert row.status == "solved"
        assert np.abs(row.initial_velocity - exact_initial_velocity()).max() <= 1e-8


def test_a_metric_given_by_name_is_the_problem_files_metric():
    """shoot and solve_shooting take a metric by its problem-file name: the same flow, to the
    last bit, as with the metric object, and the paper example's geodesic from the exact slope
    (notes/math.md) ends on the goal within Newton's tolerance."""
    start, velocity = oracle.PAPER_START, exact_initial_velocity()
    by_name = geoplan.shoot(YOUBOT, "arc_length", (0, 1, 2), start, velocity)
    by_object = geoplan.shoot(YOUBOT, ArcLength(), (0, 1, 2), start, velocity)
    assert np.array_equal(by_name.states, by_object.states)
    solved = geoplan.solve_shooting(YOUBOT, "arc_length", [0, 1, 2], start, oracle.PAPER_GOAL)
    assert solved.solved and solved.endpoint_error_rad <= 1e-11


@pytest.mark.parametrize("arguments, said", [
    (dict(metric="arc_lenght"), "metric: got 'arc_lenght': must be one of arc_length, joint_space, pose, kinetic_energy"),
    (dict(active=[0, 1, 7]), "active: got [0, 1, 7]: must be distinct joint indices in 0..4"),
    (dict(active=[0, 1, 1]), "active: got [0, 1, 1]: must be distinct joint indices in 0..4"),
    (dict(active=[0, 1.5, 2]), "active: got [0, 1.5, 2]: must be joint indices (0-based)"),
    (dict(start=[0, 0.5, 1]), "start: got [0, 0.5, 1]: must be 5 finite numbers [rad]"),
    (dict(start=[0, 0.5, 1, np.nan, 0]), "start: got [0, 0.5, 1, nan, 0]: must be 5 finite numbers [rad]"),
    (dict(velocity=[0.1, 0.1]), "velocity: got [0.1, 0.1]: must be 3 finite numbers [rad per unit s]"),
    (dict(velocity=["a", 0.1, 0.1]), "velocity: got ['a', 0.1, 0.1]: must be 3 finite numbers [rad per unit s]"),
])
def test_shoot_refuses_arguments_of_the_wrong_kind_in_one_line(arguments, said):
    """A wrong metric name, joint index or vector: a one-line ValueError naming the argument, its
    value and what is allowed (it was an AttributeError, an IndexError, or a flow of garbage)."""
    given = dict(metric="arc_length", active=[0, 1, 2], start=[0, 0.5, 1, 1.5, 0], velocity=[0.1, 0.1, 0.1])
    given.update(arguments)
    with pytest.raises(ValueError) as error:
        geoplan.shoot(YOUBOT, **given)
    assert str(error.value).startswith(said) and "\n" not in str(error.value)
