"""One controller stack on the Robot interface: MPC, transitions, the walking controller, the mode machine."""

import copy
from dataclasses import replace

import numpy as np
import pytest

from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion
from arrl.envs.bipedal import BipedalWalkConfig, BipedalWalkEnv, reward_terms, walk_controller
from arrl.experiments.rollout import read_params_file
from arrl.modes.machine import Kneel, ModeMachine, StandUp, StopTrot, Trot, Walk
from arrl.modes.transition import TransitionConfig, quad_to_biped
from arrl.model.interface import LegCommand, RobotReading
from arrl.sim.sim_robot import SimRobot
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance

SINE = read_params_file("src/arrl/robots/mini_cheetah/theta/sine.json")[1]


class AttitudeOnly:
    """A robot that reports attitude and joints but no state estimate (as the LCM bridge does today)."""

    def __init__(self, sim):
        self.sim, self.params, self.dt, self.support = sim, sim.params, sim.dt, sim.support

    def read(self):
        r = self.sim.read()
        return RobotReading(r.time, r.rpy, r.omega_world, r.q, r.qd)

    def send(self, command):
        self.sim.send(command)


def _walking_robot(seed=0):
    """The env just reset into the bipedal stance, and a copy of its simulator in that same state."""
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    env.reset(seed=seed)
    return env, copy.deepcopy(env.sim)


def test_the_machine_walks_exactly_the_env_episode():
    """The env, the demo's Walk mode and the deployment runtime step one WalkController: from the
    same state, the same policy gives the same steps, return and distance, to the bit."""
    env, sim = _walking_robot(seed=3)
    policy = lambda obs: 0.05 * np.sin(np.arange(8) + 10 * float(obs[1]))  # noqa: E731  any deterministic policy
    total, obs, steps = 0.0, env._observation(), 0
    for _ in range(150):
        obs, reward, terminated, _, info = env.step(policy(obs))
        total, steps = total + reward, steps + 1
        assert not terminated
    config = env.config
    reward = lambda state, x0, a, hit: sum(reward_terms(config, state, x0, a, hit).values())  # noqa: E731
    walk = Walk(walk_controller(config, SINE), policy, seconds=150 * 0.02, reward=reward)
    result = ModeMachine(sim, [walk]).run()["walk"]
    assert result["success"] and result["seconds"] == pytest.approx(3.0)
    assert result["return"] == total and result["distance"] == info["distance"]
    np.testing.assert_array_equal(sim.q, env.sim.q)


def test_graceful_stop_then_kneel_ends_on_four_legs_from_the_stance_targets():
    _, sim = _walking_robot(seed=1)
    walker = walk_controller(BipedalWalkConfig(gait="sine"), SINE)  # its own stop: 2 s
    policy = lambda obs: np.full(8, 0.03)  # noqa: E731  a residual the stop must fade out
    sent = []
    # the way down's schedule sets the walking controller's stop: 1 s
    modes = [Walk(walker, policy, seconds=1.0), Kneel(policy=policy, config=replace(TransitionConfig(), walk_stop_s=1.0))]
    results = ModeMachine(sim, modes, sample=lambda: sent.append(walker.weights.as_tuple())).run()
    assert results["walk"]["success"] and results["to_quad"]["success"]
    assert walker.stopped and walker.schedule.stop_steps == 50
    assert results["to_quad"]["walk_stop_seconds"] == pytest.approx(1.0)
    assert results["to_quad"]["seconds"] == pytest.approx(1.0 + results["to_quad"]["duration"])
    np.testing.assert_allclose(walker.targets[-1], walker.stance_targets(), atol=1e-12)  # started from the stance
    stop = np.array(sent[50:100])  # the 50 stop steps after 50 walking ones
    assert stop[0].tolist() != [1.0, 1.0, 1.0] and stop[-1].tolist() == [0.0, 0.0, 0.0]
    assert np.all(np.diff(stop, axis=0) <= 1e-12)


def test_the_full_sequence_runs_on_a_profiled_sim_robot():
    """The same modes on the SimRobot of a fixed evaluation profile (heavier links, lossy joints,
    weaker gains, a softer floor), whose model the controllers do not know."""
    robot = SimRobot(profile="heavy_soft")
    robot.new_episode(np.random.default_rng(0))
    robot.set_gains(*robot.options.gains(robot.params))
    settle_in_stance(robot.sim, "quadruped", np.random.default_rng(0), 0.03)
    modes = [Trot(distance=0.3, seconds=4.0), StopTrot(), StandUp()]
    results = ModeMachine(robot, modes, stop_on_failure=True).run()
    assert list(results) == ["trot", "stop", "to_biped"]
    assert all(r["success"] for r in results.values()) and results["trot"]["distance"] >= 0.3


def test_the_machine_ends_at_the_first_failure_and_refuses_twin_names():
    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.03)
    results = ModeMachine(sim, [Trot(distance=5.0, seconds=0.5), StopTrot()], stop_on_failure=True).run()
    assert list(results) == ["trot"] and not results["trot"]["success"]  # 5 m in 0.5 s: failed, nothing after
    with pytest.raises(ValueError, match="names must differ"):
        ModeMachine(sim, [Trot(), Trot()])


def test_mpc_and_transitions_refuse_a_robot_without_a_state_estimate():
    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.03)
    with pytest.raises(ValueError, match="state estimate"):
        ConvexMPCLocomotion(AttitudeOnly(sim))
    with pytest.raises(ValueError, match="state estimate"):
        quad_to_biped(AttitudeOnly(sim))


def test_mpc_bias_torques_from_its_own_model_match_the_simulators():
    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.05)
    sim.data.qvel[:] = np.random.default_rng(1).normal(0.0, 0.5, sim.model.nv)  # velocity products too
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)
    state = sim.state()
    mpc = ConvexMPCLocomotion(sim)
    own = mpc._bias_torques(state.__class__(**{**state.__dict__, "bias_torque": None}))
    np.testing.assert_allclose(own.ravel(), state.bias_torque, atol=1e-10)
    assert np.abs(state.bias_torque).max() > 0.1


def test_simulator_send_plays_the_full_leg_controller_law():
    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.0)
    q = sim.q
    kp, kd = np.full(12, 30.0), np.full(12, 0.5)
    qd_des, tau_ff = np.linspace(-1, 1, 12), np.linspace(0.5, -0.5, 12)
    sim.send(LegCommand(np.tile(q + 0.01, (3, 1)), kp, kd, qd_des, tau_ff))
    np.testing.assert_allclose(sim.data.ctrl[:12], kp * (q + 0.01) + kd * qd_des + tau_ff)
    assert sim.time == pytest.approx(0.5 + 3 * sim.dt)
