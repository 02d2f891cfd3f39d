"""The simulator layer: leg-controller law, torque-speed curve, read-out, falls, divergence."""

import mujoco
import numpy as np
import pytest

from arrl.model.attitude import matrix_from_rpy, quat_from_rpy, rpy_from_matrix, rpy_rates, rpy_scalar
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH
from arrl.model.poses import biped_stance, quadruped_stance
from arrl.sim.simulator import Simulator


def _expected_torque(sim, q_des, qd_des, kp, kd, tau_ff):
    q, qd = sim.data.qpos[7:], sim.data.qvel[6:]
    tau = kp * (q_des - q) + kd * (qd_des - qd) + tau_ff
    bounds = [m.torque_bounds(v) for m, v in zip(MINI_CHEETAH.motors, qd)]
    lo, hi = np.array(bounds).T
    return np.clip(tau, lo, hi)


def test_leg_controller_law_with_clamps(sim):
    rng = np.random.default_rng(0)
    pose = quadruped_stance()
    for _ in range(20):
        qd = rng.uniform(-40, 40, 12)  # fast enough to meet the 24 V curve on some joints
        sim.reset(pose.q + rng.uniform(-0.3, 0.3, 12), pose.base_pos + [0, 0, 0.3], pose.base_quat, qd=qd)
        q_des, qd_des = pose.q + rng.uniform(-0.5, 0.5, 12), rng.uniform(-5, 5, 12)
        kp, kd, tau_ff = rng.uniform(0, 100, 12), rng.uniform(0, 3, 12), rng.uniform(-10, 10, 12)
        sim.command(q_des, qd_des, tau_ff, kp=kp, kd=kd)
        mujoco.mj_forward(sim.model, sim.data)
        np.testing.assert_allclose(
            sim.data.qfrc_actuator[6:], _expected_torque(sim, q_des, qd_des, kp, kd, tau_ff), atol=1e-9
        )


def test_torque_speed_curve_limits_motoring_at_speed():
    knee = MINI_CHEETAH.knee_motor
    lo, hi = knee.torque_bounds(40.0)
    assert hi < knee.torque_limit and lo == -knee.torque_limit  # braking still has full torque
    assert knee.torque_bounds(0.0) == (-knee.torque_limit, knee.torque_limit)


def test_attitude_round_trip_and_regular_near_vertical():
    for rpy in [(0.1, -0.2, 0.3), (0.05, 1.27, -0.1), (-0.2, np.pi / 2 - 1e-3, 0.4), (0.0, 1.57, 0.0)]:
        rot = matrix_from_rpy(*rpy)
        np.testing.assert_allclose(rpy_from_matrix(rot), rpy, atol=1e-9)
        np.testing.assert_allclose(rpy_scalar(rot.tolist()), rpy, atol=1e-9)


def test_pitch_is_positive_nose_up(sim):
    pose = biped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    state = sim.state()
    assert state.pitch == pytest.approx(pose.pitch) and state.pitch > 1.0
    nose = state.base_rot[:, 0]
    assert nose[2] > 0.9  # the body x axis points up


def test_rpy_rates_integrate_the_angular_velocity():
    rpy = np.array([0.1, 1.2, -0.2])
    omega = np.array([0.3, -0.5, 0.2])
    dt = 1e-6
    rot = matrix_from_rpy(*rpy)
    skew = np.array([[0, -omega[2], omega[1]], [omega[2], 0, -omega[0]], [-omega[1], omega[0], 0]])
    later = rpy_from_matrix((np.eye(3) + dt * skew) @ rot)
    np.testing.assert_allclose((later - rpy) / dt, rpy_rates(omega, rpy), atol=1e-4)


def test_angular_velocity_frames(sim):
    pose = quadruped_stance()
    quat = quat_from_rpy(0.0, 0.0, np.pi / 2)  # yawed 90 degrees
    sim.reset(pose.q, pose.base_pos + [0, 0, 0.5], quat, base_vel=[0, 0, 0, 1.0, 0, 0])
    state = sim.state()
    np.testing.assert_allclose(state.omega_body, [1, 0, 0])
    np.testing.assert_allclose(state.omega_world, [0, 1, 0], atol=1e-12)


def test_contact_and_fall_flags(sim):
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.step(200)
    state = sim.state()
    assert state.foot_contact.all() and not state.stick_contact.any() and not state.fallen
    sim.reset(pose.q, [0, 0, 0.04], quat_from_rpy(np.pi, 0, 0))  # upside down on its back
    sim.step(100)
    assert sim.state().fallen


def test_non_finite_physics_is_flagged(sim):
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    assert sim.state().finite
    sim.data.qvel[7] = np.nan
    sim.step(1)
    assert not sim.state().finite  # MuJoCo reset the state; the flag remembers
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    assert sim.state().finite


def test_same_start_same_trajectory():
    runs = []
    for _ in range(2):
        sim = Simulator()
        pose = quadruped_stance()
        sim.reset(pose.q + 0.05, pose.base_pos + [0, 0, 0.01], pose.base_quat)
        sim.command(pose.q)
        sim.step(1000)
        runs.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_ctrl_sequence_equals_held_commands(sim):
    pose = quadruped_stance()
    targets = pose.q + 0.1 * np.sin(np.linspace(0, 1, 10))[:, None]
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.step_ctrl_sequence(sim.position_targets_to_ctrl(targets))
    a = sim.data.qpos.copy()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    for row in targets:
        sim.command(row)
        sim.step(1)
    np.testing.assert_array_equal(a, sim.data.qpos)


def test_ctrl_sequence_wants_one_row_of_12_per_tick(sim):
    with pytest.raises(ValueError, match=r"\(n, 12\)"):
        sim.step_ctrl_sequence(np.zeros(12))


def test_state_reads_the_law_of_its_fields(sim):
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos + [0, 0, 0.05], pose.base_quat, base_vel=[0.1, 0, 0, 0.3, -0.2, 0.5])
    sim.step(20)
    state = sim.state()
    np.testing.assert_array_equal(state.omega_world, state.base_rot @ state.omega_body)  # to the bit
    assert state.foot_contact.shape == (4,) and state.stick_contact.shape == (2,)


def test_held_targets_read_back_the_command(sim):
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.command(pose.q + 0.1)
    np.testing.assert_allclose(sim.held_targets(), pose.q + 0.1)


def test_bad_options_are_refused():
    from arrl.model.builder import ModelOptions

    with pytest.raises(ValueError):
        Simulator(options=ModelOptions(timestep=0.01))
    with pytest.raises(ValueError):
        Simulator().set_gains(-1.0, 1.0)
