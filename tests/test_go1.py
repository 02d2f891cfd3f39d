"""The Go1: its model against the sources, the backward-stick standing equation, a short trot."""

import numpy as np
import pytest

from arrl.experiments.trot import TrotConfig, run_trot
from arrl.modes.keyframes import hind_hip_position
from arrl.modes.transition import TransitionPlan
from arrl.model.kinematics import StandingGeometry, standing_hip, standing_pitch
from arrl.model.builder import build_model, model_summary
from arrl.robots import get_robot, robot_params
from arrl.experiments.stand import StandConfig, run_stand

GO1 = robot_params("go1")
MINI_CHEETAH = robot_params("mini_cheetah")


def test_mass_is_menageries_plus_sticks():
    summary = model_summary(GO1)
    menagerie = 5.204 + 4 * (0.68 + 1.009 + 0.195862)  # trunk + 4 x (hip, thigh, calf), go1.xml
    assert summary["total_mass"] == pytest.approx(menagerie + 2 * GO1.stick.mass, abs=1e-9)
    assert summary["total_mass"] == pytest.approx(GO1.mass_sum(), abs=1e-9)


def test_joint_ranges_are_unitrees_negated_for_hip_and_knee():
    model = build_model(GO1)
    for leg in ("FR", "FL", "RR", "RL"):
        assert model.joint(f"{leg}_abad").range == pytest.approx((-0.863, 0.863))
        assert model.joint(f"{leg}_hip").range == pytest.approx((-4.501, 0.686))  # thigh -0.686..4.501
        assert model.joint(f"{leg}_knee").range == pytest.approx((0.888, 2.818))  # calf -2.818..-0.888
    home_unitree = np.tile([0.0, 0.9, -1.8], 4)  # go1.xml's "home" key
    assert GO1.hardware.from_robot(home_unitree) == pytest.approx(np.tile([0.0, -0.9, 1.8], 4))


def test_hind_abad_links_mirror_the_front_ones_in_x():
    model = build_model(GO1)
    front, hind = model.body("FR_abad_link"), model.body("RR_abad_link")
    assert hind.ipos == pytest.approx(front.ipos * [-1, 1, 1])
    assert model.body("FR_abad_link").mass == pytest.approx(0.68)  # rotors already in the link


def test_backward_stick_points_back_and_its_geometry_matches():
    model = build_model(GO1)
    assert model.site("RL_stick_tip").pos[0] == pytest.approx(-GO1.stick.length)
    g = StandingGeometry.from_params(GO1)
    assert g.direction == -1.0 and g.l == pytest.approx(0.181, abs=1e-3)


@pytest.mark.parametrize("knee", [1.0, 1.25, 1.45])
def test_backward_stick_standing_equation_puts_the_torso_point_over_the_foot_centre(knee):
    """Eq. 1 on the positive branch: the point k a along the torso lies over the middle of the foot."""
    g, k = StandingGeometry.from_params(GO1), GO1.stance.k
    hip = standing_hip(knee, k, g)
    pitch = standing_pitch(hip, knee, g)
    hip_x = hind_hip_position(knee, GO1)[0]  # from the toe contact, sticks flat
    assert hip_x + k * g.a * np.cos(pitch) == pytest.approx(-g.l / 2, abs=1e-9)
    lo, hi = GO1.hip_range
    assert lo < hip < hi and 0 < pitch < np.pi / 2


def test_the_mini_cheetahs_standing_equation_is_unchanged():
    g = StandingGeometry.from_params(MINI_CHEETAH)
    assert g.direction == 1.0
    assert float(standing_hip(-1.0, 0.51, g)) == pytest.approx(-0.867, abs=1e-3)


def test_transition_plan_stays_in_the_joint_ranges():
    plan = TransitionPlan(get_robot("go1").transition, GO1, 0.002)
    rows = np.vstack([p.targets for p in plan.to_biped(plan.quad) + plan.to_quad(plan.stance)])
    ranges = GO1.joint_ranges
    assert (rows >= ranges[:, 0] - 1e-9).all() and (rows <= ranges[:, 1] + 1e-9).all()


@pytest.mark.parametrize("vx, yaw_rate", [(1.5, 0.0), (0.5, 1.0)])
def test_trot_tracks_on_the_go1(vx, yaw_rate):
    result = run_trot(TrotConfig(robot="go1", vx=vx, yaw_rate=yaw_rate, seconds=4.0))
    assert not result["fell"]
    assert result["mean_velocity_body"][0] == pytest.approx(vx, rel=0.1)
    if yaw_rate:
        assert result["mean_yaw_rate"] == pytest.approx(yaw_rate, rel=0.1)
    assert result["stick_contact_fraction"] == 0.0


@pytest.mark.parametrize("mode", ["biped", "quadruped"])
def test_both_stances_hold_under_the_go1s_position_gains(mode):
    result = run_stand(StandConfig(mode=mode, robot="go1", seconds=5.0))
    assert not result["fell"] and result["max_abs_pitch_error"] < 0.15


def test_the_go1_demo_runs_every_mode():
    """Trot, stop, stand up, walk (2 s here) on the shipped theta', go back down, trot on."""
    from arrl.experiments.demo import DemoConfig, run_demo

    result = run_demo(DemoConfig(seed=3, robot="go1", walk_seconds=2.0))
    assert result["success"], {name: phase["success"] for name, phase in result["phases"].items()}


@pytest.mark.parametrize("to", ["biped", "quad"])
def test_the_go1s_transitions_succeed_on_a_randomised_robot(to):
    from arrl.experiments.transition_trials import run_once
    from arrl.model.builder import ModelOptions
    from arrl.sim.sim_robot import SimRobot

    robot = get_robot("go1")
    assert run_once(SimRobot(GO1, ModelOptions(), "randomised:0.1"), to, 6, robot.transition)["success"]


@pytest.mark.integration
def test_the_go1_demo_runs_every_mode_on_seeds_0_to_4():
    from arrl.experiments.demo import DemoConfig, run_demo

    results = [run_demo(DemoConfig(seed=seed, robot="go1")) for seed in range(5)]
    assert all(r["success"] for r in results)
    assert all(r["phases"]["walk"]["distance"] > 3.0 for r in results)


def test_a_gait_beyond_the_go1s_measured_envelope_is_refused(capsys):
    from arrl.cli.main import main

    assert main(["trot", "--robot", "go1", "--gait", "bound", "--vx", "1.5"]) == 2
    assert "vx of the bound on the go1 must be in [0, 1] m/s" in capsys.readouterr().err
