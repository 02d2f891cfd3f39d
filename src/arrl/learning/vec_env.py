"""The training envs, each wrapped in an :class:`EpisodeMonitor`, in the trainer's process or in workers.

``n_envs = 1`` runs the env in the trainer's process (SB3's DummyVecEnv); more run one env per
subprocess (SubprocVecEnv) by default. With ``n_workers`` < ``n_envs``, :class:`GroupedVecEnv`
spreads them over that many subprocesses, each stepping its share of the envs in turn: many envs
(FastTD3's lever for off-policy learning) cost one message per worker and step, not one per env,
and no more processes than cores.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import pickle

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from arrl.learning import rundir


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
        self.__dict__.update(rundir.loads(blob).__dict__)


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


def make_vec_env(env_fn, n_envs: int, n_workers: int | None = None):
    """A VecEnv of ``n_envs`` monitored envs built by ``env_fn()``.

    ``n_workers`` None: in this process for one env, else one subprocess per env; 0: all in this
    process; k >= 1: spread over k subprocesses (:class:`GroupedVecEnv`).
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if n_workers is not None and not 0 <= n_workers <= n_envs:
        raise ValueError(f"n_workers must be in [0, n_envs = {n_envs}], got {n_workers}")
    if n_workers == 0 or (n_workers is None and n_envs == 1):
        return DummyVecEnv([lambda: EpisodeMonitor(env_fn()) for _ in range(n_envs)])
    if n_workers is not None and n_workers < n_envs:
        return GroupedVecEnv(env_fn, n_envs, n_workers)
    fns = [functools.partial(_worker_env, env_fn) for _ in range(n_envs)]
    return SubprocVecEnv(fns, start_method=_START_METHOD)


# fork: the workers need nothing from the parent but the env factory, and unlike forkserver
# or spawn it does not re-import the user's main module (scripts without a __main__ guard)
_START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else None


def _group_worker(remote, parent_remote, env_fn_wrapper, n_envs: int) -> None:
    """A worker of :class:`GroupedVecEnv`: its envs in a DummyVecEnv, one command per message."""
    parent_remote.close()
    envs = DummyVecEnv([functools.partial(_worker_env, env_fn_wrapper.var) for _ in range(n_envs)])
    while True:
        try:
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "step":
            obs, rewards, dones, infos = envs.step(data)
            remote.send((obs, rewards, dones, infos, envs.reset_infos))
        elif cmd == "reset":
            envs._seeds, envs._options = data  # SB3 VecEnv's per-env seeds and options for the next reset
            remote.send((envs.reset(), envs.reset_infos))
        elif cmd == "call":  # (VecEnv method name, args, kwargs) on this worker's envs
            name, args, kwargs = data
            try:
                remote.send((True, getattr(envs, name)(*args, **kwargs)))
            except Exception as error:  # the caller raises it; the worker stays up
                remote.send((False, error))
        elif cmd == "close":
            envs.close()
            remote.close()
            break


class GroupedVecEnv(VecEnv):
    """``n_envs`` envs spread over ``n_workers`` subprocesses (contiguous shares, the first ones
    one larger), each a DummyVecEnv: what SB3's VecEnv API does to env i reaches env i."""

    def __init__(self, env_fn, n_envs: int, n_workers: int):
        ctx = multiprocessing.get_context(_START_METHOD)
        sizes = [n_envs // n_workers + (w < n_envs % n_workers) for w in range(n_workers)]
        self._starts = np.cumsum([0] + sizes)
        self.remotes, self.processes, self.closed, self.waiting = [], [], False, False
        for size in sizes:
            remote, work_remote = ctx.Pipe()
            process = ctx.Process(target=_group_worker, args=(work_remote, remote, CloudpickleWrapper(env_fn), size),
                                  daemon=True)
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.remotes[0].send(("call", ("get_attr", ("observation_space",), {"indices": [0]})))
        observation_space = self._result(self.remotes[0])[0]
        self.remotes[0].send(("call", ("get_attr", ("action_space",), {"indices": [0]})))
        action_space = self._result(self.remotes[0])[0]
        super().__init__(n_envs, observation_space, action_space)

    @staticmethod
    def _result(remote):
        ok, value = remote.recv()
        if not ok:
            raise value
        return value

    def _shares(self, indices) -> list[tuple[int, list[int], list[int]]]:
        """(worker, global indices, its local indices) for every worker holding one of ``indices``."""
        shares = []
        for w in range(len(self.remotes)):
            lo, hi = self._starts[w], self._starts[w + 1]
            mine = [i for i in self._get_indices(indices) if lo <= i < hi]
            if mine:
                shares.append((w, mine, [i - lo for i in mine]))
        return shares

    def _call(self, name: str, *args, indices=None, **kwargs) -> list:
        """A DummyVecEnv method on the envs of ``indices``, results in the order of ``indices``."""
        shares = self._shares(indices)
        for w, _, local in shares:
            self.remotes[w].send(("call", (name, args, {**kwargs, "indices": local})))
        by_index = {}
        for w, mine, _ in shares:
            by_index.update(zip(mine, self._result(self.remotes[w]) or [None] * len(mine)))
        return [by_index[i] for i in self._get_indices(indices)]

    def step_async(self, actions: np.ndarray) -> None:
        for w, remote in enumerate(self.remotes):
            remote.send(("step", actions[self._starts[w]:self._starts[w + 1]]))
        self.waiting = True

    def step_wait(self):
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs, rewards, dones, infos, reset_infos = zip(*results)
        self.reset_infos = [info for part in reset_infos for info in part]
        return (np.concatenate(obs), np.concatenate(rewards), np.concatenate(dones),
                [info for part in infos for info in part])

    def reset(self):
        for w, remote in enumerate(self.remotes):
            lo, hi = self._starts[w], self._starts[w + 1]
            remote.send(("reset", (self._seeds[lo:hi], self._options[lo:hi])))
        results = [remote.recv() for remote in self.remotes]
        self.reset_infos = [info for _, part in results for info in part]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([obs for obs, _ in results])

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for remote in self.remotes:
            remote.send(("close", None))
        for process in self.processes:
            process.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def get_images(self):  # training envs do not render (the trainer renders its evaluation env)
        return [None] * self.num_envs

    def get_attr(self, attr_name: str, indices=None) -> list:
        return self._call("get_attr", attr_name, indices=indices)

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        self._call("set_attr", attr_name, value, indices=indices)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        return self._call("env_method", method_name, *method_args, indices=indices, **method_kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self._call("env_is_wrapped", wrapper_class, indices=indices)


def snapshot_envs(vec_env) -> list[bytes]:
    return vec_env.env_method("snapshot")


def restore_envs(vec_env, blobs: list[bytes]) -> None:
    if len(blobs) != vec_env.num_envs:
        raise ValueError(f"checkpoint holds {len(blobs)} envs, the run has {vec_env.num_envs}")
    for i, blob in enumerate(blobs):
        vec_env.env_method("restore", blob, indices=[i])
