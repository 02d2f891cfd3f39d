"""A run's evaluations, its best policy, and the black-box search's finalists.

An evaluation plays the policy with its theta' and theta' alone (zero RL action) on the same fresh
episodes of the evaluation profile (reset seeds from :data:`EVAL_SEED_OFFSET`, never a training
seed); the best so far is kept in ``RUN/best/`` (agent.zip and theta.json). A black-box search
ends with finalists (:func:`choose_finalist`): a fitness averages a few resets, so the best-scored
theta' may be lucky.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arrl.controllers.base_controller import THETA_NAMES
from arrl.envs.episodes import run_episodes, sb3_policy, settle_sweep
from arrl.envs.run import make_env
from arrl.learning.checkpoints import TrainingState
from arrl.learning.config import TrainConfig
from arrl.learning.metrics import RunMetrics
from arrl.learning.progress import TrainProgress
from arrl.learning.rundir import RunDir, atomic_write_json

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes never reuse a training seed
# the figures of a finalist's settle sweep kept in RUN/warmstart.json and RUN/finalists.json
SWEEP_FIGURES = ("episodes", "mean_return", "std_return", "mean_distance", "std_distance", "mean_steps", "min_steps",
                 "falls", "reward_terms")


def spread_settles(settles: range, count: int) -> list[int]:
    """``count`` settle tick counts spread evenly over the range, ends included (at most one per settle)."""
    return sorted({int(round(v)) for v in np.linspace(settles.start, settles.stop - 1, count)})


class Evaluator:
    """Evaluates ``state``'s agent (none: theta' alone) and theta', books it, and keeps the best."""

    def __init__(self, config: TrainConfig, run_dir: RunDir, state: TrainingState, metrics: RunMetrics,
                 progress: TrainProgress):
        self.config = config
        self.run_dir = run_dir
        self.state = state
        self.metrics = metrics
        self.progress = progress
        self._env = None  # the evaluation env, built at the first evaluation

    @property
    def model(self):
        return self.state.model

    def evaluate(self) -> dict:
        """The policy and its theta' alone, on the same fresh episodes of the evaluation profile."""
        c, counters, theta = self.config, self.state.counters, self.state.scheduler.theta
        if self._env is None:
            self._env = make_env(c, c.eval_profile)
        env = self._env
        env.set_theta(theta)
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
        self.metrics.evaluation({"evaluation": counters.evaluations, "step": counters.env_steps,
                                 "mean_return": result["mean_return"], "std_return": result["std_return"],
                                 "mean_distance": result["mean_distance"], "falls": result["falls"],
                                 "best_return": counters.best_return, "theta_alone_return": alone["mean_return"],
                                 "theta_alone_distance": alone["mean_distance"], "theta_alone_falls": alone["falls"],
                                 "steps_per_s": steps_per_s}, theta)
        self.progress.evaluation(result["mean_return"], counters.best_return)
        return result

    def _save_best(self, result: dict) -> None:
        c, best = self.config, self.run_dir.best
        if self.model is not None:
            tmp = best / ".agent.zip.tmp"
            self.model.save(tmp)
            tmp.replace(best / "agent.zip")
        atomic_write_json(best / "theta.json", {
            "gait": c.gait,
            "theta": dict(zip(THETA_NAMES, map(float, self.state.scheduler.theta))),
            "step": self.state.counters.env_steps,
            "eval_profile": c.eval_profile,
            "eval_mean_return": result["mean_return"],
            "eval_mean_distance": result["mean_distance"],
            "agent": c.agent,
            "family": c.family,
            "residual_scale": c.residual_scale,
            "residual_form": c.residual_form,
            "base_controller": c.family != "rl",
        })


def choose_finalist(config: TrainConfig, tells: list[dict], count: int, profile: str | None, record: Path,
                    **about) -> tuple[np.ndarray, dict]:
    """The most robust of the ``count`` best-scored theta' of the black-box ``tells``, and the record of the choice.

    The finalists run once from every reset settle (zero action, not counted as training steps)
    on ``profile`` and the best that never fell wins, its return breaking ties. The record, also
    written to ``record``: ``about``, the finalists (best first) with their sweeps' figures, and
    ``chosen``, the rank of the winner.
    """
    best = sorted(tells, key=lambda told: told["fitness"])[:count]
    env = make_env(config, profile)
    finalists = []
    try:
        for told in best:
            env.set_theta(told["theta"])
            sweep = settle_sweep(env, None, seed=EVAL_SEED_OFFSET + config.seed)
            finalists.append({"theta": dict(zip(THETA_NAMES, map(float, told["theta"]))),
                              "fitness": told["fitness"], "settle_sweep": {k: sweep[k] for k in SWEEP_FIGURES}})
    finally:
        env.close()
    chosen = max(range(len(finalists)), key=lambda i: (finalists[i]["settle_sweep"]["falls"] == 0,
                                                        finalists[i]["settle_sweep"]["mean_return"]))
    choice = {**about, "finalists": finalists, "chosen": chosen}
    atomic_write_json(record, choice)
    return np.asarray(best[chosen]["theta"], float), choice
