"""The env of a training run: one place that turns a run's config into its bipedal env, for the
trainer, the evaluations and the deployment tables alike (none of them needs the agent for it)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from arrl.envs.bipedal import BipedalWalkEnv

if TYPE_CHECKING:  # the config is learning's; the env reads its fields only
    from arrl.learning.config import TrainConfig


def make_env(config: "TrainConfig", profile: str | None = None, training: bool = False):
    """The bipedal env of a run (base controller off for pure RL) on ``profile`` (default: the training one).

    ``training``: an RL-phase training env, the only one with the run's ``progressive_starts``;
    every other (evaluation, black-box episodes, deployment's direct rows) starts at full weight.
    """
    options = dict(config.env_kwargs)
    if not training:
        options["progressive_starts"] = 0.0
    return BipedalWalkEnv(
        robot=config.robot,
        gait=config.gait,
        base_controller=config.family != "rl",
        residual_scale=config.residual_scale,
        residual_form=config.residual_form,
        profile=config.profile if profile is None else profile,
        **options,
    )
