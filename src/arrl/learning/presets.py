"""The presets of ``arrl train`` (``paper``, ``quick``, ``paper-budget``), and a run's
:class:`~arrl.learning.config.TrainConfig` resolved from a preset, a ``--config`` file and the
command's options, each value held to its field's type before any env is built."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from arrl.envs.bipedal import BipedalWalkConfig
from arrl.learning.config import ENV_OPTIONS, TrainConfig, applicable, default_config
from arrl.learning.rl_config import nest_rl
from arrl.learning.rundir import read_json
from arrl.typed import check_fields

DEFAULT_PRESET = "quick"  # what ``arrl train`` runs without arguments

# ARRL from a walking gait: a pure black-box warm start on the nominal robot (800 CMA steps, each
# theta' scored on 2 resets, three CMA-ES side by side with a wide first step: the fast Rose gaits lie
# on a narrow ridge of omega and A; its 5 best run from every reset, the RL phase starts from the best
# that never fell), theta' held for the RL phase's first 800 episodes, then the same CMA with H = 3.
_WALKING_START = {
    "episodes_per_update": 3,
    "optimiser_warmup_episodes": 800,
    "optimiser_sigma": 0.5,
    "optimiser_restarts": 3,
    "bb_warmstart_episodes": 800,
    "bb_warmstart_profile": "nominal",
    "bb_warmstart_episodes_per_update": 2,
    "bb_warmstart_finalists": 5,
}

PRESETS = {
    # The paper's settings (section IV-A and the original code): 3e6 steps, H = 10, optimiser after 1000
    # episodes, plain TD3 on one env, the nominal robot, and the paper's additive residual
    # a' = pi_theta + pi_theta' (section III-C; the original code's integrated form is --residual-form integrated).
    "paper": {"residual_form": "additive", "profile": "nominal", "n_envs": 1},
    # Sized for 30 minutes on 2 cores (docs/training.md; figures: docs/results/training.md).
    # 1. A pure black-box warm start on the nominal robot (zero RL action, at simulator speed):
    #    400 CMA steps, each theta' scored on 2 resets, from three CMA-ES side by side with a wide
    #    first step, because the fast Rose gaits lie on a narrow ridge of omega and A. It searches the
    #    nominal robot because on the randomised one a fall costs more than walking earns, and the
    #    search settles on standing still. Its 5 best run from every reset; the agent starts from the
    #    best that never fell.
    # 2. ARRL on the randomised robot: sb3-contrib's ARS, a linear residual searched in its weights,
    #    so that no step's joint targets carry exploration noise (the fast gaits fall under it), over
    #    2 envs in subprocesses, each playing a candidate's episode whole; the paper's additive
    #    residual (the integrated form turns noise into a random walk of the hind offsets); a
    #    zero-initialised policy. The policy sees the gait clock (sin, cos of the cycle phase), so a
    #    linear residual can shape each stride, and eq. 3's distance term counts twice: the warm
    #    start's gait sits at the paper's bounds of dx and omega, so walking faster is the residual's
    #    job. For its first 800 episodes theta' holds the warm start's choice, so the residual learns
    #    over a fixed base (as in residual policy learning); then the same CMA continues with H = 3,
    #    told only returns of episodes that ran with its candidate. The ``rl.ppo`` values below are
    #    used by --agent ppo; ARS takes its own defaults (learning/agents.py).
    "quick": {
        "agent": "ars",
        "optimiser": "cmaes",
        "gait": "rose",
        "residual_form": "additive",
        "profile": "randomised:0.1",
        "eval_profile": "randomised:0.1",
        "n_envs": 2,
        "steps": 1_500_000,
        **_WALKING_START,
        "eval_every": 100_000,
        "checkpoint_every": 100_000,
        "rl": {"net_arch": (128, 128), "batch_size": 256, "ppo": {"n_steps": 1024, "n_epochs": 10, "log_std_init": -1.5}},
        # 3. Half the RL phase's training episodes start under progressive deployment's ramps (paper
        #    eqs. 8-9), so the residual also learns from the states a progressive start passes through
        #    (docs/learning.md, progressive starts).
        "env_kwargs": {"progressive_starts": 0.5, "observe_gait_state": True, "distance_weight": 2.0},
    },
    # The paper's own method at its full budget (section IV-A: TD3 + CMAES on Rose, 3e6 RL env steps,
    # the additive residual), on the randomised robot, at FastTD3's pace on 2 cores: 16 envs over 2
    # worker processes, one (256, 256) TD3 update of batch 256 per 16 env steps (the paper: one per step,
    # 3e6 updates, hours on a CPU). ARRL starts as the quick preset does, from the black-box warm start's
    # walking gait (800 episodes on the nominal robot, its 5 finalists), holding it for the RL phase's
    # first 800 episodes, then CMA with H = 3: from the paper's random first theta' every episode falls
    # within a second. Pure RL and pure black-box runs of this preset drop the warm start.
    "paper-budget": {
        "agent": "td3",
        "optimiser": "cmaes",
        "gait": "rose",
        "residual_form": "additive",
        "profile": "randomised:0.1",
        "eval_profile": "randomised:0.1",
        "steps": 3_000_000,
        "n_envs": 16,
        "env_workers": 2,
        **_WALKING_START,
        "eval_every": 100_000,
        "checkpoint_every": 100_000,
        # each update runs while the env workers step (learning/overlap.py): 1.3x the synchronous loop
        "rl": {"net_arch": (256, 256), "batch_size": 256,
               "off_policy": {"learning_starts": 10_000, "updates_per_env_step": 0.0625, "overlap_updates": True}},
        "env_kwargs": {"observe_gait_state": True},
    },
}


def _merge(base: dict, update: dict) -> dict:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def read_config_fields(path: str | Path) -> dict:
    """TrainConfig fields from a JSON file (a user's --config, a run's config.json); ValueError naming it."""
    data = read_json(path)
    unknown = set(data) - {f.name for f in dataclasses.fields(TrainConfig)}
    if unknown:
        raise ValueError(f"{path}: unknown config fields {', '.join(sorted(unknown))}")
    return data


def resolve_config(preset: str = DEFAULT_PRESET, file: str | Path | None = None, **overrides) -> TrainConfig:
    """Preset, then the JSON config file, then explicit overrides (None values are ignored), over the
    family's defaults (:func:`default_config`).

    The preset's values that do not apply to the run's family are dropped (:func:`applicable`); the
    user's own (file or overrides) are kept, so that one the family contradicts is refused."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    user = check_config_values(read_config_fields(file), f"{file}: ") if file is not None else {}
    file_keys = set(user)
    user = _merge(user, check_config_values({k: v for k, v in overrides.items() if v is not None}))
    chosen = {**PRESETS[preset], **user}
    agent, optimiser = chosen.get("agent", TrainConfig.agent), chosen.get("optimiser", TrainConfig.optimiser)
    merged = _merge(applicable(PRESETS[preset], agent, optimiser), user)
    try:
        return default_config(**merged)
    except ValueError as error:  # a range or a combination: name the file where the key came from it
        key = re.match(r"[a-z_0-9]*", str(error)).group()  # messages start with the field they refuse
        if key in file_keys:
            raise ValueError(f"{file}: {error}") from None
        raise


def check_config_values(values, where: str = "") -> dict:
    """A mapping of TrainConfig fields (a --config file, a sweep's overrides) with every value held
    to its field's type, nested ``rl`` (as :func:`~arrl.learning.rl_config.nest_rl`: in its nested form)
    and ``env_kwargs`` included; ValueError ``"{where}{key} must be ..."`` naming the first bad key."""
    values = check_fields(TrainConfig, values, where, skip=("rl", "env_kwargs"))
    if "rl" in values:
        values["rl"] = nest_rl(values["rl"], f"{where}rl.")
    if "env_kwargs" in values:
        if not isinstance(values["env_kwargs"], dict):
            raise ValueError(f"{where}env_kwargs must be a table (JSON object) of env options, "
                             f"got {values['env_kwargs']!r}")
        options = {k: v for k, v in values["env_kwargs"].items() if k in ENV_OPTIONS}  # the others: env_options
        check_fields(BipedalWalkConfig, options, f"{where}env_kwargs.")
    return values
