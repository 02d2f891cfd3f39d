"""Quadruped <-> bipedal transitions (paper section II): they end balanced, from perturbed
starts and from the end of a walking episode; the stand-up keeps the CoM over the equivalent foot."""

import json

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.envs.bipedal import BipedalWalkConfig, BipedalWalkEnv
from arrl.experiments.transition import TransitionRunConfig, run_transition
from arrl.modes import SupportPolygon, TransitionConfig, biped_to_quad, polygon_margin, quad_to_biped
from arrl.modes.transition import settle_in_stance, stand_up
from arrl.model.kinematics import StandingGeometry
from arrl.model.poses import biped_stance
from arrl.sim.simulator import Simulator

FORWARD_PHASES = ["fold", "kneel", "hands_back", "stand_up", "settle"]
REVERSE_PHASES = ["stop", "crouch", "hands_forward", "unkneel", "unfold"]
# The Sine gait that walks (found by CMA: A 0.013 m, omega 13.5 rad/s, dx 0.046 m) with front-arm PD
WALKING_THETA = (0.013 * 500 / 13.5, 13.5, 0.05, 0.005, 0.05, 0.005, 0.046)


def _stood_up(result: dict) -> bool:
    return (result["success"] and abs(result["pitch_error"]) < 0.15 and result["hold"]["held"]
            and result["hold"]["max_abs_pitch_error"] < 0.15)


def test_quad_to_biped_stands_and_holds_five_seconds_for_nine_of_ten_seeds():
    results = [run_transition(TransitionRunConfig(to="biped", seed=seed, hold_s=5.0)) for seed in range(10)]
    assert sum(_stood_up(r) for r in results) >= 9, [(r["success"], r["pitch_error"], r["hold"]) for r in results]
    first = results[0]
    assert [p["name"] for p in first["phases"]] == FORWARD_PHASES
    assert all(p["met"] for p in first["phases"])
    assert first["final_height"] == pytest.approx(biped_stance().base_pos[2], abs=0.02)
    assert first["min_com_margin"] > 0.05 and list(first["margin_phases"]) == FORWARD_PHASES


def test_biped_to_quad_ends_level_on_four_feet_for_nine_of_ten_seeds():
    results = [run_transition(TransitionRunConfig(to="quad", seed=seed)) for seed in range(10)]
    level = [r["success"] and abs(r["final_roll"]) < 0.1 and abs(r["final_pitch"]) < 0.1 for r in results]
    assert sum(level) >= 9, [(r["success"], r["final_roll"], r["final_pitch"]) for r in results]
    assert [p["name"] for p in results[0]["phases"]] == REVERSE_PHASES
    assert results[0]["final_height"] == pytest.approx(0.29, abs=0.02)
    assert "stop" not in results[0]["margin_phases"]  # the stop starts from a moving robot


@pytest.mark.parametrize("seed", [0, 1])
def test_biped_to_quad_from_the_last_state_of_a_walking_episode(seed):
    env = BipedalWalkEnv(BipedalWalkConfig(gait="sine", theta=WALKING_THETA, max_steps=250))
    env.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert truncated and info["distance"] > 0.1  # it walked and is still up
    moving = env.sim.state()
    assert np.abs(moving.qd).max() > 0.2  # caught mid-stride, not at rest
    result = biped_to_quad(env.sim)
    assert result.success, [(p.name, p.met) for p in result.phases]
    assert abs(result.final_roll) < 0.1 and abs(result.final_pitch) < 0.1
    state = env.sim.state()
    assert state.foot_contact.all() and not state.stick_contact.any()


def test_the_hind_knee_passes_through_a_straight_leg_and_the_stand_up_keeps_the_com_centred():
    sim = Simulator()
    support = SupportPolygon(sim)
    m = sim.model
    toes = [m.site(f"{leg}_foot").id for leg in ("RR", "RL")]
    tips = [m.site(f"{leg}_stick_tip").id for leg in ("RR", "RL")]
    samples = []

    def record(s):
        d = s.data
        centre = (d.site_xpos[toes, 0].mean() + d.site_xpos[tips, 0].mean()) / 2  # middle of the equivalent foot
        samples.append((s.time, support.com()[0] - centre, s.q[8], s.q[11]))

    result = stand_up(sim, np.random.default_rng(0), on_frame=record)
    assert result.success
    phases = {p.name: p for p in result.phases}
    t, offset, knee_r, knee_l = np.array(samples).T
    fold, kneel, standing = phases["fold"], phases["kneel"], phases["stand_up"]
    end_of = lambda phase: np.searchsorted(t, phase.end - 1e-9)  # noqa: E731
    assert min(knee_r[end_of(fold)], knee_l[end_of(fold)]) > 1.5  # quadruped branch
    assert max(knee_r[end_of(kneel)], knee_l[end_of(kneel)]) < -0.2  # bipedal branch
    during = (t > standing.start) & (t <= standing.end)
    assert np.abs(offset[during]).max() < 0.015  # eq. 1: CoM over the middle of the equivalent foot
    assert standing.min_com_margin > 0.05
    for earlier, later in zip(result.phases, result.phases[1:]):
        assert later.start == pytest.approx(earlier.end)


def test_same_seed_same_numbers_and_another_seed_other_numbers():
    first = run_transition(TransitionRunConfig(to="biped", seed=4))
    again = run_transition(TransitionRunConfig(to="biped", seed=4))
    other = run_transition(TransitionRunConfig(to="biped", seed=5))
    assert json.dumps(first) == json.dumps(again)
    assert first["final_roll"] != other["final_roll"]


def test_quad_to_biped_then_back_from_its_own_final_targets():
    sim = Simulator()
    up = quad_to_biped(sim, start_targets=settle_in_stance(sim, "quad", np.random.default_rng(2)))
    down = biped_to_quad(sim, start_targets=up.final_targets)
    assert up.success and down.success
    assert up.pitch_ref == pytest.approx(up.final_pitch, abs=1e-3) and down.pitch_ref is None


def test_a_missed_exit_condition_is_reported_and_ends_the_sequence():
    config = TransitionConfig(pitch_tolerance=1e-4)  # no stand-up ends this close to the stance pitch
    sim = Simulator()
    result = quad_to_biped(sim, config, settle_in_stance(sim, "quad", np.random.default_rng(0)))
    assert not result.success and not result.fell
    assert [p.name for p in result.phases] == FORWARD_PHASES[:4]
    assert [p.met for p in result.phases] == [True, True, True, False]


def test_polygon_margin_is_signed_distance_to_the_hull():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    assert polygon_margin([0.5, 0.5], square) == pytest.approx(0.5)
    assert polygon_margin([0.9, 0.5], square) == pytest.approx(0.1)
    assert polygon_margin([2.0, 0.5], square) == pytest.approx(-1.0)
    assert polygon_margin([2.0, 2.0], square) == pytest.approx(-np.sqrt(2))
    # two toes only: no area, never positive
    assert polygon_margin([0.5, 0.0], [[0, 0], [1, 0]]) == pytest.approx(0.0)
    assert polygon_margin([0.5, 0.3], [[0, 0], [1, 0], [0.5, 0]]) == pytest.approx(-0.3)
    assert polygon_margin([0.0, 0.0], np.zeros((0, 2))) == -np.inf


def test_margin_of_the_quadruped_stance_is_positive_and_of_the_stick_stance_centred(sim):
    settle_in_stance(sim, "quad", np.random.default_rng(0), perturbation=0.0)
    assert SupportPolygon(sim).margin() > 0.1
    settle_in_stance(sim, "biped", np.random.default_rng(0), perturbation=0.0)
    support = SupportPolygon(sim)
    assert support.margin() == pytest.approx(support.margin(hind_only=True))
    assert 0.06 < support.margin() < StandingGeometry.from_params().l / 2  # CoM near the middle of the foot


def test_video_is_written_and_not_empty(tmp_path):
    out = tmp_path / "transition.mp4"
    config = TransitionRunConfig(to="quad", video=str(out), video_size=(96, 72),
                                 transition=TransitionConfig(frame_period=0.5))
    result = run_transition(config)
    import imageio.v2 as iio

    frames = iio.get_reader(out).count_frames()
    assert result["success"] and out.stat().st_size > 1000
    assert frames == pytest.approx(result["duration"] / 0.5, abs=2)


def test_cli_transition_json(capsys):
    code = main(["transition", "--to", "quad", "--seed", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["success"] and not result["fell"]
    assert [(phase["name"], phase["met"]) for phase in result["phases"]] == [
        (name, True) for name in ("stop", "crouch", "hands_forward", "unkneel", "unfold")]
    assert result["duration"] == pytest.approx(13.1, abs=0.5)  # the paper's schedule (section II)
    assert result["final_height"] == pytest.approx(0.29, abs=0.02) and abs(result["pitch_error"]) < 0.05
    assert result["min_com_margin"] > 0.03  # the CoM stays well inside the support polygon on the way down
    assert {"name", "start", "end", "met", "condition"} <= set(result["phases"][0])


@pytest.mark.parametrize("argv", [
    ["transition", "--to", "tripod"],
    ["transition", "--video", "out.gif"],
    ["transition", "--to", "quad", "--hold", "2"],
    ["transition", "--perturbation", "-1"],
])
def test_cli_transition_rejects_bad_arguments(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("arrl: error:") and len(err.strip().splitlines()) == 1


def test_transition_config_rejects_bad_values():
    with pytest.raises(ValueError):
        TransitionConfig(fold_ramp_s=0)
    with pytest.raises(ValueError):
        TransitionConfig(squat_knee=-0.5)  # the stand-up must start below the stance knee
    with pytest.raises(ValueError):
        TransitionRunConfig(to="sideways")


def test_transition_benchmark_reports_a_ratio():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_transition.py"
    spec = importlib.util.spec_from_file_location("bench_transition", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    result = bench.run(repeats=1)
    assert result["success"] and result["ratio"] > 0 and result["ticks"] > 5000


@pytest.mark.parametrize("heading", [2.5, -1.2])
def test_both_transitions_work_facing_any_way(heading):
    # the project's Y-Z-X pitch reads pi for a level torso facing backward: success is judged on
    # the heading-invariant tilt
    sim = Simulator()
    up = quad_to_biped(sim, start_targets=settle_in_stance(sim, "quad", np.random.default_rng(0), heading=heading))
    assert up.success and abs(up.pitch_error) < 0.15
    down = biped_to_quad(sim, start_targets=up.final_targets)
    assert down.success and abs(down.final_roll) < 0.1 and abs(down.final_pitch) < 0.1
    yaw = np.arctan2(sim.data.xmat[1, 3], sim.data.xmat[1, 0])  # trunk x axis heading
    assert abs(np.angle(np.exp(1j * (yaw - heading)))) < 0.2  # it turned neither way much


def test_quad_to_biped_straight_from_a_trot():
    from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion

    sim = Simulator()
    settle_in_stance(sim, "quad", np.random.default_rng(0), heading=1.0)
    mpc = ConvexMPCLocomotion(sim)
    mpc.step(250)
    mpc.set_command(0.4, 0.0, 0.2)
    mpc.step(1000)  # 2 s of trotting, torque-controlled stance legs
    trotting = sim.state()
    assert np.linalg.norm(trotting.base_vel[:2]) > 0.2 and not trotting.foot_contact.all()
    result = quad_to_biped(sim)  # from the measured angles, in position mode again
    assert result.success and abs(result.pitch_error) < 0.15
