"""``arrl report``: the paper's Figs. 5-7 and its headline table from a sweep folder.

Every figure plots the best evaluation return so far against env steps (section IV-B: "we show
the best return obtained by the agent by each time step"), the mean over seeds with a min-max
band; its points are also written as CSV, one row per trial and evaluation.

- Fig. 5 (``fig5_pure_rl``): pure RL, SAC and TD3, beside the paper's best returns;
- Fig. 6 (``fig6_black_box``): pure TBPSA, CMAES and BO, one panel per gait;
- Fig. 7 (``fig7_arrl``): ARRL, one row per agent (SAC, TD3), one panel per gait, beside the best
  of the agent's pure RL;
- ``table.md`` / ``table.csv``: best return (mean +- std over trials) and distance at the best
  evaluation per method and gait, beside the paper's number where it gives one;
- ``trials.csv``: every trial with its status, steps, best return and wall time;
- ``orderings.md``: which of the paper's orderings (section IV-B, IV-C) the sweep reproduces.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arrl.experiments.sweep.results import (NO_GAIT, TrialResult, gait_order, group, load_trials, mean_std,
                                            paper_sim_best, write_csv)

FIGURES = {"fig5_pure_rl": "rl", "fig6_black_box": "bb", "fig7_arrl": "arrl"}
TABLE_FIELDS = ("method", "family", "gait", "trials", "unfinished", "best_return_mean", "best_return_std", "distance_mean_m",
                "paper_best_return", "wall_s_mean")
TRIAL_FIELDS = ("trial", "method", "family", "gait", "seed", "status", "env_steps", "evaluations", "best_return",
                "distance_at_best_m", "wall_s", "train_seconds", "steps_per_s")
CURVE_FIELDS = ("figure", "panel", "method", "gait", "seed", "trial", "step", "best_return")


def best_so_far_band(trials: list[TrialResult]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, min, max) over the trials of the best-so-far curve.

    Seeds evaluate at different env steps (episodes end at falls), so each curve is held as a step
    function (its value at x: the best return of its last evaluation at or before x) on the union
    of their steps; a trial joins the mean from its first evaluation on.
    """
    curves = [t for t in trials if t.has_curve]
    if not curves:
        return (np.zeros(0),) * 4
    grid = np.unique(np.concatenate([t.steps for t in curves]))
    values = np.full((len(curves), len(grid)), np.nan)
    for i, t in enumerate(curves):
        index = np.searchsorted(t.steps, grid, side="right") - 1
        values[i, index >= 0] = t.best_return[index[index >= 0]]
    with np.errstate(all="ignore"):
        return grid, np.nanmean(values, axis=0), np.nanmin(values, axis=0), np.nanmax(values, axis=0)


def _plot(ax, trials: list[TrialResult], label: str, color, rows: list, figure: str, panel: str) -> None:
    steps, mean, low, high = best_so_far_band(trials)
    for t in trials:
        for step, best in zip(t.steps, t.best_return):
            rows.append({"figure": figure, "panel": panel, "method": t.method, "gait": t.gait, "seed": t.seed,
                         "trial": t.name, "step": int(step), "best_return": float(best)})
    if not len(steps):
        return
    n = sum(t.has_curve for t in trials)
    ax.plot(steps, mean, drawstyle="steps-post", color=color, label=f"{label} ({n} trial{'s' * (n != 1)})")
    ax.fill_between(steps, low, high, step="post", color=color, alpha=0.2, linewidth=0)


def _optimiser(method: str) -> str:
    """"CMAES" of "TD3+CMAES" and of "Vanilla CMAES": one colour per optimiser in Figs. 6 and 7."""
    return method.split("+")[-1].replace("Vanilla ", "")


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4", fontsize=8)


def _figure(name: str, trials: list[TrialResult], out: Path, paper: dict) -> tuple[Path, list[dict]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    family = FIGURES[name]
    mine = [t for t in trials if t.family == family]
    rows: list[dict] = []
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    color_of: dict[str, str] = {}

    def color(key: str) -> str:
        return color_of.setdefault(key, colors[len(color_of) % len(colors)])

    if family == "rl":
        fig, ax = plt.subplots(figsize=(6.5, 4))
        axes = {("", ""): ax}
        for (method, gait), members in group(mine).items():
            _plot(ax, members, method, color(method), rows, name, "")
            if (method, NO_GAIT) in paper:
                ax.axhline(paper[(method, NO_GAIT)], ls=":", color=color(method),
                           label=f"{method}: paper {paper[(method, NO_GAIT)]:.0f} (PyBullet, 3e6 steps)")
        ax.set_title("Fig. 5: pure RL")
    else:
        gaits = gait_order(t.gait for t in mine) or ["(none in this sweep)"]
        agents = sorted({t.agent for t in mine}) if family == "arrl" else [""]
        agents = agents or [""]
        fig, grid = plt.subplots(len(agents), len(gaits), figsize=(3.6 * len(gaits), 3.2 * len(agents)),
                                 squeeze=False, sharey=True)
        axes = {}
        for r, agent in enumerate(agents):
            for c, gait in enumerate(gaits):
                ax = axes[(agent, gait)] = grid[r][c]
                panel = f"{agent.upper()} {gait}".strip()
                ax.set_title(panel if family == "arrl" else gait, fontsize=9)
                members = [t for t in mine if t.gait == gait and (not agent or t.agent == agent)]
                for (method, _), same in group(members).items():
                    _plot(ax, same, method, color(_optimiser(method)), rows, name, panel)
                    if (method, gait) in paper:
                        ax.axhline(paper[(method, gait)], ls=":", color=color(_optimiser(method)),
                                   label=f"{method}: paper ~{paper[(method, gait)]:.0f}")
                pure = [t for t in trials if t.family == "rl" and t.agent == agent]
                if family == "arrl" and pure:
                    best, _ = mean_std([t.best for t in pure])
                    ax.axhline(best, ls="--", color="0.3", lw=1, label=f"pure {agent.upper()}: best (mean)")
        fig.suptitle("Fig. 6: pure black-box" if family == "bb" else "Fig. 7: ARRL", fontsize=11)
    for ax in axes.values():
        if not ax.lines:
            _empty(ax, "no trials of this family in the sweep")
        else:
            ax.legend(fontsize=6, loc="lower right")
        ax.set_xlabel("env steps", fontsize=8)
        ax.set_ylabel("best return so far", fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, rows


def _number(value, digits: int = 1) -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def method_table(trials: list[TrialResult]) -> list[dict]:
    paper = paper_sim_best()
    rows = []
    for (method, gait), members in group(trials).items():
        best, spread = mean_std([t.best for t in members])
        distance, _ = mean_std([t.distance_at_best for t in members])
        wall, _ = mean_std([t.wall_s for t in members])
        rows.append({"method": method, "family": members[0].family, "gait": gait,
                     "trials": sum(t.has_curve for t in members),
                     "unfinished": sum(t.has_curve and t.status != "done" for t in members), "best_return_mean": best,
                     "best_return_std": spread, "distance_mean_m": distance,
                     "paper_best_return": paper.get((method, gait)), "wall_s_mean": wall})
    return rows


def trial_rows(trials: list[TrialResult]) -> list[dict]:
    return [{"trial": t.name, "method": t.method, "family": t.family, "gait": t.gait, "seed": t.seed,
             "status": t.status, "env_steps": t.summary.get("env_steps", int(t.steps[-1]) if t.has_curve else 0),
             "evaluations": len(t.steps), "best_return": t.best, "distance_at_best_m": t.distance_at_best,
             "wall_s": round(t.wall_s, 1), "train_seconds": t.summary.get("train_seconds"),
             "steps_per_s": t.summary.get("steps_per_s")} for t in trials]


def orderings(rows: list[dict]) -> list[tuple[str, str]]:
    """(the paper's claim, what this sweep shows) for every claim its methods allow checking."""
    best = {(r["method"], r["gait"]): r["best_return_mean"] for r in rows if r["trials"]}
    sac, td3 = best.get(("Vanilla SAC", NO_GAIT)), best.get(("Vanilla TD3", NO_GAIT))
    checks = []
    if sac is not None and td3 is not None:
        checks.append(("SAC below TD3 (Fig. 5)", f"{'yes' if sac < td3 else 'no'}: SAC {sac:.1f}, TD3 {td3:.1f}"))
    bb = {k: v for k, v in best.items() if k[0].startswith("Vanilla ") and k[1] != NO_GAIT}
    if bb and sac is not None and td3 is not None:
        between = sum(min(sac, td3) < v < max(sac, td3) for v in bb.values())
        checks.append(("pure black-box above SAC and below TD3 (Fig. 6)",
                       f"{between} of {len(bb)} black-box methods lie between pure SAC and pure TD3"))
    if bb:
        top = max(bb, key=bb.get)
        # optimisers run on Rose and on another gait: is Rose their best?
        optimisers = sorted(m for m in {m for m, _ in bb} if (m, "rose") in bb and sum(mm == m for mm, _ in bb) > 1)
        if optimisers:
            rose_best = sum(max((g for mm, g in bb if mm == m), key=lambda g: bb[(m, g)]) == "rose"
                            for m in optimisers)
            checks.append(("Rose the best gait of pure black-box (Fig. 6)",
                           f"best pure black-box: {top[0]} on {top[1]} ({bb[top]:.1f}); Rose is the best gait "
                           f"for {rose_best} of {len(optimisers)} optimisers"))
        gaits = sorted({g for _, g in bb})
        ahead = [(g, bb.get(("Vanilla BO", g)), max(bb.get(("Vanilla TBPSA", g), -np.inf),
                                                    bb.get(("Vanilla CMAES", g), -np.inf))) for g in gaits]
        ahead = [(g, bo, other) for g, bo, other in ahead if bo is not None and np.isfinite(other)]
        if ahead:
            checks.append(("TBPSA and CMAES ahead of BO (Fig. 6)",
                           f"the better of TBPSA/CMAES beats BO on {sum(o > b for _, b, o in ahead)} of "
                           f"{len(ahead)} gaits"))
    arrl = {k: v for k, v in best.items() if "+" in k[0]}
    pure = {"SAC": sac, "TD3": td3}
    beaten = [(k, v > pure[k[0].split("+")[0]]) for k, v in arrl.items() if pure.get(k[0].split("+")[0]) is not None]
    if beaten:
        losers = ", ".join(f"{m} {g}" for (m, g), won in beaten if not won) or "none"
        checks.append(("ARRL above its pure RL in all cases but TD3 with Line (Fig. 7)",
                       f"{sum(w for _, w in beaten)} of {len(beaten)} ARRL methods beat their pure RL; below: {losers}"))
    if best:
        top = max(best, key=best.get)
        checks.append(("best overall: TD3+CMAES on Rose, about 4000 (section IV-C)",
                       f"best here: {top[0]}{'' if top[1] == NO_GAIT else ' on ' + top[1]} ({best[top]:.1f})"))
    return checks


def _markdown_table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in body]) + "\n"


def write_report(sweep: str | Path, out: str | Path) -> dict:
    """Figures, tables and orderings of ``sweep`` into ``out``; returns the written paths."""
    trials = load_trials(sweep)
    if not trials:
        raise ValueError(f"{sweep} has no trials")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paper = paper_sim_best()
    written = {}
    for name in FIGURES:
        png, rows = _figure(name, trials, out, paper)
        written[name] = str(png)
        written[f"{name}_csv"] = write_csv(out / f"{name}.csv", CURVE_FIELDS, rows)
    methods = method_table(trials)
    written["table_csv"] = write_csv(out / "table.csv", TABLE_FIELDS, methods)
    per_trial = trial_rows(trials)
    written["trials_csv"] = write_csv(out / "trials.csv", TRIAL_FIELDS, per_trial)
    unfinished = [t for t in trials if t.status != "done"]  # their curves stop short: counted, and marked
    unfinished_note = ("**Unfinished**: " + ", ".join(f"{t.name} ({t.status})" for t in unfinished)
                       + ": their best so far is counted; the trials column says how many.\n\n") if unfinished else ""
    body = [[r["method"], r["gait"], str(r["trials"]) + (f" ({r['unfinished']} unfinished)" if r["unfinished"] else ""),
             f"{_number(r['best_return_mean'])} ± {_number(r['best_return_std'])}", _number(r["distance_mean_m"], 2),
             _number(r["paper_best_return"]), _number(r["wall_s_mean"], 0)] for r in methods]
    trial_body = [[r["trial"], r["status"], str(r["env_steps"]), _number(r["best_return"]),
                   _number(r["distance_at_best_m"], 2), _number(r["wall_s"], 0)] for r in per_trial]
    text = (f"# Sweep report: {Path(sweep).resolve().name}\n\n"
            "Best evaluation return so far (mean ± std over trials) and the mean walking distance of the "
            "evaluation that gave it; the paper's number (PyBullet, 3e6 steps, mean of 3 trials) where its "
            "text gives one (section IV-B, Fig. 5; section IV-C).\n\n" + unfinished_note
            + _markdown_table(["method", "gait", "trials", "best return", "distance (m)", "paper", "wall (s)"], body)
            + "\n## Trials\n\n"
            + _markdown_table(["trial", "status", "env steps", "best return", "distance (m)", "wall (s)"], trial_body))
    written["unfinished"] = [t.name for t in unfinished]
    (out / "table.md").write_text(text)
    written["table_md"] = str(out / "table.md")
    checks = orderings(methods)
    (out / "orderings.md").write_text("# The paper's orderings in this sweep\n\n" + (
        _markdown_table(["the paper", "this sweep"], [list(c) for c in checks]) if checks
        else "No ordering of the paper can be checked with this sweep's methods.\n"))
    written["orderings_md"] = str(out / "orderings.md")
    return written
