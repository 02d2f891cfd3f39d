"""Algorithm 1's outer loop, in episode time: every H training episodes the optimiser is told
-mean(returns of those H episodes) for the current theta' and asked for the next one.

It is a gymnasium wrapper so that the new theta' takes effect from the very next episode:
the wrapper acts inside the ``step`` that ends an episode, before a VecEnv auto-resets.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from arrl.learning.optimisers import ThetaOptimiser


class ThetaScheduler(gym.Wrapper):
    """Tunes the wrapped bipedal env's theta' from its own training returns.

    Args:
        env: an env whose unwrapped object has ``set_theta`` / ``theta`` (the bipedal env).
        optimiser: the ask/tell optimiser, or None to keep theta' fixed (pure RL).
        episodes_per_update: H, training episodes per optimiser step.
        warmup_episodes: episodes run with the initial theta' before the optimiser's first ask.

    After an episode ends, that step's ``info`` carries ``"episode_end"`` (return, length,
    theta', ...) and, when the optimiser was told, ``"optimiser_step"`` (fitness, theta').
    """

    def __init__(self, env: gym.Env, optimiser: ThetaOptimiser | None, episodes_per_update: int = 10,
                 warmup_episodes: int = 0):
        super().__init__(env)
        if episodes_per_update < 1:
            raise ValueError(f"episodes_per_update must be >= 1, got {episodes_per_update}")
        if warmup_episodes < 0:
            raise ValueError(f"warmup_episodes must be >= 0, got {warmup_episodes}")
        self.optimiser = optimiser
        self.episodes_per_update = episodes_per_update
        self.warmup_episodes = warmup_episodes
        self.episodes = 0
        self.optimiser_steps = 0
        self._window: list[float] = []
        self._return = 0.0
        self._length = 0
        self._started = False
        if optimiser is not None and warmup_episodes == 0:
            self._start_optimiser()

    @property
    def theta(self) -> np.ndarray:
        return np.asarray(self.env.unwrapped.theta, float).copy()

    def _start_optimiser(self) -> None:
        self._started = True
        self.env.unwrapped.set_theta(self.optimiser.ask())

    def pause_optimiser(self, episodes: int, theta) -> None:
        """Hold ``theta`` for the next ``episodes`` episodes, then resume asking and telling.

        The optimiser's pending candidate stays pending, so each tell still scores the
        theta' that was run.
        """
        if self.optimiser is None or episodes <= 0:
            return
        self._started = False
        self._window = []
        self.warmup_episodes = self.episodes + episodes
        self.env.unwrapped.set_theta(theta)

    def reset(self, **kwargs):
        self._return, self._length = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        if terminated or truncated:
            info = dict(info)
            info["episode_end"] = {
                "episode": self.episodes,
                "return": self._return,
                "length": self._length,
                "terminated": bool(terminated),
                "theta": self.theta.tolist(),
                "distance": float(info.get("distance", np.nan)),
            }
            told = self._episode_finished(self._return)
            if told is not None:
                info["optimiser_step"] = told
        return obs, reward, terminated, truncated, info

    def _episode_finished(self, episode_return: float) -> dict | None:
        self.episodes += 1
        if self.optimiser is None:
            return None
        if not self._started:
            if self.episodes >= self.warmup_episodes:
                self._start_optimiser()
            return None
        if self.optimiser.exhausted:
            return None
        self._window.append(episode_return)
        if len(self._window) < self.episodes_per_update:
            return None
        fitness = -float(np.mean(self._window))  # nevergrad minimises
        told = {
            "index": self.optimiser_steps,
            "episode": self.episodes,
            "fitness": fitness,
            "returns": list(self._window),
            "theta": self.theta.tolist(),
        }
        self.optimiser.tell(fitness)
        self.optimiser_steps += 1
        self._window = []
        self.env.unwrapped.set_theta(self.optimiser.ask())
        return told
