"""Agents by name, and TD3's residual penalty (learning/residual_td3.py)."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.vec_env import DummyVecEnv

from arrl.learning.agents import RLConfig, make_agent
from arrl.learning.residual_td3 import ResidualTD3

SMALL = dict(learning_starts=50, batch_size=32, net_arch=(16, 16), zero_init_residual=False)


def pendulum():
    return DummyVecEnv([lambda: gym.make("Pendulum-v1")])


def trained(name: str, steps: int = 300, **rl):
    model = make_agent(name, pendulum(), RLConfig(**{**SMALL, **rl}), seed=3, total_steps=steps)
    model.learn(steps)
    return model


def actor_vector(model):
    return torch.nn.utils.parameters_to_vector(model.actor.parameters()).detach()


def mean_abs_action(model):
    obs = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (256, 3)), dtype=torch.float32)
    with torch.no_grad():
        return float(model.actor(obs).abs().mean())


def test_zero_penalty_is_sb3_td3_exactly():
    ours = trained("td3")
    sb3 = trained("stable_baselines3:TD3", learning_rate=1e-3)  # td3's default rate, given by hand
    assert type(sb3) is TD3 and isinstance(ours, ResidualTD3)
    assert torch.equal(actor_vector(ours), actor_vector(sb3))


def test_penalty_pulls_the_residual_toward_zero():
    plain = trained("td3", steps=600)
    penalised = trained("td3", steps=600, residual_penalty=50.0)
    assert mean_abs_action(penalised) < 0.5 * mean_abs_action(plain)
    assert not torch.equal(actor_vector(penalised), actor_vector(plain))
    assert "q1_forward" not in vars(penalised.critic)  # the swap is undone after each update


def test_penalty_survives_save_and_load(tmp_path):
    model = trained("td3", steps=60, residual_penalty=0.3)
    model.save(tmp_path / "agent.zip")
    assert ResidualTD3.load(tmp_path / "agent.zip", device="cpu").residual_penalty == 0.3


def test_penalty_needs_an_agent_that_has_it():
    with pytest.raises(ValueError, match="no residual penalty"):
        make_agent("sac", pendulum(), RLConfig(**SMALL, residual_penalty=0.3), seed=0, total_steps=100)
    with pytest.raises(ValueError, match=">= 0"):
        ResidualTD3("MlpPolicy", pendulum(), residual_penalty=-1.0)


def test_an_agent_saved_by_sb3_td3_loads_as_plain_td3(tmp_path):
    trained("stable_baselines3:TD3", steps=60).save(tmp_path / "sb3.zip")
    model = ResidualTD3.load(tmp_path / "sb3.zip", env=pendulum(), device="cpu")
    reference = TD3.load(tmp_path / "sb3.zip", env=pendulum(), device="cpu")
    assert model.residual_penalty == 0.0
    before = actor_vector(model)
    for agent in (model, reference):
        agent.set_random_seed(5)
        agent.learn(100)  # past learning_starts (50): the update runs
    assert not torch.equal(actor_vector(model), before)  # it trained
    assert torch.equal(actor_vector(model), actor_vector(reference))  # exactly as SB3's TD3 trains it
    assert torch.equal(torch.nn.utils.parameters_to_vector(model.critic.parameters()),
                       torch.nn.utils.parameters_to_vector(reference.critic.parameters()))
