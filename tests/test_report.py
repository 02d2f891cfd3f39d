"""The report's and the tables' arithmetic on made-up sweeps (no training): the best-so-far band
over seeds that evaluate at different steps, the paper's orderings, Tables I and II's cells, and
the progressive column once `evaluate_run` takes `progressive=`."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from arrl.experiments.sweep import sim2real as sim2real_module
from arrl.experiments.sweep.report import best_so_far_band, orderings, write_report
from arrl.experiments.sweep.results import TrialResult, load_trials
from arrl.experiments.sweep.sim2real import _cell, sim2real


def trial(name, steps, best, method="Vanilla CMAES", family="bb", gait="rose", seed=0) -> TrialResult:
    best = np.asarray(best, float)
    return TrialResult(name=name, method=method, family=family, agent="none", optimiser="cmaes", gait=gait,
                       seed=seed, status="done", run=Path(name), wall_s=1.0, steps=np.asarray(steps, float),
                       best_return=best, mean_return=best, mean_distance=best / 100)


def test_best_so_far_band_holds_each_seed_as_a_step_function():
    a = trial("a", [100, 300], [10, 30])
    b = trial("b", [200, 300], [20, 50])
    steps, mean, low, high = best_so_far_band([a, b])
    assert steps.tolist() == [100, 200, 300]
    assert mean.tolist() == [10, 15, 40]  # at 100 only a has evaluated; at 200 a still holds 10
    assert low.tolist() == [10, 10, 30] and high.tolist() == [10, 20, 50]
    empty = best_so_far_band([trial("c", [], [])])
    assert all(len(x) == 0 for x in empty)


def row(method, gait, best):
    return {"method": method, "gait": gait, "trials": 2, "best_return_mean": best}


def test_orderings_say_which_claims_hold():
    rows = [row("Vanilla SAC", "none", 100), row("Vanilla TD3", "none", 300), row("Vanilla CMAES", "rose", 200),
            row("Vanilla CMAES", "sine", 250), row("Vanilla BO", "rose", 150), row("Vanilla BO", "sine", 400),
            row("TD3+CMAES", "rose", 350), row("TD3+CMAES", "line", 290), row("SAC+BO", "rose", 120)]
    checks = dict(orderings(rows))
    assert checks["SAC below TD3 (Fig. 5)"].startswith("yes")
    assert checks["pure black-box above SAC and below TD3 (Fig. 6)"].startswith("3 of 4")
    assert "Rose is the best gait for 0 of 2 optimisers" in checks["Rose the best gait of pure black-box (Fig. 6)"]
    assert checks["TBPSA and CMAES ahead of BO (Fig. 6)"].startswith("the better of TBPSA/CMAES beats BO on 1 of 2")
    arrl = checks["ARRL above its pure RL in all cases but TD3 with Line (Fig. 7)"]
    assert arrl.startswith("2 of 3") and arrl.endswith("below: TD3+CMAES line")
    assert "Vanilla BO on sine (400.0)" in checks["best overall: TD3+CMAES on Rose, about 4000 (section IV-C)"]


def test_cells_bold_distances_over_one_metre():
    assert _cell(56.87, 1.1) == "56.9 (**1.10 m**)"
    assert _cell(24.1, 0.16) == "24.1 (0.16 m)"
    assert _cell(float("nan"), 0.0) == "-"


def fake_sweep(root: Path) -> Path:
    """A sweep folder as `arrl sweep` leaves it, with made-up evaluations: 2 seeds of 2 methods."""
    trials = {}
    for method, family, agent, optimiser, gait in (("TD3+CMAES", "arrl", "td3", "cmaes", "sine"),
                                                   ("Vanilla TD3", "rl", "td3", "none", None)):
        for seed in (0, 1):
            name = f"{agent}-{optimiser}{'-' + gait if gait else ''}-s{seed}"
            run = root / "trials" / name
            (run / "best").mkdir(parents=True)
            (run / "best" / "theta.json").write_text("{}")
            with open(run / "evals.csv", "w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(["step", "mean_return", "best_return", "mean_distance"])
                writer.writerows([[100, 50 + seed, 50 + seed, 0.5], [200, 40, 50 + seed, 0.4]])
            trials[name] = {"method": method, "family": family, "agent": agent, "optimiser": optimiser,
                            "gait": gait, "seed": seed, "status": "done", "run": f"trials/{name}",
                            "wall_s": 3.0 + seed, "attempts": []}
    (root / "sweep.json").write_text(json.dumps({"trials": trials}))
    return root


def test_report_tables_every_trial_with_the_papers_number(tmp_path):
    written = write_report(fake_sweep(tmp_path / "sweep"), tmp_path / "report")
    with open(written["table_csv"], newline="") as f:
        table = {(r["method"], r["gait"]): r for r in csv.DictReader(f)}
    pure = table[("Vanilla TD3", "none")]
    assert float(pure["best_return_mean"]) == 50.5 and float(pure["best_return_std"]) == pytest.approx(0.7071, 1e-3)
    assert float(pure["distance_mean_m"]) == 0.5  # the distance of the best evaluation, not the last
    assert float(pure["paper_best_return"]) == 2580.14 and table[("TD3+CMAES", "sine")]["paper_best_return"] == ""
    assert float(pure["wall_s_mean"]) == 3.5
    text = Path(written["table_md"]).read_text()
    assert "50.5 ± 0.7" in text and "2580.1" in text


def test_sim2real_fills_the_progressive_table_once_evaluate_run_takes_the_keyword(tmp_path, monkeypatch):
    calls = []

    def evaluate_run(run, profile=None, episodes=5, seed=12345, progressive=False):
        calls.append((Path(run).name, profile, episodes, seed, progressive))
        ret = 200.0 if progressive else 20.0
        return {"trained_on": "nominal", "policy": {"mean_return": ret + int(Path(run).name[-1]),
                                                    "mean_distance": 1.5 if progressive else 0.2, "falls": 1}}

    monkeypatch.setattr("arrl.experiments.evaluate.evaluate_run", evaluate_run)
    assert sim2real_module.progressive_available()
    sweep = fake_sweep(tmp_path / "sweep")
    written = sim2real(sweep, "real_robot", tmp_path / "tables", episodes=2, seed=7)
    assert written["progressive"] == "produced"
    assert sorted(calls) == sorted((t.name, "real_robot", 2, 7, p) for t in load_trials(sweep) for p in (False, True))
    with open(written["table2_progressive_csv"], newline="") as f:
        rows = {(r["method"], r["gait"]): r for r in csv.DictReader(f)}
    arrl = rows[("TD3+CMAES", "sine")]
    assert float(arrl["return_mean"]) == 200.5 and int(arrl["trials"]) == 2
    assert (float(arrl["paper_return"]), float(arrl["paper_distance_m"])) == (89.93, 0.17)
    table2 = Path(written["table2_progressive_md"]).read_text()
    assert "200.5 (**1.50 m**)" in table2 and "89.9 (0.17 m)" in table2
    assert "| Vanilla TD3 | 200.5 (**1.50 m**) | 55.3 (0.03 m) |" in table2  # pure RL: one value for all gaits
    table1 = Path(written["table1_direct_md"]).read_text()
    assert "20.5 (0.20 m)" in table1 and "32.7 (0.35 m)" in table1
    assert "4 of 4 trials return more, 4 walk further" in Path(written["orderings_md"]).read_text()
