"""The box interior point (IPOPT's method on the joint-limit box): the answers of scipy's bounded
least squares and of IPOPT itself, and IPOPT's work where it gives up."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import geoplan
from conftest import needs_compiler, paper_document
from geoplan import collocation
from geoplan.collocation import interior
from geoplan.collocation.interior import box_interior_point
from geoplan.collocation.nlp import IPOPT_OPTIONS
from geoplan.path import joint_linear
from geoplan.planner import nlp_structure
from test_newton import banded_least_squares, compiled_band_solve


def random_nlp_problems(count: int, seed: int):
    """Paper-like problems (joints 1-3 uniform within 95 % of their ranges, as benchmarks/sweeps.py
    draws them), their NLP (50 intervals) and the joint-linear guess on it."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        start, goal = (rng.uniform(geoplan.YOUBOT.lower * 0.95, geoplan.YOUBOT.upper * 0.95) for _ in range(2))
        start[3:], goal[3:] = (np.pi / 2, 0), (np.pi / 2, 0)
        problem = geoplan.problem_from_dict(paper_document(start=start.tolist(), goal=goal.tolist(), compare=[]))
        nlp = collocation.build_nlp(*nlp_structure(problem))
        yield problem, nlp, nlp.resample(joint_linear(problem.start, problem.goal))


@needs_compiler
def test_box_quadratic_matches_scipy_bounded_least_squares():
    """On a banded least-squares problem whose box cuts off the unconstrained minimum (limits
    active at both sides, one variable fixed), the answer is scipy's BVLS one to 1e-9 (the
    barrier leaves an active variable about tol / its multiplier inside its limit) and the
    fixed variable keeps its value exactly."""
    r, y, terms, pattern = banded_least_squares()
    lower, upper = np.full(40, -1.0), np.full(40, 1.0)
    lower[7] = upper[7] = 0.25  # fixed
    open_lower = np.where(lower == upper, np.nextafter(lower, -np.inf), lower)  # scipy wants lower < upper
    expected = lsq_linear(r, y, bounds=(open_lower, upper), method="bvls", tol=1e-15).x
    result = box_interior_point(terms, lambda x: terms(x)[0], pattern, np.zeros(40), lower, upper,
                                compiled_band_solve(), IPOPT_OPTIONS)
    assert result is not None
    assert np.sum(np.isclose(expected, lower)) >= 3 and np.sum(np.isclose(expected, upper)) >= 3
    assert np.abs(result.x - expected).max() <= 1e-9
    assert result.x[7] == 0.25 and np.all(result.x >= lower) and np.all(result.x <= upper)
    assert result.objective == pytest.approx(terms(expected)[0], rel=1e-12)


@needs_compiler
@pytest.mark.parametrize("seed", [1, 2])
def test_random_problems_solve_as_ipopt_does(seed):
    """From the joint-linear guess of random paper-like problems (nonconvex: the first Hessians
    are indefinite, and the geodesic leaves the straight line at the joint limits), the box
    interior point takes IPOPT's iterations to within 10 % (the same steps up to rounding, which
    a run of a hundred iterations can amplify: 118 against 131 in one) and ends at IPOPT's
    minimum: the control points to 1e-6 rad (6e-8 seen: the energy is that flat along its
    valley at the tolerance 1e-12) and the energy to 1e-10 relative (2e-11 seen)."""
    for problem, nlp, guess in random_nlp_problems(4, seed):
        ours = nlp.solve(problem.start, problem.goal, guess, problem.regularization)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(collocation.nlp.CollocationNLP, "_interior_point", lambda *args: None)
            ipopt = nlp.solve(problem.start, problem.goal, guess, problem.regularization)
        assert ours.solver == "interior_point" and ours.success and ours.status == "Solve_Succeeded"
        assert ipopt.solver == "ipopt" and ipopt.success
        assert abs(ours.iterations - ipopt.iterations) <= 0.1 * ipopt.iterations + 1, (
            ours.iterations, ipopt.iterations)
        assert np.abs(ours.path.control - ipopt.path.control).max() <= 1e-6
        assert ours.objective == pytest.approx(ipopt.objective, rel=1e-10)


@needs_compiler
def test_joint_solve_of_copies_solves_each_copy_as_ipopt_does():
    """solve_many's copies side by side (the planner's coarse stage) end where IPOPT's joint solve
    of the same copies ends: the control points to 1e-6 rad, every energy to 1e-10 relative."""
    problem, _, _ = next(random_nlp_problems(1, 3))
    coarse = collocation.build_nlp(problem.robot, problem.metric, problem.active, 3, problem.degree)
    guesses = [coarse.resample(guess) for guess in geoplan.guesses.via_point_guesses(
        problem.start, problem.goal, problem.active, problem.robot.lower, problem.robot.upper).values()]
    ours = coarse.solve_many(problem.start, problem.goal, guesses, problem.regularization)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(collocation.nlp.CollocationNLP, "_interior_point", lambda *args: None)
        ipopt = coarse.solve_many(problem.start, problem.goal, guesses, problem.regularization)
    assert len(ours) == len(ipopt) == 6
    for mine, theirs in zip(ours, ipopt):
        assert mine.success and theirs.success and mine.iterations > 0
        assert np.abs(mine.path.control - theirs.path.control).max() <= 1e-6
        assert mine.objective == pytest.approx(theirs.objective, rel=1e-10)


@needs_compiler
def test_what_it_cannot_solve_is_left_to_ipopt(monkeypatch):
    """No lower barrier value along the step (an energy that is NaN off the start) and no
    convergence within max_iter give None, not a wrong answer; the NLP then solves with IPOPT
    and says so."""
    _, _, terms, pattern = banded_least_squares()
    box, solve = (np.full(40, -1.0), np.full(40, 1.0)), compiled_band_solve()
    start = np.zeros(40)

    def nan_off_the_start(x):
        f, g, h = terms(x)
        return (f if np.array_equal(x, start) else np.nan), g, h

    assert box_interior_point(nan_off_the_start, lambda x: np.nan, pattern, start, *box, solve,
                              IPOPT_OPTIONS) is None
    assert box_interior_point(terms, lambda x: terms(x)[0], pattern, start, *box, solve,
                              dict(IPOPT_OPTIONS, **{"ipopt.max_iter": 2})) is None
    problem, nlp, guess = next(random_nlp_problems(1, 4))
    monkeypatch.setattr(collocation.nlp, "box_interior_point", lambda *args: None)
    solution = nlp.solve(problem.start, problem.goal, guess, problem.regularization)
    assert solution.solver == "ipopt" and solution.success


@needs_compiler
def test_a_plan_names_the_box_interior_point():
    """A random problem whose straight line leaves the joint limits is solved from its cold
    starts by the box interior point, and its plan's message says so."""
    problem, _, _ = next(random_nlp_problems(1, 1))
    plan = geoplan.plan_path(problem)
    assert plan.chosen.solver == "interior_point" and plan.chosen.guess != "straight_line_ik"
    assert plan.message.startswith("box interior point: Solve_Succeeded from the")


@needs_compiler
def test_steps_cut_short_again_and_again_are_left_to_ipopt():
    """A Newton matrix that is far off (the Hessian given 1e-5 of its size: every step 1e5 times
    too long, inside a box wide enough that the line search, not the box, cuts it, 16-17 times)
    stalls the method: None after STALL_ITERATIONS such iterations, long before max_iter."""
    _, _, terms, pattern = banded_least_squares()
    calls = []

    def far_off(x):
        calls.append(1)
        f, g, h = terms(x)
        return f, g, 1e-5 * h

    result = box_interior_point(far_off, lambda x: terms(x)[0], pattern, np.zeros(40), np.full(40, -1e6),
                                np.full(40, 1e6), compiled_band_solve(), IPOPT_OPTIONS)
    assert result is None and len(calls) <= 2 * interior.STALL_ITERATIONS


@needs_compiler
def test_an_optimality_error_stuck_below_acceptable_tol_ends_acceptable():
    """A gradient with noise of 1e-11 (above tol 1e-12, below acceptable_tol 1e-9) never meets
    the tolerance: after acceptable_iter iterations in a row below acceptable_tol the method
    ends as IPOPT would, Solved_To_Acceptable_Level, at scipy's BVLS answer to 1e-9."""
    r, y, terms, pattern = banded_least_squares()
    rng = np.random.default_rng(0)

    def noisy(x):
        f, g, h = terms(x)
        return f, g + rng.uniform(-1e-11, 1e-11, g.size), h

    lower, upper = np.full(40, -1.0), np.full(40, 1.0)
    result = box_interior_point(noisy, lambda x: terms(x)[0], pattern, np.zeros(40), lower, upper,
                                compiled_band_solve(), IPOPT_OPTIONS)
    expected = lsq_linear(r, y, bounds=(lower, upper), method="bvls", tol=1e-15).x
    assert result is not None and result.status == "Solved_To_Acceptable_Level"
    assert result.steps >= interior.ACCEPTABLE_ITER
    assert np.abs(result.x - expected).max() <= 1e-9
