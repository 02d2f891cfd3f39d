"""The stances hold under the joint PD; sticks touch only in the bipedal stance."""

import numpy as np
import pytest

from arrl.experiments.stand import StandConfig, run_stand
from arrl.model.poses import biped_stance, quadruped_stance


@pytest.mark.parametrize("seed", range(10))
def test_quadruped_stance_holds_for_ten_seconds(seed):
    result = run_stand(StandConfig(mode="quadruped", seconds=10.0, seed=seed))
    assert abs(result["height"] - result["target_height"]) < 0.02
    assert abs(result["roll"]) < 0.05 and abs(result["pitch"]) < 0.05
    assert result["max_abs_roll"] < 0.05 and result["max_abs_pitch_error"] < 0.05
    assert not result["fell"]
    assert result["torque_within_limits"]
    assert all(result["feet_in_contact"]) and not any(result["sticks_in_contact"])


def test_sticks_clear_the_floor_in_quadruped_stance(sim):
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.step(500)
    lowest = min(sim.data.geom_xpos[sim.model.geom(g).id][2] for g in ("RR_stick", "RL_stick"))
    assert lowest > 0.05 and not sim.state().stick_contact.any()


def test_tilted_onto_hind_legs_toe_and_stick_tip_touch(sim):
    pose = biped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    d, m = sim.data, sim.model
    for leg in ("RR", "RL"):
        assert d.site_xpos[m.site(f"{leg}_foot").id][2] == pytest.approx(sim.params.foot_radius, abs=1e-3)
        assert d.site_xpos[m.site(f"{leg}_stick_tip").id][2] == pytest.approx(0.0, abs=1e-3)
    sim.reset(pose.q, pose.base_pos - [0, 0, 5e-4], pose.base_quat)  # pressed 0.5 mm into the floor
    state = sim.state()
    assert state.foot_contact.tolist() == [False, False, True, True]
    assert state.stick_contact.all() and not state.fallen


def test_bipedal_stance_holds_on_pd_alone():
    result = run_stand(StandConfig(mode="biped", seconds=5.0, seed=0, perturbation=0.01))
    assert not result["fell"] and result["max_abs_pitch_error"] < 0.1
    assert all(result["sticks_in_contact"]) and result["feet_in_contact"][2:] == [True, True]
    assert np.isclose(result["height"], result["target_height"], atol=0.02)


def test_stand_config_rejects_bad_values():
    with pytest.raises(ValueError):
        StandConfig(mode="tripod")
    with pytest.raises(ValueError):
        StandConfig(seconds=0)
