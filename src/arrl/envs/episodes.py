"""The one episode runner: every episode the project runs outside SB3's own loop goes through it.

``arrl evaluate``, ``arrl rollout``, ``arrl gait-search``, the trainer's evaluations, its black-box
warm start and finalists, and the training video all call :func:`run_episode` /
:func:`run_episodes`, so they report the same fields:

    return, distance (m, torso x from the episode start), steps, fell (ended before truncation),
    terms (each reward term summed over the episode)

and :func:`summarise` turns a list of them into the same summary (means, spreads, falls).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

Policy = Callable[[np.ndarray], np.ndarray]


def run_episode(env, policy: Policy | None = None, seed: int | None = None, settle_ticks: int | None = None,
                on_step: Callable | None = None, options: dict | None = None, max_steps: int | None = None) -> dict:
    """One episode; ``policy`` maps an observation to an RL action (None: zero, pi_theta' alone).

    ``seed`` None continues the env's random stream; ``settle_ticks`` fixes the stance reset's
    settle; ``options`` go to ``reset`` as well.
    ``on_step(env, info)`` runs after every step (video frames). ``max_steps`` ends the episode
    early without a fall.
    """
    options = dict(options or {})
    if settle_ticks is not None:
        options["settle_ticks"] = int(settle_ticks)
    obs, _ = env.reset(seed=seed, options=options or None)
    zero = np.zeros(env.action_space.shape, env.action_space.dtype)
    total, steps, terms = 0.0, 0, {}
    terminated = truncated = False
    info: dict = {}
    while not (terminated or truncated) and (max_steps is None or steps < max_steps):
        action = zero if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        for name, value in info["reward_terms"].items():
            terms[name] = terms.get(name, 0.0) + value
        if on_step is not None:
            on_step(env, info)
    return {"return": total, "distance": float(info.get("distance", np.nan)), "steps": steps,
            "fell": bool(terminated), "terms": terms, "ground_friction": env.unwrapped.robot.ground_friction}


def run_episodes(env, policy: Policy | None, episodes: int, seed: int, settles: Sequence[int] | None = None,
                 on_step: Callable | None = None, max_steps: int | None = None) -> dict:
    """``episodes`` episodes from reset seeds seed, seed + 1, ..., summarised (:func:`summarise`).

    ``settles``: episode i resets with ``settles[i]`` settle ticks instead of a drawn count;
    ``max_steps``: each episode stops after at most this many steps (None: the env's own end).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if settles is not None and len(settles) != episodes:
        raise ValueError(f"{episodes} episodes need {episodes} settle counts, got {len(settles)}")
    return summarise([run_episode(env, policy, seed + i, None if settles is None else settles[i], on_step,
                                  max_steps=max_steps) for i in range(episodes)])


def settle_sweep(env, policy: Policy | None, seed: int) -> dict:
    """One episode from every settle of the env's reset range: the reset states a policy can meet."""
    settles = list(env.unwrapped.settle_range)
    return run_episodes(env, policy, len(settles), seed, settles=settles)


def summarise(episodes: list[dict]) -> dict:
    """Means and spreads of :func:`run_episode` results, with the per-episode lists."""
    returns = [e["return"] for e in episodes]
    distances = [e["distance"] for e in episodes]
    steps = [e["steps"] for e in episodes]
    return {
        "episodes": len(episodes),
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_distance": float(np.mean(distances)),
        "std_distance": float(np.std(distances)),
        "min_distance": float(np.min(distances)),
        "mean_steps": float(np.mean(steps)),
        "min_steps": int(np.min(steps)),
        "falls": int(sum(e["fell"] for e in episodes)),
        "reward_terms": {name: float(np.mean([e["terms"][name] for e in episodes])) for name in episodes[0]["terms"]},
        "returns": returns,
        "distances": distances,
        "steps": steps,
        "fell": [e["fell"] for e in episodes],
        "ground_friction": [e["ground_friction"] for e in episodes],
    }


def sb3_policy(model, deterministic: bool = True) -> Policy:
    """The action of an SB3 agent: its mean (deterministic), or sampled as PPO and SAC explore in
    training (TD3's exploration noise lives in its training loop, not in ``predict``).
    The agent is the callable's ``model`` attribute."""

    def act(obs):
        action, _ = model.predict(obs, deterministic=deterministic)
        return action

    act.model = model
    return act
