"""The simulator as a controller meets it: physics plus a reality-gap profile in between.

A :class:`SimRobot` holds a :class:`~arrl.sim.simulator.Simulator` and one episode's
:class:`~arrl.sim.profiles.ProfileDraw`. The draw's physical axes (masses, CoM, damping,
dry friction, torque limits, ground friction and softness) are written into the compiled model;
its gain mismatch scales the PD gains the leg controller really applies; its sensor axes act
on everything that reads the robot:

- :meth:`read_state`: IMU bias and noise on roll, pitch, yaw and the angular rate, encoder
  offsets and noise on the joint angles;
- :meth:`send`: joint targets are met by joints whose encoders read ``q + offset``, so the
  physical joint settles at ``q_des - offset``; with a latency of k policy steps the command
  sent now, its gains with it, is executed k steps later (the robot holds its earlier commands
  meanwhile);
- a push: a force of ``push_impulse / PUSH_SECONDS`` on the torso, horizontal, in the draw's
  direction, over the commands that start in ``[push_time, push_time + PUSH_SECONDS)`` after
  the episode's first command.

The base controller's PD and gait and the policy therefore see the same corrupted state, as
on the real robot (paper section III-E). Rewards and falls are judged on :meth:`true_state`.
A :class:`SimRobot` is a :class:`~arrl.model.interface.Robot` (:meth:`read`, :meth:`send`), so
every controller drives it as it drives the plain simulator or the LCM bridge.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from arrl.model.interface import LegCommand, RobotReading, RobotState
from arrl.model.builder import ModelOptions
from arrl.model.params import RobotParams
from arrl.sim.profiles import PUSH_SECONDS, ModelPerturber, Profile, ProfileDraw, get_profile
from arrl.sim.simulator import Simulator
from arrl.robots import DEFAULT_PARAMS


class SimRobot:
    """The simulated robot under a reality-gap profile (``"nominal"``: the plain simulator).

    Args:
        params: the robot's parameter set.
        options: timestep, integrator and the default position-mode gains.
        profile: a :class:`Profile` or its name (``"nominal"``, ``"randomised:0.1"``, a fixed
            evaluation profile of ``arrl/sim/profiles.toml``).

    Call :meth:`new_episode` before each episode: it draws the profile (nothing is drawn for
    the nominal profile, so its episodes consume no randomness) and applies it.
    """

    def __init__(self, params: RobotParams = DEFAULT_PARAMS, options: ModelOptions = ModelOptions(),
                 profile: Profile | str = "nominal"):
        self.sim = Simulator(params, options)
        self.profile = get_profile(profile) if isinstance(profile, str) else profile
        self._n_bodies = self.sim.model.nbody - 1  # robot bodies, the world excluded
        self._perturber = ModelPerturber(self.sim.model)
        self._noise_rng = np.random.default_rng(0)
        self._queue: deque = deque()
        self._commanded_gains: tuple[np.ndarray, np.ndarray] | None = None
        self._commanded_bytes: tuple[bytes, bytes] | None = None  # the gains above, to compare a command's fast
        # (kp, kd) the commanded gains become in the joints, and those the joints apply now: with
        # latency a command's gains reach the joints with its targets, k steps after it was sent
        self._applied_gains = self._gains_in_joints = self.sim.gains
        self._set_draw(ProfileDraw.identity(self._n_bodies))
        self._start_episode()

    @property
    def params(self) -> RobotParams:
        return self.sim.params

    @property
    def dt(self) -> float:
        return self.sim.dt

    @property
    def options(self) -> ModelOptions:
        return self.sim.options

    @property
    def support(self):
        """The floor contacts' support polygon (the transitions' checks): the simulator's."""
        return self.sim.support

    @property
    def is_nominal(self) -> bool:
        """Every axis of the profile is its identity: nothing to draw."""
        return self.profile.is_nominal

    @property
    def latency_steps(self) -> int:
        return self._latency_steps

    @property
    def ground_friction(self) -> float:
        """This episode's floor friction: the draw's, else the model's (on a randomised robot the
        axis that decides most falls, ``arrl evaluate``)."""
        return float(self.params.ground_friction if self.draw.ground_friction is None else self.draw.ground_friction)

    # --- episodes -------------------------------------------------------------------------
    def new_episode(self, rng: np.random.Generator) -> ProfileDraw:
        """Draw this episode's robot from ``rng`` and apply it (the nominal profile draws nothing)."""
        if not self.is_nominal:
            self._set_draw(self.profile.draw(rng, self._n_bodies))
            self._perturber.apply(self.draw)
            self._noise_rng = np.random.default_rng(rng.integers(2**63))
        self._start_episode()
        return self.draw

    def use_draw(self, draw: ProfileDraw, noise_seed: int = 0) -> None:
        """Apply a given draw (tests, replaying an episode's robot)."""
        self._set_draw(draw)
        self._perturber.apply(draw)
        self._noise_rng = np.random.default_rng(noise_seed)
        self._start_episode()

    def _start_episode(self) -> None:
        """No delayed command pending, no push on the torso, the push's clock at 0."""
        self._queue.clear()
        self._ticks_sent = 0  # since the episode's first command
        self.sim.data.xfrc_applied[self.sim.trunk_id] = 0.0

    def _set_draw(self, draw: ProfileDraw) -> None:
        self.draw = draw
        # what every read and send asks of the draw, answered once per episode
        self._latency_steps = int(draw.latency_steps)
        self._sensor_error = draw.has_sensor_error
        self._encoder_offset = draw.encoder_offset if draw.encoder_offset.any() else None
        self._push_ticks = None
        if draw.push_impulse > 0:
            start = int(round(draw.push_time / self.sim.dt))
            self._push_ticks = (start, start + max(1, int(round(PUSH_SECONDS / self.sim.dt))))
            force = draw.push_impulse / PUSH_SECONDS
            self._push_force = force * np.array([np.cos(draw.push_direction), np.sin(draw.push_direction), 0.0])

    # --- the leg-controller interface -------------------------------------------------------
    def set_gains(self, kp, kd) -> None:
        """Commanded PD gains; the joints apply them times the draw's gain mismatch, from now on."""
        self._command_gains(kp, kd)
        self._apply_gains(self._applied_gains)

    def _command_gains(self, kp, kd) -> None:
        """Record commanded gains and what the joints make of them, without applying them yet."""
        kp, kd = np.asarray(kp, float), np.asarray(kd, float)
        self._commanded_gains = (np.broadcast_to(kp, (12,)).copy(), np.broadcast_to(kd, (12,)).copy())
        self._commanded_bytes = (self._commanded_gains[0].tobytes(), self._commanded_gains[1].tobytes())
        self._applied_gains = (kp * self.draw.kp_scale, kd * self.draw.kd_scale)

    def _apply_gains(self, gains) -> None:
        self.sim.set_gains(*gains)
        self._gains_in_joints = gains

    def read(self) -> RobotReading:
        """What the sensors report now (:meth:`read_state`), as a reading with that state as its estimate."""
        state = self.read_state()
        return RobotReading(state.time, state.rpy, state.omega_world, state.q, state.qd, 0.0, state)

    def send(self, command: LegCommand | np.ndarray) -> None:
        """Execute a command, one row of its joint targets per physics tick: a :class:`LegCommand`
        (its gains held from then on), or bare targets (n_ticks, 12) under the gains held.

        The targets are in encoder coordinates (what the controllers see); with latency k the
        rows executed now are those sent k steps ago (the held command before the first ones).
        """
        k = self._latency_steps
        if isinstance(command, LegCommand):
            held = self._commanded_bytes
            kp, kd = np.asarray(command.kp, float), np.asarray(command.kd, float)
            # byte-equal gains are the held ones (a robot's leg controller takes gains as sent)
            if held is None or kp.shape != (12,) or kp.tobytes() != held[0] or kd.shape != (12,) or kd.tobytes() != held[1]:
                # with latency the new gains travel with their command: they reach the joints with it
                self._command_gains(kp, kd) if k else self.set_gains(kp, kd)
            targets, qd_des, tau_ff = command.q_des, command.qd_des, command.tau_ff
        else:
            targets, qd_des, tau_ff = command, 0.0, 0.0
        targets = np.asarray(targets, float)
        if self._encoder_offset is not None:
            targets = targets - self._encoder_offset
        if k:
            gains = self._applied_gains
            ctrl = gains[0] * targets + gains[1] * np.asarray(qd_des) + tau_ff  # the leg controller's law
            if not self._queue:  # the robot holds its last command until the first delayed one lands
                held = np.broadcast_to(self.sim.data.ctrl[: ctrl.shape[1]], ctrl.shape).copy()
                self._queue.extend([(held, self._gains_in_joints)] * k)
            self._queue.append((ctrl, gains))
            ctrl, gains = self._queue.popleft()
            if gains is not self._gains_in_joints:
                self._apply_gains(gains)
        else:
            ctrl = self.sim.position_targets_to_ctrl(targets, qd_des, tau_ff)
        if self._push_ticks is not None:
            start, end = self._push_ticks
            pushing = start <= self._ticks_sent < end
            self.sim.data.xfrc_applied[self.sim.trunk_id, :3] = self._push_force if pushing else 0.0
        self._ticks_sent += len(ctrl)
        self.sim.step_ctrl_sequence(ctrl)

    # --- read-out ----------------------------------------------------------------------------
    def true_state(self) -> RobotState:
        """The physics as it is (rewards, falls, figures)."""
        return self.sim.state()

    def read_state(self, true: RobotState | None = None) -> RobotState:
        """What the robot's sensors report: IMU and encoders with this episode's bias and noise."""
        true = self.sim.state() if true is None else true
        if not self._sensor_error:
            return true
        d = self.draw
        rng = self._noise_rng
        imu = d.imu_bias + d.imu_noise * rng.standard_normal(6)
        rpy = true.rpy + imu[:3]
        rpy[2] = (rpy[2] + np.pi) % (2 * np.pi) - np.pi
        q = true.q + d.encoder_offset + d.encoder_noise * rng.standard_normal(true.q.shape)
        return replace(true, rpy=rpy, omega_world=true.omega_world + imu[3:], q=q)
