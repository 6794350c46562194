"""Problems: the validated :class:`Problem` dataclass, and reading it from YAML problem files.

Every key is checked before anything is solved: type, shape, range and consistency. An error is a
:class:`~geoplan.errors.ProblemError` whose one-line message names the file, the key path (such as
``start[2]`` or ``collocation.intervals``), the value and what is allowed. The keys are documented
in ``problems/README.md``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

from .documents import Reader, read_yaml
from .errors import ProblemError, in_one_line, instance_of, is_number
from .collision import Obstacles
from .compare import DEFAULT_METHODS, METHODS as COMPARE
from .metrics import METRICS, Pose, structural_rank
from .path import read_only
from .robot import BUILTIN_ROBOTS, MAX_LENGTH, Robot

MAX_INTERVALS = 5000
MAX_OBSTACLES = 20
MAX_SAMPLES = 100_000
DEGREES = (3, 8)             # allowed polynomial degrees of the collocation
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
PATH_TOLERANCE = 1e-4        # [rad] default timing.path_tolerance
MAX_SAMPLE_PERIOD = 10.0     # [s] largest timing.sample_period
MAX_PATH_TOLERANCE = 0.1     # [rad] largest timing.path_tolerance


@dataclass(frozen=True)
class Limits:
    """Joint limits for retiming, one per joint: velocity [rad/s], acceleration [rad/s^2],
    torque [N m] or None; each a positive finite number (else a ValueError naming it)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    torque: np.ndarray | None = None

    def __post_init__(self):
        size = None
        for name, unit in (("velocity", "rad/s"), ("acceleration", "rad/s^2"), ("torque", "N m")):
            value = getattr(self, name)
            if value is None and name == "torque":
                continue
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError):
                array = np.array([np.nan])
            count = "one per joint" if size is None else f"{size}, as many as the velocity limits"
            if (array.ndim != 1 or array.size == 0 or array.size != (size or array.size)
                    or not np.all(np.isfinite(array) & (array > 0))):
                raise ValueError(f"Limits: {name}: got {in_one_line(value)}: must be positive "
                                 f"finite numbers [{unit}], {count}")
            size = array.size
            array.flags.writeable = False
            object.__setattr__(self, name, array)


@dataclass(frozen=True)
class TimingSettings:
    """The ``timing`` section of a problem: limits, whether torques count, the output period."""

    limits: Limits
    torque: bool = False          # also limit joint torques by the robot's dynamics
    sample_period: float = 0.01   # [s] between rows of trajectory.csv
    path_tolerance: float = PATH_TOLERANCE  # [rad] how far the trajectory may stray from the path
    limits_sha256: str | None = field(default=None, compare=False)  # of its limits_file's bytes (resume)

    def __post_init__(self):
        """A ValueError naming the field where a value is not allowed (the ranges of the
        problem file's timing keys)."""
        if not isinstance(self.limits, Limits):
            raise ValueError(f"TimingSettings: limits: got {in_one_line(self.limits)}: must be a geoplan Limits")
        if not isinstance(self.torque, (bool, np.bool_)):
            raise ValueError(f"TimingSettings: torque: got {in_one_line(self.torque)}: must be True or False")
        if self.torque and self.limits.torque is None:
            raise ValueError("TimingSettings: torque: got True: the limits need torque limits")
        object.__setattr__(self, "torque", bool(self.torque))
        for name, high, unit in (("sample_period", MAX_SAMPLE_PERIOD, "s"),
                                 ("path_tolerance", MAX_PATH_TOLERANCE, "rad")):
            value = getattr(self, name)
            if not (is_number(value) and 0 < value <= high):
                raise ValueError(f"TimingSettings: {name}: got {in_one_line(value)}: must be > 0 and <= {high:g} {unit}")
            object.__setattr__(self, name, float(value))


@dataclass(frozen=True)
class Problem:
    """A validated planning problem: what the file said, with its defaults filled in. Angles
    [rad], joints 0-based inside (1-based in files). The planner changes nothing in it: what it
    decides (the configurations of Cartesian ends, the final regularisation) is in its result."""

    name: str
    robot: Robot
    metric: object
    start: np.ndarray                 # (n,) full start configuration [rad]
    goal: np.ndarray                  # (n,) full goal configuration [rad]
    active: tuple[int, ...]           # joints the metric plans, 0-based
    description: str = ""
    intervals: int = 50               # collocation intervals N
    degree: int = 5                   # polynomial degree d of each interval
    refine: bool = True               # refine the mesh until the error estimate meets tolerance
    tolerance: float = 1e-9           # estimated relative error of the length at which refining stops
    max_intervals: int = 2000         # refining stops at this many intervals
    passages: bool = False            # try a turn in place where the path passes the singular axis (passages.py)
    regularization: float = 1e-10     # joint-space term eps |q'|^2 added to the metric
    samples: int = 201                # rows of path.csv
    compare: tuple[str, ...] = ("shooting", "joint_linear")  # methods compared with collocation (compare.METHODS)
    timing: TimingSettings | None = None  # retime with TOPP-RA when given
    multistart: bool = True           # also try the via-point guesses (see geoplan.guesses)
    obstacles: Obstacles | None = None  # spheres and floor every link sphere must clear
    source: str | None = field(default=None, compare=False)  # the problem file, if any
    source_sha256: str | None = field(default=None, compare=False)  # of its bytes (resume)
    # (key, path) of the other files it names: a robot file, a URDF, a limits file
    files_read: tuple[tuple[str, str], ...] = field(default=(), compare=False)
    start_position: np.ndarray | None = None  # (3,) Cartesian start [m]: start is then a guess
    goal_position: np.ndarray | None = None   # (3,) Cartesian goal [m]: goal is then a guess

    def __post_init__(self):
        """Checks every field as a problem file's reader does, for a Problem made or changed in
        Python (``dataclasses.replace(problem, start=...)``): a ProblemError naming the problem,
        the field, the value and what is allowed. Lists become read-only float arrays or tuples,
        a metric's name its metric object."""
        fail = partial(_refuse, self.name)
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            _refuse(None, "name", self.name, "must be 1-100 letters, digits, '_', '.' or '-'")
        robot = self.robot
        if not isinstance(robot, Robot):
            fail("robot", robot, "must be a geoplan Robot")
        metric = METRICS.get(self.metric, self.metric) if isinstance(self.metric, str) else self.metric
        if not hasattr(metric, "inner_product_matrix"):
            fail("metric", self.metric, f"must be one of {', '.join(METRICS)}, or a metric object")
        if getattr(metric, "name", None) == "kinetic_energy" and robot.masses is None:
            fail("metric", "kinetic_energy", f"robot '{robot.name}' has no masses")
        object.__setattr__(self, "metric", metric)
        n = robot.dof
        for key in ("start", "goal"):
            q = _read_only(getattr(self, key), n)
            if q is None:
                fail(key, getattr(self, key), f"must be {n} finite numbers [rad]")
            if outside := _outside_limits(robot, q, key):
                fail(*outside)
            object.__setattr__(self, key, q)
        for key in ("start_position", "goal_position"):
            value = getattr(self, key)
            if value is not None:
                position = _read_only(value, 3)
                if position is None:
                    fail(key, value, "must be None or 3 finite numbers [m]")
                object.__setattr__(self, key, position)
        active = tuple(self.active) if isinstance(self.active, (tuple, list)) else None
        if (not active or not all(_whole(j) and 0 <= j < n for j in active)
                or len(set(active)) != len(active)):
            fail("active", self.active, f"must be distinct joint indices 0..{n - 1} (0-based), one at least")
        object.__setattr__(self, "active", tuple(int(j) for j in active))
        if not isinstance(self.description, str):
            fail("description", self.description, "must be text")
        for key, low, high in (("intervals", 1, MAX_INTERVALS), ("degree", *DEGREES),
                               ("max_intervals", self.intervals, MAX_INTERVALS), ("samples", 2, MAX_SAMPLES)):
            value = getattr(self, key)
            if not (_whole(value) and low <= value <= high):
                fail(key, value, f"must be a whole number from {low} to {high}")
            object.__setattr__(self, key, int(value))
        for key in ("refine", "passages", "multistart"):
            if not isinstance(getattr(self, key), (bool, np.bool_)):
                fail(key, getattr(self, key), "must be True or False")
            object.__setattr__(self, key, bool(getattr(self, key)))
        for key, positive in (("tolerance", True), ("regularization", False)):
            value = getattr(self, key)
            if not (is_number(value) and np.isfinite(value) and (value > 0 if positive else value >= 0)):
                fail(key, value, f"must be a finite number {'> 0' if positive else '>= 0'}")
            object.__setattr__(self, key, float(value))
        compare = tuple(self.compare) if isinstance(self.compare, (tuple, list)) else None
        if compare is None or any(name not in COMPARE for name in compare) or len(set(compare)) != len(compare):
            fail("compare", self.compare, f"must be distinct names from: {', '.join(COMPARE)}")
        object.__setattr__(self, "compare", compare)
        timing = self.timing
        if timing is not None and not isinstance(timing, TimingSettings):
            fail("timing", timing, "must be None or a geoplan TimingSettings")
        if timing is not None and timing.limits.velocity.size != n:
            fail("timing", timing.limits.velocity, f"its limits must be one per joint ({n})")
        if timing is not None and timing.torque and robot.masses is None:
            fail("timing", "torque", f"robot '{robot.name}' has no masses")
        if self.obstacles is not None and not isinstance(self.obstacles, Obstacles):
            fail("obstacles", self.obstacles, "must be None or a geoplan Obstacles")

    @property
    def input_sha256(self) -> dict:
        """The sha256 of each file it was read from, as summary.json records them and --resume
        compares them: the problem file's bytes; the robot file's text with the URDF it names, or
        the URDF's (None: built in); the timing section's MoveIt limits file (None: none).
        The problem file's is None for a copy changed in Python (dataclasses.replace keeps
        source_sha256, not the file's content): its results are not the file's to resume."""
        as_read = self.__dict__.get("_as_read", False)  # set by load_problem; a replace() drops it
        return {"problem_sha256": self.source_sha256 if as_read else None,
                "robot_sha256": self.robot.notes.get("sha256"),
                "limits_sha256": None if self.timing is None else self.timing.limits_sha256}

    @property
    def free_ends(self) -> tuple[bool, bool]:
        """Whether the start and the goal configurations are chosen by the planner."""
        return self.start_position is not None, self.goal_position is not None


def _refuse(problem: str | None, key: str, value, what: str):
    """Raise the ProblemError of a Problem's field (see Problem.__post_init__)."""
    owner = "Problem" if problem is None else f"Problem {problem!r}"
    raise ProblemError(f"{owner}: {key}: got {in_one_line(value)}: {what}")


def _outside_limits(robot: Robot, q: np.ndarray, key: str) -> tuple | None:
    """(key of q's first joint outside its limits, its value, what is wrong), or None."""
    outside = np.flatnonzero((q < robot.lower) | (q > robot.upper))
    if not outside.size:
        return None
    j = int(outside[0])
    return f"{key}[{j + 1}]", float(q[j]), f"outside joint {j + 1}'s limits [{robot.lower[j]:g}, {robot.upper[j]:g}] rad"


def _read_only(value, size: int) -> np.ndarray | None:
    """``value`` as a read-only copy of ``size`` finite floats, or None."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        return None
    return read_only(array)


def _whole(value) -> bool:
    """Whether ``value`` is a whole number (an int or numpy integer; a bool is not)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


REGULARIZATION = 1e-10           # default eps where G has full rank on the active joints
REGULARIZATION_REDUNDANT = 1e-4  # default eps where it cannot (more active joints than its rank)


def default_regularization(robot: Robot, metric, active: tuple[int, ...]) -> float:
    """1e-10, or 1e-4 when G is singular everywhere on the active joints (rank below their number)."""
    rank = structural_rank(robot, metric, active)
    return REGULARIZATION_REDUNDANT if rank < len(active) else REGULARIZATION


def checked_problem(name: str, value) -> Problem:
    """``value`` if it is a Problem, else a TypeError naming ``name`` (an API stage's argument)."""
    return instance_of(name, value, Problem, "geoplan.load_problem(FILE) or geoplan.problem_from_dict(DOC)")


def load_problem(path) -> Problem:
    """Read and validate the YAML problem file at ``path``; raises ProblemError."""
    import hashlib

    file = str(path)
    problem = problem_from_dict(read_yaml(file), file=file)
    problem = replace(problem, source_sha256=hashlib.sha256(Path(file).read_bytes()).hexdigest())
    object.__setattr__(problem, "_as_read", True)  # not a field: see input_sha256
    return problem


def problem_from_dict(data, file: str | None = None) -> Problem:
    """A Problem from a mapping with the problem-file keys; raises ProblemError."""
    r = Reader(file)
    r.mapping(data, "", required=("name", "robot", "metric", "start", "goal", "active"),
              optional=("description", "collocation", "regularization", "output", "compare",
                        "timing", "rotation_weight", "multistart", "obstacles", "floor"))
    name = r.text(data["name"], "name")
    if not NAME_PATTERN.match(name):
        r.fail("name", name, "must be 1-100 letters, digits, '_', '.' or '-' (it names the results folder)")
    robot = _robot(r, data["robot"], file)
    metric = r.choice(data["metric"], "metric", METRICS)
    if "rotation_weight" in data:
        if metric.name != "pose":
            r.fail("rotation_weight", data["rotation_weight"], "only the pose metric has a rotation weight")
        metric = Pose(rotation_weight=r.number(data["rotation_weight"], "rotation_weight",
                                               low=0.0, unit=" m/rad"))
    if metric.name == "kinetic_energy" and robot.masses is None:
        r.fail("metric", "kinetic_energy", f"robot '{robot.name}' has no masses")
    n = robot.dof
    ends = {key: _end(r, data[key], key, robot) for key in ("start", "goal")}
    if ends["start"][0] is None and ends["goal"][0] is None:
        r.fail("start", data["start"], "a Cartesian start needs a configuration goal or a 'guess' "
               "(its inactive joints and the seed of its inverse kinematics)")
    (start, start_position), (goal, goal_position) = ends["start"], ends["goal"]
    start = start if start is not None else goal.copy()
    goal = goal if goal is not None else start.copy()
    for key, q in (("start", start), ("goal", goal)):
        if outside := _outside_limits(robot, q, key):
            r.fail(*outside)
    active = r.joints(data["active"], "active", n)
    collocation = data.get("collocation", {})
    r.mapping(collocation, "collocation",
              optional=("intervals", "degree", "refine", "tolerance", "max_intervals", "passages"))
    intervals = r.integer(collocation.get("intervals", 50), "collocation.intervals", 1, MAX_INTERVALS)
    output = data.get("output", {})
    r.mapping(output, "output", optional=("samples",))
    obstacles = _obstacles(r, data.get("obstacles", []), data.get("floor"))
    if obstacles is not None:
        from .collision import clearance

        for key, q, free in (("start", start, start_position is not None),
                             ("goal", goal, goal_position is not None)):
            worst = float(clearance(robot, obstacles, q[None, :])[0])
            if not free and worst < 0:
                r.fail(key, data[key], f"the arm there overlaps an obstacle or the floor by {-worst:.4f} m "
                       f"(link capsules of radius {robot.collision_radius:g} m)")
    problem = Problem(
        name=name,
        description=r.text(data.get("description", ""), "description"),
        robot=robot,
        metric=metric,
        start=start,
        goal=goal,
        active=active,
        intervals=intervals,
        degree=r.integer(collocation.get("degree", 5), "collocation.degree", *DEGREES),
        refine=r.boolean(collocation.get("refine", True), "collocation.refine"),
        passages=r.boolean(collocation.get("passages", False), "collocation.passages"),
        tolerance=r.number(collocation.get("tolerance", 1e-9), "collocation.tolerance", low=0.0, low_open=True),
        max_intervals=r.integer(collocation.get("max_intervals", max(2000, intervals)), "collocation.max_intervals",
                                intervals, MAX_INTERVALS),
        regularization=r.number(data.get("regularization", default_regularization(robot, metric, active)),
                                "regularization", low=0.0),
        samples=r.integer(output.get("samples", 201), "output.samples", 2, MAX_SAMPLES),
        compare=r.names(data.get("compare", list(DEFAULT_METHODS)), "compare", COMPARE),
        timing=_timing(r, data["timing"], robot) if "timing" in data else None,
        multistart=r.boolean(data.get("multistart", True), "multistart"),
        obstacles=obstacles,
        source=file,
        start_position=start_position,
        goal_position=goal_position,
    )
    return replace(problem, files_read=tuple((key, str(path)) for key, path in r.files_read))


def _obstacles(r: "Reader", items, floor) -> Obstacles | None:
    """``obstacles``: spheres {center: [x, y, z], radius: r} [m]; ``floor``: height z [m]."""
    if not isinstance(items, list):
        r.fail("obstacles", items, "expected a list of spheres {center: [x, y, z], radius: r}")
    if len(items) > MAX_OBSTACLES:
        r.fail("obstacles", f"{len(items)} spheres", f"at most {MAX_OBSTACLES}")
    centers, radii = [], []
    for i, item in enumerate(items):
        key = f"obstacles[{i + 1}]"
        r.mapping(item, key, required=("center", "radius"))
        centers.append(r.vector(item["center"], f"{key}.center", 3, lambda v, k: r.number(
            v, k, low=-MAX_LENGTH, high=MAX_LENGTH, unit=" m")))
        radii.append(r.number(item["radius"], f"{key}.radius", low=0.0, low_open=True, high=MAX_LENGTH, unit=" m"))
    floor = None if floor is None else r.number(floor, "floor", low=-MAX_LENGTH, high=MAX_LENGTH, unit=" m")
    if not items and floor is None:
        return None
    return Obstacles(np.array(centers).reshape(-1, 3), np.array(radii), floor)


def _robot(r: "Reader", value, file: str | None) -> Robot:
    """A built-in robot by name, a robot file (*.yaml) or a URDF (*.urdf, or a mapping
    ``{urdf: FILE, tip: LINK, base: LINK}``), relative to the problem file's folder."""
    if isinstance(value, str) and value in BUILTIN_ROBOTS:
        return BUILTIN_ROBOTS[value]
    if isinstance(value, str) and value.endswith((".yaml", ".yml")):
        from .robot_file import load_robot

        return load_robot(r.path(value, "robot"))
    if isinstance(value, str) and value.endswith(".urdf") or isinstance(value, dict):
        from .robot_file import urdf_robot

        return urdf_robot(r, {"urdf": value} if isinstance(value, str) else value, "robot")
    r.fail("robot", value, f"expected a built-in robot ({', '.join(BUILTIN_ROBOTS)}), a robot "
           "file (*.yaml) or a URDF (*.urdf, or {urdf: FILE, tip: LINK, base: LINK}), relative to "
           "the problem file")


def _end(r: "Reader", value, key: str, robot: Robot):
    """(configuration or None, Cartesian position or None) of ``start`` or ``goal``."""
    n = robot.dof
    if not isinstance(value, dict):
        return r.vector(value, key, n, r.angle), None
    r.mapping(value, key, required=("position",), optional=("guess",))
    position = r.vector(value["position"], f"{key}.position", 3,
                        lambda v, k: r.number(v, k, low=-MAX_LENGTH, high=MAX_LENGTH, unit=" m"))
    centre, radius = reach(robot)
    distance = float(np.linalg.norm(position - centre))
    if distance > radius:
        r.fail(f"{key}.position", value["position"],
               f"beyond the arm's reach: {distance:.4f} m from {np.round(centre, 4).tolist()}, "
               f"the arm reaches at most {radius:.4f} m")
    guess = r.vector(value["guess"], f"{key}.guess", n, r.angle) if "guess" in value else None
    return guess, position


def reach(robot: Robot) -> tuple[np.ndarray, float]:
    """(centre [m], radius [m]) of a ball that holds every tool position.

    The centre is the last joint point that lies on the axes of all the joints before it (so it
    never moves; the youBot's shoulder, joint 2); the radius is the chain length from there.
    """
    chain = np.vstack([robot.points, robot.home[:3, 3]])
    first = 0
    for i in range(1, robot.dof):
        on_axes = all(np.linalg.norm(np.cross(robot.points[i] - robot.points[j], robot.axes[j])) < 1e-12
                      for j in range(i))
        if not on_axes:
            break
        first = i
    radius = float(np.sum(np.linalg.norm(np.diff(chain[first:], axis=0), axis=1)))
    return chain[first], radius


def _moveit_limits(r: "Reader", value, robot: Robot, velocity, acceleration):
    """(velocity, acceleration limits, the file's sha256) with those of a MoveIt
    joint_limits.yaml (relative to the problem file) by joint name: ``joint_limits: {NAME:
    {has_velocity_limits, max_velocity, has_acceleration_limits, max_acceleration}}``; joints it
    leaves out keep the robot's. Its default scaling factors are not applied (MoveIt scales
    requests by them; geoplan plans at the limits)."""
    key = "timing.limits_file"
    path = r.path(value, key)
    if not path.is_file():
        r.fail(key, value, f"no such file {path}")
    moveit = Reader(str(path))
    doc = read_yaml(str(path))
    moveit.mapping(doc, "", required=("joint_limits",), optional=(
        "default_velocity_scaling_factor", "default_acceleration_scaling_factor"))
    if not isinstance(doc["joint_limits"], dict):
        moveit.fail("joint_limits", doc["joint_limits"], "expected a mapping of joint names")
    out = {"velocity": None if velocity is None else velocity.copy(),
           "acceleration": None if acceleration is None else acceleration.copy()}
    for name, entry in doc["joint_limits"].items():
        if name not in robot.names:
            continue  # a MoveIt file lists every joint of the robot (grippers too)
        k = f"joint_limits.{name}"
        moveit.mapping(entry, k, optional=("has_velocity_limits", "max_velocity", "has_acceleration_limits",
                                           "max_acceleration", "has_position_limits", "min_position",
                                           "max_position", "has_jerk_limits", "max_jerk",
                                           "has_effort_limits", "max_effort"))
        i = robot.names.index(name)
        for kind, flag, limit in (("velocity", "has_velocity_limits", "max_velocity"),
                                  ("acceleration", "has_acceleration_limits", "max_acceleration")):
            if entry.get(flag, False) is True and limit in entry:
                if out[kind] is None:
                    out[kind] = np.full(robot.dof, np.nan)
                out[kind][i] = moveit.number(entry[limit], f"{k}.{limit}", low=0.0, low_open=True)
    for kind, values in out.items():
        if values is not None and np.isnan(values).any():
            missing = [robot.names[i] for i in np.flatnonzero(np.isnan(values))]
            raise ProblemError(f"no {kind} limit for joint(s) {', '.join(missing)} in the robot or the file",
                               file=str(path), key="joint_limits")
    import hashlib

    return out["velocity"], out["acceleration"], hashlib.sha256(path.read_bytes()).hexdigest()


def _timing(r: "Reader", data, robot: Robot) -> TimingSettings:
    """The ``timing`` section; limits default to the robot's."""
    data = {} if data is None else data
    r.mapping(data, "timing", optional=("velocity", "acceleration", "torque", "torque_limits",
                                        "sample_period", "path_tolerance", "limits_file"))
    n = robot.dof
    velocity, acceleration, limits_sha256 = robot.velocity_limits, robot.acceleration_limits, None
    if "limits_file" in data:
        velocity, acceleration, limits_sha256 = _moveit_limits(r, data["limits_file"], robot, velocity,
                                                               acceleration)

    def limits(key, default, unit):
        if key not in data:
            if default is None:
                raise ProblemError(f"missing: robot '{robot.name}' has no such limits; give them here",
                                   file=r.file, key=f"timing.{key}")
            return default.copy()
        return r.vector(data[key], f"timing.{key}", n,
                        lambda v, k: r.number(v, k, low=0.0, low_open=True, unit=unit))

    torque = data.get("torque", False)
    if not isinstance(torque, bool):
        r.fail("timing.torque", torque, "expected true or false")
    if torque and robot.masses is None:
        r.fail("timing.torque", torque, f"robot '{robot.name}' has no masses for its dynamics")
    return TimingSettings(
        limits=Limits(
            velocity=limits("velocity", velocity, " rad/s"),
            acceleration=limits("acceleration", acceleration, " rad/s^2"),
            torque=limits("torque_limits", robot.torque_limits, " N m") if torque else None,
        ),
        torque=torque,
        sample_period=r.number(data.get("sample_period", 0.01), "timing.sample_period",
                               low=0.0, low_open=True, high=MAX_SAMPLE_PERIOD, unit=" s"),
        path_tolerance=r.number(data.get("path_tolerance", PATH_TOLERANCE), "timing.path_tolerance",
                                low=0.0, low_open=True, high=MAX_PATH_TOLERANCE, unit=" rad"),
        limits_sha256=limits_sha256,
    )
