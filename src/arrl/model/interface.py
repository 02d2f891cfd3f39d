"""The one robot interface every controller drives, and the limits every deployed command is held to.

A :class:`Robot` gives a :class:`RobotReading` (torso attitude and rate, joint encoders, the
reading's age, and where the robot has one, its full state estimate) and takes a
:class:`LegCommand`: per joint the leg-controller law of MIT Cheetah-Software,
``tau = kp (q_des - q) + kd (qd_des - qd) + tau_ff``. ``q_des`` has one row per leg-controller
tick (``Robot.dt``): the simulator plays them tick by tick, the LCM bridge sends the first (the
robot's leg controller holds it).

Convex MPC, both transitions, the bipedal walking controller and its graceful stop
(:mod:`arrl.modes`) all run on this interface alone, so the mode machine that switches between
them (:mod:`arrl.modes.machine`) runs the same on :class:`~arrl.sim.simulator.Simulator`, on the
profiled :class:`~arrl.sim.sim_robot.SimRobot` and over LCM (:mod:`arrl.deploy.lcm_bridge`).

:class:`CommandLimits` clips a command before it is sent: q_des into the hard joint ranges, and
into the band where the PD torque at the measured state stays within the torque limits;
tau_ff into the torque limits; gains non-negative and bounded. A command it cannot make safe
(no q_des meets both bands) is replaced by the zero-torque damping command
(:meth:`CommandLimits.damping`: kp = 0, tau_ff = 0, kd > 0), which is also what every safety
stop sends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:  # the interface itself needs neither MuJoCo nor the simulator
    from arrl.model.params import RobotParams

N_JOINTS = 12


@dataclass
class RobotState:
    """The robot's full state at one instant, as the controllers read it (a reading's estimate).
    World frame unless named otherwise; fields a robot cannot know are None (the LCM bridge's contacts)."""

    time: float
    base_pos: np.ndarray  # torso centre (3,)
    base_quat: np.ndarray  # (w, x, y, z)
    base_rot: np.ndarray  # (3, 3) body-to-world
    rpy: np.ndarray  # (roll, pitch, yaw), Y-Z-X, pitch nose-up positive (arrl.model.attitude)
    base_vel: np.ndarray  # linear velocity of the torso centre (3,)
    omega_world: np.ndarray  # angular velocity (3,)
    omega_body: np.ndarray  # angular velocity in the body frame (3,)
    q: np.ndarray  # joint angles (12,), JOINT_NAMES order
    qd: np.ndarray  # joint speeds (12,)
    tau: np.ndarray  # joint torques applied in the last tick (12,)
    foot_pos: np.ndarray  # foot centres (4, 3), LEG_NAMES order
    foot_contact: np.ndarray | None  # (4,) bool
    stick_contact: np.ndarray | None  # (2,) bool, hind legs RR, RL
    fallen: bool  # body, abad, thigh or knee on the floor (False where the robot cannot tell)
    finite: bool  # every value finite (the simulator: no NaN, no MuJoCo divergence reset)
    # (12,) the joints' gravity and velocity-product torques from the robot's model, as the last
    # tick computed them (convex MPC compensates them); None: a robot without the model's view
    bias_torque: np.ndarray | None = None

    @property
    def height(self) -> float:
        return float(self.base_pos[2])

    @property
    def roll(self) -> float:
        return float(self.rpy[0])

    @property
    def pitch(self) -> float:
        return float(self.rpy[1])

    @property
    def yaw(self) -> float:
        return float(self.rpy[2])


@dataclass
class RobotReading:
    """What the robot's sensors say, at one instant (world frame; the project's Y-Z-X attitude,
    pitch nose-up positive: :mod:`arrl.model.attitude`)."""

    time: float  # s, the robot's clock
    rpy: np.ndarray  # (3,) roll, pitch, yaw, rad
    omega_world: np.ndarray  # (3,) angular velocity, rad/s
    q: np.ndarray  # (12,) joint angles (encoders), rad
    qd: np.ndarray  # (12,) joint speeds, rad/s
    age: float = 0.0  # s since the older of the reading's sources last refreshed (0 on the simulator)
    # the full state (base pose and velocity, feet, contacts) where the robot estimates it, in the
    # same sensor frame as the fields above; what convex MPC and the transitions' checks need. None:
    # the robot reports attitude and encoders only (the bipedal walking controller needs no more)
    estimate: RobotState | None = None


@dataclass
class LegCommand:
    """One control period's leg-controller command (JOINT_NAMES order)."""

    q_des: np.ndarray  # (n_ticks, 12) rad, one row per leg-controller tick
    kp: np.ndarray  # (12,) N m/rad
    kd: np.ndarray  # (12,) N m s/rad
    qd_des: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))  # (12,) rad/s
    tau_ff: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))  # (12,) N m
    damping: bool = False  # the zero-torque damping command of a safety stop

    @property
    def first(self) -> np.ndarray:
        return self.q_des[0]


class Robot(Protocol):
    """A robot as every controller meets it: the simulator, a profiled simulator, the LCM bridge."""

    params: "RobotParams"  # the robot's description (kinematics, joint and torque limits)
    dt: float  # s per leg-controller tick: one row of LegCommand.q_des

    def read(self) -> RobotReading:
        """The latest reading (non-blocking)."""

    def send(self, command: LegCommand) -> None:
        """Carry out a command: each row of ``q_des`` for one tick (a real robot holds the first)."""


class RealtimeRobot(Robot, Protocol):
    """A robot that lives in wall-clock time (:func:`arrl.deploy.loop.run_realtime`)."""

    control_period: float  # s between commands (0.02: 50 Hz)

    def close(self) -> None:
        """Leave the robot safe (the LCM bridge sends damping) and free resources."""


@dataclass(frozen=True)
class CommandLimits:
    """The limits every command is clipped into before it reaches a robot.

    joint_limits: (12, 2) hard joint ranges, rad; torque_limits: (12,) N m;
    max_kp, max_kd: bounds of the joint gains; damping_kd: kd of the damping command.
    """

    joint_limits: np.ndarray
    torque_limits: np.ndarray
    max_kp: float = 200.0  # N m/rad
    max_kd: float = 10.0  # N m s/rad
    damping_kd: float = 1.0  # N m s/rad: the damping command's tau = -kd qd

    @classmethod
    def from_spec(cls, spec, params: "RobotParams", damping_kd: float = 1.0) -> "CommandLimits":
        """An export's limits intersected with the robot's own (``params``): never wider than the robot's,
        whatever the export says."""
        joints = np.asarray(spec.joint_limits, float)
        hard = params.joint_ranges
        low, high = np.maximum(joints[:, 0], hard[:, 0]), np.minimum(joints[:, 1], hard[:, 1])
        torques = np.minimum(np.asarray(spec.torque_limits, float), params.torque_limits)
        if not (np.all(np.isfinite(low)) and np.all(low < high) and np.all(np.isfinite(torques)) and np.all(torques > 0)):
            raise ValueError("the export's joint or torque limits leave no command within the robot's")
        return cls(np.stack([low, high], axis=1), torques, damping_kd=damping_kd)

    def damping(self, n_ticks: int = 1, q: np.ndarray | None = None) -> LegCommand:
        """Zero-torque damping: kp 0, tau_ff 0, kd ``damping_kd``; q_des the (clipped) measured angles."""
        q_des = np.zeros(N_JOINTS) if q is None or not np.all(np.isfinite(q)) else np.asarray(q, float)
        q_des = np.clip(q_des, self.joint_limits[:, 0], self.joint_limits[:, 1])
        return LegCommand(np.tile(q_des, (n_ticks, 1)), np.zeros(N_JOINTS), np.full(N_JOINTS, self.damping_kd),
                          damping=True)

    def clip(self, command: LegCommand, reading: RobotReading) -> tuple[LegCommand, int]:
        """The command clipped into the limits at ``reading``, and how many joint values were moved.

        Returns the damping command (and -1) where no safe command exists: a non-finite field, or
        joints whose torque band and joint range do not overlap.
        """
        tau_max = self.torque_limits
        fields_ = (command.q_des, command.kp, command.kd, command.qd_des, command.tau_ff, reading.q, reading.qd)
        if not all(np.all(np.isfinite(f)) for f in fields_):
            return self.damping(len(command.q_des), reading.q), -1
        kp = np.clip(command.kp, 0.0, self.max_kp)
        kd = np.clip(command.kd, 0.0, self.max_kd)
        tau_ff = np.clip(command.tau_ff, -tau_max, tau_max)
        # the PD torque at the measured state within +-tau_max: kp (q_des - q) in [-tau_max, tau_max] - pd_rest
        rest = kd * (command.qd_des - reading.qd) + tau_ff
        low, high = self.joint_limits[:, 0].copy(), self.joint_limits[:, 1].copy()
        stiff = kp > 0
        low[stiff] = np.maximum(low[stiff], reading.q[stiff] + (-tau_max[stiff] - rest[stiff]) / kp[stiff])
        high[stiff] = np.minimum(high[stiff], reading.q[stiff] + (tau_max[stiff] - rest[stiff]) / kp[stiff])
        if np.any(low > high) or np.any(np.abs(rest[~stiff]) > tau_max[~stiff]):
            return self.damping(len(command.q_des), reading.q), -1
        q_des = np.clip(command.q_des, low, high)
        moved = int(np.count_nonzero(q_des != command.q_des)) + int(np.count_nonzero(kp != command.kp)) \
            + int(np.count_nonzero(kd != command.kd)) + int(np.count_nonzero(tau_ff != command.tau_ff))
        return LegCommand(q_des, kp, kd, command.qd_des, tau_ff, command.damping), moved
