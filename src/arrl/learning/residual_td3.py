"""SB3's TD3 with an optional pull of the residual toward zero in the actor loss, and an optional
warm-up on the policy instead of uniform random actions; its updates may run while the envs step
(:mod:`arrl.learning.overlap`).

With ``residual_penalty`` w > 0 the actor minimises ``-Q(s, pi(s)) / mean|Q| + w * mean(pi(s)^2)``
(the form of TD3+BC, Fujimoto & Gu 2021, with zero, the base controller alone, as the behaviour
action). Why: early in ARRL the replay buffer holds only actions near zero, and the critic's
slope there is extrapolation; plain TD3 follows it to the action bounds, which the hind-leg
offsets integrate into a fall within a second. The penalty lets the residual grow only where
the critic's gain outweighs it. Normalising Q by its batch mean makes w independent of the
reward scale. With w = 0 (the default) every number of an update is SB3's TD3's.

``warmup_from_policy``: before ``learning_starts`` SB3 plays uniform random actions in the action
box. In ARRL that is a residual of up to 0.15 rad on every hind target each step, which topples
the gait within 1.5 s (docs/learning.md); with this flag the warm-up plays the policy (a
zero-initialised residual: the base controller) with the exploration noise, as after it. The
updates still wait for ``learning_starts``.

The actor loss runs the first critic with its weights frozen: SB3's backward also computes that
critic's weight gradients, which its next critic update discards unread (``zero_grad``), about a
twelfth of an update's matrix products. The actor's gradient, and every number of a run, are SB3's.
"""

from __future__ import annotations

from contextlib import contextmanager

from stable_baselines3 import TD3

from arrl.learning.overlap import OverlappedUpdates


class ResidualTD3(OverlappedUpdates, TD3):
    """TD3 whose actor loss may carry ``residual_penalty * mean(a^2)`` (see the module docstring)."""

    residual_penalty = 0.0  # class defaults: an agent saved by SB3's own TD3 loads as plain TD3
    warmup_from_policy = False

    def __init__(self, *args, residual_penalty: float = 0.0, warmup_from_policy: bool = False, **kwargs):
        if not residual_penalty >= 0:
            raise ValueError(f"residual_penalty must be >= 0, got {residual_penalty}")
        self.residual_penalty = float(residual_penalty)
        self.warmup_from_policy = bool(warmup_from_policy)
        super().__init__(*args, **kwargs)

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        # SB3 plays uniform actions while num_timesteps < learning_starts; 0 plays the policy throughout
        return super()._sample_action(0 if self.warmup_from_policy else learning_starts, action_noise, n_envs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        with self._actor_objective():
            return super().train(gradient_steps, batch_size)

    @contextmanager
    def _actor_objective(self):
        # SB3's TD3.train uses critic.q1_forward only in the actor loss, -q1_forward(s, pi(s)).mean()
        # (the critics' own loss calls critic(...)), so swapping it changes exactly that loss: the
        # first critic's weights frozen, and the residual penalty where one is set.
        # tests/test_agents.py pins this against SB3 updates.
        critic = self.critic
        q1 = critic.q1_forward
        weight = self.residual_penalty
        q_weights = list(critic.q_networks[0].parameters())

        def objective(obs, actions):
            # a critic burn-in freezes the actor: then the loss's only gradients are the critic's, and
            # SB3's backward needs one
            frozen = [p for p in q_weights if p.requires_grad] if actions.requires_grad else []
            for p in frozen:
                p.requires_grad_(False)
            try:
                q = q1(obs, actions)
            finally:
                for p in frozen:
                    p.requires_grad_(True)
            if not weight:
                return q
            scale = q.abs().mean().detach().clamp_min(1e-6)
            return q / scale - weight * (actions**2).mean(dim=1, keepdim=True)

        critic.q1_forward = objective
        try:
            yield
        finally:
            del critic.q1_forward  # back to the class's method

