"""``arrl gait-search``: the pure black-box search of theta' for one gait (zero residual, paper
section III-D), with its own defaults, and the parameter file it makes.

The search is the trainer's pure black-box family (``arrl train --agent none``, one engine:
docs/learning.md, "One black-box search"), run into a run folder with these defaults: the
optimiser starts in the middle of the ranges; each candidate theta' runs
``episodes_per_candidate`` episodes whose reset settles are spread over the env's settle range
(1 and 10 ticks for two; the same for every candidate, so candidates are compared on equal
terms: walking turned out sensitive to the reset state). Fitness, minimised: ``-return`` (or
``-distance``) averaged over those episodes, plus ``fall_penalty`` times the fraction of
episodes that ended before their 1000 steps. The best few candidates (``finalists``) then run one
episode from every settle of the range, and the best of those that never fell is kept (a
candidate can look good on a few resets by luck). Its figures are those of
``arrl rollout --settle-sweep`` and ``arrl rollout --episodes 5 --seed S``.
"""

from __future__ import annotations

import tempfile
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from arrl.controllers.base_controller import DEFAULT_THETA_RANGES, as_theta, theta_dict
from arrl.controllers.gaits import check_gait
from arrl.envs.bipedal import BipedalWalkConfig
from arrl.experiments.rollout import RolloutConfig, run_rollout
from arrl.robots import DEFAULT_ROBOT
from arrl.learning.config import TrainConfig, default_config
from arrl.learning.optimisers import OPTIMISERS
from arrl.learning.scheduler import FITNESSES


@dataclass(frozen=True)
class GaitSearchConfig:
    """Options of ``arrl gait-search``."""

    gait: str = "sine"  # the gait whose theta' is searched
    budget: int = 150  # candidates told to the optimiser
    seed: int = 0  # seeds the optimiser and the episodes' resets
    optimiser: str = "cmaes"  # cmaes, tbpsa or bo
    fitness: str = "return"  # "return" or "distance" of the episodes
    fall_penalty: float = 500.0  # added to the fitness per episode that ended early
    episodes_per_candidate: int = 2  # episodes averaged per candidate, their settles spread over the range
    sigma: float = 0.2  # initial step of the optimiser, in the unit cube of the ranges
    theta0: tuple[float, ...] | None = None  # first candidate; None: the middle of the ranges
    finalists: int = 5  # best candidates run from every reset settle before one is chosen
    verify_episodes: int = 5  # rollout episodes of the chosen theta' for the report (seeds seed, seed + 1, ...)
    env_kwargs: dict = field(default_factory=dict)  # further BipedalWalkEnv arguments

    def __post_init__(self):
        if check_gait(self.gait) is None:
            raise ValueError("gait-search needs a gait")
        if self.optimiser not in OPTIMISERS:
            raise ValueError(f"unknown optimiser {self.optimiser!r}; choose from {', '.join(OPTIMISERS)}")
        if self.fitness not in FITNESSES:
            raise ValueError(f"fitness must be one of {', '.join(FITNESSES)}, got {self.fitness!r}")
        for name in ("budget", "episodes_per_candidate", "finalists", "verify_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.sigma <= 1:
            raise ValueError(f"sigma must be in (0, 1], got {self.sigma}")
        if self.theta0 is not None:
            as_theta(self.theta0, self.gait, self.env_kwargs.get("gait_ranges", DEFAULT_THETA_RANGES))

    def train_config(self) -> TrainConfig:
        """The trainer's pure black-box run of this search."""
        env_kwargs = dict(self.env_kwargs)
        profile = env_kwargs.pop("profile", "nominal")
        robot = env_kwargs.pop("robot", DEFAULT_ROBOT)
        # an upper bound: the search ends when the optimiser's budget is spent
        steps = self.budget * self.episodes_per_candidate * BipedalWalkConfig(**env_kwargs).max_steps
        return default_config(
            "none", self.optimiser, robot=robot, gait=self.gait, seed=self.seed, steps=steps,
            profile=profile, eval_profile=profile, env_kwargs=env_kwargs,
            optimiser_budget=self.budget, optimiser_sigma=self.sigma,
            theta0="middle" if self.theta0 is None else tuple(self.theta0),
            fitness=self.fitness, fall_penalty=self.fall_penalty, bb_resets="spread",
            episodes_per_update=self.episodes_per_candidate, bb_finalists=self.finalists,
            eval_every=steps + 1, eval_episodes=self.verify_episodes,  # one evaluation: the chosen finalist's
            video_seconds=0.0)


def run_gait_search(config: GaitSearchConfig = GaitSearchConfig(), run_dir: str | Path | None = None,
                    show_progress: bool = False) -> dict:
    """Search theta' into ``run_dir`` (None: a temporary folder, removed after), check the best
    candidates on every reset, and report the chosen one's figures."""
    # torch and SB3: loaded only once a search runs, not by `arrl gait-search --help`
    from arrl.learning.evaluation import SWEEP_FIGURES  # torch: see above
    from arrl.learning.trainer import Trainer  # torch: see above

    folder_context = tempfile.TemporaryDirectory(prefix="arrl-gait-search-") if run_dir is None else nullcontext(run_dir)
    with folder_context as folder:
        trainer = Trainer(config.train_config(), folder, show_progress=show_progress)
        trainer.run()
    history = [{"theta": theta_dict(told["theta"]), "fitness": told["fitness"],
                "mean_return": float(np.mean(told["returns"])), "mean_distance": float(np.mean(told["distances"])),
                "falls": int(sum(told["fell"]))} for told in trainer.state.bb_tells]
    record = trainer.finalists
    finalists, chosen = record["finalists"], record["chosen"]
    rollout = run_rollout(RolloutConfig(gait=config.gait, theta=tuple(finalists[chosen]["theta"].values()),
                                        episodes=config.verify_episodes, seed=config.seed,
                                        env_kwargs=config.env_kwargs))
    return {
        "gait": config.gait,
        "theta": finalists[chosen]["theta"],
        "fitness": finalists[chosen]["fitness"],
        "best_fitness": finalists[0]["fitness"],
        "finalist_rank": chosen,
        "finalists_without_fall": sum(f["settle_sweep"]["falls"] == 0 for f in finalists),
        "candidates": len(history),
        "candidates_without_fall": sum(h["falls"] == 0 for h in history),
        "search_settle_ticks": record["resets"],
        "history": history,
        "settle_sweep": finalists[chosen]["settle_sweep"],
        "rollout": {"seed": config.seed, **{k: rollout[k] for k in SWEEP_FIGURES}},
        "run_dir": None if run_dir is None else str(run_dir),
        "config": asdict(config),
    }
