"""The trainer: every family end to end on tiny budgets, Algorithm 1's bookkeeping, determinism, resume
(TensorBoard included), config validation, and the report of ``arrl train`` (learning curve, best.mp4)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from arrl.learning.config import TrainConfig, applicable
from arrl.learning.presets import resolve_config
from arrl.learning.rundir import RunError
from arrl.learning.checkpoints import Checkpointer
from arrl.learning.evaluation import Evaluator
from arrl.learning.trainer import Trainer
from runs import EPISODE, TINY, tiny  # noqa: F401  (the tiny budget every training test starts from)

def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def deterministic_columns(rows, drop=("steps_per_s",)):
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


FAMILIES = [
    ("td3", "cmaes"), ("td3", "tbpsa"), ("td3", "bo"), ("sac", "cmaes"), ("sac", "tbpsa"), ("sac", "bo"),
    ("td3", "none"), ("sac", "none"),
    ("none", "cmaes"), ("none", "tbpsa"), ("none", "bo"),
]


@pytest.mark.parametrize("agent, optimiser", FAMILIES)
def test_every_family_runs_end_to_end(tmp_path, agent, optimiser):
    config = tiny(agent=agent, optimiser=optimiser, optimiser_budget=6 if optimiser == "bo" else 30)
    summary = Trainer(config, tmp_path / "run", show_progress=False).run()
    run = tmp_path / "run"
    assert summary["main_steps"] >= config.steps or optimiser != "none"
    for name in ("config.json", "episodes.csv", "evals.csv", "optimiser.csv", "summary.json", "best/theta.json"):
        assert (run / name).exists(), name
    assert (run / "best" / "agent.zip").exists() == (agent != "none")
    assert any((run / "tb").iterdir())
    assert read(run / "evals.csv") and read(run / "episodes.csv")


def test_optimiser_told_once_per_h_episodes_with_their_mean(tmp_path):
    Trainer(tiny(agent="td3", optimiser="cmaes", episodes_per_update=3), tmp_path, show_progress=False).run()
    episodes = read(tmp_path / "episodes.csv")
    told = read(tmp_path / "optimiser.csv")
    assert len(told) == len(episodes) // 3
    for i, row in enumerate(told):
        window = episodes[3 * i: 3 * i + 3]
        assert int(row["episode"]) == 3 * (i + 1)
        assert float(row["fitness"]) == pytest.approx(-np.mean([float(r["return"]) for r in window]))
        # theta' is constant within a window and the told one is the window's
        assert {r["theta_omega"] for r in window} == {row["theta_omega"]}


class ActionRecorder(gym.Wrapper):
    """Records the actions the agent sends into the env (real env underneath)."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []
        self.executed = []
        self.settles = []  # the settle ticks of every reset

    def reset(self, **kwargs):
        obs, info = super().reset(**kwargs)
        self.settles.append(info.get("settle_ticks"))
        return obs, info

    def step(self, action):
        from arrl.controllers.base_controller import STATE_JOINT_INDEX

        self.actions.append(np.array(action, dtype=np.float32))
        out = super().step(action)
        self.executed.append(self.env.unwrapped.sim.held_targets()[STATE_JOINT_INDEX])  # the joint targets sent
        return out


def _recording(monkeypatch, method: str, attribute: str) -> dict:
    """Patch Trainer.<method> to wrap the env it builds (``attribute``) in an ActionRecorder."""
    original = getattr(Trainer, method)
    recorder = {}

    def patched(self):
        original(self)
        if attribute == "bb_env":
            recorder["env"] = self.state.bb_env = ActionRecorder(self.state.bb_env)
        else:  # the monitored env inside the DummyVecEnv
            monitor = self.state.vec_env.envs[0]
            recorder["env"] = monitor.env = ActionRecorder(monitor.env)

    monkeypatch.setattr(Trainer, method, patched)
    return recorder


def test_replay_buffer_holds_rl_actions_not_the_executed_sum(tmp_path, monkeypatch):
    recorded = _recording(monkeypatch, "_make_model", "vec_env")
    trainer = Trainer(tiny(agent="td3", optimiser="cmaes", steps=120, eval_every=120, checkpoint_every=120),
                      tmp_path, show_progress=False)
    trainer.run()
    recorder = recorded["env"]
    n = len(recorder.actions)
    stored = trainer.state.model.replay_buffer.actions[:n, 0]
    np.testing.assert_allclose(stored, np.stack(recorder.actions), atol=1e-6)
    executed = np.stack(recorder.executed)
    assert np.abs(executed - np.stack(recorder.actions)).max() > 0.1


def test_pure_rl_runs_with_the_base_controller_off(tmp_path):
    trainer = Trainer(tiny(agent="td3", optimiser="none"), tmp_path, show_progress=False)
    trainer.run()
    env = trainer.state.vec_env.envs[0].unwrapped
    assert env.base_controller_on is False and env.residual_scale == 1.0
    thetas = {tuple(float(r[k]) for k in r if k.startswith("theta_")) for r in read(tmp_path / "episodes.csv")}
    assert len(thetas) == 1 and not read(tmp_path / "optimiser.csv")


def test_pure_black_box_never_calls_an_agent(tmp_path, monkeypatch):
    recorder = _recording(monkeypatch, "_fresh", "bb_env")
    trainer = Trainer(tiny(agent="none", optimiser="cmaes"), tmp_path, show_progress=False)
    trainer.run()
    assert trainer.state.model is None
    assert np.all(np.stack(recorder["env"].actions) == 0)
    episodes, told = read(tmp_path / "episodes.csv"), read(tmp_path / "optimiser.csv")
    assert len(told) == len(episodes)  # H = 1
    assert not (tmp_path / "best" / "agent.zip").exists()


def test_black_box_search_with_spread_resets_a_fall_penalty_and_finalists(tmp_path, monkeypatch):
    from arrl.learning.scheduler import step_fitness

    recorder = _recording(monkeypatch, "_fresh", "bb_env")
    config = tiny(agent="none", optimiser="cmaes", steps=100 * EPISODE, optimiser_budget=4, theta0="middle",
                  bb_resets="spread", episodes_per_update=3, fitness="distance", fall_penalty=100.0, bb_finalists=2)
    trainer = Trainer(config, tmp_path, show_progress=False)
    summary = trainer.run()
    episodes, told = read(tmp_path / "episodes.csv"), read(tmp_path / "optimiser.csv")
    assert len(told) == 4 and len(episodes) == 12  # the budget ends the search, H = 3
    # every candidate's 3 episodes start from settles spread over 1..10 ticks, the same for each
    assert recorder["env"].settles == [1, 6, 10] * 4
    for i, tell in enumerate(told):
        ran = episodes[3 * i: 3 * i + 3]
        expected = step_fitness([float(r["distance"]) for r in ran], [r["terminated"] == "1" for r in ran], 100.0)
        assert float(tell["fitness"]) == pytest.approx(expected)
    record = json.loads((tmp_path / "finalists.json").read_text())
    assert record["resets"] == [1, 6, 10]
    assert [f["fitness"] for f in record["finalists"]] == sorted(float(r["fitness"]) for r in told)[:2]
    key = [(f["settle_sweep"]["falls"] == 0, f["settle_sweep"]["mean_return"]) for f in record["finalists"]]
    assert record["chosen"] == key.index(max(key))
    chosen = record["finalists"][record["chosen"]]["theta"]
    assert summary["final_theta"] == pytest.approx(chosen)
    evaluated = read(tmp_path / "evals.csv")[-1]  # the search's result is the last point of the curve
    assert all(float(evaluated[f"theta_{n}"]) == pytest.approx(v) for n, v in chosen.items())


def test_black_box_search_starts_where_theta0_says(tmp_path):
    from arrl.controllers.base_controller import random_theta, theta_bounds
    from arrl.learning.optimisers import ThetaOptimiser

    given = tuple(random_theta("rose", np.random.default_rng(5)))
    firsts = set()
    for i, (theta0, start) in enumerate((("random", random_theta("rose", np.random.default_rng(0))),
                                         ("middle", None), (given, given))):
        config = tiny(agent="none", optimiser="cmaes", steps=EPISODE, theta0=theta0)
        Trainer(config, tmp_path / str(i), show_progress=False).run()
        first = tuple(float(v) for k, v in read(tmp_path / str(i) / "episodes.csv")[0].items() if k.startswith("theta_"))
        optimiser = ThetaOptimiser("cmaes", *theta_bounds("rose"), config.optimiser_budget, seed=0, theta0=start,
                                   sigma=config.optimiser_sigma)
        assert first == pytest.approx(optimiser.ask())  # the optimiser this start builds
        firsts.add(first)
    assert len(firsts) == 3
    with pytest.raises(ValueError, match="theta0"):
        tiny(agent="none", theta0=(1.0, 2.0))


@pytest.mark.parametrize("agent, optimiser", [("td3", "cmaes"), ("none", "tbpsa")])
def test_same_seed_same_metrics(tmp_path, agent, optimiser):
    runs = []
    for name in ("a", "b"):
        Trainer(tiny(agent=agent, optimiser=optimiser, seed=7), tmp_path / name, show_progress=False).run()
        runs.append([deterministic_columns(read(tmp_path / name / f)) for f in
                     ("episodes.csv", "evals.csv", "optimiser.csv")])
    assert runs[0] == runs[1]


def test_bb_warm_start_then_arrl(tmp_path):
    config = tiny(agent="td3", optimiser="cmaes", bb_warmstart_episodes=4, episodes_per_update=2,
                  optimiser_warmup_episodes=2)
    Trainer(config, tmp_path, show_progress=False).run()
    episodes, told = read(tmp_path / "episodes.csv"), read(tmp_path / "optimiser.csv")
    warm = [r for r in episodes if r["phase"] == "warmstart"]
    assert len(warm) == 4
    assert [int(r["episode"]) for r in told[:4]] == [1, 2, 3, 4]  # one tell per warm-start episode
    # the agent's first 2 episodes hold the best theta' so far, untold; then a tell every H = 2
    assert len(episodes) == 4 + 360 // EPISODE
    assert [int(r["episode"]) for r in told[4:]] == [8, 10]
    best_so_far = min(told[:4], key=lambda r: float(r["fitness"]))
    held = episodes[4]
    assert float(held["theta_omega"]) == pytest.approx(float(best_so_far["theta_omega"]), rel=0.05)


def test_warm_start_finalists_pick_the_most_robust_theta(tmp_path):
    config = tiny(agent="td3", optimiser="cmaes", bb_warmstart_episodes=6, bb_warmstart_finalists=3,
                  optimiser_warmup_episodes=2)
    Trainer(config, tmp_path, show_progress=False).run()
    record = json.loads((tmp_path / "warmstart.json").read_text())
    finalists = record["finalists"]
    told = read(tmp_path / "optimiser.csv")[:6]
    assert [f["fitness"] for f in finalists] == sorted(float(r["fitness"]) for r in told)[:3]
    key = [(f["settle_sweep"]["falls"] == 0, f["settle_sweep"]["mean_return"]) for f in finalists]
    assert all(f["settle_sweep"]["episodes"] == 10 for f in finalists)  # every reset settle, 1 to 10 ticks
    assert record["chosen"] == key.index(max(key))
    first_rl_episode = read(tmp_path / "episodes.csv")[6]
    chosen = finalists[record["chosen"]]["theta"]
    assert all(float(first_rl_episode[f"theta_{n}"]) == pytest.approx(v) for n, v in chosen.items())


def test_evaluate_compares_the_best_policy_with_the_start_and_the_warm_start(tmp_path, capsys):
    from arrl.cli.main import main
    from arrl.experiments.policy import initial_theta

    Trainer(tiny(agent="td3", optimiser="cmaes", bb_warmstart_episodes=4, optimiser_warmup_episodes=2),
            tmp_path, show_progress=False).run()
    assert main(["evaluate", "--run", str(tmp_path), "--episodes", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["policy"]["returns"]) == 2 and isinstance(report["beats_initial_theta"], bool)
    assert report["profile"] == "nominal"
    share = report["residual_share"]
    assert share["return"] == pytest.approx(report["policy"]["mean_return"] - report["theta_alone"]["mean_return"])
    assert main(["evaluate", "--run", str(tmp_path), "--episodes", "2", "--profile", "low_friction", "--json"]) == 0
    on_ice = json.loads(capsys.readouterr().out)
    assert on_ice["profile"] == "low_friction" and on_ice["theta_alone"]["returns"] != report["theta_alone"]["returns"]
    assert on_ice["ground_friction"] == [0.55, 0.55] and report["ground_friction"] == [1.0, 1.0]
    assert on_ice["falls_by_friction"] == {} == report["falls_by_friction"]  # one floor: nothing to break down
    assert main(["evaluate", "--run", str(tmp_path), "--episodes", "3", "--profile", "randomised:0.1", "--json"]) == 0
    drawn = json.loads(capsys.readouterr().out)
    assert len(set(drawn["ground_friction"])) == 3 and all(0.5 <= mu <= 1.1 for mu in drawn["ground_friction"])
    for name in ("policy", "theta_alone"):
        bands = drawn["falls_by_friction"][name]
        assert sum(b["episodes"] for b in bands) == 3 and sum(b["falls"] for b in bands) == drawn[name]["falls"]
    assert main(["evaluate", "--run", str(tmp_path), "--episodes", "3", "--profile", "randomised:0.1"]) == 0
    assert "falls by ground friction" in capsys.readouterr().out
    assert main(["evaluate", "--run", str(tmp_path), "--profile", "mars"]) == 2
    assert "mars" in capsys.readouterr().err
    episodes = read(tmp_path / "episodes.csv")
    assert initial_theta(tmp_path)[1] == pytest.approx(float(episodes[0]["theta_omega"]))
    assert initial_theta(tmp_path, main_phase=True)[1] == pytest.approx(float(episodes[4]["theta_omega"]))


def test_falls_by_friction_counts_each_band_and_leaves_empty_ones_out():
    from arrl.experiments.evaluate import falls_by_friction

    bands = falls_by_friction([True, False, True, True, False], [0.55, 0.59, 0.6, 0.45, 1.7])
    assert bands == [{"low": 0.5, "high": 0.6, "episodes": 3, "falls": 2},  # 0.45: the first band
                     {"low": 0.6, "high": 0.7, "episodes": 1, "falls": 1},
                     {"low": 1.0, "high": None, "episodes": 1, "falls": 0}]
    with pytest.raises(ValueError, match="2 episodes but 1"):
        falls_by_friction([True, False], [0.5])


def _train_cmd(out, config_file, *extra):
    return [sys.executable, "-m", "arrl.cli.main", "train", "--config", str(config_file), "--out", str(out),
            "--no-progress", *extra]


def test_sigkilled_run_resumes_and_matches_an_uninterrupted_one(tmp_path):
    config = {k: v for k, v in TINY.items()}
    # a short warm start (the quick preset, under it, would run 800 episodes), then TD3 over 2 subprocess envs
    config.update(steps=720, eval_every=120, checkpoint_every=120, agent="td3", optimiser="cmaes", seed=3,
                  bb_warmstart_episodes=4, bb_warmstart_finalists=2)
    config_file = tmp_path / "tiny.json"
    config_file.write_text(json.dumps(config))
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_train_cmd(killed, config_file), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((killed / "checkpoints").glob("ckpt-*"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (killed / "checkpoints" / "latest").exists(), "no checkpoint before the kill"
    assert not (killed / "summary.json").exists(), "the run finished before it was killed"
    before = read(killed / "episodes.csv")
    latest = (killed / "checkpoints" / (killed / "checkpoints" / "latest").read_text().strip())
    checkpoint_step = int(latest.name.split("-")[1])
    subprocess.run(_train_cmd(killed, config_file, "--resume"), env=env, check=True, capture_output=True)
    after = read(killed / "episodes.csv")
    kept = [r for r in before if int(r["step"]) <= checkpoint_step]
    assert after[: len(kept)] == kept  # nothing written before the checkpoint was lost
    straight = tmp_path / "straight"
    subprocess.run(_train_cmd(straight, config_file), env=env, check=True, capture_output=True)
    for name in ("episodes.csv", "evals.csv", "optimiser.csv"):
        assert deterministic_columns(read(killed / name)) == deterministic_columns(read(straight / name)), name


def test_invalid_configurations_are_refused():
    with pytest.raises(ValueError, match="trains nothing"):
        TrainConfig(agent="none", optimiser="none")
    with pytest.raises(ValueError):
        TrainConfig(agent="dqn")
    with pytest.raises(ValueError, match="only for cmaes"):
        TrainConfig(optimiser="tbpsa", optimiser_restarts=3)
    with pytest.raises(ValueError, match="env_kwargs must not set profile"):
        TrainConfig(env_kwargs={"profile": "nominal"})
    with pytest.raises(ValueError, match="randomised"):
        TrainConfig(profile="windy")
    with pytest.raises(ValueError):
        TrainConfig(optimiser="adam")
    with pytest.raises(ValueError):
        TrainConfig(steps=0)
    with pytest.raises(ValueError):
        TrainConfig(gait="moonwalk")
    assert resolve_config("quick").bb_warmstart_episodes > 0
    assert resolve_config("paper").steps == 3_000_000


@pytest.mark.parametrize("field, value", [
    ("steps", 0), ("episodes_per_update", 0), ("bb_warmstart_episodes_per_update", 0), ("eval_every", 0),
    ("eval_episodes", 0), ("checkpoint_every", -1), ("n_envs", 0), ("checkpoint_minutes", 0.0),
    ("optimiser_warmup_episodes", -1), ("bb_warmstart_episodes", -1), ("bb_warmstart_finalists", -1),
    ("video_seconds", -1.0), ("residual_scale", -0.2), ("optimiser_sigma", 0.0), ("optimiser_budget", 0),
    ("optimiser_restarts", 0), ("residual_form", "sideways"), ("profile", "windy"), ("eval_profile", "windy"),
    ("bb_warmstart_profile", "windy"), ("bb_finalists", -1), ("fall_penalty", -1.0),
    ("fitness", "speed"), ("bb_resets", "sometimes"), ("theta0", "anywhere"),
])
def test_a_bad_value_is_refused_naming_its_field(field, value):
    with pytest.raises(ValueError, match=field):
        TrainConfig(**{field: value})


@pytest.mark.parametrize("env_kwargs, named", [({"max_stepz": 10}, "max_stepz"), ({"max_steps": 0}, "max_steps")])
def test_bad_env_kwargs_are_refused_before_any_env_is_built(env_kwargs, named):
    with pytest.raises(ValueError, match=f"env_kwargs: .*{named}"):
        TrainConfig(env_kwargs=env_kwargs)


@pytest.mark.parametrize("field, value", [
    ("batch_size", 0), ("buffer_size", -1), ("n_steps", 0), ("n_epochs", 0), ("train_freq", 0), ("gamma", 1.5),
    ("tau", 0.0), ("learning_rate", -1e-3), ("learning_starts", -1), ("net_arch", (64, 0)), ("ent_coef", -0.1),
])
def test_a_bad_rl_value_is_refused_naming_its_field(field, value):
    with pytest.raises(ValueError, match=rf"rl\.(\w+\.)?{field}"):  # rl.batch_size, rl.ppo.n_steps
        TrainConfig(rl={field: value})


def test_cli_refuses_bad_combinations_before_starting(tmp_path, capsys):
    from arrl.cli.main import main

    for argv in (["train", "--agent", "none", "--optimiser", "none"], ["train", "--steps", "0"],
                 ["train", "--agent", "dqn"], ["train", "--gait", "hop"],
                 ["train", "--resume"], ["train", "--config", str(tmp_path / "missing.json")]):
        assert main(argv + ["--out", str(tmp_path / "never")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("arrl: error:") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()


def test_refuses_to_overwrite_a_run(tmp_path):
    Trainer(tiny(agent="none", optimiser="cmaes", steps=60), tmp_path, show_progress=False).run()
    with pytest.raises(RunError, match="already holds a run"):
        Trainer(tiny(agent="none", optimiser="cmaes", steps=60), tmp_path, show_progress=False).run()


def test_actor_burn_in_trains_only_the_critics_first(tmp_path):
    import torch

    trainer = Trainer(tiny(agent="td3", optimiser="cmaes", steps=240, eval_every=120, checkpoint_every=120,
                           rl={"actor_burnin_steps": 120, "learning_starts": 20}), tmp_path, show_progress=False)
    snapshots = []
    original = Evaluator.evaluate

    def evaluate(self):
        snapshots.append((torch.nn.utils.parameters_to_vector(self.model.actor.parameters()).clone(),
                          torch.nn.utils.parameters_to_vector(self.model.critic.parameters()).clone()))
        return original(self)

    Evaluator.evaluate = evaluate
    try:
        trainer.run()
    finally:
        Evaluator.evaluate = original
    (actor_0, critic_0), (actor_1, _) = snapshots[0], snapshots[-1]
    fresh = Trainer(tiny(agent="td3", optimiser="cmaes", steps=1, rl={"learning_starts": 20}), tmp_path / "f",
                    show_progress=False)
    fresh.run_dir.create()
    fresh._fresh()
    fresh._make_model()
    initial_actor = torch.nn.utils.parameters_to_vector(fresh.state.model.actor.parameters())
    initial_critic = torch.nn.utils.parameters_to_vector(fresh.state.model.critic.parameters())
    assert torch.equal(actor_0, initial_actor)  # frozen through the burn-in
    assert not torch.equal(critic_0, initial_critic)  # while the critics learnt
    assert not torch.equal(actor_1, actor_0)  # and the actor learns after it


@pytest.mark.slow
def test_quick_preset_meets_the_walking_targets(tmp_path, capsys):
    """The ARRL issue's targets for one seed (about 30 min on 2 cores), 10 fresh episodes each:
    on randomised:0.1 at most 1 fall and a residual that adds distance or saves falls over its
    theta' alone; on nominal at least 1.5 m in 20 s without a fall."""
    from arrl.cli.main import main

    config = resolve_config("quick", video_seconds=0)
    Trainer(config, tmp_path, show_progress=False).run()
    reports = {}
    for profile in ("randomised:0.1", "nominal"):
        assert main(["evaluate", "--run", str(tmp_path), "--episodes", "10", "--profile", profile, "--json"]) == 0
        reports[profile] = json.loads(capsys.readouterr().out)
    randomised, nominal = reports["randomised:0.1"], reports["nominal"]
    assert randomised["policy"]["falls"] <= 1, randomised["policy"]
    share = randomised["residual_share"]
    assert share["distance"] > 0 or share["falls"] < 0, share
    assert nominal["policy"]["falls"] == 0 and nominal["policy"]["min_distance"] >= 1.5, nominal["policy"]


TINY_OVERRIDES = {  # what a test shrinks of a preset: budgets, episode length, network sizes
    "steps": 240, "eval_every": 120, "checkpoint_every": 120, "eval_episodes": 1, "video_seconds": 0,
    "bb_warmstart_episodes": 2, "bb_warmstart_finalists": 1, "optimiser_warmup_episodes": 1, "optimiser_budget": 8,
    "episodes_per_update": 1, "env_kwargs": {"max_steps": EPISODE},
    "rl": {"learning_starts": 30, "batch_size": 16, "net_arch": (8, 8), "buffer_size": 1000, "n_steps": 32},
}


@pytest.mark.parametrize("preset", ["quick", "paper"])
@pytest.mark.parametrize("agent", ["td3", "sac", "ppo", "ars", "none"])
@pytest.mark.parametrize("optimiser", ["cmaes", "tbpsa", "bo"])
def test_every_optimiser_with_every_agent_runs_under_both_presets(tmp_path, preset, agent, optimiser):
    overrides = {**applicable(TINY_OVERRIDES, agent, optimiser), "n_envs": 1, "agent": agent, "optimiser": optimiser}
    config = resolve_config(preset, **overrides)
    assert config.optimiser_restarts == (PRESET_RESTARTS[preset] if optimiser == "cmaes" else 1)
    summary = Trainer(config, tmp_path, show_progress=False).run()
    assert summary["optimiser_steps"] > 0 and read(tmp_path / "evals.csv")


PRESET_RESTARTS = {"quick": 3, "paper": 1}


def test_parallel_envs_feed_one_agent_and_keep_the_tells_honest(tmp_path):
    config = tiny(agent="ppo", optimiser="cmaes", n_envs=2, steps=480, profile="randomised:0.1",
                  rl={"n_steps": 40, "batch_size": 16})
    summary = Trainer(config, tmp_path, show_progress=False).run()
    assert summary["main_steps"] >= 480
    episodes, told = read(tmp_path / "episodes.csv"), read(tmp_path / "optimiser.csv")
    assert told
    for row in told:  # each tell's returns are those of episodes that ran with the told theta'
        ran = [float(r["return"]) for r in episodes
               if int(r["episode"]) < int(row["episode"]) and r["theta_omega"] == row["theta_omega"]]
        assert len(ran) >= 2 and -float(row["fitness"]) == pytest.approx(np.mean(ran[-2:]))


def test_parallel_envs_same_seed_same_metrics(tmp_path):
    runs = []
    for name in ("a", "b"):
        config = tiny(agent="ppo", optimiser="cmaes", n_envs=2, steps=240, seed=5, rl={"n_steps": 40, "batch_size": 16})
        Trainer(config, tmp_path / name, show_progress=False).run()
        runs.append([deterministic_columns(read(tmp_path / name / f)) for f in ("episodes.csv", "evals.csv")])
    assert runs[0] == runs[1]


def test_policy_mean_fitness_scores_theta_on_the_policys_mean_not_the_training_episodes(tmp_path, monkeypatch):
    from arrl.envs import episodes as episodes_module
    from arrl.envs.episodes import run_episode
    from arrl.learning.callbacks import FITNESS_SEED_OFFSET

    scored = []  # (theta', the model's mean policy, seed, episode) of every fitness episode

    def recording(env, policy=None, seed=None, *args, **kwargs):
        episode = run_episode(env, policy, seed, *args, **kwargs)
        if policy is not None and getattr(policy, "model", None) is not None and seed is not None \
                and seed >= FITNESS_SEED_OFFSET:
            scored.append((env.unwrapped.theta.copy(), policy, seed, episode))
        return episode

    monkeypatch.setattr(episodes_module, "run_episode", recording)  # what run_episodes calls
    config = tiny(agent="ppo", optimiser="cmaes", n_envs=2, steps=480, profile="randomised:0.1",
                  optimiser_warmup_episodes=2, fitness_episodes="policy_mean", rl={"n_steps": 40, "batch_size": 16})
    summary = Trainer(config, tmp_path / "a", show_progress=False).run()
    episodes, told = read(tmp_path / "a" / "episodes.csv"), read(tmp_path / "a" / "optimiser.csv")
    assert told and len(scored) == 2 * len(told)
    assert summary["fitness_env_steps"] == sum(e["steps"] for *_, e in scored)
    # not training data: the training episodes alone fill the RL phase's steps
    assert sum(int(r["length"]) for r in episodes) <= summary["main_steps"]
    for i, row in enumerate(told):
        pair = scored[2 * i: 2 * i + 2]
        # the fitness is the mean return of two episodes of the told theta' under the policy's mean
        assert -float(row["fitness"]) == pytest.approx(np.mean([e["return"] for *_, e in pair]))
        assert all(float(row["theta_omega"]) == pytest.approx(theta[1]) for theta, *_ in pair)
        assert [seed for _, _, seed, _ in pair] == [pair[0][2], pair[0][2] + 1]
        # Algorithm 1's cadence: no tell before H = 2 training episodes followed the hold or the last tell
        assert int(row["episode"]) >= 2 + 2 * (i + 1)
    assert len({seed for _, _, seed, _ in scored}) == len(scored)  # fresh robots for every tell
    # deterministic: the same seed and config tell the same
    Trainer(config, tmp_path / "b", show_progress=False).run()
    assert deterministic_columns(read(tmp_path / "b" / "optimiser.csv")) == deterministic_columns(told)


def test_policy_mean_fitness_needs_an_agent_and_an_optimiser():
    with pytest.raises(ValueError, match="fitness_episodes 'policy_mean' needs an agent and an optimiser"):
        tiny(agent="none", optimiser="cmaes", fitness_episodes="policy_mean")
    with pytest.raises(ValueError, match="fitness_episodes must be one of training, policy_mean"):
        tiny(agent="ppo", optimiser="cmaes", fitness_episodes="mean")


def _stopped_after_checkpoints(config, out, monkeypatch, checkpoints: int = 2) -> None:
    """Run until the given number of checkpoints is written, then stop as Ctrl-C would."""
    original, calls = Checkpointer.save, []

    def checkpoint_then_stop(self):
        path = original(self)
        calls.append(path)
        if len(calls) == checkpoints:
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(Checkpointer, "save", checkpoint_then_stop)
    with pytest.raises(KeyboardInterrupt):
        Trainer(config, out, show_progress=False).run()
    monkeypatch.setattr(Checkpointer, "save", original)


@pytest.mark.parametrize("stop_at", [3, 4])  # in the warm start; right after it, before any RL step
def test_a_run_stopped_in_its_warm_start_resumes_from_a_warm_start_checkpoint(tmp_path, monkeypatch, stop_at):
    config = tiny(agent="ppo", optimiser="cmaes", bb_warmstart_episodes=6, checkpoint_every=2 * EPISODE,
                  eval_every=120, steps=240, rl={"n_steps": 40, "batch_size": 16})
    Trainer(config, tmp_path / "straight", show_progress=False).run()

    _stopped_after_checkpoints(config, tmp_path / "killed", monkeypatch, stop_at)
    episodes = read(tmp_path / "killed" / "episodes.csv")  # checkpoints: step 0, then every 2 episodes or more
    assert 2 * (stop_at - 1) <= len(episodes) <= 6 and {r["phase"] for r in episodes} == {"warmstart"}
    Trainer(config, tmp_path / "killed", resume=True, show_progress=False).run()
    for name in ("episodes.csv", "evals.csv", "optimiser.csv"):
        assert deterministic_columns(read(tmp_path / "killed" / name)) == \
            deterministic_columns(read(tmp_path / "straight" / name)), name


# an ARS iteration: 2 x n_delta candidates of one 60-step episode, 2 at a time (one per env)
AGENT_LOOPS = {"ppo": {"steps": 480, "every": 160, "rl": {"n_steps": 40, "batch_size": 16}},
               "ars": {"steps": 1440, "every": 480, "rl": {"n_delta": 2}},
               # TD3 whose updates run while the envs step: a checkpoint falls between an update's
               # request and its run (arrl.learning.overlap)
               "td3-overlap": {"agent": "td3", "steps": 480, "every": 160,
                               "rl": {"learning_starts": 60, "batch_size": 32, "overlap_updates": True}}}


@pytest.mark.parametrize("agent, fitness_episodes", [("ppo", "training"), ("ppo", "policy_mean"), ("ars", "training"),
                                                     ("ars", "policy_mean"), ("td3-overlap", "training")])
def test_parallel_envs_stopped_mid_training_resume_the_same_trajectory(tmp_path, monkeypatch, fitness_episodes, agent):
    loop = AGENT_LOOPS[agent]
    config = tiny(agent=loop.get("agent", agent), optimiser="cmaes", n_envs=2, steps=loop["steps"], eval_every=loop["every"],
                  checkpoint_every=loop["every"], profile="randomised:0.1", fitness_episodes=fitness_episodes,
                  rl=loop["rl"])
    Trainer(config, tmp_path / "straight", show_progress=False).run()
    _stopped_after_checkpoints(config, tmp_path / "killed", monkeypatch)
    Trainer(config, tmp_path / "killed", resume=True, show_progress=False).run()
    for name in ("episodes.csv", "evals.csv", "optimiser.csv"):
        assert deterministic_columns(read(tmp_path / "killed" / name)) == \
            deterministic_columns(read(tmp_path / "straight" / name)), name


@pytest.mark.parametrize("agent", ["ppo", "ars"])
def test_a_run_extended_by_a_resume_continues_as_one_run_of_the_longer_budget(tmp_path, agent):
    loop = AGENT_LOOPS[agent]
    config = tiny(agent=loop.get("agent", agent), optimiser="cmaes", n_envs=2, steps=2 * loop["steps"], eval_every=loop["every"],
                  checkpoint_every=loop["every"], rl=loop["rl"])
    Trainer(config, tmp_path / "straight", show_progress=False).run()
    Trainer(replace(config, steps=loop["steps"]), tmp_path / "extended", show_progress=False).run()
    Trainer(config, tmp_path / "extended", resume=True, show_progress=False).run()
    for name in ("episodes.csv", "evals.csv", "optimiser.csv"):  # the first run's last evaluation is not repeated
        assert deterministic_columns(read(tmp_path / "extended" / name)) == \
            deterministic_columns(read(tmp_path / "straight" / name)), name


def _scalars(tb: Path) -> dict:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tb))  # honours the SessionLog.START purge a resumed writer records
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


def test_resume_purges_the_tensorboard_events_past_the_checkpoint(tmp_path, monkeypatch):
    config = tiny(agent="none", optimiser="cmaes", steps=360, eval_every=120, checkpoint_every=120)
    Trainer(config, tmp_path / "straight", show_progress=False).run()
    original, calls = Checkpointer.save, []

    def stop_instead_of_the_third_checkpoint(self):  # a run killed with events past its last checkpoint
        calls.append(self.state.counters.env_steps)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(Checkpointer, "save", stop_instead_of_the_third_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        Trainer(config, tmp_path / "killed", show_progress=False).run()
    monkeypatch.setattr(Checkpointer, "save", original)
    stopped = _scalars(tmp_path / "killed" / "tb")
    latest = (tmp_path / "killed" / "checkpoints" / "latest").read_text().strip()
    checkpoint_step = int(latest.split("-")[1])
    assert max(s for points in stopped.values() for s, _ in points) > checkpoint_step  # events to purge
    Trainer(config, tmp_path / "killed", resume=True, show_progress=False).run()
    resumed, straight = _scalars(tmp_path / "killed" / "tb"), _scalars(tmp_path / "straight" / "tb")
    assert set(resumed) == set(straight)
    for tag, points in resumed.items():
        steps = [s for s, _ in points]
        assert steps == [s for s, _ in straight[tag]], tag  # each event once: none doubled, none lost
        if not tag.startswith("speed/"):  # wall-time figures differ; the rest is the same trajectory
            assert [v for _, v in points] == [v for _, v in straight[tag]], tag


SINE = (0.481, 13.5, 0.02, 0.002, 0.0, 0.0, 0.046)  # a walking Sine theta' (found by CMA)


def _frames(video: Path) -> np.ndarray:
    import imageio.v2 as iio

    with iio.get_reader(video) as reader:
        return np.array([frame for frame in reader])


def test_record_video_renders_one_episode_at_its_pace(tmp_path):
    from arrl.envs.bipedal import BipedalWalkEnv
    from arrl.experiments.training import record_video

    env = BipedalWalkEnv(gait="sine", theta=SINE, max_steps=12)
    result = record_video(env, None, tmp_path / "walk.mp4", seconds=0.24, seed=0, fps=25)
    frames = _frames(tmp_path / "walk.mp4")  # software GL here: each frame costs about 0.25 s
    assert result["episodes"] == 1 and result["falls"] == 0 and result["steps"] == [12]
    assert len(frames) == 6  # 0.24 s at 25 fps: every second 50 Hz step, played back in real time
    assert frames.std() > 0 and np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5  # the robot, moving


def test_record_video_lasts_the_seconds_asked_for(tmp_path):
    from arrl.envs.bipedal import BipedalWalkEnv
    from arrl.experiments.training import record_video

    env = BipedalWalkEnv(gait="sine", theta=SINE, max_steps=12)
    record_video(env, None, tmp_path / "walk.mp4", seconds=0.08, seed=0, fps=25)
    assert len(_frames(tmp_path / "walk.mp4")) == 2  # 0.08 s at 25 fps, of a 0.24 s episode


def test_train_and_report_films_the_best_policy(tmp_path, monkeypatch):
    from arrl.controllers.base_controller import THETA_NAMES
    from arrl.experiments import training
    from arrl.experiments.training import train_and_report

    loaded = []
    load_best = training.load_best
    monkeypatch.setattr(training, "load_best", lambda *a, **k: loaded.append(load_best(*a, **k)) or loaded[-1])
    run = tmp_path / "run"
    summary = train_and_report(tiny(agent="td3", optimiser="cmaes", steps=80, eval_every=40, checkpoint_every=40,
                                    video_seconds=0.4, env_kwargs={"max_steps": 20}, rl={"learning_starts": 20}),
                               run, show_progress=False)
    assert "video_error" not in summary and summary["video"] == str(run / "best.mp4")
    assert Path(summary["learning_curve"]).stat().st_size > 10_000
    (config, env, policy), = loaded  # the run's best theta' and agent, on the nominal robot
    assert policy is not None and env.unwrapped.config.profile == "nominal"
    saved = json.loads((run / "best" / "theta.json").read_text())["theta"]
    np.testing.assert_allclose(env.unwrapped.theta, [saved[n] for n in THETA_NAMES])
    frames = _frames(run / "best.mp4")
    assert 7 <= len(frames) <= 13 and frames.std() > 0  # one 20-step (0.4 s) episode at 30 fps
