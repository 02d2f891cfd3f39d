"""Deterministic evaluation episodes of a policy (or of the base controller alone)."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


def run_episodes(env, policy: Callable[[np.ndarray], np.ndarray] | None, episodes: int, seed: int,
                 on_step: Callable | None = None, settles: Sequence[int] | None = None) -> dict:
    """Returns, distances, lengths and falls of ``episodes`` episodes from seeds seed, seed+1, ...

    ``policy`` maps an observation to an RL action; None means zero action (base controller alone).
    ``settles``: episode i resets with ``settles[i]`` settle ticks instead of a random count.
    """
    if settles is not None and len(settles) != episodes:
        raise ValueError(f"{episodes} episodes need {episodes} settle counts, got {len(settles)}")
    returns, distances, lengths, fell = [], [], [], []
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    for i in range(episodes):
        options = None if settles is None else {"settle_ticks": int(settles[i])}
        obs, info = env.reset(seed=seed + i, options=options)
        total, length, done = 0.0, 0, False
        while not done:
            action = zero if policy is None else policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            length += 1
            done = terminated or truncated
            if on_step is not None:
                on_step(env, info)
        returns.append(total)
        lengths.append(length)
        distances.append(float(info.get("distance", np.nan)))
        fell.append(bool(terminated))
    return {
        "returns": returns,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "distances": distances,
        "mean_distance": float(np.mean(distances)),
        "lengths": lengths,
        "fell": fell,
    }


def settle_sweep(env, policy: Callable[[np.ndarray], np.ndarray] | None, seed: int) -> dict:
    """One episode from every settle of the env's reset range: the reset states a policy can meet
    (the bipedal reset differs only by its settle; robustness is no fall from any of them)."""
    settles = list(env.settle_range)
    return run_episodes(env, policy, len(settles), seed, settles=settles)


def sb3_policy(model) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic action of an SB3 agent."""

    def act(obs):
        action, _ = model.predict(obs, deterministic=True)
        return action

    return act
