"""The training configuration of ``arrl train`` and its presets."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from arrl import limits
from arrl.envs.bipedal import BipedalWalkConfig
from arrl.robots import DEFAULT_ROBOT
from arrl.learning.agents import AGENTS, DEFAULT_LEARNING_RATE, RLConfig, check_agent_class
from arrl.learning.optimisers import OPTIMISERS
from arrl.learning.scheduler import FITNESSES
from arrl.typed import check_fields, conform, conform_instance, field_types

FITNESS_EPISODES = ("training", "policy_mean")  # TrainConfig.fitness_episodes
DEFAULT_PRESET = "quick"  # what ``arrl train`` runs without arguments

# BipedalWalkConfig fields a run sets through TrainConfig fields of their own (base_controller: off
# for pure RL), so its env options must not set them
_OWN_ENV_FIELDS = ("robot", "gait", "base_controller", "residual_scale", "residual_form", "profile")
# ... and those that are no option of a run's envs: theta' is the optimiser's (from a random start),
# the robot and its model are the nominal ones under the run's reality-gap profile
_NOT_ENV_OPTIONS = ("theta", "controller", "params", "model_options")


class _EnvOptions:
    """The behaviour of :class:`TrainEnvConfig`; its fields are generated from BipedalWalkConfig below."""

    def __post_init__(self):
        types = field_types(BipedalWalkConfig)  # the env's own field types
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, conform(getattr(self, f.name), types[f.name], f.name))
        try:  # the env's own checks, now rather than when the first env is built
            BipedalWalkConfig(**self.to_dict())
        except (TypeError, ValueError) as error:
            raise ValueError(str(error)) from None

    @classmethod
    def from_dict(cls, options: dict) -> TrainEnvConfig:
        """From ``env_kwargs`` of a config file; ValueError naming a key that is not an option of a run's env."""
        clash = sorted(set(options) & set(_OWN_ENV_FIELDS))
        if clash:
            raise ValueError(f"env_kwargs must not set {', '.join(clash)}: they are TrainConfig fields of their own")
        other = sorted(set(options) & set(_NOT_ENV_OPTIONS))
        if other:
            raise ValueError(f"env_kwargs must not set {', '.join(other)}: a run's theta' comes from its optimiser, "
                             "its robot from its profile")
        unknown = sorted(set(options) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"env_kwargs: unknown BipedalWalkConfig fields {', '.join(unknown)}")
        try:
            return cls(**options)
        except ValueError as error:
            raise ValueError(f"env_kwargs: {error}") from None

    def to_dict(self) -> dict:
        """Keyword arguments of BipedalWalkEnv (and ``env_kwargs`` of config.json)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


# The options of a run's envs: every BipedalWalkConfig field but those above, with its type, default
# and documentation there (one source of truth); config.json holds them all under "env_kwargs".
TrainEnvConfig = dataclasses.make_dataclass(
    "TrainEnvConfig",
    [(f.name, f.type, dataclasses.field(default=f.default)) for f in dataclasses.fields(BipedalWalkConfig)
     if f.name not in _OWN_ENV_FIELDS + _NOT_ENV_OPTIONS],
    bases=(_EnvOptions,), frozen=True)
TrainEnvConfig.__module__ = __name__  # picklable, for the subprocess envs
TrainEnvConfig.__doc__ = ("The bipedal env options of a training run: the fields of BipedalWalkConfig but gait, "
                          "robot, base_controller, residual_scale, residual_form, profile (TrainConfig's own), theta, "
                          "controller, params and model_options, with BipedalWalkConfig's defaults.")


def family_of(agent: str, optimiser: str) -> str:
    """"bb" (pure black-box, agent none), "rl" (pure RL, optimiser none) or "arrl"."""
    if agent == "none":
        return "bb"
    return "rl" if optimiser == "none" else "arrl"


FAMILY_NAMES = {"arrl": "ARRL", "rl": "pure RL (optimiser none)", "bb": "pure black-box (agent none)"}
# TrainConfig fields whose value a family fixes, because it lacks the part they tune (and why). Left
# unset (None) they take that value, or ARRL's default; set to another value, the config is refused.
ARRL_DEFAULTS = {"episodes_per_update": 10, "optimiser_warmup_episodes": 1000, "bb_warmstart_episodes": 0,
                 "residual_scale": 0.2}
FAMILY_FIXED = {
    "arrl": {},
    "rl": {"bb_warmstart_episodes": (0, "a black-box warm start only runs before ARRL"),
           "residual_scale": (1.0, "the agent drives the joints alone")},
    "bb": {"bb_warmstart_episodes": (0, "a black-box warm start only runs before ARRL"),
           "optimiser_warmup_episodes": (0, "the optimiser is told from the first episode")},
}
# ... the env options that only ARRL has a use for (a value outside it is refused; a preset's is dropped) ...
ARRL_ONLY_ENV_OPTIONS = {
    "progressive_starts": (0.0, "it ramps in a gait and then a residual, which only ARRL's RL phase has"),
}
# ... and those whose default a family changes, left free to set: pure black-box scores each theta'
# on one episode (the paper's H = 1; `arrl gait-search` on 2)
FAMILY_DEFAULTS = {"bb": {"episodes_per_update": 1}}


def applicable(values: dict, agent: str, optimiser: str) -> dict:
    """The values of a preset or of a sweep's shared overrides that apply to a run of ``agent`` and
    ``optimiser``: without the fields its family fixes or defaults otherwise, the warm start's outside
    ARRL and the CMA-ES restarts with another optimiser."""
    family = family_of(agent, optimiser)
    own = set(FAMILY_FIXED[family]) | set(FAMILY_DEFAULTS.get(family, {}))
    kept = {name: value for name, value in values.items()
            if name not in own and not (family != "arrl" and name.startswith("bb_warmstart_"))
            and not (optimiser != "cmaes" and name == "optimiser_restarts")}
    if family != "arrl" and "env_kwargs" in kept:
        kept["env_kwargs"] = {k: v for k, v in kept["env_kwargs"].items() if k not in ARRL_ONLY_ENV_OPTIONS}
    return kept


# Bounds of TrainConfig's numbers (arrl.limits: the same as the command line's options)
TRAIN_LIMITS = {"steps": limits.TRAIN_STEPS, "seed": limits.SEED, "n_envs": limits.TRAIN_ENVS,
                "eval_every": limits.TRAIN_STEPS, "checkpoint_every": limits.TRAIN_STEPS,
                "eval_episodes": limits.EPISODES, "residual_scale": limits.RESIDUAL_SCALE,
                "optimiser_budget": limits.SEARCH_BUDGET, "optimiser_sigma": limits.SEARCH_SIGMA,
                "fall_penalty": limits.FALL_PENALTY, "video_seconds": limits.VIDEO_SECONDS}


@dataclass
class TrainConfig:
    """One training run. Family: ARRL (agent + optimiser), pure RL (optimiser "none"),
    pure black-box (agent "none"). Defaults are the paper's settings (``--preset paper``)."""

    robot: str = DEFAULT_ROBOT  # the robot (arrl/robots/<name>/, or a robot folder's path); a run stays on it
    agent: str = "td3"  # "td3", "sac", "ppo", "none", or "module:Class" of any SB3-API agent
    optimiser: str = "cmaes"  # "cmaes", "tbpsa", "bo" or "none"
    gait: str = "rose"  # hind-leg gait of the base controller: line, sine, rose, triangle
    steps: int = 3_000_000  # t_max: env steps of the main phase (RL, or the black-box search)
    seed: int = 0
    # ARRL: executed action = residual_scale * RL action + base controller. Fields set to None take the
    # family's value (FAMILY_FIXED, else ARRL_DEFAULTS): config.json holds the resolved one
    residual_scale: float | None = None
    residual_form: str = "additive"  # "additive" (paper eq., section III-C) or "integrated" (the original's hind offsets)
    profile: str = "nominal"  # reality-gap profile of the training envs (nominal, randomised:R, ...)
    eval_profile: str = "nominal"  # profile of the evaluations that pick the best policy
    n_envs: int = 1  # training envs of the RL phase, one per subprocess when > 1 (unless env_workers says otherwise)
    # subprocesses the training envs are spread over: 0, all in the trainer's process; k, k workers each
    # stepping its share of the envs in turn (many envs on few cores: one message per worker and step);
    # None: one per env, a single env in the trainer's process (resolved so in config.json)
    env_workers: int | None = None
    episodes_per_update: int | None = None  # H: training episodes per optimiser step (None: the family's; pure
    # black-box: the episodes each theta' is scored on)
    # episodes with the initial theta' before the optimiser's first ask (None: the family's); after a
    # black-box warm start: episodes of the RL phase with the best theta' before it tells again
    optimiser_warmup_episodes: int | None = None
    # optimiser steps; None: steps / episode_steps / H (+ the warm start), resolved at once
    optimiser_budget: int | None = None
    optimiser_sigma: float = 0.2  # initial step size of the optimiser in the unit cube of theta'
    optimiser_restarts: int = 1  # cmaes: CMA-ES runs side by side, the best continues after a third of the budget
    # pure black-box episodes (zero RL action) before RL starts (None: the family's)
    bb_warmstart_episodes: int | None = None
    # profile of the warm start and its finalists (None: the training profile, resolved at once). On a
    # randomised robot the black-box search settles on standing still (it never falls), so the quick preset searches
    # the walking gait on the nominal robot and leaves robustness to the residual
    bb_warmstart_profile: str | None = None
    bb_warmstart_episodes_per_update: int = 1  # H of the warm start: episodes (resets) scored per theta'
    bb_warmstart_finalists: int = 0  # the warm start's best N theta' run once from every reset settle; RL
    # starts from the best of them that never fell (0: from the optimiser's recommendation)
    # the black-box search of theta' (the pure black-box family; the resets also in the warm start) and the
    # fitness of every optimiser step; `arrl gait-search` is this search with its own defaults
    theta0: str | tuple[float, ...] = "random"  # the optimiser's first theta': "random" in its ranges from the
    # seed (the paper), "middle" of the ranges, or values in THETA_NAMES order
    fitness: str = "return"  # an optimiser step minimises -mean "return" or -mean "distance" (m) of its episodes
    fall_penalty: float = 0.0  # ... plus this times the fraction of its episodes that fell (ended early)
    # the episodes that score an optimiser step of the RL phase: "training", the training episodes that
    # ran with its theta' (Algorithm 1; the policy explores in them), or "policy_mean", H episodes of its
    # own run between rollouts with the policy's mean action on the training profile (no training data,
    # not counted as env steps): the fitness then measures theta' under the policy, not the exploration
    fitness_episodes: str = "training"
    bb_resets: str = "random"  # resets of zero-action episodes: "random" (drawn from the env's stream), or
    # "spread": a theta's H episodes start from settles spread evenly over the reset range (at most one per
    # settle), reset seed `seed`, the same for every theta' (candidates compared on equal terms)
    bb_finalists: int = 0  # pure black-box: at the end the best N theta' run once from every reset settle and
    # the best that never fell is the result, its return breaking ties (0: the optimiser's recommendation)
    eval_every: int = 10_000  # env steps between evaluations
    eval_episodes: int = 5  # deterministic episodes per evaluation
    checkpoint_every: int = 10_000  # env steps between checkpoints, in every phase (the RL phase's at rollout starts)
    checkpoint_minutes: float | None = 10.0  # also checkpoint after this many minutes of wall time (None: steps only)
    video_seconds: float = 20.0  # length of the best policy's video at the end (0: no video)
    rl: RLConfig = field(default_factory=RLConfig)
    env_kwargs: TrainEnvConfig = field(default_factory=TrainEnvConfig)  # the env's other options (JSON: a dict)
    history: list = field(default_factory=list)  # what resumes changed: [{"time": ..., "steps": [old, new]}]

    def __post_init__(self):
        # types first, every field (nested rl and env_kwargs by their own classes): a string, a bool or a
        # NaN is refused here, naming its key, before anything compares it or an env is built
        conform_instance(self, skip=("rl", "env_kwargs"))
        if isinstance(self.rl, dict):
            self.rl = RLConfig(**check_fields(RLConfig, self.rl, "rl."))
        elif not isinstance(self.rl, RLConfig):
            raise ValueError(f"rl must be a table (JSON object) of RLConfig fields, got {self.rl!r}")
        if not isinstance(self.env_kwargs, (dict, TrainEnvConfig)):
            raise ValueError(f"env_kwargs must be a table (JSON object) of env options, got {self.env_kwargs!r}")
        for name, limit in TRAIN_LIMITS.items():
            if getattr(self, name) is not None:
                limit.check(name, getattr(self, name))
        if self.agent == "none" and self.optimiser == "none":
            raise ValueError("agent 'none' with optimiser 'none' trains nothing; pick an agent, an optimiser or both")
        if self.agent != "none" and self.agent not in AGENTS and ":" not in self.agent:
            raise ValueError(f"unknown agent {self.agent!r}; choose from {', '.join(AGENTS)}, none, or 'module:Class'")
        if ":" in self.agent:  # imported and checked now, not after a warm start of minutes
            check_agent_class(self.agent)
        if self.optimiser != "none" and self.optimiser not in OPTIMISERS:
            raise ValueError(f"unknown optimiser {self.optimiser!r}; choose from {', '.join(OPTIMISERS)}, none")
        from arrl.controllers.base_controller import GAITS

        if self.gait not in GAITS:
            raise ValueError(f"unknown gait {self.gait!r}; choose from {', '.join(GAITS)}")
        if self.optimiser_restarts < 1 or (self.optimiser_restarts > 1 and self.optimiser != "cmaes"):
            raise ValueError(f"optimiser_restarts must be >= 1, and > 1 only for cmaes; got {self.optimiser_restarts} "
                             f"for {self.optimiser}")
        if isinstance(self.env_kwargs, dict):
            self.env_kwargs = TrainEnvConfig.from_dict(self.env_kwargs)
        BipedalWalkConfig(residual_form=self.residual_form)  # an unknown name fails here
        for name, (fixed, why) in ARRL_ONLY_ENV_OPTIONS.items():
            value = getattr(self.env_kwargs, name)
            if self.family != "arrl" and value != fixed:
                raise ValueError(f"env_kwargs.{name} {value} contradicts {FAMILY_NAMES[self.family]}: {why}; "
                                 f"leave it unset or set it to {fixed:g}")
        self._resolve_family_fields()
        if self.bb_warmstart_profile is None:
            self.bb_warmstart_profile = self.profile
        for name in ("profile", "eval_profile", "bb_warmstart_profile"):
            if getattr(self, name) is not None:
                try:
                    BipedalWalkConfig(robot=self.robot, profile=getattr(self, name))
                except ValueError as error:
                    raise ValueError(f"{name}: {error}") from None
        for name in ("steps", "episodes_per_update", "bb_warmstart_episodes_per_update", "eval_every",
                     "eval_episodes", "checkpoint_every", "n_envs"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.env_workers is None and isinstance(self.n_envs, int):
            self.env_workers = self.n_envs if self.n_envs > 1 else 0
        if (isinstance(self.env_workers, bool) or not isinstance(self.env_workers, int)
                or not 0 <= self.env_workers <= self.n_envs):
            raise ValueError(f"env_workers must be None or an integer in [0, n_envs = {self.n_envs}], "
                             f"got {self.env_workers!r}")
        if self.checkpoint_minutes is not None and not self.checkpoint_minutes > 0:
            raise ValueError(f"checkpoint_minutes must be > 0 or None, got {self.checkpoint_minutes}")
        for name in ("optimiser_warmup_episodes", "bb_warmstart_episodes", "bb_warmstart_finalists", "bb_finalists",
                     "fall_penalty", "video_seconds"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.residual_scale >= 0:
            raise ValueError(f"residual_scale must be >= 0, got {self.residual_scale}")
        if not self.optimiser_sigma > 0:
            raise ValueError(f"optimiser_sigma must be > 0, got {self.optimiser_sigma}")
        if self.optimiser_budget is not None and self.optimiser_budget < 1:
            raise ValueError(f"optimiser_budget must be >= 1 or None, got {self.optimiser_budget}")
        if self.fitness not in FITNESSES:
            raise ValueError(f"fitness must be one of {', '.join(FITNESSES)}, got {self.fitness!r}")
        if self.fitness_episodes not in FITNESS_EPISODES:
            raise ValueError(f"fitness_episodes must be one of {', '.join(FITNESS_EPISODES)}, "
                             f"got {self.fitness_episodes!r}")
        if self.fitness_episodes == "policy_mean" and self.family != "arrl":
            raise ValueError(f"fitness_episodes 'policy_mean' needs an agent and an optimiser (ARRL); "
                             f"{FAMILY_NAMES[self.family]} has no policy mean to score theta' with")
        if self.bb_resets not in ("random", "spread"):
            raise ValueError(f"bb_resets must be 'random' or 'spread', got {self.bb_resets!r}")
        if self.theta0 not in ("random", "middle"):
            from arrl.controllers.base_controller import as_theta

            try:
                self.theta0 = tuple(map(float, as_theta(self.theta0, self.gait, self.env_kwargs.gait_ranges)))
            except (TypeError, ValueError) as error:
                raise ValueError(f"theta0 must be 'random', 'middle' or theta' values: {error}") from None
        # config.json says everything a run used: no "null" for a value chosen later
        if self.agent != "none" and self.rl.learning_rate is None:
            self.rl.learning_rate = DEFAULT_LEARNING_RATE.get(self.agent, DEFAULT_LEARNING_RATE["sac"])
        if self.optimiser != "none" and self.optimiser_budget is None:
            self.optimiser_budget = self.resolved_budget()

    def _resolve_family_fields(self) -> None:
        """None: the family's value; a value the family contradicts: ValueError naming both."""
        for name, (fixed, why) in FAMILY_FIXED[self.family].items():
            value = getattr(self, name)
            if value is not None and value != fixed:
                raise ValueError(f"{name} {value} contradicts {FAMILY_NAMES[self.family]}: {why}; "
                                 f"leave it unset or set it to {fixed}")
            setattr(self, name, fixed)
        for name, default in {**ARRL_DEFAULTS, **FAMILY_DEFAULTS.get(self.family, {})}.items():
            if getattr(self, name) is None:
                setattr(self, name, default)

    @property
    def family(self) -> str:
        return family_of(self.agent, self.optimiser)

    @property
    def episode_steps(self) -> int:
        """Steps of a full (truncated) episode of the run's env."""
        return self.env_kwargs.max_steps

    def resolved_budget(self) -> int:
        """Optimiser steps: the given budget, or t_max / episode_steps / H as in the original."""
        if self.optimiser_budget is not None:
            return int(self.optimiser_budget)
        main = max(self.steps // self.episode_steps // self.episodes_per_update, 1)
        return main + -(-self.bb_warmstart_episodes // self.bb_warmstart_episodes_per_update)

    def to_dict(self) -> dict:
        return asdict(self)

    def identity(self) -> dict:
        """The resolved fields that make a run what it is: all but ``steps`` and ``history``, which a
        resume may extend (a checkpoint records them, :meth:`identity_sha256` their hash)."""
        return {k: v for k, v in json.loads(json.dumps(self.to_dict(), default=list)).items()
                if k not in ("steps", "history")}

    def identity_sha256(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()


# ARRL from a walking gait: a pure black-box warm start on the nominal robot (800 CMA steps, each
# theta' scored on 2 resets, three CMA-ES side by side with a wide first step: the fast Rose gaits lie
# on a narrow ridge of omega and A; its 5 best run from every reset, the RL phase starts from the best
# that never fell), theta' held for the RL phase's first 800 episodes, then the same CMA with H = 3.
_WALKING_START = {
    "episodes_per_update": 3,
    "optimiser_warmup_episodes": 800,
    "optimiser_sigma": 0.5,
    "optimiser_restarts": 3,
    "bb_warmstart_episodes": 800,
    "bb_warmstart_profile": "nominal",
    "bb_warmstart_episodes_per_update": 2,
    "bb_warmstart_finalists": 5,
}

PRESETS = {
    # The paper's settings (section IV-A and the original code): 3e6 steps, H = 10, optimiser after 1000
    # episodes, plain TD3 on one env, the nominal robot, and the paper's additive residual
    # a' = pi_theta + pi_theta' (section III-C; the original code's integrated form is --residual-form integrated).
    "paper": {"residual_form": "additive", "profile": "nominal", "n_envs": 1},
    # Sized for 30 minutes on 2 cores (docs/training.md; figures: docs/results/training.md).
    # 1. A pure black-box warm start on the nominal robot (zero RL action, at simulator speed):
    #    400 CMA steps, each theta' scored on 2 resets, from three CMA-ES side by side with a wide
    #    first step, because the fast Rose gaits lie on a narrow ridge of omega and A. It searches the
    #    nominal robot because on the randomised one a fall costs more than walking earns, and the
    #    search settles on standing still. Its 5 best run from every reset; the agent starts from the
    #    best that never fell.
    # 2. ARRL on the randomised robot: sb3-contrib's ARS, a linear residual searched in its weights,
    #    so that no step's joint targets carry exploration noise (the fast gaits fall under it), over
    #    2 envs in subprocesses, each playing a candidate's episode whole; the paper's additive
    #    residual (the integrated form turns noise into a random walk of the hind offsets); a
    #    zero-initialised policy. The policy sees the gait clock (sin, cos of the cycle phase), so a
    #    linear residual can shape each stride, and eq. 3's distance term counts twice: the warm
    #    start's gait sits at the paper's bounds of dx and omega, so walking faster is the residual's
    #    job. For its first 800 episodes theta' holds the warm start's choice, so the residual learns
    #    over a fixed base (as in residual policy learning); then the same CMA continues with H = 3,
    #    told only returns of episodes that ran with its candidate. The ``rl`` values below are PPO's,
    #    used by --agent ppo; ARS takes its own defaults (learning/agents.py).
    "quick": {
        "agent": "ars",
        "optimiser": "cmaes",
        "gait": "rose",
        "residual_form": "additive",
        "profile": "randomised:0.1",
        "eval_profile": "randomised:0.1",
        "n_envs": 2,
        "steps": 1_500_000,
        **_WALKING_START,
        "eval_every": 100_000,
        "checkpoint_every": 100_000,
        "rl": {"net_arch": (128, 128), "n_steps": 1024, "batch_size": 256, "n_epochs": 10, "log_std_init": -1.5},
        # 3. Half the RL phase's training episodes start under progressive deployment's ramps (paper
        #    eqs. 8-9), so the residual also learns from the states a progressive start passes through
        #    (docs/learning.md, progressive starts).
        "env_kwargs": {"progressive_starts": 0.5, "observe_gait_state": True, "distance_weight": 2.0},
    },
    # The paper's own method at its full budget (section IV-A: TD3 + CMAES on Rose, 3e6 RL env steps,
    # the additive residual), on the randomised robot, at FastTD3's pace on 2 cores: 16 envs over 2
    # worker processes, one (256, 256) TD3 update of batch 256 per 16 env steps (the paper: one per step,
    # 3e6 updates, hours on a CPU). ARRL starts as the quick preset does, from the black-box warm start's
    # walking gait (800 episodes on the nominal robot, its 5 finalists), holding it for the RL phase's
    # first 800 episodes, then CMA with H = 3: from the paper's random first theta' every episode falls
    # within a second. Pure RL and pure black-box runs of this preset drop the warm start.
    "paper-budget": {
        "agent": "td3",
        "optimiser": "cmaes",
        "gait": "rose",
        "residual_form": "additive",
        "profile": "randomised:0.1",
        "eval_profile": "randomised:0.1",
        "steps": 3_000_000,
        "n_envs": 16,
        "env_workers": 2,
        **_WALKING_START,
        "eval_every": 100_000,
        "checkpoint_every": 100_000,
        # each update runs while the env workers step (learning/overlap.py): 1.3x the synchronous loop
        "rl": {"net_arch": (256, 256), "batch_size": 256, "learning_starts": 10_000, "updates_per_env_step": 0.0625,
               "overlap_updates": True},
        "env_kwargs": {"observe_gait_state": True},
    },
}


def _merge(base: dict, update: dict) -> dict:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def read_config_fields(path: str | Path) -> dict:
    """TrainConfig fields from a JSON file (a user's --config, a run's config.json); ValueError naming it."""
    from arrl.learning.rundir import read_json

    data = read_json(path)
    unknown = set(data) - {f.name for f in dataclasses.fields(TrainConfig)}
    if unknown:
        raise ValueError(f"{path}: unknown config fields {', '.join(sorted(unknown))}")
    return data


def resolve_config(preset: str = DEFAULT_PRESET, file: str | Path | None = None, **overrides) -> TrainConfig:
    """Preset, then the JSON config file, then explicit overrides (None values are ignored).

    The preset's values that do not apply to the run's family are dropped (:func:`applicable`); the
    user's own (file or overrides) are kept, so that one the family contradicts is refused."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    user = read_config_fields(file) if file is not None else {}
    user = _merge(user, {k: v for k, v in overrides.items() if v is not None})
    chosen = {**PRESETS[preset], **user}
    agent, optimiser = chosen.get("agent", TrainConfig.agent), chosen.get("optimiser", TrainConfig.optimiser)
    merged = _merge(applicable(PRESETS[preset], agent, optimiser), user)
    if file is not None:
        check_config_values(user, f"{file}: ")
    try:
        return TrainConfig(**merged)
    except ValueError as error:  # a range or a combination: name the file where the key came from it
        key = re.match(r"[a-z_0-9]*", str(error)).group()  # messages start with the field they refuse
        if file is not None and key in user:
            raise ValueError(f"{file}: {error}") from None
        raise


def check_config_values(values, where: str = "") -> None:
    """The types of a mapping of TrainConfig fields (a --config file, a sweep's overrides), nested
    ``rl`` and ``env_kwargs`` included; ValueError ``"{where}{key} must be ..."`` naming the first bad key."""
    values = check_fields(TrainConfig, values, where, skip=("rl", "env_kwargs"))
    if "rl" in values:
        check_fields(RLConfig, values["rl"], f"{where}rl.")
    if "env_kwargs" in values:
        check_fields(TrainEnvConfig, values["env_kwargs"], f"{where}env_kwargs.")
