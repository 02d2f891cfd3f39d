"""The model's joints read as MIT Cheetah-Software's leg controller reads them: a pose rendered in
the project's MuJoCo model and the same angles through the robot's HardwareMap put every foot
where Cheetah-Software's leg kinematics puts it.

Cheetah-Software's formulas are re-derived here from its source, mit-biomimetics/Cheetah-Software:
``computeLegJacobianAndPosition`` (common/src/Controllers/LegController.cpp) gives the foot in the
leg frame (body axes, origin at the abad pivot), with the lengths of ``buildMiniCheetah``
(common/include/Dynamics/MiniCheetah.h) and the hip locations and side signs of
``Quadruped::getHipLocation`` / ``getSideSign`` (common/include/Dynamics/Quadruped.h).
"""

import mujoco
import numpy as np
import pytest

from arrl.model.params import LEG_NAMES
from arrl.model.poses import biped_stance, quadruped_stance
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH

# MiniCheetah.h
ABAD_LINK, HIP_LINK, KNEE_LINK, KNEE_Y_OFFSET = 0.062, 0.209, 0.195, 0.004
BODY_LENGTH, BODY_WIDTH = 0.19 * 2, 0.049 * 2
SIDE_SIGN = (-1, 1, -1, 1)  # Quadruped.h: FR, FL, RR, RL


def cheetah_software_foot(leg: int, q) -> np.ndarray:
    """Foot in the body frame for leg index 0..3 (FR, FL, RR, RL) and its (abad, hip, knee) angles."""
    s1, s2, c1, c2 = np.sin(q[0]), np.sin(q[1]), np.cos(q[0]), np.cos(q[1])
    s23, c23 = np.sin(q[1] + q[2]), np.cos(q[1] + q[2])
    l14 = (ABAD_LINK + KNEE_Y_OFFSET) * SIDE_SIGN[leg]
    p = np.array([KNEE_LINK * s23 + HIP_LINK * s2,
                  l14 * c1 + KNEE_LINK * s1 * c23 + HIP_LINK * c2 * s1,
                  l14 * s1 - KNEE_LINK * c1 * c23 - HIP_LINK * c1 * c2])
    hip = np.array([BODY_LENGTH / 2 if leg in (0, 1) else -BODY_LENGTH / 2,
                    BODY_WIDTH / 2 if leg in (1, 3) else -BODY_WIDTH / 2, 0.0])
    return hip + p


def _model_feet(sim, q) -> np.ndarray:
    """Foot sites of the project's MuJoCo model at joint angles q, in the body frame (4, 3)."""
    sim.data.qpos[7:] = q
    mujoco.mj_kinematics(sim.model, sim.data)
    rot, base = sim.data.xmat[1].reshape(3, 3), sim.data.xpos[1]
    return np.array([rot.T @ (sim.data.site_xpos[sim.model.site(f"{leg}_foot").id] - base) for leg in LEG_NAMES])


def _poses():
    rng = np.random.default_rng(3)
    lo, hi = MINI_CHEETAH.joint_ranges.T
    asymmetric = np.array([0.3, -0.5, 1.2, -0.2, 0.4, 0.9, 0.25, -1.1, 2.0, -0.35, 0.7, -1.4])  # every sign differs
    return {"quadruped stance": quadruped_stance().q, "bipedal stance": biped_stance().q, "asymmetric": asymmetric,
            **{f"random {i}": rng.uniform(lo, hi) for i in range(5)}}


@pytest.mark.parametrize("name", list(_poses()))
def test_model_feet_are_cheetah_softwares_through_the_hardware_map(sim, name):
    q = _poses()[name]
    robot_q = MINI_CHEETAH.hardware.to_robot(q)
    ours = _model_feet(sim, q)
    theirs = np.array([cheetah_software_foot(i, robot_q[3 * i: 3 * i + 3]) for i in range(4)])
    assert np.abs(ours - theirs).max() < 1e-6, f"{name}: feet differ by {np.abs(ours - theirs).max() * 1000:.3f} mm"


def test_quadruped_stance_puts_the_feet_under_the_hips():
    """The project's quadruped stance (0, -0.8, 1.6) through Cheetah-Software's formulas: every foot
    0.281 m under its hip and 1 cm behind it; the abduction sign keeps each foot on its own side."""
    q = quadruped_stance().q
    feet = np.array([cheetah_software_foot(i, q[3 * i: 3 * i + 3]) for i in range(4)])
    hips_x = np.array([1, 1, -1, -1]) * BODY_LENGTH / 2
    np.testing.assert_allclose(feet[:, 2], -0.2815, atol=1e-3)
    np.testing.assert_allclose(feet[:, 0] - hips_x, -0.010, atol=1e-3)
    assert np.all(np.sign(feet[:, 1]) == SIDE_SIGN)


def test_hardware_map_round_trips_and_is_the_identity_for_the_mini_cheetah():
    hw = MINI_CHEETAH.hardware
    q = np.linspace(-1, 1, 12)
    np.testing.assert_allclose(hw.from_robot(hw.to_robot(q)), q)
    assert hw.sign == (1.0,) * 12 and hw.zero == (0.0,) * 12
