"""URDF arms against Pinocchio (an independent implementation of the same rigid-body algorithms),
shipped URDF problems, the ROS 2 trajectory and MoveIt limits, and bad URDF input."""

import json
import site
from pathlib import Path

import numpy as np
import pytest
import yaml

import geoplan
from conftest import ROOT
from geoplan.cli import main

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin, in the [test] extra) is the oracle")

# example-robot-data's URDFs, inside its wheel (its Python module may not import)
ROBOTS = next((Path(p) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
               for p in site.getsitepackages() + [site.getusersitepackages()]
               if (Path(p) / "cmeel.prefix" / "share" / "example-robot-data").is_dir()), Path("missing"))
# Every serial arm example-robot-data ships, with its tool link (the grippers' joints, off the
# chain, are locked at 0 and lumped into the last body, as geoplan.urdf does).
ARMS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    "z1": ("z1_description/urdf/z1.urdf", "gripperStator"),
    "so100": ("so_arm_description/urdf/so100.urdf", "gripper"),
    "so101": ("so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef"),
}


class PinocchioArm:
    """Pinocchio's model of a URDF (or a hand-built model), evaluated at geoplan's joints: a
    continuous joint as (cos, sin), every joint outside geoplan's chain at 0 and at rest."""

    def __init__(self, model, joint_names, tip):
        self.model, self.data = model, model.createData()
        ids = [model.getJointId(name) for name in joint_names]
        self.joints = [model.joints[i] for i in ids]
        self.iv = [j.idx_v for j in self.joints]
        self.frame = model.getFrameId(tip, pin.BODY)

    def configuration(self, q):
        full = pin.neutral(self.model)
        for joint, angle in zip(self.joints, q):
            full[joint.idx_q: joint.idx_q + joint.nq] = (np.cos(angle), np.sin(angle)) if joint.nq == 2 else angle
        return full

    def rates(self, values):
        full = np.zeros(self.model.nv)
        full[self.iv] = values
        return full

    def tip(self, q):
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        pose = self.data.oMf[self.frame]
        return pose.translation.copy(), pose.rotation.copy()

    def jacobian(self, q):
        return pin.computeFrameJacobian(self.model, self.data, self.configuration(q), self.frame,
                                        pin.LOCAL_WORLD_ALIGNED)[:, self.iv]

    def mass_matrix(self, q):
        m = pin.crba(self.model, self.data, self.configuration(q))
        return (np.triu(m) + np.triu(m, 1).T)[np.ix_(self.iv, self.iv)]

    def torques(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, self.configuration(q), self.rates(qd), self.rates(qdd))[self.iv]


def tool_jacobian(robot):
    """q -> (6, n) geoplan's tool Jacobian: the tool origin's velocity, then the angular velocity
    in base axes (vee(dR/dq_j R^T)), by CasADi AD of geoplan's tool pose."""
    import casadi as ca

    from geoplan.kinematics import tool_pose

    q = ca.SX.sym("q", robot.dof)
    g = tool_pose(robot, q)
    rot = g[:3, :3]
    columns = []
    for j in range(robot.dof):
        w = ca.mtimes(ca.jacobian(ca.vec(rot), q[j]).reshape((3, 3)), rot.T)
        columns.append(ca.vertcat(w[2, 1], w[0, 2], w[1, 0]))
    return ca.Function("tool_jacobian", [q], [ca.vertcat(ca.jacobian(g[:3, 3], q), ca.horzcat(*columns))])


def compare_with_pinocchio(robot, arm, samples=100, seed=0):
    """Largest differences (tip position [m], tip rotation, Jacobian, mass matrix, torques [N m])
    between geoplan and Pinocchio at ``samples`` random configurations, rates and accelerations."""
    from geoplan.dynamics import dynamics
    from geoplan.kinematics import kinematics

    kin, dyn, jacobian = kinematics(robot), dynamics(robot), tool_jacobian(robot)
    rng = np.random.default_rng(seed)
    worst = np.zeros(5)
    for _ in range(samples):
        q = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi))
        qd, qdd = rng.normal(size=robot.dof), rng.normal(size=robot.dof)
        pose = np.asarray(kin.pose(q))
        position, rotation = arm.tip(q)
        worst = np.maximum(worst, [
            np.abs(pose[:3, 3] - position).max(), np.abs(pose[:3, :3] - rotation).max(),
            np.abs(np.asarray(jacobian(q)) - arm.jacobian(q)).max(),
            np.abs(np.asarray(dyn.mass_matrix(q)) - arm.mass_matrix(q)).max(),
            np.abs(np.asarray(dyn.inverse_dynamics(q, qd, qdd)).ravel() - arm.torques(q, qd, qdd)).max()])
    return worst


@pytest.fixture
def interpreted(monkeypatch):
    """Evaluate geoplan's functions interpreted: these tests compare numbers, and compiling each
    arm's would cost the suite a minute on an empty cache."""
    monkeypatch.setenv("GEOPLAN_JIT", "0")


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_urdf_arm_matches_pinocchio(arm, interpreted):
    """For every serial arm of example-robot-data, at 100 random configurations: tip position and
    rotation within 1e-12, the 6 x n tool Jacobian within 1e-10, the mass matrix within 1e-10
    [kg m^2] and the inverse dynamics with gravity within 1e-9 N m of Pinocchio's (measured:
    2e-15, 2e-15, 2e-15, 5e-15 and 7e-14 at worst); the joints and their limits are the URDF's."""
    file, tip = ARMS[arm]
    robot = geoplan.load_urdf(ROBOTS / file, tip=tip)
    model = pin.buildModelFromUrdf(str(ROBOTS / file))
    assert robot.dynamics_model == "inertia tensors"
    errors = compare_with_pinocchio(robot, PinocchioArm(model, robot.names, tip))
    assert np.all(errors <= [1e-12, 1e-12, 1e-10, 1e-10, 1e-9]), errors
    for i, name in enumerate(robot.names):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:  # Pinocchio keeps no limits for continuous joints (geoplan: +-2 pi)
            assert robot.lower[i] == model.lowerPositionLimit[joint.idx_q]
            assert robot.upper[i] == model.upperPositionLimit[joint.idx_q]
        assert robot.torque_limits[i] == model.effortLimit[joint.idx_v]
        assert robot.velocity_limits[i] == model.velocityLimit[joint.idx_v]


def test_kinetic_energy_metric_is_pinocchios_mass_matrix(interpreted):
    """The kinetic-energy metric of the UR5 from its URDF, on joints 1-3, is Pinocchio's joint
    inertia matrix there (1e-10 kg m^2) at 20 random configurations: the same model as the torques."""
    import casadi as ca

    from geoplan.metrics import KineticEnergy

    file, tip = ARMS["ur5"]
    robot = geoplan.load_urdf(ROBOTS / file, tip=tip)
    arm = PinocchioArm(pin.buildModelFromUrdf(str(ROBOTS / file)), robot.names, tip)
    q = ca.SX.sym("q", robot.dof)
    metric = ca.Function("G", [q], [KineticEnergy().inner_product_matrix(robot, q, (0, 1, 2))])
    for q0 in np.random.default_rng(4).uniform(-np.pi, np.pi, (20, robot.dof)):
        assert np.abs(np.asarray(metric(q0)) - arm.mass_matrix(q0)[:3, :3]).max() <= 1e-10


def test_youbot_dynamics_match_pinocchio(interpreted):
    """geoplan's youBot (Table I's masses and centres of mass, each body a uniform cylinder of
    radius 0.03 m along its link) built in Pinocchio by hand: revolute joints at the PoE points,
    inertias from the cylinder's closed form. Tip, Jacobian, mass matrix and torques agree as for
    the URDF arms."""
    from geoplan.robot import YOUBOT, YOUBOT_COM, YOUBOT_LINKS, YOUBOT_MASSES

    model = pin.Model()
    parent, previous = 0, np.zeros(3)
    heights = np.cumsum((0.0,) + YOUBOT_LINKS)
    for i in range(5):
        placement = pin.SE3(np.eye(3), YOUBOT.points[i] - previous)
        parent = model.addJoint(parent, pin.JointModelRevoluteUnaligned(YOUBOT.axes[i]), placement, f"j{i + 1}")
        m, r, length = YOUBOT_MASSES[i], 0.03, YOUBOT_LINKS[i]
        across, along = m * (3 * r**2 + length**2) / 12, m * r**2 / 2
        com = np.array([0.0, 0.0, heights[i] + YOUBOT_COM[i]]) - YOUBOT.points[i]
        model.appendBodyToJoint(parent, pin.Inertia(m, com, np.diag([across, across, along])), pin.SE3.Identity())
        previous = YOUBOT.points[i]
    tool = pin.SE3(np.eye(3), YOUBOT.home[:3, 3] - previous)
    model.addFrame(pin.Frame("tool", parent, tool, pin.FrameType.BODY))
    errors = compare_with_pinocchio(YOUBOT, PinocchioArm(model, [f"j{i + 1}" for i in range(5)], "tool"))
    assert np.all(errors <= [1e-12, 1e-12, 1e-10, 1e-10, 1e-9]), errors


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("panda")
    assert main(["run", str(ROOT / "problems" / "panda.yaml"), "--out", str(out)]) == 0
    return out


def read_csv(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_panda_path_is_the_urdf_tip_on_the_straight_line(panda_run):
    """panda.yaml (7 joints, arc length of rank 3) solves; path.csv's x, y, z are the URDF tip's
    position by Pinocchio to 1e-9 m at every row, and on the straight line to 1e-7 m."""
    summary = yaml.safe_load((panda_run / "summary.json").read_text())
    assert summary["status"] == "solved" and summary["length_ratio"] - 1 <= 1e-9
    assert summary["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert summary["dynamics_model"] == "inertia tensors"
    rows = read_csv(panda_run / "path.csv")
    model = pin.buildModelFromUrdf(str(ROOT / "problems" / "robots" / "panda.urdf"))
    arm = PinocchioArm(model, summary["joint_names"], "panda_hand_tcp")
    tips = np.array([arm.tip(row[1:8])[0] for row in rows])
    assert np.abs(tips - rows[:, 8:11]).max() <= 1e-9
    a, b = tips[0], tips[-1]
    t = np.clip((tips - a) @ (b - a) / np.dot(b - a, b - a), 0, 1)
    assert np.linalg.norm(a + t[:, None] * (b - a) - tips, axis=1).max() <= 1e-7


def test_panda_plan_is_unique():
    """The regularised problem has one minimiser: solved from the straight line's IK and from the
    joint-space line alone, each continued to eps 1e-6, the two land on the same joint path (to
    1e-6 rad), the plan's, although 7 joints for 3 coordinates leave infinitely many shortest
    paths."""
    from geoplan.avoidance import solve_clear
    from geoplan.collocation import build_nlp
    from geoplan.planner import _polish, initial_guesses

    doc = yaml.safe_load((ROOT / "problems" / "panda.yaml").read_text())
    doc["robot"]["urdf"] = str(ROOT / "problems" / "robots" / "panda.urdf")
    doc.update(compare=[], multistart=False)
    doc.pop("timing")
    problem = geoplan.problem_from_dict(doc)
    nlp = build_nlp(problem.robot, problem.metric, problem.active, problem.intervals, problem.degree)
    guesses = initial_guesses(problem, nlp)
    s = np.linspace(0, 1, 201)
    ends = []
    for name in ("straight_line_ik", "joint_linear"):
        solution = solve_clear(nlp, problem, guesses[name], problem.regularization, None)[0]
        assert solution.success
        ends.append(_polish(nlp, problem, solution.path, None)[0](s))
    assert np.abs(ends[0] - ends[1]).max() <= 1e-6
    assert np.abs(geoplan.plan_path(problem).path(s) - ends[0]).max() <= 1e-6


def test_torque_limited_trajectory_keeps_pinocchios_torques(tmp_path):
    """The UR5 from its URDF, retimed under torque limits low enough to bind (the URDF's scaled
    to 40 %): every joint torque recomputed by Pinocchio's inverse dynamics from trajectory.csv's
    rows is within 1 % of its limit, and one of them reaches 99 % of it."""
    doc = yaml.safe_load((ROOT / "problems" / "ur5_urdf.yaml").read_text())
    doc["robot"]["urdf"] = str(ROOT / "problems" / "robots" / "ur5.urdf")
    doc["robot"]["acceleration_limit"] = 100  # [rad/s^2]: the torques bind first
    limits = 0.4 * np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    doc.update(compare=[], timing={"torque": True, "torque_limits": limits.tolist()})
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(doc))
    assert main(["run", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "out")]) == 0
    rows = read_csv(tmp_path / "out" / "trajectory.csv")
    model = pin.buildModelFromUrdf(str(ROOT / "problems" / "robots" / "ur5.urdf"))
    robot = geoplan.load_problem(tmp_path / "p.yaml").robot
    arm = PinocchioArm(model, robot.names, "tool0")
    torques = np.array([arm.torques(r[1:7], r[7:13], r[13:19]) for r in rows])
    ratio = np.abs(torques) / limits
    assert ratio.max() <= 1.01 and ratio.max() >= 0.99, ratio.max()


def test_trajectory_yaml_is_the_csv_as_a_joint_trajectory(tmp_path):
    """trajectory.yaml is a trajectory_msgs/JointTrajectory: joint_names from the URDF, one point
    per trajectory.csv row with its positions, velocities and accelerations (to 1e-15 relative,
    both printed to 15 digits; a rounded -0.0 as 0.0) and time_from_start {sec, nanosec} equal to t
    to 1 ns, increasing."""
    out = tmp_path / "out"
    assert main(["run", str(ROOT / "problems" / "ur5_urdf.yaml"), "--out", str(out)]) == 0
    text = (out / "trajectory.yaml").read_text()
    message = yaml.safe_load(text)
    rows = read_csv(out / "trajectory.csv")
    assert "-0.0," not in text and "-0.0]" not in text  # at rest: 0.0 (its first and last velocities)
    fields = [f for line in (out / "trajectory.csv").read_text().splitlines() for f in line.split(",")]
    assert "0" in fields and "-0" not in fields
    assert set(message) == {"header", "joint_names", "points"}
    assert message["joint_names"] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                      "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    assert len(message["points"]) == len(rows)
    times = []
    for point, row in zip(message["points"], rows):
        assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        for key, columns in (("positions", slice(1, 7)), ("velocities", slice(7, 13)),
                             ("accelerations", slice(13, 19))):
            assert all(isinstance(v, float) for v in point[key])
            assert np.allclose(point[key], row[columns], rtol=1e-15, atol=0)
        stamp = point["time_from_start"]
        assert isinstance(stamp["sec"], int) and 0 <= stamp["nanosec"] < 10**9
        times.append(stamp["sec"] + stamp["nanosec"] * 1e-9)
        assert abs(times[-1] - row[0]) <= 1e-9
    assert np.all(np.diff(times) > 0)


def test_moveit_joint_limits_file(tmp_path):
    """timing.limits_file reads MoveIt's joint_limits.yaml by joint name: its velocity and
    acceleration limits where has_*_limits is true, the robot's elsewhere; joints of other
    robots' parts (a gripper) are ignored, and the scaling factors are not applied."""
    (tmp_path / "joint_limits.yaml").write_text(
        "default_velocity_scaling_factor: 0.1\njoint_limits:\n"
        "  shoulder_pan_joint: {has_velocity_limits: true, max_velocity: 1.0, has_acceleration_limits: true, max_acceleration: 2.0}\n"
        "  elbow_joint: {has_velocity_limits: false, max_velocity: 0.1, has_acceleration_limits: true, max_acceleration: 1.5}\n"
        "  gripper_joint: {has_velocity_limits: true, max_velocity: 1.0}\n")
    doc = yaml.safe_load((ROOT / "problems" / "ur5_urdf.yaml").read_text())
    doc["robot"]["urdf"] = str(ROOT / "problems" / "robots" / "ur5.urdf")
    doc["timing"] = {"limits_file": "joint_limits.yaml"}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(doc))
    limits = geoplan.load_problem(tmp_path / "p.yaml").timing.limits
    assert limits.velocity.tolist() == [1.0, 3.15, 3.15, 3.2, 3.2, 3.2]
    assert limits.acceleration.tolist() == [2.0, 3.0, 1.5, 3.0, 3.0, 3.0]


def test_ur5_from_urdf_plans_as_the_robot_file(interpreted):
    """ur5_urdf.yaml and ur5.yaml (same frames and zero configuration; the URDF's lengths, which
    Lynch & Park round to the millimetre) give the same plan: both the straight line, their tool
    positions at every s within 0.8 mm (the models' own difference at the ends), joint paths
    within 5 mrad."""
    from geoplan.kinematics import kinematics

    problems = [geoplan.load_problem(ROOT / "problems" / f"{name}.yaml") for name in ("ur5", "ur5_urdf")]
    plans = [geoplan.plan_path(problem) for problem in problems]
    s = np.linspace(0, 1, 101)
    tips = [kinematics(problem.robot).position_many(p_.path(s)) for problem, p_ in zip(problems, plans)]
    assert all(p_.path_length_m / p_.straight_line_m - 1 <= 1e-9 for p_ in plans)
    assert np.abs(tips[0] - tips[1]).max() <= 8e-4
    assert np.abs(plans[0].path(s) - plans[1].path(s)).max() <= 5e-3


LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
JOINT = '<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{4}</joint>'
LIMIT = '<limit lower="-1" upper="1" velocity="1" effort="1"/>'


def urdf(*joints, extra=""):
    """A URDF of links a, b, c, ... joined by ``joints`` (type, parent, child, limit element)."""
    names = sorted({link for _, parent, child, _ in joints for link in (parent, child)})
    body = "".join(LINK.format(n) for n in names) + "".join(
        JOINT.format(f"j_{child}", kind, parent, child, limit) for kind, parent, child, limit in joints)
    return f'<?xml version="1.0"?><robot name="toy">{body}{extra}</robot>'


GOOD = (("revolute", "a", "b", LIMIT), ("revolute", "b", "c", LIMIT))
BAD_URDF = {
    "malformed_xml": (urdf(*GOOD)[:-20], None, "not well-formed XML"),
    "missing_tip": (urdf(*GOOD), {"tip": "nowhere"}, "no link 'nowhere'"),
    "tip_not_below_base": (urdf(*GOOD, ("revolute", "a", "d", LIMIT)), {"tip": "d", "base": "b"}, "not below the base"),
    "two_leaves": (urdf(*GOOD, ("revolute", "a", "d", LIMIT)), None, "2 leaves"),
    "prismatic": (urdf(("revolute", "a", "b", LIMIT), ("prismatic", "b", "c", LIMIT)), None, "prismatic"),
    "floating": (urdf(("floating", "a", "b", ""), ("revolute", "b", "c", LIMIT)), None, "floating"),
    "planar": (urdf(("planar", "a", "b", ""), ("revolute", "b", "c", LIMIT)), None, "planar"),
    "mimic": (urdf(("revolute", "a", "b", LIMIT),
                   ("revolute", "b", "c", LIMIT + '<mimic joint="j_b"/>')), None, "mimic"),
    "revolute_without_limits": (urdf(("revolute", "a", "b", LIMIT), ("revolute", "b", "c", "")), None, "no <limit"),
    "missing_file": (None, None, "no such URDF file"),
    "negative_mass": (urdf(*GOOD).replace('<link name="b"><inertial><mass value="1"/>',
                                          '<link name="b"><inertial><mass value="-1"/>'), None,
                      "link 'b': its inertial (mass -1.0) must have a mass >= 0"),
    "nan_origin": (urdf(*GOOD).replace('<origin xyz="0 0 0.1"/>', '<origin xyz="0 nan 0.1"/>', 1), None,
                   "joint 'j_b' has a frame that is not finite"),
    "empty_axis": (urdf(*GOOD).replace('<axis xyz="0 0 1"/>', '<axis xyz=""/>', 1), None,
                   "joint 'j_b' has an axis of 0 numbers: must be 3 (xyz)"),
    "inf_inertial_origin": (urdf(*GOOD).replace('<link name="b"><inertial>', '<link name="b"><inertial><origin xyz="inf"/>'),
                            None, "link 'b': its inertial (mass 1.0) must have a mass >= 0 and finite origin"),
    "far_origin": (urdf(*GOOD).replace('<origin xyz="0 0 0.1"/>', '<origin xyz="0 0 1e308"/>', 1), None,
                   "every coordinate must be within 100 m of the base"),
    "limits_reversed": (urdf(("revolute", "a", "b", LIMIT),
                             ("revolute", "b", "c", LIMIT.replace('lower="-1" upper="1"', 'lower="1" upper="-1"'))),
                        None, "lower 1.0 >= upper -1.0"),
}


@pytest.mark.parametrize("case", sorted(BAD_URDF))
def test_bad_urdf(case, tmp_path, capsys, monkeypatch):
    """Exit 2, one stderr line naming the problem file, the URDF and what is wrong, no numpy
    warning on the way; nothing written."""
    import warnings

    text, tip, what = BAD_URDF[case]  # tip: the robot mapping's tip and base
    monkeypatch.chdir(tmp_path)
    if text is not None:
        (tmp_path / "arm.urdf").write_text(text)
    robot = {"urdf": "arm.urdf", **(tip or {})}
    problem = {"name": case, "robot": robot, "metric": "arc_length", "start": [0, 0], "goal": [0.5, 0.5],
               "active": [1, 2]}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(problem))
    with warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        code = main(["run", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "out")])
    assert not warned, [str(w.message) for w in warned]
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert "p.yaml" in lines[0] and "arm.urdf" in lines[0] and what in lines[0], lines[0]
    assert "Traceback" not in lines[0] and not (tmp_path / "out").exists()


def test_a_plain_urdf_file_with_a_single_leaf_is_a_robot(tmp_path):
    """``robot: FILE.urdf`` takes the root as the base and the single leaf as the tip; a good toy
    arm plans (two joints of parallel axes: the tool circles; the plan is solved)."""
    (tmp_path / "arm.urdf").write_text(urdf(*GOOD))
    problem = {"name": "toy", "robot": "arm.urdf", "metric": "joint_space", "start": [0, 0],
               "goal": [0.5, 0.5], "active": [1, 2], "compare": []}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(problem))
    loaded = geoplan.load_problem(tmp_path / "p.yaml")
    assert loaded.robot.names == ("j_b", "j_c") and loaded.robot.notes["urdf"] == {"base": "a", "tip": "c"}


def test_robot_file_naming_a_urdf_overrides_it(tmp_path):
    """A robot file (YAML) may say urdf, tip and base and override the name, collision radius,
    acceleration limits and a joint's limits by name; an unknown joint name is refused naming
    the robot file and the key."""
    (tmp_path / "arm.yaml").write_text(yaml.safe_dump({
        "urdf": str(ROOT / "problems" / "robots" / "ur5.urdf"), "tip": "tool0", "name": "my_ur5",
        "collision_radius": 0.06, "acceleration_limit": 4,
        "joints": {"elbow_joint": {"limits": [-2.5, 2.5], "velocity_limit": 1.5}}}))
    robot = geoplan.load_robot(tmp_path / "arm.yaml")
    assert robot.name == "my_ur5" and robot.collision_radius == 0.06 and robot.dof == 6
    assert robot.acceleration_limits.tolist() == [4.0] * 6
    assert (robot.lower[2], robot.upper[2], robot.velocity_limits[2]) == (-2.5, 2.5, 1.5)
    assert robot.lower[0] == -6.28318530718 and robot.notes["file"] == str(tmp_path / "arm.yaml")
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump({
        "urdf": str(ROOT / "problems" / "robots" / "ur5.urdf"), "tip": "tool0",
        "joints": {"elbow": {"limits": [-1, 1]}}}))
    with pytest.raises(geoplan.ProblemError, match=r"bad\.yaml: joints\.elbow: unknown key.*elbow_joint"):
        geoplan.load_robot(tmp_path / "bad.yaml")


@pytest.mark.parametrize("effort", ["inf", "0"])
def test_an_effort_that_is_no_limit_leaves_the_torque_limits_to_the_problem(effort, tmp_path):
    """A URDF effort of inf (or 0, "not given" in many URDFs) on one joint: the robot has no torque
    limits, so a problem retiming with torques must give them (its reader says so), instead of a
    Limits of inf that TOPP-RA cannot use."""
    (tmp_path / "arm.urdf").write_text(urdf(("revolute", "a", "b", LIMIT),
                                            ("revolute", "b", "c", LIMIT.replace('effort="1"', f'effort="{effort}"'))))
    robot = geoplan.load_urdf(tmp_path / "arm.urdf")
    assert robot.torque_limits is None and robot.velocity_limits.tolist() == [1.0, 1.0]
    problem = {"name": "toy", "robot": "arm.urdf", "metric": "joint_space", "start": [0, 0], "goal": [0.5, 0.5],
               "active": [1, 2], "timing": {"acceleration": [1, 1], "torque": True}}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(problem))
    with pytest.raises(geoplan.ProblemError, match="timing.torque_limits: missing: robot 'toy' has no such limits"):
        geoplan.load_problem(tmp_path / "p.yaml")


def test_the_report_draws_the_capsules_a_problem_file_gave_a_urdf(tmp_path):
    """A problem file's URDF mapping may override the capsule radius (collision_radius); the
    report rebuilds the arm from the URDF and the chain summary.json names, so it takes the
    radius from summary.json too: the 3-D view draws and labels capsules of 0.07 m, not the
    URDF robot's default 0.04 m."""
    doc = yaml.safe_load((ROOT / "problems" / "ur5_urdf.yaml").read_text())
    doc["robot"] = dict(doc["robot"], urdf=str(ROOT / "problems" / "robots" / "ur5.urdf"), collision_radius=0.07)
    doc.update(compare=[], timing=None)
    doc = {key: value for key, value in doc.items() if value is not None}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "p.yaml"), "--out", str(out), "--report"]) == 0
    assert json.loads((out / "summary.json").read_text())["collision_radius_m"] == 0.07
    page = (out / "view.html").read_text()
    assert "arm (capsules of radius 0.07 m)" in page and "capsules of radius 0.04 m" not in page
