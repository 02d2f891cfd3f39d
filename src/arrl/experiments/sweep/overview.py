"""The live overview of a sweep: trials done, running and failed, and an ETA.

A rich table redrawn in place on a terminal; plain lines (one per event, and a heartbeat every
``line_every`` seconds) when stdout is a pipe or a file, so CI logs and ``nohup`` show progress.
"""

from __future__ import annotations

import sys
import time


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


class Overview:
    """Counts of the sweep's trials; ETA = mean wall time of the trials finished so far x the
    trials left / the slots (unknown until the first finishes)."""

    def __init__(self, total: int, done: int, slots: int, backend: str, live: bool | None = None,
                 line_every: float = 60.0, stream=None):
        self.stream = stream or sys.stdout
        self.live = self.stream.isatty() if live is None else live
        self.total, self.done, self.failed, self.slots, self.backend = total, done, 0, slots, backend
        self.skipped = done
        self.running: dict[str, float] = {}  # name -> start time
        self.walls: list[float] = []
        self.line_every = line_every
        self._start = self._last_line = time.perf_counter()
        self._live = None

    # --- events ---------------------------------------------------------------------------
    def started(self, name: str) -> None:
        self.running[name] = time.perf_counter()
        self._event(f"started {name}")

    def finished(self, name: str, status: str, wall_s: float) -> None:
        self.running.pop(name, None)
        if status == "done":
            self.done += 1
            self.walls.append(wall_s)
        elif status == "failed":
            self.failed += 1
        self._event(f"{status} {name} ({_duration(wall_s)})")

    # --- figures --------------------------------------------------------------------------
    def eta(self) -> float | None:
        if not self.walls:
            return None
        left = self.total - self.done - self.failed
        mean = sum(self.walls) / len(self.walls)
        elapsed_running = sum(time.perf_counter() - t for t in self.running.values())
        return max(left * mean - elapsed_running, 0.0) / max(min(self.slots, max(left, 1)), 1)

    def line(self) -> str:
        return (f"[sweep {self.backend}] done {self.done}/{self.total} ({self.skipped} already) "
                f"running {len(self.running)} failed {self.failed} "
                f"elapsed {_duration(time.perf_counter() - self._start)} eta {_duration(self.eta())}")

    def _table(self):
        from rich.table import Table

        table = Table(title=self.line(), show_header=True, box=None)
        table.add_column("running")
        table.add_column("for", justify="right")
        for name, start in sorted(self.running.items(), key=lambda item: item[1]):
            table.add_row(name, _duration(time.perf_counter() - start))
        return table

    # --- output ---------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        if self._live is not None:
            self._live.update(self._table())
        else:
            print(f"{self.line()} | {text}", file=self.stream, flush=True)
            self._last_line = time.perf_counter()

    def refresh(self) -> None:
        if self._live is not None:
            self._live.update(self._table())
        elif time.perf_counter() - self._last_line >= self.line_every:
            print(self.line(), file=self.stream, flush=True)
            self._last_line = time.perf_counter()

    def __enter__(self):
        if self.live:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(self._table(), console=Console(file=self.stream), refresh_per_second=2)
            self._live.__enter__()
        return self

    def __exit__(self, *exc):
        if self._live is not None:
            self._live.update(self._table())
            self._live.__exit__(*exc)
            self._live = None
        print(self.line(), file=self.stream, flush=True)
