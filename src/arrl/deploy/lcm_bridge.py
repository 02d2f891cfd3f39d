"""The robot over LCM, in MIT Cheetah-Software's message layout (the ``lcm`` optional extra).

Who publishes what (every channel name is a field of :class:`LcmBridgeConfig`, and an option of
``arrl deploy --target lcm``):

- this bridge publishes ``leg_control_command_lcmt`` on ``arrl_leg_command``
  (:data:`COMMAND_CHANNEL`), 50 Hz. On the robot, the Cheetah-Software user controller
  ``ArrlBridge_Controller`` (``robot_side/cheetah_software/``) subscribes to it and writes each
  command to the leg controller every 500 Hz tick, holding the last one, behind safety of its own
  (docs/deployment.md). Nothing in Cheetah-Software itself listens to commands over LCM;
- Cheetah-Software's ``RobotRunner`` publishes, every tick, ``leg_control_data_lcmt`` on
  ``leg_control_data`` (joint encoders) and ``state_estimator_lcmt`` on ``state_estimator``,
  which the bridge reads, and ``leg_control_command`` (what its leg controller was told: the
  robot-side controller's output), which the bridge leaves alone.

Joint arrays are leg-major (FR, FL, RR, RL) x (abad, hip, knee), Cheetah-Software's order and
ours; angles pass through the robot's :class:`~arrl.model.params.HardwareMap` (the identity for
the Mini Cheetah). The attitude is taken from the estimator's quaternion (w, x, y, z) and turned
into the project's Y-Z-X roll/pitch/yaw (:mod:`arrl.model.attitude`): the estimator's own Z-Y-X
``rpy`` is singular near the bipedal torso's 1.27 rad pitch. Encoder calibration offsets
(``encoder_offset``) are subtracted from the measured angles and added back to the commanded ones.

Safety, on top of the controller's own checks:

- a receive thread handles messages as they come and runs the controller's guard
  (:meth:`~arrl.deploy.controller.DeployController.check`) on every new reading: a fault
  (non-finite or implausible state, |e_pitch| past its limit) publishes the damping command at
  once, from that thread, not at the next tick;
- a stream counts as fresh only when a message arrives whose bytes differ from the last one (a
  frozen driver repeating itself is as good as silent); the reading's ``age`` is that of the older
  stream; the receive thread runs the guard every ``handle_timeout_ms`` when nothing arrives, so an
  age past 100 ms turns into damping within a few ms, between the loop's ticks;
- once damping has been sent, nothing else is: :meth:`send` replaces any later command by damping.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from arrl.deploy.lcm_types import leg_control_command_lcmt, leg_control_data_lcmt, state_estimator_lcmt
from arrl.model.interface import N_JOINTS, CommandLimits, LegCommand, RobotReading, RobotState
from arrl.model.attitude import rpy_scalar
from arrl.model.params import HardwareMap, RobotParams
from arrl.robots import DEFAULT_PARAMS
from arrl.controllers.mpc.legs import LegKinematics

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=255"  # LCM's default multicast provider
COMMAND_CHANNEL = "arrl_leg_command"  # what ArrlBridge_Controller listens to
DATA_CHANNEL = "leg_control_data"  # Cheetah-Software's RobotRunner publishes these two
STATE_CHANNEL = "state_estimator"
TELEMETRY_COMMAND_CHANNEL = "leg_control_command"  # RobotRunner's record of its leg commands: read-only


@dataclass(frozen=True)
class LcmBridgeConfig:
    """Where the robot is and how its messages are read."""

    url: str = DEFAULT_URL  # LCM provider URL ("memq://" in-process for tests)
    command_channel: str = COMMAND_CHANNEL  # the bridge publishes its commands here
    data_channel: str = DATA_CHANNEL  # joint encoders, from the robot
    state_channel: str = STATE_CHANNEL  # the state estimate, from the robot
    control_period: float = 0.02  # s between commands: 50 Hz
    leg_tick: float = 0.002  # s, the robot's leg-controller tick (Cheetah-Software: 500 Hz); it holds a command's first row
    encoder_offset: tuple[float, ...] = (0.0,) * N_JOINTS  # rad, measured minus true joint angle (calibration)
    handle_timeout_ms: int = 2  # receive thread's wait per handle call


def quat_to_matrix(quat) -> list[list[float]]:
    """Rotation (body to world) of a unit quaternion (w, x, y, z), as nested lists."""
    w, x, y, z = (float(v) for v in quat)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def command_message(command: LegCommand, encoder_offset: np.ndarray, hardware: HardwareMap) -> leg_control_command_lcmt:
    """The first tick of a command in Cheetah-Software's layout and joint conventions (joint-space
    fields; Cartesian ones zero)."""
    msg = leg_control_command_lcmt()
    q_des = hardware.to_robot(command.first)
    q_des = q_des + encoder_offset if not command.damping else q_des
    msg.q_des = [float(v) for v in q_des]
    msg.qd_des = [float(v) for v in hardware.rate_to_robot(command.qd_des)]
    msg.tau_ff = [float(v) for v in hardware.rate_to_robot(command.tau_ff)]
    msg.kp_joint = [float(v) for v in command.kp]
    msg.kd_joint = [float(v) for v in command.kd]
    return msg  # f_ff, p_des, v_des and the Cartesian gains keep lcm-gen's zeros


class LcmRobot:
    """A robot (or Cheetah-Software's simulator) on an LCM bus; see the module docstring.

    Args:
        limits: the export's command limits (its damping command is what every stop sends).
        config: URL, channels, period, calibration.
        params: the robot it speaks to (kinematics, hardware map): the export's.
        lc: an existing ``lcm.LCM`` to share (a test peer on ``memq://`` must share the bus);
            None: a new one on ``config.url``.
        clock: monotonic seconds.
    """

    def __init__(self, limits: CommandLimits, config: LcmBridgeConfig = LcmBridgeConfig(), lc=None,
                 clock: Callable[[], float] = time.monotonic, params: RobotParams = DEFAULT_PARAMS):
        try:
            import lcm
        except ImportError:
            raise ValueError("the LCM bridge needs the lcm package: pip install 'arrl[lcm]'") from None
        channels = (config.command_channel, config.data_channel, config.state_channel)
        if not all(isinstance(c, str) and c for c in channels) or len(set(channels)) != 3:
            raise ValueError(f"the command, data and state channels must be three different names, got {channels}")
        if config.command_channel == TELEMETRY_COMMAND_CHANNEL:
            raise ValueError(f"command channel {TELEMETRY_COMMAND_CHANNEL!r} is Cheetah-Software's telemetry of its own "
                             f"commands, nothing carries it out; use the robot-side controller's {COMMAND_CHANNEL!r}")
        offset = np.asarray(config.encoder_offset, float)
        if offset.shape != (N_JOINTS,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"encoder_offset must be {N_JOINTS} finite numbers")
        self.config = config
        self.limits = limits
        self.control_period = config.control_period
        self.dt = config.leg_tick
        self.params = params

        self._legs = LegKinematics(self.params)
        self.clock = clock
        try:
            self.lc = lc if lc is not None else lcm.LCM(config.url)
        except Exception as error:  # lcm raises RuntimeError / IOError for a bad URL
            raise ValueError(f"cannot open LCM at {config.url!r}: {error}") from None
        self._offset = offset
        self._lock = threading.RLock()
        self._data = self._state = None  # decoded messages
        self._raw = {config.data_channel: None, config.state_channel: None}
        self._fresh = {config.data_channel: -np.inf, config.state_channel: -np.inf}
        self._guard: Callable | None = None
        self.fault: str | None = None
        self.sent = 0
        self.received = 0
        self._subscriptions = [self.lc.subscribe(config.data_channel, self._on_message),
                               self.lc.subscribe(config.state_channel, self._on_message)]
        self._running = True
        self._thread = threading.Thread(target=self._receive, name="lcm-bridge", daemon=True)
        self._thread.start()

    # --- receiving -----------------------------------------------------------------------
    def _receive(self) -> None:
        while self._running:
            if self.lc.handle_timeout(self.config.handle_timeout_ms) <= 0:
                self._run_guard()  # silence is news too: the guard sees the reading's age grow

    def _on_message(self, channel: str, data: bytes) -> None:
        try:
            msg = (leg_control_data_lcmt if channel == self.config.data_channel else state_estimator_lcmt).decode(data)
        except (ValueError, Exception):  # a foreign or truncated message: ignored, the stream stays stale
            return
        with self._lock:
            self.received += 1
            if data != self._raw[channel]:  # a repeated payload is no news
                self._fresh[channel] = self.clock()
                self._raw[channel] = data
            if channel == self.config.data_channel:
                self._data = msg
            else:
                self._state = msg
        self._run_guard()

    def _run_guard(self) -> None:
        guard = self._guard
        if guard is not None and self.fault is None:
            reading = self.read()
            reason = guard(reading) if reading is not None else None
            if reason is not None:
                self.latch(reason, reading)

    # --- the Robot interface ------------------------------------------------------------------
    def read(self) -> RobotReading | None:
        """The latest reading (None until both streams have spoken)."""
        with self._lock:
            data, state = self._data, self._state
            fresh = min(self._fresh.values())
        if data is None or state is None:
            return None
        now = self.clock()
        quat = np.asarray(state.quat, float)
        norm = float(np.linalg.norm(quat)) if np.all(np.isfinite(quat)) else np.nan
        hardware = self.params.hardware
        q = hardware.from_robot(np.asarray(data.q, float) - self._offset)
        qd = hardware.rate_from_robot(np.asarray(data.qd, float))
        omega_world = np.asarray(state.omegaWorld, float)
        estimate = None
        if np.isfinite(norm) and 0.9 < norm < 1.1:
            rot = np.array(quat_to_matrix(quat / norm))
            rpy = np.array(rpy_scalar(rot.tolist()))
            estimate = self._estimate(now, state, data, quat / norm, rot, rpy, omega_world, q, qd)
        else:  # not a rotation: the reading is implausible, the controller's check damps
            rpy = np.full(3, np.nan)
        return RobotReading(time=now, rpy=rpy, omega_world=omega_world, q=q, qd=qd, age=now - fresh,
                            estimate=estimate)

    def _estimate(self, now, state, data, quat, rot, rpy, omega_world, q, qd) -> RobotState:
        """The state estimator's full state (Cheetah-Software's ``state_estimator_lcmt``: position,
        velocity, attitude, rates) with the feet from the leg kinematics; no contacts, no falls."""
        base_pos = np.asarray(state.p, float)
        feet = base_pos + self._legs.foot_positions(q.reshape(4, 3)) @ rot.T
        values = (base_pos, np.asarray(state.vWorld, float), omega_world, np.asarray(state.omegaBody, float), q, qd)
        return RobotState(now, base_pos, np.asarray(quat, float), rot, rpy, values[1], omega_world, values[3], q, qd,
                          self.params.hardware.rate_from_robot(np.asarray(data.tau_est, float)), feet, None, None, False,
                          bool(all(np.all(np.isfinite(v)) for v in values)))

    def set_guard(self, guard: Callable[[RobotReading], str | None]) -> None:
        """Run ``guard`` on every new reading from now on; a reason it returns latches damping."""
        with self._lock:
            self._guard = guard

    def latch(self, reason: str, reading: RobotReading | None = None) -> None:
        """Damping now and from now on (any thread)."""
        with self._lock:
            if self.fault is None:
                self.fault = reason
            self._publish(self.limits.damping(1, None if reading is None else reading.q))

    def emergency_stop(self, reason: str = "emergency stop request") -> None:
        self.latch(reason, self.read())

    def send(self, command: LegCommand) -> None:
        with self._lock:
            if self.fault is not None and not command.damping:
                command = self.limits.damping(1, None)
            self._publish(command)

    def _publish(self, command: LegCommand) -> None:
        msg = command_message(command, self._offset, self.params.hardware)
        self.lc.publish(self.config.command_channel, msg.encode())
        self.sent += 1

    def close(self) -> None:
        """Damping (if this bridge ever commanded the robot), then stop listening (the bus itself is
        left open when it was given)."""
        if not self._running:
            return
        if self.sent:
            self.latch(self.fault or "closed")
        self._running = False
        self._thread.join(timeout=1.0)
        for _ in range(64):  # deliver what is queued (an in-process memq:// bus delivers on handle only)
            if self.lc.handle_timeout(0) <= 0:
                break
        for subscription in self._subscriptions:
            self.lc.unsubscribe(subscription)
