"""Gymnasium environments; importing this package (``import arrl`` does) registers them."""

import gymnasium as gym

BIPEDAL_WALK_ID = "arrl/BipedalWalk-v0"
EPISODE_STEPS = 1000  # 20 s at 50 Hz (paper section IV-A); the original counts optimiser budgets in these

if BIPEDAL_WALK_ID not in gym.registry:
    # the env truncates at its own max_steps too; gym.make(..., max_episode_steps=N) for longer episodes
    gym.register(id=BIPEDAL_WALK_ID, entry_point="arrl.envs.bipedal:BipedalWalkEnv", max_episode_steps=EPISODE_STEPS)
