"""Mesh refinement and its error estimate, against the exact answer of line-feasible problems:
the straight line's length (notes/math.md), and its closed-form inverse kinematics (oracle); at a
joint limit, against a re-solve on the halved interval and the path on 400 intervals of degree 8."""

import functools

import numpy as np
import pytest

import geoplan
import oracle
from conftest import paper_document
from geoplan.path import BezierPath


def line_feasible(count, seed, margin=1e-3):
    """Seeded random start/goal pairs (joints 1-3 uniform in 95 % of their ranges) whose straight
    line's closed-form IK stays inside the limits and ends at the goal, at least ``margin`` from
    both singularities: the joint-1 axis (|H| [m]) and the stretched or folded elbow (|sin gamma|)."""
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < count:
        start, goal = (rng.uniform(oracle.LOWER * 0.95, oracle.UPPER * 0.95) for _ in range(2))
        start[3:], goal[3:] = (np.pi / 2, 0.0), (np.pi / 2, 0.0)
        inside, closest, ends = oracle.line_margin(start, goal, samples=201)
        if inside and ends and closest > margin:
            pairs.append((start, goal))
    return pairs


def planned(start, goal, regularization=1e-10, **collocation):
    doc = paper_document(start=[float(x) for x in start], goal=[float(x) for x in goal], compare=[],
                         regularization=regularization, collocation={"intervals": 50, **collocation})
    return geoplan.plan(geoplan.problem_from_dict(doc))


def exact_error(result, start, goal) -> float:
    """The path's true relative length error: over the straight line from eq. 14."""
    return result.path_length_m / np.linalg.norm(oracle.position(goal) - oracle.position(start)) - 1


def test_halving_intervals_keeps_the_path():
    """BezierPath.split (de Casteljau) is the same path: values and derivatives to rounding."""
    rng = np.random.default_rng(3)
    path = BezierPath(rng.normal(size=(3, 5 * 6 + 1)), 5)
    split = path.split([0, 2, 5]).split([1, 7])
    s = rng.uniform(0, 1, 2000)
    assert split.intervals == 11 and np.all(np.diff(split.mesh) > 0)
    for order, tolerance in ((0, 1e-14), (1, 1e-12), (2, 1e-10)):
        assert np.abs(split(s, order) - path(s, order)).max() <= tolerance * np.abs(path(s, order)).max()


PAIRS = line_feasible(200, seed=23)


def test_line_feasible_problems_reach_the_line():
    """200 seeded line-feasible problems, near-singular ones included (margin 1e-3): at the
    defaults every one is the straight line to ratio - 1 <= 1e-9. The tool within 1e-7 m of the
    line at every path.csv sample asks more: a wiggle of amplitude a on a mesh interval of length
    l lengthens the path by about (a / l)^2, so collocation.tolerance 1e-10; and the default
    regularisation 1e-10 itself moves the tool by up to 2e-6 m where the line passes 2 mm from
    the joint-1 axis (joint 1 turns fast there, and eps |q'|^2 resists it), so 1e-12."""
    worst = {"ratio": 0.0, "distance": 0.0, "default": 0.0}
    for start, goal in PAIRS:
        result = planned(start, goal, regularization=1e-12, tolerance=1e-10)
        assert result.solved
        ratio = exact_error(result, start, goal)
        _, _, xyz = result.samples()
        distance = oracle.distance_to_line(xyz, oracle.position(start), oracle.position(goal)).max()
        worst = {"ratio": max(worst["ratio"], ratio), "distance": max(worst["distance"], distance),
                 "default": max(worst["default"], exact_error(planned(start, goal), start, goal))}
        assert ratio >= -1e-12  # no path is shorter than the line
    assert worst["ratio"] <= 1e-9 and worst["distance"] <= 1e-7 and worst["default"] <= 1e-9, worst


def test_the_error_estimate_is_the_true_error():
    """On fixed meshes of 4, 8, 16 and 50 intervals, where the true error (over the line) is
    above rounding (1e-12), the reported estimate is within a factor 10 of it, both ways (seen
    here: 0.28 to 2.1)."""
    ratios = []
    for start, goal in line_feasible(12, seed=5):
        for intervals in (4, 8, 16, 50):
            result = planned(start, goal, intervals=intervals, refine=False)
            true, estimate = exact_error(result, start, goal), result.planned.mesh.error_estimate
            if true > 1e-12:
                ratios.append(true / estimate)
    assert len(ratios) >= 25
    assert 0.1 <= min(ratios) and max(ratios) <= 10, (min(ratios), max(ratios))


@functools.cache
def joint_limit_reference():
    """(youbot_joint_limit's file, its plan on 400 intervals of degree 8: the reference length)."""
    import yaml

    from conftest import ROOT

    file = ROOT / "problems" / "youbot_joint_limit.yaml"
    doc = dict(yaml.safe_load(file.read_text()), collocation={"degree": 8, "intervals": 400})
    return file, geoplan.plan_path(geoplan.problem_from_dict(doc, file=str(file)))


def test_the_estimate_at_a_joint_limit_is_what_halving_saves():
    """youbot_joint_limit rides joint 2's lower limit. The energy that halving an interval there
    would save (a local quadratic model whose points that a step would take past a limit are held
    on it) is within 10 % of what a re-solve with that interval halved saves (seen: 5.80e-9
    against 6.30e-9). The step used to be cut short at the first limit crossed, which left 1/7000
    of it: the plan reported 2.5e-12, within the tolerance, while its length is 2.3e-8 above that
    of 400 intervals of degree 8. Now it reports 1.7e-8 and the tolerance not met."""
    from geoplan.collocation import CollocationNLP, build_nlp
    from geoplan.planner import nlp_structure
    from geoplan.refinement import interval_errors

    file, reference = joint_limit_reference()
    problem = geoplan.load_problem(file)
    plan = geoplan.plan_path(problem)
    path, eps = plan.path, plan.final_regularization
    errors, energy = interval_errors(build_nlp(*nlp_structure(problem)), path, problem.start, problem.goal, eps)
    k = int(np.argmax(errors))
    mesh = np.sort(np.append(path.mesh, path.mesh[k:k + 2].mean()))
    finer = CollocationNLP(problem.robot, problem.metric, problem.active, len(mesh) - 1, problem.degree,
                           mesh=tuple(mesh.tolist()))
    halved = finer.solve(problem.start, problem.goal, path.split(np.array([k])), eps, None, refined=True)
    assert halved.success and errors[k] == pytest.approx(energy - halved.objective, rel=0.1)
    true = plan.path_length_m / reference.path_length_m - 1
    assert not plan.mesh.tolerance_met and 0.5 <= true / plan.mesh.error_estimate <= 2, (true, plan.mesh.error_estimate)


def test_a_path_on_a_limit_never_counts_as_within_the_tolerance(monkeypatch):
    """The control points bound the path, so it leaves a joint limit at a mesh node: an error no
    halving's estimate sees. youbot_joint_limit refined once at its limit (which the planner does
    not try) estimates 9.5e-17, while its length is 4.8e-9 above that of 400 intervals of degree 8,
    beyond the tolerance 1e-9: the mesh says limit_contact, not within the tolerance (it said
    tolerance, within it)."""
    import geoplan.refinement

    file, reference = joint_limit_reference()
    monkeypatch.setattr(geoplan.refinement, "_at_limits", lambda *_: False)
    plan = geoplan.plan_path(geoplan.load_problem(file))
    assert plan.mesh.refinements >= 1 and plan.mesh.error_estimate <= 1e-12
    assert plan.path_length_m / reference.path_length_m - 1 > 1e-9
    assert plan.mesh.stopped == "limit_contact" and plan.mesh.tolerance_met is False


def test_a_plan_at_the_energy_bound_reports_a_bound_of_its_error():
    """Where the energy comes within the tolerance of its lower bound |p1 - p0|^2 (eq. 14), the
    plan is not refined further and mesh.error_estimate is sqrt(E / |p1 - p0|^2) - 1 (plus 1e-14
    for the quadrature's rounding), which no path's relative error exceeds: checked against the
    true error on 12 problems and the paper example, from the reported sqrt_energy and eq. 14's
    line (seen: true error 0.3 to 1 times the bound where it is above 1e-12)."""
    cases = [(start, goal, planned(start, goal)) for start, goal in line_feasible(12, seed=5)]
    paper = geoplan.plan(geoplan.problem_from_dict(paper_document(compare=[])))
    cases.append((paper.problem.start, paper.problem.goal, paper))
    bounded, above_rounding = 0, 0
    for start, goal, result in cases:
        mesh = result.summary()["mesh"]
        if mesh["stopped"] != "lower_bound":
            continue
        bounded += 1
        line = np.linalg.norm(oracle.position(goal) - oracle.position(start))
        assert mesh["error_estimate"] == pytest.approx(result.summary()["sqrt_energy"] / line - 1, abs=2e-14)
        assert exact_error(result, start, goal) <= mesh["error_estimate"]
        assert mesh["tolerance_met"] and mesh["error_estimate"] <= 1e-9
        above_rounding += mesh["error_estimate"] > 1e-12  # where the comparison bites (5 seen)
    assert bounded >= 10 and above_rounding >= 3 and paper.summary()["mesh"]["stopped"] == "lower_bound"


NEAR_ELBOW = (np.array([0.084, 0.4432, 0.6745, np.pi / 2, 0]), np.array([1.3681, 0.2898, -0.9537, np.pi / 2, 0]))


def test_refinement_resolves_a_near_singular_line():
    """A line that passes near the elbow singularity (|sin gamma| = 0.063; joints 2 and 3 speed up
    to 32 and 52 rad per unit s on its closed-form IK): the fixed 50-interval mesh misses the line
    by 5e-6; refinement grades the mesh where the joints speed up and reaches 1e-9, with fewer
    than 2 x 50 intervals (56 seen); path.csv stays at uniform s."""
    start, goal = NEAR_ELBOW
    assert 0.05 < oracle.line_margin(start, goal, samples=2001)[1] < 0.07
    fixed, refined = planned(start, goal, refine=False), planned(start, goal)
    assert exact_error(fixed, start, goal) > 1e-6
    mesh = refined.planned.mesh
    assert exact_error(refined, start, goal) <= 1e-9 and mesh.tolerance_met and mesh.error_estimate <= 1e-9
    assert mesh.refinements >= 1 and 50 < mesh.intervals < 100
    widths = np.diff(refined.planned.path.mesh)
    assert widths.max() / widths.min() >= 8  # graded, not uniform
    s, _, _ = refined.samples()
    assert np.allclose(np.diff(s), 1 / (len(s) - 1))
    assert refined.summary()["mesh"]["intervals"] == mesh.intervals


def test_refine_false_keeps_the_mesh():
    start, goal = NEAR_ELBOW
    result = planned(start, goal, refine=False)
    assert result.summary()["mesh"] == {"intervals": 50, "refinements": 0, "tolerance_met": False,
                                        "error_estimate": pytest.approx(result.planned.mesh.error_estimate),
                                        "stopped": "not_refined"}
    assert result.planned.path.breaks is None


# Paths off the straight line past a rank loss of G: one passes 0.6 mm from the joint-1 axis (its
# line leaves joint 2's limits), one flips the elbow (its line's IK ends on the other branch).
OFF_LINE_SINGULAR = {"axis": ([1.6772, -1.0103, 1.6289, np.pi / 2, 0], [-1.7223, 1.0805, 0.1532, np.pi / 2, 0]),
                     "elbow": ([-0.9575, -0.5614, 0.7654, np.pi / 2, 0], [0.5429, 1.3217, -2.0384, np.pi / 2, 0])}


@pytest.mark.parametrize("case", sorted(OFF_LINE_SINGULAR))
def test_paths_off_the_line_next_to_a_rank_loss_are_not_refined(case):
    """Where a path that is not the straight line comes next to a rank loss of the metric, it
    approximates a limit that turns in place or touches the workspace's boundary: the planner
    reports the estimate unrefined, with mesh.stopped "singular". The rank loss is checked with
    eq. 17 (the oracle's G: its smallest eigenvalue below 1e-4 of the largest on the path), and
    the rule against refining anyway: the first re-solve cuts the estimate by less than 4."""
    from geoplan.collocation import build_nlp
    from geoplan.planner import nlp_structure
    from geoplan.refinement import refine

    start, goal = (np.array(x, dtype=float) for x in OFF_LINE_SINGULAR[case])
    inside, _, ends = oracle.line_margin(start, goal, samples=201)
    assert not (inside and ends)  # the line is not feasible: the geodesic leaves it
    result = planned(start, goal)
    mesh = result.planned.mesh
    assert (mesh.stopped, mesh.refinements, mesh.tolerance_met) == ("singular", 0, False)
    assert result.summary()["mesh"]["stopped"] == "singular"
    q = result.planned.path(np.linspace(0.0, 1.0, 4001))
    eigenvalues = np.array([np.linalg.eigvalsh(oracle.metric17(x)) for x in q])
    assert np.min(eigenvalues[:, 0] / eigenvalues[:, -1]) < 1e-4
    if case == "axis":
        assert min(np.hypot(*oracle.position(x)[:2]) for x in q) < 1e-3
    p = result.problem
    nlp = build_nlp(*nlp_structure(p))
    _, forced = refine(nlp, result.planned.path, p.start, p.goal, result.planned.final_regularization,
                       np.zeros((3, 2)), p.tolerance, p.max_intervals)
    assert forced.refinements >= 1 and forced.error_estimate > mesh.error_estimate / 4
