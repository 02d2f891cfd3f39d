"""``arrl sim2real``: the paper's Tables I and II on a held-out reality-gap profile.

Section IV-D deploys each method's best policy on the real robot, first directly (Table I), then
with the progressive strategy of section III-E (Table II); each cell is the return with the walking
distance in parentheses, bold where the distance exceeds 1 m, averaged over the trials. Here
"the real robot" is a profile of ``arrl/sim/profiles.toml`` that no trial trained on (for
example ``real_robot``): every trial's best policy runs ``episodes`` fresh episodes on it through
``evaluate_run``, and the paper's numbers stand beside ours.
"""

from __future__ import annotations

import concurrent.futures
import inspect
import math
import multiprocessing
import sys
from dataclasses import dataclass
from pathlib import Path

from arrl.experiments.sweep.results import (NO_GAIT, TrialResult, gait_order, load_trials, mean_std,
                                            paper_real_robot, write_csv)
from arrl.limits import FRESH_EPISODE_SEED
from arrl.experiments import evaluate as evaluation
from arrl.envs.bipedal import BipedalWalkConfig

DEPLOYMENTS = {"direct": "Table I: direct deployment", "progressive": "Table II: progressive deployment"}
FILES = {"direct": "table1_direct", "progressive": "table2_progressive"}
# the paper's row order (Tables I and II); methods it does not have follow
PAPER_ROWS = ("SAC+TBPSA", "SAC+BO", "SAC+CMAES", "TD3+TBPSA", "TD3+BO", "TD3+CMAES", "Vanilla TBPSA",
              "Vanilla BO", "Vanilla CMAES", "Vanilla SAC", "Vanilla TD3")
WALKED_M = 1.0  # the paper bolds distances greater than 1 m
TABLE_FIELDS = ("deployment", "method", "gait", "trials", "return_mean", "return_std", "distance_mean_m",
                "falls_mean", "paper_return", "paper_distance_m")
TRIAL_FIELDS = ("deployment", "trial", "method", "gait", "seed", "trained_on", "profile", "episodes",
                "return", "distance_m", "falls", "sim_best_return")


def progressive_available() -> bool:
    """Whether this build's ``evaluate_run`` takes ``progressive=`` (progressive deployment)."""
    return "progressive" in inspect.signature(evaluation.evaluate_run).parameters


@dataclass(frozen=True)
class Job:
    """One trial's best policy deployed one way on the profile."""

    run: str
    deployment: str  # "direct" or "progressive"
    profile: str
    episodes: int
    seed: int


def deploy(job: Job) -> dict:
    """The policy row of ``evaluate_run`` (return, distance, falls) for one job."""
    import torch  # the worker's own torch, one thread

    torch.set_num_threads(1)
    keyword = {"progressive": job.deployment == "progressive"} if progressive_available() else {}
    report = evaluation.evaluate_run(job.run, job.profile, job.episodes, job.seed, **keyword)
    policy = report["policy"]
    return {"return": float(policy["mean_return"]), "distance_m": float(policy["mean_distance"]),
            "falls": int(policy["falls"]), "trained_on": report["trained_on"]}


def _run_jobs(jobs: list[Job], workers: int, progress: bool) -> list[dict]:
    """Every job's outcome, in order; one line on stderr per finished job when ``progress``."""
    outcomes: list = [None] * len(jobs)

    def finished(i: int, outcome: dict) -> None:
        outcomes[i] = outcome
        if progress:
            done = sum(o is not None for o in outcomes)
            print(f"[sim2real] {done}/{len(jobs)} {jobs[i].deployment} {Path(jobs[i].run).name}: return "
                  f"{outcome['return']:.1f}, {outcome['distance_m']:.2f} m", file=sys.stderr, flush=True)

    if workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            finished(i, deploy(job))
        return outcomes
    context = multiprocessing.get_context("spawn")  # no forked torch or MuJoCo state
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = {pool.submit(deploy, job): i for i, job in enumerate(jobs)}
        for future in concurrent.futures.as_completed(futures):
            finished(futures[future], future.result())
    return outcomes


def _cell(ret: float, distance: float) -> str:
    if not math.isfinite(ret):
        return "-"
    metres = f"{distance:.2f} m"
    return f"{ret:.1f} ({f'**{metres}**' if distance > WALKED_M else metres})"


def _row_order(methods) -> list[str]:
    methods = list(dict.fromkeys(methods))
    return [m for m in PAPER_ROWS if m in methods] + [m for m in methods if m not in PAPER_ROWS]


def _table_rows(deployment: str, results: list[dict], paper: dict) -> list[dict]:
    rows = []
    keys = list(dict.fromkeys((r["method"], r["gait"]) for r in results))
    for method in _row_order(m for m, _ in keys):
        for gait in gait_order(g for m, g in keys if m == method):
            same = [r for r in results if r["method"] == method and r["gait"] == gait]
            ret, spread = mean_std([r["return"] for r in same])
            distance, _ = mean_std([r["distance_m"] for r in same])
            falls, _ = mean_std([r["falls"] for r in same])
            theirs = paper.get((deployment, method, gait))
            rows.append({"deployment": deployment, "method": method, "gait": gait, "trials": len(same),
                         "return_mean": ret, "return_std": spread, "distance_mean_m": distance, "falls_mean": falls,
                         "paper_return": theirs[0] if theirs else None,
                         "paper_distance_m": theirs[1] if theirs else None})
    return rows


def _markdown(deployment: str, rows: list[dict], profile: str, episodes: int, note: str) -> str:
    by = {(r["method"], r["gait"]): r for r in rows}
    gaits = gait_order({g for _, g in by if g != NO_GAIT})
    header = ["method"] + [f"{g.capitalize()} {who}" for g in gaits for who in ("(ours)", "(paper)")]
    lines = [f"# {DEPLOYMENTS[deployment]} on `{profile}`\n",
             f"Return with the walking distance in parentheses, mean over trials ({episodes} episodes each); "
             f"bold where the distance exceeds {WALKED_M:g} m. The paper's columns are its real robot "
             f"(section IV-D, {'Table I' if deployment == 'direct' else 'Table II'}).\n", note]
    methods = _row_order(m for m, g in by if g != NO_GAIT)

    def cells(r):
        if r is None:
            return ["", ""]
        ours = _cell(r["return_mean"], r["distance_mean_m"]) if r["trials"] else "-"
        paper = _cell(r["paper_return"], r["paper_distance_m"]) if r["paper_return"] is not None else "-"
        return [ours, paper]

    if methods:
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join("---" for _ in header) + "|")
        for method in methods:
            lines.append("| " + " | ".join([method] + [c for g in gaits for c in cells(by.get((method, g)))]) + " |")
        lines.append("")
    pure = _row_order(m for m, g in by if g == NO_GAIT)
    if pure:
        lines += ["Pure RL (no gait: the base controller is off):\n", "| method | ours | paper |", "|---|---|---|"]
        lines += [f"| {m} | " + " | ".join(cells(by[(m, NO_GAIT)])) + " |" for m in pure]
        lines.append("")
    return "\n".join(lines)


def sim2real(sweep: str | Path, profile: str, out: str | Path, episodes: int = 5, seed: int = FRESH_EPISODE_SEED,
             workers: int = 1, progress: bool = True) -> dict:
    """Tables I and II of the sweep's finished trials on ``profile`` into ``out``."""
    BipedalWalkConfig(profile=profile)  # an unknown profile fails before any work
    everyone = load_trials(sweep)
    # a trial still running (or failed, interrupted) has a best policy of a shorter training than its
    # method's: beside the paper's numbers it would pass for the method's; left out, and said so
    left_out = [t for t in everyone if t.status != "done"]
    trials: list[TrialResult] = [t for t in everyone if t.status == "done" and (t.run / "best" / "theta.json").is_file()]
    if not trials:
        raise ValueError(f"{sweep} has no finished trial with a best policy yet (run `arrl sweep` to its end first"
                         + (f"; {len(left_out)} unfinished" if left_out else "") + ")")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progressive = progressive_available()
    deployments = ["direct"] + (["progressive"] if progressive else [])
    jobs = [Job(str(t.run), d, profile, episodes, seed) for d in deployments for t in trials]
    results = []
    for job, outcome in zip(jobs, _run_jobs(jobs, workers, progress)):
        t = next(t for t in trials if str(t.run) == job.run)
        results.append({"deployment": job.deployment, "trial": t.name, "method": t.method, "gait": t.gait,
                        "seed": t.seed, "profile": profile, "episodes": episodes, "sim_best_return": t.best,
                        **outcome})
    paper = paper_real_robot()
    written = {"trials_csv": write_csv(out / "sim2real_trials.csv", TRIAL_FIELDS, results),
               "progressive": "produced" if progressive else "unavailable",
               "left_out_unfinished": [f"{t.name} ({t.status})" for t in left_out]}
    held_out = sorted({r["trained_on"] for r in results})
    note = (f"Trained on {', '.join(held_out)}; "
            + ("**not held out**: some trials trained on this very profile." if profile in held_out
               else "no trial trained on this profile.") + "\n")
    if left_out:
        note += (f"\n**Left out**: {len(left_out)} unfinished trial{'s' if len(left_out) > 1 else ''} ("
                 + ", ".join(f"{t.name}: {t.status}" for t in left_out) + "); finished trials only.\n")
    tables = {}
    for deployment in DEPLOYMENTS:
        mine = [r for r in results if r["deployment"] == deployment]
        rows = _table_rows(deployment, mine, paper) if mine else _table_rows(
            deployment, [{**r, "deployment": deployment, "return": math.nan, "distance_m": math.nan,
                          "falls": math.nan} for r in results if r["deployment"] == "direct"], paper)
        if not mine:
            for row in rows:
                row["trials"] = 0
        tables[deployment] = rows
        extra = "" if mine else ("\n**Not produced**: this build's `evaluate_run` has no `progressive` keyword yet "
                                 "(progressive deployment, paper section III-E); only the paper's numbers are shown.\n")
        name = FILES[deployment]
        written[f"{name}_csv"] = write_csv(out / f"{name}.csv", TABLE_FIELDS, rows)
        (out / f"{name}.md").write_text(_markdown(deployment, rows, profile, episodes, note + extra))
        written[f"{name}_md"] = str(out / f"{name}.md")
    (out / "orderings.md").write_text(_orderings(results, progressive))
    written["orderings_md"] = str(out / "orderings.md")
    return written


def _orderings(results: list[dict], progressive: bool) -> str:
    """The reality gap lowers returns; progressive deployment raises them (section IV-D)."""
    direct = {r["trial"]: r for r in results if r["deployment"] == "direct"}
    lower = sum(r["return"] < r["sim_best_return"] for r in direct.values())
    lines = ["# The paper's sim-to-real orderings here\n", "| the paper | here |", "|---|---|",
             f"| the reality gap lowers returns (Table I against Figs. 5-7) | {lower} of {len(direct)} trials "
             "return less on the profile than their best evaluation in training |"]
    if progressive:
        prog = {r["trial"]: r for r in results if r["deployment"] == "progressive"}
        raised = sum(prog[n]["return"] > direct[n]["return"] for n in prog)
        further = sum(prog[n]["distance_m"] > direct[n]["distance_m"] for n in prog)
        lines.append(f"| progressive deployment raises them (Table II against Table I) | {raised} of {len(prog)} "
                     f"trials return more, {further} walk further |")
    else:
        lines.append("| progressive deployment raises them (Table II against Table I) | not measured: no "
                     "progressive deployment in this build |")
    return "\n".join(lines) + "\n"
