"""``arrl evaluate``: a run's best policy on fresh episodes of any reality-gap profile, beside
its theta' alone (zero residual) on the very same episodes.

Rows (each a :func:`~arrl.envs.episodes.summarise` subset):

- ``policy``: the best policy with its theta' (the executed a' = pi + pi_theta');
- ``theta_alone``: the same theta' with zero residual: what the residual adds is ``policy`` minus this;
- ``main_phase_start``: the theta' the RL phase started from (after a black-box warm start), zero
  residual: what the whole RL phase (residual and theta' tuning together) added is ``policy`` minus this;
- ``initial_theta``: the run's random initial theta', zero residual;
- ``policy_exploring``: the policy as it acts in training (PPO and SAC sample their Gaussian), the
  episodes the optimiser's fitness is made of: close to ``policy``, the fitness measures theta',
  not the exploration noise.

The same seeds give the same episodes on every row: a randomised profile draws the same robots.
Where the episodes' floors differ, ``falls_by_friction`` counts each row's falls per band of
ground friction: on ``randomised:R`` the floor decides most falls of the walking gaits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arrl.envs.episodes import run_episodes, sb3_policy
from arrl.experiments.report_rows import row as _row
from arrl.experiments.report_rows import run_report
from arrl.limits import FRESH_EPISODE_SEED as DEFAULT_SEED
from arrl.experiments.deployment import evaluate_progressive
from arrl.experiments.policy import initial_theta, load_best, load_run_config
from arrl.modes.progressive import ProgressiveConfig

FRICTION_BANDS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)  # lower edges of the bands of falls_by_friction (the last is open)


def falls_by_friction(fell, friction, bands=FRICTION_BANDS) -> list[dict]:
    """Falls per band of ground friction: ``{"low", "high" (None: open), "episodes", "falls"}`` for
    every band that holds an episode; a friction below the first edge falls in the first band."""
    if len(fell) != len(friction):
        raise ValueError(f"{len(fell)} episodes but {len(friction)} frictions")
    band = np.clip(np.searchsorted(bands, friction, side="right") - 1, 0, len(bands) - 1)
    fell = np.asarray(fell, bool)
    out = []
    for i, low in enumerate(bands):
        members = band == i
        if members.any():
            out.append({"low": low, "high": bands[i + 1] if i + 1 < len(bands) else None,
                        "episodes": int(members.sum()), "falls": int(fell[members].sum())})
    return out


def evaluate_run(run: str | Path, profile: str | None = None, episodes: int = 5, seed: int = DEFAULT_SEED,
                 progressive=None) -> dict:
    """The four rows above on ``episodes`` episodes of ``profile`` (None: the run's evaluation profile).

    ``progressive``: a :class:`~arrl.modes.progressive.ProgressiveConfig` (True: its defaults) deploys
    every row by the runtime's progressive strategy (paper eqs. 8-9,
    :func:`arrl.experiments.deployment.evaluate_progressive`), without the exploring row.
    """
    if progressive:

        config = ProgressiveConfig() if progressive is True else progressive
        return evaluate_progressive(run, profile, episodes, seed, config)

    profile = load_run_config(run).eval_profile if profile is None else profile
    config, env, policy = load_best(run, profile)
    theta = env.theta
    first = run_episodes(env, policy, episodes, seed)
    friction = first["ground_friction"]  # the same robots on every row
    rows = {"policy": _row(first)}
    if policy is not None:
        import torch

        torch.manual_seed(seed)  # the sampled actions are reproducible
        rows["policy_exploring"] = _row(run_episodes(env, sb3_policy(policy.model, deterministic=False), episodes, seed))
    rows["theta_alone"] = rows["policy"] if policy is None else _row(run_episodes(env, None, episodes, seed))
    for name, main_phase in (("main_phase_start", True), ("initial_theta", False)):
        start = initial_theta(run, main_phase=main_phase)
        if np.array_equal(start, theta):
            rows[name] = rows["theta_alone"]
        else:
            env.set_theta(start)
            rows[name] = _row(run_episodes(env, None, episodes, seed))
    env.close()
    by_friction = {}
    if len(set(friction)) > 1:
        by_friction = {name: falls_by_friction(row["fell"], friction) for name, row in rows.items()}
    return run_report(run, config, profile, episodes, seed, rows, before={"ground_friction": friction},
                      after={"falls_by_friction": by_friction})


def evaluation_table(report: dict) -> list[tuple]:
    """(row, mean return, mean distance, min distance, falls, mean steps) for a person."""
    return [(name, report[name]["mean_return"], report[name]["mean_distance"], report[name]["min_distance"],
             f"{report[name]['falls']}/{report['episodes']}", report[name]["mean_steps"])
            for name in ("policy", "policy_exploring", "theta_alone", "main_phase_start", "initial_theta")
            if name in report]
