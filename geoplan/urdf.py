"""URDF arms: the chain from a base link to a tip link as a product-of-exponentials Robot.

The URDF is read by yourdfpy (light: lxml and numpy; meshes are never loaded). At theta = 0 each
link's frame in the base frame is the product of the joints' ``origin`` transforms; a revolute or
continuous joint's axis (``axis``, in its child frame, default x) is that frame's rotation of it,
and its point the joint frame's origin. Fixed joints fold into the next frame and into the tool
frame g_st(0), the tip link's frame. Every link rigidly attached to the body a joint moves (by
fixed joints, and off-chain branches such as gripper fingers, locked at 0) is lumped into that
body: mass, centre of mass and inertia about it in base axes (parallel axis theorem); links
before the first joint never move and are left out. Limits: ``limit`` lower and upper (a
continuous joint: +-2 pi), velocity and effort.
"""

from __future__ import annotations

import hashlib
import logging
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import ProblemError
from .robot import Robot

MOVING = ("revolute", "continuous")
CONTINUOUS_RANGE = 2 * np.pi  # [rad] a continuous joint's range, +-, unless the robot file says


def load_urdf(path, tip: str | None = None, base: str | None = None) -> Robot:
    """The Robot of the chain from ``base`` (default: the URDF's root) to ``tip`` (default: the
    single leaf below the base) of the URDF file at ``path``; raises ProblemError naming the file.
    One Robot per file content and chain, as robot files: a sweep parses its URDF once."""
    file = str(path)
    try:
        data = Path(file).read_bytes()
    except OSError:
        raise ProblemError("no such URDF file", file=file) from None
    with np.errstate(all="ignore"):  # a NaN or huge origin: the checks below name it, numpy need not
        return _load(file, data, tip, base)


@lru_cache(maxsize=32)
def _load(file: str, data: bytes, tip: str | None, base: str | None) -> Robot:
    urdf = _parse(file, data)
    joints = {j.child: j for j in urdf.robot.joints}  # each link's parent joint
    children: dict[str, list] = {}
    for j in urdf.robot.joints:
        children.setdefault(j.parent, []).append(j)
    links = {link.name: link for link in urdf.robot.links}
    base = base or _root(file, links, joints)
    for key, name in (("base", base), ("tip", tip)):
        if name is not None and name not in links:
            raise ProblemError(f"no link '{name}' in the URDF (links: {_names(links)})", file=file, key=key)
    tip = tip or _single_leaf(file, base, children)
    chain = _chain(file, base, tip, joints)
    moving = [j for j in chain if j.type in MOVING]
    if not moving:
        raise ProblemError(f"no revolute or continuous joint between '{base}' and '{tip}'", file=file, key="tip")
    frames = _frames(base, children)  # every link below the base at theta = 0, in the base frame
    axes, points, lower, upper, velocity, effort = [], [], [], [], [], []
    for j in moving:
        g = frames[j.parent] @ _origin(j)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, float).ravel()
        if axis.shape != (3,):
            raise ProblemError(f"joint '{j.name}' has an axis of {axis.size} numbers: must be 3 (xyz)",
                               file=file, key="tip")
        axis = g[:3, :3] @ axis
        if not np.all(np.isfinite(g)):
            raise ProblemError(f"joint '{j.name}' has a frame that is not finite (an origin or rpy of "
                               "nan or inf on the way from the base)", file=file, key="tip")
        if not np.linalg.norm(axis) > 1e-12:
            raise ProblemError(f"joint '{j.name}' has a zero axis", file=file, key="tip")
        axes.append(axis / np.linalg.norm(axis))
        points.append(g[:3, 3])
        if j.type == "continuous":
            lower.append(-CONTINUOUS_RANGE)
            upper.append(CONTINUOUS_RANGE)
        elif not float(j.limit.lower) < float(j.limit.upper):
            raise ProblemError(f"joint '{j.name}' has limits lower {j.limit.lower} >= upper "
                               f"{j.limit.upper}: a revolute joint needs lower < upper (a <limit> "
                               "without them is 0 to 0); one without limits is continuous",
                               file=file, key="tip")
        else:
            lower.append(float(j.limit.lower))
            upper.append(float(j.limit.upper))
        velocity.append(None if j.limit is None else j.limit.velocity)
        effort.append(None if j.limit is None else j.limit.effort)
    masses, centres, inertias = _bodies(file, links, frames, _body_of(chain, children), np.array(points))
    given = lambda values: (np.array(values, float)  # noqa: E731
                            if all(v is not None and 0 < v < np.inf for v in values) else None)
    try:
        return Robot(
            name=urdf.robot.name,
            axes=np.array(axes), points=np.array(points), home=frames[tip],
            lower=np.array(lower), upper=np.array(upper),
            velocity_limits=given(velocity), torque_limits=given(effort),
            masses=masses, centers_of_mass=centres, inertias=inertias,
            joint_names=tuple(j.name for j in moving),
            notes={"source": f"URDF {Path(file).name}, {base} -> {tip}", "file": file,
                   "urdf": {"base": base, "tip": tip},
                   "sha256": hashlib.sha256(data).hexdigest()},
        )
    except ValueError as error:  # a value Robot refuses (a negative mass, a NaN)
        raise ProblemError(str(error), file=file) from None


def _parse(file: str, data: bytes):
    """The yourdfpy URDF of ``file``'s content ``data``, meshes not loaded; ProblemError for bad XML."""
    import io

    from lxml import etree
    import yourdfpy

    try:
        etree.fromstring(data)
    except etree.XMLSyntaxError as error:
        raise ProblemError(f"not well-formed XML: {error}", file=file) from None
    quiet = logging.getLogger("yourdfpy")
    level, quiet.level = quiet.level, logging.CRITICAL
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), load_meshes=False, build_scene_graph=False,
                                  load_collision_meshes=False, build_collision_scene_graph=False)
    except Exception as error:  # yourdfpy reports a malformed robot in many ways
        raise ProblemError(f"not a valid URDF ({type(error).__name__}: {error})", file=file) from None
    finally:
        quiet.level = level
    if not urdf.robot.links:
        raise ProblemError("not a valid URDF (no links)", file=file)
    return urdf


def _names(items) -> str:
    names = sorted(items)
    return ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")


def _root(file: str, links: dict, joints: dict) -> str:
    roots = [name for name in links if name not in joints]
    if len(roots) != 1:
        raise ProblemError(f"the URDF has {len(roots)} root links ({_names(roots)}); expected one",
                           file=file, key="base")
    return roots[0]


def _single_leaf(file: str, base: str, children: dict) -> str:
    leaves, todo = [], [base]
    while todo:
        link = todo.pop()
        below = [j.child for j in children.get(link, [])]
        leaves += [] if below else [link]
        todo += below
    if len(leaves) != 1:
        raise ProblemError(f"the chain from '{base}' has {len(leaves)} leaves ({_names(leaves)}): "
                           "say which is the tool with 'tip'", file=file, key="tip")
    return leaves[0]


def _chain(file: str, base: str, tip: str, joints: dict) -> list:
    """The joints from ``base`` down to ``tip``, in order; only revolute, continuous and fixed."""
    chain, link = [], tip
    while link != base:
        if link not in joints:
            raise ProblemError(f"the tip '{tip}' is not below the base '{base}'", file=file, key="tip")
        joint = joints[link]
        if joint.type not in MOVING + ("fixed",):
            raise ProblemError(f"joint '{joint.name}' is {joint.type}: geoplan plans for revolute, "
                               "continuous and fixed joints only", file=file, key="tip")
        if joint.mimic is not None:
            raise ProblemError(f"joint '{joint.name}' mimics '{joint.mimic.joint}': mimic joints are "
                               "not supported in the chain", file=file, key="tip")
        if joint.type == "revolute" and (joint.limit is None or joint.limit.lower is None
                                         or joint.limit.upper is None):
            raise ProblemError(f"revolute joint '{joint.name}' has no <limit lower upper>: give them, "
                               "or make it continuous", file=file, key="tip")
        chain.append(joint)
        link = joint.parent
    return chain[::-1]


def _origin(joint) -> np.ndarray:
    return np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)


def _frames(base: str, children: dict) -> dict[str, np.ndarray]:
    """Every link below ``base`` -> its frame (4, 4) in the base frame, all joints at 0."""
    frames, todo = {base: np.eye(4)}, [base]
    while todo:
        link = todo.pop()
        for j in children.get(link, []):
            frames[j.child] = frames[link] @ _origin(j)
            todo.append(j.child)
    return frames


def _body_of(chain: list, children: dict) -> dict[str, int]:
    """Every link that moves -> the index of the body it belongs to (the last chain joint that
    moves it); links hanging off the chain (locked joints) belong to the body they hang from."""
    body, index, owner = {}, -1, {}
    for j in chain:
        index += j.type in MOVING
        owner[j.child] = index
    todo = [link for link in owner]
    while todo:
        link = todo.pop()
        body[link] = owner[link]
        for j in children.get(link, []):
            if j.child not in owner:
                owner[j.child] = owner[link]
                todo.append(j.child)
    return {link: i for link, i in body.items() if i >= 0}


def _bodies(file: str, links: dict, frames: dict, body_of: dict, points: np.ndarray):
    """(masses (n,), centres of mass (n, 3), inertias about them (n, 3, 3)) in the base frame at
    theta = 0, each body the lumped links it owns; (None, None, None) when no link has an
    inertial. A massless body has its centre of mass at its joint's point."""
    n = len(points)
    parts = [[] for _ in range(n)]
    for link, i in body_of.items():
        inertial = links[link].inertial
        if inertial is None or inertial.mass is None:
            continue
        g = frames[link] @ (np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float))
        inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, float)
        if not (float(inertial.mass) >= 0 and np.all(np.isfinite(g)) and np.all(np.isfinite(inertia))):
            raise ProblemError(f"link '{link}': its inertial (mass {inertial.mass}) must have a mass >= 0 "
                               "and finite origin and inertia", file=file, key="tip")
        parts[i].append((float(inertial.mass), g[:3, 3], g[:3, :3] @ inertia @ g[:3, :3].T))
    if not any(parts):
        return None, None, None
    masses, centres, inertias = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    for i, body in enumerate(parts):
        mass = sum(m for m, _, _ in body)
        centre = sum(m * c for m, c, _ in body) / mass if mass > 0 else points[i]
        inertias[i] = sum((inertia + m * (np.dot(c - centre, c - centre) * np.eye(3) - np.outer(c - centre, c - centre))
                           for m, c, inertia in body), np.zeros((3, 3)))
        masses[i], centres[i] = mass, centre
    return masses, centres, inertias
