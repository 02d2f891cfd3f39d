"""Bipedal walking mode: pi_theta' plus the policy's residual, one control step at a time.

:class:`WalkController` is the one bipedal walking controller of the project: the training env
(:class:`~arrl.envs.bipedal.BipedalWalkEnv`), the multi-modal run (:mod:`arrl.modes.machine`)
and the deployment runtime (:class:`~arrl.deploy.controller.DeployController`) all step it. Per
control step it turns a :class:`~arrl.model.interface.RobotReading` and the policy's action into
the joint targets of the step (one row per leg-controller tick):

    a (clipped to [-1, 1]) -> residual weight x a -> the residual in its form (paper section
    III-C) -> base controller pi_theta' (section III-B: gait with A x amplitude weight, front PD
    gains x PD weight) -> joint targets

The weights come from a :class:`~arrl.modes.progressive.DeploymentSchedule`: all 1 for direct
deployment (and training), ramped for progressive deployment (eqs. 8-9); :meth:`request_stop`
starts the graceful stop (section III-E), after which the robot stands on the stance targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrl.controllers.base_controller import (
    DEFAULT_THETA_RANGES,
    STATE_JOINT_INDEX,
    THETA_NAMES,
    BaseController,
    BaseControllerConfig,
    as_theta,
)
from arrl.modes.progressive import DeploymentSchedule, ProgressiveConfig, RampedGait, Weights
from arrl.model.attitude import rpy_rates_scalar
from arrl.model.interface import LegCommand
from arrl.model.params import RobotParams

RESIDUAL_FORMS = ("additive", "integrated")
N_ACTION = 8  # FR, FL abduction, the four hips, RR, RL knee (the state's joints)


@dataclass(frozen=True)
class ResidualConfig:
    """How the policy's action reaches the joints (paper section III-C); the env's and an export's fields.

    form: "additive" (the paper's a' = pi + pi_theta': this step's residual on this step's
        targets, nothing carried over) or "integrated" (the original code: the front residual joins
        the front PD increment, the hind one moves an offset, offset += k_o a, clipped).
    """

    scale: float  # weight of the policy in a'
    form: str  # "additive" or "integrated"
    front_action_gain: float  # k_a, rad per unit action on a front joint
    hind_action_gain: float  # k_h, rad per unit action on a hind target (additive form)
    hind_offset_gain: float  # k_o, rad per unit action added to a hind offset each step (integrated form)
    hind_offset_limit: float  # rad, bound of the hind offsets (integrated form)

    def __post_init__(self):
        if self.form not in RESIDUAL_FORMS:
            raise ValueError(f"residual_form must be one of {', '.join(RESIDUAL_FORMS)}, got {self.form!r}")

    @classmethod
    def of(cls, settings, scale: float) -> "ResidualConfig":
        """From any record with the env's field names (a BipedalWalkConfig, a DeploySpec)."""
        return cls(float(scale), settings.residual_form, settings.front_action_gain, settings.hind_action_gain,
                   settings.hind_offset_gain, settings.hind_offset_limit)


class _RampedBaseController(BaseController):
    """pi_theta' whose gait generator draws amplitude ``fraction * A`` (progressive deployment)."""

    def __init__(self, gait, theta, config, params, dt, ranges):
        super().__init__(gait, theta, config, params, dt, ranges)
        if self._gait is not None:
            self._gait = RampedGait(self.gait, self.geometry, dt, config.omega_min, stance=self._hind_stance)


class WalkController:
    """The bipedal walking controller (see the module docstring).

    Args:
        gait: the base controller's gait; None: no base controller (pure RL, theta' all zero).
        theta: theta' of the next :meth:`start` (THETA_NAMES order or a mapping).
        residual: how the action reaches the joints.
        controller: stance and front-leg options of pi_theta'.
        params: the robot.
        dt: s per leg-controller tick; ``ticks_per_step`` ticks make one control step.
        kp, kd: position-mode joint gains of every joint.
        observation_low, observation_high: bounds the observation is clipped to.
        observe_gait_state: the observation carries the hind offsets and the gait clock.
        progressive: None for direct deployment, else the ramps of paper eqs. 8-9.
        stop_seconds: s of the graceful stop.
        theta_ranges: the name of the ranges theta' lives in (the paper's by default).
    """

    def __init__(self, gait: str | None, theta, residual: ResidualConfig, controller: BaseControllerConfig,
                 params: RobotParams, dt: float, ticks_per_step: int, kp: float, kd: float,
                 observation_low, observation_high, observe_gait_state: bool = False,
                 progressive: ProgressiveConfig | None = None, stop_seconds: float = 2.0, base_controller: bool = True,
                 theta_ranges: str = DEFAULT_THETA_RANGES):
        self.base = _RampedBaseController(gait if base_controller else None, None, controller, params, dt, theta_ranges)
        self.gait = self.base.gait
        self.residual = residual
        self.ticks_per_step = int(ticks_per_step)
        self.step_s = self.ticks_per_step * dt
        self.kp = np.full(12, float(kp))
        self.kd = np.full(12, float(kd))
        self._zeros = np.zeros(12)  # qd_des and tau_ff of position mode (read-only)
        self._zeros.flags.writeable = False
        self.observe_gait_state = observe_gait_state
        self._obs_low = np.asarray(observation_low, np.float32)
        self._obs_high = np.asarray(observation_high, np.float32)
        self._stop_seconds = float(stop_seconds)
        self.schedule = DeploymentSchedule(progressive, self.step_s, stop_seconds)
        self.theta = as_theta(theta, self.gait, theta_ranges) if base_controller else np.zeros(len(THETA_NAMES))
        self._base_on = base_controller
        self._stance = self.base.stance_targets()
        self._hind_offset = np.zeros(4)
        self._pd_weight = 1.0
        self.weights = Weights()
        self.targets: np.ndarray | None = None  # the last step's joint targets (n_ticks, 12)

    # --- lifecycle -----------------------------------------------------------------------
    def set_theta(self, theta) -> None:
        """theta' from the next :meth:`start` on (ignored with the base controller off)."""
        if self._base_on:
            self.theta = as_theta(theta, self.gait, self.base.ranges)

    def set_progressive(self, progressive: ProgressiveConfig | None) -> None:
        """Direct (None) or progressive deployment from the next :meth:`start` on."""
        if progressive != self.schedule.config:
            self.schedule = DeploymentSchedule(progressive, self.step_s, self._stop_seconds)

    def start(self, pitch_ref: float) -> None:
        """Balance around ``pitch_ref`` (the pitch read when the robot stands): a fresh gait cycle,
        offsets and schedule."""
        self.base.set_theta(self.theta)
        self._pd_weight = 1.0
        self.base.reset(pitch_ref=float(pitch_ref))
        self._hind_offset[:] = 0.0
        self.schedule.reset()
        self.weights = self.schedule.weights
        self.targets = None

    def request_stop(self, seconds: float | None = None) -> None:
        """The graceful stop from the next step on, over ``seconds`` (None: this controller's
        ``stop_seconds``): gait and residual fade, then the PD balance."""
        self.schedule.stop(seconds)

    @property
    def stopping(self) -> bool:
        return self.schedule.stopping

    @property
    def stopped(self) -> bool:
        """The graceful stop has run its course: the robot holds the stance targets."""
        return self.schedule.stopped

    @property
    def pitch_ref(self) -> float:
        return self.base.pitch_ref

    @property
    def limit_hit(self) -> bool:
        """A target of the last step reached its range (the training reward's cost_l)."""
        return self.base.limit_hit

    @property
    def hind_offset(self) -> np.ndarray:
        """The integrated form's hind offsets (RR_hip, RL_hip, RR_knee, RL_knee), rad."""
        return self._hind_offset.copy()

    def stance_targets(self) -> np.ndarray:
        return self._stance.copy()

    # --- one step -------------------------------------------------------------------------
    def observation(self, reading) -> np.ndarray:
        """The policy's input: rpy, omega, the 8 joints (+ hind offsets, gait clock), clipped to its bounds."""
        parts = [reading.rpy, reading.omega_world, reading.q[STATE_JOINT_INDEX]]
        if self.observe_gait_state:
            gait = self.base.gait_generator
            phase = 2 * np.pi * gait.tick_in_cycle / max(gait.cycle_ticks, 1) if gait is not None else 0.0
            parts += [self._hind_offset, [np.sin(phase), np.cos(phase)]]
        obs = np.concatenate(parts, dtype=np.float32)
        # a NaN or inf anywhere makes the sum non-finite (one pass, not two; on Python floats, a
        # fraction of a NumPy reduction's cost)
        if not math.isfinite(sum(obs.tolist())):
            obs = np.nan_to_num(obs, nan=0.0)
        return np.minimum(np.maximum(obs, self._obs_low, out=obs), self._obs_high, out=obs)

    def step(self, reading, action) -> tuple[np.ndarray, np.ndarray]:
        """This step's joint targets (n_ticks, 12) from its reading and the policy's action, and the
        action as clipped to [-1, 1] (8,). :attr:`executed_action` is what reached the joints."""
        schedule = self.schedule
        if schedule.config is None and not schedule.stopping:  # direct: every weight 1, no gate to feed
            weights = self.weights = schedule.update(0.0, 0.0)
        else:
            e_pitch = self.base.pitch_ref - float(reading.rpy[1])
            _, pitch_rate, _ = rpy_rates_scalar(reading.omega_world, reading.rpy)
            weights = self.weights = schedule.update(e_pitch, -pitch_rate)
        values = np.asarray(action, float).reshape(-1).tolist()
        if len(values) > N_ACTION:
            raise ValueError(f"an action has at most {N_ACTION} entries, got {len(values)}")
        values += [0.0] * (N_ACTION - len(values))  # hind_hips_only: the hind knees get no residual
        # clipped and weighted on Python floats: np.clip's numbers (NaN stays NaN) for a fraction of its cost
        a = [-1.0 if v < -1.0 else 1.0 if v > 1.0 else v for v in values]
        executed = a if weights.residual == 1.0 else [v * weights.residual for v in a]
        self.executed_action = np.array(executed)
        self.targets = self._base_targets(reading, executed, weights)
        return self.targets, np.array(a)

    def command(self, targets: np.ndarray) -> LegCommand:
        """Targets as the leg-controller command of position mode."""
        return LegCommand(targets, self.kp, self.kd, self._zeros, self._zeros)

    def _base_targets(self, reading, a: list[float], weights) -> np.ndarray:
        base = self.base
        gait = base.gait_generator
        if gait is not None:
            gait.fraction = weights.amplitude
            ramping_dx = self.schedule.config is not None and self.schedule.config.ramp_step_length
            gait.stance_blend = weights.amplitude if self.schedule.stopping or ramping_dx else 1.0
        if weights.pd != self._pd_weight:  # PD gains act at once; A, omega and dx keep their cycle
            theta = self.theta.copy()
            theta[2:6] *= weights.pd
            base.set_theta(theta)
            self._pd_weight = weights.pd
        targets = self._residual_targets(reading, a, weights)
        if self.schedule.stopping:  # the front legs' accumulated PD offset fades with the PD weight too
            targets[:, :6] = self._stance[:6] + weights.pd * (targets[:, :6] - self._stance[:6])
        return targets

    def _residual_targets(self, reading, a: list[float], weights) -> np.ndarray:
        r, base = self.residual, self.base
        k_front = r.scale * r.front_action_gain
        front = [k_front * v for v in a[:4]]
        if r.form == "additive":
            k_hind = r.scale * r.hind_action_gain
            return base.step(reading, self.ticks_per_step, hind_offset=[k_hind * v for v in a[4:]], front_target=front)
        offset = self._hind_offset + r.scale * r.hind_offset_gain * np.array(a[4:])
        self._hind_offset = np.minimum(np.maximum(offset, -r.hind_offset_limit), r.hind_offset_limit)
        # the offsets integrate past residuals: a graceful stop fades them with the residual's weight
        fade = weights.residual if self.schedule.stopping else 1.0
        return base.step(reading, self.ticks_per_step, front, self._hind_offset * fade if fade != 1.0 else self._hind_offset)
