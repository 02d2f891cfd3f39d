"""What an export holds besides the actor's weights: ``deploy.json``, as a typed record.

An export folder (``arrl export``) has three files:

- ``policy.onnx``: the actor, observation (batch, n_obs) float32 -> action (batch, n_action) in [-1, 1];
- ``deploy.json``: a :class:`DeploySpec` (theta', gait, scales and limits, residual form,
  observation layout, the profile the policy was trained on);
- ``manifest.json``: SHA-256 of both files, library versions and the command that made it.

This module is numpy-only; :mod:`arrl.deploy.bundle` reads and checks a folder.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

FORMAT_VERSION = 1
POLICY_FILE = "policy.onnx"
DEPLOY_FILE = "deploy.json"
MANIFEST_FILE = "manifest.json"


@dataclass(frozen=True)
class DeploySpec:
    """Everything the runtime needs to rebuild the controller the policy was trained with.

    Angles in rad, times in s, gains in N m/rad and N m s/rad, torques in N m; joint arrays in
    the robot's JOINT_NAMES order (FR, FL, RR, RL x abad, hip, knee: MIT Cheetah-Software's).
    """

    format_version: int  # FORMAT_VERSION of the writer
    gait: str | None  # hind-leg gait of pi_theta' (line, sine, rose, triangle; None: PD only)
    theta: dict  # theta' {name: value} in THETA_NAMES order (paper section III-B)
    base_controller: bool  # False: pure RL, the policy drives the joints alone
    residual_scale: float  # weight of the policy in a' = residual_scale * pi + pi_theta' (section III-C)
    residual_form: str  # "additive" (the paper's) or "integrated" (the original code's hind offsets)
    front_action_gain: float  # k_a, rad per unit action on a front joint
    hind_action_gain: float  # k_h, rad per unit action on a hind target (additive form)
    hind_offset_gain: float  # k_o, rad per unit action added to a hind offset each step (integrated form)
    hind_offset_limit: float  # rad, bound of the hind offsets (integrated form)
    hind_hips_only: bool  # 6-dim action without the hind knees
    observe_gait_state: bool  # observation carries the hind offsets and the gait clock
    observation_names: tuple[str, ...]  # the policy's input, in order
    observation_low: tuple[float, ...]  # the observation is clipped to [low, high] before the policy
    observation_high: tuple[float, ...]
    action_dim: int  # the policy's output size (6 or 8)
    policy_dt: float  # s per control step (0.02: 50 Hz)
    physics_dt: float  # s per leg-controller tick (0.002: 500 Hz); ticks per step = policy_dt / physics_dt
    kp: float  # position-mode joint gain of every joint
    kd: float  # position-mode joint damping of every joint
    joint_limits: tuple[tuple[float, float], ...]  # hard joint ranges (12 pairs)
    torque_limits: tuple[float, ...]  # joint torque limits (12)
    controller: dict  # BaseControllerConfig fields (stance, front-leg law, per-joint target ranges)
    pitch_limit: float  # rad, |e_pitch| past it ended a training episode (a fall)
    trained_profile: str  # reality-gap profile of the training envs
    eval_profile: str  # profile of the evaluations that picked the best policy
    env: dict  # the env's remaining settings (episode length, settle range, reward weights) for the simulator robot
    source: dict  # the run: folder, agent, optimiser, family, seed

    @property
    def ticks_per_step(self) -> int:
        return max(1, int(round(self.policy_dt / self.physics_dt)))

    @property
    def n_observation(self) -> int:
        return len(self.observation_names)

    @property
    def gait_ranges(self) -> str:
        """The ranges the run's theta' lived in (exports made before they were named: the paper's)."""
        return self.env.get("gait_ranges", "paper")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "DeploySpec":
        """The spec of a ``deploy.json`` mapping; ValueError (one line) on a missing, unknown or malformed field."""
        if not isinstance(data, dict):
            raise ValueError(f"{DEPLOY_FILE} must hold a JSON object")
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in data]
        unknown = sorted(set(data) - set(names))
        if missing or unknown:
            raise ValueError(f"{DEPLOY_FILE}: missing fields {missing}, unknown fields {unknown}")
        if data["format_version"] != FORMAT_VERSION:
            raise ValueError(f"{DEPLOY_FILE}: format_version {data['format_version']!r}, this runtime reads {FORMAT_VERSION}")
        values = dict(data)
        for name in ("observation_names",):
            values[name] = tuple(values[name])
        for name in ("observation_low", "observation_high", "torque_limits"):
            values[name] = tuple(float(v) for v in values[name])
        values["joint_limits"] = tuple(tuple(float(v) for v in pair) for pair in values["joint_limits"])
        spec = cls(**values)
        spec.check()
        return spec

    def check(self) -> None:
        """Shapes and values the runtime relies on; ValueError naming the first bad one."""
        n = self.n_observation
        low, high = np.asarray(self.observation_low, float), np.asarray(self.observation_high, float)
        if low.shape != (n,) or high.shape != (n,):
            raise ValueError(f"{DEPLOY_FILE}: observation_low/high must have {n} entries (one per observation name), "
                             f"got {low.shape[0]} and {high.shape[0]}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
            raise ValueError(f"{DEPLOY_FILE}: observation bounds must be finite with low < high")
        if self.action_dim not in (6, 8) or self.action_dim != (6 if self.hind_hips_only else 8):
            raise ValueError(f"{DEPLOY_FILE}: action_dim must be 6 (hind_hips_only) or 8, got {self.action_dim}")
        limits = np.asarray(self.joint_limits, float)
        torques = np.asarray(self.torque_limits, float)
        if limits.shape != (12, 2) or not np.all(limits[:, 0] < limits[:, 1]):
            raise ValueError(f"{DEPLOY_FILE}: joint_limits must be 12 (low, high) pairs with low < high")
        if torques.shape != (12,) or not np.all(torques > 0):
            raise ValueError(f"{DEPLOY_FILE}: torque_limits must be 12 positive numbers")
        for name in ("residual_scale", "policy_dt", "physics_dt", "kp", "kd", "pitch_limit", "hind_offset_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{DEPLOY_FILE}: {name} must be a finite number >= 0, got {value!r}")
        if self.residual_form not in ("additive", "integrated"):
            raise ValueError(f"{DEPLOY_FILE}: residual_form must be additive or integrated, got {self.residual_form!r}")
        from arrl.controllers.base_controller import as_theta

        as_theta(self.theta, self.gait, self.gait_ranges)  # names and ranges of theta'
