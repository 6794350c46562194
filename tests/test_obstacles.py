"""Obstacles: every link sphere clears them on a dense resample; the path bends around them."""

import numpy as np
import pytest
import yaml

import geoplan
import oracle
from conftest import ROOT, paper_document
from geoplan.cli import main
from geoplan.collision import clearance, sphere_centres
from geoplan.robot import YOUBOT

A, B = oracle.position(oracle.PAPER_START), oracle.position(oracle.PAPER_GOAL)
CENTER, RADIUS = A + 0.7 * (B - A), 0.015


@pytest.fixture(scope="module")
def avoided():
    return geoplan.plan(geoplan.load_problem(ROOT / "problems" / "youbot_obstacle.yaml"))


def test_no_link_sphere_enters_the_obstacle(avoided):
    """On 40 samples per interval, every link sphere (and the floor) keeps clear (>= 0 m)."""
    assert avoided.solved
    s = np.linspace(0, 1, avoided.problem.intervals * 40 + 1)
    q = avoided.path(s)
    c = sphere_centres(YOUBOT, q)
    gaps = np.linalg.norm(c - CENTER[:, None, None], axis=0) - RADIUS - YOUBOT.collision_radius
    assert gaps.min() >= 0.0
    assert (c[2] - YOUBOT.collision_radius + 0.1).min() >= 0.0
    assert avoided.summary()["obstacles"]["min_clearance_m"] >= 0.0


def feasible_detour():
    """Length [m] of a hand-built detour the whole arm can follow: straight up to a point above
    the sphere, straight down to the goal, raised until the closed-form IK of that polyline keeps
    every link sphere clear of the obstacle on 400 samples."""
    from geoplan.collision import Obstacles

    obstacles = Obstacles(CENTER[None, :], np.array([RADIUS]), -0.1)
    line = (B - A) / np.linalg.norm(B - A)
    up = np.array([0, 0, 1.0]) - line[2] * line
    up /= np.linalg.norm(up)
    for lift in np.arange(0.05, 0.3, 0.005):
        via = CENTER + lift * up
        points = [A + t * (via - A) for t in np.linspace(0, 1, 200)]
        points += [via + t * (B - via) for t in np.linspace(0, 1, 200)[1:]]
        qs, t1 = [], 0.0
        for p in points:
            q, _ = oracle.ik(p, oracle.branch(oracle.PAPER_START), t1)
            t1 = q[0]
            qs.append(q)
        qs = np.array(qs)
        if not np.isnan(qs).any() and clearance(YOUBOT, obstacles, qs).min() >= 0:
            return np.linalg.norm(via - A) + np.linalg.norm(B - via)
    raise AssertionError("no feasible detour found")


def test_longer_than_the_line_shorter_than_a_detour(avoided):
    """Longer than the straight line, shorter than a feasible hand-built detour over the sphere."""
    line = np.linalg.norm(B - A)
    assert line * (1 + 1e-3) < avoided.path_length_m < feasible_detour()


def test_start_inside_an_obstacle_is_invalid(write_problem, capsys):
    """The arm at the start overlapping an obstacle: exit 2, one line naming start."""
    path = write_problem(paper_document(obstacles=[{"center": A.tolist(), "radius": 0.02}]))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "start" in err and "overlaps" in err


@pytest.mark.parametrize("obstacles", [[{"center": [0, 0, 0], "radius": 0}],
                                       [{"center": [0, 0], "radius": 0.1}],
                                       [{"centre": [0, 0, 0], "radius": 0.1}]])
def test_bad_obstacles_are_invalid(write_problem, capsys, obstacles):
    path = write_problem(paper_document(obstacles=obstacles))
    assert main(["check", str(path)]) == 2
    assert "obstacles[1]" in capsys.readouterr().err


def test_clearance_of_the_spheres_is_exact():
    """At q = 0 (arm straight up) a sphere obstacle beside the top sphere: clearance by hand."""
    from geoplan.collision import Obstacles

    obstacles = Obstacles(np.array([[0.2, 0.0, 0.583]]), np.array([0.05]), None)
    assert clearance(YOUBOT, obstacles, np.zeros((1, 5)))[0] == pytest.approx(0.2 - 0.05 - 0.04, abs=1e-12)


def test_constraint_jacobian_and_hessian_match_central_differences():
    """The NLP's hand-assembled derivatives (per-check compiled blocks scattered into sparse
    patterns), with an obstacle, the floor and a free goal end, at a random point: the
    constraint Jacobian equals central differences of the constraints, and the Lagrangian's
    Hessian those of its gradient, to 1e-8 (entries of order 0.1 to 10); no true nonzero lies
    outside the sparsity patterns."""
    import casadi as ca

    from geoplan.collocation import build_nlp
    from geoplan.metrics import ArcLength

    nlp = build_nlp(YOUBOT, ArcLength(), (0, 1, 2), 6, 5, (False, True), (1, True))
    jac_g, grad_f, hess_lag = (nlp.options[name] for name in ("jac_g", "grad_f", "hess_lag"))
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 1.0, jac_g.size1_in(0))
    p = np.concatenate([oracle.PAPER_START, oracle.PAPER_GOAL, [1e-10], rng.normal(size=6) * 0.1,
                        CENTER, [RADIUS], [-0.1, 0.002]])
    assert len(p) == jac_g.size1_in(1)
    lam = rng.normal(size=jac_g.size1_out(0))
    dense = lambda m: np.asarray(ca.DM(m).full())  # noqa: E731
    jacobian = dense(jac_g(x, p)[1])
    reference = oracle.central_differences(lambda y: dense(jac_g(y, p)[0]).ravel(), x)
    assert np.abs(jacobian - reference).max() <= 1e-8
    assert np.abs(jacobian).max() > 0.1
    gradient = lambda y: dense(grad_f(y, p)[1]).ravel() + dense(jac_g(y, p)[1]).T @ lam  # noqa: E731
    upper = dense(hess_lag(x, p, 1.0, lam))
    hessian = upper + np.triu(upper, 1).T
    reference = oracle.central_differences(gradient, x)
    assert np.abs(hessian - (reference + reference.T) / 2).max() <= 1e-8 * max(1.0, np.abs(hessian).max())


def test_an_active_set_nlp_is_the_whole_nlp_restricted_to_its_rows():
    """An NLP imposing only some clearance rows (an active set) has exactly those rows of the
    whole NLP's constraints and Jacobian, and its Lagrangian Hessian is the whole one's with the
    other rows' multipliers 0 (to 1e-12: the same arithmetic, summed in another order)."""
    import casadi as ca

    from geoplan.collocation import build_nlp, subset_nlp
    from geoplan.metrics import ArcLength

    whole = build_nlp(YOUBOT, ArcLength(), (0, 1, 2), 6, 5, (False, True), (1, True))
    rows = tuple(range(3, whole.obstacle_constraints, 7))
    part = subset_nlp(whole, rows)
    assert part.obstacle_constraints == len(rows) < whole.obstacle_constraints
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, whole.options["jac_g"].size1_in(0))
    p = np.concatenate([oracle.PAPER_START, oracle.PAPER_GOAL, [1e-10], rng.normal(size=6) * 0.1,
                        CENTER, [RADIUS], [-0.1, 0.002]])
    dense = lambda m: np.asarray(ca.DM(m).full())  # noqa: E731
    kept = np.r_[0:3, 3 + np.array(rows)]  # the free goal's 3 rows come first in both
    g_whole, j_whole = (dense(m) for m in whole.options["jac_g"](x, p))
    g_part, j_part = (dense(m) for m in part.options["jac_g"](x, p))
    assert np.abs(g_part - g_whole[kept]).max() <= 1e-12
    assert np.abs(j_part - j_whole[kept]).max() <= 1e-12
    lam = rng.normal(size=len(kept))
    lam_whole = np.zeros(len(g_whole))
    lam_whole[kept] = lam
    h_part = dense(part.options["hess_lag"](x, p, 1.0, lam))
    h_whole = dense(whole.options["hess_lag"](x, p, 1.0, lam_whole))
    assert np.abs(h_part - h_whole).max() <= 1e-12 * np.abs(h_whole).max()


def test_the_active_set_plan_is_the_whole_nlps(monkeypatch):
    """A sphere where the joint-linear start's first solve brings rows it left out near (a
    second round of the active set): the plan equals the one with every clearance row imposed,
    in length to 1e-9 and in the joints to 1e-4 rad (the energy is that flat here: two IPOPT
    barrier strategies on the whole NLP gave paths 1.2e-5 rad apart, of equal length to 1e-10)."""
    from dataclasses import replace

    from geoplan import avoidance
    from geoplan.collision import Obstacles

    problem = replace(geoplan.load_problem(ROOT / "problems" / "youbot_obstacle.yaml"),
                      obstacles=Obstacles(np.array([[0.2064, 0.0749, 0.1505]]), np.array([0.016]), -0.1))
    rounds, solve_active = [], avoidance.solve_active

    def counted(*args):
        solves = solve_active(*args)
        rounds.append(len(solves))
        return solves

    monkeypatch.setattr(avoidance, "solve_active", counted)
    active = geoplan.plan(problem)
    assert active.solved and max(rounds) >= 2
    monkeypatch.setattr(avoidance, "ACTIVE_DISTANCE", np.inf)
    whole = geoplan.plan(problem)
    assert whole.solved and max(rounds[-2:]) == 1
    assert abs(active.path_length_m / whole.path_length_m - 1) <= 1e-9
    s = np.linspace(0, 1, 2001)
    assert np.abs(active.path(s) - whole.path(s)).max() <= 1e-4
    assert active.summary()["obstacles"]["min_clearance_m"] >= 0.0


def test_obstacle_avoidance_through_redundancy_is_polished():
    """youbot_obstacle with all five joints (the paper's future work) on 50 intervals: solved at
    eps 1e-4, then continued to 1e-6 from that solution with IPOPT's monotone barrier, in 91
    iterations. With the adaptive barrier of the cold starts that step ran into IPOPT's limit of
    500 iterations (5 s; 3000 did not converge either: the barrier fell to 1e-11 with the dual
    infeasibility stuck at 7e-4), and the path kept eps 1e-4. Every link sphere stays clear."""
    from geoplan.planner import POLISHED_REGULARIZATION

    doc = yaml.safe_load((ROOT / "problems" / "youbot_obstacle.yaml").read_text())
    doc.update(active=[1, 2, 3, 4, 5], compare=[], collocation={"intervals": 50})
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    assert result.solved and result.planned.final_regularization == POLISHED_REGULARIZATION
    assert result.extras["obstacles"]["min_clearance_m"] >= 0.0


def test_the_retimed_trajectory_is_checked_against_the_obstacles_too(monkeypatch):
    """With a timing section the trajectory follows a spline within timing.path_tolerance of the
    path, so its clearance is checked on its own: on youbot_obstacle it is the path's to 1e-6 m
    (the spline strays 4e-6 rad). A trajectory that entered an obstacle (here by a stand-in
    clearance of -2 mm) fails the plan, and the message names the tolerance to tighten."""
    from geoplan import timing

    doc = yaml.safe_load((ROOT / "problems" / "youbot_obstacle.yaml").read_text())
    doc["timing"] = {}
    result = geoplan.plan(geoplan.problem_from_dict(doc))
    block = result.summary()["obstacles"]
    assert result.solved and abs(block["trajectory_min_clearance_m"] - block["min_clearance_m"]) <= 1e-6
    monkeypatch.setattr(timing, "trajectory_checks", lambda problem, trajectory: (0.0, -0.002))
    failed = geoplan.plan(geoplan.problem_from_dict(doc))
    assert failed.status == "failed" and "timing.path_tolerance" in failed.message
    assert failed.summary()["obstacles"]["trajectory_min_clearance_m"] == -0.002
