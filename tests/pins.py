"""Fingerprints of the default robot's demo, transitions and env episode, pinned bit for bit.

``tests/test_pins.py`` recomputes them and compares with ``tests/data/mini_cheetah_pins.json``;
a change that moves any of them (a refactor that should not) fails there. After a change that
should move them, regenerate with ``python tests/pins.py --write`` and say why in the commit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

PINS = Path(__file__).parent / "data" / "mini_cheetah_pins.json"


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def demo_pin() -> dict:
    from arrl.experiments.demo import DemoConfig, run_demo

    result = run_demo(DemoConfig(seed=0, walk_seconds=2.0, trot_on_seconds=1.0))
    phases = result["phases"]
    return {"sim_seconds": result["sim_seconds"], "to_biped_seconds": phases["to_biped"]["duration"],
            "walk_distance": phases["walk"].get("distance"), "digest": _digest(phases)}


def transition_pin(to: str) -> dict:
    from arrl.experiments.transition import TransitionRunConfig, run_transition

    result = run_transition(TransitionRunConfig(to=to, seed=0))
    result.pop("config")  # the options, not figures
    return {"duration": result["duration"], "success": result["success"], "digest": _digest(result)}


def env_pin() -> dict:
    from arrl.envs.bipedal import BipedalWalkEnv

    env = BipedalWalkEnv(profile="randomised:0.1")
    obs, _ = env.reset(seed=3)
    total, rows = 0.0, [obs.tolist()]
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        total += reward
        rows.append(obs.tolist())
        if terminated or truncated:
            break
    return {"return": total, "steps": len(rows) - 1, "digest": _digest(rows)}


def compute() -> dict:
    return {"demo": demo_pin(), "transition_biped": transition_pin("biped"),
            "transition_quad": transition_pin("quad"), "env_episode": env_pin()}


if __name__ == "__main__":
    pins = compute()
    print(json.dumps(pins, indent=1))
    if "--write" in sys.argv:
        PINS.write_text(json.dumps(pins, indent=1) + "\n")
