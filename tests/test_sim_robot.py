"""The simulated robot under a profile: each sensor and actuation axis does what it claims, and the
env on a randomised profile stays reproducible."""

from dataclasses import replace

import numpy as np
import pytest

from arrl.envs.bipedal import BipedalWalkEnv
from arrl.model.params import JOINT_NAMES
from arrl.model.poses import biped_stance
from arrl.sim.profiles import ProfileDraw
from arrl.sim.sim_robot import SimRobot

KP = 80.0


def _robot(**axes) -> SimRobot:
    robot = SimRobot()
    draw = replace(ProfileDraw.identity(robot.sim.model.nbody - 1), **axes)
    robot.use_draw(draw)
    pose = biped_stance()
    robot.sim.reset(pose.q, pose.base_pos, pose.base_quat)
    robot.set_gains(KP, 1.0)
    return robot


def _targets(j: int) -> np.ndarray:
    return np.full((10, len(JOINT_NAMES)), 0.01 * j)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_latency_k_delays_the_executed_command_by_exactly_k_steps(k):
    robot = _robot(latency_steps=k)
    held = robot.sim.data.ctrl[:12].copy()
    for j in range(6):
        robot.send(_targets(j))
        executed = robot.sim.data.ctrl[:12]  # the last tick's command of this step
        expected = held if j < k else KP * _targets(j - k)[-1]
        np.testing.assert_allclose(executed, expected, atol=1e-12)


def test_under_latency_a_commands_gains_reach_the_joints_with_its_targets():
    """A switch from position mode to torque mode (the MPC after a transition): for the k steps
    the old commands still run, the joints keep their gains; a torque command is never played
    through position gains, nor a position command through zero ones."""
    from arrl.model.interface import LegCommand

    k = 2
    robot = _robot(latency_steps=k)
    position = LegCommand(_targets(1), np.full(12, KP), np.full(12, 1.0))
    torque = LegCommand(np.zeros((10, 12)), np.zeros(12), np.full(12, 0.5), tau_ff=np.full((10, 12), 3.0))
    for _ in range(k + 1):
        robot.send(position)
    for j in range(k + 1):
        robot.send(torque)
        kp, kd = robot.sim.gains
        executed = robot.sim.data.ctrl[:12]
        if j < k:  # still the position commands, under their own gains
            assert kp.tolist() == [KP] * 12 and kd.tolist() == [1.0] * 12
            np.testing.assert_allclose(executed, KP * _targets(1)[-1], atol=1e-12)
        else:  # the torque command, under its own
            assert kp.tolist() == [0.0] * 12 and kd.tolist() == [0.5] * 12
            np.testing.assert_allclose(executed, 3.0, atol=1e-12)


def test_imu_bias_shifts_the_observed_angles_and_rates_by_that_bias():
    bias = np.array([0.01, 0.03, -0.02, 0.1, -0.2, 0.05])
    robot = _robot(imu_bias=bias)
    robot.sim.step(5)
    true, seen = robot.true_state(), robot.read_state()
    np.testing.assert_allclose(seen.rpy - true.rpy, bias[:3], atol=1e-12)
    np.testing.assert_allclose(seen.omega_world - true.omega_world, bias[3:], atol=1e-12)
    np.testing.assert_array_equal(seen.q, true.q)


def test_imu_noise_has_its_std():
    robot = _robot(imu_noise=np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0]))
    errors = [robot.read_state().pitch - robot.true_state().pitch for _ in range(4000)]
    assert np.std(errors) == pytest.approx(0.05, rel=0.05) and abs(np.mean(errors)) < 0.005


def test_encoder_offset_is_seen_and_moves_the_physical_joint_the_other_way():
    offset = np.linspace(-0.05, 0.05, 12)
    robot = _robot(encoder_offset=offset)
    np.testing.assert_allclose(robot.read_state().q - robot.true_state().q, offset, atol=1e-12)
    targets = np.tile(biped_stance().q, (10, 1))
    robot.send(targets)
    # the joint's PD closes on its encoder: it holds the target in encoder terms, q_des - offset in truth
    np.testing.assert_allclose(robot.sim.held_targets(), targets[-1] - offset, atol=1e-12)


def test_gain_mismatch_scales_the_gains_the_joints_apply():
    robot = _robot(kp_scale=0.9, kd_scale=1.2)
    robot.send(np.zeros((1, 12)))
    np.testing.assert_allclose(-robot.sim.model.actuator_biasprm[:12, 1], 0.9 * KP)
    np.testing.assert_allclose(robot.sim.data.ctrl[:12], 0.0)


def test_randomised_env_is_reproducible_from_its_seed_and_draws_a_new_robot_per_episode():
    def masses(seed):
        env = BipedalWalkEnv(gait="sine", profile="randomised:0.1")
        out = []
        for i in range(2):
            env.reset(seed=seed + i)
            rewards = [env.step(np.zeros(8, np.float32))[1] for _ in range(20)]
            out.append((env.sim.model.body_mass.copy(), rewards, env.robot.latency_steps))
        return out

    a, b, c = masses(4), masses(4), masses(5)
    for (ma, ra, la), (mb, rb, lb) in zip(a, b):
        np.testing.assert_array_equal(ma, mb)
        assert ra == rb and la == lb
    assert not np.array_equal(a[0][0], a[1][0])  # a fresh robot each episode
    assert not np.array_equal(a[0][0], c[0][0])


def test_nominal_env_consumes_no_randomness_for_its_robot():
    env = BipedalWalkEnv(gait="sine")
    env.reset(seed=1)
    state = env.np_random.bit_generator.state
    fresh = BipedalWalkEnv(gait="sine")
    fresh.reset(seed=1)
    assert fresh.np_random.bit_generator.state == state
    assert env.robot.draw.is_identity


def test_sensor_errors_reach_the_base_controller_as_well_as_the_policy():
    env = BipedalWalkEnv(gait="sine", profile="sensor_lag")
    obs, info = env.reset(seed=0)
    true = env.robot.true_state()
    assert obs[1] != pytest.approx(true.pitch, abs=1e-3)  # the policy's pitch is the sensed one
    assert env.controller.pitch_ref == pytest.approx(float(obs[1]), abs=1e-6)  # and so is the controller's
    assert info["latency_steps"] == 1


def test_an_episode_does_not_depend_on_the_episodes_before_it():
    from arrl.envs.episodes import run_episodes

    env = BipedalWalkEnv(gait="sine", profile="randomised:0.1", max_steps=100)
    first = run_episodes(env, None, 2, seed=5)
    run_episodes(env, None, 1, seed=9)  # another robot in between
    again = run_episodes(env, None, 2, seed=5)
    assert first["returns"] == again["returns"]


@pytest.mark.parametrize("direction", [0.0, np.pi / 2])
def test_a_push_applies_its_impulse_at_its_time_and_moves_the_torso_its_way(direction):
    """The torso is pushed by impulse / 0.1 s, horizontally in the push's direction, over the
    commands that start in [push_time, push_time + 0.1 s): in all, the impulse; the pushed torso
    then lies ahead of the unpushed one's in that direction."""
    hold = np.tile(biped_stance().q, (10, 1))

    def run(**push):
        robot = _robot(**push)
        trunk, impulse = robot.sim.trunk_id, np.zeros(3)
        for _ in range(25):
            robot.send(hold)
            impulse += robot.sim.data.xfrc_applied[trunk, :3] * 10 * robot.dt
            if robot.sim.time < 0.2 - 1e-9:
                assert not robot.sim.data.xfrc_applied.any()  # not before push_time
        return impulse, robot.sim.data.qpos[:2].copy()

    impulse, pushed = run(push_impulse=2.0, push_direction=direction, push_time=0.2)
    np.testing.assert_allclose(impulse, 2.0 * np.array([np.cos(direction), np.sin(direction), 0.0]), atol=1e-9)
    _, still = run()
    moved = pushed - still
    assert moved @ np.array([np.cos(direction), np.sin(direction)]) > 0.01  # m, its way
