"""Transitions from motion: a robot's named schedules (``--transition paper|fast``), the parts the
fast one is made of, and ``arrl transition-trials``."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.experiments.transition_trials import TransitionTrialsConfig, motion_walker, run_once, run_trials
from arrl.model.builder import ModelOptions
from arrl.modes.progressive import DeploymentSchedule
from arrl.modes.transition import TransitionConfig
from arrl.robots import get_robot, robot_params
from arrl.robots.mini_cheetah import robot as mini_cheetah_robot
from arrl.sim.sim_robot import SimRobot

# s: the fast schedule's way up from a trot and way down from walking on the nominal robot, seed 0
# (docs/results/demo.md), with room for another machine's last digits
FAST_UP_S, FAST_DOWN_S = 2.5, 3.0  # measured 2.33 and 2.87


def test_a_graceful_stop_takes_the_time_asked_and_the_next_episode_its_own():
    schedule = DeploymentSchedule(None, 0.02, stop_seconds=2.0)
    schedule.stop(0.5)
    for _ in range(25):
        assert not schedule.stopped
        schedule.update(0.0, 0.0)
    assert schedule.stopped and schedule.weights.as_tuple() == (0.0, 0.0, 0.0)
    schedule.reset()
    assert schedule.stop_steps == 100  # its own 2 s again
    with pytest.raises(ValueError, match="positive"):
        schedule.stop(0.0)


def test_one_stick_down_lets_an_asymmetric_robot_stand_up_where_two_do_not():
    """Draw 0 of randomised:0.1 ends hands_back with one stick a hair above the floor."""
    robot = SimRobot(robot_params("mini_cheetah"), ModelOptions(), "randomised:0.1")
    paper = TransitionConfig()
    both = run_once(robot, "biped", 0, paper)
    assert not both["success"] and both["failed_phase"] == "hands_back"
    one = run_once(robot, "biped", 0, replace(paper, squat_sticks=1))
    assert both["duration"] == pytest.approx(7.0)  # fold, kneel and hands_back: 2.2 + 2.2 + 2.6 s
    assert one["success"] and one["duration"] == pytest.approx(11.9)  # the paper schedule's whole stand-up
    with pytest.raises(ValueError, match="squat_sticks"):
        TransitionConfig(squat_sticks=3)


def test_a_stick_press_finishes_the_squat_an_encoder_offset_left_unfinished():
    """Draw 1001 of real_robot: without the press both sticks end hands_back above the floor."""
    robot = SimRobot(robot_params("mini_cheetah"), ModelOptions(), "real_robot")
    fast = get_robot("mini_cheetah").transition_named("fast")
    assert fast.toe_press < 0  # toward the sticks
    pressed = run_once(robot, "biped", 1001, fast, start="motion")
    unpressed = run_once(robot, "biped", 1001, replace(fast, toe_press=0.0), start="motion")
    assert not unpressed["success"] and unpressed["failed_phase"] == "hands_back"
    assert pressed["success"] and pressed["duration"] < 3.0
    with pytest.raises(ValueError, match="toe_press"):
        TransitionConfig(toe_press=-0.2)


def test_the_fast_way_down_rests_on_its_toes_or_sticks_instead_of_waiting_for_both():
    """Draw 1012 of randomised:0.1 stops from walking leaning forward, its toes off the floor."""
    robot = SimRobot(robot_params("mini_cheetah"), ModelOptions(), "randomised:0.1")
    fast = get_robot("mini_cheetah").transition_named("fast")
    walker, _, _ = motion_walker("mini_cheetah", "motion", "quad")
    assert fast.stop_on_toes_or_sticks and not TransitionConfig().stop_on_toes_or_sticks  # the paper's waits for both
    resting = run_once(robot, "quad", 1012, fast, start="motion", walker=walker)
    waiting = run_once(robot, "quad", 1012, replace(fast, stop_on_toes_or_sticks=False), start="motion", walker=walker)
    assert resting["success"] and waiting["success"]
    assert resting["duration"] < 2.7 and waiting["duration"] > 3.0  # measured 2.61 and 3.11 s
    # draw 1009 of sensor_lag stops leaning back, its sticks off the floor
    lagging = SimRobot(robot_params("mini_cheetah"), ModelOptions(), "sensor_lag")
    resting = run_once(lagging, "quad", 1009, fast, start="motion", walker=walker)
    waiting = run_once(lagging, "quad", 1009, replace(fast, stop_on_toes_or_sticks=False), start="motion", walker=walker)
    assert resting["success"] and waiting["success"]
    assert resting["duration"] < 3.1 and waiting["duration"] > 3.3  # measured 2.99 and 3.45 s


def test_each_robot_names_its_schedules():
    mini_cheetah = get_robot("mini_cheetah")
    assert mini_cheetah.transition_named("paper") == TransitionConfig()  # the paper's, as shipped
    fast = mini_cheetah.transition_named("fast")
    assert fast.squat_sticks == 1 and fast.walk_stop_s < TransitionConfig().walk_stop_s
    with pytest.raises(ValueError, match="no fast transition schedule"):
        get_robot("go1").transition_named("fast")
    with pytest.raises(ValueError, match="one of paper, fast"):
        mini_cheetah.transition_named("slow")


def test_the_mini_cheetah_ships_the_searched_fast_schedule():
    """Two searches, the second (the way down's stop and last hold) from the first's schedule."""
    folder = Path(mini_cheetah_robot.__file__).parent
    first, down = (json.loads((folder / f"transition_fast{part}.json").read_text()) for part in ("", "_down"))
    for record in (first, down):
        assert record["command"].startswith("arrl transition-search --robot mini_cheetah")
        assert "--start motion --transition fast" in record["command"]
    assert "--to quad" in down["command"] and "--max-seconds 2.9" in down["command"]
    fast = get_robot("mini_cheetah").transition_named("fast")
    chosen = {**first["transition"], **down["transition"]}
    assert all(getattr(fast, name) == value for name, value in chosen.items())
    assert set(down["transition"]) == {"walk_stop_s", "stop_s", "unfold_settle_s"}


def test_transition_trials_count_the_runs_from_motion(capsys):
    """Up straight from a 0.5 m/s trot on the nominal robot, on the CLI and in Python alike."""
    assert main(["transition-trials", "--transition", "fast", "--start", "motion", "--to", "biped",
                 "--episodes", "1", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    up = printed["to biped"]
    assert up["successes"] == up["runs"] == 1 and up["median_duration"] == up["max_duration"]
    assert up["max_duration"] < FAST_UP_S
    run = run_trials(TransitionTrialsConfig(transition="fast", start="motion", to="biped", episodes=1), progress=False)
    assert run["runs"] == printed["runs"]  # the same seed, the same numbers


def test_the_fast_way_down_starts_from_walking_and_ends_trotting():
    down = run_trials(TransitionTrialsConfig(transition="fast", start="motion", to="quad", episodes=1), progress=False)
    (run,) = down["runs"]
    assert run["success"] and run["phases_met"] == run["phases"] == 6  # five phases, then trotting off
    assert run["duration"] < FAST_DOWN_S


@pytest.mark.parametrize("argv, problem", [
    (["--robot", "go1", "--transition", "fast"], "no fast transition schedule"),
    (["--profile", "nosuch"], "nosuch"),
    (["--episodes", "0"], "--episodes"),
    (["--start", "running"], "--start"),
    (["--policy", "runs/x"], "a policy walks only before the way down from motion")])
def test_transition_trials_refuse_bad_input_in_one_line(argv, problem, capsys):
    assert main(["transition-trials", *argv]) == 2
    err = capsys.readouterr().err
    assert problem in err and err.strip().count("\n") == 0, err
