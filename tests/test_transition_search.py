"""The transition-schedule search (``arrl transition-search``) and the Go1's searched transitions."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from arrl.cli.main import main
from arrl.experiments.transition import TransitionRunConfig, run_transition
from arrl.experiments.transition_search import (
    FieldBounds,
    Scorer,
    TransitionSearchConfig,
    checkpoint_path,
    run_transition_search,
)
from arrl.robots import get_robot
from arrl.robots.go1 import robot as go1_robot


def test_a_tiny_search_writes_its_file_with_the_command(tmp_path, capsys):
    out = tmp_path / "schedule.json"
    argv = ["transition-search", "--robot", "go1", "--to", "biped", "--field", "hands_back_ramp_s=2.0:2.6",
            "--budget", "2", "--draws", "0", "--out", str(out), "--json"]
    assert main(argv) == 0
    record = json.loads(out.read_text())
    assert record["command"].startswith("arrl transition-search --robot go1 --to biped")
    assert f"--out {out}" in record["command"] and "--budget 2" in record["command"]
    assert set(record["transition"]) == {"hands_back_ramp_s"}
    assert 2.0 <= record["transition"]["hands_back_ramp_s"] <= 2.6
    assert record["figures"]["nominal to biped"]["runs"] == 1 and record["candidates"] == 2
    assert "2/2" in capsys.readouterr().err  # progress lines on stderr


@pytest.mark.parametrize("field, problem", [
    ("squat_knee=1.0:0.9", "low < high"), ("not_a_field=0:1", "cannot search"), ("kp=1:2", "cannot search"),
    ("squat_knee", "NAME=LOW:HIGH"), ("squat_knee=a:b", "NAME=LOW:HIGH")])
def test_bad_bounds_are_refused_in_one_line(field, problem, capsys):
    assert main(["transition-search", "--robot", "go1", "--field", field, "--out", "x.json"]) == 2
    err = capsys.readouterr().err
    assert problem in err and err.count("\n") == 1


def test_the_search_config_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="at least one"):
        TransitionSearchConfig(robot="go1")
    with pytest.raises(ValueError, match="twice"):
        TransitionSearchConfig(robot="go1", fields=(FieldBounds("k_start", 0.4, 0.5),) * 2)
    with pytest.raises(ValueError, match="below one failed run"):
        TransitionSearchConfig(robot="go1", fields=(FieldBounds("k_start", 0.4, 0.5),), duration_weight=1.0)


def test_a_success_over_max_seconds_counts_as_failing_by_its_excess():
    def run(duration, success=True):
        return {"success": success, "phases_met": 4 if success else 2, "phases": 4, "duration": duration,
                "min_com_margin": 0.05}

    fields = (FieldBounds("k_start", 0.4, 0.5),)
    free = TransitionSearchConfig(robot="go1", fields=fields, duration_weight=0.01, margin_weight=0.0)
    held = replace(free, max_seconds=3.0)
    runs = [run(2.5), run(3.25), run(4.5), run(2.0, success=False)]
    # 0.5 of a failed run for the half-way failure; 0.25 s over, then a whole failed run for 1.5 s over
    assert free.fitness(runs) == pytest.approx(0.5 + 0.01 * 3.0625)
    assert held.fitness(runs) == pytest.approx(0.5 + 0.25 + 1.0 + 0.01 * 3.0625)
    assert held.fitness([run(2.9)]) == free.fitness([run(2.9)])
    assert "--max-seconds 3" in held.command("x.json") and "--max-seconds" not in free.command("x.json")
    with pytest.raises(ValueError, match="max_seconds"):
        replace(free, max_seconds=0.0)


def test_the_go1_ships_the_searched_schedule():
    shipped = json.loads((Path(go1_robot.__file__).parent / "transition.json").read_text())
    assert shipped["command"].startswith("arrl transition-search --robot go1")
    config = get_robot("go1").transition
    assert all(getattr(config, name) == value for name, value in shipped["transition"].items())


@pytest.mark.parametrize("to", ["biped", "quad"])
def test_the_go1_stands_up_and_gets_down_on_nominal_seed_0(to):
    result = run_transition(TransitionRunConfig(to=to, robot="go1", seed=0))
    assert result["success"], [(p["name"], p["met"]) for p in result["phases"]]
    assert result["min_com_margin"] > 0.01


def test_a_killed_search_resumes_to_the_record_of_one_never_stopped(tmp_path, monkeypatch, capsys):
    def argv(out, *more):
        return ["transition-search", "--robot", "go1", "--to", "biped", "--field", "hands_back_ramp_s=2.0:2.6",
                "--budget", "3", "--draws", "0", "--out", str(out), "--json", *more]

    whole, killed = tmp_path / "whole.json", tmp_path / "killed.json"
    assert main(argv(whole)) == 0 and not checkpoint_path(whole).exists()  # removed at the end
    scored, runs = [], Scorer.runs

    def dies_on_the_third_candidate(self, transition, *args, **kwargs):
        scored.append(transition)
        if len(scored) == 3:
            raise KeyboardInterrupt
        return runs(self, transition, *args, **kwargs)

    config = TransitionSearchConfig(robot="go1", to="biped", fields=(FieldBounds("hands_back_ramp_s", 2.0, 2.6),),
                                    budget=3, draws=0)
    with monkeypatch.context() as patch:
        patch.setattr(Scorer, "runs", dies_on_the_third_candidate)
        with pytest.raises(KeyboardInterrupt):
            run_transition_search(config, killed, progress=False)
    assert checkpoint_path(killed).exists() and not killed.exists()
    capsys.readouterr()
    assert main(argv(killed)) == 2  # a checkpoint is not overwritten unasked
    assert "--resume continues it" in capsys.readouterr().err
    assert main(argv(killed, "--resume")) == 0
    assert "resuming after candidate 2" in capsys.readouterr().err
    a, b = json.loads(whole.read_text()), json.loads(killed.read_text())
    assert a["history"] == b["history"] and a["transition"] == b["transition"] and a["fitness"] == b["fitness"]
    assert not checkpoint_path(killed).exists()
    assert main(argv(tmp_path / "none.json", "--resume")) == 2  # nothing to resume
