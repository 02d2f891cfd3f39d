"""The full multi-modal run: trot, stop, stand up, walk on two legs, go back down, trot on."""

import json

import pytest

from arrl.experiments.demo import DEFAULT_THETA_FILE, DemoConfig, MODES, run_demo


def test_shipped_default_was_made_by_a_project_command():
    saved = json.loads(DEFAULT_THETA_FILE.read_text())
    assert saved["search"]["command"].startswith("arrl gait-search")
    assert saved["rollout"]["falls"] == 0


@pytest.mark.parametrize("seeds", [(0,), pytest.param(range(5), marks=pytest.mark.integration)], ids=["seed0", "5seeds"])
def test_demo_completes_every_phase_on_every_seed(seeds):
    """The full demo (20 s on two legs): seed 0 in the default suite, seeds 0-4 in the integration one."""
    results = [run_demo(DemoConfig(seed=seed)) for seed in seeds]
    for result in results:
        print({name: phase["success"] for name, phase in result["phases"].items()})
    assert all(r["success"] for r in results)
    for result in results:
        assert list(result["phases"]) == list(MODES)
        assert result["phases"]["trot"]["distance"] >= 1.0
        assert result["phases"]["walk"]["seconds"] == pytest.approx(20.0) or not result["success"]


def test_the_demo_moves_in_the_gaits_it_is_given():
    """Trot, then bound (a change in motion), stop through the gallop, up, walk, down, gallop away."""
    result = run_demo(DemoConfig(seed=0, walk_seconds=2.0, gait_changes=((1.2, "bound"),), trot_on_gait="gallop"))
    assert result["success"], {name: phase["success"] for name, phase in result["phases"].items()}
    assert result["phases"]["trot"]["gaits"] == ["trot", "bound"] and result["phases"]["trot"]["distance"] >= 1.0
    assert result["phases"]["trot_on"]["gaits"] == ["gallop"] and result["phases"]["trot_on"]["distance"] > 0.8
    with pytest.raises(ValueError, match="outside the first trot"):
        DemoConfig(gait_changes=((9.0, "bound"),))
    with pytest.raises(ValueError, match="unknown gait 'hop'"):
        DemoConfig(trot_on_gait="hop")


def test_the_fast_transitions_switch_in_motion():
    """Up straight from the trot (no stop), down straight from walking, in seconds, not the paper's 11.9 and 15.1."""
    result = run_demo(DemoConfig(seed=0, walk_seconds=2.0, trot_on_seconds=1.0, transition="fast"))
    phases = result["phases"]
    assert result["success"], {name: phase["success"] for name, phase in phases.items()}
    assert list(phases) == ["trot", "to_biped", "walk", "to_quad", "trot_on"]
    assert phases["to_biped"]["duration"] < 3.0 and phases["to_quad"]["seconds"] < 3.5
    with pytest.raises(ValueError, match="transition must be one of paper, fast"):
        DemoConfig(transition="slow")


def test_demo_writes_its_timeline_figure(tmp_path):
    figure = tmp_path / "timeline.png"
    result = run_demo(DemoConfig(seed=0, walk_seconds=2.0), figure=figure)
    assert result["phases"]["walk"]["seconds"] == pytest.approx(2.0)
    assert figure.stat().st_size > 10_000


@pytest.mark.slow
def test_demo_video(tmp_path):
    video = tmp_path / "demo.mp4"
    run_demo(DemoConfig(seed=0, walk_seconds=2.0, trot_on_seconds=1.0), video=video)
    assert video.stat().st_size > 50_000


def test_cli_demo_refuses_bad_arguments(capsys, tmp_path):
    from arrl.cli.main import main

    assert main(["demo", "--video", str(tmp_path / "x.avi")]) == 2
    assert main(["demo", "--params", str(tmp_path / "missing.json")]) == 2
    assert main(["demo", "--walk-seconds", "-1"]) == 2
    err = capsys.readouterr().err
    assert all(line.startswith("arrl: error:") for line in err.strip().splitlines())


def test_cli_demo_walks_with_a_trained_run(tmp_path, capsys, monkeypatch):
    """The main job's path: ``arrl train``'s run folder, then ``arrl demo --policy RUN``."""
    from arrl.cli.main import main
    from arrl.envs import episodes
    from arrl.experiments import policy as policy_module
    from arrl.learning.config import TrainConfig
    from arrl.learning.trainer import Trainer

    run = tmp_path / "run"
    Trainer(TrainConfig(agent="td3", optimiser="cmaes", gait="sine", steps=120, eval_every=60, checkpoint_every=60,
                        eval_episodes=1, episodes_per_update=2, optimiser_warmup_episodes=0, optimiser_budget=30,
                        video_seconds=0, rl={"learning_starts": 60, "batch_size": 16, "net_arch": (8, 8)},
                        env_kwargs={"max_steps": 60}), run, show_progress=False).run()
    observations = []
    sb3_policy = episodes.sb3_policy

    def watched(model, **kwargs):  # the run's agent, counting the observations it acts on
        act = sb3_policy(model, **kwargs)
        return lambda obs: observations.append(obs) or act(obs)

    monkeypatch.setattr(policy_module, "sb3_policy", watched)  # where the demo's walker looks it up
    code = main(["demo", "--policy", str(run), "--walk-seconds", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    print({name: phase["success"] for name, phase in result["phases"].items()})
    assert result["walker"] == {"source": str(run), "family": "arrl", "gait": "sine"}
    assert list(result["phases"]) == list(MODES) and result["phases"]["walk"]["seconds"] == pytest.approx(1.0)
    # it drove every walk step (1 s) and every step of the graceful stop (2 s), as its residual fades
    assert len(observations) == 50 + 100 and all(obs.shape == (14,) for obs in observations)
    assert code == 0 and result["success"]
