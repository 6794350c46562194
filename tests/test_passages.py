"""Straight lines through the joint-1 axis: the path turns in place there (geoplan.passages).

The exact answers: the straight line's length and its closed-form inverse kinematics
(tests/oracle.py), and the time-optimal turn of joint 1 alone by pi under velocity v and
acceleration a limits, bang-coast-bang: |turn| / v + v / a.
"""

import numpy as np
import pytest

import geoplan
import oracle
from conftest import ROOT
from geoplan.kinematics import kinematics
from geoplan.path import BezierPath, joined, joint_linear, sections

SHIPPED = ["youbot_through_axis", "youbot_through_axis_descending"]


def through_axis(rng):
    """A youBot problem (joints 1-3, theta4 = pi/2) whose straight line crosses the joint-1 axis,
    the goal on the far side (joint 1 turned by pi), both halves' closed-form IK inside the
    limits and |sin gamma| >= 0.02 from the elbow singularity: (start, goal, axis point)."""
    while True:
        phi, height, slope = rng.uniform(-1.5, 1.5), rng.uniform(0.37, 0.48), rng.uniform(-0.5, 0.5)
        elbow = rng.choice([-1, 1])
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        point = np.array([0.0, 0.0, height])
        ends = [point + sign * length * (u + [0, 0, slope])
                for length, sign in ((rng.uniform(0.03, 0.15), 1), (rng.uniform(0.03, 0.15), -1))]
        start, _ = oracle.ik(ends[0], (1, elbow), phi)
        goal, _ = oracle.ik(ends[1], (1, elbow), phi + np.pi * (1 if phi < 0 else -1))
        if np.isnan(np.concatenate([start, goal])).any():
            continue
        t = np.linspace(1e-6, 1, 100)
        halves = [[oracle.ik(point + tk * (end - point), (1, elbow), q[0]) for tk in t]
                  for end, q in zip(ends, (start, goal))]
        qs = np.array([q for half in halves for q, _ in half])
        elbow_margin = np.abs(np.sin(qs[:, 2] + oracle.PHI)).min()  # gamma = theta3 + PHI
        if (not np.isnan(qs).any() and np.all(qs > oracle.LOWER + 1e-3) and np.all(qs < oracle.UPPER - 1e-3)
                and elbow_margin > 0.02):
            return start, goal, point


def problem(start, goal, **changes):
    from conftest import paper_document

    return geoplan.problem_from_dict(paper_document(start=start.tolist(), goal=goal.tolist(), compare=[],
                                                    **changes))


def test_random_lines_through_the_axis_are_followed_exactly():
    """10 seeded lines through the joint-1 axis: the path is the line (ratio - 1 <= 1e-9, every
    dense sample within 1e-7 m of it) and turns joint 1 in place at the axis point by the
    difference of the ends' joint 1 (1e-12 rad)."""
    rng = np.random.default_rng(23)
    kin = kinematics(geoplan.YOUBOT)
    for _ in range(10):
        start, goal, point = through_axis(rng)
        plan = geoplan.plan_path(problem(start, goal))
        assert plan.solved
        assert plan.path_length_m / plan.straight_line_m - 1 <= 1e-9
        tool = kin.position_many(plan.path(np.linspace(0, 1, 4001)))
        assert oracle.distance_to_line(tool, oracle.position(start), oracle.position(goal)).max() <= 1e-7
        (passage,) = plan.passages
        assert passage.joint == 1 and np.abs(np.array(passage.point_m) - point).max() <= 1e-9
        assert abs(passage.turn_rad - (goal[0] - start[0])) <= 1e-12
        begin, end = passage.s
        assert np.abs(kin.position_many(plan.path(np.linspace(begin, end, 50))) - point).max() <= 1e-9


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_through_axis_problems_are_the_line_and_retimed_within_limits(name):
    """The shipped through-axis problems: ratio - 1 <= 1e-9; retimed within the limits (1e-6),
    the trajectory's tool within 1e-7 m of the line and at rest on the axis while joint 1
    turns, from rest to rest, in its bang-coast-bang time (2 sample periods)."""
    p = geoplan.load_problem(ROOT / "problems" / f"{name}.yaml")
    result = geoplan.plan(p)
    assert result.status == "solved", result.message
    assert result.path_length_m / result.straight_line_m - 1 <= 1e-9
    trajectory = result.trajectory
    assert max(trajectory.max_velocity_ratio, trajectory.max_acceleration_ratio,
               trajectory.max_torque_ratio) <= 1 + 1e-6
    assert result.summary()["timing"]["max_limit_violation_rad"] == 0.0
    kin = kinematics(p.robot)
    p0, p1 = kin.position_many(np.stack([p.start, p.goal]))
    tool = kin.position_many(trajectory.positions)
    assert oracle.distance_to_line(tool, p0, p1).max() <= 1e-7
    (passage,) = result.planned.passages
    on_axis = np.linalg.norm(tool - passage.point_m, axis=1) <= 1e-9
    turning = trajectory.times[on_axis]
    v, a = p.timing.limits.velocity[0], p.timing.limits.acceleration[0]
    turn = abs(passage.turn_rad)
    assert turn > v**2 / a  # it reaches full speed: bang-coast-bang
    assert abs((turning[-1] - turning[0]) - (turn / v + v / a)) <= 2 * p.timing.sample_period
    # On the axis only joint 1 moves, the tool stays, and joint 1 starts and ends at rest.
    velocities = trajectory.velocities[on_axis]
    assert np.abs(velocities[:, 1:]).max() <= 1e-9
    tool_speed = np.einsum("mij,mj->mi", kin.jacobian_many(trajectory.positions[on_axis]), velocities)
    assert np.abs(tool_speed).max() <= 1e-9
    assert np.abs(velocities[[0, -1], 0]).max() <= a * p.timing.sample_period


def test_a_near_miss_is_a_passage_and_a_clear_miss_is_not():
    """The line missing the axis by 1e-8 m is planned as a passage (the detour through the axis,
    1e-15 relative, is within the tolerance); missing it by a millimetre, it is not."""
    start, goal, _ = through_axis(np.random.default_rng(5))
    for shift, passes in ((1e-7, True), (1e-2, False)):
        moved = goal + np.array([shift, 0, 0, 0, 0])
        plan = geoplan.plan_path(problem(start, moved))
        assert bool(plan.passages) == passes
        if passes:
            assert 1e-10 < plan.passages[0].miss_m < 1e-7
            assert plan.path_length_m / plan.straight_line_m - 1 <= 1e-9


def test_the_axis_out_of_reach_is_no_passage():
    """youbot_axis_out_of_reach's line meets the axis where joint 2 is beyond its limit: no
    passage, the limit-riding geodesic instead."""
    plan = geoplan.plan_path(geoplan.load_problem(ROOT / "problems" / "youbot_axis_out_of_reach.yaml"))
    assert plan.solved and plan.passages == () and plan.path_length_m > 1.1 * plan.straight_line_m


def test_sections_undo_joined():
    """Cutting a joined path at its joins gives its pieces back (control points exactly, meshes
    to rounding)."""
    rng = np.random.default_rng(0)
    first = BezierPath(rng.normal(size=(5, 3 * 4 + 1)), 3)
    last = BezierPath(np.hstack([first.control[:, -1:], rng.normal(size=(5, 3 * 2))]), 3,
                      np.array([0.0, 0.3, 1.0]))
    turn = joint_linear(last.control[:, 0], rng.normal(size=5), 3)
    last = BezierPath(np.hstack([turn.control[:, -1:], last.control[:, 1:]]), 3, last.breaks)
    path = joined([first, turn, last], [0.5, 0.2, 0.3])
    assert np.allclose(path(np.array([0.5, 0.7])), np.stack([first(1.0)[0], last(0.0)[0]]), atol=1e-15)
    for piece, original in zip(sections(path, [0.5, 0.7]), (first, turn, last)):
        assert np.array_equal(piece.control, original.control)
        assert np.allclose(piece.mesh, original.mesh, atol=1e-14)


# Paths off the straight line that pass next to the joint-1 axis: one 0.6 mm from it, turning
# joint 1 by 3.4 rad there (its line leaves joint 2's limits; tests/test_refinement.py's
# OFF_LINE_SINGULAR), measured 3.8e-4 shorter as a passage; one whose passage is 1.1e-4 shorter.
NEAR_AXIS = {"folded": ([1.6772, -1.0103, 1.6289, np.pi / 2, 0], [-1.7223, 1.0805, 0.1532, np.pi / 2, 0]),
             "balanced": ([0.0195, 0.8139, 1.8925, np.pi / 2, 0], [1.0703, -0.3028, 1.2097, np.pi / 2, 0])}


@pytest.mark.parametrize("case", sorted(NEAR_AXIS))
def test_a_path_past_the_axis_is_shortened_by_turning_in_place_on_it(case):
    """With collocation.passages, a plan that passes next to the joint-1 axis is replaced by its
    limit: both halves to a point on the axis, joint 1 turning in place there. Checked with the
    oracle's forward kinematics (eq. 14): the plan is a path between the same ends within the
    limits, shorter than the plan without passages; during the turn only joint 1 moves and the
    tool stays on the axis point; the point is the best on the axis: the unit tangents' axial
    components balance (the first variation of the length, from finite differences of eq. 14)
    or it is the last point the arm reaches on the axis, with the elbow folded or a joint at its
    limit. Without collocation.passages (the default) nothing changes."""
    start, goal = (np.array(x, dtype=float) for x in NEAR_AXIS[case])
    plain = geoplan.plan_path(problem(start, goal))
    assert not plain.passages
    planned = geoplan.plan_path(problem(start, goal, collocation={"intervals": 50, "passages": True}))
    (passage,) = planned.passages
    assert planned.path_length_m < plain.path_length_m * (1 - 5e-5)  # measured: 3.8e-4, 1.1e-4 shorter
    s = np.linspace(0.0, 1.0, 20001)
    q = planned.path(s)
    tool = np.array([oracle.position(x) for x in q])
    assert np.abs(q[0] - start).max() <= 1e-12 and np.abs(q[-1] - goal).max() <= 1e-12
    assert np.all(q >= oracle.LOWER - 1e-12) and np.all(q <= oracle.UPPER + 1e-12)
    assert abs(np.linalg.norm(np.diff(tool, axis=0), axis=1).sum() - planned.path_length_m) <= 1e-7
    begin, end = passage.s
    turning = (s >= begin) & (s <= end)
    assert np.abs(tool[turning] - passage.point_m).max() <= 1e-9 and np.abs(passage.point_m[:2]).max() <= 1e-9
    assert np.ptp(q[turning][:, 1:], axis=0).max() <= 1e-12 and abs(passage.turn_rad) > 1
    unit = [None, None]
    for side, (a, b) in enumerate(((begin - 2e-5, begin - 1e-5), (end + 1e-5, end + 2e-5))):
        step = oracle.position(planned.path(b)[0]) - oracle.position(planned.path(a)[0])
        unit[side] = step / np.linalg.norm(step)
    arrival = planned.path(begin)[0]
    reported = float(planned.message.split("d length / dz ")[1].split()[0])
    folded = abs(np.sin(arrival[2] + oracle.PHI)) <= 1e-3
    at_limit = np.min(np.minimum(arrival - oracle.LOWER, oracle.UPPER - arrival)[1:3]) <= 1e-8
    assert ("balanced" in planned.message) == (case == "balanced")
    if case == "balanced":
        # The message's d length / dz (of the refined halves) is the tangents' axial imbalance:
        # secants 1e-5 from the point agree with it to 1e-6; balanced on the search's halves, the
        # refined ones leave a little (measured 2.2e-5).
        assert abs((unit[0][2] - unit[1][2]) - reported) <= 1e-6, (unit, reported)
        assert abs(reported) <= 1e-4
    else:  # measured: the elbow folded, sin(theta3 + PHI) = -9e-6 (there the tangent turns fast)
        assert "the last the arm reaches" in planned.message and (folded or at_limit), arrival
