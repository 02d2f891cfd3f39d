"""The one trainer for the paper's three families (Algorithm 1).

- ARRL: an SB3-API off-policy agent learns the residual; a nevergrad optimiser tunes theta'
  every H training episodes (:class:`~arrl.learning.scheduler.ThetaScheduler`).
- Pure RL: the same agent with the base controller off.
- Pure black-box: the optimiser alone, RL action zero, H = 1.

Agents and optimisers are names resolved by :mod:`~arrl.learning.agents` and
:mod:`~arrl.learning.optimisers`; nothing below branches on which one it is.

Checkpoints hold the agent, its replay buffer, the pickled training env (simulator state,
controller state, optimiser, episode counters and RNG), the global RNG states and the metric
row counts, so a resumed run continues the same trajectory as an uninterrupted one.
"""

from __future__ import annotations

import pickle
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from arrl.learning.agents import freeze_actor, make_agent, resolve_agent_class
from arrl.learning.config import TrainConfig
from arrl.learning.evaluate import run_episodes, sb3_policy, settle_sweep
from arrl.learning.optimisers import ThetaOptimiser
from arrl.learning.progress import TrainProgress
from arrl.learning.rundir import CsvLog, RunDir, atomic_write_json
from arrl.learning.scheduler import ThetaScheduler

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes never reuse a training seed


def theta_names():
    from arrl.controllers.base_controller import THETA_NAMES

    return list(THETA_NAMES)


def make_env(config: TrainConfig):
    """The bipedal env of a run (base controller off for pure RL)."""
    from arrl.envs.bipedal import BipedalWalkEnv

    return BipedalWalkEnv(
        gait=config.gait,
        base_controller=config.family != "rl",
        residual_scale=config.residual_scale,
        **config.env_kwargs,
    )


@dataclass
class _Counters:
    """Trainer state outside the agent and the env; saved in every checkpoint."""

    env_steps: int = 0  # all env steps so far (warm start included): the x axis of every metric
    main_steps: int = 0  # steps of the main phase (RL, or the black-box search)
    warmstart_done: bool = False
    evaluations: int = 0
    last_eval_step: int = -1  # main_steps at the last evaluation
    best_return: float = -np.inf
    best_step: int = -1
    next_eval: int = 0
    next_checkpoint: int = 0
    train_seconds: float = 0.0  # wall time spent training (not evaluating), for steps/s
    rows: dict = field(default_factory=dict)


class Trainer:
    """Runs one :class:`TrainConfig` into a run folder; ``resume=True`` continues its last checkpoint."""

    def __init__(self, config: TrainConfig, out: str | Path, resume: bool = False, show_progress: bool = True):
        self.config = config
        self.run_dir = RunDir(out)
        self.resume = resume
        self.show_progress = show_progress
        self.names = theta_names()
        self.model = None
        self.env = None  # the ThetaScheduler-wrapped training env
        self.counters = _Counters()
        self._warmstart_tells: list[tuple[float, list]] = []  # (fitness, theta') of the warm start

    # --- set-up -------------------------------------------------------------------
    def _open_logs(self) -> None:
        root = self.run_dir.root
        theta_cols = [f"theta_{n}" for n in self.names]
        self.episodes_log = CsvLog(root / "episodes.csv", ["episode", "step", "phase", "return", "length",
                                                           "terminated", "distance"] + theta_cols)
        self.evals_log = CsvLog(root / "evals.csv", ["evaluation", "step", "mean_return", "std_return",
                                                     "mean_distance", "best_return", "steps_per_s"] + theta_cols)
        self.optimiser_log = CsvLog(root / "optimiser.csv", ["index", "step", "episode", "fitness"] + theta_cols)
        from torch.utils.tensorboard import SummaryWriter

        purge = self.counters.env_steps if self.resume else None
        self.tb = SummaryWriter(log_dir=str(self.run_dir.tb), purge_step=purge)

    def _fresh(self) -> None:
        c = self.config
        rng = np.random.default_rng(c.seed)
        from arrl.controllers.base_controller import theta_bounds

        base_env = make_env(c)
        low, high = (np.asarray(b, float) for b in theta_bounds(c.gait))
        theta0 = rng.uniform(low, high)  # SPEC: initial theta' random in range
        base_env.set_theta(theta0)
        optimiser = None
        if c.optimiser != "none":
            optimiser = ThetaOptimiser(c.optimiser, low, high, c.resolved_budget(), seed=c.seed, theta0=theta0,
                                       sigma=c.optimiser_sigma, restarts=c.optimiser_restarts)
        warmup = 0 if c.bb_warmstart_episodes else c.optimiser_warmup_episodes
        h = c.bb_warmstart_episodes_per_update if c.bb_warmstart_episodes else c.episodes_per_update
        self.env = ThetaScheduler(base_env, optimiser, episodes_per_update=h, warmup_episodes=warmup)
        self.env.reset(seed=c.seed)
        self.env.action_space.seed(c.seed)
        self.counters = _Counters(next_eval=c.eval_every, next_checkpoint=c.checkpoint_every,
                                  warmstart_done=c.bb_warmstart_episodes == 0)
        if c.family != "bb":
            self._make_model()

    def _make_model(self) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        c = self.config
        env = self.env
        self.vec_env = DummyVecEnv([lambda: env])
        self.model = make_agent(c.agent, self.vec_env, c.rl, seed=c.seed, total_steps=c.steps)

    def _restore(self, folder: Path) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        with open(folder / "env.pkl", "rb") as f:
            self.env = pickle.load(f)
        with open(folder / "trainer.pkl", "rb") as f:
            saved = pickle.load(f)
        self.counters = saved["counters"]
        if (folder / "agent.zip").exists():
            cls = resolve_agent_class(self.config.agent)
            # loaded without an env: SB3 would reseed the env (and us) on load; we restore RNGs below
            self.model = cls.load(folder / "agent.zip", device="cpu")
            env = self.env
            self.vec_env = DummyVecEnv([lambda: env])
            self.model.set_env(self.vec_env, force_reset=False)
            self.model.load_replay_buffer(folder / "replay_buffer.pkl")
            self.model.action_space.np_random.bit_generator.state = saved["action_space_rng"]
        np.random.set_state(saved["numpy_rng"])
        random.setstate(saved["python_rng"])
        torch.set_rng_state(saved["torch_rng"])

    # --- checkpoints ------------------------------------------------------------------
    def checkpoint(self) -> Path:
        c = self.counters
        for log in (self.episodes_log, self.evals_log, self.optimiser_log):
            log.sync()
        c.rows = {"episodes": self.episodes_log.rows, "evals": self.evals_log.rows,
                  "optimiser": self.optimiser_log.rows}
        tmp = self.run_dir.new_checkpoint_folder(c.env_steps)
        saved = {
            "counters": c,
            "numpy_rng": np.random.get_state(),
            "python_rng": random.getstate(),
            "torch_rng": torch.get_rng_state(),
        }
        if self.model is not None:
            self.model.save(tmp / "agent.zip")
            self.model.save_replay_buffer(tmp / "replay_buffer.pkl")
            saved["action_space_rng"] = self.model.action_space.np_random.bit_generator.state
        with open(tmp / "env.pkl", "wb") as f:
            pickle.dump(self.env, f)
        with open(tmp / "trainer.pkl", "wb") as f:
            pickle.dump(saved, f)
        self.tb.flush()
        return self.run_dir.commit_checkpoint(tmp, c.env_steps)

    # --- metrics ----------------------------------------------------------------------
    def _theta_cols(self, theta) -> dict:
        return {f"theta_{n}": float(v) for n, v in zip(self.names, theta)}

    def on_env_step(self, info: dict, phase: str) -> None:
        """Called after every training env step with its info."""
        self.counters.env_steps += 1
        if phase != "warmstart":
            self.counters.main_steps += 1
        end = info.get("episode_end")
        if end is not None:
            step = self.counters.env_steps
            self.episodes_log.append({"episode": end["episode"], "step": step, "phase": phase,
                                      "return": end["return"], "length": end["length"],
                                      "terminated": int(end["terminated"]), "distance": end["distance"],
                                      **self._theta_cols(end["theta"])})
            self.tb.add_scalar("train/return", end["return"], step)
            self.tb.add_scalar("train/distance", end["distance"], step)
            self.progress.episode(end["return"], end["theta"])
        told = info.get("optimiser_step")
        if told is not None:
            step = self.counters.env_steps
            self.optimiser_log.append({"index": told["index"], "step": step, "episode": told["episode"],
                                       "fitness": told["fitness"], **self._theta_cols(told["theta"])})
            if phase == "warmstart":
                self._warmstart_tells.append((told["fitness"], told["theta"]))
            self.tb.add_scalar("optimiser/fitness", told["fitness"], step)
            for name, value in zip(self.names, told["theta"]):
                self.tb.add_scalar(f"theta/{name}", value, step)

    def evaluate(self) -> dict:
        c, counters = self.config, self.counters
        env = make_env(c)
        env.set_theta(self.env.theta)
        policy = sb3_policy(self.model) if self.model is not None else None
        result = run_episodes(env, policy, c.eval_episodes, seed=EVAL_SEED_OFFSET + c.seed)
        env.close()
        counters.evaluations += 1
        counters.last_eval_step = counters.main_steps
        steps_per_s = counters.main_steps / counters.train_seconds if counters.train_seconds > 0 else float("nan")
        improved = result["mean_return"] > counters.best_return
        if improved:
            counters.best_return, counters.best_step = result["mean_return"], counters.env_steps
            self._save_best(result)
        self.evals_log.append({"evaluation": counters.evaluations, "step": counters.env_steps,
                               "mean_return": result["mean_return"], "std_return": result["std_return"],
                               "mean_distance": result["mean_distance"], "best_return": counters.best_return,
                               "steps_per_s": steps_per_s, **self._theta_cols(self.env.theta)})
        self.tb.add_scalar("eval/return", result["mean_return"], counters.env_steps)
        self.tb.add_scalar("eval/best_return", counters.best_return, counters.env_steps)
        self.tb.add_scalar("eval/distance", result["mean_distance"], counters.env_steps)
        self.tb.add_scalar("speed/steps_per_s", steps_per_s, counters.env_steps)
        self.progress.evaluation(result["mean_return"], counters.best_return)
        return result

    def _save_best(self, result: dict) -> None:
        best = self.run_dir.best
        if self.model is not None:
            tmp = best / ".agent.zip.tmp"
            self.model.save(tmp)
            tmp.replace(best / "agent.zip")
        atomic_write_json(best / "theta.json", {
            "gait": self.config.gait,
            "theta": dict(zip(self.names, map(float, self.env.theta))),
            "step": self.counters.env_steps,
            "eval_mean_return": result["mean_return"],
            "eval_mean_distance": result["mean_distance"],
            "agent": self.config.agent,
            "family": self.config.family,
            "residual_scale": self.config.residual_scale,
            "base_controller": self.config.family != "rl",
        })

    # --- phases -------------------------------------------------------------------------
    def _zero_action_episodes(self, phase: str, until) -> None:
        """Whole episodes with zero RL action (black-box search) until ``until()`` is true."""
        env = self.env
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        while not until():
            start = time.perf_counter()
            done = False
            while not done:
                _, _, terminated, truncated, info = env.step(zero)
                self.on_env_step(info, phase)
                done = terminated or truncated
            env.reset()
            if phase != "warmstart":
                self.counters.train_seconds += time.perf_counter() - start
            self.progress.advance(self.counters.env_steps)
            self._events()

    def _events(self) -> None:
        """Evaluate and checkpoint when the main phase passed their next step."""
        c, counters = self.config, self.counters
        if counters.main_steps >= counters.next_eval:
            self.evaluate()
            while counters.next_eval <= counters.main_steps:
                counters.next_eval += c.eval_every
        if counters.main_steps >= counters.next_checkpoint:
            while counters.next_checkpoint <= counters.main_steps:
                counters.next_checkpoint += c.checkpoint_every
            self.checkpoint()

    def _warmstart(self) -> None:
        c = self.config
        target = self.env.episodes + c.bb_warmstart_episodes
        if not self.counters.warmstart_done:
            self._zero_action_episodes("warmstart", until=lambda: self.env.episodes >= target)
            self.counters.warmstart_done = True
            self.env.episodes_per_update = c.episodes_per_update  # ARRL proper from here on
            # the agent starts from the best theta' found; its random-action warm-up must not
            # spend the optimiser's budget: wait optimiser_warmup_episodes before telling again
            self.env.pause_optimiser(c.optimiser_warmup_episodes, self._warmstart_choice())
            self.evaluate()  # the curve's first point: the warm start's theta' under the untrained agent
            self.checkpoint()

    def _warmstart_choice(self) -> np.ndarray:
        """The theta' RL starts from: the optimiser's recommendation, or the most robust finalist.

        A warm-start fitness averages a few random resets, so the best-scored theta' may be lucky;
        the finalists run once from every reset settle (zero action, not counted as training
        steps) and the best that never fell wins, its return breaking ties. ``warmstart.json``
        records them.
        """
        c = self.config
        recommended = self.env.optimiser.recommend()
        if not c.bb_warmstart_finalists or not self._warmstart_tells:
            return recommended
        best = sorted(self._warmstart_tells, key=lambda told: told[0])[: c.bb_warmstart_finalists]
        env = make_env(c)
        finalists = []
        for fitness, theta in best:
            env.set_theta(theta)
            sweep = settle_sweep(env, None, seed=EVAL_SEED_OFFSET + c.seed)
            finalists.append({"theta": dict(zip(self.names, map(float, theta))), "fitness": fitness,
                              "sweep_mean_return": sweep["mean_return"], "sweep_mean_distance": sweep["mean_distance"],
                              "sweep_falls": int(sum(sweep["fell"]))})
        env.close()
        chosen = max(range(len(finalists)),
                     key=lambda i: (finalists[i]["sweep_falls"] == 0, finalists[i]["sweep_mean_return"]))
        atomic_write_json(self.run_dir.root / "warmstart.json", {
            "episodes": c.bb_warmstart_episodes, "optimiser_steps": len(self._warmstart_tells),
            "recommended": dict(zip(self.names, map(float, recommended))), "finalists": finalists,
            "chosen": chosen})
        return np.asarray(best[chosen][1], float)

    def _learn(self) -> None:
        from arrl.learning.progress import StepCallback

        c, counters = self.config, self.counters
        callback = StepCallback(self)
        burnin = c.rl.actor_burnin_steps
        while counters.main_steps < c.steps:
            frozen = counters.main_steps < burnin
            freeze_actor(self.model, frozen)
            stops = [counters.next_eval, counters.next_checkpoint, c.steps] + ([burnin] if frozen else [])
            chunk = min(stops) - counters.main_steps
            start = time.perf_counter()
            self.model.learn(total_timesteps=chunk, reset_num_timesteps=False, callback=callback)
            counters.train_seconds += time.perf_counter() - start
            self._events()

    # --- entry point --------------------------------------------------------------------
    def run(self) -> dict:
        c = self.config
        self.run_dir.create()
        folder = self.run_dir.latest_checkpoint() if self.resume else None
        if not self.resume and (self.run_dir.config_path.exists() or any(self.run_dir.checkpoints.iterdir())):
            raise FileExistsError(f"{self.run_dir.root} already holds a run; use --resume or another --out")
        if folder is None:
            self.resume = False
            for stale in ("episodes.csv", "evals.csv", "optimiser.csv"):
                (self.run_dir.root / stale).unlink(missing_ok=True)
            atomic_write_json(self.run_dir.config_path, c.to_dict())
            self._fresh()
            self._open_logs()
        else:
            self._restore(folder)
            self._open_logs()
            self.episodes_log.truncate(self.counters.rows["episodes"])
            self.evals_log.truncate(self.counters.rows["evals"])
            self.optimiser_log.truncate(self.counters.rows["optimiser"])
        self.progress = TrainProgress(total=c.steps + c.bb_warmstart_episodes * 1000, family=c.family,
                                      names=self.names, enabled=self.show_progress)
        with self.progress:
            self.progress.advance(self.counters.env_steps)
            self._warmstart()
            if c.family == "bb":
                self._zero_action_episodes("search", until=lambda: self.counters.main_steps >= c.steps
                                           or self.env.optimiser.exhausted)
            else:
                self._learn()
            if self.counters.last_eval_step != self.counters.main_steps:
                self.evaluate()  # the final point of the curve
            self.checkpoint()
        summary = self.summary()
        atomic_write_json(self.run_dir.root / "summary.json", summary)
        for log in (self.episodes_log, self.evals_log, self.optimiser_log):
            log.close()
        self.tb.close()
        return summary

    def summary(self) -> dict:
        c = self.counters
        return {
            "family": self.config.family,
            "agent": self.config.agent,
            "optimiser": self.config.optimiser,
            "gait": self.config.gait,
            "seed": self.config.seed,
            "env_steps": c.env_steps,
            "main_steps": c.main_steps,
            "episodes": self.env.episodes,
            "optimiser_steps": self.env.optimiser_steps,
            "best_eval_return": c.best_return,
            "best_step": c.best_step,
            "train_seconds": c.train_seconds,
            "steps_per_s": c.main_steps / c.train_seconds if c.train_seconds else None,
            "final_theta": dict(zip(self.names, map(float, self.env.theta))),
        }

