"""Agents by name, TD3's residual penalty (learning/residual_td3.py) and ARS as the trainer drives it."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from arrl.learning.agents import make_agent
from arrl.learning.rl_config import RLConfig
from arrl.learning.residual_td3 import ResidualTD3

SMALL = dict(learning_starts=50, batch_size=32, net_arch=(16, 16), zero_init_residual=False)


def rl_config(**fields) -> RLConfig:
    """An RLConfig from its fields by name, each section's in the flat form of older files."""
    return RLConfig.from_dict(fields)


def pendulum():
    return DummyVecEnv([lambda: gym.make("Pendulum-v1")])


def trained(name: str, steps: int = 300, **rl):
    model = make_agent(name, pendulum(), rl_config(**{**SMALL, **rl}), seed=3, total_steps=steps)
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
        make_agent("sac", pendulum(), rl_config(**SMALL, residual_penalty=0.3), seed=0, total_steps=100)
    with pytest.raises(ValueError, match=">= 0"):
        ResidualTD3("MlpPolicy", pendulum(), residual_penalty=-1.0)


def test_a_warmup_on_the_policy_plays_the_zero_residual_with_its_noise_not_uniform_actions():
    zero = {**SMALL, "zero_init_residual": True, "learning_starts": 200}
    uniform = trained("td3", steps=100, **zero)  # both still in the warm-up: no update yet
    policy = trained("td3", steps=100, **zero, warmup="policy")
    stored = lambda model: model.replay_buffer.actions[:100, 0]  # noqa: E731 (in [-1, 1], scaled)
    assert np.std(stored(uniform)) > 0.4  # uniform in [-1, 1]: std 0.58
    assert 0.05 < np.std(stored(policy)) < 0.15  # 0 + N(0, 0.1)
    assert torch.equal(actor_vector(uniform), actor_vector(policy))  # no update yet in either
    with pytest.raises(ValueError, match="no warm-up on its policy"):
        make_agent("sac", pendulum(), rl_config(**SMALL, warmup="policy"), seed=0, total_steps=100)
    with pytest.raises(ValueError, match="rl.off_policy.warmup"):
        rl_config(warmup="gentle")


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


class _Recorder(BaseCallback):
    """Counts what the trainer's callback relies on: steps with their infos, and rollout starts."""

    def __init__(self):
        super().__init__()
        self.steps = self.starts = self.episodes = 0
        self.timesteps_at_start = []

    def _on_rollout_start(self) -> None:
        self.starts += 1
        self.timesteps_at_start.append(self.model.num_timesteps)

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        assert len(infos) == 1
        self.steps += 1
        self.episodes += "terminal_observation" in infos[0]  # SB3 VecEnvs set it on the last step alone
        return True


def test_ars_is_sb3_contribs_search_and_its_callback_sees_every_counted_step():
    from sb3_contrib import ARS

    from arrl.learning.residual_ars import ResidualARS

    config = rl_config(n_delta=2, delta_std=0.05)
    ours = make_agent("ars", pendulum(), config, seed=3, total_steps=1600)
    assert isinstance(ours, ResidualARS) and not np.any(ours.policy.parameters_to_vector())  # a zero residual
    recorder = _Recorder()
    ours.learn(1600, callback=recorder)  # two iterations of 4 candidates x one 200-step episode
    # built after ours has learnt: each seeds torch's global generator
    reference = ARS("LinearPolicy", pendulum(), n_delta=2, n_top=1, delta_std=0.05, learning_rate=0.02, seed=3,
                    device="cpu")
    reference.learn(1600)
    assert np.array_equal(ours.policy.parameters_to_vector(), reference.policy.parameters_to_vector())
    assert np.any(ours.policy.parameters_to_vector())
    assert recorder.steps == ours.num_timesteps == 1600 and recorder.episodes == 8
    assert recorder.starts == 2 and recorder.timesteps_at_start == [0, 800]  # once per iteration, before it plays


def test_ars_envs_play_the_policy_the_agent_would():
    """play_linear, the trainer's envs' way to play a candidate whole, acts as the ARS policy's predict."""
    import copy

    from arrl.envs.bipedal import BipedalWalkEnv
    from arrl.learning.vec_env import EpisodeMonitor

    env = EpisodeMonitor(BipedalWalkEnv(gait="rose", max_steps=40, profile="randomised:0.1"))
    model = make_agent("ars", DummyVecEnv([lambda: env]), rl_config(n_delta=2), seed=0, total_steps=1000)
    weights = np.random.default_rng(1).normal(0.0, 0.05, model.policy.parameters_to_vector().shape)
    model.policy.load_from_vector(weights)
    env.reset(seed=7)
    twin = copy.deepcopy(env)
    [end] = env.play_linear([[weights.reshape(8, -1).astype(np.float32)]], model.action_space.low,
                            model.action_space.high)
    obs, _ = twin.reset()
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = twin.step(action)
        if terminated or truncated:
            break
    assert end["length"] == info["episode_end"]["length"] and np.any(model.predict(obs)[0])
    assert end["return"] == pytest.approx(info["episode_end"]["return"], rel=1e-6)


def test_ars_settings_resolve_and_refuse_bad_values():
    assert rl_config().ars.n_top == 4 and rl_config(n_delta=3).ars.n_top == 1
    assert rl_config(n_delta=8, n_top=8).ars.n_top == 8
    for bad, match in (({"n_top": 9}, "n_top must be an integer in"), ({"n_top": 0}, "n_top"),
                       ({"delta_std": 0.0}, "delta_std must be > 0"), ({"n_delta": 0}, "n_delta must be an integer"),
                       ({"candidate_episodes": 0}, "candidate_episodes")):
        with pytest.raises(ValueError, match=match):
            rl_config(**bad)
    with pytest.raises(ValueError, match="no residual penalty"):
        make_agent("ars", pendulum(), rl_config(residual_penalty=0.3), seed=0, total_steps=100)


class _Order(DummyVecEnv):
    """Pendulum that notes when a step is sent and when its results are collected."""

    def __init__(self, log):
        super().__init__([lambda: gym.make("Pendulum-v1")])
        self.log = log

    def step_async(self, actions):
        self.log.append("send")
        super().step_async(actions)

    def step_wait(self):
        self.log.append("collect")
        return super().step_wait()


@pytest.mark.parametrize("name", ["td3", "sac"])
def test_overlapped_updates_run_while_a_step_is_out_one_update_behind(name):
    log = []
    model = make_agent(name, _Order(log), rl_config(**SMALL, overlap_updates=True), seed=3, total_steps=120)
    train = type(model).__mro__[2].train  # SB3's own update, below the mixin

    def noted(self, *args, **kwargs):
        log.append("update")
        return train(self, *args, **kwargs)

    type(model).__mro__[2].train = noted
    try:
        model.learn(120)
    finally:
        type(model).__mro__[2].train = train
    steps = "".join({"send": "s", "collect": "c", "update": "u"}[e] for e in log)
    assert steps.count("u") == 120 - SMALL["learning_starts"] - 1  # the last one still pending
    assert "suc" in steps and "cu" not in steps  # every update between a send and its collect
    assert model._pending_updates is not None
    assert model.flush_updates() and not model.flush_updates()
    plain = trained(name, steps=120)
    assert plain._n_updates == model._n_updates  # the same updates, run at another time
    if name == "td3":
        assert not torch.equal(actor_vector(plain), actor_vector(model))


def test_overlap_needs_an_agent_that_has_it():
    with pytest.raises(ValueError, match="cannot overlap"):
        make_agent("stable_baselines3:TD3", pendulum(), rl_config(**SMALL, overlap_updates=True), seed=0, total_steps=100)


def test_the_actor_loss_leaves_the_first_critics_weight_gradients_uncomputed():
    from arrl.learning.agents import freeze_actor

    ours = trained("td3", steps=60, policy_delay=1)  # every update also updates the actor
    sb3 = trained("stable_baselines3:TD3", steps=60, policy_delay=1, learning_rate=1e-3)
    assert torch.equal(actor_vector(ours), actor_vector(sb3))
    first, second = (lambda m: m.critic.q_networks[0][0].weight.grad), (lambda m: m.critic.q_networks[1][0].weight.grad)
    assert torch.equal(second(ours), second(sb3))  # the critic loss's gradient alone, in both
    assert not torch.equal(first(ours), first(sb3))  # SB3's adds the actor loss's, unread
    freeze_actor(ours, True)  # a critic burn-in: the actor loss's only gradients are the critic's
    ours.train(1, 32)
    assert "q1_forward" not in vars(ours.critic)
