"""Evaluate a run folder on every fixed evaluation profile and plot the table.

For each profile of ``arrl.sim.profiles.evaluation_profiles()`` (the robots no preset trains on:
``low_friction``, ``heavy_soft``, ``sensor_lag``, ``real_robot``), the run's best policy and its
theta' alone (zero residual) play the same fresh episodes (``arrl evaluate``'s rows). The script
writes the table as Markdown and CSV and a figure of distance and falls per profile.

    python examples/evaluate_profiles.py runs/quick-ars-cmaes-rose-s0 --episodes 10 --out out/profiles
"""

import argparse
import csv
import json
from pathlib import Path

from arrl.experiments.evaluate import DEFAULT_SEED, evaluate_run
from arrl.sim.profiles import evaluation_profiles

ROWS = ("policy", "theta_alone")  # the policy, and its theta' with zero residual, on the same episodes
COLUMNS = ("profile", "row", "mean_return", "mean_distance", "min_distance", "falls", "episodes")


def evaluate(run: Path, episodes: int, seed: int) -> list[dict]:
    table = []
    for profile in evaluation_profiles():
        report = evaluate_run(run, profile=profile, episodes=episodes, seed=seed)
        for row in ROWS:
            r = report[row]
            table.append({"profile": profile, "row": row, "mean_return": r["mean_return"],
                          "mean_distance": r["mean_distance"], "min_distance": r["min_distance"],
                          "falls": r["falls"], "episodes": episodes})
    return table


def plot(table: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    profiles = list(dict.fromkeys(r["profile"] for r in table))
    x = np.arange(len(profiles))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, row in enumerate(ROWS):
        rows = [next(r for r in table if r["profile"] == p and r["row"] == row) for p in profiles]
        offset = (i - 0.5) * 0.4
        top.bar(x + offset, [r["mean_distance"] for r in rows], 0.4, label=row.replace("_", " "))
        bottom.bar(x + offset, [r["falls"] / r["episodes"] for r in rows], 0.4)
    top.set_ylabel("mean distance (m)")
    bottom.set_ylabel("share of episodes that fell")
    bottom.set_xticks(x, profiles)
    top.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(table: list[dict]) -> str:
    lines = ["| profile | row | return | distance (m), mean (min) | falls |", "| --- | --- | ---: | ---: | ---: |"]
    lines += [f"| {r['profile']} | {r['row']} | {r['mean_return']:.1f} | {r['mean_distance']:.3f} ({r['min_distance']:.3f}) "
              f"| {r['falls']}/{r['episodes']} |" for r in table]
    return "\n".join(lines) + "\n"


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a training run folder (arrl train --out)")
    p.add_argument("--episodes", type=int, default=10, help="fresh episodes per profile")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="first episode's seed")
    p.add_argument("--out", type=Path, default=Path("out/profiles"), help="folder for table.md, table.csv, profiles.png")
    args = p.parse_args(argv)

    table = evaluate(args.run, args.episodes, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(markdown(table))
    with open(args.out / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(table)
    plot(table, args.out / "profiles.png")
    print(markdown(table))
    print(json.dumps({"out": str(args.out)}))
    return table


if __name__ == "__main__":
    main()
