"""Obstacles: every link capsule clears them on the whole path; the path bends around them."""

import numpy as np
import pytest
import yaml

import geoplan
import oracle
from conftest import ROOT, paper_document
from geoplan.cli import main
from geoplan.collision import clearance, sphere_centres
from geoplan.kinematics import kinematics
from geoplan.measures import end_effector_length
from geoplan.robot import YOUBOT

A, B = oracle.position(oracle.PAPER_START), oracle.position(oracle.PAPER_GOAL)
CENTER, RADIUS = A + 0.7 * (B - A), 0.015


@pytest.fixture(scope="module")
def avoided():
    return geoplan.plan(geoplan.load_problem(ROOT / "problems" / "youbot_obstacle.yaml"))


def youbot_chain(q):
    """The youBot's joint points and tool (m, 5 or 6 points, 3) in closed form (eq. 14's terms)."""
    q = np.atleast_2d(q)
    t1, t2, t23, t234 = q[:, 0], q[:, 1], q[:, 1] + q[:, 2], q[:, 1] + q[:, 2] + q[:, 3]
    c1, s1 = np.cos(t1), np.sin(t1)

    def step(length, angle):
        return length * np.stack([c1 * np.sin(angle), s1 * np.sin(angle), np.cos(angle)], axis=1)

    p1 = np.tile([0.0, 0.0, oracle.L1], (len(q), 1))
    p2 = p1 + step(oracle.L2, t2)
    p3 = p2 + step(oracle.L3, t23)
    p4 = p3 + step(0.081, t234)
    return np.stack([np.zeros_like(p1), p1, p2, p3, p4, p3 + step(oracle.L45, t234)], axis=1)


def brute_capsule_clearance(q, center, radius, floor, per_link=4001):
    """The capsules' clearance from the closed-form chain, every link sampled at ``per_link`` points."""
    chain = youbot_chain(q)
    t = np.linspace(0, 1, per_link)[None, :, None]
    worst = np.inf
    for i in range(1, chain.shape[1] - 1):  # link 1 (base to shoulder) never moves
        x = chain[:, i, None, :] + t * (chain[:, i + 1, None, :] - chain[:, i, None, :])
        worst = min(worst, (np.linalg.norm(x - center, axis=2) - radius - YOUBOT.collision_radius).min(),
                    (x[..., 2] - YOUBOT.collision_radius - floor).min())
    return worst


def test_no_link_capsule_enters_the_obstacle(avoided):
    """On 400 samples per interval, every point of every link capsule (sampled 4001 times a link,
    from the closed-form chain) keeps clear of the sphere and the floor; the reported
    min_clearance_m is that clearance (to 1e-6 m: the dense check has 20 samples per interval)."""
    assert avoided.solved
    q = avoided.path(np.linspace(0, 1, avoided.problem.intervals * 400 + 1))
    obstacles = avoided.problem.obstacles
    worst = brute_capsule_clearance(q, obstacles.centers[0], obstacles.radii[0], obstacles.floor)
    assert worst >= 0.0
    assert abs(avoided.summary()["obstacles"]["min_clearance_m"] - worst) <= 1e-6


def test_the_exact_capsule_clearance_is_the_brute_force_one():
    """collision.clearance on 200 random configurations and obstacles equals the closed-form chain
    sampled 4001 times a link, to the sampling's resolution (1e-8 m), and never exceeds it."""
    from geoplan.collision import Obstacles

    rng = np.random.default_rng(5)
    qs = rng.uniform(YOUBOT.lower, YOUBOT.upper, (200, 5))
    for q in qs:
        center, radius, floor = rng.uniform([-0.4, -0.4, -0.1], [0.4, 0.4, 0.6]), rng.uniform(0.01, 0.1), -0.2
        exact = clearance(YOUBOT, Obstacles(center[None, :], np.array([radius]), floor), q[None, :])[0]
        brute = brute_capsule_clearance(q, center, radius, floor)
        assert exact <= brute + 1e-12 and brute - exact <= 1e-8


def test_the_sphere_rows_cover_the_whole_capsule():
    """Where every clearance row of a configuration (margin 0) is >= 0, and the shoulder's fixed
    point (not a row: it never moves) keeps the rows' distance too, the exact capsule clearance is
    >= 0: on 4000 random configurations and obstacles, the 3 in 4 where they hold. Without the
    rows' spacing term (plain |c - o| - R - r, the spheres alone) some such capsule enters."""
    import casadi as ca

    from geoplan.collision import Obstacles, clearances_expr, sphere_offsets

    q_sym, par = ca.SX.sym("q", 5), ca.SX.sym("obstacle", 4)
    rows = ca.Function("rows", [q_sym, par], [clearances_expr(YOUBOT, q_sym, par, 0.0, 1, False, 0.0)])
    rng = np.random.default_rng(9)
    held, entered_without = 0, 0
    for _ in range(4000):
        q = rng.uniform(YOUBOT.lower, YOUBOT.upper)
        center, radius = rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.6]), rng.uniform(0.005, 0.05)
        values = np.asarray(rows(q, np.append(center, radius))).ravel()
        exact = clearance(YOUBOT, Obstacles(center[None, :], np.array([radius])), q[None, :])[0]
        shoulder = np.linalg.norm(center - [0.0, 0.0, oracle.L1]) - np.hypot(radius + 0.04, sphere_offsets(YOUBOT)[0])
        if values.min() >= 0.0 and shoulder >= 0.0:
            held += 1
            assert exact >= -1e-12
        plain = np.linalg.norm(sphere_centres(YOUBOT, q[None, :])[:, 0, :].T - center, axis=1) - radius - 0.04
        entered_without += plain.min() >= 0.0 and exact < 0.0
    assert held >= 2000 and entered_without > 0
    assert sphere_offsets(YOUBOT).max() <= YOUBOT.collision_radius / 2


def test_the_proven_clearance_is_at_most_the_brute_force_one():
    """collision.proven_clearance (what the spheres prove, the shoulder's fixed one included) is
    <= the capsules' brute-force clearance, and within a sphere spacing term of it (<= 0.04 m),
    on 500 random configurations, obstacles and floors."""
    from geoplan.collision import Obstacles, proven_clearance

    rng = np.random.default_rng(10)
    for _ in range(500):
        q = rng.uniform(YOUBOT.lower, YOUBOT.upper)
        center, radius = rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.6]), rng.uniform(0.005, 0.05)
        floor = rng.uniform(-0.3, 0.0)
        proven = proven_clearance(YOUBOT, Obstacles(center[None, :], np.array([radius]), floor), q[None, :])[0]
        brute = brute_capsule_clearance(q, center, radius, floor, 801)
        assert brute - 0.04 <= proven <= brute + 1e-12


def test_the_gap_speed_bounds_hold():
    """collision.gap_speed_bounds is >= the largest speed |dx/ds| of any chain point (closed form,
    by differences on 400 samples a gap) on every gap between the check points, along 20 random
    Bezier paths inside the limits (inactive joints moving too)."""
    from geoplan.collision import gap_speed_bounds
    from geoplan.collocation.sparsity import check_points
    from geoplan.path import BezierPath

    rng = np.random.default_rng(2)
    for _ in range(20):
        centre = rng.uniform(YOUBOT.lower * 0.8, YOUBOT.upper * 0.8)
        control = centre[:, None] + rng.uniform(-0.6, 0.6, (5, 1)) * np.linspace(0, 1, 6 * 4 + 1)
        control += rng.normal(0.0, 0.02, control.shape)
        path = BezierPath(control, 4)
        s = check_points(6, 4)[1]
        bounds = gap_speed_bounds(YOUBOT, path, s)
        for c, bound in enumerate(bounds):
            samples = np.linspace(s[c], s[c + 1], 401)
            chain = youbot_chain(path(samples))
            speed = np.linalg.norm(np.diff(chain, axis=0), axis=2).max() / (samples[1] - samples[0])
            assert speed <= bound


def test_the_clearance_holds_by_construction(avoided, monkeypatch):
    """youbot_obstacle is clear by construction: its clearance bound is >= 0 and below the
    brute-force clearance, and on every gap between two checks the brute-force capsule
    clearance stays above (G_c + G_c+1 - L_c h) / 2, the bound the proof rests on, G_c the
    brute-force clearance at the checks (>= the spheres' proven one); with a single round of
    margin (the guess's) the bound is negative here and the flag false, as it must be then."""
    import geoplan.avoidance as avoidance
    from geoplan.collision import gap_speed_bounds
    from geoplan.collocation.sparsity import check_points

    block = avoided.summary()["obstacles"]
    assert block["by_construction"] is True
    assert 0.0 <= block["clearance_bound_m"] <= block["min_clearance_m"]
    problem, path = avoided.problem, avoided.path
    o = problem.obstacles
    s = check_points(problem.intervals, problem.degree)[1]
    bounds = gap_speed_bounds(YOUBOT, path, s)
    for c in range(len(s) - 1):
        samples = np.linspace(s[c], s[c + 1], 41)
        g = [brute_capsule_clearance(path(x), o.centers[0], o.radii[0], o.floor, 401) for x in samples]
        assert min(g) >= (g[0] + g[-1] - bounds[c] * (s[c + 1] - s[c])) / 2 - 1e-6
    monkeypatch.setattr(avoidance, "MARGIN_ROUNDS", 1)
    doc = yaml.safe_load((ROOT / "problems" / "youbot_obstacle.yaml").read_text())
    one_round = geoplan.plan_path(geoplan.problem_from_dict(dict(doc, compare=[]))).clearance
    assert one_round.clearance_bound_m < 0.0 and one_round.by_construction is False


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


def test_the_compared_paths_clearances_are_reported(avoided):
    """The ODE shooting and the joint-linear path ignore obstacles: each method's min_clearance_m
    is its capsules' clearance (brute force on the closed-form chain, 100 samples per interval,
    to 1e-6 m), and the report's table says by how much each enters the sphere. The shooting
    geodesic is the straight line, which passes through the sphere's centre (70 % along it): it
    enters by the sphere's and the capsules' radii, 0.015 + 0.04 m (to 1e-5 m: the centre is
    given to 5 digits)."""
    from geoplan.report import comparison_rows

    obstacles, summary = avoided.problem.obstacles, avoided.summary()
    s = np.linspace(0, 1, avoided.problem.intervals * 100 + 1)
    for name in ("shooting", "joint_linear"):
        path = avoided.comparison.methods[name].path
        worst = brute_capsule_clearance(path(s), obstacles.centers[0], obstacles.radii[0], obstacles.floor, 1001)
        assert abs(summary["methods"][name]["min_clearance_m"] - worst) <= 1e-6, name
        assert worst < 0
    assert abs(summary["methods"]["shooting"]["min_clearance_m"] + 0.015 + YOUBOT.collision_radius) <= 1e-5
    labels = [row[0] for row in comparison_rows(summary)]
    assert labels[1] == "ODE shooting (paper; joint-linear seed) (enters an obstacle by 0.055 m)"
    assert labels[2].startswith("joint-linear (traditional) (enters an obstacle by 0.048")
    assert "min_clearance_m" not in summary["methods"]["collocation"]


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


def test_clearance_of_the_capsules_is_exact():
    """At q = 0 (arm straight up) a sphere obstacle beside the tool: clearance by hand."""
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


@pytest.mark.parametrize("step,share", [(7, 1), (5, 3)])
def test_an_active_set_nlp_is_the_whole_nlp_restricted_to_its_rows(step, share):
    """An NLP imposing only some clearance rows (an active set) has exactly those rows of the
    whole NLP's constraints and Jacobian, and its Lagrangian Hessian is the whole one's with the
    other rows' multipliers 0 (to 1e-12: the same arithmetic, summed in another order). Every
    ``step``-th row of the first 1 / ``share`` of them: rows at every check (evaluated through
    the mesh's maps), or at a third of them (through maps of their own)."""
    import casadi as ca

    from geoplan.collocation import build_nlp, nlp, subset_nlp
    from geoplan.metrics import ArcLength

    whole = build_nlp(YOUBOT, ArcLength(), (0, 1, 2), 6, 5, (False, True), (1, True))
    rows = tuple(range(3, whole.obstacle_constraints // share, step))
    checks = len(np.unique(np.array(rows) // whole.n_conditions)) / whole.check_points
    assert (checks > nlp.EVERY_CHECK) == (share == 1)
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


def test_a_re_solve_starts_from_the_last_solutions_multipliers():
    """youbot_obstacle from the straight line's IK, solved at the margin its guess asks for, then
    at the larger one its solution asks for (a second margin round): from the first solution's
    multipliers IPOPT reaches the minimum a cold start from the same path reaches (energy to
    1e-9, joints to 1e-6 rad) in at most half its iterations (14 against 41 here)."""
    from geoplan import avoidance
    from geoplan.collocation import build_nlp
    from geoplan.planner import initial_guesses, nlp_structure

    p = geoplan.load_problem(ROOT / "problems" / "youbot_obstacle.yaml")
    nlp = build_nlp(*nlp_structure(p))
    guess = initial_guesses(p, nlp)["straight_line_ik"]
    first = avoidance.solve_active(nlp, p, guess, p.regularization, None,
                                   avoidance.required_margin(p, guess, nlp))[-1]
    margin = avoidance.MARGIN_GROWTH * avoidance.required_margin(p, first.path, nlp)
    assert first.success and first.multipliers
    warm, cold = (avoidance.solve_active(nlp, p, first.path, p.regularization, None, margin,
                                         multipliers=multipliers)
                  for multipliers in (first.multipliers, None))
    assert len(warm) == len(cold) == 1 and warm[0].success and cold[0].success
    assert abs(warm[0].objective / cold[0].objective - 1) <= 1e-9
    assert np.abs(warm[0].path.control - cold[0].path.control).max() <= 1e-6
    assert warm[0].iterations <= cold[0].iterations / 2


def test_obstacle_avoidance_through_redundancy_keeps_the_shorter_polish():
    """youbot_obstacle with all five joints (the paper's future work) on 50 intervals: solved at
    eps 1e-4, then continued to 1e-6 from that solution with IPOPT's monotone barrier, which
    converges (with the adaptive barrier of the cold starts that step ran into IPOPT's limit of
    500 iterations). At eps 1e-6 the joints move faster, so the clearance can fall faster
    between two checks and the margin that proves the path clear grows (0.85 to 1.87 mm): the
    polished path is 0.3 % longer, and the plan keeps the shorter one, at eps 1e-4. Every link
    sphere stays clear."""
    from geoplan.avoidance import solve_clear
    from geoplan.collocation import build_nlp
    from geoplan.planner import nlp_structure

    doc = yaml.safe_load((ROOT / "problems" / "youbot_obstacle.yaml").read_text())
    doc.update(active=[1, 2, 3, 4, 5], compare=[], collocation={"intervals": 50})
    problem = geoplan.problem_from_dict(doc)
    result = geoplan.plan(problem)
    assert result.solved and result.planned.final_regularization == problem.regularization == 1e-4
    assert result.extras["obstacles"]["min_clearance_m"] >= 0.0
    nlp = build_nlp(*nlp_structure(problem))
    polished, margin, bound = solve_clear(nlp, problem, result.planned.path, 1e-6, None, warm=True)
    assert polished.success and bound >= 0.0 and margin > result.extras["obstacles"]["margin_m"]
    longer = end_effector_length(kinematics(problem.robot), polished.path)
    assert longer > result.path_length_m * (1 + 1e-3)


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
