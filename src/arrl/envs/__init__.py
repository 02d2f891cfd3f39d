"""Gymnasium environments; importing this package registers them."""

import gymnasium as gym

BIPEDAL_WALK_ID = "arrl/BipedalWalk-v0"

if BIPEDAL_WALK_ID not in gym.registry:
    # truncation at 1000 steps is the env's own (a TimeLimit wrapper would duplicate it)
    gym.register(id=BIPEDAL_WALK_ID, entry_point="arrl.envs.bipedal:BipedalWalkEnv")
