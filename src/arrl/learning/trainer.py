"""The one trainer for the paper's three families (Algorithm 1).

- ARRL: an SB3-API agent (TD3, SAC, PPO, ...) learns the residual; a nevergrad optimiser tunes
  theta' every H training episodes (:class:`~arrl.learning.scheduler.ThetaScheduler`).
- Pure RL: the same agent with the base controller off.
- Pure black-box: the optimiser alone, RL action zero (H = 1 in the paper), optionally ending
  with finalists (:meth:`Trainer.choose_finalist`). ``arrl gait-search`` runs this family with
  its own defaults (:mod:`arrl.experiments.gait_search`).

Phases: an optional pure black-box warm start (zero RL action, at simulator speed), then the
main phase: the black-box search, or one SB3 ``learn()`` call whose callback
(:class:`TrainCallback`) logs episodes, keeps the optimiser's books, evaluates, checkpoints and
holds the actor still during a critic burn-in. Evaluations and checkpoints happen at the start
of a rollout, after the previous update, so a resumed run continues the same trajectory as an
uninterrupted one: checkpoints hold the agent, its replay buffer, every training env (simulator,
controller and RNG state, also from subprocesses), the scheduler with its optimiser, the global
RNG states and the metric row counts.

Nothing is lost (docs/learning.md, "Runs that survive"): a checkpoint is written at the start, every
``checkpoint_every`` steps or ``checkpoint_minutes`` minutes in every phase, and on SIGINT or SIGTERM
before the process exits; a resume continues the newest complete checkpoint and moves the metric
rows written after it into ``RUN/set-aside/``. One process writes a run folder (``RUN/.lock``).

Agents and optimisers are names resolved by :mod:`~arrl.learning.agents` and
:mod:`~arrl.learning.optimisers`; nothing below branches on which one it is.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from arrl.controllers.base_controller import THETA_NAMES, mid_theta, random_theta, theta_bounds
from arrl.envs.episodes import run_episode, run_episodes, sb3_policy, settle_sweep
from arrl.envs.run import make_env
from arrl.learning.agents import freeze_actor, make_agent, resolve_agent_class
from arrl.learning.config import TrainConfig
from arrl.learning.optimisers import ThetaOptimiser
from arrl.learning.progress import TrainProgress
from arrl.learning.rundir import (CsvLog, RunDir, RunError, RunLock, atomic_write_json, failpoint, load_pickle,
                                 read_json)
from arrl.learning.scheduler import ThetaScheduler
from arrl.learning.vec_env import make_vec_env, restore_envs, snapshot_envs

_now = time.monotonic  # the checkpoint clock (a test may wind it)
EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes never reuse a training seed
FITNESS_SEED_OFFSET = 2_000_003  # nor do the policy-mean fitness episodes (fitness_episodes "policy_mean")
METRIC_LOGS = ("episodes", "evals", "optimiser")  # RUN/<name>.csv
CHECKPOINT_CONFIG = "config.json"  # in each checkpoint: the identity of the config it was made with, and its hash
# the figures of a finalist's settle sweep kept in RUN/warmstart.json and RUN/finalists.json
SWEEP_FIGURES = ("episodes", "mean_return", "std_return", "mean_distance", "std_distance", "mean_steps", "min_steps",
                 "falls", "reward_terms")


class TrainingInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the run right after a checkpoint; ``exit_code`` is 128 + the signal."""

    def __init__(self, signum: int, checkpoint: Path):
        self.exit_code = 128 + signum
        super().__init__(f"{signal.Signals(signum).name}: stopped after writing checkpoint {checkpoint.name}; "
                         f"continue with: arrl train --resume --out {checkpoint.parent.parent}")


def spread_settles(settles: range, count: int) -> list[int]:
    """``count`` settle tick counts spread evenly over the range, ends included (at most one per settle)."""
    return sorted({int(round(v)) for v in np.linspace(settles.start, settles.stop - 1, count)})


@dataclass
class _Counters:
    """Trainer state outside the agent and the envs; saved in every checkpoint."""

    env_steps: int = 0  # all env steps so far (warm start included): the x axis of every metric
    main_steps: int = 0  # steps of the main phase (RL, or the black-box search)
    warmstart_done: bool = False
    evaluations: int = 0
    last_eval_step: int = -1  # main_steps at the last evaluation
    best_return: float = -np.inf
    best_step: int = -1
    next_eval: int = 0
    next_checkpoint: int = 0
    last_checkpoint_step: int = 0  # env_steps at the last checkpoint (the warm start's interval counts from it)
    train_seconds: float = 0.0  # wall time spent training (not evaluating), for steps/s
    fitness_steps: int = 0  # env steps of the policy-mean fitness episodes (not in env_steps)
    rows: dict = field(default_factory=dict)


class Trainer:
    """Runs one :class:`TrainConfig` into a run folder; ``resume=True`` continues its last checkpoint."""

    def __init__(self, config: TrainConfig, out: str | Path, resume: bool = False, show_progress: bool = True,
                 log=None):
        self.config = config
        self.run_dir = RunDir(out)
        self.lock = RunLock(out)
        self.log = log or (lambda line: print(f"arrl: note: {line}", file=sys.stderr, flush=True))
        self._stop: int | None = None  # the signal that asked the run to stop
        self._checkpoint_clock = _now()
        self.resume = resume
        self.show_progress = show_progress
        self.names = list(THETA_NAMES)
        self.model = None
        self.vec_env = None  # the training envs of the RL phase
        self.bb_env = None  # the single env of black-box phases
        self.scheduler: ThetaScheduler | None = None
        self.counters = _Counters()
        self.bb_tells: list[dict] = []  # the tells of the black-box phases (the scheduler's records)
        self.finalists: dict | None = None  # the pure black-box search's finalists (RUN/finalists.json)
        self._eval_env = None
        self._fitness_env = None

    # --- set-up -------------------------------------------------------------------
    def _open_logs(self) -> None:
        root = self.run_dir.root
        theta_cols = [f"theta_{n}" for n in self.names]
        self.episodes_log = CsvLog(root / "episodes.csv", ["episode", "step", "phase", "return", "length",
                                                           "terminated", "distance"] + theta_cols)
        self.evals_log = CsvLog(root / "evals.csv", [
            "evaluation", "step", "mean_return", "std_return", "mean_distance", "falls", "best_return",
            "theta_alone_return", "theta_alone_distance", "theta_alone_falls", "steps_per_s"] + theta_cols)
        self.optimiser_log = CsvLog(root / "optimiser.csv", ["index", "step", "episode", "fitness"] + theta_cols)
        from torch.utils.tensorboard import SummaryWriter

        # events up to the checkpoint's step were logged before it was taken: purge only those after it
        purge = self.counters.env_steps + 1 if self.resume else None
        self.tb = SummaryWriter(log_dir=str(self.run_dir.tb), purge_step=purge)

    def _fresh(self) -> None:
        c = self.config
        ranges = c.env_kwargs["gait_ranges"]
        if c.theta0 == "random":  # the paper: initial theta' random in range
            theta0 = random_theta(c.gait, np.random.default_rng(c.seed), ranges)
        else:  # "middle": the optimiser starts at the centre of its unit cube
            theta0 = None if c.theta0 == "middle" else np.asarray(c.theta0, float)
        optimiser = None
        if c.optimiser != "none":
            low, high = theta_bounds(c.gait, ranges)
            optimiser = ThetaOptimiser(c.optimiser, low, high, c.resolved_budget(), seed=c.seed, theta0=theta0,
                                       sigma=c.optimiser_sigma, restarts=c.optimiser_restarts)
        warm = c.bb_warmstart_episodes > 0
        episodes_per_update = c.bb_warmstart_episodes_per_update if warm else c.episodes_per_update
        self.scheduler = ThetaScheduler(
            optimiser, mid_theta(c.gait, ranges) if theta0 is None else theta0, episodes_per_update=episodes_per_update,
            warmup_episodes=0 if warm else c.optimiser_warmup_episodes, fitness=c.fitness, fall_penalty=c.fall_penalty)
        self.counters = _Counters(next_eval=c.eval_every, next_checkpoint=c.checkpoint_every, warmstart_done=not warm)
        if warm or c.family == "bb":
            self.bb_env = make_env(c, c.bb_warmstart_profile if warm else None)
            self.bb_env.reset(seed=c.seed)
            if c.bb_resets == "spread":
                self.scheduler.episodes_per_update = len(self._spread_settles())

    def _make_model(self) -> None:
        c = self.config
        self.vec_env = make_vec_env(lambda: make_env(c, training=True), c.n_envs, c.env_workers)
        self.vec_env.env_method("set_theta", self.scheduler.theta)
        self.scheduler.tells_from_training = c.fitness_episodes == "training"
        self.model = make_agent(c.agent, self.vec_env, c.rl, seed=c.seed, total_steps=c.steps)

    def _restore(self, folder: Path) -> None:
        saved = load_pickle(folder / "trainer.pkl")
        try:
            self._restore_from(folder, saved)
        except RunError:
            raise
        except Exception as error:  # a damaged agent.zip, replay buffer or env snapshot
            raise RunError(f"{folder} cannot be restored ({type(error).__name__}: {error})") from None

    def _restore_from(self, folder: Path, saved: dict) -> None:
        self.counters = saved["counters"]
        self.scheduler = saved["scheduler"]
        self.bb_tells = saved["bb_tells"]
        self.bb_env = saved["bb_env"]
        if (folder / "agent.zip").exists():
            c = self.config
            cls = resolve_agent_class(c.agent)
            torch.set_num_threads(c.rl.torch_threads)
            self.vec_env = make_vec_env(lambda: make_env(c, training=True), c.n_envs, c.env_workers)
            restore_envs(self.vec_env, saved["envs"])
            # loaded without an env: SB3 would reseed the envs (and us) on load; RNGs are restored below
            self.model = cls.load(folder / "agent.zip", device="cpu")
            self.model.set_env(self.vec_env, force_reset=False)
            if self.counters.main_steps == 0:  # stopped before the first RL step: seed the first
                self.vec_env.seed(c.seed)  # reset as the fresh agent did (SB3 seeds its env once)
            if (folder / "replay_buffer.pkl").exists():
                load_pickle(folder / "replay_buffer.pkl")  # a damaged buffer fails here with its name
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
            "scheduler": self.scheduler,
            "bb_tells": self.bb_tells,
            "bb_env": self.bb_env,
            "envs": None,
            "numpy_rng": np.random.get_state(),
            "python_rng": random.getstate(),
            "torch_rng": torch.get_rng_state(),
        }
        if self.model is not None:
            self.model.save(tmp / "agent.zip")
            if hasattr(self.model, "replay_buffer"):
                self.model.save_replay_buffer(tmp / "replay_buffer.pkl")
            saved["action_space_rng"] = self.model.action_space.np_random.bit_generator.state
            saved["envs"] = snapshot_envs(self.vec_env)
        c.last_checkpoint_step = c.env_steps
        # the config this state belongs to: a resume refuses a config.json edited since (_check_config)
        atomic_write_json(tmp / CHECKPOINT_CONFIG, {"sha256": self.config.identity_sha256(),
                                                    "config": self.config.identity()})
        with open(tmp / "trainer.pkl", "wb") as f:
            pickle.dump(saved, f)
        self.tb.flush()
        self._checkpoint_clock = _now()
        return self.run_dir.commit_checkpoint(tmp, c.env_steps)

    def _minutes_due(self) -> bool:
        minutes = self.config.checkpoint_minutes
        return bool(minutes) and _now() - self._checkpoint_clock >= 60.0 * minutes

    def check_stop(self) -> None:
        """After SIGINT or SIGTERM: checkpoint, then stop (:class:`TrainingInterrupted`)."""
        if self._stop is not None:
            raise TrainingInterrupted(self._stop, self.checkpoint())

    def _handle_signals(self) -> dict:
        """SIGINT / SIGTERM ask for a checkpoint and a stop at the next consistent point; a second
        one stops at once (the last checkpoint stands)."""
        if threading.current_thread() is not threading.main_thread():
            return {}

        def ask_to_stop(signum, _frame):
            if self._stop is not None:
                raise KeyboardInterrupt
            self._stop = signum
            self.log(f"{signal.Signals(signum).name}: writing a checkpoint, then stopping (again: stop now)")

        return {sig: signal.signal(sig, ask_to_stop) for sig in (signal.SIGINT, signal.SIGTERM)}

    # --- metrics ----------------------------------------------------------------------
    def _theta_cols(self, theta) -> dict:
        return {f"theta_{n}": float(v) for n, v in zip(self.names, theta)}

    def episode_finished(self, end: dict, phase: str) -> bool:
        """Log one finished training episode and book it with the scheduler; True when theta' changed."""
        step = self.counters.env_steps
        self.episodes_log.append({"episode": self.scheduler.episodes, "step": step, "phase": phase,
                                  "return": end["return"], "length": end["length"],
                                  "terminated": int(end["terminated"]), "distance": end["distance"],
                                  **self._theta_cols(end["theta"])})
        self.tb.add_scalar("train/return", end["return"], step)
        self.tb.add_scalar("train/distance", end["distance"], step)
        self.progress.episode(end["return"], end["theta"])
        before = self.scheduler.theta
        told = self.scheduler.episode_finished(end["return"], end["theta"], distance=end["distance"],
                                               fell=end["terminated"])
        if told is not None:
            self._log_tell(told, phase)
        return not np.array_equal(before, self.scheduler.theta)

    def _log_tell(self, told: dict, phase: str) -> None:
        step = self.counters.env_steps
        self.optimiser_log.append({"index": told["index"], "step": step, "episode": told["episode"],
                                   "fitness": told["fitness"], **self._theta_cols(told["theta"])})
        if phase != "rl":
            self.bb_tells.append(told)
        self.tb.add_scalar("optimiser/fitness", told["fitness"], step)
        for name, value in zip(self.names, told["theta"]):
            self.tb.add_scalar(f"theta/{name}", value, step)

    def policy_mean_tell(self) -> bool:
        """fitness_episodes "policy_mean": score the current theta' on H episodes of the policy's mean
        action on the training profile, tell the optimiser, and hand the next theta' to the training
        envs; True when it told. Reset seeds follow the tell's index, so a resumed run repeats them."""
        c, scheduler = self.config, self.scheduler
        if not scheduler.tell_due:
            return False
        if self._fitness_env is None:
            self._fitness_env = make_env(c, c.profile)
        env = self._fitness_env
        env.set_theta(scheduler.theta)
        policy = sb3_policy(self.model)
        # a million reset seeds per run seed: far more than any budget's tells x H
        first = FITNESS_SEED_OFFSET + 1_000_000 * c.seed + scheduler.episodes_per_update * scheduler.optimiser_steps
        result = run_episodes(env, policy, scheduler.episodes_per_update, seed=first)
        self.counters.fitness_steps += sum(result["steps"])
        told = scheduler.tell(result["returns"], result["distances"], result["fell"])
        self._log_tell(told, "rl")
        self.vec_env.env_method("set_theta", scheduler.theta)
        return True

    def evaluate(self) -> dict:
        """The policy and its theta' alone, on the same fresh episodes of the evaluation profile."""
        c, counters = self.config, self.counters
        if self._eval_env is None:
            self._eval_env = make_env(c, c.eval_profile)
        env = self._eval_env
        env.set_theta(self.scheduler.theta)
        seed = EVAL_SEED_OFFSET + c.seed
        policy = sb3_policy(self.model) if self.model is not None else None
        result = run_episodes(env, policy, c.eval_episodes, seed=seed)
        alone = result if policy is None else run_episodes(env, None, c.eval_episodes, seed=seed)
        counters.evaluations += 1
        counters.last_eval_step = counters.main_steps
        steps_per_s = counters.main_steps / counters.train_seconds if counters.train_seconds > 0 else float("nan")
        if result["mean_return"] > counters.best_return:
            counters.best_return, counters.best_step = result["mean_return"], counters.env_steps
            self._save_best(result)
        self.evals_log.append({"evaluation": counters.evaluations, "step": counters.env_steps,
                               "mean_return": result["mean_return"], "std_return": result["std_return"],
                               "mean_distance": result["mean_distance"], "falls": result["falls"],
                               "best_return": counters.best_return, "theta_alone_return": alone["mean_return"],
                               "theta_alone_distance": alone["mean_distance"], "theta_alone_falls": alone["falls"],
                               "steps_per_s": steps_per_s, **self._theta_cols(self.scheduler.theta)})
        step = counters.env_steps
        self.tb.add_scalar("eval/return", result["mean_return"], step)
        self.tb.add_scalar("eval/best_return", counters.best_return, step)
        self.tb.add_scalar("eval/distance", result["mean_distance"], step)
        self.tb.add_scalar("eval/theta_alone_return", alone["mean_return"], step)
        self.tb.add_scalar("speed/steps_per_s", steps_per_s, step)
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
            "theta": dict(zip(self.names, map(float, self.scheduler.theta))),
            "step": self.counters.env_steps,
            "eval_profile": self.config.eval_profile,
            "eval_mean_return": result["mean_return"],
            "eval_mean_distance": result["mean_distance"],
            "agent": self.config.agent,
            "family": self.config.family,
            "residual_scale": self.config.residual_scale,
            "residual_form": self.config.residual_form,
            "base_controller": self.config.family != "rl",
        })

    def due_events(self) -> None:
        """Evaluate and checkpoint when the main phase passed their next step."""
        c, counters = self.config, self.counters
        if counters.main_steps >= counters.next_eval:
            if counters.last_eval_step != counters.main_steps:  # a run extended by a resume ended on one
                self.evaluate()
            while counters.next_eval <= counters.main_steps:
                counters.next_eval += c.eval_every
        if counters.main_steps >= counters.next_checkpoint or self._minutes_due():
            while counters.next_checkpoint <= counters.main_steps:
                counters.next_checkpoint += c.checkpoint_every
            self.checkpoint()

    # --- black-box phases ----------------------------------------------------------------
    def _spread_settles(self) -> list[int]:
        """The reset settles of one theta's episodes when ``bb_resets`` is "spread"."""
        return spread_settles(self.bb_env.unwrapped.settle_range, self.scheduler.episodes_per_update)

    def _zero_action_episodes(self, phase: str, until) -> None:
        """Whole episodes with zero RL action, each with the scheduler's current theta', until ``until()``."""
        env = self.bb_env
        settles = self._spread_settles() if self.config.bb_resets == "spread" else None
        while not until():
            start = time.perf_counter()
            env.unwrapped.set_theta(self.scheduler.theta)
            ran = self.scheduler.theta
            if settles is None:
                episode = run_episode(env)  # continues the env's random stream
            else:  # the same resets for every theta'
                episode = run_episode(env, seed=self.config.seed,
                                      settle_ticks=settles[self.scheduler.episodes_in_step])
            self.counters.env_steps += episode["steps"]
            if phase != "warmstart":
                self.counters.main_steps += episode["steps"]
                self.counters.train_seconds += time.perf_counter() - start
            self.episode_finished({"return": episode["return"], "length": episode["steps"],
                                   "terminated": episode["fell"], "distance": episode["distance"],
                                   "theta": ran.tolist()}, phase)
            failpoint("bb-episode")
            self.progress.advance(self.counters.env_steps)
            if phase != "warmstart":
                self.due_events()
            elif (self.counters.env_steps - self.counters.last_checkpoint_step >= self.config.checkpoint_every
                  or self._minutes_due()) and not until():
                self.checkpoint()  # a killed warm start loses little
            self.check_stop()

    def _warmstart(self) -> None:
        c = self.config
        if self.counters.warmstart_done:
            return
        self._zero_action_episodes("warmstart", until=lambda: self.scheduler.episodes >= c.bb_warmstart_episodes)
        self.counters.warmstart_done = True
        self.scheduler.episodes_per_update = c.episodes_per_update  # ARRL proper from here on
        # the agent starts from the best theta' found; its random-action warm-up must not spend
        # the optimiser's budget: wait optimiser_warmup_episodes before telling again
        self.scheduler.pause(c.optimiser_warmup_episodes, self._warmstart_choice())
        self.bb_env = None
        if c.family != "bb":
            self._make_model()
        self.evaluate()  # the curve's first point: the warm start's theta' under the untrained agent
        self.checkpoint()

    def _warmstart_choice(self) -> np.ndarray:
        """The theta' RL starts from: the optimiser's recommendation, or the most robust finalist
        (``warmstart.json``)."""
        c = self.config
        recommended = self.scheduler.optimiser.recommend()
        if not c.bb_warmstart_finalists or not self.bb_tells:
            return recommended
        theta, _ = self.choose_finalist(c.bb_warmstart_finalists, c.bb_warmstart_profile, "warmstart.json",
                                        episodes=c.bb_warmstart_episodes, optimiser_steps=len(self.bb_tells),
                                        recommended=dict(zip(self.names, map(float, recommended))))
        return theta

    def choose_finalist(self, count: int, profile: str | None, record: str, **about) -> tuple[np.ndarray, dict]:
        """The most robust of the ``count`` best-scored theta' of the black-box tells, and the record of the choice.

        A fitness averages a few resets, so the best-scored theta' may be lucky: the finalists run
        once from every reset settle (zero action, not counted as training steps) on ``profile``
        and the best that never fell wins, its return breaking ties. The record, also written to
        ``RUN/<record>``: ``about``, the finalists (best first) with their sweeps' figures, and
        ``chosen``, the rank of the winner.
        """
        best = sorted(self.bb_tells, key=lambda told: told["fitness"])[:count]
        env = make_env(self.config, profile)
        finalists = []
        try:
            for told in best:
                env.set_theta(told["theta"])
                sweep = settle_sweep(env, None, seed=EVAL_SEED_OFFSET + self.config.seed)
                finalists.append({"theta": dict(zip(self.names, map(float, told["theta"]))),
                                  "fitness": told["fitness"], "settle_sweep": {k: sweep[k] for k in SWEEP_FIGURES}})
        finally:
            env.close()
        chosen = max(range(len(finalists)), key=lambda i: (finalists[i]["settle_sweep"]["falls"] == 0,
                                                            finalists[i]["settle_sweep"]["mean_return"]))
        choice = {**about, "finalists": finalists, "chosen": chosen}
        atomic_write_json(self.run_dir.root / record, choice)
        return np.asarray(best[chosen]["theta"], float), choice

    # --- entry point --------------------------------------------------------------------
    def run(self) -> dict:
        root = self.run_dir.root
        if root.exists() and not root.is_dir():
            raise RunError(f"--out {str(root)!r} is a file, not a run folder")
        self.run_dir.create()
        note = self.lock.acquire()
        if note:
            self.log(note)
        self.run_dir.remove_partial_checkpoints()
        previous_handlers = {}
        try:
            previous_handlers = self._handle_signals()
            self._start()
            return self._run()
        finally:
            for sig, handler in previous_handlers.items():
                signal.signal(sig, handler)
            self.lock.release()

    def _metric_rows(self) -> int:
        total = 0
        for name in METRIC_LOGS:
            path = self.run_dir.root / f"{name}.csv"
            if path.exists():
                with open(path, "rb") as f:
                    total += max(sum(1 for _ in f) - 1, 0)
        return total

    def _restore_newest(self) -> Path | None:
        """Restore the newest checkpoint that is complete and loads; None when there is none and no
        metric row would be lost by starting afresh. Raises :class:`RunError` otherwise."""
        skipped = []
        for folder, problem in self.run_dir.checkpoint_candidates():
            if problem is None:
                try:
                    self._restore(folder)
                except RunError as error:
                    problem = str(error)
                    if self.vec_env is not None:
                        self.vec_env.close()
                    self.model = self.vec_env = None
                else:
                    if skipped:
                        self.log(f"resumed from {folder.name}, skipped " + "; ".join(skipped))
                    return folder
            skipped.append(f"{folder.name}: {problem}")
        rows = self._metric_rows()
        if rows == 0:
            self.log(f"no checkpoint in {self.run_dir.checkpoints} and no metric rows: starting afresh")
            return None
        found = "; ".join(skipped) if skipped else "no checkpoint"
        raise RunError(f"--resume: no usable checkpoint in {self.run_dir.checkpoints} ({found}); its {rows} metric "
                       f"rows are kept as they are; move the folder away or train into another --out")

    def _check_config(self) -> None:
        """A resume continues the same run: only a longer ``steps`` may differ (recorded in ``history``)."""
        saved = TrainConfig(**json.loads(self.run_dir.config_path.read_text())).to_dict()  # resolved, as now
        now = self.config.to_dict()
        differ = sorted(k for k in saved if k in now and k not in ("steps", "history") and
                        json.dumps(saved.get(k), sort_keys=True) != json.dumps(now.get(k), sort_keys=True))
        if differ:
            raise RunError(f"--resume: the config differs from the run's in {', '.join(differ)}")
        self._check_checkpoint_config(TrainConfig(**json.loads(self.run_dir.config_path.read_text())))
        if now["steps"] < saved["steps"]:
            raise RunError(f"--resume: --steps {now['steps']} is below the run's {saved['steps']}; a resume may only "
                           "extend it")
        if now["steps"] > saved["steps"]:
            self.config.history = list(saved.get("history", [])) + [{
                "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "steps": [saved["steps"], now["steps"]]}]
            atomic_write_json(self.run_dir.config_path, self.config.to_dict())
            self.log(f"steps extended from {saved['steps']} to {now['steps']} (config.json history)")

    def _check_checkpoint_config(self, saved: TrainConfig) -> None:
        """config.json says what the newest checkpoint was made with: a hand edit since (a gait, a
        residual form) would resume one run's state under another's name."""
        newest = self.run_dir.latest_checkpoint()
        if newest is None or not (newest / CHECKPOINT_CONFIG).is_file():
            return
        recorded = read_json(newest / CHECKPOINT_CONFIG)
        if recorded.get("sha256") == saved.identity_sha256():
            return
        theirs, ours = recorded.get("config", {}), saved.identity()
        try:  # recorded before a field existed: the field's default is what that run ran with
            theirs = TrainConfig(**{**theirs, "steps": saved.steps}).identity()
        except (TypeError, ValueError):
            pass  # not a config of this version at all: named field by field below
        if theirs == ours:
            return
        differ = sorted(k for k in set(theirs) | set(ours)
                        if json.dumps(theirs.get(k), sort_keys=True) != json.dumps(ours.get(k), sort_keys=True))
        raise RunError(f"--resume: {self.run_dir.config_path} was changed after its checkpoint {newest.name} "
                       f"was made (fields {', '.join(differ) or 'unknown'}: config.json has "
                       + ", ".join(f"{k} {ours.get(k)!r}, the checkpoint {theirs.get(k)!r}" for k in differ[:3])
                       + "); put them back or train into another --out")

    def _start(self) -> None:
        """Fresh start (checkpoint at step 0) or restore of the newest usable checkpoint."""
        root, c = self.run_dir.root, self.config
        folder = None
        if self.resume:
            if not self.run_dir.config_path.exists():
                raise RunError(f"--resume: {root} holds no run (no config.json)")
            self._check_config()
            folder = self._restore_newest()
        elif self.run_dir.config_path.exists() or any(self.run_dir.checkpoints.iterdir()):
            raise RunError(f"{root} already holds a run; use --resume or another --out")
        else:  # a run writes config.json before any log: logs without one are not this run's to move
            foreign = [f"{name}.csv" for name in METRIC_LOGS if (root / f"{name}.csv").exists()]
            if foreign:
                raise RunError(f"{root} holds {', '.join(foreign)} but no run (no config.json); move them away "
                               "or train into another --out")
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        if folder is None:
            self.resume = False
            for name in METRIC_LOGS:  # rows of no checkpoint (a run killed before its first one): kept aside
                stale = root / f"{name}.csv"
                if stale.exists():
                    (root / "set-aside").mkdir(exist_ok=True)
                    stale.rename(root / "set-aside" / f"{name}-{stamp}.csv")
            atomic_write_json(self.run_dir.config_path, c.to_dict())
            self._fresh()
            if self.counters.warmstart_done and c.family != "bb":
                self._make_model()
            self._open_logs()
            self.checkpoint()  # from now on a resume always has a checkpoint to continue
            return
        self._open_logs()
        moved = sum(log.set_aside(self.counters.rows[name], root / "set-aside", stamp)
                    for name, log in zip(METRIC_LOGS, (self.episodes_log, self.evals_log, self.optimiser_log)))
        if moved:
            self.log(f"resumed from {folder.name}: {moved} metric rows written after it moved to {root / 'set-aside'}")

    def _run(self) -> dict:
        c = self.config
        self.progress = TrainProgress(total=c.steps + c.bb_warmstart_episodes * c.episode_steps, family=c.family,
                                      names=self.names, enabled=self.show_progress)
        if self.counters.evaluations:  # resumed: the line shows the restored best, not nan
            self.progress.best_eval = self.counters.best_return
        try:
            with self.progress:
                self.progress.advance(self.counters.env_steps)
                self._warmstart()
                if c.family == "bb":
                    if self.bb_env is None:
                        self.bb_env = make_env(c)
                        self.bb_env.reset(seed=c.seed)
                    self._zero_action_episodes("search", until=lambda: self.counters.main_steps >= c.steps
                                               or self.scheduler.optimiser.exhausted)
                    if c.bb_finalists and self.bb_tells:  # the search's result: evaluated, in best/ and the summary
                        resets = self._spread_settles() if c.bb_resets == "spread" else "random"
                        self.scheduler.theta, self.finalists = self.choose_finalist(
                            c.bb_finalists, None, "finalists.json", optimiser_steps=len(self.bb_tells), resets=resets)
                        self.evaluate()
                elif self.counters.main_steps < c.steps:
                    callback = TrainCallback(self)
                    self.model.learn(total_timesteps=c.steps - self.counters.main_steps,
                                     reset_num_timesteps=self.counters.main_steps == 0, callback=callback)
                    callback.finish()
                if self.counters.last_eval_step != self.counters.main_steps:
                    self.evaluate()  # the final point of the curve
                self.checkpoint()
        finally:
            if self.vec_env is not None:
                self.vec_env.close()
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
            "profile": self.config.profile,
            "eval_profile": self.config.eval_profile,
            "env_steps": c.env_steps,
            "main_steps": c.main_steps,
            "episodes": self.scheduler.episodes,
            "optimiser_steps": self.scheduler.optimiser_steps,
            "best_eval_return": c.best_return,
            "best_step": c.best_step,
            "train_seconds": c.train_seconds,
            "fitness_env_steps": c.fitness_steps,
            "steps_per_s": c.main_steps / c.train_seconds if c.train_seconds else None,
            "final_theta": dict(zip(self.names, map(float, self.scheduler.theta))),
        }


class TrainCallback(BaseCallback):
    """Everything the trainer does inside SB3's ``learn()``.

    On every step: count env steps, log finished episodes, book them with the scheduler and
    hand a new theta' to every training env (it applies from each env's next reset). At the
    start of every rollout (after the previous update): a policy-mean tell when one is due
    (timed as training), the actor's burn-in switch, then any evaluation or checkpoint that
    fell due, timed out of the training rate.
    """

    def __init__(self, trainer: Trainer, refresh_every: int = 1000):
        super().__init__()
        self.trainer = trainer
        self.refresh_every = refresh_every
        self._clock = None

    def _on_training_start(self) -> None:
        self._clock = time.perf_counter()

    def _lap(self) -> None:
        now = time.perf_counter()
        self.trainer.counters.train_seconds += now - self._clock
        self._clock = now

    def _on_rollout_start(self) -> None:
        trainer = self.trainer
        trainer.policy_mean_tell()  # part of training's wall time
        self._lap()
        freeze_actor(self.model, trainer.counters.main_steps < trainer.config.rl.actor_burnin_steps)
        trainer.due_events()
        trainer.check_stop()
        self._clock = time.perf_counter()

    def _on_step(self) -> bool:
        trainer = self.trainer
        counters = trainer.counters
        n = len(self.locals["infos"])
        counters.env_steps += n
        counters.main_steps += n
        changed = False
        for info in self.locals["infos"]:
            end = info.get("episode_end")
            if end is not None:
                changed |= trainer.episode_finished(end, "rl")
        if changed:
            self.training_env.env_method("set_theta", trainer.scheduler.theta)
        failpoint("rl-step")
        if counters.env_steps // self.refresh_every != (counters.env_steps - n) // self.refresh_every:
            trainer.progress.advance(counters.env_steps)
        return True

    def finish(self) -> None:
        self._lap()
