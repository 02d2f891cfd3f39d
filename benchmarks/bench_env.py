"""Bipedal env throughput against raw simulator ticks on the same model, in one run.

    python benchmarks/bench_env.py [--steps 3000] [--repeats 3] [--json]

  raw      : Simulator.step(10) in the bipedal stance under the PD (physics only, nothing read)
  env      : BipedalWalkEnv.step with the Sine gait walking and a random residual action
             (base controller, per-tick gait targets, read-out, reward), 10 ticks per step
  env/gym  : the same through gym.make (its order-enforcing and checker wrappers)
ratio = env steps/s * ticks per step / raw ticks/s: the fraction of time spent in physics.
The bipedal issue asks for ratio >= 0.5.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import arrl.envs  # noqa: F401  (registers the env)
from arrl.envs.bipedal import BipedalWalkEnv
from timing import best_rate  # benchmarks/timing.py: run as scripts, this folder is on the path

SINE = (0.481, 13.5, 0.02, 0.002, 0.0, 0.0, 0.046)  # a walking Sine theta' (found by CMA)


def _env_loop(env, seed: int = 0):
    actions = np.random.default_rng(seed).uniform(-0.2, 0.2, (1000, env.action_space.shape[0])).astype(np.float32)
    env.reset(seed=seed)

    def loop(n):
        for i in range(n):
            _, _, terminated, truncated, _ = env.step(actions[i % 1000])
            if terminated or truncated:
                env.reset()

    return loop


def run(steps: int = 3000, repeats: int = 3) -> dict:
    env = BipedalWalkEnv(gait="sine", theta=SINE)
    ticks = env.ticks_per_step
    env.reset(seed=0)
    sim = env.sim

    def raw(n):
        for _ in range(n // ticks):
            sim.step(ticks)

    raw_rate = best_rate(raw, steps * ticks, repeats)
    env_rate = best_rate(_env_loop(env), steps, repeats)
    wrapped = gym.make("arrl/BipedalWalk-v0", gait="sine", theta=SINE)
    gym_rate = best_rate(_env_loop(wrapped), steps, repeats)
    wrapped.close()
    return {
        "steps": steps,
        "ticks_per_step": ticks,
        "raw_ticks_per_s": raw_rate,
        "env_steps_per_s": env_rate,
        "gym_make_steps_per_s": gym_rate,
        "ratio": env_rate * ticks / raw_rate,
        "ratio_gym_make": gym_rate * ticks / raw_rate,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.steps, args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"raw simulator          {result['raw_ticks_per_s']:10.0f} ticks/s")
    print(f"env                    {result['env_steps_per_s']:10.0f} steps/s ({result['ticks_per_step']} ticks each)")
    print(f"env through gym.make   {result['gym_make_steps_per_s']:10.0f} steps/s")
    print(f"ratio env/raw          {result['ratio']:.2f}   (gym.make: {result['ratio_gym_make']:.2f})")


if __name__ == "__main__":
    main()
