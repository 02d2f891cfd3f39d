"""The training envs: one bipedal env per worker, each wrapped in an :class:`EpisodeMonitor`.

``n_envs = 1`` runs the env in the trainer's process (SB3's DummyVecEnv); more run one env per
subprocess (SubprocVecEnv), so that on a 2-core machine physics and learning overlap.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import pickle

import gymnasium as gym
import numpy as np


class EpisodeMonitor(gym.Wrapper):
    """Reports each finished episode in the last step's ``info["episode_end"]``: return, length,
    fall, distance and the theta' the episode ran with. ``snapshot`` / ``restore`` carry the
    whole env (simulator, controller, RNG) through a checkpoint, also across a process boundary.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._return = 0.0
        self._length = 0
        self._theta = np.asarray(env.unwrapped.theta, float)
        self._fresh = False  # reset, not stepped yet
        self.worker_index = 0  # this env's index in its VecEnv (set by the one who hands out play_linear's jobs)

    def set_theta(self, theta) -> None:
        """theta' from the next episode on, or for the episode just reset if it has not stepped yet."""
        env = self.env.unwrapped
        env.set_theta(theta)
        if self._fresh:
            env.apply_theta_now()
            self._theta = np.asarray(env.theta, float)

    def reset(self, **kwargs):
        self._return, self._length = 0.0, 0
        out = self.env.reset(**kwargs)
        self._theta = np.asarray(self.env.unwrapped.theta, float)  # what this episode runs with
        self._fresh = True
        return out

    def step(self, action):
        self._fresh = False
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        if terminated or truncated:
            info = dict(info)
            info["episode_end"] = {"return": self._return, "length": self._length, "terminated": bool(terminated),
                                   "distance": float(info.get("distance", np.nan)), "theta": self._theta.tolist()}
        return obs, reward, terminated, truncated, info

    def play_linear(self, jobs, low, high) -> list[dict]:
        """Whole episodes of linear policies a = clip(W s, low, high), each from a fresh reset.

        ``jobs[self.worker_index]`` lists this env's (n_action, n_obs) matrices W, played one after
        another; returns each episode's ``episode_end`` record. A random search plays all its
        candidates this way: each env runs its share without waiting for the others' steps.
        """
        ends = []
        for weights in jobs[self.worker_index]:
            obs, _ = self.reset()
            while True:
                obs, _, terminated, truncated, info = self.step(np.clip(weights @ obs, low, high))
                if terminated or truncated:
                    break
            ends.append(info["episode_end"])
        return ends

    def snapshot(self) -> bytes:
        return pickle.dumps(self)

    def restore(self, blob: bytes) -> None:
        self.__dict__.update(pickle.loads(blob).__dict__)


def _die_with_parent() -> None:
    """In an env worker: be killed when the trainer dies. Forked workers hold each other's pipe
    ends, so a SIGKILLed trainer would otherwise leave them waiting for commands forever."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the trainer died before prctl took hold
        os._exit(1)


def _worker_env(env_fn):
    import signal

    _die_with_parent()
    # Ctrl-C reaches the whole process group, and so does a SIGTERM from Slurm (scancel, the time
    # limit), `kill -- -PGID` or `pkill -f`: the trainer checkpoints and then closes its workers, so
    # a worker must neither stop on its own nor inherit the trainer's handler (and its note). A
    # worker whose trainer is gone dies with it (above)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return EpisodeMonitor(env_fn())


def make_vec_env(env_fn, n_envs: int):
    """A VecEnv of ``n_envs`` monitored envs built by ``env_fn()`` (subprocesses when n_envs > 1)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if n_envs == 1:
        return DummyVecEnv([lambda: EpisodeMonitor(env_fn())])
    fns = [functools.partial(_worker_env, env_fn) for _ in range(n_envs)]
    # fork: the workers need nothing from the parent but the env factory, and unlike forkserver
    # or spawn it does not re-import the user's main module (scripts without a __main__ guard)
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
    return SubprocVecEnv(fns, start_method=method)


def snapshot_envs(vec_env) -> list[bytes]:
    return vec_env.env_method("snapshot")


def restore_envs(vec_env, blobs: list[bytes]) -> None:
    if len(blobs) != vec_env.num_envs:
        raise ValueError(f"checkpoint holds {len(blobs)} envs, the run has {vec_env.num_envs}")
    for i, blob in enumerate(blobs):
        vec_env.env_method("restore", blob, indices=[i])
