"""The black-box phases' agent: no policy, the RL action zero, so the base controller pi_theta' walks alone.

:class:`ZeroActionAgent` has the one method of an SB3 agent that the runner uses, ``learn(total_timesteps,
callback)``, and drives the same callbacks as an RL phase (:mod:`arrl.learning.callbacks`), so a
black-box search, a warm start and an RL phase share one schedule of tells, evaluations and
checkpoints.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from arrl.envs.episodes import run_episode


class ZeroActionAgent:
    """Plays whole zero-action episodes of one env, each with the theta' the callbacks last handed it.

    The callbacks see it as they see an SB3 agent: ``get_env().env_method("set_theta", theta)``
    hands theta' on (from the next episode), and each episode is one rollout reported by one
    ``on_step`` whose ``locals["infos"]`` holds one info per step, the last with the episode's
    ``episode_end`` record, as :class:`~arrl.learning.residual_ars.ResidualARS` reports a candidate.

    With no update between rollouts, the rollout-start events (evaluations, checkpoints, a stop
    asked by a signal) also come once after the last episode: what falls due at its end happens
    as it does between episodes.

    Args:
        env: the black-box env (a gymnasium env, not a VecEnv).
        theta: the theta' of the first episode.
        resets: the next episode's reset, as :func:`~arrl.envs.episodes.run_episode`'s ``seed`` and
            ``settle_ticks`` ({}: continue the env's random stream).
        until: the phase is over besides its step budget (checked before every episode).
    """

    def __init__(self, env, theta, resets: Callable[[], dict], until: Callable[[], bool]):
        self.env = env
        self.resets = resets
        self.until = until
        self.num_timesteps = 0
        self.set_theta(theta)

    def set_theta(self, theta) -> None:
        self.theta = np.asarray(theta, float).copy()  # what the next episode records it ran with
        self.env.unwrapped.set_theta(self.theta)

    def get_env(self) -> ZeroActionAgent:
        return self  # its own training "VecEnv" of one env, for the callbacks' env_method

    def env_method(self, name: str, *args) -> list:
        if name != "set_theta":
            raise AttributeError(f"the zero-action agent's env offers set_theta only, not {name}")
        return [self.set_theta(*args)]

    def learn(self, total_timesteps: int, callback: BaseCallback) -> ZeroActionAgent:
        callback.init_callback(self)
        callback.on_training_start(locals(), globals())
        while True:
            callback.on_rollout_start()
            if self.num_timesteps >= total_timesteps or self.until():
                break
            ran = self.theta
            episode = run_episode(self.env, **self.resets())
            self.num_timesteps += episode["steps"]
            end = {"return": episode["return"], "length": episode["steps"], "terminated": episode["fell"],
                   "distance": episode["distance"], "theta": ran.tolist()}
            callback.update_locals({"infos": [{}] * (episode["steps"] - 1) + [{"episode_end": end}]})
            if not callback.on_step():
                break
            callback.on_rollout_end()
        callback.on_training_end()
        return self
