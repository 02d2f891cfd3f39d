"""The compiled MuJoCo model reproduces the parameter set."""

import dataclasses

import numpy as np
import pytest

from arrl.envs.bipedal import BipedalWalkEnv
from arrl.model.kinematics import StandingGeometry, max_leg_length
from arrl.model.builder import build_model, composite, model_summary
from arrl.model.params import JOINT_NAMES, RigidPart
from arrl.robots import robot_params
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH


def test_total_mass_matches_parameter_sum():
    summary = model_summary()
    assert summary["total_mass"] == pytest.approx(MINI_CHEETAH.mass_sum(), rel=0.02)
    without_sticks = summary["total_mass"] - 2 * MINI_CHEETAH.stick.mass
    assert without_sticks == pytest.approx(8.9, abs=0.15)  # MiniCheetah.h: about 8.9 kg, plus the sticks


def test_twelve_actuated_joints_in_mit_order():
    model = build_model()
    assert model.njnt == 13  # free joint + 12 hinges
    assert tuple(model.joint(i).name for i in range(1, 13)) == JOINT_NAMES
    assert [model.actuator(i).name for i in range(12)] == list(JOINT_NAMES)
    np.testing.assert_allclose(model.jnt_range[1:], MINI_CHEETAH.joint_ranges)
    np.testing.assert_allclose(model.jnt_actfrcrange[1:, 1], MINI_CHEETAH.torque_limits)


def test_rotor_armature_is_gear_squared_times_rotor_inertia():
    model = build_model()
    np.testing.assert_allclose(model.dof_armature[6:9], [2.268e-3, 2.268e-3, 5.484e-3], rtol=1e-3)


def test_max_leg_length_from_fk():
    assert max_leg_length() == pytest.approx(0.409, abs=5e-4)


def test_standing_geometry_derived_from_the_stick():
    g = StandingGeometry.from_params()
    assert g.gamma == pytest.approx(0.97213, abs=1e-3)  # the original's value
    assert g.l == pytest.approx(0.172, abs=1e-3)  # from our stick geometry, not the original's 0.184
    assert (g.a, g.b, g.c) == (0.38, 0.209, 0.195)
    moved = dataclasses.replace(MINI_CHEETAH, stick=dataclasses.replace(MINI_CHEETAH.stick, offset_below_knee=0.09))
    higher = StandingGeometry.from_params(moved)  # nothing typed in: it moves with the stick
    assert higher.gamma < g.gamma and higher.l > g.l


def test_stick_is_one_sided_and_only_on_hind_shanks():
    model = build_model()
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert {"RR_stick", "RL_stick"} <= names and not {"FR_stick", "FL_stick"} & names
    stick = model.geom("RR_stick")
    # the box starts at the shank axis and projects forward (+x of the shank frame)
    assert stick.pos[0] == pytest.approx(stick.size[0]) and stick.size[0] == pytest.approx(0.076)
    assert stick.pos[2] == pytest.approx(-0.1075)


def test_a_stick_of_its_own_friction_slides_on_it_against_the_floor():
    default = build_model()
    assert default.geom("RR_stick").friction[0] == 1.0 and default.geom("RR_stick").priority[0] == 0
    ptfe = robot_params("mini_cheetah_ptfe")
    assert ptfe.stick.friction == 0.2 and dataclasses.replace(ptfe, name=MINI_CHEETAH.name,
                                                              stick=MINI_CHEETAH.stick) == MINI_CHEETAH
    env = BipedalWalkEnv(robot="mini_cheetah_ptfe", gait="sine", max_steps=300)
    env.reset(seed=0)
    m, d = env.sim.model, env.sim.data
    floor, sticks = m.geom("floor").id, {m.geom("RR_stick").id, m.geom("RL_stick").id}
    feet = {m.geom(f"{leg}_foot").id for leg in ("RR", "RL")}
    on_sticks, on_feet = [], []
    for _ in range(300):  # the walk, until both a stick and a foot have touched
        env.step(np.zeros(env.action_space.shape, np.float32))
        for c in d.contact[:d.ncon]:
            if floor in (c.geom1, c.geom2):
                other = {c.geom1, c.geom2} - {floor}
                (on_sticks if other & sticks else on_feet if other & feet else []).append(c.friction[0])
        if on_sticks and on_feet:
            break
    assert on_sticks and on_feet
    assert all(mu == pytest.approx(0.2) for mu in on_sticks) and all(mu == 1.0 for mu in on_feet)
    with pytest.raises(ValueError, match="stick friction"):
        dataclasses.replace(MINI_CHEETAH.stick, friction=0.0)


def test_perturbed_parameters_give_a_perturbed_model():
    heavy = dataclasses.replace(MINI_CHEETAH, body=dataclasses.replace(MINI_CHEETAH.body, mass=3.8))
    assert build_model(heavy).body_subtreemass[1] == pytest.approx(MINI_CHEETAH.mass_sum() + 0.5)


def test_composite_inertia_parallel_axis():
    a = RigidPart(1.0, (0.1, 0, 0))
    b = RigidPart(1.0, (-0.1, 0, 0))
    both = composite([a, b])
    assert both.mass == 2.0 and np.allclose(both.com, 0)
    np.testing.assert_allclose(np.diag(both.inertia), [0, 0.02, 0.02])


def test_right_side_mirrors_off_diagonal_inertia():
    left = MINI_CHEETAH.abad_link
    right = left.mirror_y()
    assert right.com[1] == -left.com[1]
    assert right.inertia[0][1] == -left.inertia[0][1] and right.inertia[0][2] == left.inertia[0][2]
