"""The runner of the paper's three families (Algorithm 1): a run folder in, its phases run, a summary out.

- ARRL: an SB3-API agent (TD3, SAC, PPO, ...) learns the residual; a nevergrad optimiser tunes
  theta' every H training episodes (:class:`~arrl.learning.scheduler.ThetaScheduler`).
- Pure RL: the same agent with the base controller off.
- Pure black-box: the optimiser alone, RL action zero (H = 1 in the paper), optionally ending
  with finalists (:func:`~arrl.learning.evaluation.choose_finalist`). ``arrl gait-search`` runs
  this family with its own defaults (:mod:`arrl.experiments.gait_search`).

Phases: an optional black-box warm start (zero RL action, at simulator speed), the main phase
(the black-box search, or the agent's ``learn()``), and a final evaluation. Every phase is one
``learn(total, callback)`` call, of the SB3 agent or of the :class:`~arrl.learning.zero_action.ZeroActionAgent`,
with the callbacks of :mod:`arrl.learning.callbacks`. The rest lives beside it: checkpoints and
resume in :mod:`~arrl.learning.checkpoints`, the CSV and TensorBoard rows in :mod:`~arrl.learning.metrics`,
evaluations and the best policy in :mod:`~arrl.learning.evaluation`, the folder and its lock in
:mod:`~arrl.learning.rundir`.

Nothing is lost (docs/learning.md, "Runs that survive"): a checkpoint is written at the start, every
``checkpoint_every`` steps or ``checkpoint_minutes`` minutes in every phase, and on SIGINT or SIGTERM
before the process exits; a resume continues the newest complete checkpoint and moves the metric
rows written after it into ``RUN/set-aside/``. One process writes a run folder (``RUN/.lock``).

Agents and optimisers are names resolved by :mod:`~arrl.learning.agents` and
:mod:`~arrl.learning.optimisers`; nothing below branches on which one it is.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import CallbackList

from arrl.controllers.base_controller import THETA_NAMES, mid_theta, random_theta, theta_bounds
from arrl.envs.run import make_env
from arrl.learning.agents import make_agent
from arrl.learning.callbacks import (CheckpointCallback, CriticBurnIn, EvalCallback, MetricsCallback, StopCallback,
                                     StopSignals, ThetaCallback, TrainClock)
from arrl.learning.checkpoints import (Checkpointer, Counters, TrainingState, check_resume_config,
                                       restore_newest)
from arrl.learning.config import TrainConfig
from arrl.learning.evaluation import Evaluator, choose_finalist, spread_settles
from arrl.learning.metrics import METRIC_LOGS, RunMetrics
from arrl.learning.optimisers import ThetaOptimiser
from arrl.learning.progress import TrainProgress
from arrl.learning.rundir import RunDir, RunError, RunLock, atomic_write_json
from arrl.learning.scheduler import ThetaScheduler
from arrl.learning.vec_env import make_vec_env
from arrl.learning.zero_action import ZeroActionAgent

_Counters = Counters  # checkpoints written before the counters moved to arrl.learning.checkpoints pickled this name


class Trainer:
    """Runs one :class:`TrainConfig` into a run folder; ``resume=True`` continues its last checkpoint.

    After :meth:`run`: ``state`` (:class:`~arrl.learning.checkpoints.TrainingState`: counters,
    scheduler, agent, envs, black-box tells) and ``finalists`` (the pure black-box search's, or None).
    """

    def __init__(self, config: TrainConfig, out: str | Path, resume: bool = False, show_progress: bool = True,
                 log=None):
        self.config = config
        self.run_dir = RunDir(out)
        self.lock = RunLock(out)
        self.log = log or (lambda line: print(f"arrl: note: {line}", file=sys.stderr, flush=True))
        self.resume = resume
        self.show_progress = show_progress
        self.state: TrainingState | None = None
        self.finalists: dict | None = None  # the pure black-box search's finalists (RUN/finalists.json)
        self.metrics: RunMetrics | None = None
        self.checkpointer: Checkpointer | None = None
        self.evaluator: Evaluator | None = None
        self.progress: TrainProgress | None = None
        self.signals = StopSignals(self.log)

    # --- entry point ------------------------------------------------------------------
    def run(self) -> dict:
        root = self.run_dir.root
        if root.exists() and not root.is_dir():
            raise RunError(f"--out {str(root)!r} is a file, not a run folder")
        self.run_dir.create()
        note = self.lock.acquire()
        if note:
            self.log(note)
        self.run_dir.remove_partial_checkpoints()
        try:
            with self.signals:
                self._start()
                return self._run()
        finally:
            self.lock.release()

    # --- set-up -----------------------------------------------------------------------
    def _start(self) -> None:
        """Fresh start (checkpoint at step 0) or restore of the newest usable checkpoint."""
        root, c = self.run_dir.root, self.config
        restored = None
        if self.resume:
            if not self.run_dir.config_path.exists():
                raise RunError(f"--resume: {root} holds no run (no config.json)")
            check_resume_config(self.run_dir, c, self.log)
            restored = restore_newest(self.run_dir, c, self.log)
        elif self.run_dir.config_path.exists() or any(self.run_dir.checkpoints.iterdir()):
            raise RunError(f"{root} already holds a run; use --resume or another --out")
        else:  # a run writes config.json before any log: logs without one are not this run's to move
            foreign = [f"{name}.csv" for name in METRIC_LOGS if (root / f"{name}.csv").exists()]
            if foreign:
                raise RunError(f"{root} holds {', '.join(foreign)} but no run (no config.json); move them away "
                               "or train into another --out")
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        if restored is None:
            self.resume = False
            for name in METRIC_LOGS:  # rows of no checkpoint (a run killed before its first one): kept aside
                stale = root / f"{name}.csv"
                if stale.exists():
                    (root / "set-aside").mkdir(exist_ok=True)
                    stale.rename(root / "set-aside" / f"{name}-{stamp}.csv")
            atomic_write_json(self.run_dir.config_path, c.to_dict())
            self._fresh()
            if self.state.counters.warmstart_done and c.family != "bb":
                self._make_model()
            self._open(RunMetrics(self.run_dir))
            self.checkpointer.save()  # from now on a resume always has a checkpoint to continue
            return
        folder, self.state = restored
        self._open(RunMetrics(self.run_dir, purge_after=self.state.counters.env_steps))
        moved = self.metrics.set_aside(self.state.counters.rows, root / "set-aside", stamp)
        if moved:
            self.log(f"resumed from {folder.name}: {moved} metric rows written after it moved to {root / 'set-aside'}")

    def _open(self, metrics: RunMetrics) -> None:
        self.metrics = metrics
        self.checkpointer = Checkpointer(self.run_dir, self.config, self.state, metrics)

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
        scheduler = ThetaScheduler(
            optimiser, mid_theta(c.gait, ranges) if theta0 is None else theta0, episodes_per_update=episodes_per_update,
            warmup_episodes=0 if warm else c.optimiser_warmup_episodes, fitness=c.fitness, fall_penalty=c.fall_penalty)
        counters = Counters(next_eval=c.eval_every, next_checkpoint=c.checkpoint_every, warmstart_done=not warm)
        self.state = TrainingState(counters, scheduler)
        if warm or c.family == "bb":
            self.state.bb_env = make_env(c, c.bb_warmstart_profile if warm else None)
            self.state.bb_env.reset(seed=c.seed)
            if c.bb_resets == "spread":
                scheduler.episodes_per_update = len(self._spread_settles())

    def _make_model(self) -> None:
        c, state = self.config, self.state
        state.vec_env = make_vec_env(lambda: make_env(c, training=True), c.n_envs, c.env_workers)
        state.vec_env.env_method("set_theta", state.scheduler.theta)
        state.scheduler.tells_from_training = c.fitness_episodes == "training"
        state.model = make_agent(c.agent, state.vec_env, c.rl, seed=c.seed, total_steps=c.steps)

    # --- phases -----------------------------------------------------------------------
    def _run(self) -> dict:
        c, state = self.config, self.state
        counters = state.counters
        self.progress = TrainProgress(total=c.steps + c.bb_warmstart_episodes * c.episode_steps, family=c.family,
                                      names=list(THETA_NAMES), enabled=self.show_progress)
        if counters.evaluations:  # resumed: the line shows the restored best, not nan
            self.progress.best_eval = counters.best_return
        self.evaluator = Evaluator(c, self.run_dir, state, self.metrics, self.progress)
        try:
            with self.progress:
                self.progress.advance(counters.env_steps)
                if not counters.warmstart_done:
                    self._warm_start()
                if c.family == "bb":
                    self._search()
                elif counters.main_steps < c.steps:
                    state.model.learn(total_timesteps=c.steps - counters.main_steps,
                                      reset_num_timesteps=counters.main_steps == 0, callback=self._callbacks("rl"))
                if counters.last_eval_step != counters.main_steps:
                    self.evaluator.evaluate()  # the final point of the curve
                self.checkpointer.save()
        finally:
            if state.vec_env is not None:
                state.vec_env.close()
        summary = self.summary()
        atomic_write_json(self.run_dir.root / "summary.json", summary)
        self.metrics.close()
        return summary

    def _warm_start(self) -> None:
        """Black-box episodes before RL; RL then starts from the best theta' found."""
        c, state = self.config, self.state
        scheduler = state.scheduler

        def over() -> bool:
            return scheduler.episodes >= c.bb_warmstart_episodes

        agent = ZeroActionAgent(state.bb_env, scheduler.theta, self._resets(), until=over)
        agent.learn(sys.maxsize, self._callbacks("warmstart", until=over))  # counted in episodes, not steps
        state.counters.warmstart_done = True
        scheduler.episodes_per_update = c.episodes_per_update  # ARRL proper from here on
        # the agent's random-action warm-up must not spend the optimiser's budget: wait
        # optimiser_warmup_episodes before telling again
        scheduler.pause(c.optimiser_warmup_episodes, self._warm_start_choice())
        state.bb_env = None
        if c.family != "bb":
            self._make_model()
        self.evaluator.evaluate()  # the curve's first point: the warm start's theta' under the untrained agent
        self.checkpointer.save()

    def _warm_start_choice(self) -> np.ndarray:
        """The theta' RL starts from: the optimiser's recommendation, or the most robust finalist
        (``warmstart.json``)."""
        c, tells = self.config, self.state.bb_tells
        recommended = self.state.scheduler.optimiser.recommend()
        if not c.bb_warmstart_finalists or not tells:
            return recommended
        theta, _ = choose_finalist(c, tells, c.bb_warmstart_finalists, c.bb_warmstart_profile,
                                   self.run_dir.root / "warmstart.json", episodes=c.bb_warmstart_episodes,
                                   optimiser_steps=len(tells), recommended=dict(zip(THETA_NAMES, map(float, recommended))))
        return theta

    def _search(self) -> None:
        """The pure black-box family's main phase: until its steps or the optimiser's budget are spent."""
        c, state = self.config, self.state
        scheduler = state.scheduler
        if state.bb_env is None:
            state.bb_env = make_env(c)
            state.bb_env.reset(seed=c.seed)
        agent = ZeroActionAgent(state.bb_env, scheduler.theta, self._resets(),
                                until=lambda: scheduler.optimiser.exhausted)
        agent.learn(c.steps - state.counters.main_steps, self._callbacks("search"))
        if c.bb_finalists and state.bb_tells:  # the search's result: evaluated, in best/ and the summary
            resets = self._spread_settles() if c.bb_resets == "spread" else "random"
            scheduler.theta, self.finalists = choose_finalist(
                c, state.bb_tells, c.bb_finalists, None, self.run_dir.root / "finalists.json",
                optimiser_steps=len(state.bb_tells), resets=resets)
            self.evaluator.evaluate()

    def _spread_settles(self) -> list[int]:
        """The reset settles of one theta's episodes when ``bb_resets`` is "spread"."""
        return spread_settles(self.state.bb_env.unwrapped.settle_range, self.state.scheduler.episodes_per_update)

    def _resets(self):
        """The resets of zero-action episodes: the env's random stream, or the same spread for every theta'."""
        if self.config.bb_resets != "spread":
            return lambda: {}
        settles, scheduler, seed = self._spread_settles(), self.state.scheduler, self.config.seed
        return lambda: {"seed": seed, "settle_ticks": settles[scheduler.episodes_in_step]}

    def _callbacks(self, phase: str, until=None) -> CallbackList:
        """The callbacks of a phase ("warmstart", "rl" or "search"), in the order they act."""
        c, state = self.config, self.state
        booked = [MetricsCallback(state, self.metrics, self.progress, phase),
                  ThetaCallback(c, state, self.metrics, tells=None if phase == "rl" else state.bb_tells)]
        stop = StopCallback(self.signals, self.checkpointer, "rl-step" if phase == "rl" else "bb-episode")
        if phase == "warmstart":  # no evaluations, and its steps are not timed as training
            return CallbackList([*booked, CheckpointCallback(state, self.checkpointer, c.checkpoint_every,
                                                             until=until), stop])
        clock = TrainClock(state)
        burn_in = [CriticBurnIn(state, c.rl.actor_burnin_steps)] if phase == "rl" else []
        return CallbackList([clock, *booked, *burn_in, EvalCallback(state, self.evaluator, c.eval_every, clock),
                             CheckpointCallback(state, self.checkpointer, c.checkpoint_every, clock), stop])

    def summary(self) -> dict:
        c, counters, scheduler = self.config, self.state.counters, self.state.scheduler
        return {
            "family": c.family,
            "agent": c.agent,
            "optimiser": c.optimiser,
            "gait": c.gait,
            "seed": c.seed,
            "profile": c.profile,
            "eval_profile": c.eval_profile,
            "env_steps": counters.env_steps,
            "main_steps": counters.main_steps,
            "episodes": scheduler.episodes,
            "optimiser_steps": scheduler.optimiser_steps,
            "best_eval_return": counters.best_return,
            "best_step": counters.best_step,
            "train_seconds": counters.train_seconds,
            "fitness_env_steps": counters.fitness_steps,
            "steps_per_s": counters.main_steps / counters.train_seconds if counters.train_seconds else None,
            "final_theta": dict(zip(THETA_NAMES, map(float, scheduler.theta))),
        }
