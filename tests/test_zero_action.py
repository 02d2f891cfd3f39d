"""The black-box phases' agent drives SB3 callbacks as SB3's own loops do (learning/zero_action.py)."""

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from arrl.controllers.base_controller import mid_theta
from arrl.envs.run import make_env
from arrl.learning.zero_action import ZeroActionAgent
from runs import EPISODE, tiny


class _Recorder(BaseCallback):
    """What a callback sees: rollout starts, steps with their infos, and the theta' each episode ran with."""

    def __init__(self, hand_out=None):
        super().__init__()
        self.events, self.infos, self.thetas = [], 0, []
        self.hand_out = hand_out

    def _on_training_start(self) -> None:
        self.events.append("start")

    def _on_rollout_start(self) -> None:
        self.events.append("rollout")

    def _on_step(self) -> bool:
        self.events.append("step")
        self.infos += len(self.locals["infos"])
        ends = [info["episode_end"] for info in self.locals["infos"] if "episode_end" in info]
        assert len(ends) == 1 and "episode_end" in self.locals["infos"][-1]  # one episode, ended by its last step
        self.thetas.append(ends[0]["theta"])
        if self.hand_out is not None:
            self.training_env.env_method("set_theta", self.hand_out)
        return True

    def _on_training_end(self) -> None:
        self.events.append("end")


def _agent(until=lambda: False):
    config = tiny(agent="none", optimiser="cmaes", gait="rose")
    env = make_env(config)
    env.reset(seed=config.seed)
    return ZeroActionAgent(env, mid_theta("rose"), resets=lambda: {}, until=until)


def test_each_episode_is_one_rollout_of_one_step_per_env_step_and_the_events_come_after_the_last_too():
    agent, recorder = _agent(), _Recorder()
    agent.learn(2 * EPISODE, recorder)  # whole episodes until the budget is spent
    episodes = len(recorder.thetas)
    assert recorder.events == ["start"] + ["rollout", "step"] * episodes + ["rollout", "end"]
    assert recorder.infos == agent.num_timesteps >= 2 * EPISODE > agent.num_timesteps - EPISODE


def test_theta_handed_out_applies_from_the_next_episode_and_until_ends_the_phase():
    other = mid_theta("rose") * 1.01
    recorder = _Recorder(hand_out=other)
    agent = _agent(until=lambda: len(recorder.thetas) >= 3)
    agent.learn(10**9, recorder)
    assert len(recorder.thetas) == 3
    assert np.allclose(recorder.thetas[0], mid_theta("rose")) and np.allclose(recorder.thetas[1], other)
    assert recorder.events[-2:] == ["rollout", "end"]
