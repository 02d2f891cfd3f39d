"""What a sweep runs: methods x seeds, each trial one ``arrl train`` run with its own folder.

The paper's grid (section IV, Figs. 5-7) is 38 methods, 3 trials each:

- pure RL: SAC and TD3 (``optimiser "none"``: the base controller off, so no gait);
- pure black-box: TBPSA, CMAES and BO on each of the four gaits (``agent "none"``);
- ARRL: SAC or TD3, times TBPSA, CMAES or BO, times the four gaits.

A user's sweep is a TOML file of the same pieces (see :func:`load_spec` and docs/experiments.md).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from arrl.learning.rl_config import RL_KEYS
from arrl.learning.config import TrainConfig, applicable, family_of
from arrl.learning.presets import PRESETS, check_config_values, resolve_config
from arrl.robots import same_robot

PAPER_GAITS = ("sine", "rose", "triangle", "line")  # the column order of the paper's Tables I and II
PAPER_OPTIMISERS = ("tbpsa", "bo", "cmaes")  # the row order of the paper's tables
PAPER_AGENTS = ("sac", "td3")
PAPER_TRIALS = 3  # "all the results are averaged over three trials" (section IV-B)
# what a sweep sets for every trial unless its overrides say otherwise: a sweep is for numbers,
# and `arrl demo --policy RUN` renders any of its runs afterwards
SWEEP_DEFAULTS = {"video_seconds": 0.0}


@dataclass(frozen=True)
class Method:
    """One curve of the paper: an agent, an optimiser and (unless pure RL) a gait."""

    agent: str  # "sac", "td3", "ppo", "none" (pure black-box) or "module:Class"
    optimiser: str  # "tbpsa", "cmaes", "bo" or "none" (pure RL)
    gait: str | None  # hind-leg gait of the base controller; None for pure RL (base controller off)

    @property
    def family(self) -> str:
        """"rl", "bb" or "arrl": the trainer's :attr:`TrainConfig.family`."""
        return family_of(self.agent, self.optimiser)

    @property
    def label(self) -> str:
        """The paper's name: "SAC+TBPSA", "Vanilla CMAES", "Vanilla TD3"."""
        agent, optimiser = self.agent.split(":")[-1].upper(), self.optimiser.upper()
        if self.family == "rl":
            return f"Vanilla {agent}"
        if self.family == "bb":
            return f"Vanilla {optimiser}"
        return f"{agent}+{optimiser}"

    @property
    def key(self) -> str:
        """File-name-safe identity: ``td3-cmaes-rose``, ``sac-none``."""
        parts = [self.agent.replace(":", "_").replace(".", "_"), self.optimiser]
        return "-".join(parts + ([self.gait] if self.gait else []))


@dataclass(frozen=True)
class Trial:
    """One run of one method with one seed."""

    method: Method
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method.key}-s{self.seed}"


@dataclass(frozen=True)
class GridBlock:
    """Every combination of its agents, optimisers and gaits (gaits are ignored for pure RL)."""

    agents: tuple[str, ...]
    optimisers: tuple[str, ...]
    gaits: tuple[str, ...] = PAPER_GAITS

    def methods(self) -> list[Method]:
        out = []
        for agent, optimiser in itertools.product(self.agents, self.optimisers):
            if agent == "none" and optimiser == "none":
                raise ValueError("a grid block pairs agent 'none' with optimiser 'none', which trains nothing")
            gaits = (None,) if optimiser == "none" else self.gaits
            out.extend(Method(agent, optimiser, gait) for gait in gaits)
        return out


PAPER_GRID = (
    GridBlock(agents=PAPER_AGENTS, optimisers=("none",)),  # Fig. 5
    GridBlock(agents=("none",), optimisers=PAPER_OPTIMISERS),  # Fig. 6
    GridBlock(agents=PAPER_AGENTS, optimisers=PAPER_OPTIMISERS),  # Fig. 7
)


@dataclass
class SweepSpec:
    """A sweep: which methods, which seeds, and the settings every trial shares."""

    preset: str = "paper"  # base settings of every trial (`arrl train --preset`)
    steps: int | None = None  # t_max of every trial; None: the preset's (3e6 for the paper)
    seeds: tuple[int, ...] = tuple(range(PAPER_TRIALS))  # one trial per method and seed
    grid: tuple[GridBlock, ...] = PAPER_GRID
    overrides: dict = field(default_factory=dict)  # TrainConfig fields (tables "rl", "env_kwargs") for every trial
    cpus_per_trial: int | None = None  # cores one trial uses (Ray's CPU request); None: its env workers (at least 1)

    def __post_init__(self):
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose from {', '.join(PRESETS)}")
        if self.steps is not None and self.steps <= 0:
            raise ValueError(f"steps must be > 0, got {self.steps}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct and at least one, got {list(self.seeds)}")
        if self.cpus_per_trial is not None and self.cpus_per_trial < 1:
            raise ValueError(f"cpus_per_trial must be >= 1, got {self.cpus_per_trial}")
        _check_overrides(self.overrides)
        if not self.methods():
            raise ValueError("the sweep's grid has no methods")
        for method in self.methods():  # every trial's config is valid before anything runs
            self.train_config(Trial(method, self.seeds[0]))

    def methods(self) -> list[Method]:
        """The grid's methods in order, each once."""
        return list(dict.fromkeys(m for block in self.grid for m in block.methods()))

    def trials(self) -> list[Trial]:
        """Seed-major, so that an interrupted sweep has whole seeds of every method first."""
        return [Trial(method, seed) for seed in self.seeds for method in self.methods()]

    def trial_overrides(self, trial: Trial) -> dict:
        """The JSON config file a trial's ``arrl train --config`` reads: the overrides that apply to its family."""
        return applicable({**SWEEP_DEFAULTS, **self.overrides}, trial.method.agent, trial.method.optimiser)

    def train_args(self, trial: Trial) -> list[str]:
        """``arrl train`` arguments of a trial, besides ``--config``, ``--out`` and ``--resume``."""
        m = trial.method
        args = ["--preset", self.preset, "--agent", m.agent, "--optimiser", m.optimiser, "--seed", str(trial.seed)]
        if m.gait is not None:
            args += ["--gait", m.gait]
        if self.steps is not None:
            args += ["--steps", str(self.steps)]
        return args

    def train_config(self, trial: Trial) -> TrainConfig:
        """The config ``arrl train`` resolves for the trial (preset, then overrides, then its flags)."""
        m = trial.method
        return resolve_config(self.preset, None, **{**self.trial_overrides(trial), "agent": m.agent,
                                                   "optimiser": m.optimiser, "gait": m.gait, "seed": trial.seed,
                                                   "steps": self.steps})

    def cpus(self, trial: Trial) -> int:
        config = self.train_config(trial)
        return self.cpus_per_trial or max(1, config.env_workers)

    def to_dict(self) -> dict:
        return {"preset": self.preset, "steps": self.steps, "seeds": list(self.seeds),
                "grid": [dataclasses.asdict(b) for b in self.grid], "overrides": self.overrides,
                "cpus_per_trial": self.cpus_per_trial}


_FIELDS = {f.name for f in dataclasses.fields(TrainConfig)}
_OWN = ("agent", "optimiser", "gait", "seed", "steps")  # set per trial by the grid, not by overrides


def _check_overrides(overrides: dict) -> None:
    unknown = sorted(set(overrides) - _FIELDS)
    if unknown:
        raise ValueError(f"unknown TrainConfig fields in overrides: {', '.join(unknown)}")
    own = sorted(set(overrides) & set(_OWN))
    if own:
        raise ValueError(f"overrides must not set {', '.join(own)}: the grid sets them per trial "
                         "(steps: the sweep's `steps` or --steps)")
    if not isinstance(overrides.get("rl", {}), dict):
        raise ValueError("overrides.rl must be a table of RLConfig fields")
    unknown = sorted(set(overrides.get("rl", {})) - RL_KEYS)
    if unknown:
        raise ValueError(f"unknown RLConfig fields in overrides.rl: {', '.join(unknown)}")
    check_config_values(overrides, "overrides.")  # types, before any trial's config is resolved
    json.dumps(overrides)  # what the trials' --config file holds


_SWEEP_KEYS = {"preset", "steps", "seeds", "grid", "overrides", "cpus_per_trial"}
_BLOCK_KEYS = {"agents", "optimisers", "gaits"}


def _strings(value, what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{what} must be a non-empty list of names, got {value!r}")
    return tuple(value)


def _seeds(value) -> tuple[int, ...]:
    """K (seeds 0..K-1) or an explicit list of seeds."""
    if isinstance(value, bool) or not isinstance(value, (int, list)):
        raise ValueError(f"seeds must be a count or a list of integers, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise ValueError(f"seeds must be >= 1, got {value}")
        return tuple(range(value))
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in value):
        raise ValueError(f"seeds must be integers, got {value!r}")
    return tuple(value)


def _block(table, where: str) -> GridBlock:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table of agents, optimisers and gaits")
    unknown = sorted(set(table) - _BLOCK_KEYS)
    if unknown:
        raise ValueError(f"unknown keys in {where}: {', '.join(unknown)} (allowed: {', '.join(sorted(_BLOCK_KEYS))})")
    missing = sorted({"agents", "optimisers"} - set(table))
    if missing:
        raise ValueError(f"{where} needs {' and '.join(missing)}")
    return GridBlock(agents=_strings(table["agents"], f"{where}.agents"),
                     optimisers=_strings(table["optimisers"], f"{where}.optimisers"),
                     gaits=_strings(table.get("gaits", list(PAPER_GAITS)), f"{where}.gaits"))


def load_spec(source: str, preset: str | None = None, steps: int | None = None,
              seeds: int | None = None, cpus_per_trial: int | None = None, robot: str | None = None) -> SweepSpec:
    """``"paper"`` (the paper's grid) or a TOML file; the keyword arguments (the command line's
    flags) replace the file's values when given (``robot``: every trial's, the overrides' ``robot``,
    which it must not contradict)."""
    spec = _load_spec(source, preset, steps, seeds, cpus_per_trial)
    if robot is None:
        return spec

    if "robot" in spec.overrides and not same_robot(spec.overrides["robot"], robot):
        raise ValueError(f"{source}: overrides.robot {spec.overrides['robot']!r} contradicts robot {robot!r}")
    return dataclasses.replace(spec, overrides={**spec.overrides, "robot": robot})


def _load_spec(source: str, preset, steps, seeds, cpus_per_trial) -> SweepSpec:
    if source == "paper":
        table: dict = {}
    else:
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"sweep file {source!r} not found (give 'paper' or a .toml file)")
        try:
            table = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as error:
            raise ValueError(f"cannot read sweep file {source}: {error}") from None
        unknown = sorted(set(table) - _SWEEP_KEYS)
        if unknown:
            raise ValueError(f"unknown keys in {source}: {', '.join(unknown)} (allowed: {', '.join(sorted(_SWEEP_KEYS))})")
        if "grid" not in table:  # silence would mean the paper's 114 trials
            raise ValueError(f"{source}: no grid; write grid = \"paper\" for the paper's "
                             "38 methods, or [[grid]] tables (docs/experiments.md)")
        try:
            return _spec(table, preset, steps, seeds, cpus_per_trial)
        except ValueError as error:
            raise ValueError(f"{source}: {error}") from None
    return _spec(table, preset, steps, seeds, cpus_per_trial)


def _spec(table: dict, preset, steps, seeds, cpus_per_trial) -> SweepSpec:
    grid = table.get("grid", "paper")
    if grid == "paper":
        blocks = PAPER_GRID
    elif isinstance(grid, list) and grid:
        blocks = tuple(_block(b, f"grid[{i}]") for i, b in enumerate(grid))
    else:
        raise ValueError(f"grid must be \"paper\" or a list of [[grid]] tables, got {grid!r}")
    overrides = table.get("overrides", {})
    if not isinstance(overrides, dict):
        raise ValueError("overrides must be a table of TrainConfig fields")
    file_steps = table.get("steps")
    if file_steps is not None and (isinstance(file_steps, bool) or not isinstance(file_steps, int)):
        raise ValueError(f"steps must be an integer, got {file_steps!r}")
    return SweepSpec(
        preset=preset or table.get("preset", "paper"),
        steps=steps if steps is not None else file_steps,
        seeds=_seeds(seeds if seeds is not None else table.get("seeds", PAPER_TRIALS)),
        grid=blocks,
        overrides=overrides,
        cpus_per_trial=cpus_per_trial if cpus_per_trial is not None else table.get("cpus_per_trial"),
    )
