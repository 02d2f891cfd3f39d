"""Base-controller rollouts, the theta' parameter file, the gait search, and the shipped theta' walking."""

import json
import shlex
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.controllers.base_controller import THETA_NAMES
from arrl.experiments.gait_search import GaitSearchConfig, run_gait_search
from arrl.experiments.rollout import RolloutConfig, read_params_file, run_rollout, write_params_file
from arrl.learning.evaluation import spread_settles

THETA_DIR = Path(__file__).resolve().parents[1] / "robots" / "mini_cheetah" / "theta"
SINE = dict(zip(THETA_NAMES, (0.481, 13.5, 0.02, 0.002, 0.0, 0.0, 0.046)))


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("gait", ["sine", "rose", "triangle"])
def test_shipped_theta_walks_forward_from_every_reset(gait, capsys):
    code, out, _ = run_cli(capsys, "rollout", "--params", str(THETA_DIR / f"{gait}.json"), "--settle-sweep", "--json")
    assert code == 0
    result = json.loads(out)
    print(f"{gait}: return {result['mean_return']:.1f}, distance {result['mean_distance']:.3f} m "
          f"(min {min(result['distances']):.3f}), steps {result['steps']}")
    assert result["gait"] == gait and result["episodes"] == 10 and result["falls"] == 0
    assert result["steps"] == [1000] * 10  # 20 s from each of the 10 reset settles
    assert min(result["distances"]) > 0.1
    # the Mini Cheetah's gaits stand on their sticks and drag them: about a third of the stride
    stride = result["stride"]
    assert stride["distance"] == pytest.approx(sum(result["distances"]))
    assert 0.2 < stride["delivered"] < 0.5 and stride["stance"]["stick"] > 0.7 and stride["swing"]["stick"] > 0.2


def test_the_go1_walks_its_commanded_stride_on_its_feet(capsys):
    code, out, _ = run_cli(capsys, "rollout", "--robot", "go1", "--params",
                           str(THETA_DIR.parents[1] / "go1" / "theta" / "sine.json"), "--episodes", "2", "--json")
    stride = json.loads(out)["stride"]
    assert code == 0 and stride["delivered"] > 0.85 and stride["stance"]["foot"] > 0.95 and stride["stance"]["stick"] < 0.5


def test_ptfe_sticks_walk_the_stride_the_mini_cheetahs_drag_away(capsys):
    code, out, _ = run_cli(capsys, "rollout", "--robot", "mini_cheetah_ptfe", "--params",
                           str(THETA_DIR.parents[1] / "mini_cheetah_ptfe" / "theta" / "sine.json"), "--episodes", "2", "--json")
    result = json.loads(out)
    stride = result["stride"]
    # its sticks touch in swing as the Mini Cheetah's do, but slide: the whole stride is walked
    assert code == 0 and result["falls"] == 0 and min(result["distances"]) > 1.5
    assert stride["delivered"] > 0.9 and stride["swing"]["stick"] > 0.2 and stride["stance"]["stick"] > 0.7


def test_params_file_round_trip_and_extra_keys(tmp_path):
    path = write_params_file(tmp_path / "p.json", "sine", SINE, search={"command": "arrl gait-search ..."})
    gait, theta = read_params_file(path)
    assert gait == "sine"
    np.testing.assert_allclose(theta, list(SINE.values()))
    assert json.loads(path.read_text())["search"]["command"].startswith("arrl")


@pytest.mark.parametrize("body, message", [
    ("not json", "not JSON"),
    ('{"theta": {}}', "'gait'"),
    ('{"gait": "hop", "theta": {}}', "unknown gait"),
    ('{"gait": "sine", "theta": {"omega": 1}}', "missing"),
    ('{"gait": "sine", "theta": ' + json.dumps({**SINE, "Kpp": 0.5}) + "}", "out of range"),
    ('{"gait": "sine", "theta": ' + json.dumps({**SINE, "omega": "fast"}) + "}", "must be 7 numbers"),
])
def test_bad_params_file_is_one_line_exit_2(tmp_path, capsys, body, message):
    path = tmp_path / "bad.json"
    path.write_text(body)
    code, _, err = run_cli(capsys, "rollout", "--params", str(path), "--episodes", "1")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ValueError, match=message):
        read_params_file(path)


def test_rollout_cli_argument_errors(tmp_path, capsys):
    assert run_cli(capsys, "rollout", "--params", str(tmp_path / "none.json"))[0] == 2
    assert run_cli(capsys, "rollout", "--gait", "sine", "--episodes", "0")[0] == 2
    assert run_cli(capsys, "rollout", "--random", "--params", "x.json")[0] == 2
    path = write_params_file(tmp_path / "p.json", "sine", SINE)
    code, _, err = run_cli(capsys, "rollout", "--gait", "rose", "--params", str(path))
    assert code == 2 and "disagrees" in err
    assert run_cli(capsys, "rollout", "--video", str(tmp_path / "v.gif"))[0] == 2


def test_rollout_reports_the_reward_terms_and_is_deterministic():
    config = RolloutConfig(gait="sine", theta=tuple(SINE.values()), episodes=2, seed=4, env_kwargs={"max_steps": 100})
    first, second = run_rollout(config), run_rollout(config)
    assert first["returns"] == second["returns"] and first["distances"] == second["distances"]
    assert first["steps"] == [100, 100] and first["falls"] == 0
    assert sum(first["reward_terms"].values()) == pytest.approx(first["mean_return"])
    assert first["mean_return"] == pytest.approx(np.mean(first["returns"]))


def test_settle_sweep_runs_one_episode_per_reset_settle():
    result = run_rollout(RolloutConfig(gait="sine", theta=tuple(SINE.values()), settle_sweep=True,
                                       env_kwargs={"max_steps": 3, "settle_ticks": (2, 5)}))
    assert result["episodes"] == 4 and result["steps"] == [3] * 4
    assert len(set(result["returns"])) > 1


def test_search_spreads_its_resets_over_the_settle_range():
    assert spread_settles(range(1, 11), 2) == [1, 10]
    assert spread_settles(range(1, 11), 3) == [1, 6, 10]
    assert spread_settles(range(1, 11), 30) == list(range(1, 11))


def test_random_theta_rollout_uses_the_seed():
    a = run_rollout(RolloutConfig(gait="rose", random_theta=True, episodes=1, seed=1, env_kwargs={"max_steps": 5}))
    b = run_rollout(RolloutConfig(gait="rose", random_theta=True, episodes=1, seed=2, env_kwargs={"max_steps": 5}))
    assert a["theta"] != b["theta"]
    with pytest.raises(ValueError, match="not both"):
        RolloutConfig(theta=tuple(SINE.values()), random_theta=True)


def test_rollout_video_is_written(tmp_path):
    out = tmp_path / "walk.mp4"
    run_rollout(RolloutConfig(gait="sine", theta=tuple(SINE.values()), episodes=1, video=str(out),
                              env_kwargs={"max_steps": 20}))
    assert out.stat().st_size > 1000


def test_gait_search_improves_on_nothing_and_is_deterministic():
    config = GaitSearchConfig(gait="sine", budget=4, seed=0, finalists=2, verify_episodes=1,
                              env_kwargs={"max_steps": 50})
    first, second = run_gait_search(config), run_gait_search(config)
    assert first["theta"] == second["theta"] and first["best_fitness"] == second["best_fitness"]
    assert first["best_fitness"] == min(h["fitness"] for h in first["history"])
    assert first["candidates"] == 4 and first["rollout"]["episodes"] == 1
    # the 2 best candidates, each run once from every reset settle: the one that never fell with the
    # best return wins; with this seed that is the runner-up of the search, not its best
    ranked = sorted(first["history"], key=lambda h: h["fitness"])[:2]
    sweeps = [run_rollout(RolloutConfig(gait="sine", theta=tuple(h["theta"].values()), settle_sweep=True, seed=0,
                                        env_kwargs={"max_steps": 50})) for h in ranked]
    assert [s["falls"] for s in sweeps] == [0, 0] and sweeps[1]["mean_return"] > sweeps[0]["mean_return"]
    assert first["finalist_rank"] == 1 and first["theta"] == ranked[1]["theta"]
    assert first["settle_sweep"]["mean_return"] == pytest.approx(sweeps[1]["mean_return"])
    assert first["fitness"] == ranked[1]["fitness"] > first["best_fitness"]


def test_gait_search_cli_writes_a_params_file_with_its_command(tmp_path, capsys, monkeypatch):
    import arrl.learning.progress

    monkeypatch.setattr(arrl.learning.progress, "PLAIN_LINE_EVERY_S", 0.0)  # a line per episode
    out = tmp_path / "found.json"
    run = tmp_path / "search-run"
    code, stdout, stderr = run_cli(capsys, "gait-search", "--gait", "rose", "--budget", "2", "--seed", "1",
                                   "--finalists", "1", "--verify-episodes", "1", "--out", str(out), "--run-dir",
                                   str(run), "--json")
    assert code == 0
    assert json.loads(stdout)["theta"]  # --json: stdout is the result alone, progress goes to stderr
    assert any(line.startswith("bb ") and " steps " in line for line in stderr.splitlines()), stderr
    body = json.loads(out.read_text())
    assert body["search"]["command"].startswith("arrl gait-search --gait rose --budget 2 --seed 1")
    # the search is a pure black-box training run: its folder, as arrl train --agent none writes it
    assert body["search"]["run_dir"] == str(run)
    assert json.loads((run / "config.json").read_text())["agent"] == "none"
    finalists = json.loads((run / "finalists.json").read_text())
    assert finalists["finalists"][finalists["chosen"]]["theta"] == body["theta"]
    assert len((run / "optimiser.csv").read_text().splitlines()) == 1 + 2
    assert run_cli(capsys, "gait-search", "--gait", "rose", "--budget", "2", "--out", str(out), "--run-dir",
                   str(run))[0] == 2  # that folder holds a run
    assert read_params_file(out)[0] == "rose"
    assert run_cli(capsys, "gait-search", "--gait", "none", "--out", str(out))[0] == 2
    assert run_cli(capsys, "gait-search", "--gait", "sine", "--out", str(tmp_path / "x.txt"))[0] == 2


@pytest.mark.slow
def test_the_shipped_sine_theta_is_what_its_recorded_command_finds(tmp_path, capsys):
    shipped = json.loads((THETA_DIR / "sine.json").read_text())
    argv = shlex.split(shipped["search"]["command"])
    assert argv[:2] == ["arrl", "gait-search"] and argv[-2] == "--out"
    out = tmp_path / "sine.json"  # not over the shipped file
    assert run_cli(capsys, *argv[1:-1], str(out), "--json")[0] == 0
    found = json.loads(out.read_text())
    assert found["theta"] == shipped["theta"]
    # the same search path; the episodes' returns have moved in the 7th digit since the file was made
    assert found["search"]["fitness_of_chosen"] == pytest.approx(shipped["search"]["fitness_of_chosen"], rel=1e-6)


def test_action_noise_is_reproducible_and_costs_the_gait():
    theta = tuple(SINE.values())
    quiet = run_rollout(RolloutConfig(gait="sine", theta=theta, episodes=2, env_kwargs={"max_steps": 150}))
    noisy = [run_rollout(RolloutConfig(gait="sine", theta=theta, episodes=2, action_noise=0.8,
                                       env_kwargs={"max_steps": 150})) for _ in range(2)]
    assert noisy[0]["returns"] == noisy[1]["returns"]
    assert noisy[0]["returns"] != quiet["returns"]
    with pytest.raises(ValueError):
        RolloutConfig(action_noise=-0.1)


@pytest.mark.parametrize("kind", ["gaussian", "ou", "uniform"])
def test_action_noise_kinds_have_their_std_and_ou_is_correlated(kind):
    from arrl.experiments.rollout import _ActionNoise

    noise = _ActionNoise(kind, 0.1, 8, 0.02, 0.2, np.random.default_rng(0))
    draws = np.array([noise() for _ in range(20_000)])
    assert draws.std() == pytest.approx(0.1, rel=0.05)
    lag1 = np.corrcoef(draws[:-1, 0], draws[1:, 0])[0, 1]
    if kind == "ou":
        assert lag1 == pytest.approx(1 - 0.02 / 0.2, abs=0.03)  # correlated over 0.2 s
    else:
        assert abs(lag1) < 0.03
    if kind == "uniform":
        assert np.abs(draws).max() <= 0.1 * np.sqrt(3)
    noise.reset()
    if kind == "ou":
        assert not noise.x.any()


def test_a_noisy_rollout_repeats_from_its_seed():
    config = RolloutConfig(gait="sine", episodes=2, action_noise=0.1, action_noise_kind="ou", env_kwargs={"max_steps": 80})
    assert run_rollout(config)["mean_return"] == run_rollout(config)["mean_return"]
    with pytest.raises(ValueError, match="action_noise_kind"):
        RolloutConfig(action_noise_kind="pink")
