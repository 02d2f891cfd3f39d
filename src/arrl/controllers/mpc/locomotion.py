"""Quadruped mode: convex-MPC locomotion on the robot's leg-controller interface (Di Carlo et al. 2018, convex MPC).

It drives any :class:`~arrl.model.interface.Robot` whose readings carry a full state estimate
(the simulator, a profiled simulator); its model of the robot (the single rigid body, the legs'
bias torques where the robot does not report them) is its own, built from ``robot.params``.
Every leg-controller tick (500 Hz) it advances the gait, and every ``ticks_per_mpc`` ticks it
re-solves the MPC for the stance forces. Each tick it sends one
:class:`~arrl.model.interface.LegCommand`, per leg:

- stance: ``tau_ff = J^T (-R^T f)`` (the foot pushes the ground with -f) plus the legs' own
  gravity torques, and a joint damping ``kd (qd_des - qd)`` about the joint speeds that keep
  the foot still on the floor;
- swing: PD on the joint angles of the swing curve to the Raibert foothold, with the curve's
  velocity as ``qd_des``.

Usage (the multi-modal demo drives it chunk by chunk)::

    controller = ConvexMPCLocomotion(robot)    # robot in the quadruped stance; starts in "stand"
    controller.set_command(0.5, 0.0, 0.0)      # trot at 0.5 m/s (ramped)
    controller.step(round(2.0 / robot.dt))
    controller.stop()                          # ramp to zero, trot in place, then stand
    while not controller.settled:
        controller.step(10)

Why one module: the gait clock, the MPC solve, the swing and stance laws and the stop meet in
one 500 Hz tick; their shared state is the controller's.
"""

from __future__ import annotations

import time
import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from arrl.controllers.mpc.gait import GAITS, Gait, STAND, TROT, gait_named
from arrl.controllers.mpc.legs import LegKinematics
from arrl.controllers.mpc.qp import ConvexMPC, MPCConfig, Solution
from arrl.controllers.mpc.srb import GRAVITY, SingleRigidBody, euler_zyx, skew, yaw_rotations
from arrl.controllers.mpc.swing import raibert_footholds, swing_point
from arrl.model.interface import LegCommand, Robot, RobotState
from arrl.model.builder import build_model
from arrl.model.poses import quadruped_stance
from arrl.robots import definition_of

N_LEGS = 4


@dataclass(frozen=True)
class LocomotionConfig:
    """Options of the convex-MPC locomotion controller. Gains are per joint (abad, hip, knee)."""

    mpc: MPCConfig = field(default_factory=MPCConfig)
    ticks_per_mpc: int = 13  # MPC period in physics ticks: 26 ms at 2 ms (Di Carlo et al.: 26-30 ms)
    gait_period_steps: int = 10  # trot cycle in MPC periods (Cheetah-Software: 10), 0.26 s by default
    body_height: float | None = None  # m, torso height to hold; None: the quadruped stance's
    swing_height: float = 0.07  # m, swing apex above the lift-off point
    max_position_lag: float = 0.1  # m, how far the desired position may run ahead of (or behind) the CoM
    max_yaw_lag: float = 0.2  # rad, likewise for the desired heading
    capture_gain: float = 1.0  # k of the capture-point term k sqrt(h/g)(v - v_cmd) of the foothold
    max_acceleration: float = 1.0  # m/s^2, ramp of the commanded (vx, vy)
    max_yaw_acceleration: float = 2.0  # rad/s^2, ramp of the commanded yaw rate
    swing_kp: tuple[float, float, float] = (40.0, 40.0, 40.0)  # N m/rad
    swing_kd: tuple[float, float, float] = (1.0, 1.0, 1.0)  # N m s/rad
    stance_kd: tuple[float, float, float] = (0.5, 0.5, 0.5)  # N m s/rad, damping about the no-slip speeds
    # add the legs' own gravity and velocity-product torques (MuJoCo's bias forces of the joints),
    # which J^T f leaves out: without them the feet push about 0.5 N off the planned forces
    leg_bias_compensation: bool = True
    leg_update_ticks: int = 1  # ticks between leg commands (J^T f and swing targets); 1 = 500 Hz
    max_joint_speed_target: float = 30.0  # rad/s, bound on qd_des near a singular leg
    settle_speed: float = 0.05  # m/s, |v_xy| under which a standing robot counts as settled
    settle_yaw_rate: float = 0.1  # rad/s, |omega_z| likewise
    settle_time: float = 0.3  # s the robot must stand still to be settled
    # s, time constant of the low-pass of |yaw rate| that the settle test also reads: a noisy gyro
    # (the sensor_lag profile: yaw-rate noise of 0.11 rad/s) never reads still sample by sample
    settle_filter_s: float = 0.2
    stop_speed: float = 0.1  # m/s, |v_xy| under which a stopping trot may put all feet down
    # per moving gait (a name of GAITS), the fields it runs with instead of these: LocomotionConfig
    # fields, "mpc" a table of MPCConfig fields (Cheetah-Software tunes its horizon, weights and swing
    # per gait too). The MPC period and the settle and stop tests stay the robot's: a change of gait
    # in motion keeps the MPC's clock.
    gait_settings: dict = field(default_factory=dict, hash=False)

    def __post_init__(self):
        if self.ticks_per_mpc < 1 or self.gait_period_steps < 2 or self.gait_period_steps % 2:
            raise ValueError("ticks_per_mpc must be >= 1 and gait_period_steps an even number >= 2")
        if self.leg_update_ticks < 1:
            raise ValueError(f"leg_update_ticks must be >= 1, got {self.leg_update_ticks}")
        if self.body_height is not None and not 0.1 < self.body_height < 0.4:
            raise ValueError(f"body_height must be in (0.1, 0.4) m, got {self.body_height}")
        if not self.settle_filter_s > 0:
            raise ValueError(f"settle_filter_s must be positive, got {self.settle_filter_s}")
        if not self.max_acceleration > 0 or not self.max_yaw_acceleration > 0:
            raise ValueError("command accelerations must be positive")
        for name in ("swing_kp", "swing_kd", "stance_kd"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0:
                raise ValueError(f"{name} needs three non-negative gains (abad, hip, knee)")
        for gait, own in self.gait_settings.items():
            if gait not in GAITS:
                raise ValueError(f"gait_settings: unknown gait {gait!r}; known: {', '.join(GAITS)}")
            fixed = sorted(set(own) & set(_ROBOT_WIDE))
            if fixed:
                raise ValueError(f"gait_settings.{gait}: {', '.join(fixed)} cannot change with the gait")
            try:
                self.for_gait(gait)
            except TypeError as error:  # an unknown field
                raise ValueError(f"gait_settings.{gait}: {error}") from None

    def for_gait(self, gait: str) -> LocomotionConfig:
        """The config the moving gait ``gait`` runs with: this one, with its ``gait_settings`` in place."""
        own = dict(self.gait_settings.get(gait, {}))
        if not own:
            return self
        mpc = dataclasses.replace(self.mpc, **own.pop("mpc", {}))
        return dataclasses.replace(self, mpc=mpc, gait_settings={}, **own)


# LocomotionConfig fields a gait's settings must leave as the robot's
_ROBOT_WIDE = ("ticks_per_mpc", "leg_update_ticks", "settle_speed", "settle_yaw_rate", "settle_time",
               "settle_filter_s", "stop_speed", "gait_settings")


class ConvexMPCLocomotion:
    """Trot or stand on a :class:`~arrl.model.interface.Robot` under convex MPC; the robot must be
    on its four feet.

    Args:
        robot: the robot, in (or near) the quadruped stance; its readings must carry an estimate.
        config: controller options; None: the robot's (``arrl/robots/<name>/robot.py``).
        gait: the gait it moves in (a name of :data:`~arrl.controllers.mpc.gait.GAITS`, or a Gait);
            :meth:`set_gait` changes it, in motion too.
    """

    def __init__(self, robot: Robot, config: LocomotionConfig | None = None, gait: Gait | str = TROT):
        config = config or definition_of(robot.params).locomotion
        self.robot, self.config = robot, config  # config: the running gait's (LocomotionConfig.for_gait)
        self._robot_config = config
        self._gait_configs: dict[str, LocomotionConfig] = {}
        self._mpcs: dict[MPCConfig, ConvexMPC] = {}
        self.dt = robot.dt
        stance = quadruped_stance(robot.params)
        self._model = build_model(robot.params)  # the controller's own model of the robot
        self._model_data: mujoco.MjData | None = None
        self.body = SingleRigidBody.from_model(self._model, stance.q)
        self.legs = LegKinematics(robot.params)
        self.mpc_dt = config.ticks_per_mpc * self.dt
        self.mpc = self._mpcs[config.mpc] = ConvexMPC(self.body, self.mpc_dt, config.mpc)
        self._stance_height = float(stance.base_pos[2])
        self.body_height = config.body_height if config.body_height is not None else self._stance_height
        self.foot_radius = robot.params.foot_radius
        self.gait: Gait = STAND
        self.period_ticks = self._cycle_ticks(STAND)  # leg-controller ticks of the current gait's cycle
        self.moving_gait: Gait = gait_named(gait)  # the gait a trot request starts (stand -> this)
        self._chosen_gait: Gait = self.moving_gait  # the caller's, which a stop's way through another leaves
        self._requested_gait: Gait | None = None  # a gait to change to, in motion, at a safe phase
        self._gains_stance = (np.zeros(3), np.asarray(config.stance_kd, float))
        self._gains_swing = (np.asarray(config.swing_kp, float), np.asarray(config.swing_kd, float))

        self.command = np.zeros(3)  # target (vx, vy, yaw rate), body frame
        self.ramped_command = np.zeros(3)  # what the MPC tracks, acceleration-limited
        self._stopping = False
        self._trot_requested = False
        self._tick = 0
        self._gait_tick = 0
        self._contact = np.ones(N_LEGS, bool)
        self._gain_mask: np.ndarray | None = None
        self._kp = self._kd = None
        self._command: LegCommand | None = None
        self._forces = np.tile([0.0, 0.0, self.body.mass * GRAVITY / N_LEGS], (N_LEGS, 1))
        state = self._estimate()
        self.time = state.time
        self._swing_start = state.foot_pos.copy()
        self._footholds = state.foot_pos.copy()
        self._hold_stand(state)
        self._still_since: float | None = None
        self._yaw_rate_filtered: float | None = None  # low-passed |yaw rate| while standing
        self.solve_times: list[float] = []  # s of wall time per MPC update (model, QP data, OSQP)
        self.osqp_times: list[float] = []  # s of OSQP's own run time per solve
        self.iterations: list[int] = []
        self.status_counts: dict[str, int] = {}
        self.last_solution: Solution | None = None

    # --- the public interface ---------------------------------------------------------
    def set_command(self, vx: float, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        """Body-frame velocity (m/s) and yaw rate (rad/s) to track; a non-zero one starts the trot."""
        command = np.array([vx, vy, yaw_rate], float)
        if not np.all(np.isfinite(command)):
            raise ValueError(f"command must be finite, got {command}")
        self.command = command
        self._stopping = False
        if np.any(command != 0):
            self.trot()

    def trot(self) -> None:
        """Trot (in place until a command says otherwise)."""
        self._stopping = False
        self._trot_requested = True
        self._still_since = None  # no longer ready for a transition

    def stop(self) -> None:
        """Ramp the command to zero, then put all feet down and stand."""
        self.command = np.zeros(3)
        self._stopping = True
        self._trot_requested = False

    @property
    def settled(self) -> bool:
        """Standing on four feet, still for ``settle_time``: ready for a transition."""
        return self._still_since is not None and self.time - self._still_since >= self.config.settle_time

    @property
    def gait_name(self) -> str:
        return self.gait.name

    def set_gait(self, gait: Gait | str) -> None:
        """Move in ``gait`` from now on: standing, at the next start; in motion, at the first MPC
        step where the swap is safe (:meth:`_swap_phase`). A stop passes through the gait's
        ``stop_via`` where it has one; the next start is in ``gait`` again."""
        gait = gait_named(gait)
        if gait is STAND:
            raise ValueError("stand is not a moving gait; stop() stands the robot")
        self._chosen_gait = gait
        if self.gait is STAND or gait is self.gait:
            self.moving_gait, self._requested_gait = gait, None
        else:
            self._requested_gait = gait

    def _config_of(self, gait: Gait) -> LocomotionConfig:
        if gait.name not in self._gait_configs:
            self._gait_configs[gait.name] = self._robot_config.for_gait(gait.name)
        return self._gait_configs[gait.name]

    def _cycle_steps(self, gait: Gait) -> int:
        return gait.period_steps or self._config_of(gait).gait_period_steps

    def _cycle_ticks(self, gait: Gait) -> int:
        return self._cycle_steps(gait) * self.config.ticks_per_mpc

    def _enter_gait(self, gait: Gait, step: int = 0) -> None:
        """Move in ``gait`` from MPC step ``step`` of its cycle on, with its settings."""
        config = self.config = self._config_of(gait)
        if config.mpc not in self._mpcs:
            self._mpcs[config.mpc] = ConvexMPC(self.body, self.mpc_dt, config.mpc)
        self.mpc = self._mpcs[config.mpc]
        self.body_height = config.body_height if config.body_height is not None else self._stance_height
        self._gains_stance = (np.zeros(3), np.asarray(config.stance_kd, float))
        self._gains_swing = (np.asarray(config.swing_kp, float), np.asarray(config.swing_kd, float))
        self.gait, self.period_ticks = gait, self._cycle_ticks(gait)
        self._gait_tick = step * self.config.ticks_per_mpc

    @property
    def swing_time(self) -> float:
        """s a foot of the moving gait is in the air."""
        return (1.0 - self.moving_gait.duty) * self._cycle_ticks(self.moving_gait) * self.dt

    @property
    def stance_time(self) -> float:
        return self.moving_gait.duty * self._cycle_ticks(self.moving_gait) * self.dt

    def step(self, n_ticks: int) -> None:
        """Advance ``n_ticks`` leg-controller ticks under control: read, command, send, per tick."""
        cfg = self.config
        for _ in range(n_ticks):
            state = self._estimate()
            self.time = state.time
            self._advance_gait(state)
            if self._tick % cfg.ticks_per_mpc == 0:
                self._mpc_update(state)
            if self._tick % cfg.leg_update_ticks == 0:
                self._command = self._command_legs(state)
            self.robot.send(self._command)  # between leg updates the last command holds
            self._tick += 1
            self._gait_tick = (self._gait_tick + 1) % self.period_ticks

    def _estimate(self) -> RobotState:
        state = self.robot.read().estimate
        if state is None:
            raise ValueError("convex MPC needs the robot's full state estimate (base pose and velocity, feet); "
                             "this robot reports attitude and joints only")
        return state

    def _bias_torques(self, state: RobotState) -> np.ndarray:
        """(4, 3) the legs' gravity and velocity-product torques: the robot's own where it reports
        them, else from the controller's model at the estimated state."""
        if state.bias_torque is not None:
            return state.bias_torque.reshape(N_LEGS, 3)
        m = self._model
        if self._model_data is None:
            self._model_data = mujoco.MjData(m)
        d = self._model_data
        d.qpos[:3], d.qpos[3:7], d.qpos[7:] = state.base_pos, state.base_quat, state.q
        d.qvel[:3], d.qvel[3:6], d.qvel[6:] = state.base_vel, state.omega_body, state.qd
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        return d.qfrc_bias[6:].reshape(N_LEGS, 3).copy()

    # --- gait ---------------------------------------------------------------------------
    @property
    def phase(self) -> float:
        return self._gait_tick / self.period_ticks

    def _advance_gait(self, state: RobotState) -> None:
        if self._tick % self.config.ticks_per_mpc == 0:
            self._switch_gait(state)
        contact = self.gait.contact(self.phase)
        lift = self._contact & ~contact
        if lift.any():
            self._swing_start[lift] = state.foot_pos[lift]
        self._contact = contact

    def _switch_gait(self, state: RobotState) -> None:
        """Gait changes happen at MPC steps: to stand at a lift-off or touch-down, from one moving
        gait to another at the first phase of the new one that is safe from here."""
        at_boundary = np.any(np.isclose(self.phase, self.gait.boundaries()))
        if self.gait is STAND and self._trot_requested:
            self._enter_gait(self.moving_gait)
            self._still_since, self._yaw_rate_filtered = None, None
        elif (self.gait is not STAND and self._stopping and at_boundary and not np.any(self.ramped_command)
              and np.hypot(*state.base_vel[:2]) < self.config.stop_speed):
            self._enter_gait(STAND)
            self.moving_gait, self._requested_gait = self._chosen_gait, None
            self._hold_stand(state)
        elif self.gait is not STAND and self._stopping and self.gait.stop_via and self._requested_gait is None:
            self._requested_gait = gait_named(self.gait.stop_via)
        elif self.gait is not STAND and self._requested_gait is not None:
            step = self._swap_phase(self._requested_gait)
            if step is not None:
                self.moving_gait, self._requested_gait = self._requested_gait, None
                self._enter_gait(self.moving_gait, step)
        if self.gait is STAND:
            cfg = self.config
            speed, yaw_rate = np.hypot(*state.base_vel[:2]), abs(state.omega_world[2])
            alpha = self.mpc_dt / (cfg.settle_filter_s + self.mpc_dt)
            filtered = yaw_rate if self._yaw_rate_filtered is None else self._yaw_rate_filtered
            self._yaw_rate_filtered = filtered = filtered + alpha * (yaw_rate - filtered)
            still = speed < cfg.settle_speed and min(yaw_rate, filtered) < cfg.settle_yaw_rate
            if not still:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = state.time

    def _swap_phase(self, new: Gait, tolerance: float = 0.25, landing: float = 0.7) -> int | None:
        """The MPC step of ``new``'s cycle to continue in from the current phase, or None (not yet).

        A leg the new gait puts in stance must be on the ground now (in stance, lifting only this
        step, or at least ``landing`` through its swing: gaits with a flight phase, such as the
        bound, never have all four feet down); a foot on the ground may start its swing at most one
        MPC step late; no fewer feet may carry the robot than do now (down to two); among the
        steps that allow it, the one whose swinging legs
        are nearest where they are in their swing, if no leg's swing jumps by more than
        ``tolerance`` of a swing."""
        old_contact, old_progress = self._contact, self.gait.swing_progress(self.phase)
        steps = self._cycle_steps(new)
        lift = 1.0 / (steps * (1.0 - new.duty))  # one MPC step, as a fraction of the new swing
        best, best_cost = None, (tolerance, np.inf)
        for k in range(steps):
            contact, progress = new.contact(k / steps), new.swing_progress(k / steps)
            if np.any(contact & ~old_contact & (old_progress > 1e-9) & (old_progress < landing)):
                continue  # a foot in mid-air would be planned on the ground
            if np.any(old_contact & ~contact & (progress > lift + 1e-9)):
                continue  # a foot on the ground would start its swing more than one MPC step late
            if contact.sum() < min(2, old_contact.sum()):
                continue  # fewer feet would carry the robot than do now
            jump = np.abs(progress - np.where(old_contact, 0.0, old_progress))[~contact]
            cost = (float(jump.max(initial=0.0)), float(jump.sum()))
            if cost <= best_cost:
                best, best_cost = k, cost
        return best

    def _hold_stand(self, state: RobotState) -> None:
        """Standing holds the CoM over the feet's centre and the current heading."""
        self._desired_xy = state.foot_pos[:, :2].mean(axis=0)
        self._desired_yaw = euler_zyx(state.base_rot)[2]

    # --- MPC ------------------------------------------------------------------------------
    def _ramp_command(self) -> None:
        cfg = self.config
        limit = self.mpc_dt * np.array([cfg.max_acceleration, cfg.max_acceleration, cfg.max_yaw_acceleration])
        self.ramped_command += np.clip(self.command - self.ramped_command, -limit, limit)

    def _mpc_update(self, state: RobotState) -> None:
        start = time.perf_counter()
        self._ramp_command()
        cfg, n = self.config, self.config.mpc.horizon
        rot = state.base_rot
        theta = euler_zyx(rot)
        com_offset = rot @ self.body.com_offset
        com = state.base_pos + com_offset
        x0 = np.concatenate([theta, com, state.omega_world, state.base_vel + np.cross(state.omega_world, com_offset)])

        # reference: from a desired pose that integrates the command (held while standing) and is
        # kept on a leash of the robot: an integral on velocity errors that cannot wind up
        t = self.mpc_dt * np.arange(1, n + 1)
        vx, vy, yaw_rate = self.ramped_command
        moving = self.gait is not STAND
        yaw_lag = np.angle(np.exp(1j * (self._desired_yaw - theta[2]))) + moving * yaw_rate * self.mpc_dt
        self._desired_yaw = theta[2] + np.clip(yaw_lag, -cfg.max_yaw_lag, cfg.max_yaw_lag)
        if moving:
            self._desired_xy = self._desired_xy + self.mpc_dt * (
                yaw_rotations(np.array([self._desired_yaw]))[0, :2, :2] @ np.array([vx, vy]))
        lag = self._desired_xy - com[:2]
        self._desired_xy = com[:2] + lag * min(1.0, cfg.max_position_lag / max(np.linalg.norm(lag), 1e-12))
        yaw = self._desired_yaw + yaw_rate * t
        velocity = yaw_rotations(yaw)[:, :2, :2] @ np.array([vx, vy])
        x_ref = np.zeros((n, 12))
        x_ref[:, 2] = yaw
        x_ref[:, 3:5] = self._desired_xy + np.cumsum(velocity * self.mpc_dt, axis=0)
        x_ref[:, 5] = self.body_height + self.body.com_offset[2]
        x_ref[:, 8] = yaw_rate
        x_ref[:, 9:11] = velocity

        # contact schedule and where each stance foot is at each step of the horizon
        phases = (self._gait_tick + cfg.ticks_per_mpc * np.arange(n)) / self.period_ticks
        contact = self.gait.contact(phases % 1.0)
        command_velocity = yaw_rotations(np.array([theta[2]]))[0, :2, :2] @ np.array([vx, vy])
        self._plan_footholds(state, theta[2], command_velocity, yaw_rate)
        feet = self._horizon_feet(state, contact, command_velocity)
        # lever arms from where the CoM will be if it moves as commanded from where it is now (not
        # from the leashed reference, which may lead it by up to max_position_lag)
        path = com + np.concatenate([np.cumsum(velocity * self.mpc_dt, axis=0), np.zeros((n, 1))], axis=1)
        path[:, 2] = x_ref[:, 5]
        feet_rel = feet - path[:, None, :]
        feet_rel[..., 2] -= self.foot_radius  # forces act at the contact point, not the foot centre

        solution = self.mpc.solve(x0, x_ref, yaw, feet_rel, contact)
        self._forces = solution.forces
        self.last_solution = solution
        self.status_counts[solution.status] = self.status_counts.get(solution.status, 0) + 1
        self.osqp_times.append(solution.osqp_time)
        self.iterations.append(solution.iterations)
        self.solve_times.append(time.perf_counter() - start)

    def _plan_footholds(self, state: RobotState, yaw: float, command_velocity: np.ndarray, yaw_rate: float) -> None:
        if self.gait.duty >= 1:
            return
        swing = ~self._contact
        progress = self.gait.swing_progress(self.phase)
        to_touchdown = (1.0 - progress) * self.swing_time
        footholds = raibert_footholds(
            state.base_pos, yaw, state.base_vel[:2], command_velocity, yaw_rate, self.legs.nominal_feet_xy,
            to_touchdown, self.stance_time, self.body_height, self.config.capture_gain, self.foot_radius,
        )
        self._footholds[swing] = footholds[swing]

    def _horizon_feet(self, state: RobotState, contact: np.ndarray, command_velocity: np.ndarray) -> np.ndarray:
        """(N, 4, 3): a stance foot stays where it is; a swinging one is at its foothold; one that
        lifts and lands again within the horizon lands a gait period's travel ahead."""
        feet = np.where(self._contact[:, None], state.foot_pos, self._footholds)
        horizon = np.repeat(feet[None], len(contact), axis=0)
        moved = self._contact & np.logical_or.accumulate(~contact, axis=0)  # in stance now, swung since
        shift = np.zeros(3)
        shift[:2] = command_velocity * self.period_ticks * self.dt
        horizon[moved] += shift
        return horizon

    # --- leg control ------------------------------------------------------------------------
    def _command_legs(self, state: RobotState) -> LegCommand:
        cfg = self.config
        rot = state.base_rot
        q = state.q.reshape(N_LEGS, 3)
        jac = self.legs.jacobians(q)
        feet_body = self.legs.foot_positions(q)
        # stance: the foot pushes the ground with -f; the joints hold it still relative to the floor
        tau = np.einsum("lij,li->lj", jac, -self._forces @ rot)
        spin = skew(state.omega_body).T  # rows @ spin = omega x rows (np.cross is 10x slower here)
        foot_velocity = -(state.base_vel @ rot) - feet_body @ spin
        q_des = q.copy()
        contact = self._contact
        if not contact.all():
            swing = ~contact
            progress = self.gait.swing_progress(self.phase)
            pos, vel = swing_point(self._swing_start, self._footholds, progress, cfg.swing_height, self.swing_time)
            pos_body = (pos - state.base_pos) @ rot
            vel_body = (vel - state.base_vel) @ rot - pos_body @ spin
            q_des[swing] = self.legs.inverse(pos_body)[swing]
            foot_velocity[swing] = vel_body[swing]
            tau[swing] = 0.0
        if cfg.leg_bias_compensation:
            tau += self._bias_torques(state)
        qd_des = np.linalg.solve(jac, foot_velocity[..., None])[..., 0]
        np.clip(qd_des, -cfg.max_joint_speed_target, cfg.max_joint_speed_target, out=qd_des)
        if self._gain_mask is None or np.any(self._gain_mask != contact):
            self._gain_mask = contact.copy()
            self._kp = np.where(contact[:, None], self._gains_stance[0], self._gains_swing[0]).ravel()
            self._kd = np.where(contact[:, None], self._gains_stance[1], self._gains_swing[1]).ravel()
        return LegCommand(q_des.reshape(1, -1), self._kp, self._kd, qd_des.ravel(), tau.ravel())

