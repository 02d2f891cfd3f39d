"""sb3-contrib's ARS (Augmented Random Search, Mania et al. 2018) as the trainer drives it.

ARS explores in parameter space: each iteration perturbs the policy's weights in ``n_delta``
random directions, plays each perturbed policy's *mean* action for whole episodes, and steps
along the directions whose +/- pair differed most in return. No noise is added to any step's
joint targets. That matters here: the fast hind gaits fall under per-step action noise of std
0.08 (docs/results/training-history.md, "Why PPO did not walk 1.5 m"), so PPO and TD3 learn a residual that is safe under
their own exploration, which is a slower walk, not the best deterministic one.

What differs from sb3-contrib's loop (the search itself, its directions, steps and update, does not):
- ``on_rollout_start`` runs before the iteration draws its directions, not after, so a checkpoint
  taken there (with the torch RNG) resumes the same directions an uninterrupted run draws;
- on envs that offer :meth:`~arrl.learning.vec_env.EpisodeMonitor.play_linear` (the trainer's),
  each env plays a candidate's episode whole, in its own process, instead of every step going
  through the learner's process (SB3's ``evaluate_policy``): one message per episode, not per step;
  and a direction's + and - candidates play back to back, so a theta' the optimiser hands the envs
  between episodes does not split a pair;
- the callback sees each episode's steps in ``locals["infos"]``, as SB3's own loops give them, so
  the trainer books finished episodes (sb3-contrib's loop passes no locals).
"""

from __future__ import annotations

import torch
from sb3_contrib import ARS


class _RolloutStarted:
    """The callback with ``on_rollout_start`` already called for this iteration."""

    def __init__(self, callback):
        self._callback = callback

    def on_rollout_start(self) -> None:
        pass

    def __getattr__(self, name):
        return getattr(self._callback, name)


class ResidualARS(ARS):
    """sb3-contrib's ARS whose rollouts start first, play whole episodes per env and report every step.

    ``whole_episodes`` False steps every env through SB3's ``evaluate_policy`` instead (the
    benchmark's baseline, ``rl.extra``).
    """

    whole_episodes = True  # class default: an agent saved without the attribute plays whole episodes

    def __init__(self, *args, whole_episodes: bool = True, **kwargs):
        self.whole_episodes = bool(whole_episodes)
        super().__init__(*args, **kwargs)

    def _do_one_update(self, callback, async_eval) -> None:
        callback.on_rollout_start()
        super()._do_one_update(_RolloutStarted(callback), async_eval)

    def _trigger_callback(self, _locals, _globals, callback, n_envs: int) -> None:
        # SB3's evaluate_policy calls this once per env still counting, with that env's info: one step
        callback.update_locals({"infos": [_locals["info"]]})
        self.num_timesteps += 1
        callback.on_step()

    def _linear_shape(self) -> tuple[int, int] | None:
        """(n_action, n_obs) when the policy is one bias-free linear layer on the raw observation."""
        layers = [m for m in self.policy.action_net.modules() if isinstance(m, torch.nn.Linear)]
        if len(layers) != 1 or layers[0].bias is not None or self.n_params != layers[0].weight.numel():
            return None
        return tuple(layers[0].weight.shape)

    def evaluate_candidates(self, candidate_weights, callback, async_eval):
        shape = self._linear_shape()
        env = self.env
        if async_eval is not None or shape is None or not self.whole_episodes or not env.has_attr("play_linear"):
            return super().evaluate_candidates(candidate_weights, callback, async_eval)
        n_envs, per = env.num_envs, self.n_eval_episodes
        weights = candidate_weights.cpu().numpy().reshape(self.pop_size, *shape)
        for i in range(n_envs):
            env.set_attr("worker_index", i, indices=[i])
        self.ep_info_buffer = []
        candidate_returns = torch.zeros(self.pop_size, device=self.device)
        # each direction's + and - candidates back to back (side by side on 2 envs): the optimiser may
        # hand the envs a new theta' between episodes, and a pair that shares one compares the residuals
        order = [j + sign * self.n_delta for j in range(self.n_delta) for sign in (0, 1)]
        played = [candidate for candidate in order for _ in range(per)]
        # one episode per env at a time, booked before the next: a theta' the callback hands the
        # envs applies from their next episode, as in SB3's loops
        for first in range(0, len(played), n_envs):
            chunk = played[first:first + n_envs]
            jobs = [[weights[chunk[i]]] if i < len(chunk) else [] for i in range(n_envs)]
            ends = env.env_method("play_linear", jobs, self.action_space.low, self.action_space.high)
            for i, candidate in enumerate(chunk):
                end = ends[i][0]
                candidate_returns[candidate] += end["return"] + self.alive_bonus_offset * end["length"]
                self._mimic_monitor_wrapper([end["return"]], [end["length"]])
                self.num_timesteps += end["length"]
                callback.update_locals({"infos": [{}] * (end["length"] - 1) + [{"episode_end": end}]})
                callback.on_step()
        callback.on_rollout_end()
        return candidate_returns
