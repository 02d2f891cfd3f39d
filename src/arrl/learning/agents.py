"""Agents with the stable-baselines3 API, chosen by name.

"td3" and "sac" (the paper's) and "ppo" (the locomotion field's standard: legged_gym, MuJoCo
Playground) are SB3's; any other SB3-API class plugs in as "module:Class" (for example
"sb3_contrib:TQC" or "sbx:CrossQ" where those packages are installed). Off-policy and on-policy
agents take their own hyperparameters from :class:`RLConfig`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

import numpy as np

from arrl.typed import conform_instance

# "td3" is SB3's TD3; its subclass only adds the optional residual penalty (0: SB3's update unchanged)
AGENTS = {"td3": "arrl.learning.residual_td3:ResidualTD3", "sac": "arrl.learning.overlap:OverlapSAC",
          "ppo": "stable_baselines3:PPO", "ars": "arrl.learning.residual_ars:ResidualARS"}
# the original's learning rates (TD3, SAC), SB3's PPO default and sb3-contrib's ARS default
DEFAULT_LEARNING_RATE = {"td3": 1e-3, "sac": 3e-4, "ppo": 3e-4, "ars": 0.02}


@dataclass
class RLConfig:
    """RL hyperparameters; the off-policy defaults are the original's (tf2rl TD3 and SAC)."""

    learning_rate: float | None = None  # None: 1e-3 for TD3, 3e-4 for SAC and PPO, 0.02 for ARS
    batch_size: int = 256
    buffer_size: int = 1_000_000  # capped at the run's total steps
    gamma: float = 0.99
    learning_starts: int = 10_000  # warm-up steps before the first update
    # off-policy warm-up actions: "uniform", random in the action box (SB3's, the original's); "policy",
    # the zero-initialised policy with the exploration noise (TD3): the base controller walks meanwhile
    warmup: str = "uniform"
    tau: float = 0.005  # target network soft-update rate
    net_arch: tuple[int, ...] = (256, 256)  # actor and critics, ReLU
    train_freq: int = 1  # off-policy: vec-env steps (one step of every training env) between updates
    gradient_steps: int = 1  # off-policy: gradient steps per update
    # off-policy: gradient steps per env step; set, it overrides gradient_steps as
    # round(ratio * n_envs * train_freq) (FastTD3: many envs, fewer updates per env step)
    updates_per_env_step: float | None = None
    # off-policy (TD3, SAC): each update runs during the next env step, while the env workers
    # step (the next action comes from the policy one update earlier; arrl.learning.overlap)
    overlap_updates: bool = False
    exploration_noise: float = 0.1  # TD3: Gaussian action noise std
    target_noise: float = 0.2  # TD3: target policy smoothing noise
    target_noise_clip: float = 0.5  # TD3
    policy_delay: int = 2  # TD3: actor update every N critic updates
    sac_alpha: float = 0.2  # SAC: fixed entropy coefficient
    residual_penalty: float = 0.0  # TD3: weight of mean(a^2) against Q / mean|Q| in the actor loss (0: plain TD3)
    actor_burnin_steps: int = 0  # RL steps during which only the critics learn (the actor stays as initialised)
    zero_init_residual: bool = True  # actor's output layer starts at zero: the first policy adds nothing to pi_theta'
    # on-policy (PPO): SB3's names; batch_size above is PPO's minibatch
    n_steps: int = 1024  # env steps per env between updates (rollout = n_steps x n_envs)
    n_epochs: int = 10  # passes over each rollout
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.5  # initial log-std of the Gaussian policy: a small exploring residual (std 0.22)
    # random search (ARS): a linear policy (Mania et al. 2018; net_arch unused), each of its 2 x n_delta
    # perturbed copies played for candidate_episodes episodes with its mean action, no action noise
    n_delta: int = 8  # ARS: random directions per iteration
    # ARS: directions kept for the step; None: the better half, n_delta // 2 (Mania et al.'s b < N), resolved
    # so in config.json (the quick preset: 4 of 8)
    n_top: int | None = None
    delta_std: float = 0.03  # ARS: std of a weight perturbation
    candidate_episodes: int = 1  # ARS: episodes per candidate (the training envs play different candidates side by side)
    torch_threads: int = 1  # intra-op threads; (256, 256) nets gain nothing from more, and lose a lot when cores are shared
    extra: dict = field(default_factory=dict)  # passed to the agent's constructor as-is

    def __post_init__(self):
        conform_instance(self, "rl.")  # types first: "fast" or NaN never reaches a comparison or SB3
        for name in ("batch_size", "buffer_size", "train_freq", "gradient_steps", "policy_delay", "n_steps", "n_epochs",
                     "torch_threads", "n_delta", "candidate_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"rl.{name} must be an integer >= 1, got {value!r}")
        for name in ("learning_starts", "actor_burnin_steps"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 0:
                raise ValueError(f"rl.{name} must be an integer >= 0, got {getattr(self, name)!r}")
        for name, low, high in (("gamma", 0.0, 1.0), ("tau", 0.0, 1.0), ("gae_lambda", 0.0, 1.0)):
            if not low < getattr(self, name) <= high:
                raise ValueError(f"rl.{name} must be in ({low:g}, {high:g}], got {getattr(self, name)!r}")
        for name in ("exploration_noise", "target_noise", "target_noise_clip", "sac_alpha", "residual_penalty",
                     "clip_range", "ent_coef"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"rl.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.n_top is None:
            self.n_top = max(1, self.n_delta // 2)
        if isinstance(self.n_top, bool) or not isinstance(self.n_top, int) or not 1 <= self.n_top <= self.n_delta:
            raise ValueError(f"rl.n_top must be an integer in [1, n_delta = {self.n_delta}], got {self.n_top!r}")
        if not self.delta_std > 0:
            raise ValueError(f"rl.delta_std must be > 0, got {self.delta_std!r}")
        if self.learning_rate is not None and not self.learning_rate > 0:
            raise ValueError(f"rl.learning_rate must be > 0, got {self.learning_rate!r}")
        if self.warmup not in ("uniform", "policy"):
            raise ValueError(f"rl.warmup must be 'uniform' or 'policy', got {self.warmup!r}")
        if self.updates_per_env_step is not None and not self.updates_per_env_step > 0:
            raise ValueError(f"rl.updates_per_env_step must be > 0, got {self.updates_per_env_step!r}")
        if not self.net_arch or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in self.net_arch):
            raise ValueError(f"rl.net_arch must be positive layer widths, got {self.net_arch!r}")


def resolve_agent_class(name: str):
    """The agent class for a registered name or a "module:Class" path."""
    path = AGENTS.get(name, name)
    if ":" not in path:
        raise ValueError(f"unknown agent {name!r}; choose from {', '.join(AGENTS)} or give 'module:Class'")
    module_name, class_name = path.split(":", 1)
    try:
        return getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"cannot load agent {path!r}: {error}") from None


def check_agent_class(name: str):
    """The class of ``"module:Class"``, imported and checked to be an agent with the SB3 API (a
    class with ``learn``, ``predict``, ``save`` and a class-level ``load``); ValueError naming it."""
    cls = resolve_agent_class(name)
    if not isinstance(cls, type):
        raise ValueError(f"agent {name!r} is a {type(cls).__name__}, not a class with the SB3 API")
    missing = [method for method in ("learn", "predict", "save", "load") if not callable(getattr(cls, method, None))]
    if missing:
        raise ValueError(f"agent {name!r} lacks the SB3 API's {', '.join(missing)}")
    return cls


def is_on_policy(cls) -> bool:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    return issubclass(cls, OnPolicyAlgorithm)


def is_random_search(cls) -> bool:
    """sb3-contrib's ARS and its subclasses: neither on- nor off-policy, no gradient of a loss."""
    from sb3_contrib import ARS

    return issubclass(cls, ARS)


def make_agent(name: str, env, config: RLConfig, seed: int, total_steps: int, verbose: int = 0):
    """A fresh agent on ``env`` (a VecEnv) with the config's hyperparameters."""
    import torch

    from arrl.learning.residual_td3 import ResidualTD3

    cls = resolve_agent_class(name)
    if config.residual_penalty and not issubclass(cls, ResidualTD3):
        raise ValueError(f"{cls.__name__} has no residual penalty; use agent 'td3' or residual_penalty 0")
    if config.warmup == "policy" and not issubclass(cls, ResidualTD3):
        raise ValueError(f"{cls.__name__} has no warm-up on its policy; use agent 'td3' or rl.warmup 'uniform'")
    torch.set_num_threads(config.torch_threads)
    if is_random_search(cls):
        model = _make_random_search(cls, env, config, seed, verbose)
    elif is_on_policy(cls):
        model = _make_on_policy(cls, name, env, config, seed, verbose)
    else:
        model = _make_off_policy(cls, name, env, config, seed, total_steps, verbose)
    if config.zero_init_residual:
        zero_actor_output(model)
    return model


def _make_on_policy(cls, name, env, config: RLConfig, seed: int, verbose: int):
    kwargs = dict(
        learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE.get(name, 3e-4),
        n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs, gamma=config.gamma,
        gae_lambda=config.gae_lambda, clip_range=config.clip_range, ent_coef=config.ent_coef,
        policy_kwargs={"net_arch": list(config.net_arch), "log_std_init": config.log_std_init},
        seed=seed, verbose=verbose, device="cpu",
    )
    kwargs.update(config.extra)
    return cls("MlpPolicy", env, **kwargs)


def _make_random_search(cls, env, config: RLConfig, seed: int, verbose: int):
    kwargs = dict(
        n_delta=config.n_delta, n_top=config.n_top, learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE["ars"],
        delta_std=config.delta_std, zero_policy=config.zero_init_residual,
        n_eval_episodes=config.candidate_episodes,
        seed=seed, verbose=verbose, device="cpu",
    )
    kwargs.update(config.extra)
    return cls("LinearPolicy", env, **kwargs)


def _make_off_policy(cls, name, env, config: RLConfig, seed: int, total_steps: int, verbose: int):
    from stable_baselines3 import SAC, TD3

    gradient_steps = config.gradient_steps
    if config.updates_per_env_step is not None:
        gradient_steps = max(1, round(config.updates_per_env_step * env.num_envs * config.train_freq))
    kwargs = dict(
        learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE.get(name, 3e-4),
        batch_size=config.batch_size,
        buffer_size=int(min(config.buffer_size, max(total_steps, config.batch_size))),
        gamma=config.gamma,
        learning_starts=config.learning_starts,
        tau=config.tau,
        train_freq=config.train_freq,
        gradient_steps=gradient_steps,
        policy_kwargs={"net_arch": list(config.net_arch)},
        seed=seed,
        verbose=verbose,
        device="cpu",
    )
    if config.residual_penalty:
        kwargs["residual_penalty"] = config.residual_penalty
    if config.warmup == "policy":
        kwargs["warmup_from_policy"] = True
    if config.overlap_updates:
        from arrl.learning.overlap import OverlappedUpdates

        if not issubclass(cls, OverlappedUpdates):
            raise ValueError(f"{cls.__name__} cannot overlap its updates; use agent 'td3' or 'sac', or rl.overlap_updates false")
        kwargs["overlap_updates"] = True
    if issubclass(cls, TD3):
        from stable_baselines3.common.noise import NormalActionNoise

        n = env.action_space.shape[0]
        kwargs.update(
            action_noise=NormalActionNoise(np.zeros(n), config.exploration_noise * np.ones(n)),
            target_policy_noise=config.target_noise,
            target_noise_clip=config.target_noise_clip,
            policy_delay=config.policy_delay,
        )
    elif issubclass(cls, SAC):
        kwargs.update(ent_coef=config.sac_alpha)  # a float: fixed, not learned
    kwargs.update(config.extra)
    return cls("MlpPolicy", env, **kwargs)


def actor_parameters(model) -> list:
    """The parameters that shape the action: the actor (off-policy), PPO's policy branch, or ARS's policy."""
    actor = getattr(model, "actor", None)
    if actor is not None:
        return list(actor.parameters())
    policy = model.policy
    if not hasattr(policy, "mlp_extractor"):  # ARS: the policy is the action layer alone
        return list(policy.parameters())
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    log_std = getattr(policy, "log_std", None)
    return params + ([log_std] if log_std is not None else [])


def freeze_actor(model, frozen: bool) -> None:
    """Stop (or resume) actor updates; the critics keep learning. With a zero-initialised
    residual, a critic burn-in learns the value of the base controller before the actor moves."""
    for parameter in actor_parameters(model):
        parameter.requires_grad_(not frozen)


def zero_actor_output(model) -> bool:
    """Zero the actor's mean-action layer (TD3, SAC and look-alikes with ``actor.mu``; PPO's ``action_net``).

    A residual that starts at zero leaves the base controller in charge until the agent has
    learnt something (residual policy learning); SB3's default init would add a random bias
    that the hind-leg offsets integrate into a fall. Returns False where no ``mu`` exists.
    """
    import torch

    actor = getattr(model, "actor", None)
    mu = getattr(actor, "mu", None)
    if mu is None:
        mu = getattr(getattr(model, "policy", None), "action_net", None)
    if mu is None:
        return False
    layers = [m for m in mu.modules() if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        layers[-1].weight.zero_()
        if layers[-1].bias is not None:  # ARS's linear policy has none
            layers[-1].bias.zero_()
    target = getattr(model, "actor_target", None)
    if target is not None:
        target.load_state_dict(actor.state_dict())
    return True
