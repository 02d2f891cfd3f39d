"""Agents with the stable-baselines3 API, chosen by name.

"td3" and "sac" (the paper's) and "ppo" (the locomotion field's standard: legged_gym, MuJoCo
Playground) are SB3's; any other SB3-API class plugs in as "module:Class" (for example
"sb3_contrib:TQC" or "sbx:CrossQ" where those packages are installed). Off-policy and on-policy
agents take their own hyperparameters from :class:`RLConfig`.
"""

from __future__ import annotations

import importlib

import numpy as np

from arrl.learning.rl_config import DEFAULT_LEARNING_RATE, RLConfig

# "td3" is SB3's TD3; its subclass only adds the optional residual penalty (0: SB3's update unchanged)
AGENTS = {"td3": "arrl.learning.residual_td3:ResidualTD3", "sac": "arrl.learning.overlap:OverlapSAC",
          "ppo": "stable_baselines3:PPO", "ars": "arrl.learning.residual_ars:ResidualARS"}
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

    from arrl.learning.residual_td3 import ResidualTD3  # SB3: loaded once an agent is made, not by the CLI

    cls = resolve_agent_class(name)
    if config.off_policy.residual_penalty and not issubclass(cls, ResidualTD3):
        raise ValueError(f"{cls.__name__} has no residual penalty; use agent 'td3' or rl.off_policy.residual_penalty 0")
    if config.off_policy.warmup == "policy" and not issubclass(cls, ResidualTD3):
        raise ValueError(f"{cls.__name__} has no warm-up on its policy; use agent 'td3' or rl.off_policy.warmup 'uniform'")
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
    ppo = config.ppo
    kwargs = dict(
        learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE.get(name, 3e-4),
        n_steps=ppo.n_steps, batch_size=config.batch_size, n_epochs=ppo.n_epochs, gamma=config.gamma,
        gae_lambda=ppo.gae_lambda, clip_range=ppo.clip_range, ent_coef=ppo.ent_coef,
        policy_kwargs={"net_arch": list(config.net_arch), "log_std_init": ppo.log_std_init},
        seed=seed, verbose=verbose, device="cpu",
    )
    kwargs.update(config.extra)
    return cls("MlpPolicy", env, **kwargs)


def _make_random_search(cls, env, config: RLConfig, seed: int, verbose: int):
    ars = config.ars
    kwargs = dict(
        n_delta=ars.n_delta, n_top=ars.n_top, learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE["ars"],
        delta_std=ars.delta_std, zero_policy=config.zero_init_residual,
        n_eval_episodes=ars.candidate_episodes,
        seed=seed, verbose=verbose, device="cpu",
    )
    kwargs.update(config.extra)
    return cls("LinearPolicy", env, **kwargs)


def _make_off_policy(cls, name, env, config: RLConfig, seed: int, total_steps: int, verbose: int):
    from stable_baselines3 import SAC, TD3

    off = config.off_policy
    gradient_steps = off.gradient_steps
    if off.updates_per_env_step is not None:
        gradient_steps = max(1, round(off.updates_per_env_step * env.num_envs * off.train_freq))
    kwargs = dict(
        learning_rate=config.learning_rate or DEFAULT_LEARNING_RATE.get(name, 3e-4),
        batch_size=config.batch_size,
        buffer_size=int(min(off.buffer_size, max(total_steps, config.batch_size))),
        gamma=config.gamma,
        learning_starts=off.learning_starts,
        tau=off.tau,
        train_freq=off.train_freq,
        gradient_steps=gradient_steps,
        policy_kwargs={"net_arch": list(config.net_arch)},
        seed=seed,
        verbose=verbose,
        device="cpu",
    )
    if off.residual_penalty:
        kwargs["residual_penalty"] = off.residual_penalty
    if off.warmup == "policy":
        kwargs["warmup_from_policy"] = True
    if off.overlap_updates:
        from arrl.learning.overlap import OverlappedUpdates  # SB3, as above

        if not issubclass(cls, OverlappedUpdates):
            raise ValueError(f"{cls.__name__} cannot overlap its updates; use agent 'td3' or 'sac', or rl.off_policy.overlap_updates false")
        kwargs["overlap_updates"] = True
    if issubclass(cls, TD3):
        from stable_baselines3.common.noise import NormalActionNoise

        n = env.action_space.shape[0]
        kwargs.update(
            action_noise=NormalActionNoise(np.zeros(n), off.exploration_noise * np.ones(n)),
            target_policy_noise=off.target_noise,
            target_noise_clip=off.target_noise_clip,
            policy_delay=off.policy_delay,
        )
    elif issubclass(cls, SAC):
        kwargs.update(ent_coef=off.sac_alpha)  # a float: fixed, not learned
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
