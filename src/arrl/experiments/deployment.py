"""Progressive against direct deployment on the reality-gap profiles (paper section IV-D, Tables I-II).

- :func:`deployed_episodes`: episodes of the deployment runtime (:mod:`arrl.deploy`) on the
  simulator, summarised like every other episode list (:func:`arrl.envs.episodes.summarise`),
  plus ``stops``: episodes a graceful stop ended before the episode's end (not falls), and
  ``falls_after_ramps``: falls after both ramps had reached full weight (a fall there is the
  policy's at full weight, from the states the ramps led it to, not one of a partial controller);
- :func:`evaluate_progressive`: ``arrl evaluate --progressive``, the rows of
  :func:`arrl.experiments.evaluate.evaluate_run` under progressive deployment;
- :func:`deployment_table`: for runs and theta' files, direct (the policy and pi_theta' as trained:
  :func:`~arrl.envs.episodes.run_episodes`) beside progressive deployment on each profile
  (``arrl deployment-table``; its tables: docs/results/deployment.md), with :func:`paired_falls`: the episodes that
  fell under one deployment only, and how likely as many progressive-only falls are if both were
  equally safe (one-sided exact McNemar test).

Direct rows run the training env itself; progressive rows run the deployment runtime with the
same policy callable on the same seeds, hence the same robots (the runtime is bit-identical to the
env in direct mode: tests/test_deploy.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from arrl.deploy.controller import DeployController, SafetyConfig
from arrl.limits import FRESH_EPISODE_SEED as TABLE_SEED
from arrl.modes.progressive import ProgressiveConfig
from arrl.controllers.base_controller import as_theta, theta_dict
from arrl.deploy.loop import run_episode
from arrl.deploy.sim import SimulatedRobot
from arrl.envs.episodes import run_episodes, summarise
from arrl.envs.run import make_env
from arrl.experiments.export import deploy_spec
from arrl.experiments.policy import initial_theta, load_best, load_run_config
from arrl.experiments.report_rows import row as figures, run_report
from arrl.experiments.rollout import params_robot
from arrl.learning.config import default_config
from arrl.sim.profiles import evaluation_profiles


def deployed_episodes(spec, policy, profile: str, episodes: int, seed: int,
                      progressive: ProgressiveConfig | None = ProgressiveConfig(),
                      safety: SafetyConfig = SafetyConfig(time_limit_s=None), max_steps: int | None = None) -> dict:
    """``episodes`` runtime episodes from seeds seed, seed + 1, ... on ``profile``; ``policy`` None: zero residual;
    ``max_steps`` None: the spec's episode length."""

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    act = policy if policy is not None else (lambda obs: np.zeros(spec.action_dim, np.float32))
    robot = SimulatedRobot(spec, profile, max_steps=max_steps)
    controller = DeployController(spec, act, progressive, safety)
    results = [run_episode(controller, robot, seed + i) for i in range(episodes)]
    robot.close()
    summary = summarise(results)
    summary["stops"] = int(sum(r["ended"] == "stopped" for r in results))
    summary["ended"] = [r["ended"] for r in results]
    summary["full_weight_steps"] = [r["full_weight_step"] for r in results]
    # a full-weight step is set before that step's fall check: any fall after it came at full weight
    summary["falls_after_ramps"] = int(sum(r["fell"] and r["full_weight_step"] is not None for r in results))
    return summary


def _schedule_fields(progressive: ProgressiveConfig) -> dict:
    """What a report records of the schedule it deployed with (the options a user may set)."""
    return {"start_delay_s": progressive.start_delay_s, "back_off_rate": progressive.back_off_rate}


def _spec_with_theta(spec, theta):
    from dataclasses import replace


    return replace(spec, theta=theta_dict(theta))


def evaluate_progressive(run: str | Path, profile: str | None, episodes: int, seed: int,
                         progressive: ProgressiveConfig = ProgressiveConfig()) -> dict:
    """:func:`~arrl.experiments.evaluate.evaluate_run`'s report with every row deployed progressively."""

    profile = load_run_config(run).eval_profile if profile is None else profile
    config, env, policy = load_best(run, profile)
    spec = deploy_spec(config, env, run)
    theta = env.theta
    env.close()

    def row(theta_row, with_policy: bool) -> dict:
        summary = deployed_episodes(_spec_with_theta(spec, theta_row), policy if with_policy else None, profile,
                                    episodes, seed, progressive)
        return {**figures(summary), "stops": summary["stops"],
                "falls_after_ramps": summary["falls_after_ramps"], "full_weight_steps": summary["full_weight_steps"]}

    rows = {"policy": row(theta, True)}
    rows["theta_alone"] = rows["policy"] if policy is None else row(theta, False)
    for name, main_phase in (("main_phase_start", True), ("initial_theta", False)):
        start = initial_theta(run, main_phase=main_phase)
        rows[name] = rows["theta_alone"] if np.array_equal(start, theta) else row(start, False)
    return run_report(run, config, profile, episodes, seed, rows,
                      before={"deployment": "progressive", **_schedule_fields(progressive)})


def _source(path: Path):
    """(label, train config, env factory theta', policy or None) of a run folder or a theta' JSON file."""
    if path.is_dir():
        config, env, policy = load_best(path)
        theta = env.theta
        env.close()
        return f"{path.name} ({config.family}, {config.gait})", config, theta, policy
    try:
        saved = json.loads(path.read_text())
        gait, theta = saved["gait"], saved["theta"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"{path} is neither a run folder nor a theta' file with 'gait' and 'theta': {error}") from None

    config = default_config("none", robot=params_robot(path), gait=gait)
    return f"{path.stem} theta' (bb, {gait})", config, as_theta(theta, gait), None


def paired_falls(direct_fell, progressive_fell) -> dict:
    """Falls of the same episodes (same seeds, same robots) under both deployments, as pairs.

    ``only_direct`` / ``only_progressive``: episodes that fell under that deployment alone.
    ``p_progressive_worse``: one-sided exact McNemar test, the chance of at least
    ``only_progressive`` of the discordant episodes falling progressively if a discordant
    episode were as likely to fall either way (1 with no discordant episode). Ten episodes
    leave it coarse: 2 progressive-only falls against none give 0.25.
    """
    from scipy.stats import binomtest

    direct, ramped = np.asarray(direct_fell, bool), np.asarray(progressive_fell, bool)
    if direct.shape != ramped.shape:
        raise ValueError(f"paired episodes need as many of each, got {direct.size} and {ramped.size}")
    only_direct, only_progressive = int(np.sum(direct & ~ramped)), int(np.sum(ramped & ~direct))
    discordant = only_direct + only_progressive
    p = binomtest(only_progressive, discordant, 0.5, alternative="greater").pvalue if discordant else 1.0
    return {"only_direct": only_direct, "only_progressive": only_progressive, "p_progressive_worse": float(p)}


def deployment_table(sources, profiles=None, episodes: int = 5, seed: int = TABLE_SEED,
                     progressive: ProgressiveConfig = ProgressiveConfig(), on_row=None) -> list[dict]:
    """One row per (source, profile): direct and ``progressive`` return, distance, falls (and stops),
    and the falls as pairs (:func:`paired_falls`: ``fell_only_direct``, ``fell_only_progressive``,
    ``p_progressive_worse``).

    ``sources``: run folders and theta' JSON files (``robots/mini_cheetah/theta/*.json``); ``profiles`` None:
    the fixed evaluation profiles of ``arrl/sim/profiles.toml``. ``on_row(row, done, total)``,
    if given, is called as each row is complete (a long table's progress).
    """

    profiles = list(evaluation_profiles() if profiles is None else profiles)
    rows = []
    total = len(sources) * len(profiles)
    for source in map(Path, sources):
        label, config, theta, policy = _source(source)
        for profile in profiles:
            env = make_env(config, profile)
            env.set_theta(theta)
            direct = run_episodes(env, policy, episodes, seed)
            spec = deploy_spec(config, env, source)
            env.close()
            ramped = deployed_episodes(spec, policy, profile, episodes, seed, progressive)
            pairs = paired_falls(direct["fell"], ramped["fell"])
            rows.append({"source": label, "profile": profile, "episodes": episodes,
                         **_schedule_fields(progressive),
                         **{f"direct_{k}": direct[k] for k in ("mean_return", "mean_distance", "falls")},
                         **{f"progressive_{k}": ramped[k] for k in ("mean_return", "mean_distance", "falls", "falls_after_ramps", "stops")},
                         "fell_only_direct": pairs["only_direct"], "fell_only_progressive": pairs["only_progressive"],
                         "p_progressive_worse": pairs["p_progressive_worse"]})
            if on_row is not None:
                on_row(rows[-1], len(rows), total)
    return rows


def table_markdown(rows: list[dict]) -> str:
    """The table as Markdown (as in docs/results/deployment.md)."""
    lines = ["| policy | profile | direct return | direct distance (m) | direct falls | progressive return | "
             "progressive distance (m) | progressive falls (after the ramps) | progressive stops | "
             "fell only direct / only progressive (p) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        n = r["episodes"]
        lines.append(f"| {r['source']} | {r['profile']} | {r['direct_mean_return']:.1f} | {r['direct_mean_distance']:.2f} | "
                     f"{r['direct_falls']}/{n} | {r['progressive_mean_return']:.1f} | {r['progressive_mean_distance']:.2f} | "
                     f"{r['progressive_falls']}/{n} ({r['progressive_falls_after_ramps']}) | {r['progressive_stops']}/{n} | "
                     f"{r['fell_only_direct']} / {r['fell_only_progressive']} ({r['p_progressive_worse']:.2g}) |")
    return "\n".join(lines)
