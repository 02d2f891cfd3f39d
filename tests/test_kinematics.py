"""FK/IK agree with MuJoCo; the standing equation balances the real model (paper eq. 1)."""

import mujoco
import numpy as np
import pytest

from arrl.model.kinematics import (
    StandingGeometry,
    leg_fk,
    planar_fk,
    planar_ik,
    planar_jacobian,
    standing_hip,
    standing_pitch,
)
from arrl.model.params import LEG_NAMES
from arrl.model.poses import biped_stance
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH

B, C = MINI_CHEETAH.thigh_length, MINI_CHEETAH.shank_length


def test_leg_fk_matches_mujoco_foot_sites(sim):
    rng = np.random.default_rng(0)
    lo, hi = MINI_CHEETAH.joint_ranges.T
    for _ in range(50):
        q = rng.uniform(lo, hi)
        sim.data.qpos[7:] = q
        mujoco.mj_kinematics(sim.model, sim.data)
        rot = sim.data.xmat[1].reshape(3, 3)
        for i, leg in enumerate(LEG_NAMES):
            site = sim.data.site_xpos[sim.model.site(f"{leg}_foot").id]
            in_body = rot.T @ (site - sim.data.xpos[1])
            assert np.abs(leg_fk(leg, q[3 * i: 3 * i + 3]) - in_body).max() < 1e-3


@pytest.mark.parametrize("knee_sign", [1.0, -1.0])
def test_ik_inverts_fk_on_both_knee_branches(knee_sign):
    rng = np.random.default_rng(1)
    hip = rng.uniform(-2.0, 2.0, 200)
    knee = knee_sign * rng.uniform(0.05, 2.6, 200)
    x, z = planar_fk(hip, knee, B, C).T
    hip_back, knee_back = planar_ik(x, z, B, C, knee_sign)
    np.testing.assert_allclose(knee_back, knee, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (hip_back - hip))), 0, atol=1e-9)


def test_ik_rejects_a_bad_branch():
    with pytest.raises(ValueError):
        planar_ik(0.0, -0.3, B, C, knee_sign=0)


def test_planar_jacobian_matches_finite_differences():
    q = np.array([-0.7, 1.3])
    eps = 1e-6
    numeric = np.stack(
        [(planar_fk(*(q + eps * e), B, C) - planar_fk(*(q - eps * e), B, C)) / (2 * eps) for e in np.eye(2)], axis=1
    )
    np.testing.assert_allclose(planar_jacobian(*q, B, C), numeric, atol=1e-7)


def test_standing_equation_reproduces_the_prototype_stance():
    g = StandingGeometry.from_params()
    hip = standing_hip(-1.0, 0.51, g)
    assert hip == pytest.approx(-0.86, abs=0.02)  # the centred stance
    assert standing_pitch(hip, -1.0, g) == pytest.approx(1.27, abs=0.01)
    with pytest.raises(ValueError):
        standing_hip(-1.0, 0.05, g)


@pytest.mark.parametrize("k, fraction", [(0.51, 0.5), (0.72, 0.4)])
def test_whole_body_com_over_the_equivalent_foot(sim, k, fraction):
    """k = 0.51 centres the real CoM between toe and stick tip; the original's 0.72 puts it at ~40 %."""
    pose = biped_stance(k)
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    d, m = sim.data, sim.model
    tip = d.site_xpos[m.site("RR_stick_tip").id][0]
    toe = tip - StandingGeometry.from_params().l
    com = d.subtree_com[1][0]
    assert (com - toe) / (tip - toe) == pytest.approx(fraction, abs=0.03)
