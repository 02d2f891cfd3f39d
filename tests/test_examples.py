"""The scripts of examples/ run as a researcher runs them (a subprocess each), on tiny budgets."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).parents[1] / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def last_json(stdout: str) -> dict:
    """The JSON document the script printed last (pretty-printed over several lines)."""
    start = stdout.rindex("\n{\n") + 1 if "\n{\n" in stdout else stdout.index("{")
    return json.loads(stdout[start:])


def test_train_sb3_trains_ppo_on_the_registered_env_and_saves_it(tmp_path):
    out = tmp_path / "sb3"
    stdout = run_example("train_sb3.py", "--steps", "128", "--episode-steps", "40", "--out", str(out), cwd=tmp_path)
    result = json.loads((out / "result.json").read_text())
    assert result == last_json(stdout)
    assert result["steps"] == 128 and (out / "model.zip").stat().st_size > 0
    # the evaluation episode ran to its 40-step truncation or to a fall, and its terms sum to its return
    assert set(result["reward_terms"]) >= {"height", "distance", "alive"}
    assert sum(result["reward_terms"].values()) == pytest.approx(result["return"])
    from stable_baselines3 import PPO

    model = PPO.load(out / "model.zip", device="cpu")
    assert model.num_timesteps >= 128


def test_evaluate_profiles_tables_every_fixed_profile_of_a_run(tmp_path):
    from arrl.experiments.evaluate import evaluate_run
    from arrl.sim.profiles import evaluation_profiles
    from runs import tiny_ars_run

    run = tiny_ars_run(tmp_path / "run")
    out = tmp_path / "profiles"
    stdout = run_example("evaluate_profiles.py", str(run), "--episodes", "1", "--seed", "7", "--out", str(out),
                         cwd=tmp_path)
    with open(out / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    profiles = evaluation_profiles()
    assert len(profiles) >= 4 and [r["profile"] for r in rows] == [p for p in profiles for _ in range(2)]
    assert [r["row"] for r in rows] == ["policy", "theta_alone"] * len(profiles)
    assert (out / "profiles.png").stat().st_size > 10_000 and "| real_robot | policy |" in stdout
    # the table is arrl evaluate's own figures on the same episodes
    report = evaluate_run(run, profile=profiles[-1], episodes=1, seed=7)
    last = rows[-2]
    assert float(last["mean_distance"]) == pytest.approx(report["policy"]["mean_distance"])
    assert int(last["falls"]) == report["policy"]["falls"]


def test_mode_machine_trots_stands_up_walks_and_goes_back_down(tmp_path):
    stdout = run_example("mode_machine.py", "--trot-distance", "0.2", "--walk-seconds", "1", cwd=tmp_path)
    summary = last_json(stdout)
    assert list(summary["modes"]) == ["trot", "stop", "stand_up", "walk", "down"] and summary["all_succeeded"]
    modes = summary["modes"]
    assert modes["trot"]["distance"] >= 0.2
    assert modes["stand_up"]["final_height"] > 0.5  # on two legs: the bipedal stance stands at 0.55 m
    assert modes["walk"]["seconds"] == pytest.approx(1.0)
    assert summary["final_height"] == pytest.approx(0.29, abs=0.02)  # back on four legs (0.291 m)
    assert [line for line in stdout.splitlines() if line.startswith("-> ")] == [f"-> {m}" for m in modes]
