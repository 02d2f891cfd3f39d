"""Gradient updates that run while the training envs step (an off-policy agent's option).

SB3's off-policy loop is synchronous: it steps every env, then updates, then steps again. With
the envs in worker processes the learner waits for them and they wait for it. With
``overlap_updates`` the update SB3 asks for after a step runs during the next one, between its
``step_async`` and ``step_wait``: the learner's torch work and the workers' physics run on
different cores at the same time. The update sees the same replay buffer as it would have (the
next transition is stored after the step), but the next action comes from the policy one update
earlier. A pending update is part of the agent's saved state, so a checkpoint taken between
the two, and a resume from it, continue the same trajectory; a run's last update stays pending
in its final checkpoint (the saved policy is one update short of the run). :meth:`flush_updates`
runs a pending update at once.
"""

from __future__ import annotations

from stable_baselines3 import SAC
from stable_baselines3.common.vec_env import VecEnvWrapper


class _StepWithUpdates(VecEnvWrapper):
    """A step of ``venv`` with the agent's pending update run while its workers step."""

    def __init__(self, venv, agent):
        super().__init__(venv)
        self.agent = agent

    def step(self, actions):
        self.venv.step_async(actions)
        self.agent.flush_updates()
        return self.venv.step_wait()

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()


class OverlappedUpdates:
    """Mixin for an SB3 off-policy agent (before it in the bases): ``overlap_updates`` defers
    each :meth:`train` to the next env step (see the module docstring)."""

    overlap_updates = False  # class default: an agent saved without the option loads without it
    _pending_updates: tuple[int, int] | None = None
    _flushing = False

    def __init__(self, *args, overlap_updates: bool = False, **kwargs):
        self.overlap_updates = bool(overlap_updates)
        super().__init__(*args, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.overlap_updates and not self._flushing:
            self.flush_updates()  # never more than one update behind
            self._pending_updates = (gradient_steps, batch_size)
            return None
        return super().train(gradient_steps, batch_size)

    def flush_updates(self) -> bool:
        """Run the pending update now; False when none was pending."""
        pending, self._pending_updates = self._pending_updates, None
        if pending is None:
            return False
        self._flushing = True
        try:
            self.train(*pending)
        finally:
            self._flushing = False
        return True

    def collect_rollouts(self, env, *args, **kwargs):
        if self.overlap_updates:
            wrapped = getattr(self, "_overlap_env", None)  # one wrapper per env, not one per step
            if wrapped is None or wrapped.venv is not env:
                wrapped = self._overlap_env = _StepWithUpdates(env, self)
            env = wrapped
        return super().collect_rollouts(env, *args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_overlap_env"]


class OverlapSAC(OverlappedUpdates, SAC):
    """SB3's SAC, whose updates may run while the envs step (``overlap_updates``)."""
