"""The rows of a run's evaluation report and the report around them, one shape for direct
(:mod:`arrl.experiments.evaluate`) and progressive (:mod:`arrl.experiments.deployment`) deployment:
the policy, its theta' alone, the theta' its RL phase started from and the initial theta', each
on the same fresh episodes, with what the residual and the RL phase added."""

from __future__ import annotations

ROW_FIELDS = ("mean_return", "std_return", "mean_distance", "min_distance", "falls", "mean_steps", "min_steps",
              "returns", "distances", "fell")


def row(summary: dict) -> dict:
    """One row: the figures of a summary of episodes (:func:`arrl.envs.episodes.summarise`)."""
    return {k: summary[k] for k in ROW_FIELDS}


def difference(a: dict, b: dict) -> dict:
    """Row ``a`` minus row ``b``: return, distance and falls."""
    return {"return": a["mean_return"] - b["mean_return"], "distance": a["mean_distance"] - b["mean_distance"],
            "falls": a["falls"] - b["falls"]}


def run_report(run, config, profile: str, episodes: int, seed: int, rows: dict, before: dict | None = None,
               after: dict | None = None) -> dict:
    """The report of a run's rows on ``profile``: the run's identity, ``before``, the rows,
    ``after``, then the residual's share, the RL phase's gain and whether it beat its initial theta'."""
    return {
        "run": str(run), "family": config.family, "agent": config.agent, "optimiser": config.optimiser,
        "gait": config.gait, "residual_form": config.residual_form, "trained_on": config.profile,
        "profile": profile, "episodes": episodes, "seed": seed,
        **(before or {}),
        **rows,
        **(after or {}),
        "residual_share": difference(rows["policy"], rows["theta_alone"]),
        "rl_phase_gain": difference(rows["policy"], rows["main_phase_start"]),
        "beats_initial_theta": bool(rows["policy"]["mean_return"] > rows["initial_theta"]["mean_return"]),
    }
