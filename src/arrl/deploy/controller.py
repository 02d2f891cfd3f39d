"""The deployed controller: pi_theta' plus the policy's residual, under the deployment schedule.

:class:`DeployController` rebuilds, from a :class:`~arrl.deploy.spec.DeploySpec`, the controller
the policy was trained with (the base controller of paper section III-B, the residual in its
additive or integrated form, section III-C) and turns one :class:`~arrl.model.interface.RobotReading`
per control step into one :class:`~arrl.model.interface.LegCommand`:

    observation -> policy -> a (clipped to [-1, 1]) -> residual weight x a -> base controller
    (gait with A x amplitude weight, PD gains x pd weight) -> joint targets -> limits -> command

Safety stops (:class:`SafetyConfig`) are checked on every reading, before anything is computed:

- a reading that is not finite or not plausible (angles past pi, joints past their hard range by
  ``joint_margin``, rates past ``max_rate``), older than ``silence_timeout_s``, or with
  |e_pitch| past ``pitch_error_limit``: the zero-torque damping command, from then on;
- |e_pitch| past ``stop_pitch_error``, a stop request, or ``time_limit_s``: the graceful stop
  (:mod:`arrl.modes.progressive`), then the stance, and the run ends.

The same code runs on the simulator and over LCM (:mod:`arrl.deploy.loop`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.deploy.spec import DeploySpec
from arrl.modes.progressive import ProgressiveConfig
from arrl.modes.walk import ResidualConfig, WalkController
from arrl.model.interface import CommandLimits, LegCommand, RobotReading
from arrl.robots import robot_params

Policy = Callable[[np.ndarray], np.ndarray]
MAX_RATE = 100.0  # rad/s, the observation's bound on the angular rate: past it a reading is implausible


@dataclass(frozen=True)
class SafetyConfig:
    """When the runtime stops, and how (see the module docstring)."""

    pitch_error_limit: float = 0.65  # rad: damping at once (the fall criterion of training, paper section IV-D)
    stop_pitch_error: float | None = 0.5  # rad: graceful stop (None: off); below the fall so the stop has room
    silence_timeout_s: float = 0.1  # s without a fresh reading: damping
    time_limit_s: float | None = 60.0  # s of deployment, then the graceful stop (the original's 60 s; None: none)
    stop_seconds: float = 2.0  # s of the graceful stop: gait and residual fade, then the PD balance
    damping_kd: float = 1.0  # N m s/rad of the zero-torque damping command
    joint_margin: float = 0.3  # rad past the hard joint range that a reading may show before it is implausible
    max_rate: float = MAX_RATE  # rad/s, the largest plausible angular or joint rate

    def __post_init__(self):
        for name in ("pitch_error_limit", "silence_timeout_s", "stop_seconds", "damping_kd", "max_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.stop_pitch_error is not None and not 0 < self.stop_pitch_error <= self.pitch_error_limit:
            raise ValueError("stop_pitch_error must be in (0, pitch_error_limit]")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")


@dataclass
class StepInfo:
    """What one control step did (for logs, scores and tests)."""

    action: np.ndarray  # (8,) the policy's action, clipped to [-1, 1] (zeros after a fault)
    executed_action: np.ndarray  # (8,) the residual weight times the action: what reached the joints
    limit_hit: bool  # a target reached its range (the training reward's cost_l)
    clipped: int  # joint values the limits moved (-1: replaced by damping)
    weights: tuple[float, float, float]  # amplitude, residual and PD weights of the schedule
    mode: str  # "run", "stopping", "stopped" or "fault"
    reason: str | None = None  # why the run stops or faulted
    observation: np.ndarray | None = None


class DeployController:
    """The bipedal walking controller of an export, step by step (see the module docstring).

    Args:
        spec: the export's spec.
        policy: observation (n_obs,) float32 -> action (n_action,): the ONNX actor, or any callable.
        progressive: None for direct deployment, else the ramps of paper eqs. 8-9.
        safety: the stops.
    """

    def __init__(self, spec: DeploySpec, policy: Policy, progressive: ProgressiveConfig | None = None,
                 safety: SafetyConfig = SafetyConfig()):
        spec.check()  # a spec built in code is held to what a deploy.json is
        params = robot_params(spec.robot)
        self.spec = spec
        self.policy = policy
        self.safety = safety
        self.limits = CommandLimits.from_spec(spec, params, safety.damping_kd)  # never wider than the robot's
        self.n_ticks = spec.ticks_per_step
        self.walker = WalkController(
            spec.gait, spec.theta, ResidualConfig.of(spec, spec.residual_scale),
            BaseControllerConfig(**_controller_config(spec.controller)), params, spec.physics_dt,
            spec.ticks_per_step, spec.kp, spec.kd, spec.observation_low, spec.observation_high,
            spec.observe_gait_state, progressive, safety.stop_seconds, base_controller=spec.base_controller,
            theta_ranges=spec.gait_ranges)
        self.schedule = self.walker.schedule
        self.fault: str | None = None
        self.stop_reason: str | None = None
        self.started_at: float | None = None
        self.pitch_ref = 0.0

    # --- lifecycle -----------------------------------------------------------------------
    def start(self, reading: RobotReading) -> None:
        """Balance around the pitch of this first reading (the robot stands); a fresh schedule."""
        reason = self.implausible(reading)
        if reason:
            raise ValueError(f"cannot start on this reading: {reason}")
        self.walker.start(float(reading.rpy[1]))
        self.pitch_ref = self.walker.pitch_ref
        self.fault = self.stop_reason = None
        self.started_at = float(reading.time)

    def request_stop(self, reason: str = "stop request") -> None:
        """The graceful stop, from the next step on."""
        if self.stop_reason is None:
            self.stop_reason = reason
        self.walker.request_stop()

    def emergency_stop(self, reason: str = "emergency stop request") -> None:
        """Damping from the next command on, for good."""
        if self.fault is None:
            self.fault = reason

    @property
    def finished(self) -> bool:
        """Nothing more to do: the graceful stop ended, or a fault holds the robot in damping."""
        return self.fault is not None or self.schedule.stopped

    # --- safety ---------------------------------------------------------------------------
    def implausible(self, r: RobotReading) -> str | None:
        """Why a reading cannot be trusted (not finite, angles or rates out of range), or None."""
        s = self.safety
        arrays = (r.rpy, r.omega_world, r.q, r.qd)
        if not all(np.all(np.isfinite(a)) for a in arrays) or not np.isfinite(r.time):
            return "non-finite reading"
        if np.any(np.abs(r.rpy) > np.pi + 1e-6):
            return "attitude out of range"
        limits = self.limits.joint_limits
        if np.any(r.q < limits[:, 0] - s.joint_margin) or np.any(r.q > limits[:, 1] + s.joint_margin):
            return "joint angle out of range"
        if np.any(np.abs(r.omega_world) > s.max_rate) or np.any(np.abs(r.qd) > s.max_rate):
            return "rate out of range"
        return None

    def check(self, reading: RobotReading) -> str | None:
        """The fault this reading raises (damping), or None. Latches; safe to call from any thread."""
        if self.fault is not None:
            return self.fault
        s = self.safety
        reason = self.implausible(reading)
        if reason is None and reading.age > s.silence_timeout_s:
            reason = f"no fresh state for {reading.age * 1000:.0f} ms"
        if reason is None and abs(float(reading.rpy[1]) - self.pitch_ref) > s.pitch_error_limit:
            reason = f"|e_pitch| {abs(float(reading.rpy[1]) - self.pitch_ref):.2f} rad past {s.pitch_error_limit}"
        if reason is not None:
            self.fault = reason
        return self.fault

    # --- one step -------------------------------------------------------------------------
    def observation(self, reading: RobotReading) -> np.ndarray:
        """The policy's input as the env built it (:meth:`WalkController.observation`)."""
        return self.walker.observation(reading)

    def step(self, reading: RobotReading) -> tuple[LegCommand, StepInfo]:
        """This period's command from this period's reading."""
        zero = np.zeros(8)
        if self.check(reading) is not None:
            command = self.limits.damping(self.n_ticks, reading.q)
            return command, StepInfo(zero, zero, False, -1, (0.0, 0.0, 0.0), "fault", self.fault)
        s = self.safety
        e_pitch = self.pitch_ref - float(reading.rpy[1])
        if self.stop_reason is None:
            if s.stop_pitch_error is not None and abs(e_pitch) > s.stop_pitch_error:
                self.request_stop(f"|e_pitch| {abs(e_pitch):.2f} rad past {s.stop_pitch_error}")
            elif s.time_limit_s is not None and reading.time - self.started_at >= s.time_limit_s - 1e-9:
                self.request_stop(f"time limit {s.time_limit_s:g} s")
        walker = self.walker
        obs = walker.observation(reading)
        targets, a = walker.step(reading, self.policy(obs))
        command, clipped = self.limits.clip(walker.command(targets), reading)
        mode = "stopped" if walker.stopped else "stopping" if walker.stopping else "run"
        info = StepInfo(a, walker.executed_action, walker.limit_hit, clipped, walker.weights.as_tuple(), mode,
                        self.stop_reason, obs)
        return command, info


def _controller_config(values: dict) -> dict:
    """BaseControllerConfig fields from JSON (lists back to tuples)."""
    out = dict(values)
    out["target_range"] = tuple(tuple(pair) for pair in out["target_range"])
    return out
