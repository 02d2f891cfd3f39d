"""``arrl transition-search``: a black-box search over a robot's transition schedule.

The candidates are TransitionConfig's with some numeric fields replaced (``fields``: name, low,
high); the engine is the project's ask/tell optimiser (:class:`~arrl.learning.optimisers.ThetaOptimiser`,
nevergrad) in the unit cube of those bounds, starting from the robot's own schedule. Each candidate
runs every direction asked on the scoring robots: the nominal one (seed 0) and ``draws`` robots
of ``profile`` (seeds 0..K-1, each robot and its start drawn from that seed), each run from the
settled stance or, with ``start`` "motion", straight from trotting (up) or walking (down)
(:func:`run_once`). Fitness, minimised,
in this order of weight: the runs that failed (each counting the fraction of its phases it did not
reach, so the search sees progress), then the mean duration and the smallest CoM margin
(:meth:`TransitionSearchConfig.fitness`). A candidate whose plan leaves the joint ranges, or that
the config or the plan's geometry refuses, scores as if every run failed at once.

The file it writes (``--out``) records the command that made it, the chosen fields and their
figures; a robot's folder ships one as ``transition.json``, which its ``robot.py`` reads
(:func:`~arrl.modes.transition.searched_transition`).
"""

from __future__ import annotations

import json
import math
import pickle
import shlex
import sys
from dataclasses import asdict, dataclass, fields as dataclass_fields, replace
from pathlib import Path

import numpy as np

from arrl.experiments.transition_trials import (
    DIRECTIONS,
    MAX_DURATION,
    check_run_options,
    motion_walker,
    run_once,
    summary,
)
from arrl.learning.optimisers import OPTIMISERS, ThetaOptimiser
from arrl.learning.rundir import atomic_write_bytes, load_pickle
from arrl.model.builder import ModelOptions
from arrl.modes.transition import TransitionConfig, TransitionPlan
from arrl.robots import DEFAULT_ROBOT, get_robot, robot_params
from arrl.sim.profiles import get_profile
from arrl.sim.sim_robot import SimRobot

FAILED_RUN = 1.0  # fitness of one failed run: any failure outweighs every duration and margin
MARGIN_CLIP = 0.2  # m, |CoM margin| counted at most this (a fall's is -inf)
SEARCHABLE = tuple(f.name for f in dataclass_fields(TransitionConfig) if f.type in ("float", float))


@dataclass(frozen=True)
class FieldBounds:
    """One searched TransitionConfig field and its box, in the field's units."""

    name: str
    low: float
    high: float

    def __post_init__(self):
        if self.name not in SEARCHABLE:
            raise ValueError(f"cannot search {self.name!r}: the searchable fields are TransitionConfig's "
                             f"plain numbers ({', '.join(SEARCHABLE)})")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"bounds of {self.name} must be finite with low < high, got {self.low}:{self.high}")

    @classmethod
    def parse(cls, text: str) -> "FieldBounds":
        """``NAME=LOW:HIGH``."""
        name, _, box = text.partition("=")
        low, _, high = box.partition(":")
        try:
            return cls(name.strip(), float(low), float(high))
        except ValueError as error:
            if "cannot search" in str(error) or "bounds of" in str(error):
                raise
            raise ValueError(f"a searched field is NAME=LOW:HIGH, got {text!r}") from None

    def __str__(self) -> str:
        return f"{self.name}={self.low:g}:{self.high:g}"


@dataclass(frozen=True)
class TransitionSearchConfig:
    """Options of ``arrl transition-search``."""

    robot: str = DEFAULT_ROBOT  # a name of arrl/robots/, or a robot folder's path
    to: str = "both"  # "biped", "quad" or "both": the transitions each candidate runs
    fields: tuple[FieldBounds, ...] = ()  # the searched fields and their bounds
    budget: int = 30  # candidates told to the optimiser
    seed: int = 0  # seeds the optimiser
    optimiser: str = "cmaes"  # cmaes, tbpsa or bo
    sigma: float = 0.2  # initial step, in the unit cube of the bounds
    draws: int = 2  # K: robots of ``profile`` each candidate also runs on (seeds 0..K-1), beside the nominal one
    profile: str = "randomised:0.1"  # reality-gap profile of those robots
    perturbation: float = 0.05  # rad, U(+-) on every joint of each run's start (as ``arrl transition``)
    duration_weight: float = 0.01  # fitness per s of mean duration
    margin_weight: float = 1.0  # fitness per m of the smallest CoM margin (subtracted)
    start: str = "stand"  # STARTS: each run from the settled stance, or from motion (run_once)
    transition: str = "paper"  # the robot's schedule (arrl.robots.TRANSITIONS) the search starts from
    # s; a run that succeeds but lasts longer counts as failing by its excess (1 s over: one failed
    # run), so the search holds every run, not only the mean, within it; None: no limit
    max_seconds: float | None = None

    def __post_init__(self):
        check_run_options(self.robot, self.transition, self.start, self.to)
        if not self.fields:
            raise ValueError("give at least one searched field (NAME=LOW:HIGH)")
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"a field is searched twice: {', '.join(names)}")
        if self.optimiser not in OPTIMISERS:
            raise ValueError(f"unknown optimiser {self.optimiser!r}; choose from {', '.join(OPTIMISERS)}")
        if self.budget < 1 or self.draws < 0:
            raise ValueError(f"need budget >= 1 and draws >= 0, got {self.budget}, {self.draws}")
        if not 0 < self.sigma <= 1:
            raise ValueError(f"sigma must be in (0, 1], got {self.sigma}")
        if self.draws:
            get_profile(self.profile)
        if self.perturbation < 0 or self.duration_weight < 0 or self.margin_weight < 0:
            raise ValueError("perturbation, duration_weight and margin_weight must be >= 0")
        if self.max_seconds is not None and not 0 < self.max_seconds <= MAX_DURATION:
            raise ValueError(f"max_seconds must be in (0, {MAX_DURATION:g}] s, got {self.max_seconds}")
        # the scale of the fitness: a success's score must stay below one failed run's
        if self.duration_weight * MAX_DURATION + self.margin_weight * MARGIN_CLIP >= FAILED_RUN:
            raise ValueError(f"duration_weight * {MAX_DURATION:g} s + margin_weight * {MARGIN_CLIP:g} m must stay "
                             f"below one failed run ({FAILED_RUN:g})")

    @property
    def directions(self) -> tuple[str, ...]:
        return DIRECTIONS[self.to]

    def command(self, out: str | Path) -> str:
        """The ``arrl`` command line that runs this search."""
        words = ["arrl", "transition-search", "--robot", self.robot, "--to", self.to]
        for f in self.fields:
            words += ["--field", str(f)]
        words += ["--budget", str(self.budget), "--seed", str(self.seed), "--optimiser", self.optimiser,
                  "--sigma", f"{self.sigma:g}", "--draws", str(self.draws), "--profile", self.profile,
                  "--start", self.start, "--transition", self.transition,
                  "--duration-weight", f"{self.duration_weight:g}", "--margin-weight", f"{self.margin_weight:g}"]
        if self.max_seconds is not None:
            words += ["--max-seconds", f"{self.max_seconds:g}"]
        words += ["--out", str(out)]
        return shlex.join(words)

    def fitness(self, runs: list[dict]) -> float:
        """Lower is better: failures first (the fraction of phases each failed run missed, and
        each success's seconds over ``max_seconds``), then the mean duration and the smallest CoM
        margin of the runs."""
        missed = sum(FAILED_RUN * (1.0 - r["phases_met"] / r["phases"]) for r in runs if not r["success"])
        if self.max_seconds is not None:
            missed += sum(FAILED_RUN * min(1.0, r["duration"] - self.max_seconds)
                          for r in runs if r["success"] and r["duration"] > self.max_seconds)
        duration = float(np.mean([r["duration"] for r in runs]))
        margin = min(r["min_com_margin"] for r in runs)
        return missed + self.duration_weight * duration - self.margin_weight * max(-MARGIN_CLIP, min(MARGIN_CLIP, margin))


def candidate(base: TransitionConfig, names, values) -> TransitionConfig:
    """``base`` with the searched fields set (ValueError where the config refuses them)."""
    return replace(base, **{n: float(v) for n, v in zip(names, values)})


def plan_excess(config: TransitionConfig, params, dt: float) -> float:
    """rad by which both transitions' plans leave the joint ranges at worst (0: inside); ValueError
    where a plan does not exist (eq. 1 without a solution, a front foot out of reach)."""
    plan = TransitionPlan(config, params, dt)
    rows = np.vstack([p.targets for p in plan.to_biped(plan.quad) + plan.to_quad(plan.stance)])
    if not np.isfinite(rows).all():
        raise ValueError("the plan is not finite")
    ranges = params.joint_ranges
    return float(max(0.0, (ranges[:, 0] - rows).max(), (rows - ranges[:, 1]).max()))


class Scorer:
    """The scoring robots of a search (nominal plus ``draws`` of the profile), built once."""

    def __init__(self, config: TransitionSearchConfig):
        params = robot_params(config.robot)
        self.config = config
        self.nominal = SimRobot(params, ModelOptions(), "nominal")
        self.randomised = SimRobot(params, ModelOptions(), config.profile) if config.draws else None
        # the way down from motion walks first: the robot's shipped theta'
        self.walker, _, _ = motion_walker(config.robot, config.start, config.to)

    def runs(self, transition: TransitionConfig, nominal_seeds=(0,), draw_seeds=None) -> list[dict]:
        c = self.config
        draw_seeds = range(c.draws) if draw_seeds is None else draw_seeds
        out = []
        for to in c.directions:
            for seed in nominal_seeds:
                out.append({"profile": "nominal", **run_once(self.nominal, to, seed, transition, c.perturbation,
                                                             c.start, self.walker)})
            if self.randomised is not None:
                for seed in draw_seeds:
                    out.append({"profile": c.profile,
                                **run_once(self.randomised, to, seed, transition, c.perturbation, c.start, self.walker)})
        return out


def checkpoint_path(out: str | Path) -> Path:
    """Where a search writing ``out`` keeps its state between candidates (removed when it ends)."""
    out = Path(out)
    return out.with_name(out.name + ".checkpoint.pkl")


def run_transition_search(config: TransitionSearchConfig, out: str | Path | None = None,
                          progress: bool = True, resume: bool = False) -> dict:
    """Search, then write (``out``) and return the record: command, chosen fields, figures; a
    line per candidate on stderr when ``progress``.

    With ``out``, the optimiser and every candidate's figures are checkpointed after each
    candidate (:func:`checkpoint_path`): a killed search loses at most the one it was running, and
    ``resume`` continues it, to the same record as a search never stopped. A checkpoint left
    there is refused without ``resume``, as is one of a search with other options."""
    params = robot_params(config.robot)
    base = get_robot(config.robot).transition_named(config.transition)
    names = [f.name for f in config.fields]
    low = np.array([f.low for f in config.fields])
    high = np.array([f.high for f in config.fields])
    start = np.clip([getattr(base, n) for n in names], low, high)
    optimiser = ThetaOptimiser(config.optimiser, low, high, config.budget, config.seed, start, config.sigma)
    scorer = Scorer(config)
    dt = scorer.nominal.dt
    n_runs = len(config.directions) * (1 + config.draws)
    history = []
    identity = {**asdict(config), "fields": [str(f) for f in config.fields]}
    checkpoint = None if out is None else checkpoint_path(out)
    if checkpoint is not None and checkpoint.exists():
        if not resume:
            raise ValueError(f"{checkpoint} holds an unfinished search: --resume continues it, or remove it")
        saved = load_pickle(checkpoint)
        if saved.get("config") != identity:
            raise ValueError(f"{checkpoint} is a search with other options; give its own, or remove it")
        optimiser, history = saved["optimiser"], saved["history"]
        if progress:
            print(f"transition-search: resuming after candidate {len(history)}", file=sys.stderr, flush=True)
    elif resume:
        raise ValueError(f"nothing to resume: {checkpoint if checkpoint else 'a search without an output file'} does not exist")

    def score(values) -> tuple[float, list[dict] | None, str | None]:
        # refused candidates rank behind every one that ran: those outside the joint ranges by how
        # far (the search finds its way back in), those without a plan last
        try:
            transition = candidate(base, names, values)
            excess = plan_excess(transition, params, dt)
        except ValueError as error:
            return FAILED_RUN * n_runs + 2.0, None, str(error)
        if excess > 1e-9:
            return FAILED_RUN * n_runs + 1.0 + min(excess, 1.0), None, f"the plan leaves the joint ranges by {excess:.3f} rad"
        runs = scorer.runs(transition)
        return config.fitness(runs), runs, None

    for i in range(len(history), config.budget):
        values = optimiser.ask()
        fitness, runs, refused = score(values)
        optimiser.tell(fitness)
        ok = None if runs is None else sum(r["success"] for r in runs)
        history.append({"fields": dict(zip(names, map(float, values))), "fitness": fitness, "successes": ok,
                        "refused": refused})
        if progress:
            what = f"refused: {refused}" if refused else f"{ok}/{n_runs} succeeded"
            if runs is not None and ok:
                what += f", mean duration {np.mean([r['duration'] for r in runs if r['success']]):.2f} s"
                if config.max_seconds is not None:
                    within = sum(r["success"] and r["duration"] <= config.max_seconds for r in runs)
                    what += f", {within} within {config.max_seconds:g} s"
            print(f"transition-search {i + 1}/{config.budget}: fitness {fitness:.4f}, {what}", file=sys.stderr, flush=True)
        if checkpoint is not None:
            atomic_write_bytes(checkpoint, pickle.dumps({"config": identity, "optimiser": optimiser, "history": history}))
    # the best told candidate or the optimiser's recommendation, whichever scores better
    best = min(history, key=lambda h: h["fitness"])
    chosen_values = np.array([best["fields"][n] for n in names])
    recommended = optimiser.recommend()
    if not np.allclose(recommended, chosen_values):
        fitness, _, _ = score(recommended)
        if fitness < best["fitness"]:
            chosen_values = recommended
    chosen = {n: float(v) for n, v in zip(names, chosen_values)}
    fitness, runs, refused = score(chosen_values)
    record = {
        "command": config.command(out if out is not None else "FILE.json"),
        "robot": params.name,
        "transition": chosen,
        "start": dict(zip(names, map(float, start))),  # the robot's schedule then, in the bounds
        "fitness": fitness,
        "refused": refused,
        "figures": summary(runs) if runs else {},
        "runs": runs or [],
        "candidates": len(history),
        "history": history,
        "config": identity,
    }
    if out is not None:
        atomic_write_bytes(Path(out), (json.dumps(record, indent=2) + "\n").encode())  # a crash leaves no half file
        checkpoint.unlink(missing_ok=True)
    return record
