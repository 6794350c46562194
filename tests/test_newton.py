"""Projected Newton steps on the joint-limit box: the answers of scipy's bounded least squares and
of IPOPT, and IPOPT's work where Newton's method does not apply."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import geoplan
from conftest import needs_compiler, paper_document
from geoplan import collocation
from geoplan.collocation.newton import BandPattern, projected_newton
from geoplan.planner import nlp_structure, plan_path


def banded_least_squares(n=40, seed=3):
    """f = |R x - y|^2 / 2 with R upper bidiagonal plus one more band: the Hessian R^T R banded."""
    rng = np.random.default_rng(seed)
    r = np.diag(rng.uniform(1.0, 2.0, n)) + np.diag(rng.uniform(-1, 1, n - 1), 1) + np.diag(rng.uniform(-1, 1, n - 2), 2)
    y = rng.normal(0.0, 3.0, n)
    hessian = r.T @ r
    rows, cols = np.nonzero(np.triu(hessian) != 0)

    def terms(x):
        residual = r @ x - y
        return 0.5 * residual @ residual, r.T @ residual, hessian[rows, cols]

    return r, y, terms, BandPattern(rows, cols)


def compiled_band_solve():
    """The compiled band solver (of the paper NLP's interval functions' library)."""
    return paper_nlp()[1]._newton_layout[1]


@needs_compiler
def test_box_quadratic_matches_scipy_bounded_least_squares():
    """On a banded least-squares problem whose box cuts off the unconstrained minimum (limits
    active at both sides, one variable fixed), the answer is scipy's BVLS one to 1e-12: the
    active set is found, and the free variables solve the reduced normal equations."""
    r, y, terms, pattern = banded_least_squares()
    lower, upper = np.full(40, -1.0), np.full(40, 1.0)
    lower[7] = upper[7] = 0.25  # fixed
    open_lower = np.where(lower == upper, np.nextafter(lower, -np.inf), lower)  # scipy wants lower < upper
    expected = lsq_linear(r, y, bounds=(open_lower, upper), method="bvls", tol=1e-15).x
    result = projected_newton(terms, pattern, np.zeros(40), lower, upper, 1e-12, compiled_band_solve())
    assert result is not None
    assert np.sum(np.isclose(result.x, lower)) >= 3 and np.sum(np.isclose(result.x, upper)) >= 3
    assert np.abs(result.x - expected).max() <= 1e-12
    assert result.x[7] == 0.25
    # From the answer with its variables at a limit moved 5e-9 inside (within AT_LIMIT): they
    # are put back on it, and the rest converges.
    start = np.where(np.isclose(expected, lower) & (lower < upper), lower + 5e-9, expected)
    again = projected_newton(terms, pattern, start, lower, upper, 1e-12, compiled_band_solve())
    assert again is not None and np.abs(again.x - expected).max() <= 1e-12


@needs_compiler
def test_not_a_minimum_is_left_to_ipopt():
    """A start where the Hessian is indefinite (a saddle) and a function that never converges
    within the steps allowed (the tolerance below rounding) give None, not a wrong answer."""
    def saddle(x):
        return x[0] ** 2 - x[1] ** 2, np.array([2 * x[0], -2 * x[1]]), np.array([2.0, 0.0, -2.0])

    pattern = BandPattern(np.array([0, 0, 1]), np.array([0, 1, 1]))
    box = np.full(2, -1.0), np.full(2, 1.0)
    solve = compiled_band_solve()
    assert projected_newton(saddle, pattern, np.array([0.5, 0.1]), *box, 1e-12, solve) is None
    _, _, terms, pattern = banded_least_squares()
    assert projected_newton(terms, pattern, np.zeros(40), np.full(40, -1.0), np.full(40, 1.0), 0.0,
                            solve) is None


@needs_compiler
def test_band_solves_as_numpy_on_each_free_set():
    """The band of a banded SPD matrix on a set of free variables, solved, is numpy's dense
    solve of that submatrix to 1e-12, for free sets changing and coming back (the pattern keeps
    the last set's layout): entries given twice at one place (overlapping blocks) are summed."""
    r, _, terms, pattern = banded_least_squares()
    matrix, entries = r.T @ r, terms(np.zeros(40))[2]
    diagonal = pattern.rows == pattern.cols
    halved = np.concatenate([np.where(diagonal, 0.5, 1.0) * entries, 0.5 * entries[diagonal]])
    doubled = BandPattern(np.concatenate([pattern.rows, pattern.rows[diagonal]]),
                          np.concatenate([pattern.cols, pattern.cols[diagonal]]))
    rng, solve = np.random.default_rng(5), compiled_band_solve()
    masks = [np.ones(40, bool), rng.uniform(size=40) < 0.7, rng.uniform(size=40) < 0.4]
    for free in masks + masks[::-1]:
        b = rng.normal(size=free.sum())
        expected = np.linalg.solve(matrix[np.ix_(free, free)], b)
        got = solve(doubled.band(halved, free), b)
        assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()


def paper_nlp():
    problem = geoplan.problem_from_dict(paper_document(compare=[]))
    return problem, collocation.build_nlp(*nlp_structure(problem))


@needs_compiler
def test_newton_solves_the_paper_example_as_ipopt_does():
    """From the straight line's IK, the paper example is solved by Newton's steps (the plan says
    so), and IPOPT from the same guess, forced by switching Newton (and the box interior point)
    off, reaches the same control points to 1e-10 rad and the same energy to 1e-14 relative."""
    problem, nlp = paper_nlp()
    plan = plan_path(problem)
    assert plan.chosen.solver == "newton" and plan.chosen.status == "Solve_Succeeded"
    assert plan.message.startswith("projected Newton: Solve_Succeeded")
    guess = plan.path
    newton = nlp.solve(problem.start, problem.goal, guess, problem.regularization, exact_guess=True)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(collocation.nlp, "projected_newton", lambda *args: None)
        patch.setattr(collocation.nlp.CollocationNLP, "_interior_point", lambda *args: None)
        ipopt = nlp.solve(problem.start, problem.goal, guess, problem.regularization, exact_guess=True)
    assert newton.solver == "newton" and ipopt.solver == "ipopt" and ipopt.success
    assert np.abs(newton.path.control - ipopt.path.control).max() <= 1e-10
    assert abs(newton.objective - ipopt.objective) <= 1e-14 * ipopt.objective


@needs_compiler
def test_newton_terms_are_ipopts():
    """The energy, gradient and Hessian Newton's steps use are the NLP's own (IPOPT's grad_f and
    hess_lag) to rounding, at a point off the solution where the gradient is not small: the
    per-interval assembly adds every block once."""
    problem, nlp = paper_nlp()
    guess = nlp.resample(geoplan.path.joint_linear(problem.start, problem.goal))
    a = list(nlp.active)
    x = guess.control[a].ravel(order="F")
    seen = {}

    def spy(terms, *args):
        seen["terms"] = terms
        return None

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(collocation.nlp, "projected_newton", spy)
        lbx, ubx = (b.ravel(order="F") for b in nlp._bounds(problem.start, problem.goal))
        nlp._newton(nlp._box_terms(problem.start, problem.goal, problem.regularization), x, lbx, ubx,
                    nlp.options)
    energy, gradient, entries = seen["terms"](x)
    params = nlp._parameters(problem.start, problem.goal, problem.regularization, None, None, 0.0)
    f, g = nlp.options["grad_f"](x, params)
    g = np.asarray(g).ravel()
    assert abs(energy - float(f)) <= 1e-15 * float(f)
    assert np.abs(gradient - g).max() <= 1e-13 * np.abs(g).max() and np.abs(g).max() > 1e-3
    pattern = nlp._newton_layout[2][1]
    hessian = np.zeros((x.size, x.size))
    np.add.at(hessian, (pattern.rows, pattern.cols), entries)
    expected = np.triu(np.asarray(nlp.options["hess_lag"](x, params, 1.0, []).full()))
    assert np.abs(hessian - expected).max() <= 1e-13 * np.abs(expected).max()
