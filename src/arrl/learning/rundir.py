"""A run's folder: resolved config, metrics (CSV + TensorBoard), atomic checkpoints.

Layout::

    RUN/config.json            the resolved TrainConfig
    RUN/episodes.csv           one row per training episode
    RUN/evals.csv              one row per evaluation (return, best so far, steps/s)
    RUN/optimiser.csv          one row per optimiser step (theta', fitness)
    RUN/tb/                    TensorBoard events of the same numbers
    RUN/best/                  best policy (agent.zip) and its theta' (theta.json)
    RUN/checkpoints/ckpt-N/    everything needed to continue; RUN/checkpoints/latest names the newest
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write-then-rename, so a crash leaves the old file or the new one, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


class CsvLog:
    """Append-only CSV with a fixed header; flushed per row so a killed run keeps its rows."""

    def __init__(self, path: Path, fields: list[str]):
        self.path = Path(path)
        self.fields = list(fields)
        if not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.fields)
        self.rows = self._count_rows()
        self._file = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")

    def _count_rows(self) -> int:
        with open(self.path, newline="") as f:
            return max(sum(1 for _ in csv.reader(f)) - 1, 0)

    def append(self, row: dict) -> None:
        self._writer.writerow(row)
        self._file.flush()
        self.rows += 1

    def truncate(self, rows: int) -> None:
        """Keep the header and the first ``rows`` rows (rows a checkpoint had seen)."""
        self._file.close()
        with open(self.path, newline="") as f:
            kept = list(csv.reader(f))[: rows + 1]
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(kept)
        os.replace(tmp, self.path)
        self.rows = len(kept) - 1
        self._file = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")

    def sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


class RunDir:
    """Paths and checkpoint bookkeeping of one run folder."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.checkpoints = self.root / "checkpoints"
        self.best = self.root / "best"
        self.tb = self.root / "tb"

    def create(self) -> None:
        for folder in (self.root, self.checkpoints, self.best, self.tb):
            folder.mkdir(parents=True, exist_ok=True)

    @property
    def config_path(self) -> Path:
        return self.root / "config.json"

    def latest_checkpoint(self) -> Path | None:
        pointer = self.checkpoints / "latest"
        if not pointer.exists():
            return None
        folder = self.checkpoints / pointer.read_text().strip()
        return folder if folder.is_dir() else None

    def new_checkpoint_folder(self, step: int) -> Path:
        """A temporary folder to fill; :meth:`commit_checkpoint` makes it the latest."""
        tmp = self.checkpoints / f".tmp-ckpt-{step:012d}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        return tmp

    def commit_checkpoint(self, tmp: Path, step: int, keep: int = 2) -> Path:
        final = self.checkpoints / f"ckpt-{step:012d}"
        if final.exists():
            shutil.rmtree(final)
        for f in tmp.iterdir():  # make the contents durable before they become visible
            with open(f, "rb") as handle:
                os.fsync(handle.fileno())
        os.replace(tmp, final)
        atomic_write_bytes(self.checkpoints / "latest", final.name.encode())
        older = sorted(p for p in self.checkpoints.glob("ckpt-*") if p != final)
        for old in older[: max(len(older) - (keep - 1), 0)]:
            shutil.rmtree(old, ignore_errors=True)
        return final
