"""What a run does inside ``learn()``: SB3 callbacks, each one job, in one ``CallbackList`` per phase.

The same callbacks drive an RL phase (an SB3 agent's ``learn``) and the black-box phases
(:class:`~arrl.learning.zero_action.ZeroActionAgent`'s), so the schedule below exists once:

- every step: :class:`MetricsCallback` counts env steps and writes each finished episode's row;
  :class:`ThetaCallback` books the episode with the scheduler (Algorithm 1's asks and tells) and
  hands a new theta' to the training envs (from each env's next reset); :class:`StopCallback`
  passes the crash tests' failpoint.
- every rollout start, after the previous update: a policy-mean tell when one is due
  (:class:`ThetaCallback`), the actor's burn-in switch (:class:`CriticBurnIn`), an evaluation
  (:class:`EvalCallback`) and a checkpoint (:class:`CheckpointCallback`) when they fell due, then a
  stop asked by SIGINT or SIGTERM (:class:`StopCallback`, which checkpoints first). A checkpoint
  taken there lets a resumed run continue the same trajectory as an uninterrupted one.

:class:`TrainClock` times the main phase for steps/s, without its evaluations and checkpoints.
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from arrl.envs.episodes import run_episodes, sb3_policy
from arrl.envs.run import make_env
from arrl.learning.agents import freeze_actor
from arrl.learning.checkpoints import Checkpointer, TrainingState
from arrl.learning.config import TrainConfig
from arrl.learning.evaluation import Evaluator
from arrl.learning.metrics import RunMetrics
from arrl.learning.progress import TrainProgress
from arrl.learning.rundir import failpoint

FITNESS_SEED_OFFSET = 2_000_003  # the policy-mean fitness episodes never reuse a training or evaluation seed


def finished_episodes(infos) -> list[dict]:
    """The ``episode_end`` records of one step's infos (:class:`~arrl.learning.vec_env.EpisodeMonitor`)."""
    return [info["episode_end"] for info in infos if info.get("episode_end") is not None]


class TrainClock(BaseCallback):
    """Adds the wall time of ``learn()`` to ``counters.train_seconds``, less what runs :meth:`paused`."""

    def __init__(self, state: TrainingState):
        super().__init__()
        self.state = state
        self._since = None

    def _lap(self) -> None:
        if self._since is not None:
            now = time.perf_counter()
            self.state.counters.train_seconds += now - self._since
            self._since = now

    @contextmanager
    def paused(self):
        """Time spent in the block is not training (evaluations, checkpoints)."""
        self._lap()
        running, self._since = self._since is not None, None
        try:
            yield
        finally:
            if running:
                self._since = time.perf_counter()

    def _on_training_start(self) -> None:
        self._since = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self._lap()  # a checkpoint taken at this rollout start holds the time so far

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._lap()
        self._since = None


class MetricsCallback(BaseCallback):
    """Counts the env steps (the x axis of every metric) and writes each finished episode's row.

    ``phase``: "warmstart" (its steps are not the main phase's), "rl" or "search".
    """

    def __init__(self, state: TrainingState, metrics: RunMetrics, progress: TrainProgress, phase: str,
                 refresh_every: int = 1000):
        super().__init__()
        self.state = state
        self.metrics = metrics
        self.progress = progress
        self.phase = phase
        self.refresh_every = refresh_every  # env steps between updates of the progress line

    def _on_step(self) -> bool:
        counters, infos = self.state.counters, self.locals["infos"]
        counters.env_steps += len(infos)
        if self.phase != "warmstart":
            counters.main_steps += len(infos)
        for end in finished_episodes(infos):
            self.metrics.episode(end, counters.env_steps, self.phase)
            self.progress.episode(end["return"], end["theta"])
        if counters.env_steps // self.refresh_every != (counters.env_steps - len(infos)) // self.refresh_every:
            self.progress.advance(counters.env_steps)
        return True


class ThetaCallback(BaseCallback):
    """Algorithm 1's outer loop: the scheduler's asks and tells, and theta' handed to the training envs.

    Every finished training episode is booked with the scheduler; a tell it completes is written
    (and kept in ``tells``, the black-box phases' record, when given). With fitness_episodes
    "policy_mean" the scheduler tells from episodes of the policy's mean action instead, played at
    rollout starts on the training profile (reset seeds follow the tell's index, so a resumed run
    repeats them; they are not training data and not counted as env steps).
    """

    def __init__(self, config: TrainConfig, state: TrainingState, metrics: RunMetrics, tells: list | None = None):
        super().__init__()
        self.config = config
        self.state = state
        self.metrics = metrics
        self.tells = tells
        self._fitness_env = None

    def _told(self, told: dict) -> None:
        self.metrics.tell(told, self.state.counters.env_steps)
        if self.tells is not None:
            self.tells.append(told)

    def _on_step(self) -> bool:
        scheduler, changed = self.state.scheduler, False
        for end in finished_episodes(self.locals["infos"]):
            before = scheduler.theta
            told = scheduler.episode_finished(end["return"], end["theta"], distance=end["distance"],
                                              fell=end["terminated"])
            if told is not None:
                self._told(told)
            changed |= not np.array_equal(before, scheduler.theta)
        if changed:
            self.training_env.env_method("set_theta", scheduler.theta)
        return True

    def _on_rollout_start(self) -> None:
        c, scheduler = self.config, self.state.scheduler
        if not scheduler.tell_due:
            return
        if self._fitness_env is None:
            self._fitness_env = make_env(c, c.profile)
        env = self._fitness_env
        env.set_theta(scheduler.theta)
        # a million reset seeds per run seed: far more than any budget's tells x H
        first = FITNESS_SEED_OFFSET + 1_000_000 * c.seed + scheduler.episodes_per_update * scheduler.optimiser_steps
        result = run_episodes(env, sb3_policy(self.model), scheduler.episodes_per_update, seed=first)
        self.state.counters.fitness_steps += sum(result["steps"])
        self._told(scheduler.tell(result["returns"], result["distances"], result["fell"]))
        self.training_env.env_method("set_theta", scheduler.theta)


class CriticBurnIn(BaseCallback):
    """Holds the actor still for the first ``steps`` main-phase steps while the critics learn: with a
    zero-initialised residual, they learn the value of the base controller before the actor moves."""

    def __init__(self, state: TrainingState, steps: int):
        super().__init__()
        self.state = state
        self.steps = steps

    def _on_rollout_start(self) -> None:
        freeze_actor(self.model, self.state.counters.main_steps < self.steps)

    def _on_step(self) -> bool:
        return True


class EvalCallback(BaseCallback):
    """Evaluates once the main phase passed its next multiple of ``every`` steps (:class:`Evaluator`)."""

    def __init__(self, state: TrainingState, evaluator: Evaluator, every: int, clock: TrainClock):
        super().__init__()
        self.state = state
        self.evaluator = evaluator
        self.every = every
        self.clock = clock

    def _on_rollout_start(self) -> None:
        counters = self.state.counters
        if counters.main_steps < counters.next_eval:
            return
        if counters.last_eval_step != counters.main_steps:  # a run extended by a resume ended on one
            with self.clock.paused():
                self.evaluator.evaluate()
        while counters.next_eval <= counters.main_steps:
            counters.next_eval += self.every

    def _on_step(self) -> bool:
        return True


class CheckpointCallback(BaseCallback):
    """Checkpoints every ``every`` steps and every ``checkpoint_minutes`` (:class:`Checkpointer`).

    The main phase checkpoints once it passed its next multiple of ``every`` steps. A warm start
    (``until`` given: the end of its episodes) every ``every`` env steps since its last checkpoint,
    but not after its last episode, whose end the runner checkpoints.
    """

    def __init__(self, state: TrainingState, checkpointer: Checkpointer, every: int, clock: TrainClock | None = None,
                 until=None):
        super().__init__()
        self.state = state
        self.checkpointer = checkpointer
        self.every = every
        self.clock = clock
        self.until = until

    def _due(self) -> bool:
        counters, minutes_due = self.state.counters, self.checkpointer.minutes_due
        if self.until is not None:
            return (counters.env_steps - counters.last_checkpoint_step >= self.every or minutes_due()) \
                and not self.until()
        if counters.main_steps >= counters.next_checkpoint or minutes_due():
            while counters.next_checkpoint <= counters.main_steps:
                counters.next_checkpoint += self.every
            return True
        return False

    def _on_rollout_start(self) -> None:
        if self._due():
            with self.clock.paused() if self.clock is not None else nullcontext():
                self.checkpointer.save()

    def _on_step(self) -> bool:
        return True


class TrainingInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the run right after a checkpoint; ``exit_code`` is 128 + the signal."""

    def __init__(self, signum: int, checkpoint: Path):
        self.exit_code = 128 + signum
        super().__init__(f"{signal.Signals(signum).name}: stopped after writing checkpoint {checkpoint.name}; "
                         f"continue with: arrl train --resume --out {checkpoint.parent.parent}")


class StopSignals:
    """While entered: SIGINT and SIGTERM ask the run to stop at its next rollout start (``signum``);
    a second one stops at once (the last checkpoint stands). Only in the main thread."""

    def __init__(self, log):
        self.log = log
        self.signum: int | None = None
        self._previous = {}

    def _ask_to_stop(self, signum, _frame) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum
        self.log(f"{signal.Signals(signum).name}: writing a checkpoint, then stopping (again: stop now)")

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._ask_to_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class StopCallback(BaseCallback):
    """At a rollout start after SIGINT or SIGTERM: checkpoint, then stop (:class:`TrainingInterrupted`).
    After every step's books are kept: the crash tests' failpoint ``failpoint_name`` (:func:`failpoint`)."""

    def __init__(self, signals: StopSignals, checkpointer: Checkpointer, failpoint_name: str):
        super().__init__()
        self.signals = signals
        self.checkpointer = checkpointer
        self.failpoint_name = failpoint_name

    def _on_rollout_start(self) -> None:
        if self.signals.signum is not None:
            raise TrainingInterrupted(self.signals.signum, self.checkpointer.save())

    def _on_step(self) -> bool:
        failpoint(self.failpoint_name)
        return True
