"""Live progress of a training run: steps, episodes, steps/s, returns, current theta'.

A rich progress bar on a terminal; plain lines on stderr every ``PLAIN_LINE_EVERY_S`` seconds
otherwise (CI logs, ``nohup``, a pipe), so a long run shows it is alive either way.
"""

from __future__ import annotations

import sys
import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

_SHORT = {"A_over_omega": "A/w", "omega": "w", "Kpp": "Kpp", "Kdp": "Kdp", "Kpy": "Kpy", "Kdy": "Kdy", "dx": "dx"}


PLAIN_LINE_EVERY_S = 30.0  # s between plain progress lines (no terminal)


class TrainProgress:
    """A progress bar with the run's live figures; silent when disabled (tests, no terminal)."""

    def __init__(self, total: int, family: str, names: list[str], enabled: bool = True):
        self.enabled = enabled
        self.total = total
        self.family = family
        self.plain = enabled and not sys.stderr.isatty()
        self.line_every = PLAIN_LINE_EVERY_S  # read per run: tests set it to 0
        self._last_line = time.perf_counter()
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
            disable=not enabled or self.plain,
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
        if self.plain:
            print(f"{self.family} evaluation: return {mean_return:.1f} (best {best:.1f})", file=sys.stderr, flush=True)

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
        if self.plain:
            if now - self._last_line >= self.line_every:
                self._last_line = now
                left = (self.total - step) / rate if rate > 0 else float("nan")
                print(f"{self.family} {step}/{self.total} steps  {info}  eta {left / 60:.1f} min", file=sys.stderr,
                      flush=True)
            return
        self._progress.update(self._task, completed=step, info=info)
