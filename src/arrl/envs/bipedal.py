"""Bipedal walking as a gymnasium env (paper section III-A), ``arrl/BipedalWalk-v0``.

State (14): roll, pitch, yaw; world angular velocity (3); FR, FL abduction, the four hips, RR, RL
knee. Action (8, in [-1, 1]): the same eight joints (``hind_hips_only``: the first six, as the
original code). ARRL executes a' = residual_scale * pi(s) + pi_theta'(s), in one of two forms
(``residual_form``):
  "additive" (the paper's equation, section III-C): this step's residual is added to the joint
      targets of pi_theta', k_a * a on the front joints and k_h * a on the hind ones, nothing
      carried over to the next step;
  "integrated" (the original code): the front residual k_a * a joins the front PD increment,
      summed into the front reference angle (see :mod:`arrl.controllers.base_controller`), and
      the hind residual moves an offset, offset += k_o * a clipped to +-0.6 rad, added to the
      gait target of pi_theta'.
Every target is clipped to a per-joint range inside the hard limits; reaching it costs cost_l.
``base_controller=False`` is pure RL: no gait, no PD, residual_scale 1.

The robot is a :class:`~arrl.sim.sim_robot.SimRobot` under a reality-gap ``profile``
(``"nominal"``, ``"randomised:R"`` drawn per episode, or a fixed evaluation profile): the
controller and the policy read its sensors (bias, noise, encoder offsets, latency), the reward
and the termination the true physics.

Reward (paper eq. 3): r = height - 0.25 max|a_front| + distance - cost_l + 0.5, with distance the
torso's x from the episode start paid every step (the original) and a the policy's action.
Episodes end when |pitch - pitch_ref| > 0.65, the torso is below 0.2 m or physics diverges, and
are truncated after 1000 steps (20 s; 10 ticks of 2 ms per step).

Why one module: the env's observation, action, reward (eq. 3) and termination are one
definition of the MDP; its config's checks sit beside the fields they check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

from arrl import limits
from arrl.controllers.base_controller import (
    DEFAULT_THETA_RANGES,
    STATE_JOINT_INDEX,
    STATE_JOINTS,
    BaseController,
    BaseControllerConfig,
    as_theta,
    mid_theta,
    theta_ranges,
)
from arrl.controllers.gaits import check_gait
from arrl.envs import EPISODE_STEPS
from arrl.envs.actions import checked_action
from arrl.modes.progressive import ORIGINAL_START_DELAY_S, ProgressiveConfig
from arrl.modes.walk import RESIDUAL_FORMS, ResidualConfig, WalkController
from arrl.model.builder import ModelOptions
from arrl.model.params import RobotParams
from arrl.model.poses import biped_stance
from arrl.sim.sim_robot import SimRobot
from arrl.robots import DEFAULT_ROBOT, get_robot, robot_params
from arrl.modes.transition import stand_up
from arrl.sim.profiles import get_profile
from arrl.sim.render import Renderer

RESET_MODES = ("stance", "transition")
OBSERVATION_NAMES = ("roll", "pitch", "yaw", "omega_x", "omega_y", "omega_z") + STATE_JOINTS
MAX_ANGULAR_SPEED = 100.0  # rad/s, observation bound; only a diverging simulation gets there


@dataclass(frozen=True)
class BipedalWalkConfig:
    """Every weight and limit of the bipedal walking task (defaults: the paper and the original)."""

    gait: str | None = "sine"  # one of arrl.controllers.gaits.GAITS, or None / "none" (PD balance only)
    theta: tuple[float, ...] | None = None  # initial theta' (THETA_NAMES order); None: the middle of its ranges
    # the ranges theta' lives in (arrl.controllers.base_controller.THETA_RANGES): "paper" (section III-B:
    # omega <= 15 rad/s, dx <= 0.05 m), or "wide" (omega <= 25 rad/s, dx <= 0.12 m) for faster gaits
    gait_ranges: str = DEFAULT_THETA_RANGES
    base_controller: bool = True  # False: pure RL (no gait, no PD; the agent drives all 8 joints)
    residual_scale: float | None = None  # weight of the policy in a'; None: 0.2 with the base controller, else 1
    hind_hips_only: bool = False  # 6-dim action without the hind knees (the original code)
    residual_form: str = "additive"  # "additive": the paper's a' = pi + pi_theta'; "integrated": the original's hind offsets
    profile: str = "nominal"  # reality-gap profile (arrl/sim/profiles.toml): nominal, randomised:R, or a fixed one
    # append the policy's hind offsets (4) and the gait clock (sin, cos of the cycle phase) to the
    # paper's 14-dim state: the offsets integrate past actions, so without them the task is not Markov
    observe_gait_state: bool = False
    front_action_gain: float = 0.4  # k_a, rad per unit action on a front joint
    hind_action_gain: float = 0.75  # k_h, rad per unit action on a hind target (additive form; x 0.2 = 0.15 rad)
    hind_offset_gain: float = 0.1  # k_o, rad per unit action added to a hind offset each step (integrated form)
    hind_offset_limit: float = 0.6  # rad, bound of the hind offsets
    height_weight: float = 1.0  # reward per m of torso height
    front_action_weight: float = 0.25  # penalty per unit of max|a_front|
    distance_weight: float = 1.0  # reward per m of torso x from the episode start, every step
    limit_cost: float = 0.1  # cost_l when a target reaches its range
    alive_bonus: float = 0.5  # per step
    pitch_limit: float = 0.65  # rad, |pitch - pitch_ref| beyond it ends the episode
    min_height: float = 0.2  # m, torso height below it ends the episode
    max_steps: int = EPISODE_STEPS  # truncation: 20 s at 50 Hz
    policy_dt: float = 0.02  # s per env step (50 Hz; 10 ticks of 2 ms)
    reset_mode: str = "stance"  # "stance": spawn in the bipedal stance; "transition": stand up from four legs
    settle_ticks: tuple[int, int] = (1, 10)  # random settle after the spawn, ticks (inclusive bounds)
    # share of episodes, drawn at each reset, that start under progressive deployment's ramps (paper
    # eqs. 8-9, ProgressiveConfig's, with the start delay below) instead of at full weight: the residual also learns to
    # take over from the states a progressive deployment reaches (the trainer's RL envs only)
    progressive_starts: float = 0.0
    # s of PD balance before A ramps in those starts (as the deployment's --start-delay): the original's
    # 0.4 s, though a deployment waits 2 s, because residuals trained with 2 s fall more often on
    # randomised:0.1 and nominal (docs/results/deployment.md)
    progressive_start_delay_s: float = ORIGINAL_START_DELAY_S
    robot: str = DEFAULT_ROBOT  # the robot (a name of arrl.robots.robot_names(), or a robot folder's path)
    controller: BaseControllerConfig | None = None  # stance and front-leg options of pi_theta'; None: the robot's
    params: RobotParams | None = None  # None: the robot's; a perturbed copy of them gives a perturbed robot
    model_options: ModelOptions = ModelOptions()  # timestep, integrator, position-mode PD gains

    def __post_init__(self):
        own = robot_params(self.robot)  # an unknown robot fails here, with the known ones listed
        if self.params is not None and self.params.name != own.name:
            raise ValueError(f"params are the {self.params.name}'s, but robot is {self.robot!r}")
        gait = check_gait(self.gait)
        object.__setattr__(self, "gait", gait)
        if self.residual_form not in RESIDUAL_FORMS:
            raise ValueError(f"residual_form must be one of {', '.join(RESIDUAL_FORMS)}, got {self.residual_form!r}")

        get_profile(self.profile)  # an unknown name fails here, with the valid ones listed
        if self.reset_mode not in RESET_MODES:
            raise ValueError(f"reset_mode must be one of {', '.join(RESET_MODES)}, got {self.reset_mode!r}")
        if self.residual_scale is not None and not self.residual_scale >= 0:
            raise ValueError(f"residual_scale must be >= 0, got {self.residual_scale}")
        if not 0.0 <= self.progressive_starts <= 1.0:
            raise ValueError(f"progressive_starts must be in [0, 1], got {self.progressive_starts}")
        limits.START_DELAY.check("progressive_start_delay_s", self.progressive_start_delay_s)
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        lo, hi = self.settle_ticks
        if not 0 <= lo <= hi:
            raise ValueError(f"settle_ticks must be 0 <= low <= high, got {self.settle_ticks}")
        for name in ("pitch_limit", "policy_dt", "hind_offset_limit", "hind_action_gain"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        theta_ranges(self.gait_ranges)
        if self.theta is not None:
            as_theta(self.theta, gait, self.gait_ranges)

    @property
    def robot_params(self) -> RobotParams:
        """The robot's parameter set: ``params``, or the robot's own."""
        return self.params if self.params is not None else robot_params(self.robot)

    @property
    def controller_config(self) -> BaseControllerConfig:
        """The options of pi_theta': ``controller``, or the robot's own."""
        return self.controller if self.controller is not None else get_robot(self.robot).controller

    @property
    def effective_residual_scale(self) -> float:
        if self.residual_scale is not None:
            return float(self.residual_scale)
        return 0.2 if self.base_controller else 1.0


def observation_high(config: BipedalWalkConfig) -> np.ndarray:
    """The observation's upper bounds (the lower ones are their negatives), float32."""
    # joints may overshoot their hard limits a little in contact: bound them with a margin
    joint_bound = np.abs(config.robot_params.joint_ranges[STATE_JOINT_INDEX]).max(axis=1) + 0.5
    high = np.concatenate([[np.pi] * 3, [MAX_ANGULAR_SPEED] * 3, joint_bound]).astype(np.float32)
    if config.observe_gait_state:
        high = np.concatenate([high, [config.hind_offset_limit] * 4, [1.0, 1.0]]).astype(np.float32)
    return high


def walk_controller(config: BipedalWalkConfig, theta=None, progressive=None, stop_seconds: float = 2.0) -> WalkController:
    """The bipedal walking controller of this task (its residual, gains and observation), on any robot.

    ``theta`` None: the config's (or the middle of the ranges); ``progressive`` None: direct deployment.
    """
    gait = config.gait if config.base_controller else None
    if theta is None:
        theta = mid_theta(config.gait, config.gait_ranges) if config.theta is None else config.theta
    high = observation_high(config)
    dt = config.model_options.timestep
    return WalkController(
        gait, as_theta(theta, config.gait, config.gait_ranges), ResidualConfig.of(config, config.effective_residual_scale),
        config.controller_config, config.robot_params, dt, max(1, int(round(config.policy_dt / dt))),
        *config.model_options.gains(config.robot_params), -high, high, config.observe_gait_state,
        progressive, stop_seconds, base_controller=config.base_controller, theta_ranges=config.gait_ranges)


def reward_terms(config: BipedalWalkConfig, state, x_start: float, action, limit_hit: bool) -> dict:
    """The named terms of the reward (paper eq. 3) of a step of a walk that started at ``x_start``."""
    c = config
    return {
        "height": c.height_weight * state.height,
        "front_action": -c.front_action_weight * _abs_max(action[:4]),
        "distance": c.distance_weight * (float(state.base_pos[0]) - x_start),
        "cost_l": -c.limit_cost * limit_hit,
        "alive": c.alive_bonus,
    }


def _abs_max(values) -> float:
    """float(np.abs(values).max()) on Python floats (a NumPy reduction costs more than four
    comparisons): NaN if any value is NaN, as NumPy's max."""
    magnitudes = [abs(v) for v in np.asarray(values, float).tolist()]
    return math.nan if math.isnan(sum(magnitudes)) else max(magnitudes)


class BipedalWalkEnv(gym.Env):
    """The robot on its hind legs and sticks, walking forward under pi_theta' plus a residual policy.

    Built from a :class:`BipedalWalkConfig`, or from its fields as keyword arguments
    (``gym.make("arrl/BipedalWalk-v0", gait="rose", residual_scale=0.2)``).
    ``set_theta`` gives the theta' of the episodes from the next reset on.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config: BipedalWalkConfig | None = None, render_mode: str | None = None, **overrides):
        config = replace(config or BipedalWalkConfig(), **overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.robot = SimRobot(config.robot_params, config.model_options, config.profile)
        self.sim = self.robot.sim
        self.ticks_per_step = max(1, self.sim.ticks(config.policy_dt))
        self.metadata = {**self.metadata, "render_fps": round(1.0 / (self.ticks_per_step * self.sim.dt))}
        self._pose = biped_stance(config.controller_config.k, config.controller_config.knee, config.robot_params)
        self.gait = config.gait if config.base_controller else None
        self.base_controller_on = config.base_controller
        self.residual_scale = config.effective_residual_scale
        self._theta = (mid_theta(config.gait, config.gait_ranges) if config.theta is None
                       else as_theta(config.theta, config.gait, config.gait_ranges))
        n_action = 6 if config.hind_hips_only else 8
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_action,), np.float32)
        high = observation_high(config)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.walker = walk_controller(config, self._theta)  # direct deployment: every weight 1
        # training's progressive starts keep eqs. 8-9's hold: the presets were trained on it
        self._progressive = (ProgressiveConfig(start_delay_s=config.progressive_start_delay_s, back_off_rate=0.0)
                             if config.progressive_starts > 0 else None)
        self._state = None  # what the sensors report (controller and policy)
        self._true_pitch_ref = 0.0
        self._x_start = 0.0
        self._steps = 0
        self._renderer = None

    # --- theta' -------------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        """theta' of the episodes from the next reset on (THETA_NAMES order)."""
        return self._theta.copy()

    def set_theta(self, theta) -> None:
        """Use ``theta`` (array or {name: value}) from the next reset; ignored with the base controller off."""
        self._theta = as_theta(theta, self.config.gait, self.config.gait_ranges)

    def apply_theta_now(self) -> None:
        """Start the episode just reset over with the theta' set since (before its first step only):
        a VecEnv resets an env inside the step that ends its episode, before the trainer can set
        the next theta'; this gives that next episode the new theta' all the same."""
        if self._state is None or self._steps:
            raise RuntimeError("apply_theta_now() only between reset() and the first step()")
        self.walker.set_theta(self._theta)
        self.walker.start(self.walker.pitch_ref)

    @property
    def controller(self) -> BaseController:
        """The base controller pi_theta' of the walking controller."""
        return self.walker.base

    @property
    def pitch_ref(self) -> float:
        return self.walker.pitch_ref

    @property
    def settle_range(self) -> range:
        """Settle tick counts a stance reset can draw: the only thing that differs between resets."""
        low, high = self.config.settle_ticks
        return range(low, high + 1)

    @property
    def hind_offset(self) -> np.ndarray:
        """The policy's hind offsets (RR_hip, RL_hip, RR_knee, RL_knee), rad."""
        return self.walker.hind_offset

    # --- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """New episode. ``options={"settle_ticks": n}`` fixes the stance reset's settle instead of drawing it."""
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - {"settle_ticks"})
        if unknown:
            raise ValueError(f"unknown reset options {', '.join(unknown)}; the env knows settle_ticks")
        self.robot.new_episode(self.np_random)  # this episode's robot (nominal: nothing drawn)
        if self.config.reset_mode == "transition":
            info = self._stand_up_from_quadruped()
        else:
            info = self._spawn_in_stance(options.get("settle_ticks"))
        progressive = False
        if self._progressive is not None:  # drawn only when asked for: other runs' streams stay as they were
            progressive = bool(self.np_random.random() < self.config.progressive_starts)
            self.walker.set_progressive(self._progressive if progressive else None)
        true = self.robot.true_state()
        self._state = self.robot.read_state(true)
        self.walker.set_theta(self._theta)
        self.walker.start(self._state.pitch)  # the pitch the sensors read when the stand-up ended
        self._true_pitch_ref = true.pitch
        self._x_start = float(true.base_pos[0])
        self._steps = 0
        return self._observation(), {"pitch_ref": self.walker.pitch_ref, "x": self._x_start,
                                     "latency_steps": self.robot.latency_steps, "progressive": progressive, **info}

    def _spawn_in_stance(self, settle: int | None = None) -> dict:
        pose = self._pose
        # gains first: the reset holds the stance with the current gains (and a latency queue starts from that hold)
        self.robot.set_gains(*self.config.model_options.gains(self.config.robot_params))
        self.sim.reset(pose.q, pose.base_pos, pose.base_quat)
        lo, hi = self.config.settle_ticks
        settle = int(self.np_random.integers(lo, hi + 1)) if settle is None else int(settle)
        if settle < 0:
            raise ValueError(f"settle_ticks must be >= 0, got {settle}")
        if settle:
            self.sim.step(settle)
        return {"settle_ticks": settle}

    def _stand_up_from_quadruped(self) -> dict:
        """Settle on four legs from a perturbed start, then the quadruped -> bipedal transition (paper section II)."""
        result = stand_up(self.sim, rng=self.np_random)
        self.robot.set_gains(*self.config.model_options.gains(self.config.robot_params))
        self.sim.command(result.final_targets)
        return {"transition_success": result.success, "transition_duration": result.duration}

    def step(self, action):
        action = checked_action(action, self.action_space)  # a misshapen or non-finite action raises
        c = self.config
        targets, _ = self.walker.step(self._state, action)
        self.robot.send(self.walker.command(targets))
        self._steps += 1
        state = self.robot.true_state()
        self._state = self.robot.read_state(state)

        x = float(state.base_pos[0])
        distance = x - self._x_start
        # the action that reached the joints: a itself at full weight, less during a progressive start's ramp
        terms = self.reward_terms(state, self.walker.executed_action, self.walker.limit_hit)
        reward = float(sum(terms.values()))
        pitch_error = state.pitch - self._true_pitch_ref
        terminated = self.has_fallen(state)
        truncated = self._steps >= c.max_steps and not terminated
        info = {
            "reward_terms": terms,
            "distance": distance,
            "x": x,
            "height": state.height,
            "pitch_error": pitch_error,
            "limit_hit": self.walker.limit_hit,
            "fallen": state.fallen,
            "finite": state.finite,
            "steps": self._steps,
            **{f"reward_{name}": value for name, value in terms.items()},  # flat, gymnasium v5 style
        }
        return self._observation(), reward, terminated, truncated, info

    def reward_terms(self, state, action, limit_hit: bool) -> dict:
        """The named terms of the reward (paper eq. 3) of a step that ended in the true ``state``:
        ``action`` is the clipped RL action of the step (8,), ``limit_hit`` whether a target reached
        its range. The deployment runtime scores its simulated episodes with it as well."""
        return reward_terms(self.config, state, self._x_start, action, limit_hit)

    def has_fallen(self, state) -> bool:
        """The episode's end (a fall): |pitch - pitch_ref| past the limit, the torso too low, or physics diverged."""
        c = self.config
        pitch_error = state.pitch - self._true_pitch_ref
        return bool(abs(pitch_error) > c.pitch_limit or state.height < c.min_height or not state.finite)

    @property
    def sensor_state(self):
        """What the sensors reported at the last reset or step: the controller's and the policy's input."""
        return self._state

    def _observation(self) -> np.ndarray:
        return self.walker.observation(self._state)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.sim.model)
        return self._renderer.frame(self.sim.data)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # GL contexts do not pickle; a copy renders with a new one
        return state

