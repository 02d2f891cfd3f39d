"""The types of a robot's parameter set: what every robot's folder fills in (docs/robots.md).

Every number of the MuJoCo model comes from one :class:`RobotParams`; the MJCF is generated from
it (:mod:`arrl.model.builder`) and a perturbed robot is a :func:`dataclasses.replace` of it. The
values live in the robots' folders (``arrl/robots/<name>/params.py``), each beside its source;
nothing here is one robot's number. Conventions (MIT Cheetah-Software's): body x forward, y left,
z up; abad about +x, hip and knee about -y; zero with the leg straight down; legs in
:data:`LEG_NAMES` order. Lengths in m, masses in kg, inertias in kg m^2 about the link's CoM,
angles in rad. Link values are given for the LEFT side; the right side is mirrored in y
(``mirror_y``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEG_NAMES = ("FR", "FL", "RR", "RL")  # MIT order: front-right, front-left, rear-right, rear-left
JOINT_KINDS = ("abad", "hip", "knee")
JOINT_NAMES = tuple(f"{leg}_{kind}" for leg in LEG_NAMES for kind in JOINT_KINDS)
HIND_LEGS = ("RR", "RL")


def leg_side(leg: str) -> float:
    """+1 for a left leg, -1 for a right leg (the y sign of its offsets)."""
    return 1.0 if leg.endswith("L") else -1.0


def leg_front(leg: str) -> float:
    """+1 for a front leg, -1 for a hind leg (the x sign of its abad joint)."""
    return 1.0 if leg.startswith("F") else -1.0


@dataclass(frozen=True)
class RigidPart:
    """Mass, CoM and full inertia (about the CoM, in the part's parent frame) of one rigid part."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),) * 3

    def mirror_y(self) -> "RigidPart":
        """The same part on the other side: y of the CoM and the xy, yz products flip sign."""
        flip = np.diag([1.0, -1.0, 1.0])
        inertia = flip @ np.asarray(self.inertia) @ flip
        com = (self.com[0], -self.com[1], self.com[2])
        return RigidPart(self.mass, com, tuple(map(tuple, inertia)))

    def mirror_x(self) -> "RigidPart":
        """The same part mirrored front to back: x of the CoM and the xy, xz products flip sign."""
        flip = np.diag([-1.0, 1.0, 1.0])
        inertia = flip @ np.asarray(self.inertia) @ flip
        com = (-self.com[0], self.com[1], self.com[2])
        return RigidPart(self.mass, com, tuple(map(tuple, inertia)))


def e6(rows) -> tuple[tuple[float, float, float], ...]:
    """An inertia given in units of 1e-6 kg m^2 (as MiniCheetah.h writes them), in kg m^2."""
    return tuple(tuple(v * 1e-6 for v in row) for row in rows)


@dataclass(frozen=True)
class MotorParams:
    """One joint's drive: a geared brushless motor behind the robot's torque clamp."""

    gear_ratio: float
    torque_limit: float  # N m at the joint; the robot's leg controller clamps here
    rotor_mass: float  # kg, carried by the link the motor sits on
    rotor_inertia_spin: float  # kg m^2, rotor inertia about its spin axis
    rotor_inertia_transverse: float  # kg m^2, about the other two axes
    kt: float  # motor torque constant, N m / A
    resistance: float  # winding resistance, ohm
    battery_voltage: float  # V; bounds the motor voltage, hence the torque-speed curve

    @property
    def armature(self) -> float:
        """Reflected rotor inertia at the joint, gear^2 * I_rotor (MIT Cheetah-Software)."""
        return self.gear_ratio**2 * self.rotor_inertia_spin

    @property
    def back_emf_damping(self) -> float:
        """d(tau)/d(qd) of the voltage-limited torque, gear^2 kt^2 / R, N m s / rad."""
        return self.gear_ratio**2 * self.kt**2 / self.resistance

    @property
    def stall_torque(self) -> float:
        """Joint torque at full battery voltage and zero speed, gear kt V / R, N m."""
        return self.gear_ratio * self.kt * self.battery_voltage / self.resistance

    def torque_bounds(self, qd):
        """Lower/upper joint torque reachable at joint speed ``qd``: torque clamp and 24 V curve."""
        lo = np.maximum(-self.torque_limit, -self.stall_torque - self.back_emf_damping * qd)
        hi = np.minimum(self.torque_limit, self.stall_torque - self.back_emf_damping * qd)
        return lo, hi


@dataclass(frozen=True)
class StickParams:
    """The supporting stick on each hind shank (paper section II-A).

    A rigid bar fixed ``offset_below_knee`` down the shank, perpendicular to it and projecting
    from the shank axis in the leg's sagittal plane (one-sided): forward as in the paper, whose
    hind knees stand on the negative branch, or backward (``direction`` -1), so that a robot whose
    knees cannot pass a straight leg stands on the positive branch, the equivalent foot running
    from the stick tip behind to the toe.
    """

    length: float  # along the shank's normal, from the shank axis
    width: float  # lateral (y)
    thickness: float  # along the shank
    offset_below_knee: float  # sets gamma, the shank's angle to the floor on toe and stick
    mass: float
    direction: float = 1.0  # +1: projects forward of the shank (the paper's); -1: backward
    # sliding friction of the stick on the floor; None: the robot's other geoms' (MuJoCo's default 1
    # against the floor's, the larger counting). A stick that drags while its leg swings holds the
    # walk back (docs/results/paper-budget.md)
    friction: float | None = None

    def __post_init__(self):
        if self.direction not in (1.0, -1.0):
            raise ValueError(f"stick direction must be +1 (forward) or -1 (backward), got {self.direction!r}")
        if self.friction is not None and not (0.0 < self.friction <= 2.0):
            raise ValueError(f"stick friction must be in (0, 2], or None (the other geoms'), got {self.friction!r}")


@dataclass(frozen=True)
class StanceParams:
    """The robot's two stances (:mod:`arrl.model.poses`): the legs that hold each one."""

    quadruped_leg: tuple[float, float, float]  # (abad, hip, knee) of every leg on four feet
    biped_knee: float  # hind knee of the bipedal stance; its hip follows from eq. 1
    biped_front_leg: tuple[float, float, float]  # (abad, hip, knee) of the raised front legs
    k: float  # CoM fraction along the torso that centres it over the equivalent foot (eq. 1)


@dataclass(frozen=True)
class HardwareMap:
    """How the model's joint angles read on the robot's leg controller (MIT Cheetah-Software).

    ``robot = sign * model + zero``, per joint in :data:`JOINT_NAMES` order, for angles (and with
    ``sign`` alone for rates and torques). The model is built in Cheetah-Software's conventions
    (``MiniCheetah.h``, ``computeLegJacobianAndPosition`` in ``LegController.cpp``): abad about +x,
    hip and knee about -y, zero with the leg straight down, the same joint order; so the map is
    the identity, checked foot by foot in ``tests/test_joint_conventions.py``. A robot whose
    encoders were zeroed elsewhere (the paper's PyBullet model: front hips 0.11 rad, hind hips
    -0.155 rad) is a ``zero`` here; per-robot calibration stays the bridge's ``encoder_offset``.
    """

    sign: tuple[float, ...] = (1.0,) * 12
    zero: tuple[float, ...] = (0.0,) * 12  # rad

    def to_robot(self, q):
        """Model joint angles (..., 12) as the leg controller reads them."""
        return np.asarray(self.sign) * np.asarray(q, float) + np.asarray(self.zero)

    def from_robot(self, q):
        """The leg controller's joint angles (..., 12) as model angles."""
        return (np.asarray(q, float) - np.asarray(self.zero)) * np.asarray(self.sign)

    def rate_to_robot(self, v):
        """Joint rates, gains-free quantities that change sign with the axis (qd, tau)."""
        return np.asarray(self.sign) * np.asarray(v, float)

    rate_from_robot = rate_to_robot  # sign is +-1: its own inverse


@dataclass(frozen=True)
class RobotParams:
    """Everything that defines the quadruped with its sticks. Left-side link values."""

    name: str  # the robot's folder under arrl/robots/ (``--robot NAME``)
    body: RigidPart
    body_size: tuple[float, float, float]  # full box extents x, y, z (collision)
    abad_location: tuple[float, float, float]  # front-left abad joint in the body
    abad_link: RigidPart
    hip_offset: float  # hip joint at (0, +-hip_offset, 0) from the abad joint
    thigh: RigidPart
    thigh_length: float  # hip to knee, along -z of the thigh
    shank: RigidPart
    shank_length: float  # knee to foot centre, along -z of the shank
    foot_y_offset: float  # foot centre at (0, +-foot_y_offset, -shank_length) from the knee
    foot_radius: float
    foot_mass: float
    knee_radius: float  # collision sphere at the knee: its floor contact is a fall
    abad_motor: MotorParams
    hip_motor: MotorParams
    knee_motor: MotorParams
    abad_range: tuple[float, float]  # hard joint limits
    hip_range: tuple[float, float]
    knee_range: tuple[float, float]
    stick: StickParams
    stance: StanceParams
    position_kp: float  # N m/rad, the leg controller's position-mode PD of every joint (stances, transitions, pi_theta')
    position_kd: float  # N m s/rad
    joint_damping: float = 0.0  # passive viscous damping, N m s/rad (a sim-to-real axis)
    joint_friction: float = 0.0  # dry friction loss, N m (a sim-to-real axis)
    sticks_on: tuple[str, ...] = HIND_LEGS
    ground_friction: float = 1.0  # the floor's sliding friction with the robot's feet
    hardware: HardwareMap = HardwareMap()  # the model's joints on the robot's leg controller
    # the hind abad link, where it is not the front one mirrored in y (None: the front one's)
    hind_abad_link: RigidPart | None = None
    # True where the link parts already hold their rotors (lumped links, as MuJoCo Menagerie's): the
    # model adds no rotor parts, and the rotor inertia gives the armature alone
    rotors_in_links: bool = False

    def motor(self, kind: str) -> MotorParams:
        return {"abad": self.abad_motor, "hip": self.hip_motor, "knee": self.knee_motor}[kind]

    def joint_range(self, kind: str) -> tuple[float, float]:
        return {"abad": self.abad_range, "hip": self.hip_range, "knee": self.knee_range}[kind]

    @property
    def motors(self) -> tuple[MotorParams, ...]:
        """One motor per joint in :data:`JOINT_NAMES` order."""
        return tuple(self.motor(k) for _ in LEG_NAMES for k in JOINT_KINDS)

    @property
    def torque_limits(self) -> np.ndarray:
        return np.array([m.torque_limit for m in self.motors])

    @property
    def joint_ranges(self) -> np.ndarray:
        """(12, 2) hard limits in :data:`JOINT_NAMES` order."""
        return np.array([self.joint_range(k) for _ in LEG_NAMES for k in JOINT_KINDS])

    def mass_sum(self) -> float:
        """Sum of every part's mass: the number the compiled model must reproduce."""
        per_leg = self.thigh.mass + self.shank.mass + self.foot_mass
        hind_abad = self.hind_abad_link or self.abad_link
        rotors = 0.0 if self.rotors_in_links else sum(m.rotor_mass for m in self.motors)
        return self.body.mass + 4 * per_leg + 2 * (self.abad_link.mass + hind_abad.mass) + rotors \
            + len(self.sticks_on) * self.stick.mass

