"""A run's metrics: one row per training episode, optimiser step and evaluation, in CSV and TensorBoard.

    RUN/episodes.csv    episode, step, phase, return, length, terminated, distance, theta_*
    RUN/optimiser.csv   index, step, episode, fitness, theta_*
    RUN/evals.csv       evaluation, step, return and distance figures, best so far, steps/s, theta_*
    RUN/tb/             the same numbers as TensorBoard scalars (train/, optimiser/, theta/, eval/, speed/)

``step`` is always the run's env steps so far (warm start included). The rows are the run's
record: a checkpoint holds their counts (:meth:`RunMetrics.rows`), and a resume moves the rows
written after it aside (:meth:`RunMetrics.set_aside`) and purges the TensorBoard events past it.
"""

from __future__ import annotations

from pathlib import Path

from torch.utils.tensorboard import SummaryWriter

from arrl.controllers.base_controller import THETA_NAMES
from arrl.learning.rundir import CsvLog, RunDir

METRIC_LOGS = ("episodes", "evals", "optimiser")  # RUN/<name>.csv
EVAL_FIELDS = ["evaluation", "step", "mean_return", "std_return", "mean_distance", "falls", "best_return",
               "theta_alone_return", "theta_alone_distance", "theta_alone_falls", "steps_per_s"]


def theta_columns(theta) -> dict:
    """theta' as the ``theta_<name>`` columns of a row."""
    return {f"theta_{n}": float(v) for n, v in zip(THETA_NAMES, theta)}


def metric_rows(root: Path) -> int:
    """Metric rows in a run folder's CSV files (headers not counted)."""
    total = 0
    for name in METRIC_LOGS:
        path = Path(root) / f"{name}.csv"
        if path.exists():
            with open(path, "rb") as f:
                total += max(sum(1 for _ in f) - 1, 0)
    return total


class RunMetrics:
    """The CSV logs and the TensorBoard writer of one run folder.

    ``purge_after``: a resumed run's checkpoint step; TensorBoard events past it were written by
    the killed process after its last checkpoint and are dropped (None: a fresh run).
    """

    def __init__(self, run_dir: RunDir, purge_after: int | None = None):
        root, theta = run_dir.root, [f"theta_{n}" for n in THETA_NAMES]
        self.episodes = CsvLog(root / "episodes.csv", ["episode", "step", "phase", "return", "length", "terminated",
                                                       "distance"] + theta)
        self.evals = CsvLog(root / "evals.csv", EVAL_FIELDS + theta)
        self.optimiser = CsvLog(root / "optimiser.csv", ["index", "step", "episode", "fitness"] + theta)
        self.tb = SummaryWriter(log_dir=str(run_dir.tb), purge_step=None if purge_after is None else purge_after + 1)

    @property
    def _logs(self) -> tuple[CsvLog, CsvLog, CsvLog]:
        return self.episodes, self.evals, self.optimiser  # METRIC_LOGS' order

    def episode(self, end: dict, step: int, phase: str) -> None:
        """One finished training episode (an ``episode_end`` record). Its number is its row's: every
        finished training episode gets one row and one booking, so it is the scheduler's count too."""
        self.episodes.append({"episode": self.episodes.rows, "step": step, "phase": phase, "return": end["return"],
                              "length": end["length"], "terminated": int(end["terminated"]),
                              "distance": end["distance"], **theta_columns(end["theta"])})
        self.tb.add_scalar("train/return", end["return"], step)
        self.tb.add_scalar("train/distance", end["distance"], step)

    def tell(self, told: dict, step: int) -> None:
        """One optimiser step (a :meth:`ThetaScheduler.tell` record)."""
        self.optimiser.append({"index": told["index"], "step": step, "episode": told["episode"],
                               "fitness": told["fitness"], **theta_columns(told["theta"])})
        self.tb.add_scalar("optimiser/fitness", told["fitness"], step)
        for name, value in zip(THETA_NAMES, told["theta"]):
            self.tb.add_scalar(f"theta/{name}", value, step)

    def evaluation(self, row: dict, theta) -> None:
        """One evaluation: ``row`` holds :data:`EVAL_FIELDS`."""
        self.evals.append({**row, **theta_columns(theta)})
        step = row["step"]
        self.tb.add_scalar("eval/return", row["mean_return"], step)
        self.tb.add_scalar("eval/best_return", row["best_return"], step)
        self.tb.add_scalar("eval/distance", row["mean_distance"], step)
        self.tb.add_scalar("eval/theta_alone_return", row["theta_alone_return"], step)
        self.tb.add_scalar("speed/steps_per_s", row["steps_per_s"], step)

    def rows(self) -> dict:
        """Every row made durable; the row count of each log, for a checkpoint."""
        for log in self._logs:
            log.sync()
        return {name: log.rows for name, log in zip(METRIC_LOGS, self._logs)}

    def set_aside(self, rows: dict, folder: Path, stamp: str) -> int:
        """Move the rows past a checkpoint's counts into ``folder``; how many were moved."""
        return sum(log.set_aside(rows[name], folder, stamp) for name, log in zip(METRIC_LOGS, self._logs))

    def flush(self) -> None:
        self.tb.flush()

    def close(self) -> None:
        for log in self._logs:
            log.close()
        self.tb.close()
