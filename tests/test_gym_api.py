"""The env as a user's own script sees it: registered by ``import arrl``, usable by any SB3 agent."""

import os
import subprocess
import sys

SCRIPT = """
import arrl  # registers arrl/BipedalWalk-v0
import gymnasium as gym
from stable_baselines3 import PPO

env = gym.make("arrl/BipedalWalk-v0", gait="sine", profile="randomised:0.1")
assert env.spec.max_episode_steps == 1000, env.spec
model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
model.learn(128)
obs, _ = env.reset(seed=1)
obs, reward, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
flat = {k[len("reward_"):]: v for k, v in info.items() if k.startswith("reward_") and k != "reward_terms"}
assert flat == info["reward_terms"] and abs(sum(flat.values()) - reward) < 1e-9, (flat, reward)
"""


def test_import_arrl_registers_the_env_and_an_sb3_script_trains_on_it():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_egl_is_the_default_only_without_a_display():
    probe = "import os, arrl; print(os.environ.get('MUJOCO_GL'))"
    base = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    headless = subprocess.run([sys.executable, "-c", probe], env=base, capture_output=True, text=True, timeout=120)
    desktop = subprocess.run([sys.executable, "-c", probe], env={**base, "DISPLAY": ":0"}, capture_output=True,
                             text=True, timeout=120)
    assert headless.stdout.strip() == "egl" and desktop.stdout.strip() == "None"
