"""Live progress of a training run (rich): steps, episodes, steps/s, returns, current theta'."""

from __future__ import annotations

import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from stable_baselines3.common.callbacks import BaseCallback

_SHORT = {"A_over_omega": "A/w", "omega": "w", "Kpp": "Kpp", "Kdp": "Kdp", "Kpy": "Kpy", "Kdy": "Kdy", "dx": "dx"}


class TrainProgress:
    """A progress bar with the run's live figures; silent when disabled (tests, no terminal)."""

    def __init__(self, total: int, family: str, names: list[str], enabled: bool = True):
        self.enabled = enabled
        self.names = names
        self.episodes = 0
        self.last_return = float("nan")
        self.best_eval = float("nan")
        self.theta = None
        self._start_time = time.perf_counter()
        self._start_step = None
        self._progress = Progress(
            TextColumn(f"[bold]{family}[/bold]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            disable=not enabled,
            refresh_per_second=2,
        )
        self._task = self._progress.add_task("train", total=total, info="")

    def __enter__(self):
        self._progress.__enter__()
        return self

    def __exit__(self, *exc):
        self._progress.__exit__(*exc)

    def episode(self, episode_return: float, theta) -> None:
        self.episodes += 1
        self.last_return = episode_return
        self.theta = theta

    def evaluation(self, mean_return: float, best: float) -> None:
        self.best_eval = best

    def advance(self, step: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._start_step is None:
            self._start_step, self._start_time = step, now
        rate = (step - self._start_step) / max(now - self._start_time, 1e-9)
        theta = ""
        if self.theta is not None:
            theta = " ".join(f"{_SHORT.get(n, n)}={v:.3g}" for n, v in zip(self.names, self.theta))
        info = (f"ep {self.episodes}  {rate:,.0f} st/s  ret {self.last_return:.1f}  "
                f"best eval {self.best_eval:.1f}  {theta}")
        self._progress.update(self._task, completed=step, info=info)


class StepCallback(BaseCallback):
    """Feeds every SB3 env step's info to the trainer (episode ends, optimiser steps, progress)."""

    def __init__(self, trainer, refresh_every: int = 250):
        super().__init__()
        self.trainer = trainer
        self.refresh_every = refresh_every

    def _on_step(self) -> bool:
        trainer = self.trainer
        for info in self.locals["infos"]:
            trainer.on_env_step(info, "rl")
        if trainer.counters.env_steps % self.refresh_every == 0:
            trainer.progress.advance(trainer.counters.env_steps)
        return True
