"""Bezier paths: exact on polynomials, and their kept evaluation grids never mix paths up."""

import numpy as np
import pytest

import geoplan
from conftest import ROOT
from geoplan.path import BezierPath, gauss_legendre


def cubic(s):
    """A cubic in s, its first and second derivatives: two joints."""
    q = np.column_stack([1 - 2 * s + 3 * s**3, 0.5 * s**2 - s**3])
    dq = np.column_stack([-2 + 9 * s**2, s - 3 * s**2])
    ddq = np.column_stack([18 * s, 1 - 6 * s])
    return q, dq, ddq


@pytest.mark.parametrize("intervals, degree", [(1, 3), (4, 3), (7, 5)])
def test_a_path_through_samples_of_a_cubic_is_the_cubic(intervals, degree):
    path = BezierPath.from_samples(cubic(np.linspace(0, 1, intervals * degree + 1))[0], degree)
    s = np.random.default_rng(0).uniform(0, 1, 50)
    for order, exact in enumerate(cubic(s)):
        assert np.abs(path(s, order) - exact).max() < 1e-11 * (1 + np.abs(exact).max())


def test_derivatives_at_once_are_the_cubic_on_a_refined_mesh():
    """derivatives(s, orders) (the control points gathered once for all orders) gives the cubic
    and its derivatives on a non-uniform mesh too (a split path), in the order asked."""
    path = BezierPath.from_samples(cubic(np.linspace(0, 1, 4 * 3 + 1))[0], 3).split(np.array([1, 2]))
    s = np.random.default_rng(1).uniform(0, 1, 50)
    q, dq, ddq = cubic(s)
    for got, exact in zip(path.derivatives(s, (2, 0, 1)), (ddq, q, dq)):
        assert np.abs(got - exact).max() < 1e-11 * (1 + np.abs(exact).max())


def test_paths_of_other_meshes_on_one_grid_keep_their_own_values():
    s = np.linspace(0, 1, 33)
    paths = [BezierPath.from_samples(cubic(np.linspace(0, 1, n * d + 1))[0], d)
             for n, d in ((2, 3), (3, 3), (2, 5))]
    for _ in range(2):  # the second pass reads the kept grids
        for path in paths:
            for order, exact in enumerate(cubic(s)):
                assert np.abs(path(s, order) - exact).max() < 1e-11
    other = BezierPath(paths[0].control + 1.0, 3)  # same mesh, other control points
    assert np.allclose(other(s), paths[0](s) + 1.0, atol=1e-14)


def test_kept_grids_and_quadrature_rules_cannot_be_changed_by_a_caller():
    tau, weights = gauss_legendre(4)
    with pytest.raises(ValueError):
        tau[0] = 0.0
    assert abs(weights.sum() - 1.0) < 1e-15
    path = BezierPath(np.zeros((1, 4)), 3)
    out = path(np.array([0.25, 0.5]))
    out[:] = 7.0  # the result is the caller's own array
    assert np.all(path(np.array([0.25, 0.5])) == 0.0)


def test_an_unpickled_path_keeps_its_mesh_read_only():
    """A refined path sent back pickled (by a forked worker of plan_path's jobs) is the same
    path, and its breakpoints stay read-only, as the kept grids keyed by them need."""
    import pickle

    path = BezierPath.from_samples(cubic(np.linspace(0, 1, 4 * 3 + 1))[0], 3).split(np.array([1, 2]))
    copy = pickle.loads(pickle.dumps(path))
    assert np.array_equal(copy.control, path.control) and np.array_equal(copy.mesh, path.mesh)
    with pytest.raises(ValueError):
        copy.breaks[1] = 0.5
    uniform = pickle.loads(pickle.dumps(BezierPath(np.zeros((1, 4)), 3)))
    assert uniform.breaks is None


def test_a_path_at_constant_speed_is_the_same_curve_at_uniform_pace():
    from geoplan.guesses import at_constant_speed
    from geoplan.metrics import JointSpace
    from geoplan.robot import YOUBOT

    start, goal = np.array([0.1, 0.2, -0.3, 1.0, 0.0]), np.array([0.5, -0.4, 0.3, 1.0, 0.0])
    s = np.linspace(0, 1, 31)
    # The joint-space line, its first quarter run in the first half of s and the rest in the
    # second: speeds 1/2 and 3/2 of the average. The length is then piecewise linear in s, with
    # its kink where two of the integration's pieces meet, so it is integrated and inverted exactly.
    control = np.column_stack([start, start + 0.25 * (goal - start), goal])
    uneven = BezierPath(control, 1)
    uniform = at_constant_speed(uneven, YOUBOT, JointSpace(), (0, 1, 2), 0.0, s)
    assert np.abs(uniform - (start + s[:, None] * (goal - start))).max() < 1e-14
    still = BezierPath(np.repeat(start[:, None], 4, axis=1), 3)
    assert at_constant_speed(still, YOUBOT, JointSpace(), (0, 1, 2), 0.0, s) is None


def test_an_s_outside_the_path_is_taken_at_its_end_and_nan_is_refused():
    """path(s) clamps s to [0, 1], as its docstring says (the cubic's ends, not its extrapolation:
    at s = 1.5 the cubic's first joint is at 8.125, at its end at 2), and an s of NaN is a
    ValueError (was an IndexError from a cast of NaN, with a RuntimeWarning)."""
    path = BezierPath.from_samples(cubic(np.linspace(0, 1, 4 * 3 + 1))[0], 3)
    assert np.array_equal(path([-0.1, 1.5]), cubic(np.array([0.0, 1.0]))[0])
    with pytest.raises(ValueError, match=r"^s: got array\(\[0.5, nan\]\): must be numbers"):
        path([0.5, np.nan])


@pytest.mark.parametrize("count", [0, -3, 2.5, True])
def test_result_samples_refuse_a_count_that_is_not_one_or_more(count):
    """Result.samples(count): a whole number >= 1 (0 gave the problem's default 201 samples)."""
    import geoplan
    from conftest import paper_document

    document = {key: value for key, value in paper_document(compare=[]).items() if key != "timing"}
    result = geoplan.plan(geoplan.problem_from_dict(document))
    assert result.timing is None
    assert [len(a) for a in result.samples(1)] == [1, 1, 1]
    with pytest.raises(ValueError, match=rf"^count: got {count!r}: must be a whole number of at least 1$"):
        result.samples(count)


def test_the_length_is_the_paths_where_the_tool_turns_sharply_inside_an_interval():
    """youbot_several_minima's path rides a joint limit, where the tool's speed turns sharply
    inside mesh intervals. Its reported end-effector length agrees with scipy's adaptive quad
    (QUADPACK) over each mesh interval to 1e-12 relative (measured 3e-16), and its energy too.
    200 fixed pieces of 8 Gauss points each, as before, put it 1.3e-6 too long."""
    from scipy.integrate import quad

    from geoplan.kinematics import kinematics
    from geoplan.measures import end_effector_speeds

    problem = geoplan.load_problem(ROOT / "problems" / "youbot_several_minima.yaml")
    plan = geoplan.plan_path(problem)
    kin, mesh = kinematics(problem.robot), plan.path.mesh
    speed = lambda s: float(end_effector_speeds(kin, plan.path, np.array([s]))[0])  # noqa: E731
    pieces = [quad(f, a, b, epsabs=0, epsrel=1e-13, limit=200)[0]
              for f in (speed, lambda s: speed(s) ** 2) for a, b in zip(mesh[:-1], mesh[1:])]
    length, energy = sum(pieces[:len(mesh) - 1]), sum(pieces[len(mesh) - 1:])
    assert abs(plan.path_length_m / length - 1) <= 1e-12
    assert abs(plan.sqrt_energy**2 / energy - 1) <= 1e-12
