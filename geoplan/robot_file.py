"""Robot files: an arm defined in YAML by its joint twists and g_st(0), as the paper does.

Each joint is revolute, given either by ``twist: [v1, v2, v3, w1, w2, w3]`` (the paper's order,
eq. 3: v = -w x q, w a unit vector, v perpendicular to w) or by ``axis`` and ``point``. Every key
is validated like a problem file's; the keys are documented in problems/README.md.
"""

from __future__ import annotations

from functools import lru_cache, partial
from pathlib import Path

import numpy as np

from .documents import Reader, read_yaml
from .errors import ProblemError
from .robot import MAX_LENGTH, Robot

JOINT_KEYS = ("twist", "axis", "point", "limits", "velocity_limit", "acceleration_limit",
              "torque_limit", "mass", "center_of_mass", "inertia", "name")


def load_robot(path) -> Robot:
    """The robot defined in the YAML file at ``path``; one Robot per file content, so that
    problems sharing a robot file share its built NLPs. Raises ProblemError."""
    file = str(path)
    try:
        text = Path(file).read_text(encoding="utf-8")
    except OSError:
        raise ProblemError("no such robot file", file=file) from None
    return _load(file, text)


@lru_cache(maxsize=32)
def _load(file: str, text: str) -> Robot:
    import hashlib
    from dataclasses import replace

    robot = robot_from_dict(read_yaml(file), file=file)
    digest = hashlib.sha256(text.encode("utf-8") + robot.notes.get("sha256", "").encode()).hexdigest()
    return replace(robot, notes=dict(robot.notes, sha256=digest))  # a URDF's content included


def robot_from_dict(data, file: str | None = None) -> Robot:
    """A Robot from a mapping with the robot-file keys (a PoE arm, or ``urdf`` with overrides);
    raises ProblemError."""
    r = Reader(file)
    if isinstance(data, dict) and "urdf" in data:
        return urdf_robot(r, data, "")
    r.mapping(data, "", required=("name", "joints", "home"),
              optional=("source", "link_radius", "collision_radius"))
    name = r.text(data["name"], "name")
    joints = data["joints"]
    if not isinstance(joints, list) or not joints:
        r.fail("joints", joints, "expected a non-empty list of joints")
    axes, points, lower, upper, names = [], [], [], [], []
    optional = {key: [] for key in ("velocity_limit", "acceleration_limit", "torque_limit", "mass",
                                    "center_of_mass", "inertia")}
    for i, joint in enumerate(joints):
        key = f"joints[{i + 1}]"
        r.mapping(joint, key, required=("limits",), optional=JOINT_KEYS)
        axis, point = _axis_and_point(r, joint, key)
        axes.append(axis)
        points.append(point)
        limits = r.vector(joint["limits"], f"{key}.limits", 2, r.angle)
        if not limits[0] < limits[1]:
            r.fail(f"{key}.limits", joint["limits"], "expected [lower, upper] with lower < upper [rad]")
        lower.append(limits[0])
        upper.append(limits[1])
        names.append(r.text(joint["name"], f"{key}.name") if "name" in joint else f"joint{i + 1}")
        for field_name in optional:
            if field_name == "inertia" and field_name in joint:
                optional[field_name].append(_inertia(r, joint[field_name], f"{key}.inertia"))
            elif field_name == "center_of_mass" and field_name in joint:
                optional[field_name].append(r.vector(joint[field_name], f"{key}.{field_name}", 3,
                                                     partial(_length, r)))
            elif field_name in joint:
                optional[field_name].append(r.number(joint[field_name], f"{key}.{field_name}",
                                                     low=0.0, low_open=True))
    n = len(joints)
    given = {field_name: np.array(values) for field_name, values in optional.items() if values}
    for field_name, values in given.items():
        if len(values) != n:
            r.fail("joints", f"{field_name} on {len(values)} of {n} joints",
                   f"give '{field_name}' for every joint or for none")

    def on(field_name):  # "mass on 4 of 4 joints"
        return f"{field_name} on {len(given.get(field_name, ()))} of {n} joints"

    if ("mass" in given) != ("center_of_mass" in given):
        r.fail("joints", f"{on('mass')} and {on('center_of_mass')}", "give both mass and center_of_mass, or neither")
    if "inertia" in given and "mass" not in given:
        r.fail("joints", f"{on('inertia')} and {on('mass')}", "give mass and center_of_mass with the inertia")
    if len(set(names)) != n:
        r.fail("joints", names, "joint names must differ")
    home = _home(r, data["home"])
    return Robot(
        name=name,
        axes=np.array(axes),
        points=np.array(points),
        home=home,
        lower=np.array(lower),
        upper=np.array(upper),
        velocity_limits=given.get("velocity_limit"),
        acceleration_limits=given.get("acceleration_limit"),
        torque_limits=given.get("torque_limit"),
        masses=given.get("mass"),
        centers_of_mass=given.get("center_of_mass"),
        inertias=given.get("inertia"),
        joint_names=tuple(names) if any("name" in joint for joint in joints) else (),
        link_radius=r.number(data.get("link_radius", 0.03), "link_radius", low=0.0, low_open=True,
                             high=MAX_LENGTH, unit=" m"),
        collision_radius=r.number(data.get("collision_radius", 0.04), "collision_radius", low=0.0,
                                  low_open=True, high=MAX_LENGTH, unit=" m"),
        notes={"source": data.get("source", ""), "file": file},
    )


def _axis_and_point(r: Reader, joint: dict, key: str) -> tuple[np.ndarray, np.ndarray]:
    """A revolute joint's unit axis and a point on it, from ``twist`` or ``axis`` + ``point``."""
    number = partial(_length, r, unit="")  # a twist's and an axis's entries are partly unitless
    if "twist" in joint:
        if "axis" in joint or "point" in joint:
            r.fail(f"{key}.twist", joint["twist"], "give either twist or axis and point, not both")
        twist = r.vector(joint["twist"], f"{key}.twist", 6, number)
        v, w = twist[:3], twist[3:]
        _unit(r, w, f"{key}.twist", joint["twist"], "its w = twist[4:6]")
        if abs(np.dot(v, w)) > 1e-9:
            r.fail(f"{key}.twist", joint["twist"],
                   "a revolute joint needs v perpendicular to w (pitch 0: v = -w x q)")
        return w, np.cross(w, v)  # the point of the axis nearest the origin
    for name in ("axis", "point"):
        if name not in joint:
            raise ProblemError("missing required key (or give twist)", file=r.file, key=f"{key}.{name}")
    axis = r.vector(joint["axis"], f"{key}.axis", 3, number)
    _unit(r, axis, f"{key}.axis", joint["axis"], "the axis")
    return axis, r.vector(joint["point"], f"{key}.point", 3, partial(_length, r))


def _inertia(r: Reader, value, key: str) -> np.ndarray:
    """A body's inertia about its centre of mass in base axes at theta = 0 [kg m^2]: 3 rows of 3
    numbers, symmetric and positive semidefinite."""
    if not isinstance(value, list) or len(value) != 3:
        r.fail(key, value, "expected 3 rows of 3 numbers [kg m^2]")
    inertia = np.array([r.vector(row, f"{key}[{i + 1}]", 3, lambda v, k: r.number(v, k))
                        for i, row in enumerate(value)])
    if np.abs(inertia - inertia.T).max() > 1e-12 or np.linalg.eigvalsh(inertia).min() < -1e-12:
        r.fail(key, value, "an inertia must be symmetric and positive semidefinite")
    return inertia


def _length(r: Reader, value, key: str, unit: str = " m") -> float:
    """A coordinate [m] within MAX_LENGTH of the base (an axis's and a rotation's entries too,
    which are at most 1 where valid: the bound keeps their products finite)."""
    return r.number(value, key, low=-MAX_LENGTH, high=MAX_LENGTH, unit=unit)


def _unit(r: Reader, w: np.ndarray, key: str, value, what: str) -> None:
    if abs(np.linalg.norm(w) - 1.0) > 1e-9:
        r.fail(key, value, f"{what} must be a unit vector (norm {np.linalg.norm(w):.6g})")


def _home(r: Reader, value) -> np.ndarray:
    """g_st(0): a 4 x 4 rigid transformation (rotation orthonormal with det 1, last row 0 0 0 1)."""
    if not isinstance(value, list) or len(value) != 4:
        r.fail("home", value, "expected g_st(0) as 4 rows of 4 numbers")
    rows = [r.vector(row, f"home[{i + 1}]", 4, partial(_length, r)) for i, row in enumerate(value)]
    g = np.array(rows)
    rot = g[:3, :3]
    if (np.abs(rot.T @ rot - np.eye(3)).max() > 1e-9 or abs(np.linalg.det(rot) - 1) > 1e-9
            or np.abs(g[3] - [0, 0, 0, 1]).max() > 0):
        r.fail("home", value, "not a rigid transformation: the rotation must be orthonormal with "
               "determinant 1 and the last row 0 0 0 1")
    return g


URDF_KEYS = ("tip", "base", "name", "source", "link_radius", "collision_radius", "acceleration_limit",
             "joints")
URDF_JOINT_KEYS = ("limits", "velocity_limit", "acceleration_limit", "torque_limit")


def urdf_robot(r: Reader, data: dict, key: str) -> Robot:
    """The Robot of a mapping ``{urdf: FILE, tip, base, ...}`` at ``key`` of the document ``r``
    reads (FILE relative to it): the URDF's chain (geoplan.urdf) with the mapping's overrides:
    ``name``, ``link_radius``, ``collision_radius``, ``acceleration_limit`` (one for every joint,
    or a list [rad/s^2]) and ``joints: {NAME: {limits, velocity_limit, acceleration_limit,
    torque_limit}}`` by joint name."""
    from dataclasses import replace

    from .documents import join_key
    from .urdf import load_urdf

    r.mapping(data, key, required=("urdf",), optional=URDF_KEYS)
    k = lambda name: join_key(key, name)  # noqa: E731
    path = r.path(data["urdf"], k("urdf"))
    ends = {end: r.text(data[end], k(end)) for end in ("tip", "base") if end in data}
    try:
        robot = load_urdf(path, **ends)
    except ProblemError as error:  # name the file that names the URDF, and the URDF
        if r.file is None:
            raise
        raise ProblemError(f"{error.file}: {error.what}", file=r.file,
                           key=k(error.key or "urdf")) from None
    n, names = robot.dof, robot.names
    limits = {"lower": robot.lower.copy(), "upper": robot.upper.copy()}
    rates = {name: None if values is None else values.copy() for name, values in (
        ("velocity_limit", robot.velocity_limits), ("acceleration_limit", robot.acceleration_limits),
        ("torque_limit", robot.torque_limits))}
    if "acceleration_limit" in data:
        value, key_a = data["acceleration_limit"], k("acceleration_limit")
        positive = lambda v, key_v: r.number(v, key_v, low=0.0, low_open=True, unit=" rad/s^2")  # noqa: E731
        rates["acceleration_limit"] = (r.vector(value, key_a, n, positive) if isinstance(value, list)
                                       else np.full(n, positive(value, key_a)))
    joints = data.get("joints", {})
    r.mapping(joints, k("joints"), optional=names)
    for name, joint in joints.items():
        i, jk = names.index(name), join_key(k("joints"), name)
        r.mapping(joint, jk, optional=URDF_JOINT_KEYS)
        if "limits" in joint:
            pair = r.vector(joint["limits"], join_key(jk, "limits"), 2, r.angle)
            if not pair[0] < pair[1]:
                r.fail(join_key(jk, "limits"), joint["limits"], "expected [lower, upper] with lower < upper [rad]")
            limits["lower"][i], limits["upper"][i] = pair
        for rate in URDF_JOINT_KEYS[1:]:
            if rate in joint:
                if rates[rate] is None:
                    r.fail(join_key(jk, rate), joint[rate], f"the URDF gives no {rate} for every joint: "
                           f"give '{rate}' for all of them at the top level or under every joint")
                rates[rate][i] = r.number(joint[rate], join_key(jk, rate), low=0.0, low_open=True)
    number = lambda name, default: r.number(data.get(name, default), k(name), low=0.0, low_open=True,  # noqa: E731
                                            high=MAX_LENGTH, unit=" m")
    return replace(robot, name=r.text(data.get("name", robot.name), k("name")),
                   lower=limits["lower"], upper=limits["upper"],
                   velocity_limits=rates["velocity_limit"], acceleration_limits=rates["acceleration_limit"],
                   torque_limits=rates["torque_limit"],
                   link_radius=number("link_radius", robot.link_radius),
                   collision_radius=number("collision_radius", robot.collision_radius),
                   notes=dict(robot.notes, source=data.get("source", robot.notes["source"]),
                              file=str(path) if key else r.file))  # a robot file: itself
