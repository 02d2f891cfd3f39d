"""A run's checkpoints: what one holds, writing it, restoring the newest usable one, and the checks
a resume makes first.

A checkpoint (``RUN/checkpoints/ckpt-N/``, committed atomically by :class:`~arrl.learning.rundir.RunDir`)
holds everything a resumed run needs to continue the same trajectory as an uninterrupted one:

    trainer.pkl         the counters, the scheduler with its optimiser, the black-box tells and env,
                        every training env's snapshot (simulator, controller and RNG state, also from
                        subprocesses), the global RNG states and the metric row counts
    agent.zip           the agent (RL phase), with replay_buffer.pkl for an off-policy one
    config.json         the identity of the config it was made with, and its hash
"""

from __future__ import annotations

import json
import pickle
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from arrl.envs.run import make_env
from arrl.learning.agents import resolve_agent_class
from arrl.learning.config import TrainConfig
from arrl.learning.metrics import RunMetrics, metric_rows
from arrl.learning.rundir import RunDir, RunError, atomic_write_json, load_pickle, read_json
from arrl.learning.scheduler import ThetaScheduler
from arrl.learning.vec_env import make_vec_env, restore_envs, snapshot_envs

_now = time.monotonic  # the checkpoint clock (a test may wind it)
CHECKPOINT_CONFIG = "config.json"  # in each checkpoint: the identity of the config it was made with, and its hash


@dataclass
class Counters:
    """The run's progress outside the agent and the envs; saved in every checkpoint."""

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
    rows: dict = field(default_factory=dict)  # the metric logs' row counts (RunMetrics.rows)


@dataclass
class TrainingState:
    """Everything a checkpoint restores: the runner and its callbacks share this one object."""

    counters: Counters
    scheduler: ThetaScheduler
    bb_tells: list = field(default_factory=list)  # the tells of the black-box phases (the scheduler's records)
    bb_env: object = None  # the single env of a black-box phase
    model: object = None  # the agent (RL phase)
    vec_env: object = None  # its training envs


class Checkpointer:
    """Writes checkpoints of ``state`` into ``run_dir``, and keeps the clock of the minutes between them."""

    def __init__(self, run_dir: RunDir, config: TrainConfig, state: TrainingState, metrics: RunMetrics):
        self.run_dir = run_dir
        self.config = config
        self.state = state
        self.metrics = metrics
        self._clock = _now()

    def minutes_due(self) -> bool:
        """``checkpoint_minutes`` of wall time have passed since the last checkpoint."""
        minutes = self.config.checkpoint_minutes
        return bool(minutes) and _now() - self._clock >= 60.0 * minutes

    def save(self) -> Path:
        """A checkpoint at the current step, committed; its folder."""
        state, c = self.state, self.state.counters
        c.rows = self.metrics.rows()
        tmp = self.run_dir.new_checkpoint_folder(c.env_steps)
        saved = {
            "counters": c,
            "scheduler": state.scheduler,
            "bb_tells": state.bb_tells,
            "bb_env": state.bb_env,
            "envs": None,
            "numpy_rng": np.random.get_state(),
            "python_rng": random.getstate(),
            "torch_rng": torch.get_rng_state(),
        }
        if state.model is not None:
            state.model.save(tmp / "agent.zip")
            if hasattr(state.model, "replay_buffer"):
                state.model.save_replay_buffer(tmp / "replay_buffer.pkl")
            saved["action_space_rng"] = state.model.action_space.np_random.bit_generator.state
            saved["envs"] = snapshot_envs(state.vec_env)
        c.last_checkpoint_step = c.env_steps
        # the config this state belongs to: a resume refuses a config.json edited since (check_resume_config)
        atomic_write_json(tmp / CHECKPOINT_CONFIG, {"sha256": self.config.identity_sha256(),
                                                    "config": self.config.identity()})
        with open(tmp / "trainer.pkl", "wb") as f:
            pickle.dump(saved, f)
        self.metrics.flush()
        self._clock = _now()
        return self.run_dir.commit_checkpoint(tmp, c.env_steps)


def restore(folder: Path, config: TrainConfig) -> TrainingState:
    """The state of one checkpoint folder, the global RNGs set as they were; :class:`RunError` if it is damaged."""
    saved = load_pickle(folder / "trainer.pkl")
    state = None
    try:
        state = TrainingState(saved["counters"], saved["scheduler"], saved["bb_tells"], saved["bb_env"])
        if (folder / "agent.zip").exists():
            _restore_agent(folder, saved, config, state)
        np.random.set_state(saved["numpy_rng"])
        random.setstate(saved["python_rng"])
        torch.set_rng_state(saved["torch_rng"])
    except Exception as error:  # a damaged agent.zip, replay buffer or env snapshot
        if state is not None and state.vec_env is not None:
            state.vec_env.close()
        if isinstance(error, RunError):
            raise
        raise RunError(f"{folder} cannot be restored ({type(error).__name__}: {error})") from None
    return state


def _restore_agent(folder: Path, saved: dict, config: TrainConfig, state: TrainingState) -> None:
    cls = resolve_agent_class(config.agent)
    torch.set_num_threads(config.rl.torch_threads)
    state.vec_env = make_vec_env(lambda: make_env(config, training=True), config.n_envs, config.env_workers)
    restore_envs(state.vec_env, saved["envs"])
    # loaded without an env: SB3 would reseed the envs (and us) on load; RNGs are restored after
    state.model = cls.load(folder / "agent.zip", device="cpu")
    state.model.set_env(state.vec_env, force_reset=False)
    if state.counters.main_steps == 0:  # stopped before the first RL step: seed the first
        state.vec_env.seed(config.seed)  # reset as the fresh agent did (SB3 seeds its env once)
    if (folder / "replay_buffer.pkl").exists():
        load_pickle(folder / "replay_buffer.pkl")  # a damaged buffer fails here with its name
        state.model.load_replay_buffer(folder / "replay_buffer.pkl")
    state.model.action_space.np_random.bit_generator.state = saved["action_space_rng"]


def restore_newest(run_dir: RunDir, config: TrainConfig, log) -> tuple[Path, TrainingState] | None:
    """The newest checkpoint that is complete and loads, and its state; None when there is none and
    no metric row would be lost by starting afresh. Raises :class:`RunError` otherwise."""
    skipped = []
    for folder, problem in run_dir.checkpoint_candidates():
        if problem is None:
            try:
                state = restore(folder, config)
            except RunError as error:
                problem = str(error)
            else:
                if skipped:
                    log(f"resumed from {folder.name}, skipped " + "; ".join(skipped))
                return folder, state
        skipped.append(f"{folder.name}: {problem}")
    rows = metric_rows(run_dir.root)
    if rows == 0:
        log(f"no checkpoint in {run_dir.checkpoints} and no metric rows: starting afresh")
        return None
    found = "; ".join(skipped) if skipped else "no checkpoint"
    raise RunError(f"--resume: no usable checkpoint in {run_dir.checkpoints} ({found}); its {rows} metric "
                   f"rows are kept as they are; move the folder away or train into another --out")


def check_resume_config(run_dir: RunDir, config: TrainConfig, log) -> None:
    """A resume continues the same run: only a longer ``steps`` may differ (recorded in ``history``,
    ``config`` and config.json updated)."""
    saved = TrainConfig(**json.loads(run_dir.config_path.read_text())).to_dict()  # resolved, as now
    now = config.to_dict()
    differ = sorted(k for k in saved if k in now and k not in ("steps", "history") and
                    json.dumps(saved.get(k), sort_keys=True) != json.dumps(now.get(k), sort_keys=True))
    if differ:
        raise RunError(f"--resume: the config differs from the run's in {', '.join(differ)}")
    _check_checkpoint_config(run_dir, TrainConfig(**json.loads(run_dir.config_path.read_text())))
    if now["steps"] < saved["steps"]:
        raise RunError(f"--resume: --steps {now['steps']} is below the run's {saved['steps']}; a resume may only "
                       "extend it")
    if now["steps"] > saved["steps"]:
        config.history = list(saved.get("history", [])) + [{
            "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "steps": [saved["steps"], now["steps"]]}]
        atomic_write_json(run_dir.config_path, config.to_dict())
        log(f"steps extended from {saved['steps']} to {now['steps']} (config.json history)")


def _check_checkpoint_config(run_dir: RunDir, saved: TrainConfig) -> None:
    """config.json says what the newest checkpoint was made with: a hand edit since (a gait, a
    residual form) would resume one run's state under another's name."""
    newest = run_dir.latest_checkpoint()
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
    raise RunError(f"--resume: {run_dir.config_path} was changed after its checkpoint {newest.name} "
                   f"was made (fields {', '.join(differ) or 'unknown'}: config.json has "
                   + ", ".join(f"{k} {ours.get(k)!r}, the checkpoint {theirs.get(k)!r}" for k in differ[:3])
                   + "); put them back or train into another --out")
