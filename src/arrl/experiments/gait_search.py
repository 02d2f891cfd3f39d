"""Black-box search of theta' for one gait with zero residual (pure black-box, paper section III-D, H = 1).

Each candidate theta' from the optimiser (nevergrad CMA by default, in the unit cube of the
ranges) runs ``episodes_per_candidate`` episodes of the bipedal env whose reset settles are
spread over the env's settle range (1 and 10 ticks for two; the same for every candidate, so
candidates are compared on equal terms: walking turned out sensitive to the reset state).
Fitness, minimised: ``-return`` (or ``-distance``) averaged over those episodes, plus
``fall_penalty`` times the fraction of episodes that ended before their 1000 steps. The best few
candidates (``finalists``) then run one episode from every settle of the range, and the best of
those that never fell is kept (a candidate can look good on a few resets by luck). Its figures
are those of ``arrl rollout --settle-sweep`` and ``arrl rollout --episodes 5 --seed S``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from arrl.controllers.base_controller import as_theta, theta_bounds, theta_dict
from arrl.controllers.gaits import check_gait
from arrl.envs.bipedal import BipedalWalkEnv
from arrl.envs.episodes import run_episode, summarise
from arrl.experiments.rollout import RolloutConfig, run_rollout
from arrl.learning.optimisers import OPTIMISERS, ThetaOptimiser

FITNESSES = ("return", "distance")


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
            as_theta(self.theta0, self.gait)


def candidate_fitness(summary: dict, config: GaitSearchConfig) -> float:
    """Fitness of one candidate's episodes (lower is better), from :func:`summarise`."""
    score = summary["mean_return"] if config.fitness == "return" else summary["mean_distance"]
    return -score + config.fall_penalty * summary["falls"] / summary["episodes"]


def spread_settles(settles: range, count: int) -> list[int]:
    """``count`` settle tick counts spread evenly over the range, ends included."""
    return sorted({int(round(v)) for v in np.linspace(settles.start, settles.stop - 1, count)})


def run_gait_search(config: GaitSearchConfig = GaitSearchConfig(), on_candidate=None) -> dict:
    """Search theta', then check the best candidates on every reset; ``on_candidate(i, theta, fitness)`` follows progress."""
    low, high = theta_bounds(config.gait)
    optimiser = ThetaOptimiser(config.optimiser, low, high, config.budget, config.seed,
                               theta0=config.theta0, sigma=config.sigma)
    env = BipedalWalkEnv(gait=config.gait, **config.env_kwargs)
    settles = spread_settles(env.settle_range, config.episodes_per_candidate)
    history = []

    def episodes_at(settle_counts, theta):
        env.set_theta(theta)
        return summarise([run_episode(env, None, config.seed, n) for n in settle_counts])

    try:
        for i in range(config.budget):
            theta = optimiser.ask()
            summary = episodes_at(settles, theta)
            fitness = candidate_fitness(summary, config)
            optimiser.tell(fitness)
            history.append({"theta": theta_dict(theta), "fitness": fitness, "mean_return": summary["mean_return"],
                            "mean_distance": summary["mean_distance"], "falls": summary["falls"]})
            if on_candidate is not None:
                on_candidate(i, theta, fitness)
        finalists = sorted(history, key=lambda h: h["fitness"])[: config.finalists]
        sweeps = [episodes_at(env.settle_range, np.array(list(h["theta"].values()))) for h in finalists]
    finally:
        env.close()
    # no fall from any reset first, then the return
    chosen = max(range(len(finalists)), key=lambda i: (sweeps[i]["falls"] == 0, sweeps[i]["mean_return"]))
    rollout = run_rollout(RolloutConfig(gait=config.gait, theta=tuple(finalists[chosen]["theta"].values()),
                                        episodes=config.verify_episodes, seed=config.seed,
                                        env_kwargs=config.env_kwargs))
    figures = ("episodes", "mean_return", "std_return", "mean_distance", "std_distance", "mean_steps", "min_steps",
               "falls", "reward_terms")
    return {
        "gait": config.gait,
        "theta": finalists[chosen]["theta"],
        "fitness": finalists[chosen]["fitness"],
        "best_fitness": finalists[0]["fitness"],
        "finalist_rank": chosen,
        "finalists_without_fall": sum(sweep["falls"] == 0 for sweep in sweeps),
        "candidates": len(history),
        "candidates_without_fall": sum(h["falls"] == 0 for h in history),
        "search_settle_ticks": settles,
        "history": history,
        "settle_sweep": {k: sweeps[chosen][k] for k in figures},
        "rollout": {"seed": config.seed, **{k: rollout[k] for k in figures}},
        "config": asdict(config),
    }
