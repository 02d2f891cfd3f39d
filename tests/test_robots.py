"""Robots as data: a robot from a folder alone, --robot on every command, and every run, export and
theta' file tied to the robot it was made on."""

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from arrl.cli.main import build_parser, main
from arrl.deploy.spec import DeploySpec
from arrl.experiments.transition import TransitionRunConfig, run_transition
from arrl.robots import DEFAULT_ROBOT, get_robot, robot_names, robot_params

TOY = str(Path(__file__).parent / "data" / "toy_robot")  # the Mini Cheetah with every length x 1.2


def test_shipped_robots_load_with_their_own_names():
    assert DEFAULT_ROBOT in robot_names()
    for name in robot_names():
        assert robot_params(name).name == name
        assert get_robot(name).theta_dir.is_dir()


@pytest.mark.parametrize("to", ["biped", "quad"])
def test_a_robot_from_a_folder_alone_runs_both_transitions(to):
    result = run_transition(TransitionRunConfig(to=to, robot=TOY, seed=0))
    assert result["success"] and result["config"]["robot"] == "toy"
    stance_height = 0.55 if to == "biped" else 0.29  # the Mini Cheetah's
    assert result["final_height"] == pytest.approx(1.2 * stance_height, rel=0.05)


def test_model_of_a_folder_robot_is_its_own(capsys):
    assert main(["model", "--robot", TOY, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    mini = robot_params(DEFAULT_ROBOT)
    assert summary["name"] == "toy"
    assert summary["b"] == pytest.approx(1.2 * mini.thigh_length)
    from arrl.model.kinematics import StandingGeometry

    assert summary["gamma"] == pytest.approx(StandingGeometry.from_params(mini).gamma)  # an angle: scale-free


def test_every_command_takes_robot():
    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    missing = [name for name, sub in commands.items()
               if not any("--robot" in action.option_strings for action in sub._actions)]
    assert not missing and len(commands) >= 20


@pytest.mark.parametrize("argv", [["model"], ["trot", "--seconds", "1"], ["transition"], ["train", "--steps", "10"],
                                  ["demo"], ["rollout"]])
def test_an_unknown_robot_is_refused_in_one_line(argv, capsys):
    assert main([*argv, "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "unknown robot 'no_such_robot'" in err and "mini_cheetah" in err


def test_a_run_and_its_export_record_their_robot_and_refuse_another(exported, tmp_path, capsys):
    run, export = exported
    assert json.loads((run / "config.json").read_text())["robot"] == DEFAULT_ROBOT
    assert json.loads((export / "deploy.json").read_text())["robot"] == DEFAULT_ROBOT
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    for argv in (["train", "--resume", "--out", str(copy)], ["evaluate", "--run", str(copy)],
                 ["export", "--run", str(copy), "--out", str(tmp_path / "export")],
                 ["deploy", str(export)], ["robot-params", str(export), "--out", str(tmp_path / "p.yaml")],
                 ["deployment-table", str(copy)]):
        capsys.readouterr()
        assert main([*argv, "--robot", TOY]) == 2, argv
        errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("arrl: error")]
        expected = "but the run has mini_cheetah" if argv[0] == "train" else "the mini_cheetah, not the toy"
        assert len(errors) == 1 and expected in errors[0], (argv, errors)
    assert not (tmp_path / "export").exists() and not (tmp_path / "p.yaml").exists()


def test_an_export_from_before_robots_were_named_is_the_default_robots(exported):
    data = json.loads((exported[1] / "deploy.json").read_text())
    del data["robot"]
    assert DeploySpec.from_dict(data).robot == DEFAULT_ROBOT
    with pytest.raises(ValueError, match="robot: unknown robot"):
        DeploySpec.from_dict({**data, "robot": "no_such_robot"})


def test_a_theta_file_records_its_robot_and_refuses_another(tmp_path, capsys):
    from arrl.experiments.rollout import params_robot, write_params_file

    shipped = get_robot(DEFAULT_ROBOT).theta_dir / "sine.json"
    assert params_robot(shipped) == DEFAULT_ROBOT  # written before robots were named: the default's
    theta = json.loads(shipped.read_text())["theta"]
    toy_file = write_params_file(tmp_path / "toy.json", "sine", list(theta.values()), robot=TOY)
    assert params_robot(toy_file) == "toy"
    assert main(["rollout", "--params", str(shipped), "--robot", TOY, "--episodes", "1"]) == 2
    assert "the mini_cheetah, not the toy" in capsys.readouterr().err


def test_a_perturbed_copy_keeps_its_robot():
    from arrl.envs.bipedal import BipedalWalkConfig

    mini = robot_params(DEFAULT_ROBOT)
    heavy = dataclasses.replace(mini, body=dataclasses.replace(mini.body, mass=4.0))
    assert BipedalWalkConfig(params=heavy).robot_params.body.mass == 4.0
    with pytest.raises(ValueError, match="params are the mini_cheetah's"):
        BipedalWalkConfig(robot=TOY, params=heavy)


def test_a_sweep_takes_its_robot_and_refuses_a_contradiction(tmp_path):
    from arrl.experiments.sweep.grid import load_spec

    spec = load_spec(str(Path(__file__).parents[1] / "docs" / "results" / "reduced-grid.toml"), robot="go1")
    assert all(spec.trial_overrides(trial)["robot"] == "go1" for trial in spec.trials())
    grid = tmp_path / "grid.toml"
    grid.write_text('grid = "paper"\n[overrides]\nrobot = "mini_cheetah"\n')
    with pytest.raises(ValueError, match="contradicts robot 'go1'"):
        load_spec(str(grid), robot="go1")
