"""What an export holds besides the actor's weights: ``deploy.json``, as a typed record.

An export folder (``arrl export``) has three files:

- ``policy.onnx``: the actor, observation (batch, n_obs) float32 -> action (batch, n_action) in [-1, 1];
- ``deploy.json``: a :class:`DeploySpec` (theta', gait, scales and limits, residual form,
  observation layout, the profile the policy was trained on);
- ``manifest.json``: SHA-256 of both files, library versions and the command that made it.

The schema (:meth:`DeploySpec.check`, :func:`check_manifest`) types every field and holds it to the
robot's physical range; :mod:`arrl.deploy.bundle` reads and checks a folder.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path

import numpy as np

from arrl import limits
from arrl.controllers.base_controller import BaseControllerConfig, as_theta
from arrl.controllers.gaits import GAITS
from arrl.limits import Limit
from arrl.modes.walk import RESIDUAL_FORMS
from arrl.model.interface import CommandLimits
from arrl.model.params import JOINT_NAMES, RobotParams
from arrl.typed import check_fields, conform, field_types
from arrl.robots import DEFAULT_ROBOT, robot_params
from arrl.envs.bipedal import BipedalWalkConfig, OBSERVATION_NAMES

FORMAT_VERSION = 1
POLICY_FILE = "policy.onnx"
DEPLOY_FILE = "deploy.json"
MANIFEST_FILE = "manifest.json"
EXPORT_TOLERANCE = 1e-5  # max |ONNX - SB3| of an action on the export's check batch
# the observation's entries past the env's own when it observes the gait state
GAIT_STATE_NAMES = ("RR_hip_offset", "RL_hip_offset", "RR_knee_offset", "RL_knee_offset", "gait_sin", "gait_cos")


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
    robot: str = DEFAULT_ROBOT  # the robot it was trained on (exports made before robots were named: the default)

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
    def from_dict(cls, data) -> "DeploySpec":
        """The spec of a ``deploy.json`` mapping, every field typed and ranged (:meth:`check`);
        ValueError naming the first bad field (one line)."""
        if not isinstance(data, dict):
            raise ValueError(f"{DEPLOY_FILE} must hold a JSON object, got {type(data).__name__}")
        missing = [f.name for f in fields(cls) if f.name not in data and f.default is MISSING]
        if missing:
            raise ValueError(f"{DEPLOY_FILE}: missing fields {', '.join(missing)}")
        if data["format_version"] != FORMAT_VERSION:
            raise ValueError(f"{DEPLOY_FILE}: format_version {data['format_version']!r}, this runtime reads {FORMAT_VERSION}")
        spec = cls(**check_fields(cls, data, f"{DEPLOY_FILE}: "))
        spec.check()
        return spec

    def check(self, params: RobotParams | None = None) -> None:
        """Every field in its physical range on the robot ``params`` (None: the spec's robot's);
        ValueError naming the first bad one.

        Types first (a hand-built spec is held to them as a file is), then ranges: what the robot's
        parameters allow (joint ranges, torque limits), what :class:`CommandLimits` bounds the gains
        to, and the shapes the policy and the observation need."""
        where = f"{DEPLOY_FILE}: "
        for name, hint in field_types(type(self)).items():
            conform(getattr(self, name), hint, f"{where}{name}")
        try:
            own = robot_params(self.robot)
        except ValueError as error:
            raise ValueError(f"{where}robot: {error}") from None
        if params is not None and params.name != own.name:
            raise ValueError(f"{where}the export is the {own.name}'s, not the {params.name}'s: it runs on the robot it "
                             "was trained on")
        params = own if params is None else params
        for name, limit in RANGES.items():
            try:
                limit.check(f"{where}{name}", getattr(self, name))
            except ValueError as error:
                source = RANGE_SOURCES.get(name)
                raise ValueError(f"{error} ({source})" if source else str(error)) from None
        ratio = self.policy_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(f"{where}policy_dt {self.policy_dt:g} s must be a whole number of physics_dt "
                             f"{self.physics_dt:g} s ticks")
        if self.gait is not None and self.gait not in GAITS:
            raise ValueError(f"{where}gait must be one of {', '.join(GAITS)} or null, got {self.gait!r}")
        if self.residual_form not in RESIDUAL_FORMS:
            raise ValueError(f"{where}residual_form must be one of {', '.join(RESIDUAL_FORMS)}, got {self.residual_form!r}")
        expected = observation_names(self.observe_gait_state)
        if self.observation_names != expected:
            at = next((i for i, (a, b) in enumerate(zip(self.observation_names, expected)) if a != b),
                      min(len(expected), len(self.observation_names)))
            raise ValueError(f"{where}observation_names must be the runtime's {len(expected)} names for "
                             f"observe_gait_state {str(self.observe_gait_state).lower()}; entry {at} is "
                             f"{(list(self.observation_names) + [None])[at]!r}, the runtime's "
                             f"{(list(expected) + [None])[at]!r}")
        n = self.n_observation
        low, high = np.asarray(self.observation_low, float), np.asarray(self.observation_high, float)
        if low.shape != (n,) or high.shape != (n,):
            raise ValueError(f"{where}observation_low/high must have {n} entries (one per observation name), "
                             f"got {low.shape[0]} and {high.shape[0]}")
        if not np.all(low < high):
            raise ValueError(f"{where}observation_low must lie below observation_high, entry by entry")
        if self.action_dim != (6 if self.hind_hips_only else 8):
            raise ValueError(f"{where}action_dim must be 6 (hind_hips_only) or 8, got {self.action_dim}")
        _check_joint_limits(f"{where}joint_limits", self.joint_limits, params)
        _check_torque_limits(f"{where}torque_limits", self.torque_limits, params)
        try:
            as_theta(self.theta, self.gait, self.gait_ranges)  # names and ranges of theta'
        except ValueError as error:
            raise ValueError(f"{where}{error}") from None
        self._check_controller(where, params)
        self._check_env(where)
        for name, value in self.source.items():
            conform(value, str | int | None, f"{where}source.{name}")

    def _check_controller(self, where: str, params: RobotParams) -> None:
        values = check_fields(BaseControllerConfig, self.controller, f"{where}controller.")
        try:
            config = BaseControllerConfig(**values)
            config.check_within(params)
        except ValueError as error:
            raise ValueError(f"{where}controller.{error}") from None

    def _check_env(self, where: str) -> None:
        """The env settings the simulator robot is built with: BipedalWalkConfig fields of the right
        type, agreeing with the spec's own copy of a setting."""
        # what the simulator robot (arrl.deploy.sim) sets from the spec's own fields, or leaves the robot's
        own = ("robot", "gait", "base_controller", "residual_scale", "residual_form", "profile", "theta", "controller",
               "params", "model_options")
        clash = sorted(set(self.env) & set(own))
        if clash:
            raise ValueError(f"{where}env must not set {', '.join(clash)} (the spec's own fields)")
        values = check_fields(BipedalWalkConfig, self.env, f"{where}env.")
        for name, value in values.items():
            if name in field_types(type(self)) and value != getattr(self, name):
                raise ValueError(f"{where}env.{name} {value!r} contradicts {name} {getattr(self, name)!r}")


# The physical range of each number of a spec: the robot's limits, the command limits, the simulator's tick
RANGES = {
    "residual_scale": limits.RESIDUAL_SCALE,
    "front_action_gain": limits.ACTION_GAIN,
    "hind_action_gain": limits.ACTION_GAIN,
    "hind_offset_gain": limits.ACTION_GAIN,
    "hind_offset_limit": Limit(0.0, np.pi, "rad"),
    "action_dim": Limit(6, 8, integer=True),
    "policy_dt": limits.POLICY_DT,
    "physics_dt": limits.PHYSICS_DT,
    "kp": Limit(0.0, CommandLimits.max_kp, "N m/rad"),
    "kd": Limit(0.0, CommandLimits.max_kd, "N m s/rad"),
    "pitch_limit": Limit(0.01, np.pi / 2, "rad"),
}
RANGE_SOURCES = {"kp": "the command limits' max_kp", "kd": "the command limits' max_kd",
                 "physics_dt": "the simulator's and the leg controller's tick",
                 "policy_dt": "the control period"}


def _check_joint_limits(name: str, value, params: RobotParams) -> None:
    limits_ = np.asarray(value, float)
    hard = params.joint_ranges
    if limits_.shape != hard.shape:
        raise ValueError(f"{name} must be {len(hard)} (low, high) pairs, got {limits_.shape[0]}")
    for i, ((low, high), (hard_low, hard_high)) in enumerate(zip(limits_, hard)):
        if not (hard_low - 1e-9 <= low < high <= hard_high + 1e-9):
            raise ValueError(f"{name}[{i}] ({JOINT_NAMES[i]}) must satisfy {hard_low:g} <= low < high <= "
                             f"{hard_high:g} rad (the robot's hard range), got [{low:g}, {high:g}]")


def _check_torque_limits(name: str, value, params: RobotParams) -> None:
    torques = np.asarray(value, float)
    robot = params.torque_limits
    if torques.shape != robot.shape:
        raise ValueError(f"{name} must be {len(robot)} numbers, got {torques.shape[0]}")
    for i, (torque, most) in enumerate(zip(torques, robot)):
        if not 0 < torque <= most + 1e-9:
            raise ValueError(f"{name}[{i}] ({JOINT_NAMES[i]}) must be in (0, {most:g}] N m (the robot's torque "
                             f"limit), got {torque:g}")


def observation_names(observe_gait_state: bool) -> tuple[str, ...]:
    """The runtime's observation, in order (what the env observed in training)."""
    return OBSERVATION_NAMES + (GAIT_STATE_NAMES if observe_gait_state else ())


def check_manifest(manifest, folder) -> dict:
    """``manifest.json``'s fields typed: format_version, the two files' SHA-256 (64 hex digits) and
    sizes, the record of how it was made; ValueError naming the first bad field."""
    where = f"{MANIFEST_FILE}: "
    if not isinstance(manifest, dict):
        raise ValueError(f"{MANIFEST_FILE} must hold a JSON object, got {type(manifest).__name__}")
    missing = [name for name in MANIFEST_FIELDS if name not in manifest and name != "check"]
    if missing:
        raise ValueError(f"{where}missing fields {', '.join(missing)}")
    unknown = sorted(set(manifest) - set(MANIFEST_FIELDS))
    if unknown:
        raise ValueError(f"{where}unknown fields {', '.join(unknown)}")
    for name, hint in MANIFEST_FIELDS.items():
        if name in manifest:
            conform(manifest[name], hint, f"{where}{name}")
    if manifest["format_version"] != FORMAT_VERSION:
        raise ValueError(f"{where}format_version {manifest['format_version']!r}, this runtime reads {FORMAT_VERSION}")
    files = manifest["files"]
    if sorted(files) != sorted((POLICY_FILE, DEPLOY_FILE)):
        raise ValueError(f"{where}files must list {POLICY_FILE} and {DEPLOY_FILE}, lists {sorted(files)}")
    for name, entry in files.items():
        entry_where = f"{where}files.{name}"
        if not isinstance(entry, dict) or sorted(entry) != ["bytes", "sha256"]:
            raise ValueError(f"{entry_where} must be {{\"sha256\": ..., \"bytes\": ...}}, got {entry!r}")
        digest, size = entry["sha256"], conform(entry["bytes"], int, f"{entry_where}.bytes")
        if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
            raise ValueError(f"{entry_where}.sha256 must be 64 hexadecimal digits, got {digest!r}")
        actual = (Path(folder) / name).stat().st_size
        if size != actual:
            raise ValueError(f"{entry_where}.bytes {size} but the file has {actual}: changed after export")
    if "check" in manifest:
        check = manifest["check"]
        diff = conform(check.get("max_abs_diff"), float, f"{where}check.max_abs_diff")
        if not 0 <= diff < EXPORT_TOLERANCE:
            raise ValueError(f"{where}check.max_abs_diff {diff:g} is past the export's tolerance {EXPORT_TOLERANCE:g}")
    return manifest


MANIFEST_FIELDS = {"format_version": int, "created_utc": str, "command": str, "files": dict, "versions": dict,
                   "run": dict, "onnx": dict, "check": dict}  # check: added once the ONNX actor matched SB3's
