"""Serial arms described by the product of exponentials (Zhang & Zhou, eqs. 3-11).

A :class:`Robot` holds, for every revolute joint, its axis and one point on it in the reference
configuration (theta = 0), the tool frame g_st(0), the joint limits and the physical data later
issues need. Units: [m], [rad], [kg], [rad/s], [N m].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import in_one_line

# [m] no coordinate of an arm's points, tool or centres of mass is larger: a bound far beyond any
# arm that keeps the kinematics' products finite (1e308 overflowed the metric's rank test)
MAX_LENGTH = 100.0


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial arm of n revolute joints. Compared and hashed by value (everything but ``notes``),
    so it keys the caches of built functions, also as a copy sent to a worker process."""

    name: str
    axes: np.ndarray            # (n, 3) unit axis omega_i of each joint at theta = 0
    points: np.ndarray          # (n, 3) a point q_i on each axis at theta = 0 [m]
    home: np.ndarray            # (4, 4) tool frame g_st(0)
    lower: np.ndarray           # (n,) joint lower limits [rad]
    upper: np.ndarray           # (n,) joint upper limits [rad]
    velocity_limits: np.ndarray | None = None      # (n,) [rad/s]
    acceleration_limits: np.ndarray | None = None  # (n,) [rad/s^2]
    torque_limits: np.ndarray | None = None        # (n,) [N m]
    masses: np.ndarray | None = None        # (n,) mass of the link each joint moves [kg]
    centers_of_mass: np.ndarray | None = None  # (n, 3) link CoM at theta = 0 [m]
    # (n, 3, 3) inertia of each body about its CoM in base axes at theta = 0 [kg m^2]; without
    # it, each body is a uniform cylinder of link_radius along its link (geoplan.dynamics)
    inertias: np.ndarray | None = None
    link_radius: float = 0.03   # [m] radius of the cylinder each link is modelled as (inertia)
    collision_radius: float = 0.04  # [m] radius of the capsules that cover each link (obstacles)
    joint_names: tuple[str, ...] = ()  # as a controller knows them (URDF); () -> joint1..jointn
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        """Checks the arrays' shapes and values: a ValueError naming the robot and the field
        (robot files and URDFs are checked by their readers, in the file's own words)."""
        n = len(self.lower) if np.ndim(self.lower) == 1 else 0
        if n < 1:
            raise ValueError(f"Robot {self.name!r}: lower: got {in_one_line(self.lower)}: must be a limit [rad] "
                             "for each joint, one joint at least")
        positive = lambda a: np.isfinite(a) & (a > 0)  # noqa: E731
        fields = (("axes", "n, 3", np.isfinite, "finite"), ("points", "n, 3", np.isfinite, "finite"),
                  ("home", "4, 4", np.isfinite, "finite"), ("lower", "n", np.isfinite, "finite"),
                  ("upper", "n", np.isfinite, "finite"), ("velocity_limits", "n", positive, "positive finite"),
                  ("acceleration_limits", "n", positive, "positive finite"),
                  ("torque_limits", "n", positive, "positive finite"),
                  ("masses", "n", lambda a: np.isfinite(a) & (a >= 0), "finite and >= 0"),
                  ("centers_of_mass", "n, 3", np.isfinite, "finite"), ("inertias", "n, 3, 3", np.isfinite, "finite"))
        for name, shape, ok, what in fields:
            value = getattr(self, name)
            if value is None and name not in ("axes", "points", "home", "lower", "upper"):
                continue
            try:
                array = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                array = np.full(0, np.nan)
            wanted = tuple(n if size == "n" else int(size) for size in shape.split(", "))
            where = f"Robot {self.name!r}: {name}"
            if array.shape != wanted:
                raise ValueError(f"{where}: got shape {array.shape}: must be ({shape}), n = {n} joints (lower's)")
            if not np.all(ok(array)):
                raise ValueError(f"{where}: got {in_one_line(value)}: must be {what}")
        for name, where in (("points", self.points), ("home's translation", np.asarray(self.home)[:3, 3]),
                            ("centers_of_mass", self.centers_of_mass)):
            if where is not None and np.abs(where).max() > MAX_LENGTH:
                raise ValueError(f"Robot {self.name!r}: {name}: got {in_one_line(where)}: every coordinate "
                                 f"must be within {MAX_LENGTH:g} m of the base")
        if not np.all(np.abs(np.linalg.norm(self.axes, axis=1) - 1) <= 1e-9):
            raise ValueError(f"Robot {self.name!r}: axes: got lengths {np.linalg.norm(self.axes, axis=1).tolist()}: "
                             "must be unit vectors")
        if not np.all(np.asarray(self.lower) < np.asarray(self.upper)):
            raise ValueError(f"Robot {self.name!r}: lower: must be below upper for every joint")
        if self.joint_names and len(self.joint_names) != n:
            raise ValueError(f"Robot {self.name!r}: joint_names: got {len(self.joint_names)}: must be none "
                             f"or one a joint ({n})")

    @cached_property
    def geometry_sha256(self) -> str:
        """sha256 of what a drawing of the arm uses: axes, points, g_st(0) (float64 bytes) and
        the capsules' collision_radius; summary.json records it, so a report draws only this arm."""
        import hashlib

        data = b"".join(np.asarray(a, dtype=float).tobytes() for a in (self.axes, self.points, self.home))
        return hashlib.sha256(data + repr(float(self.collision_radius)).encode()).hexdigest()

    @cached_property
    def fingerprint(self) -> tuple:
        """Everything but ``notes``, as plain values (arrays as bytes): what compares and hashes
        the robot, and keys its compiled functions on disk (geoplan.compiled.compiled_by). Made
        once (a robot keys several caches in every plan): a robot is a value, its arrays are not
        changed in place (dataclasses.replace makes another)."""
        arrays = (self.axes, self.points, self.home, self.lower, self.upper, self.velocity_limits,
                  self.acceleration_limits, self.torque_limits, self.masses, self.centers_of_mass,
                  self.inertias)
        return (self.name, self.link_radius, self.collision_radius, self.joint_names) + tuple(
            None if a is None else (np.shape(a), np.asarray(a, dtype=float).tobytes()) for a in arrays)

    def __eq__(self, other) -> bool:
        return self is other or (isinstance(other, Robot) and self.fingerprint == other.fingerprint)

    def __hash__(self) -> int:
        return hash(self.fingerprint)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.lower)

    @property
    def names(self) -> tuple[str, ...]:
        """The joints' names: ``joint_names``, or joint1..jointn."""
        return self.joint_names or tuple(f"joint{i + 1}" for i in range(self.dof))

    @property
    def dynamics_model(self) -> str | None:
        """Which inertia model geoplan.dynamics uses: "inertia tensors" (given), "uniform
        cylinders" (masses and centres of mass only) or None (no masses)."""
        if self.masses is None or self.centers_of_mass is None:
            return None
        return "inertia tensors" if self.inertias is not None else "uniform cylinders"

    @property
    def twists(self) -> np.ndarray:
        """(n, 6) twists xi_i = (v_i, omega_i) with v_i = -omega_i x q_i (eq. 3)."""
        v = -np.cross(self.axes, self.points)
        return np.hstack([v, self.axes])


# Zhang & Zhou, Table I.
YOUBOT_LINKS = (0.075, 0.155, 0.135, 0.081, 0.137)       # l1..l5 [m]
YOUBOT_COM = (0.038, 0.078, 0.068, 0.041, 0.069)          # CoM along each link [m]
YOUBOT_MASSES = (1.39, 1.32, 0.82, 0.77, 0.69)            # [kg]
YOUBOT_LOWER = (-2.95, -1.13, -2.64, -1.79, -2.92)        # [rad]
YOUBOT_UPPER = (2.95, 1.57, 2.55, 1.79, 2.92)             # [rad]


def _youbot() -> Robot:
    l1, l2, l3, l4, l5 = YOUBOT_LINKS
    z = np.array([0.0, 0.0, 1.0])
    y = np.array([0.0, 1.0, 0.0])
    base = np.cumsum((0.0,) + YOUBOT_LINKS)  # height of each link's proximal end at theta = 0
    home = np.eye(4)
    home[2, 3] = base[-1]
    com = np.array([[0.0, 0.0, base[i] + YOUBOT_COM[i]] for i in range(5)])
    return Robot(
        name="youbot",
        axes=np.array([z, y, y, y, z]),
        # Joint 5's point is taken on its axis at the wrist, l1+..+l4 (the paper's q5 = 0 gives
        # the same twist); it is where the stick figure draws the joint.
        points=np.array([[0, 0, 0], [0, 0, l1], [0, 0, l1 + l2], [0, 0, l1 + l2 + l3],
                         [0, 0, l1 + l2 + l3 + l4]], dtype=float),
        home=home,
        lower=np.array(YOUBOT_LOWER),
        upper=np.array(YOUBOT_UPPER),
        velocity_limits=np.full(5, np.pi / 2),        # youBot URDF
        acceleration_limits=np.full(5, 2.0),          # our choice: none is published
        torque_limits=np.array([9.5, 9.5, 6.0, 2.0, 1.0]),  # youBot URDF efforts
        masses=np.array(YOUBOT_MASSES),
        centers_of_mass=com,
        notes={"source": "Zhang & Zhou, Table I; limits of velocity and torque: youBot URDF"},
    )


YOUBOT = _youbot()
BUILTIN_ROBOTS = {"youbot": YOUBOT}
