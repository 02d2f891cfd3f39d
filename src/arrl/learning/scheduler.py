"""Algorithm 1's outer loop, in episode time: every H training episodes run with the current
theta' the optimiser is told their fitness (:func:`step_fitness`: -mean return by default) and
asked for the next theta'.

The scheduler lives in the trainer's process and only keeps the books; whoever runs the
episodes applies :attr:`ThetaScheduler.theta` to its envs (from their next reset). With several
training envs an episode that began before a new theta' was applied ran with the old one: it
is still training data, but it is not counted toward the new theta's fitness, so every tell
scores exactly the theta' its episodes ran with.
"""

from __future__ import annotations

import numpy as np

from arrl.learning.optimisers import ThetaOptimiser

FITNESSES = ("return", "distance")  # what an optimiser step scores of its episodes


def step_fitness(scores, fell, fall_penalty: float = 0.0) -> float:
    """Fitness of one optimiser step, minimised (nevergrad): -mean(scores) plus ``fall_penalty`` times
    the fraction of its episodes that fell (ended before truncation)."""
    return -float(np.mean(scores)) + fall_penalty * sum(fell) / len(fell)


class ThetaScheduler:
    """Tunes theta' from training returns.

    Args:
        optimiser: the ask/tell optimiser, or None to keep theta' fixed (pure RL).
        theta: the initial theta'.
        episodes_per_update: H, episodes scored per optimiser step.
        warmup_episodes: episodes run with the initial theta' before the optimiser's first ask.
        fitness: the score of an episode, its "return" or its "distance" (m).
        fall_penalty: see :func:`step_fitness`.
    """

    # training episodes score the theta' they ran with (Algorithm 1); False: the trainer scores each
    # theta' on episodes of its own (:meth:`tell`) and training episodes are only counted (a class
    # attribute: schedulers pickled before it existed read True)
    tells_from_training: bool = True
    _untold = 0  # training episodes since the last tell, when not tells_from_training

    def __init__(self, optimiser: ThetaOptimiser | None, theta, episodes_per_update: int = 10,
                 warmup_episodes: int = 0, fitness: str = "return", fall_penalty: float = 0.0):
        if episodes_per_update < 1:
            raise ValueError(f"episodes_per_update must be >= 1, got {episodes_per_update}")
        if warmup_episodes < 0:
            raise ValueError(f"warmup_episodes must be >= 0, got {warmup_episodes}")
        if fitness not in FITNESSES:
            raise ValueError(f"fitness must be one of {', '.join(FITNESSES)}, got {fitness!r}")
        self.optimiser = optimiser
        self.episodes_per_update = episodes_per_update
        self.warmup_episodes = warmup_episodes
        self.fitness = fitness
        self.fall_penalty = fall_penalty
        self.theta = np.asarray(theta, float).copy()
        self.episodes = 0
        self.optimiser_steps = 0
        self._window: list[tuple[float, float, bool]] = []  # (return, distance, fell) of this step's episodes
        self._started = False
        if optimiser is not None and warmup_episodes == 0:
            self._start_optimiser()

    def _start_optimiser(self) -> None:
        self._started = True
        self._window = []
        self._untold = 0
        self.theta = self.optimiser.ask()

    def pause(self, episodes: int, theta) -> None:
        """Hold ``theta`` for the next ``episodes`` episodes, then resume asking and telling.

        The optimiser's pending candidate stays pending, so each tell still scores the theta'
        that was run.
        """
        self.theta = np.asarray(theta, float).copy()
        if self.optimiser is None or episodes <= 0:
            return
        self._started = False
        self._window = []
        self.warmup_episodes = self.episodes + episodes

    @property
    def episodes_in_step(self) -> int:
        """Episodes already booked for the current theta' (the next one is its episode number this)."""
        return len(self._window)

    def episode_finished(self, episode_return: float, theta_ran, distance: float = float("nan"),
                         fell: bool = False) -> dict | None:
        """Book one finished episode that ran with ``theta_ran``; returns the tell it completed, if any."""
        self.episodes += 1
        if self.optimiser is None:
            return None
        if not self._started:
            if self.episodes >= self.warmup_episodes:
                self._start_optimiser()
            return None
        if not self.tells_from_training:
            self._untold += 1
            return None
        if self.optimiser.exhausted or not np.array_equal(np.asarray(theta_ran, float), self.theta):
            return None
        self._window.append((float(episode_return), float(distance), bool(fell)))
        if len(self._window) < self.episodes_per_update:
            return None
        returns, distances, falls = (list(column) for column in zip(*self._window))
        self._window = []
        return self.tell(returns, distances, falls)

    @property
    def asking(self) -> bool:
        """The optimiser is past its hold and has budget left: the current theta' awaits a tell."""
        return self.optimiser is not None and self._started and not self.optimiser.exhausted

    @property
    def tell_due(self) -> bool:
        """Not telling from training episodes: H training episodes have finished since the last tell
        (Algorithm 1's cadence), so the trainer should score the current theta' and :meth:`tell`."""
        return not self.tells_from_training and self.asking and self._untold >= self.episodes_per_update

    def tell(self, returns, distances, falls) -> dict:
        """Score the current theta' on these episodes of it, tell the optimiser, ask the next theta'."""
        if not self.asking:
            raise RuntimeError("tell: the optimiser is holding theta' or has spent its budget")
        fitness = step_fitness(returns if self.fitness == "return" else distances, falls, self.fall_penalty)
        told = {"index": self.optimiser_steps, "episode": self.episodes, "fitness": fitness, "returns": list(returns),
                "distances": list(distances), "fell": list(falls), "theta": self.theta.tolist()}
        self.optimiser.tell(fitness)
        self.optimiser_steps += 1
        self._untold = 0
        self.theta = self.optimiser.ask()
        return told
