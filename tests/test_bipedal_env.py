"""The bipedal env: gymnasium API, determinism, the standing score, residual semantics, reward and termination,
the stand-up reset, the graceful stop, and config validation."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import arrl.envs  # noqa: F401  (registers the env)
from arrl.controllers.base_controller import BaseControllerConfig, THETA_NAMES
from arrl.envs.bipedal import OBSERVATION_NAMES, BipedalWalkConfig, BipedalWalkEnv
from arrl.model.params import JOINT_NAMES

PD_ONLY = (0.0, 0.0, 0.02, 0.002, 0.0, 0.0, 0.0)
SINE = (0.481, 13.5, 0.02, 0.002, 0.0, 0.0, 0.046)  # a walking Sine gait found by CMA


def test_env_checker_passes_through_the_registry():
    env = gym.make("arrl/BipedalWalk-v0", gait="sine", theta=SINE)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (14,) and env.action_space.shape == (8,)
    assert len(OBSERVATION_NAMES) == 14
    env.close()


def test_same_seed_and_actions_give_identical_episodes():
    def run():
        env = BipedalWalkEnv(gait="rose", theta=SINE)
        rng = np.random.default_rng(7)
        obs, _ = env.reset(seed=3)
        trace = [obs]
        rewards = []
        for _ in range(60):
            obs, reward, *_ = env.step(rng.uniform(-1, 1, 8).astype(np.float32))
            trace.append(obs)
            rewards.append(reward)
        return np.array(trace), np.array(rewards)

    (obs_a, rew_a), (obs_b, rew_b) = run(), run()
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)


def test_reset_seed_draws_the_settle():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY)
    first = [env.reset(seed=s)[0] for s in range(6)]
    again = [env.reset(seed=s)[0] for s in range(6)]
    np.testing.assert_array_equal(first, again)
    assert len({o.tobytes() for o in first}) > 1  # different seeds, different settles


def test_reset_option_fixes_the_settle():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY)
    _, info = env.reset(seed=0, options={"settle_ticks": 7})
    assert info["settle_ticks"] == 7 and env.sim.time == pytest.approx(7 * env.sim.dt)
    assert env.reset(seed=0)[1]["settle_ticks"] in range(1, 11)


def test_standing_still_scores_about_1000_per_1000_steps():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY)
    env.reset(seed=0)
    total, steps = 0.0, 0
    truncated = terminated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.zeros(8))
        total += reward
        steps += 1
    print(f"standing still: return {total:.1f} over {steps} steps")
    assert steps == 1000 and truncated and not terminated
    assert 1000 < total < 1100  # 0.55 m height + 0.5 alive per step
    assert abs(info["distance"]) < 0.02 and not info["fallen"]


def test_reward_is_the_sum_of_its_terms_per_eq3():
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    env.reset(seed=0)
    action = np.array([0.5, -0.3, 0.1, 0.0, 0.2, 0.2, 0.0, 0.0], np.float32)
    _, reward, _, _, info = env.step(action)
    terms = info["reward_terms"]
    assert set(terms) == {"height", "front_action", "distance", "cost_l", "alive"}
    assert reward == pytest.approx(sum(terms.values()))
    assert terms["front_action"] == pytest.approx(-0.25 * 0.5)
    assert terms["height"] == pytest.approx(info["height"]) and terms["alive"] == 0.5
    assert terms["distance"] == pytest.approx(info["distance"])
    assert info["x"] - info["distance"] == pytest.approx(env.unwrapped._x_start)


def test_reaching_a_target_range_costs_cost_l():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY, residual_scale=1.0, residual_form="integrated")
    env.reset(seed=0)
    hit = []
    for _ in range(10):  # +0.4 rad a step on the FR abduction: past its range's top (0.8) in 3 steps
        _, _, _, _, info = env.step(np.array([1, 0, 0, 0, 0, 0, 0, 0], np.float32))
        hit.append(info["reward_terms"]["cost_l"])
    assert hit[0] == 0.0 and hit[-1] == pytest.approx(-0.1)


def test_additive_residual_moves_this_steps_targets_only():
    env = BipedalWalkEnv(gait=None, theta=(0.0,) * 7, residual_form="additive")  # no PD, no gait
    env.reset(seed=0)
    sim = env.sim
    rest = env.controller.stance_targets()
    fr_hip, rr_hip, rl_knee = (JOINT_NAMES.index(n) for n in ("FR_hip", "RR_hip", "RL_knee"))
    env.step(np.array([0, 0, 1, 0, 1, 0, 0, -1], np.float32))
    q_des = sim.held_targets()
    assert q_des[fr_hip] - rest[fr_hip] == pytest.approx(0.2 * 0.4)  # k_a on a front joint
    assert q_des[rr_hip] - rest[rr_hip] == pytest.approx(0.2 * 0.75)  # k_h on a hind joint
    assert q_des[rl_knee] - rest[rl_knee] == pytest.approx(-0.2 * 0.75)
    env.step(np.zeros(8, np.float32))
    np.testing.assert_allclose(sim.held_targets(), rest, atol=1e-12)  # nothing carried over
    assert env.hind_offset == pytest.approx([0.0] * 4)


def test_additive_residual_is_bounded_per_joint():
    env = BipedalWalkEnv(gait=None, theta=(0.0,) * 7, residual_form="additive", hind_action_gain=5.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0, 0, 0, 0, 0, 0, 1, 1], np.float32))
    knees = env.sim.held_targets()[[JOINT_NAMES.index("RR_knee"), JOINT_NAMES.index("RL_knee")]]
    assert knees == pytest.approx([-0.05, -0.05])  # the knees' target range ends there
    assert info["limit_hit"] and info["reward_terms"]["cost_l"] == pytest.approx(-0.1)


def test_residual_semantics_front_increment_and_hind_offset():
    # no PD: only the policy moves the arms
    env = BipedalWalkEnv(gait=None, theta=(0.0,) * 7, residual_form="integrated")
    env.reset(seed=0)
    sim = env.sim
    rest = env.controller.stance_targets()
    env.step(np.array([0, 0, 1, 0, 0, 0, 0, 0], np.float32))
    q_des = sim.data.ctrl[:12] / sim.options.gains(sim.params)[0]  # ctrl = kp q_des (qd_des = 0, no feed-forward)
    assert q_des[JOINT_NAMES.index("FR_hip")] - rest[JOINT_NAMES.index("FR_hip")] == pytest.approx(0.2 * 0.4)
    for _ in range(9):
        env.step(np.array([0, 0, 0, 0, 1, 0, 0, 0], np.float32))
    assert env.hind_offset == pytest.approx([0.2 * 0.1 * 9, 0, 0, 0])
    for _ in range(40):
        env.step(np.array([0, 0, 0, 0, 1, 0, 0, 0], np.float32))
    assert env.hind_offset[0] == pytest.approx(0.6)  # clipped
    q_des = sim.data.ctrl[:12] / sim.options.gains(sim.params)[0]
    assert q_des[JOINT_NAMES.index("RR_hip")] == pytest.approx(rest[JOINT_NAMES.index("RR_hip")] + 0.6)


def test_pure_rl_turns_the_base_controller_off():
    env = BipedalWalkEnv(gait="sine", theta=SINE, base_controller=False)
    assert env.residual_scale == 1.0 and env.gait is None and not env.base_controller_on
    env.reset(seed=0)
    np.testing.assert_array_equal(env.controller.theta, np.zeros(len(THETA_NAMES)))
    assert BipedalWalkEnv(gait="sine").residual_scale == 0.2


def test_hind_hips_only_has_six_actions():
    env = BipedalWalkEnv(gait="sine", theta=SINE, hind_hips_only=True, residual_form="integrated")
    assert env.action_space.shape == (6,)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.ones(6, np.float32))
    assert env.hind_offset[2:] == pytest.approx([0.0, 0.0])  # knees untouched



def test_observed_gait_state_is_the_offsets_and_the_clock():
    env = BipedalWalkEnv(gait="sine", theta=SINE, observe_gait_state=True, residual_form="integrated")
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (20,) and obs[14:18] == pytest.approx(np.zeros(4))
    phases = []
    for _ in range(20):
        obs, *_ = env.step(np.full(8, 0.5, np.float32))
        assert obs[14:18] == pytest.approx(env.hind_offset, abs=1e-6)
        assert obs[18] ** 2 + obs[19] ** 2 == pytest.approx(1.0, abs=1e-5)
        phases.append(np.arctan2(obs[18], obs[19]))
    assert len(set(np.round(phases, 3))) > 5  # the clock runs
    plain, _ = BipedalWalkEnv(gait="sine", theta=SINE).reset(seed=0)
    assert plain.shape == (14,)

def test_set_theta_applies_from_the_next_reset():
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    env.reset(seed=0)
    new = np.array([1.0, 10.0, 0.05, 0.0, 0.0, 0.0, 0.02])
    env.set_theta(new)
    np.testing.assert_array_equal(env.theta, new)
    np.testing.assert_allclose(env.controller.theta, SINE)  # the running episode keeps its theta'
    env.reset(seed=0)
    np.testing.assert_allclose(env.controller.theta, new)
    with pytest.raises(ValueError):
        env.set_theta([0.0] * 6)


def test_episode_ends_when_pitch_leaves_its_band():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY, pitch_limit=0.05, residual_scale=1.0)
    env.reset(seed=0)
    for step in range(200):  # bend both hind hips forward: the torso tips
        _, _, terminated, truncated, info = env.step(np.array([0, 0, 0, 0, 1, 1, 0, 0], np.float32))
        if terminated:
            break
    assert terminated and not truncated and abs(info["pitch_error"]) > 0.05


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="unknown gait"):
        BipedalWalkEnv(gait="hop")
    with pytest.raises(ValueError, match="reset_mode"):
        BipedalWalkEnv(reset_mode="teleport")
    with pytest.raises(ValueError, match="out of range"):
        BipedalWalkEnv(gait="triangle", theta=SINE)
    with pytest.raises(ValueError, match="front_reference"):
        BipedalWalkEnv(controller=BaseControllerConfig(front_reference="guess"))


def test_pickled_env_continues_identically():
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    env.reset(seed=1)
    for _ in range(30):
        env.step(np.zeros(8))
    copy = pickle.loads(pickle.dumps(env))
    a = [env.step(np.full(8, 0.1))[:2] for _ in range(20)]
    b = [copy.step(np.full(8, 0.1))[:2] for _ in range(20)]
    for (obs_a, r_a), (obs_b, r_b) in zip(a, b):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert r_a == r_b


def test_transition_reset_stands_up_from_four_legs_and_balances():
    env = BipedalWalkEnv(gait=None, theta=PD_ONLY, reset_mode="transition")
    obs, info = env.reset(seed=0)
    stance_pitch = BipedalWalkEnv(gait=None, theta=PD_ONLY).reset(seed=0)[0][1]
    assert info["transition_success"] and info["transition_duration"] > 1.0
    assert env.sim.time > 1.0  # it stood up; a stance spawn settles for 10 ticks at most
    assert obs[1] == pytest.approx(stance_pitch, abs=0.1) and env.robot.true_state().height > 0.45  # on two legs
    for _ in range(100):  # 2 s of PD balance from where the stand-up ended
        _, _, terminated, _, info = env.step(np.zeros(8))
        assert not terminated
    assert info["height"] > 0.45 and abs(info["pitch_error"]) < 0.1


def test_reset_refuses_an_unknown_option():
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    with pytest.raises(ValueError, match="from_current_state"):  # the demo's harness is the mode machine now
        env.reset(seed=0, options={"from_current_state": True})


@pytest.mark.parametrize("field, value", [
    ("residual_form", "sideways"), ("reset_mode", "teleport"), ("residual_scale", -0.1), ("max_steps", 0),
    ("settle_ticks", (5, 2)), ("pitch_limit", 0.0), ("policy_dt", -0.02), ("hind_offset_limit", 0.0),
    ("hind_action_gain", 0.0), ("gait", "hop"), ("theta", (0.0,) * 6), ("profile", "windy"),
])
def test_config_refuses_a_bad_value_naming_its_field(field, value):
    with pytest.raises(ValueError, match=field):
        BipedalWalkConfig(**{field: value})


def test_rgb_array_render():
    env = BipedalWalkEnv(gait="sine", theta=SINE, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (480, 640, 3) and frame.std() > 0
