"""Load what a run folder learnt: the best theta' and (if any) the best agent, as an env + policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from arrl.learning.config import TrainConfig
from arrl.learning.trainer import make_env


def load_run_config(run: str | Path) -> TrainConfig:
    path = Path(run) / "config.json"
    if not path.exists():
        raise ValueError(f"{run} is not a run folder (no config.json)")
    return TrainConfig(**json.loads(path.read_text()))


def load_best(run: str | Path, profile: str | None = None):
    """(config, env with the best theta', policy or None) of a run folder; the env runs on
    ``profile`` (None: the run's training profile)."""
    run = Path(run)
    config = load_run_config(run)
    best = run / "best" / "theta.json"
    if not best.exists():
        raise ValueError(f"{run} has no best policy yet (no best/theta.json)")
    saved = json.loads(best.read_text())
    from arrl.controllers.base_controller import THETA_NAMES

    env = make_env(config, profile)
    env.set_theta(np.array([saved["theta"][n] for n in THETA_NAMES]))
    policy = None
    if (run / "best" / "agent.zip").exists():
        from arrl.learning.agents import resolve_agent_class
        from arrl.envs.episodes import sb3_policy

        policy = sb3_policy(resolve_agent_class(config.agent).load(run / "best" / "agent.zip", device="cpu"))
    return config, env, policy


def initial_theta(run: str | Path, main_phase: bool = False) -> np.ndarray:
    """The theta' a run started from (first row of its episode log); ``main_phase``: the one its
    main phase (RL after a black-box warm start) started from."""
    import csv

    from arrl.controllers.base_controller import THETA_NAMES

    with open(Path(run) / "episodes.csv", newline="") as f:
        rows = csv.DictReader(f)
        first = next(r for r in rows if not main_phase or r["phase"] != "warmstart")
    return np.array([float(first[f"theta_{n}"]) for n in THETA_NAMES])
