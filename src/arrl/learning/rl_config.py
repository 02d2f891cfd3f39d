"""The RL settings of a run (``TrainConfig.rl``): the shared fields, and one table per kind of
learner, TD3/SAC (``off_policy``), PPO (``ppo``) and ARS (``ars``), each field with its docstring.

A flat ``rl`` table (an older file's) reads too: every field belongs to one table, so a flat key
moves into its section (:func:`nest_rl`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from arrl.typed import check_fields, conform_instance

# the original's learning rates (TD3, SAC), SB3's PPO default and sb3-contrib's ARS default
DEFAULT_LEARNING_RATE = {"td3": 1e-3, "sac": 3e-4, "ppo": 3e-4, "ars": 0.02}


@dataclass(frozen=True)
class OffPolicyConfig:
    """TD3's and SAC's own hyperparameters (SB3's names); the defaults are the original's (tf2rl)."""

    buffer_size: int = 1_000_000
    """Replay buffer size, capped at the run's total steps."""
    learning_starts: int = 10_000
    """Warm-up env steps before the first update."""
    warmup: str = "uniform"
    """Warm-up actions: "uniform", random in the action box (SB3's, the original's); "policy", the
    zero-initialised policy with the exploration noise (TD3): the base controller walks meanwhile."""
    tau: float = 0.005
    """Target network soft-update rate."""
    train_freq: int = 1
    """Vec-env steps (one step of every training env) between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    updates_per_env_step: float | None = None
    """Gradient steps per env step; set, it overrides gradient_steps as round(ratio * n_envs * train_freq)
    (FastTD3: many envs, fewer updates per env step); None: gradient_steps as given."""
    overlap_updates: bool = False
    """Each update runs during the next env step, while the env workers step (the next action comes
    from the policy one update earlier; arrl.learning.overlap)."""
    exploration_noise: float = 0.1
    """TD3: std of the Gaussian action noise."""
    target_noise: float = 0.2
    """TD3: std of the target policy smoothing noise."""
    target_noise_clip: float = 0.5
    """TD3: bound of the target policy smoothing noise."""
    policy_delay: int = 2
    """TD3: an actor update every N critic updates."""
    sac_alpha: float = 0.2
    """SAC: the entropy coefficient, fixed (not learned)."""
    residual_penalty: float = 0.0
    """TD3: weight of mean(a^2) against Q / mean|Q| in the actor loss (0: SB3's TD3 unchanged)."""

    def __post_init__(self):
        conform_instance(self, "rl.off_policy.")  # types first: "fast" or NaN never reaches a comparison or SB3
        _at_least(self, "rl.off_policy.", 1, "buffer_size", "train_freq", "gradient_steps", "policy_delay")
        _at_least(self, "rl.off_policy.", 0, "learning_starts")
        _non_negative(self, "rl.off_policy.", "exploration_noise", "target_noise", "target_noise_clip", "sac_alpha",
                      "residual_penalty")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"rl.off_policy.tau must be in (0, 1], got {self.tau!r}")
        if self.warmup not in ("uniform", "policy"):
            raise ValueError(f"rl.off_policy.warmup must be 'uniform' or 'policy', got {self.warmup!r}")
        if self.updates_per_env_step is not None and not self.updates_per_env_step > 0:
            raise ValueError(f"rl.off_policy.updates_per_env_step must be > 0, got {self.updates_per_env_step!r}")


@dataclass(frozen=True)
class PPOConfig:
    """PPO's own hyperparameters (SB3's names and defaults); its minibatch is RLConfig.batch_size."""

    n_steps: int = 1024
    """Env steps per env between updates (a rollout is n_steps x n_envs)."""
    n_epochs: int = 10
    """Passes over each rollout."""
    gae_lambda: float = 0.95
    """GAE's lambda."""
    clip_range: float = 0.2
    """Clipping of the probability ratio."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus."""
    log_std_init: float = -1.5
    """Initial log-std of the Gaussian policy: a small exploring residual (std 0.22)."""

    def __post_init__(self):
        conform_instance(self, "rl.ppo.")
        _at_least(self, "rl.ppo.", 1, "n_steps", "n_epochs")
        _non_negative(self, "rl.ppo.", "clip_range", "ent_coef")
        if not 0.0 < self.gae_lambda <= 1.0:
            raise ValueError(f"rl.ppo.gae_lambda must be in (0, 1], got {self.gae_lambda!r}")


@dataclass(frozen=True)
class ARSConfig:
    """sb3-contrib's ARS: a linear policy (Mania et al. 2018; net_arch unused), each of its 2 x n_delta
    perturbed copies played for candidate_episodes episodes with its mean action, no action noise."""

    n_delta: int = 8
    """Random directions per iteration."""
    n_top: int | None = None
    """Directions kept for the step; None: the better half, n_delta // 2 (Mania et al.'s b < N)."""
    delta_std: float = 0.03
    """Std of a weight perturbation."""
    candidate_episodes: int = 1
    """Episodes per candidate (the training envs play different candidates side by side)."""

    def __post_init__(self):
        conform_instance(self, "rl.ars.")
        _at_least(self, "rl.ars.", 1, "n_delta", "candidate_episodes")
        if self.n_top is None:  # its own default, from its own n_delta: config.json holds the number
            object.__setattr__(self, "n_top", max(1, self.n_delta // 2))
        if not 1 <= self.n_top <= self.n_delta:
            raise ValueError(f"rl.ars.n_top must be an integer in [1, n_delta = {self.n_delta}], got {self.n_top!r}")
        if not self.delta_std > 0:
            raise ValueError(f"rl.ars.delta_std must be > 0, got {self.delta_std!r}")


# the per-algorithm sections of RLConfig, by the name of its field
RL_SECTIONS = {"off_policy": OffPolicyConfig, "ppo": PPOConfig, "ars": ARSConfig}


@dataclass(frozen=True)
class RLConfig:
    """The agent's hyperparameters: those every agent shares, then one section per algorithm."""

    learning_rate: float | None = None
    """None: the agent's own, 1e-3 for TD3, 3e-4 for SAC and PPO, 0.02 for ARS (config.json holds it)."""
    batch_size: int = 256
    """Off-policy: the batch of an update; PPO: its minibatch."""
    gamma: float = 0.99
    """Discount factor (TD3, SAC, PPO)."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the actor and critics, ReLU (TD3, SAC, PPO)."""
    actor_burnin_steps: int = 0
    """RL steps during which only the critics learn (the actor stays as initialised)."""
    zero_init_residual: bool = True
    """The actor's output layer starts at zero: the first policy adds nothing to pi_theta'."""
    torch_threads: int = 1
    """Intra-op threads; (256, 256) nets gain nothing from more, and lose a lot when cores are shared."""
    extra: dict = field(default_factory=dict)
    """Passed to the agent's constructor as-is."""
    off_policy: OffPolicyConfig = field(default_factory=OffPolicyConfig)
    """TD3 and SAC."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO."""
    ars: ARSConfig = field(default_factory=ARSConfig)
    """ARS."""

    def __post_init__(self):
        conform_instance(self, "rl.", skip=tuple(RL_SECTIONS))
        for name, cls in RL_SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"rl.{name} must be a table (JSON object) of {cls.__name__} fields, "
                                 f"got {getattr(self, name)!r}")
        _at_least(self, "rl.", 1, "batch_size", "torch_threads")
        _at_least(self, "rl.", 0, "actor_burnin_steps")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"rl.gamma must be in (0, 1], got {self.gamma!r}")
        if self.learning_rate is not None and not self.learning_rate > 0:
            raise ValueError(f"rl.learning_rate must be > 0, got {self.learning_rate!r}")
        if not self.net_arch or any(n < 1 for n in self.net_arch):
            raise ValueError(f"rl.net_arch must be positive layer widths, got {self.net_arch!r}")

    @classmethod
    def from_dict(cls, values, where: str = "rl.") -> RLConfig:
        """From the ``rl`` table of a config file: the shared fields and a table per section
        (``{"ppo": {"n_steps": 64}}``), or a section's field at the top as older files wrote them
        (``{"n_steps": 64}``: each name belongs to one section). ValueError naming the key."""
        nested = nest_rl(values, where)
        sections = {name: RL_SECTIONS[name](**nested.pop(name)) for name in RL_SECTIONS if name in nested}
        return cls(**nested, **sections)

    def to_dict(self) -> dict:
        return asdict(self)


# a section's field given at the top of an rl table (the flat form of older files): its section
_SECTION_OF = {f.name: name for name, cls in RL_SECTIONS.items() for f in fields(cls)}
assert not set(_SECTION_OF) & {f.name for f in fields(RLConfig)}, "a section's field shadows a shared one"
RL_KEYS = frozenset({f.name for f in fields(RLConfig)} | set(_SECTION_OF))  # the keys an rl table may hold


def nest_rl(values, where: str = "rl.") -> dict:
    """An ``rl`` table in the nested form, each value held to its field's type; a flat key (an
    older file's) moves into its section, where a nested one of the same table wins."""
    shared = check_fields(RLConfig, {k: v for k, v in _table(values, where).items() if k not in _SECTION_OF},
                          where, skip=tuple(RL_SECTIONS))
    out = {k: v for k, v in shared.items() if k not in RL_SECTIONS}
    for name, cls in RL_SECTIONS.items():
        flat = {k: v for k, v in values.items() if _SECTION_OF.get(k) == name}
        given = {**flat, **_table(shared.get(name, {}), f"{where}{name}.")}
        if given:
            out[name] = check_fields(cls, given, f"{where}{name}.")
    return out


def _table(values, where: str) -> dict:
    if not isinstance(values, dict):
        raise ValueError(f"{where.rstrip('.')} must be a table (JSON object) of fields, got {values!r}")
    return values


def _at_least(config, prefix: str, low: int, *names: str) -> None:
    for name in names:
        if getattr(config, name) < low:
            raise ValueError(f"{prefix}{name} must be an integer >= {low}, got {getattr(config, name)!r}")


def _non_negative(config, prefix: str, *names: str) -> None:
    for name in names:
        if not getattr(config, name) >= 0:
            raise ValueError(f"{prefix}{name} must be >= 0, got {getattr(config, name)!r}")
