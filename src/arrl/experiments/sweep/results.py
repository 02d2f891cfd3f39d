"""A sweep folder read back: one :class:`TrialResult` per trial, and the paper's numbers.

Both ``arrl report`` and ``arrl sim2real`` read trials through :func:`load_trials`, so they name
methods, gaits and trials alike.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from arrl.experiments.sweep.grid import PAPER_GAITS, PAPER_OPTIMISERS
from arrl.experiments.sweep.runner import read_manifest

NO_GAIT = "none"  # the gait column of pure RL (base controller off), as in the paper's tables


@dataclass
class TrialResult:
    """One trial of a sweep, with its evaluation curve."""

    name: str
    method: str  # the paper's label: "TD3+CMAES", "Vanilla BO", "Vanilla SAC"
    family: str  # "rl", "bb" or "arrl"
    agent: str
    optimiser: str
    gait: str  # NO_GAIT for pure RL
    seed: int
    status: str  # from the manifest: done, failed, interrupted, pending, running
    run: Path
    wall_s: float  # wall time of all its attempts (manifest)
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0))  # env steps of each evaluation
    best_return: np.ndarray = field(default_factory=lambda: np.zeros(0))  # best evaluation return so far
    mean_return: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mean_distance: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m
    summary: dict = field(default_factory=dict)  # the run's summary.json ({} before it finished)

    @property
    def has_curve(self) -> bool:
        return len(self.steps) > 0

    @property
    def best(self) -> float:
        """Best evaluation return of the run (nan without an evaluation)."""
        return float(self.best_return[-1]) if self.has_curve else float("nan")

    @property
    def distance_at_best(self) -> float:
        """Mean distance (m) of the evaluation that gave the best return."""
        if not self.has_curve:
            return float("nan")
        return float(self.mean_distance[int(np.argmax(self.mean_return))])


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{path} is not a readable CSV log ({type(error).__name__}: {error})") from None


def load_trials(sweep: str | Path) -> list[TrialResult]:
    """Every trial of the sweep's manifest, in the paper's order (:func:`paper_order`)."""
    root = Path(sweep)
    manifest = read_manifest(root)
    out = []
    for name, entry in manifest["trials"].items():
        try:
            run = root / entry["run"]
        except (KeyError, TypeError) as error:
            raise ValueError(f"{root / 'sweep.json'}: trial {name!r} has no run folder ({error})") from None
        evals_path, summary_path = run / "evals.csv", run / "summary.json"
        evals = _read_csv(evals_path)

        def column(key):
            return np.array([float(r[key]) for r in evals])

        try:
            curves = {"steps": column("step"), "best_return": column("best_return"),
                      "mean_return": column("mean_return"), "mean_distance": column("mean_distance")}
        except (KeyError, TypeError, ValueError) as error:  # a damaged log: one line naming it
            raise ValueError(f"{evals_path} is not an evaluation log ({type(error).__name__}: {error})") from None
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.is_file() else {}
            out.append(TrialResult(
                name=name, method=entry["method"], family=entry["family"], agent=entry["agent"],
                optimiser=entry["optimiser"], gait=entry["gait"] or NO_GAIT, seed=int(entry["seed"]),
                status=entry["status"], run=run, wall_s=float(entry.get("wall_s", 0.0)), summary=summary, **curves))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ValueError(f"{summary_path} is not a run summary ({error})") from None
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{root / 'sweep.json'}: trial {name!r} is not a trial entry "
                             f"({type(error).__name__}: {error})") from None
    return sorted(out, key=paper_order)


_FAMILY_ORDER = ("rl", "bb", "arrl")  # Figs. 5, 6, 7
_AGENT_ORDER = ("sac", "td3")  # the paper's rows: SAC first


def _rank(value: str, order) -> tuple:
    return (order.index(value), "") if value in order else (len(order), value)


def paper_order(trial: "TrialResult") -> tuple:
    """Figs. 5-7 and Tables I and II's order: family, agent, optimiser, gait, seed."""
    return (_rank(trial.family, _FAMILY_ORDER), _rank(trial.agent, _AGENT_ORDER),
            _rank(trial.optimiser, PAPER_OPTIMISERS), _rank(trial.gait, PAPER_GAITS), trial.seed)


def gait_order(gaits) -> list[str]:
    """The paper's column order (Sine, Rose, Triangle, Line), then any other gait."""
    gaits = set(gaits)
    return [g for g in PAPER_GAITS if g in gaits] + sorted(gaits - set(PAPER_GAITS) - {NO_GAIT}) + \
        ([NO_GAIT] if NO_GAIT in gaits else [])


def group(trials: list[TrialResult]) -> dict[tuple[str, str], list[TrialResult]]:
    """(method, gait) -> its trials, in the order first seen."""
    groups: dict[tuple[str, str], list[TrialResult]] = {}
    for trial in trials:
        groups.setdefault((trial.method, trial.gait), []).append(trial)
    return groups


def _data(name: str) -> list[dict]:
    text = resources.files("arrl.experiments.sweep").joinpath("data", name).read_text()
    return list(csv.DictReader(text.splitlines()))


def paper_sim_best() -> dict[tuple[str, str], float]:
    """(method, gait) -> the paper's best return in simulation, where the text gives one."""
    return {(r["method"], r["gait"]): float(r["best_return_sim"]) for r in _data("sim_headlines.csv")}


def paper_real_robot() -> dict[tuple[str, str, str], tuple[float, float]]:
    """(deployment, method, gait) -> (return, distance in m) of the paper's Tables I and II."""
    return {(r["deployment"], r["method"], r["gait"]): (float(r["return"]), float(r["distance_m"]))
            for r in _data("real_robot_tables.csv")}


def write_csv(path: Path, fields, rows: list[dict]) -> str:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows(rows)
    return str(path)


def mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value) of the finite values."""
    values = np.asarray([v for v in values if np.isfinite(v)], float)
    if not len(values):
        return float("nan"), float("nan")
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0
