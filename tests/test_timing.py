"""TOPP-RA retiming: limits kept on a dense resample, time-optimal, on the path, failures reported."""

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml

import geoplan
import oracle
from conftest import PAPER_FILE, ROOT, needs_compiler, paper_document
from geoplan.cli import main
from geoplan.dynamics import dynamics
from geoplan.path import joint_linear
from geoplan.robot import YOUBOT
from geoplan.timing import Limits, retime, retime_for

VEL = np.full(5, np.pi / 2)
ACC = np.full(5, 2.0)


@pytest.fixture(scope="module")
def paper_trajectory(paper_result):
    """The shipped paper problem retimes with torque limits on."""
    assert paper_result.problem.timing.torque
    return paper_result.trajectory


def test_limits_hold_on_dense_resample(paper_trajectory):
    """Velocity and acceleration within their limits (ratios <= 1), torque <= 1.01, recomputed
    here on 20001 samples; the acceleration limit binds (ratio >= 0.999)."""
    traj = paper_trajectory
    assert traj.solved
    t = np.linspace(0, traj.duration_s, 20001)
    q, qd, qdd = traj.evaluate(t), traj.evaluate(t, 1), traj.evaluate(t, 2)
    assert np.max(np.abs(qd) / VEL) <= 1.0
    assert 0.999 <= np.max(np.abs(qdd) / ACC) <= 1.0
    tau = dynamics(YOUBOT).torques(q, qd, qdd)
    assert np.max(np.abs(tau) / YOUBOT.torque_limits) <= 1.01
    assert traj.max_velocity_ratio <= 1.0 and traj.max_acceleration_ratio <= 1.0


def resampled_ratios(traj, limits, samples=20001) -> tuple[float, float]:
    """Largest |qd| / velocity limit and |qdd| / acceleration limit on ``samples`` uniform times."""
    t = np.linspace(0, traj.duration_s, samples)
    return (float(np.max(np.abs(traj.evaluate(t, 1)) / limits.velocity)),
            float(np.max(np.abs(traj.evaluate(t, 2)) / limits.acceleration)))


def between_knots(knots, per_interval=64):
    """``per_interval`` evenly spaced s inside every interval between two spline knots."""
    return (knots[:-1, None] + np.diff(knots)[:, None] * (np.arange(per_interval) + 0.5) / per_interval).ravel()


@pytest.mark.parametrize("name", ["youbot_joint_limit", "youbot_several_minima", "youbot_past_the_axis"])
def test_limits_hold_where_the_path_turns_sharply(name):
    """Paths riding a joint limit turn sharply in joint space (|q''| up to 1.4e5 rad per unit s^2
    on youbot_several_minima), where TOPP-RA's gridpoints alone let the acceleration reach 2-3
    times its limit in between. The grid is refined there, and what remains of the excess is
    removed by a uniform slow-down: ratios <= 1 on 20001 samples and in the closed forms."""
    problem = geoplan.load_problem(ROOT / "problems" / f"{name}.yaml")
    result = geoplan.plan(replace(problem, compare=()))
    traj, limits = result.trajectory, result.problem.timing.limits
    assert traj.solved
    assert max(resampled_ratios(traj, limits)) <= 1.0
    assert traj.max_velocity_ratio <= 1.0 and traj.max_acceleration_ratio <= 1.0


@pytest.mark.parametrize("name", ["youbot_paper", "youbot_several_minima"])
def test_the_trajectory_follows_the_path(name, monkeypatch):
    """The retimed trajectory follows a C2 spline through samples of the path, with knots added
    where it strays more than SPLINE_TOLERANCE = 1e-4 rad at 4 points per knot interval. Measured
    independently here (64 points per knot interval and 200001 evenly spaced s) it keeps within
    1.1e-4 rad: between the check's points the spline strayed up to 0.9 % further on 41 random
    youBot paths. The reported deviation is that largest one to 1 %. youbot_several_minima turns
    joint 1 by 1.1 rad while the tool passes 1 um from the joint-1 axis: with its 401 evenly
    spaced knots alone the spline strays 0.1 rad there, as it does here when MAX_KNOTS allows no
    more, which the message then says."""
    from geoplan import timing

    result = geoplan.plan(replace(geoplan.load_problem(ROOT / "problems" / f"{name}.yaml"), compare=()))
    traj = result.trajectory
    knots = traj.knots
    s = np.concatenate([np.linspace(0, 1, 200001),
                        between_knots(knots)])
    dense = np.abs(traj.spline(s) - result.path(s)).max()
    assert dense <= 1.1e-4 and abs(traj.path_deviation_rad - dense) <= 0.01 * dense
    assert traj.summary()["path_deviation_rad"] == traj.path_deviation_rad
    assert "strays" not in traj.message
    if name == "youbot_paper":
        assert traj.path_deviation_rad <= 1e-9 and len(knots) == timing.SPLINE_KNOTS
    else:
        monkeypatch.setattr(timing, "MAX_KNOTS", timing.SPLINE_KNOTS)
        capped = geoplan.timing.retime_for(result.problem, result.path)
        assert capped.path_deviation_rad > 1e-3 and "strays from the path by up to" in capped.message


def test_a_looser_path_tolerance_cuts_the_sharp_turns_and_is_faster():
    """timing.path_tolerance 1e-2 rad on youbot_several_minima: the trajectory keeps within 1.1
    times that of the path (64 points per knot interval), is shorter in time than at the
    default 1e-4 rad (it cuts the turn past the joint-1 axis; 41 random paths: 7.8 % shorter,
    median), still keeps the limits on 20001 samples (ratios <= 1, as every trajectory's since
    the uniform slow-down), and the summary says its tolerance."""
    doc = yaml.safe_load((ROOT / "problems" / "youbot_several_minima.yaml").read_text())
    tight = geoplan.plan(geoplan.problem_from_dict(dict(doc, compare=[])))
    doc["timing"] = {"path_tolerance": 1e-2}
    loose = geoplan.plan(geoplan.problem_from_dict(dict(doc, compare=[])))
    traj, limits = loose.trajectory, loose.problem.timing.limits
    knots = traj.knots
    s = between_knots(knots)
    assert traj.solved and 1e-3 < np.abs(traj.spline(s) - loose.path(s)).max() <= 1.1e-2
    assert traj.duration_s < 0.95 * tight.trajectory.duration_s
    assert max(resampled_ratios(traj, limits)) <= 1.0
    assert traj.summary()["path_tolerance_rad"] == 1e-2 and tight.trajectory.summary()["path_tolerance_rad"] == 1e-4


def test_the_trajectorys_overshoot_of_a_joint_limit_is_reported():
    """youbot_joint_limit's path rides a joint limit and stays inside it (0 rad); the spline its
    trajectory follows overshoots it slightly. The timing block reports by how much, as an
    independent check on 64 points per knot interval finds it (to 5 %), within the path
    tolerance (6e-6 rad here; at most 4e-5 on 41 random youBot paths)."""
    result = geoplan.plan(geoplan.load_problem(ROOT / "problems" / "youbot_joint_limit.yaml"))
    reported, spline = result.summary()["timing"]["max_limit_violation_rad"], result.trajectory.spline
    s = between_knots(result.trajectory.knots)
    q = spline(s)
    dense = max(0.0, np.max(YOUBOT.lower - q), np.max(q - YOUBOT.upper))
    assert result.summary()["max_limit_violation_rad"] == 0.0
    assert 0 < dense <= result.trajectory.path_tolerance_rad and abs(reported - dense) <= 0.05 * dense


def test_a_geodesic_past_the_joint_1_axis_retimes():
    """A 200-interval geodesic passing 3 um from the joint-1 axis turns joint 1 by 2.5 rad in
    2 % of s; TOPP-RA's speed fell to 0 on neighbouring gridpoints there (a 6e7 s duration,
    failed). The segments where it stalls are quartered as those that break a limit are: solved,
    velocity and acceleration within the limits on 20001 samples (torque to 1.005 on its check),
    and no faster than moving every joint at its velocity limit allows (int max_j |q_j'| / v_j ds,
    a lower bound)."""
    doc = paper_document(start=[-1.083628, 0.378818, -1.708037, np.pi / 2, 0],
                         goal=[1.392267, 0.475402, -0.861912, np.pi / 2, 0],
                         collocation={"intervals": 200}, compare=[],
                         timing=yaml.safe_load(PAPER_FILE.read_text())["timing"])
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    traj, limits = result.trajectory, result.problem.timing.limits
    assert result.solved and traj.solved, traj.message
    assert max(resampled_ratios(traj, limits)) <= 1.0 and traj.max_torque_ratio <= 1.005
    s = np.linspace(0, 1, 200001)
    assert traj.duration_s >= np.trapezoid(np.max(np.abs(result.path(s, 1)) / limits.velocity, axis=1), s)


def test_a_path_the_grid_cannot_resolve_is_slowed_down_and_says_so():
    """A path leaving its start as s^(1/4) (|q''| unbounded at s = 0), which no grid of
    MAX_GRIDPOINTS resolves: the trajectory still keeps the velocity and acceleration limits on
    20001 samples, slowed down uniformly, and its message says by how much and no longer calls
    it time-optimal."""
    import re

    from geoplan import timing as stage

    def path(s):
        s = np.asarray(s, dtype=float)
        return np.stack(np.broadcast_arrays(s**0.25, 0.3 * s, 0.0 * s), axis=-1)

    limits = Limits(VEL[:3], ACC[:3])
    traj = retime(path, limits)
    assert traj.solved and traj.slowdown > 1 + stage.LIMIT_SLACK
    assert max(resampled_ratios(traj, limits)) <= 1.0
    said = re.search(r"slowed down uniformly by ([0-9.e+]+) % from the time-optimal timing", traj.message)
    assert said and float(said.group(1)) == pytest.approx(100 * (traj.slowdown - 1), rel=5e-3), traj.message
    assert traj.message.startswith("TOPP-RA: under the limits;") and "exceeds" not in traj.message
    assert "gridpoints could not resolve the path" in traj.message


def test_limits_hold_on_random_problems(monkeypatch):
    """Ten seeded random youBot problems (joints 1-3 uniform in 90 % of their ranges, as in the
    benchmarks): every retimed collocation path keeps velocity and acceleration within the
    limits on 20001 samples. Without the grid refinement, the slow-down that keeps them costs
    more than 0.5 % of the duration on most of them; with it, at most LIMIT_SLACK / 2."""
    from geoplan import timing

    rng = np.random.default_rng(11)
    problems = []
    for _ in range(10):
        ends = rng.uniform(YOUBOT.lower * 0.9, YOUBOT.upper * 0.9, size=(2, 5))
        ends[:, 3:] = (np.pi / 2, 0.0)
        doc = paper_document(start=ends[0].tolist(), goal=ends[1].tolist(), multistart=False, compare=[],
                             timing={})
        problems.append(geoplan.problem_from_dict(doc))
    results = [geoplan.plan(p) for p in problems]
    for result in results:
        assert result.solved
        assert max(resampled_ratios(result.trajectory, result.problem.timing.limits)) <= 1.0
        assert 1.0 <= result.trajectory.slowdown <= 1 + timing.LIMIT_SLACK + 1e-12
    monkeypatch.setattr(timing, "REFINEMENTS", 0)
    unrefined = [geoplan.timing.retime_for(r.problem, r.path) for r in results]
    assert all(max(resampled_ratios(t, r.problem.timing.limits)) <= 1.0 for t, r in zip(unrefined, results))
    assert sum(t.slowdown > 1.005 for t in unrefined) >= 5


def test_rest_at_both_ends(paper_trajectory):
    """Velocity zero at both ends (1e-6 rad/s)."""
    qd = paper_trajectory.evaluate([0.0, paper_trajectory.duration_s], 1)
    assert np.abs(qd).max() <= 1e-6


def test_motion_stays_on_the_path(paper_result, paper_trajectory):
    """Every trajectory sample lies within 1e-6 rad of the planned path at some s (projection on a
    20001-point polyline of the path, whose chord error is ~1e-10 rad)."""
    s = np.linspace(0, 1, 20001)
    polyline = paper_result.path(s)
    for q in paper_trajectory.positions:
        i = np.argmin(np.linalg.norm(polyline - q, axis=1))
        best = np.inf
        for j in (max(i - 1, 0), min(i, len(s) - 2)):
            a, b = polyline[j], polyline[j + 1]
            u = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0, 1)
            best = min(best, np.linalg.norm(q - (a + u * (b - a))))
        assert best <= 1e-6


def acceleration_ceiling(d1: np.ndarray, d2: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """The largest x = sdot^2 at each sample for which some sddot keeps every joint within
    |q'' x + q' sddot| <= acc: joint j allows sddot in [-acc_j / |q'_j|, acc_j / |q'_j|] - beta_j x
    (beta = q'' / q'), so joints j and k agree while (beta_k - beta_j) x <= acc_j / |q'_j| +
    acc_k / |q'_k|; a joint at rest (q' = 0) needs |q''| x <= acc."""
    moving = np.abs(d1) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.where(moving, acc / np.abs(d1), np.inf)                  # (m, n)
        beta = np.where(moving, d2 / np.where(moving, d1, 1.0), 0.0)
        gap = beta[:, None, :] - beta[:, :, None]                          # [j, k]: beta_k - beta_j
        pairs = np.where(gap > 0, (half[:, :, None] + half[:, None, :]) / gap, np.inf)
        still = np.where(~moving & (np.abs(d2) > 0), acc / np.abs(d2), np.inf)
    return np.minimum(pairs.min(axis=(1, 2)), still.min(axis=1))


def time_optimal_duration(path, vel, acc, samples=20001):
    """Independent check: forward-backward integration of the phase plane (x = sdot^2) on a fine
    grid under |q' sdot| <= vel and |q'' x + q' sddot| <= acc, rest at both ends; x stays under
    both ceilings, so every state keeps an admissible sddot."""
    s = np.linspace(0, 1, samples)
    ds = s[1] - s[0]
    d1, d2 = path(s, 1), path(s, 2)
    with np.errstate(divide="ignore"):
        x_max = np.min(np.where(np.abs(d1) > 1e-12, (vel / np.abs(d1)) ** 2, np.inf), axis=1)
    x_max = np.minimum(x_max, acceleration_ceiling(d1, d2, acc))

    def u_range(i, x):  # admissible sddot at grid point i for x = sdot^2
        lo, hi = -np.inf, np.inf
        for j in range(len(vel)):
            a, b = d1[i, j], d2[i, j] * x
            if abs(a) < 1e-12:
                continue
            u1, u2 = (-acc[j] - b) / a, (acc[j] - b) / a
            lo, hi = max(lo, min(u1, u2)), min(hi, max(u1, u2))
        return lo, hi

    x = np.array(x_max)
    x[0] = 0.0
    for i in range(samples - 1):  # forward: accelerate as hard as allowed
        x[i + 1] = min(x[i + 1], max(x[i] + 2 * ds * u_range(i, x[i])[1], 0.0))
    x[-1] = 0.0
    for i in range(samples - 1, 0, -1):  # backward: brake as hard as allowed
        x[i - 1] = min(x[i - 1], max(x[i] - 2 * ds * u_range(i, x[i])[0], 0.0))
    v = np.sqrt(np.maximum(x, 0))
    return float(np.sum(2 * ds / (v[1:] + v[:-1])))


@pytest.mark.parametrize("which", ["geodesic", "joint_linear"])
def test_duration_is_time_optimal(paper_result, which):
    """TOPP-RA's duration within 1 % of the independent phase-plane check (velocity and
    acceleration limits)."""
    path = paper_result.path if which == "geodesic" else joint_linear(oracle.PAPER_START, oracle.PAPER_GOAL)
    traj = retime(path, Limits(VEL, ACC))
    assert traj.solved
    reference = time_optimal_duration(path, VEL, ACC)
    assert abs(traj.duration_s / reference - 1) <= 0.01


def test_duration_is_time_optimal_where_the_path_turns_sharply():
    """A path that turns joint 1 by 2.4 rad within about a tenth of s (tanh, width 0.05) while
    the others move linearly: the acceleration ceiling binds there. TOPP-RA's duration is no
    shorter than the phase-plane check's (its trajectory keeps the limits) and at most 2 % longer:
    its first-order discretisation is conservative by O(delta |q''| / |q'|), 3.1 % on the 201
    uniform gridpoints, 0.7 % with the segments where that exceeds 0.1 quartered (CURVED)."""
    start, goal = np.array([0.0, 0.5, 1.0, np.pi / 2, 0.0]), np.array([0.3, 0.2, 0.6, np.pi / 2, 0.0])
    turn, centre, width = 2.4, 0.9, 0.05

    def path(s, order=0):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        t = np.tanh((s - centre) / width)
        out = np.zeros((len(s), 5))
        if order == 0:
            out[:] = start + s[:, None] * (goal - start)
            out[:, 0] += turn * (1 + t) / 2
        elif order == 1:
            out[:] = goal - start
            out[:, 0] += turn * (1 - t**2) / (2 * width)
        else:
            out[:, 0] = -turn * t * (1 - t**2) / width**2
        return out

    traj = retime(path, Limits(VEL, ACC))
    reference = time_optimal_duration(path, VEL, ACC)
    assert traj.solved
    assert reference * (1 - 1e-3) <= traj.duration_s <= 1.02 * reference


def test_trajectory_csv(tmp_path, paper_trajectory):
    """Header, last row at the final time, and positions differenced agree with the velocity
    columns by the trapezoid rule's own bound: where q'' ranges over W within a step of dt,
    |dq/dt - mean(q')| <= W dt / 8 (W from the trajectory evaluated at 41 points in each step)."""
    assert main(["run", str(PAPER_FILE), "--out", str(tmp_path)]) == 0
    table = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    names = ["t"] + [f"{p}{j}" for p in ("q", "qd", "qdd") for j in range(1, 6)]
    assert list(table.dtype.names) == names
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert table["t"][-1] == pytest.approx(summary["timing"]["duration_s"], abs=1e-12)
    assert np.allclose(np.diff(table["t"])[:-1], 0.01, atol=1e-12)
    t = table["t"]
    inner = t[:-1, None] + np.linspace(0, 1, 41)[None, :] * np.diff(t)[:, None]
    qdd = paper_trajectory.evaluate(inner.ravel(), 2).reshape(len(t) - 1, 41, 5)
    spread = qdd.max(axis=1) - qdd.min(axis=1)                       # W of each step and joint
    for j in range(1, 6):
        q, qd = table[f"q{j}"], table[f"qd{j}"]
        diff = np.diff(q) / np.diff(t)
        mean = (qd[1:] + qd[:-1]) / 2
        assert np.all(np.abs(diff - mean) <= spread[:, j - 1] * np.diff(t) / 8 + 1e-9)


def test_durations_of_every_method(paper_result):
    """Geodesic, shooting and joint-linear paths are retimed alike: each method has a duration,
    and here the joint-linear motion is faster although longer in space (both can happen)."""
    methods = paper_result.summary()["methods"]
    for name in ("collocation", "shooting", "joint_linear"):
        assert methods[name]["duration_s"] > 0
    assert methods["joint_linear"]["path_length_m"] > methods["collocation"]["path_length_m"]
    assert methods["joint_linear"]["duration_s"] < methods["collocation"]["duration_s"]


def test_a_compared_path_that_is_collocations_takes_its_duration(paper_result):
    """The paper example's shooting geodesic is collocation's path (2e-11 rad apart): it takes
    collocation's duration, which its own retiming gives to 1e-6 (TOPP-RA's to 1e-8; the uniform
    slow-down after it follows the largest acceleration between gridpoints, a pointwise value
    that the two paths' splines set 1e-7 apart); a path apart, or a plan at rest at stops, is
    retimed on its own."""
    from geoplan.compare import SAME_PATH, comparison_durations

    problem, comparison, trajectory = paper_result.problem, paper_result.comparison, paper_result.timing.trajectory
    shooting = comparison.methods["shooting"]
    assert shooting.max_deviation_rad <= SAME_PATH
    assert shooting.duration_s == trajectory.duration_s
    own = retime_for(problem, shooting.path).duration_s
    assert own == pytest.approx(trajectory.duration_s, rel=1e-6) and own != trajectory.duration_s
    at_rest = comparison_durations(problem, comparison, trajectory, stops=(0.5,))
    assert at_rest["shooting"] == own
    assert at_rest["joint_linear"] == comparison.methods["joint_linear"].duration_s


def test_infeasible_torque_limit_exits_3(tmp_path, capsys):
    """A joint-2 torque limit below the torque that holds the arm against gravity at the start:
    exit 3, the reason on stderr and in summary.json, no trajectory.csv."""
    hold = dynamics(YOUBOT).torques(oracle.PAPER_START[None], np.zeros((1, 5)), np.zeros((1, 5)))[0]
    limit = abs(hold[1]) / 2
    doc = paper_document(timing={"torque": True, "torque_limits": [9.5, float(limit), 6, 2, 1]})
    path = tmp_path / "weak.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 3
    assert "TOPP-RA" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["timing"]["status"] == "failed"
    assert "TOPP-RA" in summary["message"]
    assert not (tmp_path / "out" / "trajectory.csv").exists()


@pytest.mark.parametrize("key,value", [("velocity", [1, 1, 0, 1, 1]), ("acceleration", [2, 2, 2, -1, 2]),
                                       ("torque_limits", [9.5, 9.5, 6, 2, 0]), ("sample_period", 0)])
def test_non_positive_limits_are_invalid(tmp_path, capsys, key, value):
    """Non-positive limits: exit 2, one line naming timing.<key>."""
    timing = {"torque": True, key: value}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(paper_document(timing=timing)))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"timing.{key}" in err
    assert not (tmp_path / "out").exists()


def test_retime_any_path_and_zero_length():
    """The API retimes any callable path; a path that does not move takes zero time."""
    traj = retime(joint_linear(oracle.PAPER_START, oracle.PAPER_GOAL), Limits(VEL, ACC))
    assert traj.solved and traj.duration_s > 0
    still = retime(joint_linear(oracle.PAPER_START, oracle.PAPER_START), Limits(VEL, ACC))
    assert still.solved and still.duration_s == 0.0


def test_no_timing_section_plans_path_only():
    result = geoplan.plan(geoplan.problem_from_dict(
        {k: v for k, v in paper_document().items() if k != "timing"}))
    assert result.trajectory is None and "timing" not in result.summary()


def test_vectorised_output_is_toppras_constant_acceleration(paper_trajectory):
    """Our evaluation of the constant-acceleration output equals toppra's own (1e-15)."""
    from toppra.parametrizer import ParametrizeConstAccel

    ours = paper_trajectory.evaluate
    theirs = ParametrizeConstAccel(ours.path, ours.s, ours.speed)
    t = np.linspace(-0.1, paper_trajectory.duration_s + 0.1, 3001)
    assert abs(theirs.duration - paper_trajectory.duration_s) <= 1e-15
    for order in range(3):
        assert np.abs(theirs(np.clip(t, 0, theirs.duration), order) - ours(t, order)).max() <= 1e-15


@pytest.mark.parametrize("torque", [True, False])
def test_compiled_passes_equal_toppras(paper_result, torque):
    """Our compiled TOPP-RA passes give toppra's own path speeds (seidel LPs) to 1e-6 relative,
    with and without the torque rows, on the same spline and grid."""
    import toppra

    from geoplan.timing import GRIDPOINTS, SPLINE_KNOTS, _toppra_speeds, path_speeds

    limits = paper_result.problem.timing.limits
    if not torque:
        limits = Limits(limits.velocity, limits.acceleration)
    s = np.linspace(0, 1, SPLINE_KNOTS)
    spline = toppra.SplineInterpolator(s, paper_result.path(s))
    grid = np.linspace(0, 1, GRIDPOINTS)
    ours, _ = path_speeds(spline, grid, limits, dynamics(YOUBOT).torques)
    theirs, _ = _toppra_speeds(spline, grid, limits, dynamics(YOUBOT).torques)
    assert ours[0] == ours[-1] == 0.0
    assert np.abs(ours - theirs).max() <= 1e-6 * theirs.max()


@needs_compiler
def test_passes_in_numpy_equal_the_compiled_ones_bit_for_bit():
    """Without a compiler the passes run in numpy: on youbot_several_minima's sharp path (torque
    rows included, 201 and 3001 gridpoints) their path speeds equal the compiled passes' exactly,
    and on a path whose speed must vanish between the ends both report the same gridpoint."""
    from geoplan import reachability
    from geoplan.timing import path_spline, torque_coefficients

    problem = geoplan.load_problem(ROOT / "problems" / "youbot_several_minima.yaml")
    limits = problem.timing.limits
    spline = path_spline(geoplan.plan_path(problem).path)[0]
    for points in (201, 3001):
        grid = np.linspace(0, 1, points)
        dq, ddq, delta = spline(grid, 1), spline(grid, 2), np.diff(grid)
        with np.errstate(divide="ignore"):  # a joint at rest: no bound
            xhi = np.min((limits.velocity / np.abs(dq)) ** 2, axis=1)[:-1]
        acc = np.broadcast_to(limits.acceleration, dq.shape)
        a, b, c = torque_coefficients(dynamics(YOUBOT).torques, spline(grid), dq, ddq)
        tau = np.broadcast_to(YOUBOT.torque_limits, a.shape)
        rows = [(dq[:-1], ddq[:-1], 0 * dq[:-1], -acc[:-1], acc[:-1]),
                (dq[1:] + 2 * delta[:, None] * ddq[1:], ddq[1:], 0 * dq[1:], -acc[1:], acc[1:]),
                (a[:-1], b[:-1], c[:-1], -tau[:-1], tau[:-1])]
        stages = [np.hstack(parts) for parts in zip(*rows)] + [np.zeros(len(delta)), xhi, delta]
        compiled, numpy_ = reachability.passes(*stages), reachability.passes_in_python(*stages)
        assert compiled[0] is not None and np.array_equal(compiled[0], numpy_[0])
        stages[6] = np.where(np.arange(len(delta)) == points // 2, 0.0, xhi)  # sdot = 0 in the middle
        compiled, numpy_ = reachability.passes(*stages), reachability.passes_in_python(*stages)
        assert compiled[0] is not None and compiled[0][points // 2] == 0.0
        assert np.array_equal(compiled[0], numpy_[0])
        stages[4] = stages[4] * 0 - 1.0  # every row's upper bound below its lower one: infeasible
        compiled, numpy_ = reachability.passes(*stages), reachability.passes_in_python(*stages)
        assert compiled[0] is None and numpy_[0] is None and compiled[1] == numpy_[1]


def test_a_stalling_path_fails_instead_of_filling_memory(paper_result):
    """More than MAX_ROWS samples (here a 1 ns period; in a sweep a path that nearly stops at a
    sharp turn gave 6e6 s) is a failed retiming that says why, not a 1e9-row array."""
    limits = paper_result.problem.timing.limits
    traj = retime(paper_result.path, Limits(limits.velocity, limits.acceleration), sample_period=1e-9)
    assert not traj.solved and traj.times is None
    assert "more than 1,000,000 samples of 1e-09 s" in traj.message and "slowest at s =" in traj.message


def test_a_path_speed_of_zero_between_the_ends_is_a_failure_without_a_warning(monkeypatch, paper_result):
    """TOPP-RA's speed 0 at two neighbouring gridpoints (seen on a 200-interval path that passes
    the joint-1 axis) is an infinite duration: a failed retiming that says so, with no numpy
    RuntimeWarning on the user's terminal."""
    import warnings

    from geoplan import timing

    def stalled(spline, grid, limits, torques=None):
        speed = np.ones(len(grid))
        speed[[0, 50, 51, -1]] = 0.0
        return speed, ""

    monkeypatch.setattr(timing, "path_speeds", stalled)
    limits = paper_result.problem.timing.limits
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = retime(paper_result.path, Limits(limits.velocity, limits.acceleration))
    assert not traj.solved and "duration inf s" in traj.message and "path speed 0 per s" in traj.message


def test_torque_limits_without_the_dynamics_are_a_clear_error():
    """geoplan.retime with torque limits but no inverse dynamics says what it needs."""
    limits = Limits(VEL, ACC, YOUBOT.torque_limits)
    path = joint_linear(np.zeros(5), np.full(5, 0.1))
    with pytest.raises(ValueError, match="inverse dynamics"):
        retime(path, limits)


@pytest.mark.parametrize("count", [2, 3, 4, 5, 6, 7, 33, 401, 1024, 1025])
def test_the_spline_is_scipys(count):
    """geoplan.spline.CubicSpline (not-a-knot, by cyclic reduction) against scipy's CubicSpline
    on seeded uneven knots (neighbouring widths up to 20 apart; the retimer's grids quarter
    segments), at the knots, between them and 1 % of the range beyond the ends: values and
    three derivatives to 1e-13 of their size, the k-th derivative's size at least |q| / h^k
    (the rounding of data |q| at spacing h: about 50 roundings; with widths 60 apart and
    extrapolation over 30 end pieces the two differ by 7e-13, rounding amplified alike)."""
    from scipy.interpolate import CubicSpline as Scipy

    from geoplan.spline import CubicSpline

    rng = np.random.default_rng(count)
    s = np.cumsum(rng.uniform(0.05, 1.0, count))
    q = rng.normal(size=(count, 5))
    ours, theirs = CubicSpline(s, q), Scipy(s, q)
    margin = 0.01 * (s[-1] - s[0])
    x = np.concatenate([np.linspace(s[0] - margin, s[-1] + margin, 4001), s])
    for order in range(4):
        expected = theirs(x, order)
        size = max(np.abs(expected).max(), np.abs(q).max() / np.diff(s).min() ** order)
        assert np.abs(ours(x, order) - expected).max() <= 1e-13 * size


def test_velocity_and_acceleration_extremes_are_exact():
    """timing.kinematic_extremes, the largest |qd| and |qdd| of each grid segment, against 4001
    samples of each segment of a trajectory along a random cubic spline (knots and gridpoints
    interleaved at random) at random path speeds: never below the samples (1e-12), and above
    them by no more than the largest change between two neighbouring samples (the most a
    function can rise between samples at its steepest; qdd has corners at the knots)."""
    from geoplan.timing import Spline, kinematic_extremes
    from geoplan.trajectory import ConstantAcceleration

    rng = np.random.default_rng(4)
    knots = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 30)]))
    spline = Spline(knots, rng.normal(size=(len(knots), 3)))
    grid = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 20)]))
    evaluate = ConstantAcceleration(spline, grid, rng.uniform(0.5, 2.0, len(grid)))
    for exact, order in zip(kinematic_extremes(evaluate, spline), (1, 2)):
        for k, (a, b) in enumerate(zip(evaluate.t, evaluate.t[1:])):
            # both ends of the segment, the last just inside it (at it, the next segment begins)
            values = np.abs(evaluate(a + (b - a) * np.linspace(0, 1 - 1e-12, 4001), order))
            sampled, step = values.max(axis=0), np.abs(np.diff(values, axis=0)).max(axis=0)
            assert np.all(exact[k] >= sampled - 1e-12 * sampled.max())
            assert np.all(exact[k] <= sampled + step), (order, k)


@pytest.mark.parametrize("name", ["youbot_paper", "youbot_joint_limit", "youbot_past_the_axis"])
def test_the_reported_ratios_are_the_trajectorys_largest(name):
    """max_velocity_ratio and max_acceleration_ratio are the largest over the whole trajectory:
    at least those of 200001 samples of it, and within 1e-6 of them."""
    result = geoplan.plan(geoplan.load_problem(ROOT / "problems" / f"{name}.yaml"))
    traj = result.trajectory
    t = np.linspace(0, traj.duration_s, 200001)
    for reported, order, limit in ((traj.max_velocity_ratio, 1, traj.limits.velocity),
                                   (traj.max_acceleration_ratio, 2, traj.limits.acceleration)):
        sampled = (np.abs(traj.evaluate(t, order)) / limit).max()
        assert sampled - 1e-12 <= reported <= sampled + 1e-6, (reported, sampled)


def test_a_sequence_is_its_parts_one_after_another():
    """timing.Sequence of two random splines on [0, 0.3] and [0.3, 1], scaled: its value and two
    derivatives at once, at 200 points, are each part's at (x - a) / w divided by w^order, to
    the bit; unscaled (shifted only), likewise without the division."""
    from geoplan.timing import Sequence, Spline

    rng = np.random.default_rng(5)
    parts = [Spline(np.linspace(0, 1, 9), rng.normal(size=(9, 3))) for _ in range(2)]
    x = np.sort(rng.uniform(0, 1, 200))
    for scaled in (True, False):
        ends = np.array([0.0, 0.3, 1.0]) if scaled else np.array([0.0, 0.3, 1.3])
        got = Sequence(parts, ends, scaled).derivatives(x, (0, 1, 2))
        for i, part in enumerate(parts):
            rows = (x >= ends[i]) & (x < ends[i + 1]) if i == 0 else x >= ends[i]
            w = ends[i + 1] - ends[i] if scaled else 1.0
            local = (x[rows] - ends[i]) / w if scaled else x[rows] - ends[i]
            for order, values in enumerate(got):
                assert np.array_equal(values[rows], part(local, order) / w**order)


@pytest.mark.parametrize("arguments, said", [
    (([1.0, 1.0], [1.0, 1.0, 1.0]), "Limits: acceleration: got [1.0, 1.0, 1.0]: must be positive finite numbers [rad/s^2], 2, as many"),
    (([1.0, 0.0], [1.0, 1.0]), "Limits: velocity: got [1.0, 0.0]: must be positive finite numbers [rad/s], one per joint"),
    (([1.0, -1.0], [1.0, 1.0]), "Limits: velocity: got [1.0, -1.0]: must be positive finite"),
    (([1.0, 1.0], [1.0, np.nan]), "Limits: acceleration: got [1.0, nan]: must be positive finite"),
    (([1.0, 1.0], [1.0, np.inf]), "Limits: acceleration: got [1.0, inf]: must be positive finite"),
    (([1.0, 1.0], [1.0, 1.0], [2.0]), "Limits: torque: got [2.0]: must be positive finite numbers [N m], 2, as many"),
    (([], []), "Limits: velocity: got []: must be positive finite numbers [rad/s], one per joint"),
])
def test_limits_that_are_not_positive_numbers_per_joint_are_refused(arguments, said):
    """Limits checks its own values (a problem file's are checked by its reader): a zero, negative
    or NaN limit was timed as if it were not there (the paper example: 2.39 s under velocity 0)."""
    with pytest.raises(ValueError) as error:
        Limits(*arguments)
    assert str(error.value).startswith(said)


@pytest.mark.parametrize("changes, said", [
    (dict(limits=Limits(VEL[:3], ACC[:3])), "retime: limits: got the limits of 3 joints: the path has 5"),
    (dict(sample_period=0.0), "retime: sample_period: got 0.0: must be a positive number [s]"),
    (dict(sample_period=-0.01), "retime: sample_period: got -0.01: must be a positive number [s]"),
    (dict(tolerance=float("nan")), "retime: tolerance: got nan: must be a positive number [rad]"),
])
def test_retime_refuses_arguments_that_do_not_fit_the_path(changes, said):
    """retime of the paper's path with limits for another arm, or a period or tolerance that is not
    positive: a ValueError saying which (it was a broadcasting error, a ZeroDivisionError, or for
    a negative period a trajectory reported solved)."""
    arguments = dict(path=joint_linear(oracle.PAPER_START, oracle.PAPER_GOAL), limits=Limits(VEL, ACC))
    arguments.update(changes)
    with pytest.raises(ValueError) as error:
        retime(**arguments)
    assert str(error.value) == said


@pytest.mark.parametrize("name, between", [("youbot_paper", 1e-4), ("youbot_several_minima", 1e-3)])
def test_torque_limits_hold_at_the_check_after_a_uniform_slow_down(name, between):
    """With velocity and acceleration limits too high to bind (20 rad/s, 400 rad/s^2) the youBot's
    torque limits bind. TOPP-RA keeps them at its gridpoints; what the check (8 samples per grid
    segment, 32 near a limit) still finds over them went out as "under the limits": 1.00099 on the
    paper example, 1.0325 on youbot_several_minima, whose grid reached its largest. It is removed
    by slowing the trajectory uniformly, as a kinematic excess is (torque minus gravity scales as
    1 / k^2): the check's ratio is at most 1 and the message says so. Inverse dynamics on 200001
    uniform samples (this test's) find at most ``between`` more between the check's samples
    (measured 3.1e-5 and 4.9e-4: the sharp turns of youbot_several_minima)."""
    doc = dict(yaml.safe_load((ROOT / "problems" / f"{name}.yaml").read_text()), compare=[],
               timing={"velocity": [20] * 5, "acceleration": [400] * 5, "torque": True})
    result = geoplan.plan(geoplan.problem_from_dict(doc, file=str(ROOT / "problems" / f"{name}.yaml")))
    traj = result.trajectory
    assert traj.solved and traj.slowdown > 1 and traj.max_torque_ratio <= 1
    assert traj.message.startswith("TOPP-RA: ") and "under the limits" in traj.message
    assert "exceeds" not in traj.message
    t = np.linspace(0, traj.duration_s, 200001)
    tau = dynamics(YOUBOT).torques(traj.evaluate(t), traj.evaluate(t, 1), traj.evaluate(t, 2))
    assert 0.999 <= np.max(np.abs(tau) / YOUBOT.torque_limits) <= 1 + between
