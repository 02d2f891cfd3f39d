"""Quadruped mode in closed loop: trotting, turning, standing, pushes, stopping, and ``arrl trot``.

Every run is 10 s of simulated trotting. The main trot covers all 10 seeds by default; turning,
standing and the push run seed 0 by default and all 10 seeds under ``-m slow``.
"""

import json

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.controllers.mpc import ConvexMPCLocomotion
from arrl.experiments.trot import TrotConfig, run_trot
from arrl.model.poses import quadruped_stance
from arrl.sim.simulator import Simulator

SEEDS = range(10)
SPEED_TOLERANCE = 0.1  # m/s
YAW_RATE_TOLERANCE = 0.15  # rad/s
ATTITUDE_LIMIT = 0.15  # rad


def seeds_default_one(seeds=SEEDS):
    """Seed 0 in the default suite, the rest marked slow."""
    return [seed if seed == 0 else pytest.param(seed, marks=pytest.mark.slow) for seed in seeds]


@pytest.fixture(scope="module")
def trots():
    return [run_trot(TrotConfig(vx=0.5, seconds=10.0, seed=seed)) for seed in SEEDS]


def test_trot_tracks_half_a_metre_per_second_for_all_seeds(trots):
    for result in trots:
        assert not result["fell"]
        forward, lateral = result["mean_velocity_body"]
        assert abs(forward - 0.5) < SPEED_TOLERANCE and abs(lateral) < SPEED_TOLERANCE
        assert np.linalg.norm(result["mean_velocity_world"]) == pytest.approx(0.5, abs=SPEED_TOLERANCE)
        assert result["max_abs_roll"] < ATTITUDE_LIMIT and result["max_abs_pitch"] < ATTITUDE_LIMIT
        assert result["distance"] > 4.0  # 10 s at 0.5 m/s less the ramp
        assert result["stick_contact_fraction"] == 0.0


def test_trot_reports_what_the_cli_promises(trots):
    result = trots[0]
    assert result["mean_velocity_body"][0] == pytest.approx(0.5, rel=0.1) and result["fell"] is False
    assert result["tracking_error_rms"]["vx"] < 0.1
    assert 0 < result["mpc_solve_ms"]["median"] <= result["mpc_solve_ms"]["p99"] and result["real_time_factor"] > 0
    assert result["mpc_solves"] == pytest.approx(10.5 / 0.026, rel=0.01)
    assert result["osqp_status"].get("solved", 0) > 0.95 * result["mpc_solves"]
    assert 0.25 < result["mean_height"] < 0.33


def test_seeds_start_differently_and_repeat_exactly(trots):
    again = run_trot(TrotConfig(vx=0.5, seconds=10.0, seed=1))
    timing = ("mpc_solve_ms", "osqp_ms_median", "real_time_factor")
    strip = lambda r: {k: v for k, v in r.items() if k not in timing}  # noqa: E731
    assert strip(again) == strip(trots[1])
    assert trots[0]["mean_velocity_world"] != trots[1]["mean_velocity_world"]  # seeded heading


@pytest.mark.parametrize("vx", [0.0, 0.5])
@pytest.mark.parametrize("seed", seeds_default_one())
def test_yaw_rate_is_tracked(vx, seed):
    result = run_trot(TrotConfig(vx=vx, yaw_rate=0.5, seconds=10.0, seed=seed))
    assert not result["fell"]
    assert abs(result["mean_yaw_rate"] - 0.5) < YAW_RATE_TOLERANCE
    assert abs(result["mean_velocity_body"][0] - vx) < SPEED_TOLERANCE
    assert result["max_abs_roll"] < ATTITUDE_LIMIT and result["max_abs_pitch"] < ATTITUDE_LIMIT


@pytest.mark.parametrize("seed", seeds_default_one())
def test_standing_holds_still(seed):
    result = run_trot(TrotConfig(vx=0.0, seconds=10.0, seed=seed))
    assert not result["fell"]
    assert result["distance"] < 0.02
    assert result["max_abs_roll"] < 0.05 and result["max_abs_pitch"] < 0.05
    assert result["mean_height"] == pytest.approx(quadruped_stance().base_pos[2], abs=0.02)


@pytest.mark.parametrize("seed", seeds_default_one())
def test_trot_recovers_from_a_lateral_push(seed):
    result = run_trot(TrotConfig(vx=0.5, seconds=10.0, seed=seed, push=3.0))
    assert not result["fell"] and result["push"]["recovered"]
    # the push did hit: the torso rolled, and it sped sideways for a while
    assert result["push"]["max_abs_roll_after"] > result["push"]["tail_max_abs_roll"]
    assert result["tracking_error_rms"]["vy"] > 0.02


def test_trots_a_metre_then_stops_and_settles_for_a_transition():
    sim = Simulator()
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    controller = ConvexMPCLocomotion(sim)
    controller.step(sim.ticks(0.5))
    assert controller.settled and controller.gait_name == "stand"
    controller.set_command(0.5)
    assert not controller.settled
    while sim.state().base_pos[0] < 1.0 and sim.time < 5.0:
        controller.step(10)
    assert sim.state().base_pos[0] >= 1.0 and controller.gait_name == "trot"
    controller.stop()
    stop_time = sim.time
    while not controller.settled and sim.time < stop_time + 3.0:
        controller.step(10)
    state = sim.state()
    assert controller.settled and controller.gait_name == "stand" and not state.fallen
    assert state.foot_contact.all() and abs(state.roll) < 0.05 and abs(state.pitch) < 0.05
    controller.step(sim.ticks(1.0))
    assert np.linalg.norm(sim.state().base_pos - state.base_pos) < 0.01


def test_trot_cli_json(capsys):
    code = main(["trot", "--vx", "0.3", "--seconds", "1.5", "--seed", "2", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["fell"] is False
    assert result["mean_velocity_body"][0] == pytest.approx(0.3, rel=0.1)  # tracked within 10 %
    assert result["tracking_error_rms"]["vx"] < 0.05 and abs(result["mean_yaw_rate"]) < 0.02
    assert 0.27 < result["mean_height"] < 0.33 and max(result["max_abs_roll"], result["max_abs_pitch"]) < 0.05
    assert result["stick_contact_fraction"] == 0.0 and result["osqp_status"] == {"solved": result["mpc_solves"]}
    assert 0 < result["mpc_solve_ms"]["median"] <= result["mpc_solve_ms"]["p99"] and result["real_time_factor"] > 0


def test_trot_cli_records_a_video(capsys, tmp_path):
    out = tmp_path / "trot.mp4"
    code = main(["trot", "--seconds", "0.4", "--video", str(out)])
    capsys.readouterr()
    assert code == 0 and out.stat().st_size > 1000


@pytest.mark.parametrize("argv", [
    ["trot", "--seconds", "-1"],
    ["trot", "--vx", "fast"],
    ["trot", "--push", "-3"],
    ["trot", "--video", "out.avi"],
    ["trot", "--video", "/no/such/folder/out.mp4"],
])
def test_trot_cli_rejects_bad_arguments(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("arrl: error:") and len(err.strip().splitlines()) == 1


def test_the_trot_runs_on_a_profiled_robot():
    """``--profile``: the MPC reads the profiled robot's sensors and commands through its gains; the
    heavy, soft robot of heavy_soft trots lower than the nominal one, at the same speed."""
    nominal = run_trot(TrotConfig(vx=0.5, seconds=4.0, seed=0, transient=1.0))
    heavy = run_trot(TrotConfig(vx=0.5, seconds=4.0, seed=0, transient=1.0, profile="heavy_soft"))
    assert not heavy["fell"] and heavy["mean_velocity_body"][0] == pytest.approx(0.5, rel=0.1)
    assert heavy["mean_height"] < nominal["mean_height"] - 0.005
    with pytest.raises(ValueError, match="unknown reality-gap profile 'moon'"):
        TrotConfig(profile="moon")
