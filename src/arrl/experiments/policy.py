"""Load what a run folder learnt: the best theta' and (if any) the best agent, as an env + policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arrl.learning.config import TrainConfig
from arrl.learning.presets import read_config_fields
from arrl.learning.rundir import read_json
from arrl.envs.run import make_env
from arrl.controllers.base_controller import THETA_NAMES
from arrl.envs.episodes import sb3_policy
from arrl.learning.agents import resolve_agent_class


def load_run_config(run: str | Path) -> TrainConfig:
    path = Path(run) / "config.json"
    if not path.exists():
        raise ValueError(f"{run} is not a run folder (no config.json)")
    try:
        return TrainConfig(**read_config_fields(path))
    except (TypeError, ValueError) as error:
        message = str(error)
        raise ValueError(message if message.startswith(str(path)) else f"{path}: {message}") from None


def load_best(run: str | Path, profile: str | None = None):
    """(config, env with the best theta', policy or None) of a run folder; the env runs on
    ``profile`` (None: the run's training profile). Policy None only for a pure black-box run (agent
    "none"): a run with an agent whose ``best/agent.zip`` is missing is refused, naming the file."""
    run = Path(run)
    config = load_run_config(run)
    best = run / "best" / "theta.json"
    if not best.exists():
        raise ValueError(f"{run} has no best policy yet (no best/theta.json)")
    saved = read_json(best)

    env = make_env(config, profile)
    try:
        env.set_theta(np.array([saved["theta"][n] for n in THETA_NAMES], float))
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{best}: no valid theta' ({type(error).__name__}: {error})") from None
    policy = None
    agent_file = run / "best" / "agent.zip"
    if config.agent != "none" and not agent_file.is_file():  # else its policy would pass for a zero residual
        raise ValueError(f"{agent_file} is missing: the best policy of this {config.agent} run is gone "
                         "(its best/theta.json alone is no policy)")
    if agent_file.is_file():

        try:
            model = resolve_agent_class(config.agent).load(run / "best" / "agent.zip", device="cpu")
        except Exception as error:  # a truncated or foreign zip: one line naming the file
            raise ValueError(f"{run / 'best' / 'agent.zip'} cannot be loaded ({type(error).__name__}: {error})") from None
        policy = sb3_policy(model)
    return config, env, policy


def initial_theta(run: str | Path, main_phase: bool = False) -> np.ndarray:
    """The theta' a run started from (first row of its episode log); ``main_phase``: the one its
    main phase (RL after a black-box warm start) started from."""
    import csv


    path = Path(run) / "episodes.csv"
    try:
        with open(path, newline="") as f:
            rows = csv.DictReader(f)
            first = next(r for r in rows if not main_phase or r["phase"] != "warmstart")
        return np.array([float(first[f"theta_{n}"]) for n in THETA_NAMES])
    except (OSError, UnicodeDecodeError, csv.Error, StopIteration, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} is not a readable episode log ({type(error).__name__}: {error})") from None
