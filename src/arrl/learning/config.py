"""The training configuration of ``arrl train``: one dataclass with a docstring per field, each
family's defaults (:func:`default_config`) and the presets on top (:func:`~arrl.learning.presets.resolve_config`).

A run is ARRL (agent + optimiser), pure RL (optimiser "none") or pure black-box (agent "none").
:class:`TrainConfig`'s defaults are ARRL's, the paper's settings; :data:`FAMILY_DEFAULTS` says what
the other two families set otherwise. ``config.json`` holds every value a run used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import asdict, dataclass, field

from arrl import limits
from arrl.controllers.base_controller import GAITS, as_theta
from arrl.envs.bipedal import BipedalWalkConfig
from arrl.learning.agents import AGENTS, check_agent_class
from arrl.learning.rl_config import DEFAULT_LEARNING_RATE, RLConfig
from arrl.learning.optimisers import OPTIMISERS
from arrl.learning.scheduler import FITNESSES
from arrl.robots import DEFAULT_ROBOT
from arrl.typed import conform, conform_instance, field_types

FITNESS_EPISODES = ("training", "policy_mean")  # TrainConfig.fitness_episodes

# BipedalWalkConfig fields a run sets through TrainConfig fields of their own (base_controller: off
# for pure RL), so its env_kwargs must not set them
_OWN_ENV_FIELDS = ("robot", "gait", "base_controller", "residual_scale", "residual_form", "profile")
# ... and those that are no option of a run's envs: theta' is the optimiser's (from a random start),
# the robot and its model are the nominal ones under the run's reality-gap profile
_NOT_ENV_OPTIONS = ("theta", "controller", "params", "model_options")
# the options a run's env_kwargs may set: every other BipedalWalkConfig field, with its type,
# default and documentation there (one source of truth)
ENV_OPTIONS = tuple(f.name for f in dataclasses.fields(BipedalWalkConfig)
                    if f.name not in _OWN_ENV_FIELDS + _NOT_ENV_OPTIONS)


def family_of(agent: str, optimiser: str) -> str:
    """"bb" (pure black-box, agent none), "rl" (pure RL, optimiser none) or "arrl"."""
    if agent == "none":
        return "bb"
    return "rl" if optimiser == "none" else "arrl"


FAMILY_NAMES = {"arrl": "ARRL", "rl": "pure RL (optimiser none)", "bb": "pure black-box (agent none)"}
# What a family sets otherwise than ARRL (TrainConfig's defaults): pure RL's agent drives the joints
# alone; pure black-box scores each theta' on one episode (the paper's H = 1; `arrl gait-search` on
# 2) and is told from the first episode. A preset's or a sweep's value of these is left out of that
# family's runs (:func:`applicable`); :func:`validate` refuses the ones the family cannot run with.
FAMILY_DEFAULTS = {
    "arrl": {},
    "rl": {"residual_scale": 1.0},
    "bb": {"episodes_per_update": 1, "optimiser_warmup_episodes": 0},
}


def _limit(default, limit: limits.Limit, **kwargs):
    """A field whose number must lie in ``limit`` (arrl.limits: the command line's option the same)."""
    return field(default=default, metadata={"limit": limit}, **kwargs)


@dataclass
class TrainConfig:
    """One training run; the defaults are ARRL's at the paper's settings (``--preset paper``).
    Build one with :func:`default_config` (its family's defaults) or :func:`~arrl.learning.presets.resolve_config` (a preset)."""

    robot: str = DEFAULT_ROBOT
    """The robot (a folder under arrl/robots/, or a robot folder's path); a run stays on it."""
    agent: str = "td3"
    """"td3", "sac", "ppo", "ars", "none" (pure black-box), or "module:Class" of any SB3-API agent."""
    optimiser: str = "cmaes"
    """"cmaes", "tbpsa", "bo" or "none" (pure RL)."""
    gait: str = "rose"
    """Hind-leg gait of the base controller: line, sine, rose, triangle."""
    steps: int = _limit(3_000_000, limits.TRAIN_STEPS)
    """t_max: env steps of the main phase (RL, or the black-box search); a resume may only grow it."""
    seed: int = _limit(0, limits.SEED)
    """Seed of everything."""
    residual_scale: float = _limit(0.2, limits.RESIDUAL_SCALE)
    """ARRL: executed action = residual_scale * RL action + base controller (pure RL: 1)."""
    residual_form: str = "additive"
    """"additive" (the paper's a' = pi + pi_theta', section III-C) or "integrated" (the original code's hind offsets)."""
    profile: str = "nominal"
    """Reality-gap profile of the training envs (nominal, randomised:R, ...)."""
    eval_profile: str = "nominal"
    """Profile of the evaluations that pick the best policy."""
    n_envs: int = _limit(1, limits.TRAIN_ENVS)
    """Training envs of the RL phase, one subprocess each when more than 1 (unless env_workers says otherwise)."""
    env_workers: int | None = None
    """Subprocesses the training envs are spread over, each stepping its share in turn (many envs on few
    cores: one message per worker and step); 0: all in the trainer's process; None: one per env, a
    single env in the trainer's process."""
    episodes_per_update: int = 10
    """H: training episodes per optimiser step (pure black-box: the episodes each theta' is scored on, 1)."""
    optimiser_warmup_episodes: int = 1000
    """Episodes with the initial theta' before the optimiser's first ask (pure black-box: 0); after a
    black-box warm start, episodes of the RL phase with the best theta' before it tells again."""
    optimiser_budget: int | None = _limit(None, limits.SEARCH_BUDGET)
    """Optimiser steps; None: steps / episode steps / H (+ the warm start's)."""
    optimiser_sigma: float = _limit(0.2, limits.SEARCH_SIGMA)
    """Initial step size of the optimiser in the unit cube of theta'."""
    optimiser_restarts: int = 1
    """cmaes: CMA-ES runs side by side, the best continues after a third of the budget."""
    bb_warmstart_episodes: int = 0
    """ARRL: pure black-box episodes (zero RL action) before RL starts."""
    bb_warmstart_profile: str | None = None
    """Profile of the warm start and its finalists; None: the training profile. On a randomised robot
    the black-box search settles on standing still (it never falls), so the quick preset searches the
    walking gait on the nominal robot and leaves robustness to the residual."""
    bb_warmstart_episodes_per_update: int = 1
    """H of the warm start: episodes (resets) scored per theta'."""
    bb_warmstart_finalists: int = 0
    """The warm start's best N theta' run once from every reset settle; RL starts from the best of them
    that never fell (0: from the optimiser's recommendation)."""
    theta0: str | tuple[float, ...] = "random"
    """The optimiser's first theta': "random" in its ranges from the seed (the paper), "middle" of the
    ranges, or values in THETA_NAMES order."""
    fitness: str = "return"
    """An optimiser step minimises -mean "return" or -mean "distance" (m) of its episodes."""
    fall_penalty: float = _limit(0.0, limits.FALL_PENALTY)
    """... plus this times the fraction of its episodes that fell (ended early)."""
    fitness_episodes: str = "training"
    """The episodes that score an optimiser step of the RL phase: "training", the training episodes that
    ran with its theta' (Algorithm 1; the policy explores in them), or "policy_mean", H episodes of its
    own run between rollouts with the policy's mean action on the training profile (no training data,
    not counted as env steps): the fitness then measures theta' under the policy, not the exploration."""
    bb_resets: str = "random"
    """Resets of zero-action episodes: "random" (drawn from the env's stream), or "spread": a theta's H
    episodes start from settles spread evenly over the reset range (at most one per settle), reset seed
    `seed`, the same for every theta' (candidates compared on equal terms)."""
    bb_finalists: int = 0
    """Pure black-box: at the end the best N theta' run once from every reset settle and the best that
    never fell is the result, its return breaking ties (0: the optimiser's recommendation)."""
    eval_every: int = _limit(10_000, limits.TRAIN_STEPS)
    """Env steps between evaluations."""
    eval_episodes: int = _limit(5, limits.EPISODES)
    """Deterministic episodes per evaluation."""
    checkpoint_every: int = _limit(10_000, limits.TRAIN_STEPS)
    """Env steps between checkpoints, in every phase (the RL phase's at rollout starts)."""
    checkpoint_minutes: float | None = 10.0
    """Also checkpoint after this many minutes of wall time (None: steps only)."""
    video_seconds: float = _limit(20.0, limits.VIDEO_SECONDS)
    """Length of the best policy's video at the end (0: no video)."""
    rl: RLConfig = field(default_factory=RLConfig)
    """The agent's hyperparameters (JSON: a table, a table per algorithm in it)."""
    env_kwargs: dict = field(default_factory=dict)
    """Further keyword arguments of the run's BipedalWalkEnv, as gym.make passes them: BipedalWalkConfig's
    fields but those set above, theta, controller, params and model_options. config.json holds them all."""
    history: list = field(default_factory=list)
    """What resumes changed: [{"time": ..., "steps": [old, new]}]."""

    def __post_init__(self):
        # a file's form (tables) to the typed one, every field held to its type naming its key; then
        # every range and combination; then the values that follow from others: config.json says
        # everything a run used, no "null" for a value chosen later
        conform_instance(self, skip=("rl", "env_kwargs"))
        if isinstance(self.rl, dict):
            self.rl = RLConfig.from_dict(self.rl)
        elif not isinstance(self.rl, RLConfig):
            raise ValueError(f"rl must be a table (JSON object) of RLConfig fields, got {self.rl!r}")
        self.env_kwargs = env_options(self.env_kwargs)
        validate(self)
        if self.bb_warmstart_profile is None:
            self.bb_warmstart_profile = self.profile
        if self.env_workers is None:
            self.env_workers = self.n_envs if self.n_envs > 1 else 0
        if self.theta0 not in ("random", "middle"):
            self.theta0 = tuple(map(float, as_theta(self.theta0, self.gait, self.env_kwargs["gait_ranges"])))
        if self.agent != "none" and self.rl.learning_rate is None:
            self.rl = dataclasses.replace(
                self.rl, learning_rate=DEFAULT_LEARNING_RATE.get(self.agent, DEFAULT_LEARNING_RATE["sac"]))
        if self.optimiser != "none" and self.optimiser_budget is None:
            self.optimiser_budget = self.resolved_budget()

    @property
    def family(self) -> str:
        return family_of(self.agent, self.optimiser)

    @property
    def episode_steps(self) -> int:
        """Steps of a full (truncated) episode of the run's env."""
        return self.env_kwargs["max_steps"]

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
        resume may extend (a checkpoint records them, :meth:`identity_sha256` their hash). A checkpoint
        made before the rl tables recorded them flat, under another hash: the trainer reads its record
        back through TrainConfig, which takes the flat form, and compares the identities."""
        return {k: v for k, v in json.loads(json.dumps(self.to_dict(), default=list)).items()
                if k not in ("steps", "history")}

    def identity_sha256(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()


def env_options(values) -> dict:
    """``env_kwargs`` with every option of a run's env: the given ones held to BipedalWalkConfig's
    types and checked by it, its defaults for the rest; ValueError naming the key."""
    if not isinstance(values, dict):
        raise ValueError(f"env_kwargs must be a table (JSON object) of env options, got {values!r}")
    clash = sorted(set(values) & set(_OWN_ENV_FIELDS))
    if clash:
        raise ValueError(f"env_kwargs must not set {', '.join(clash)}: they are TrainConfig fields of their own")
    other = sorted(set(values) & set(_NOT_ENV_OPTIONS))
    if other:
        raise ValueError(f"env_kwargs must not set {', '.join(other)}: a run's theta' comes from its optimiser, "
                         "its robot from its profile")
    unknown = sorted(set(values) - set(ENV_OPTIONS))
    if unknown:
        raise ValueError(f"env_kwargs: unknown BipedalWalkConfig fields {', '.join(unknown)}")
    types = field_types(BipedalWalkConfig)
    try:
        given = {name: conform(value, types[name], name) for name, value in values.items()}
        env = BipedalWalkConfig(**given)  # the env's own checks, now rather than when the first env is built
    except (TypeError, ValueError) as error:
        raise ValueError(f"env_kwargs: {error}") from None
    return {name: conform(getattr(env, name), types[name], name) for name in ENV_OPTIONS}


def validate(config: TrainConfig) -> None:
    """Every range and combination of a typed config, before anything builds an env: ValueError
    whose message starts with the field it refuses (so that :func:`~arrl.learning.presets.resolve_config` names its file)."""
    c = config
    for f in dataclasses.fields(c):
        if "limit" in f.metadata and getattr(c, f.name) is not None:
            f.metadata["limit"].check(f.name, getattr(c, f.name))
    if c.agent == "none" and c.optimiser == "none":
        raise ValueError("agent 'none' with optimiser 'none' trains nothing; pick an agent, an optimiser or both")
    if c.agent != "none" and c.agent not in AGENTS and ":" not in c.agent:
        raise ValueError(f"unknown agent {c.agent!r}; choose from {', '.join(AGENTS)}, none, or 'module:Class'")
    if ":" in c.agent:  # imported and checked now, not after a warm start of minutes
        check_agent_class(c.agent)
    if c.optimiser != "none" and c.optimiser not in OPTIMISERS:
        raise ValueError(f"unknown optimiser {c.optimiser!r}; choose from {', '.join(OPTIMISERS)}, none")
    if c.gait not in GAITS:
        raise ValueError(f"unknown gait {c.gait!r}; choose from {', '.join(GAITS)}")
    if c.optimiser_restarts < 1 or (c.optimiser_restarts > 1 and c.optimiser != "cmaes"):
        raise ValueError(f"optimiser_restarts must be >= 1, and > 1 only for cmaes; got {c.optimiser_restarts} "
                         f"for {c.optimiser}")
    BipedalWalkConfig(residual_form=c.residual_form)  # an unknown name fails here
    _check_family(c)
    for name in ("profile", "eval_profile", "bb_warmstart_profile"):
        if getattr(c, name) is not None:
            try:
                BipedalWalkConfig(robot=c.robot, profile=getattr(c, name))
            except ValueError as error:
                raise ValueError(f"{name}: {error}") from None
    for name in ("steps", "episodes_per_update", "bb_warmstart_episodes_per_update", "eval_every",
                 "eval_episodes", "checkpoint_every", "n_envs"):
        if getattr(c, name) <= 0:
            raise ValueError(f"{name} must be > 0, got {getattr(c, name)}")
    if c.env_workers is not None and not 0 <= c.env_workers <= c.n_envs:
        raise ValueError(f"env_workers must be None or an integer in [0, n_envs = {c.n_envs}], got {c.env_workers!r}")
    if c.checkpoint_minutes is not None and not c.checkpoint_minutes > 0:
        raise ValueError(f"checkpoint_minutes must be > 0 or None, got {c.checkpoint_minutes}")
    for name in ("optimiser_warmup_episodes", "bb_warmstart_episodes", "bb_warmstart_finalists", "bb_finalists",
                 "fall_penalty", "video_seconds"):
        if not getattr(c, name) >= 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(c, name)}")
    if not c.residual_scale >= 0:
        raise ValueError(f"residual_scale must be >= 0, got {c.residual_scale}")
    if not c.optimiser_sigma > 0:
        raise ValueError(f"optimiser_sigma must be > 0, got {c.optimiser_sigma}")
    if c.optimiser_budget is not None and c.optimiser_budget < 1:
        raise ValueError(f"optimiser_budget must be >= 1 or None, got {c.optimiser_budget}")
    if c.fitness not in FITNESSES:
        raise ValueError(f"fitness must be one of {', '.join(FITNESSES)}, got {c.fitness!r}")
    if c.fitness_episodes not in FITNESS_EPISODES:
        raise ValueError(f"fitness_episodes must be one of {', '.join(FITNESS_EPISODES)}, got {c.fitness_episodes!r}")
    if c.fitness_episodes == "policy_mean" and c.family != "arrl":
        raise ValueError(f"fitness_episodes 'policy_mean' needs an agent and an optimiser (ARRL); "
                         f"{FAMILY_NAMES[c.family]} has no policy mean to score theta' with")
    if c.bb_resets not in ("random", "spread"):
        raise ValueError(f"bb_resets must be 'random' or 'spread', got {c.bb_resets!r}")
    if c.theta0 not in ("random", "middle"):
        try:
            as_theta(c.theta0, c.gait, c.env_kwargs["gait_ranges"])
        except (TypeError, ValueError) as error:
            raise ValueError(f"theta0 must be 'random', 'middle' or theta' values: {error}") from None


def _check_family(c: TrainConfig) -> None:
    """What a family cannot run with: the parts it lacks set to another value than its own."""
    lacks = []  # (name, value, the family's own value, why)
    if c.family != "arrl":
        lacks.append(("bb_warmstart_episodes", c.bb_warmstart_episodes, 0,
                      "a black-box warm start only runs before ARRL"))
    if c.family == "rl":
        lacks.append(("residual_scale", c.residual_scale, 1.0, "the agent drives the joints alone"))
    if c.family == "bb":
        lacks.append(("optimiser_warmup_episodes", c.optimiser_warmup_episodes, 0,
                      "the optimiser is told from the first episode"))
    for name, value, own, why in lacks:
        if value != own:
            raise ValueError(f"{name} {value} contradicts {FAMILY_NAMES[c.family]}: {why}; "
                             f"leave it unset or set it to {own}")
    progressive = c.env_kwargs["progressive_starts"]
    if c.family != "arrl" and progressive != 0.0:
        raise ValueError(f"env_kwargs.progressive_starts {progressive} contradicts {FAMILY_NAMES[c.family]}: it "
                         "ramps in a gait and then a residual, which only ARRL's RL phase has; leave it unset or "
                         "set it to 0")


def default_config(agent: str = TrainConfig.agent, optimiser: str = TrainConfig.optimiser, **overrides) -> TrainConfig:
    """A run of ``agent`` and ``optimiser`` at its family's defaults (:data:`FAMILY_DEFAULTS` over
    TrainConfig's), with ``overrides`` (TrainConfig fields; ``rl`` and ``env_kwargs`` as tables) on top."""
    return TrainConfig(**{**FAMILY_DEFAULTS[family_of(agent, optimiser)], "agent": agent, "optimiser": optimiser,
                          **overrides})


def applicable(values: dict, agent: str, optimiser: str) -> dict:
    """The values of a preset or of a sweep's shared overrides that apply to a run of ``agent`` and
    ``optimiser``: without the ones its family sets itself (:data:`FAMILY_DEFAULTS`), the warm start's
    and the progressive starts outside ARRL, and the CMA-ES restarts with another optimiser."""
    family = family_of(agent, optimiser)
    kept = {name: value for name, value in values.items()
            if name not in FAMILY_DEFAULTS[family] and not (family != "arrl" and name.startswith("bb_warmstart_"))
            and not (optimiser != "cmaes" and name == "optimiser_restarts")}
    if family != "arrl" and "env_kwargs" in kept:
        kept["env_kwargs"] = {k: v for k, v in kept["env_kwargs"].items() if k != "progressive_starts"}
    return kept
