"""Other arms from robot files (PoE twists), and the multi-start search for the shortest path."""

import numpy as np
import pytest
import yaml

import geoplan
import oracle
from conftest import ROOT, paper_document
from geoplan.cli import main
from geoplan.kinematics import kinematics
from geoplan.robot_file import load_robot

ROBOTS = ROOT / "problems" / "robots"


def plan_doc(doc, where=ROOT / "problems" / "x.yaml"):
    return geoplan.plan(geoplan.problem_from_dict(doc, file=str(where)))


def test_youbot_file_gives_identical_results():
    """The youBot robot file and the built-in model plan the same path (1e-12 rad)."""
    built_in = plan_doc(paper_document(compare=[]))
    from_file = plan_doc(paper_document(robot="robots/youbot.yaml", compare=[]))
    s = np.linspace(0, 1, 1001)
    assert np.abs(built_in.path(s) - from_file.path(s)).max() <= 1e-12
    assert abs(built_in.path_length_m - from_file.path_length_m) <= 1e-12


def test_ur5_twists_and_forward_kinematics_match_modern_robotics():
    """UR5: the screw axes of Lynch & Park, Example 4.5, and their forward-kinematics example
    theta = (0, -pi/2, 0, 0, pi/2, 0) -> T = [[0,-1,0,0.095],[1,0,0,0.109],[0,0,1,0.988]] (1e-12)."""
    ur5 = load_robot(ROBOTS / "ur5.yaml")
    assert ur5.name == "ur5" and load_robot(ROBOTS / "planar3r.yaml").name == "planar3r"
    w1, w2, l1, l2, h1, h2 = 0.109, 0.082, 0.425, 0.392, 0.089, 0.095
    book = np.array([[0, 0, 0, 0, 0, 1], [-h1, 0, 0, 0, 1, 0], [-h1, 0, l1, 0, 1, 0],
                     [-h1, 0, l1 + l2, 0, 1, 0], [-w1, l1 + l2, 0, 0, 0, -1],
                     [h2 - h1, 0, l1 + l2, 0, 1, 0]])
    assert np.abs(ur5.twists - book).max() <= 1e-12
    assert np.abs(ur5.home[:3, 3] - [l1 + l2, w1 + w2, h1 - h2]).max() <= 1e-12  # M of Example 4.5
    g = np.asarray(kinematics(ur5).pose(np.array([0, -np.pi / 2, 0, 0, np.pi / 2, 0])))
    expected = np.array([[0, -1, 0, 0.095], [1, 0, 0, 0.109], [0, 0, 1, 0.988], [0, 0, 0, 1]])
    assert np.abs(g - expected).max() <= 1e-12


PLANAR = dict(name="planar", robot="robots/planar3r.yaml", metric="arc_length")


def planar_position(q, links=(0.3, 0.25, 0.15)):
    angles = np.cumsum(q)
    return np.array([np.dot(links, np.cos(angles)), np.dot(links, np.sin(angles)), 0.0])


@pytest.mark.parametrize("q", np.random.default_rng(2).uniform(-2.8, 2.8, size=(10, 3)))
def test_planar_forward_kinematics_is_analytic(q):
    """x = sum l_i cos(theta_1 + .. + theta_i), y likewise, z = 0 (1e-12 m)."""
    p = np.asarray(kinematics(load_robot(ROBOTS / "planar3r.yaml")).position(q)).ravel()
    assert np.abs(p - planar_position(q)).max() <= 1e-12


@pytest.mark.parametrize("active,goal", [([1, 2], [-0.4, 1.2, 0.9]), ([1, 2, 3], [-0.4, 1.2, 0.5])])
def test_planar_straight_line(active, goal):
    """Planar 3R with a reachable straight line: the path is the line (ratio and distance 1e-6),
    with two joints (exact IK) and with all three (redundant, regularised)."""
    result = plan_doc(dict(PLANAR, start=[0.3, 0.6, 0.9], goal=goal, active=active))
    summary = result.summary()
    assert summary["status"] == "solved" and summary["length_ratio"] <= 1 + 1e-6
    _, _, xyz = result.samples()
    a, b = planar_position(np.array([0.3, 0.6, 0.9])), planar_position(np.array(goal))
    assert oracle.distance_to_line(xyz, a, b).max() <= 1e-6


UR5 = dict(name="ur5", robot="robots/ur5.yaml", metric="arc_length", active=[1, 2, 3])


def test_ur5_straight_line():
    """UR5, joints 1-3 planned with the wrist held, as in the paper: the straight line (1e-6)."""
    result = plan_doc(dict(UR5, start=[0, -1.2, 1.5, -1.9, -1.57, 0], goal=[0.6, -1.0, 1.0, -1.9, -1.57, 0]))
    summary = result.summary()
    assert summary["status"] == "solved" and abs(summary["length_ratio"] - 1) <= 1e-6
    _, _, xyz = result.samples()
    p = np.array([summary["start_position_m"], summary["goal_position_m"]])
    assert oracle.distance_to_line(xyz, p[0], p[1]).max() <= 1e-6
    assert result.path(np.array([0.5])).shape == (1, 6)


def test_ur5_limits_respected_when_active(tmp_path):
    """UR5 with joint 2 limited to [-1.3, -0.9] rad: the straight line would leave that range, the
    plan keeps to it on a dense resample (1e-9 rad) and is longer than the line."""
    robot = yaml.safe_load((ROBOTS / "ur5.yaml").read_text())
    robot["joints"][1]["limits"] = [-1.3, -0.9]
    (tmp_path / "ur5_tight.yaml").write_text(yaml.safe_dump(robot))
    doc = dict(UR5, robot="ur5_tight.yaml", start=[0, -1.2, 1.5, -1.9, -1.57, 0],
               goal=[0.6, -1.0, 0.4, -1.9, -1.57, 0])
    result = plan_doc(doc, where=tmp_path / "p.yaml")
    assert result.solved
    q = result.path(np.linspace(0, 1, 2001))
    assert q[:, 1].min() >= -1.3 - 1e-9 and q[:, 1].max() <= -0.9 + 1e-9
    assert result.path_length_m > result.straight_line_m * (1 + 1e-4)


def test_path_csv_has_n_joint_columns(tmp_path):
    """For a 6-joint arm path.csv has s, q1..q6, x, y, z."""
    path = tmp_path / "ur5.yaml"
    doc = dict(UR5, robot=str(ROBOTS / "ur5.yaml"), start=[0, -1.2, 1.5, -1.9, -1.57, 0],
               goal=[0.6, -1.0, 1.0, -1.9, -1.57, 0], compare=[])
    path.write_text(yaml.safe_dump(doc))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    header = (tmp_path / "out" / "path.csv").read_text().splitlines()[0]
    assert header == "s,q1,q2,q3,q4,q5,q6,x,y,z"


BAD_ROBOTS = {
    "non_unit_axis": (("joints", 0, "axis"), [0, 0, 2], "joints[1].axis"),
    "wrong_length": (("joints", 1, "point"), [0, 0], "joints[2].point"),
    "missing_key": (("joints", 2, "limits"), None, "joints[3].limits"),
    "bad_limits": (("joints", 3, "limits"), [1, -1], "joints[4].limits"),
    "not_rigid_home": (("home",), [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.583], [0, 0, 0, 1]], "home"),
    "unknown_key": (("joints", 0, "colour"), "red", "joints[1].colour"),
    "negative_mass": (("joints", 4, "mass"), -1, "joints[5].mass"),
    "inertia_not_symmetric": (("joints", 0, "inertia"), [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "joints[1].inertia"),
    "inertia_not_3x3": (("joints", 0, "inertia"), [[1, 0, 0], [0, 1, 0]], "joints[1].inertia"),
    "inertia_negative": (("joints", 0, "inertia"), [[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "joints[1].inertia"),
    "names_repeated": (("joints", 1, "name"), "joint1", "joints"),
    # finite but beyond any arm: 1e308 overflowed the metric's rank test (exit 1, SVD did not converge)
    "point_far": (("joints", 1, "point"), [0, 0, 1e308], "joints[2].point[3]: got 1e+308: must be <= 100 m"),
    "home_far": (("home",), [[1, 0, 0, 0], [0, 1, 0, -1e308], [0, 0, 1, 0.583], [0, 0, 0, 1]],
                 "home[2][4]: got -1e+308: must be >= -100 m"),
    "axis_huge": (("joints", 0, "axis"), [-1e308, 0, 1], "joints[1].axis[1]: got -1e+308: must be >= -100"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROBOTS))
def test_bad_robot_file(case, tmp_path, capsys):
    """A robot file with an error: exit 2, one line naming the robot file and the key, and no
    numpy warning on the way (they printed lines of their own before the error's)."""
    import warnings

    keys, value, named = BAD_ROBOTS[case]
    robot = yaml.safe_load((ROBOTS / "youbot.yaml").read_text())
    node = robot
    for key in keys[:-1]:
        node = node[key]
    if value is None:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(robot))
    problem = tmp_path / "p.yaml"
    problem.write_text(yaml.safe_dump(paper_document(robot="robot.yaml")))
    with warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        assert main(["check", str(problem)]) == 2
    assert not warned, [str(w.message) for w in warned]
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot.yaml" in err and named in err


@pytest.mark.parametrize("dropped, said", [("center_of_mass", "mass on 5 of 5 joints and center_of_mass on 0 of 5 joints"),
                                            ("mass", "inertia on 5 of 5 joints and mass on 0 of 5 joints")])
def test_a_robot_file_with_half_an_inertia_model_says_what_it_has(dropped, said, tmp_path, capsys):
    """Masses without centres of mass (or inertias without masses) on every joint: one line saying
    how many joints have which (it said "got 'mass without center_of_mass'")."""
    robot = yaml.safe_load((ROBOTS / "youbot.yaml").read_text())
    for joint in robot["joints"]:
        joint.pop(dropped)
        if dropped == "mass":  # an inertia left without them
            joint.pop("center_of_mass")
            joint["inertia"] = [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(robot))
    problem = tmp_path / "p.yaml"
    problem.write_text(yaml.safe_dump(paper_document(robot="robot.yaml")))
    assert main(["check", str(problem)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"geoplan: error: {tmp_path / 'robot.yaml'}: joints: got '{said}': ")


def random_limit_active_problems(count, seed=11):
    """Seeded youBot start/goal pairs whose straight line leaves the joint limits (oracle IK)."""
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        start = rng.uniform(oracle.LOWER * 0.9, oracle.UPPER * 0.9)
        goal = rng.uniform(oracle.LOWER * 0.9, oracle.UPPER * 0.9)
        start[3:], goal[3:] = (np.pi / 2, 0), (np.pi / 2, 0)
        q = oracle.line_ik(start, goal, np.linspace(0, 1, 201))
        if np.isnan(q).any():
            continue
        if np.max(np.maximum(q - oracle.UPPER, oracle.LOWER - q)) > 0.05:
            found.append((start, goal))
    return found


@pytest.mark.parametrize("start,goal", random_limit_active_problems(6))
def test_multistart_keeps_the_shortest(start, goal):
    """Joint-limit-active problems: the result is never longer than any converged start's, never
    violates a limit, and starts_tried / starts_converged count them."""
    result = plan_doc(paper_document(start=start.tolist(), goal=goal.tolist(), compare=[]))
    summary = result.summary()
    converged = [s for s in summary["starts"] if s["success"]]
    assert summary["starts_tried"] == len(summary["starts"]) >= 7  # joint-linear + 2 via per joint
    assert summary["starts_converged"] == len(converged)
    assert all(result.path_length_m <= s["path_length_m"] * (1 + 1e-9) for s in converged)
    assert result.max_limit_violation_rad <= 1e-9


def test_robot_file_inertias_are_used(tmp_path, monkeypatch):
    """youbot.yaml with each joint's inertia given (the uniform cylinder's closed form, radius
    0.03 m along its vertical link: m (3 r^2 + l^2) / 12 across, m r^2 / 2 along) and names has
    the built-in youBot's mass matrix and torques to 1e-12 (its cylinder model, by another
    route), says "inertia tensors"; halving the inertias changes the mass matrix."""
    from geoplan.dynamics import dynamics
    from geoplan.robot import YOUBOT, YOUBOT_LINKS, YOUBOT_MASSES

    monkeypatch.setenv("GEOPLAN_JIT", "0")
    doc = yaml.safe_load((ROOT / "problems" / "robots" / "youbot.yaml").read_text())
    for i, joint in enumerate(doc["joints"]):
        m, r, length = YOUBOT_MASSES[i], 0.03, YOUBOT_LINKS[i]
        across, along = m * (3 * r**2 + length**2) / 12, m * r**2 / 2
        joint.update(inertia=np.diag([across, across, along]).tolist(), name=f"arm_joint_{i + 1}")
    (tmp_path / "youbot.yaml").write_text(yaml.safe_dump(doc))
    robot = load_robot(tmp_path / "youbot.yaml")
    assert robot.dynamics_model == "inertia tensors" and YOUBOT.dynamics_model == "uniform cylinders"
    assert robot.names == tuple(f"arm_joint_{i}" for i in range(1, 6))
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-1, 1, 5) for _ in range(3))
    mine, builtin = dynamics(robot), dynamics(YOUBOT)
    assert np.abs(np.asarray(mine.mass_matrix(q)) - np.asarray(builtin.mass_matrix(q))).max() <= 1e-12
    assert np.abs(np.asarray(mine.inverse_dynamics(q, qd, qdd)) -
                  np.asarray(builtin.inverse_dynamics(q, qd, qdd))).max() <= 1e-12
    for joint in doc["joints"]:
        joint["inertia"] = (np.array(joint["inertia"]) / 2).tolist()
    (tmp_path / "half.yaml").write_text(yaml.safe_dump(doc))
    half = dynamics(load_robot(tmp_path / "half.yaml"))
    assert np.abs(np.asarray(half.mass_matrix(q)) - np.asarray(builtin.mass_matrix(q))).max() > 1e-4


Y = geoplan.YOUBOT


@pytest.mark.parametrize("changes, said", [
    (dict(axes=Y.axes.T), "axes: got shape (3, 5): must be (n, 3), n = 5 joints"),
    (dict(axes=2 * Y.axes), "axes: got lengths [2.0, 2.0, 2.0, 2.0, 2.0]: must be unit vectors"),
    (dict(points=Y.points[:3]), "points: got shape (3, 3): must be (n, 3)"),
    (dict(home=np.eye(3)), "home: got shape (3, 3): must be (4, 4)"),
    (dict(lower=Y.upper), "lower: must be below upper for every joint"),
    (dict(velocity_limits=np.zeros(5)), "velocity_limits: got array([0., 0., 0., 0., 0.]): must be positive finite"),
    (dict(masses=-np.ones(5)), "masses: got array([-1., -1., -1., -1., -1.]): must be finite and >= 0"),
    (dict(inertias=np.zeros((5, 3))), "inertias: got shape (5, 3): must be (n, 3, 3)"),
    (dict(joint_names=("a", "b")), "joint_names: got 2: must be none or one a joint (5)"),
    (dict(points=Y.points + [0, 0, 1e308]), "points: got array([[0.e+000, 0.e+000, 1."),
    (dict(home=Y.home + np.outer([0, 1, 0, 0], [0, 0, 0, 200])),
     "home's translation: got array([ 0. , 200. , 0.583]): every coordinate must be within 100 m of the base"),
])
def test_a_robot_built_in_python_checks_its_arrays(changes, said):
    """Robot(...) from Python (robot files and URDFs have readers of their own) refuses arrays of
    the wrong shape or values with a ValueError naming the robot and the field: a transposed axes
    array used to fail deep inside the kinematics' CasADi graph, a zero velocity limit to time as
    if absent."""
    import dataclasses

    with pytest.raises(ValueError) as error:
        dataclasses.replace(Y, **changes)
    assert str(error.value).startswith(f"Robot 'youbot': {said}"), str(error.value)
