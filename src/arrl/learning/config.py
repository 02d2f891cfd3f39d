"""The training configuration of ``arrl train`` and its presets."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, field
from pathlib import Path

from arrl.envs import EPISODE_STEPS  # the original counts the optimiser budget in episodes (t_max / 1000 / H)
from arrl.learning.agents import AGENTS, DEFAULT_LEARNING_RATE, RLConfig
from arrl.learning.optimisers import OPTIMISERS

# BipedalWalkEnv options that have a TrainConfig field of their own (so env_kwargs must not set them)
_OWN_ENV_FIELDS = ("gait", "base_controller", "residual_scale", "residual_form", "profile")


@dataclass
class TrainConfig:
    """One training run. Family: ARRL (agent + optimiser), pure RL (optimiser "none"),
    pure black-box (agent "none"). Defaults are the paper's settings (``--preset paper``)."""

    agent: str = "td3"  # "td3", "sac", "ppo", "none", or "module:Class" of any SB3-API agent
    optimiser: str = "cmaes"  # "cmaes", "tbpsa", "bo" or "none"
    gait: str = "rose"  # hind-leg gait of the base controller: line, sine, rose, triangle
    steps: int = 3_000_000  # t_max: env steps of the main phase (RL, or the black-box search)
    seed: int = 0
    residual_scale: float = 0.2  # ARRL: executed action = residual_scale * RL action + base controller
    residual_form: str = "additive"  # "additive" (paper eq., section III-C) or "integrated" (the original's hind offsets)
    profile: str = "nominal"  # reality-gap profile of the training envs (nominal, randomised:R, ...)
    eval_profile: str = "nominal"  # profile of the evaluations that pick the best policy
    n_envs: int = 1  # training envs of the RL phase, one per subprocess when > 1
    episodes_per_update: int = 10  # H: training episodes per optimiser step (pure black-box: 1)
    optimiser_warmup_episodes: int = 1000  # episodes with the initial theta' before the optimiser's first ask
    # (after a black-box warm start: episodes of the RL phase with the best theta' before it tells again)
    optimiser_budget: int | None = None  # optimiser steps; None: steps / 1000 / H (+ the warm start), resolved at once
    optimiser_sigma: float = 0.2  # initial step size of the optimiser in the unit cube of theta'
    optimiser_restarts: int = 1  # cmaes: CMA-ES runs side by side, the best continues after a third of the budget
    bb_warmstart_episodes: int = 0  # pure black-box episodes (zero RL action) before RL starts
    # profile of the warm start and its finalists (None: the training profile). On a randomised robot
    # the black-box search settles on standing still (it never falls), so the quick preset searches
    # the walking gait on the nominal robot and leaves robustness to the residual
    bb_warmstart_profile: str | None = None
    bb_warmstart_episodes_per_update: int = 1  # H of the warm start: episodes (resets) scored per theta'
    bb_warmstart_finalists: int = 0  # the warm start's best N theta' run once from every reset settle; RL
    # starts from the best of them that never fell (0: from the optimiser's recommendation)
    eval_every: int = 10_000  # env steps between evaluations
    eval_episodes: int = 5  # deterministic episodes per evaluation
    checkpoint_every: int = 10_000  # env steps between checkpoints, in every phase (the RL phase's at rollout starts)
    checkpoint_minutes: float | None = 10.0  # also checkpoint after this many minutes of wall time (None: steps only)
    video_seconds: float = 20.0  # length of the best policy's video at the end (0: no video)
    rl: RLConfig = field(default_factory=RLConfig)
    env_kwargs: dict = field(default_factory=dict)  # extra BipedalWalkEnv arguments
    history: list = field(default_factory=list)  # what resumes changed: [{"time": ..., "steps": [old, new]}]

    def __post_init__(self):
        if isinstance(self.rl, dict):
            self.rl = RLConfig(**{**self.rl, "net_arch": tuple(self.rl.get("net_arch", RLConfig.net_arch))})
        if self.agent == "none" and self.optimiser == "none":
            raise ValueError("agent 'none' with optimiser 'none' trains nothing; pick an agent, an optimiser or both")
        if self.agent != "none" and self.agent not in AGENTS and ":" not in self.agent:
            raise ValueError(f"unknown agent {self.agent!r}; choose from {', '.join(AGENTS)}, none, or 'module:Class'")
        if self.optimiser != "none" and self.optimiser not in OPTIMISERS:
            raise ValueError(f"unknown optimiser {self.optimiser!r}; choose from {', '.join(OPTIMISERS)}, none")
        from arrl.controllers.base_controller import GAITS

        if self.gait not in GAITS:
            raise ValueError(f"unknown gait {self.gait!r}; choose from {', '.join(GAITS)}")
        if self.optimiser_restarts < 1 or (self.optimiser_restarts > 1 and self.optimiser != "cmaes"):
            raise ValueError(f"optimiser_restarts must be >= 1, and > 1 only for cmaes; got {self.optimiser_restarts} "
                             f"for {self.optimiser}")
        clash = sorted(set(self.env_kwargs) & set(_OWN_ENV_FIELDS))
        if clash:
            raise ValueError(f"env_kwargs must not set {', '.join(clash)}: they are TrainConfig fields of their own")
        from arrl.envs.bipedal import BipedalWalkConfig

        BipedalWalkConfig(residual_form=self.residual_form)  # an unknown name fails here
        known = {f.name for f in dataclasses.fields(BipedalWalkConfig)}
        unknown = sorted(set(self.env_kwargs) - known)
        if unknown:
            raise ValueError(f"env_kwargs: unknown BipedalWalkConfig fields {', '.join(unknown)}")
        try:  # the env's own checks, now rather than when the first env is built
            BipedalWalkConfig(**self.env_kwargs)
        except (TypeError, ValueError) as error:
            raise ValueError(f"env_kwargs: {error}") from None
        for name in ("profile", "eval_profile", "bb_warmstart_profile"):
            if getattr(self, name) is not None:
                try:
                    BipedalWalkConfig(profile=getattr(self, name))
                except ValueError as error:
                    raise ValueError(f"{name}: {error}") from None
        for name in ("steps", "episodes_per_update", "bb_warmstart_episodes_per_update", "eval_every",
                     "eval_episodes", "checkpoint_every", "n_envs"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.checkpoint_minutes is not None and not self.checkpoint_minutes > 0:
            raise ValueError(f"checkpoint_minutes must be > 0 or None, got {self.checkpoint_minutes}")
        for name in ("optimiser_warmup_episodes", "bb_warmstart_episodes", "bb_warmstart_finalists", "video_seconds"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.residual_scale >= 0:
            raise ValueError(f"residual_scale must be >= 0, got {self.residual_scale}")
        if not self.optimiser_sigma > 0:
            raise ValueError(f"optimiser_sigma must be > 0, got {self.optimiser_sigma}")
        if self.optimiser_budget is not None and self.optimiser_budget < 1:
            raise ValueError(f"optimiser_budget must be >= 1 or None, got {self.optimiser_budget}")
        if self.family != "arrl":
            self.bb_warmstart_episodes = 0  # a black-box warm start only makes sense before ARRL
        if self.family == "bb":
            self.episodes_per_update = 1  # pure black-box tells after every episode, from the first
            self.optimiser_warmup_episodes = 0
        if self.family == "rl":
            self.residual_scale = 1.0  # the agent drives the joints alone
        # config.json says everything a run used: no "null" for a value chosen later
        if self.agent != "none" and self.rl.learning_rate is None:
            self.rl.learning_rate = DEFAULT_LEARNING_RATE.get(self.agent, DEFAULT_LEARNING_RATE["sac"])
        if self.optimiser != "none" and self.optimiser_budget is None:
            self.optimiser_budget = self.resolved_budget()

    @property
    def family(self) -> str:
        if self.agent == "none":
            return "bb"
        return "rl" if self.optimiser == "none" else "arrl"

    @property
    def episode_steps(self) -> int:
        """Steps of a full (truncated) episode of the run's env."""
        return int(self.env_kwargs.get("max_steps", EPISODE_STEPS))

    def resolved_budget(self) -> int:
        """Optimiser steps: the given budget, or t_max / 1000 / H as in the original."""
        if self.optimiser_budget is not None:
            return int(self.optimiser_budget)
        main = max(self.steps // EPISODE_STEPS // self.episodes_per_update, 1)
        return main + -(-self.bb_warmstart_episodes // self.bb_warmstart_episodes_per_update)

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS = {
    # The paper's settings (section IV-A and the original code): 3e6 steps, H = 10, optimiser after 1000
    # episodes, plain TD3 on one env, the nominal robot, and the paper's additive residual
    # a' = pi_theta + pi_theta' (section III-C; the original code's integrated form is --residual-form integrated).
    "paper": {"residual_form": "additive", "profile": "nominal", "n_envs": 1},
    # Sized for 30 minutes on 2 cores (docs/learning.md, README "Training" for the figures).
    # 1. A pure black-box warm start on the nominal robot (zero RL action, at simulator speed):
    #    400 CMA steps, each theta' scored on 2 resets, from three CMA-ES side by side with a wide
    #    first step (the fast Rose gaits lie on a narrow ridge of omega and A). On the randomised
    #    robot the same search settles on standing still, which never falls. Its 5 best run from
    #    every reset; the agent starts from the best that never fell.
    # 2. ARRL on the randomised robot: SB3 PPO (about 9x TD3's env steps/s here) over 2 envs in
    #    subprocesses, the paper's additive residual, zero-initialised action layer and a small
    #    initial std (log-std -3: 0.05 per action, 0.0075 rad on the hind targets). The tuned gait
    #    is that sensitive: on randomised:0.1 it falls in 11 of 20 episodes alone, 13 of 20 under
    #    noise of std 0.05 and 20 of 20 under std 0.22 (log-std -1.5), where the optimiser's
    #    fitness would score the noise. The integrated form turns any noise into a random walk of
    #    the hind offsets. The same CMA continues with H = 3 after 20 episodes, told only returns
    #    of episodes that ran with its candidate.
    "quick": {
        "agent": "ppo",
        "optimiser": "cmaes",
        "gait": "rose",
        "residual_form": "additive",
        "profile": "randomised:0.1",
        "eval_profile": "randomised:0.1",
        "n_envs": 2,
        "steps": 1_500_000,
        "episodes_per_update": 3,
        "optimiser_warmup_episodes": 20,
        "optimiser_sigma": 0.5,
        "optimiser_restarts": 3,
        "bb_warmstart_episodes": 800,
        "bb_warmstart_profile": "nominal",
        "bb_warmstart_episodes_per_update": 2,
        "bb_warmstart_finalists": 5,
        "eval_every": 100_000,
        "checkpoint_every": 100_000,
        "rl": {"net_arch": (128, 128), "n_steps": 1024, "batch_size": 256, "n_epochs": 10, "log_std_init": -3.0},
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


def resolve_config(preset: str = "quick", file: str | Path | None = None, **overrides) -> TrainConfig:
    """Preset, then the JSON config file, then explicit overrides (None values are ignored)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    merged = _merge(asdict(TrainConfig()), PRESETS[preset])
    if file is not None:
        merged = _merge(merged, read_config_fields(file))
    explicit = {k: v for k, v in overrides.items() if v is not None}
    merged = _merge(merged, explicit)
    if merged["optimiser"] != "cmaes" and "optimiser_restarts" not in explicit:
        merged["optimiser_restarts"] = 1  # a preset's CMA restarts do not apply to TBPSA or BO
    unknown_rl = set(merged["rl"]) - {f.name for f in dataclasses.fields(RLConfig)}
    if unknown_rl:
        raise ValueError(f"unknown rl config fields: {', '.join(sorted(unknown_rl))}")
    return TrainConfig(**merged)
