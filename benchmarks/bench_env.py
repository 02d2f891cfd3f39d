"""Bipedal env throughput against raw simulator ticks on the same model, in one run.

    python benchmarks/bench_env.py [--steps 3000] [--repeats 3] [--json]

  raw      : Simulator.step(10) in the bipedal stance under the PD (physics only, nothing read)
  env      : BipedalWalkEnv.step with the Sine gait walking and a random residual action
             (base controller, per-tick gait targets, read-out, reward), 10 ticks per step
  env/gym  : the same through gym.make (its order-enforcing and checker wrappers)
ratio = env steps/s * ticks per step / raw ticks/s. The walking robot's ticks cost more than the
standing robot's (more contacts), so ``physics_share`` also gives the fraction of the env's own
step spent inside its ticks.

    python benchmarks/bench_env.py --digest

prints a digest of 1500 env steps (observations, rewards, flags, infos) in each of several
configurations (every gait, both residual forms, pure RL, progressive starts, several profiles):
a speed-up must leave every digest as it was (compare before and after, on the same machine).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time

import gymnasium as gym
import numpy as np

import arrl.envs  # noqa: F401  (registers the env)
from arrl.controllers.base_controller import BaseControllerConfig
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


DIGEST_CASES = {
    "sine_nominal": dict(gait="sine", theta=SINE),
    "rose_randomised": dict(gait="rose", profile="randomised:0.1", observe_gait_state=True, distance_weight=2.0,
                            progressive_starts=0.5),
    "triangle_integrated_sensor_lag": dict(gait="triangle", residual_form="integrated", profile="sensor_lag"),
    "line_hind_hips_real_robot": dict(gait="line", profile="real_robot", hind_hips_only=True),
    "pure_rl_heavy_soft": dict(gait="sine", base_controller=False, profile="heavy_soft"),
    "rose_progressive_low_friction": dict(gait="rose", progressive_starts=1.0, profile="low_friction",
                                          observe_gait_state=True),
    "pd_only": dict(gait=None),
    "sine_measured_randomised": dict(gait="sine", theta=SINE, profile="randomised:0.3",
                                     controller=BaseControllerConfig(front_reference="measured")),
}


def digest(steps: int = 1500) -> dict:
    """sha256 (first 16 hex digits) of ``steps`` env steps per case, random actions in [-0.6, 0.6]."""
    out = {}
    for name, kwargs in DIGEST_CASES.items():
        env = BipedalWalkEnv(**kwargs)
        h = hashlib.sha256()
        rng = np.random.default_rng(1)
        obs, _ = env.reset(seed=3)
        h.update(obs.tobytes())
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.6, 0.6, env.action_space.shape))
            h.update(obs.tobytes() + np.float64(reward).tobytes() + bytes([terminated, truncated]))
            flat = {k: v for k, v in info.items() if k != "reward_terms"}
            h.update(json.dumps(flat, sort_keys=True, default=float).encode())
            if terminated or truncated:
                obs, _ = env.reset()
                h.update(obs.tobytes())
        out[name] = h.hexdigest()[:16]
    return out


def _physics_share(env, steps: int) -> float:
    """Fraction of the env's step time spent in its physics ticks (timed inside the loop)."""
    sim = env.sim
    inner = sim.step_ctrl_sequence
    spent = [0.0]

    def timed(rows):
        t0 = time.perf_counter()
        inner(rows)
        spent[0] += time.perf_counter() - t0

    sim.step_ctrl_sequence = timed
    loop = _env_loop(env, seed=1)
    t0 = time.perf_counter()
    loop(steps)
    total = time.perf_counter() - t0
    del sim.step_ctrl_sequence
    return spent[0] / total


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
    share = _physics_share(BipedalWalkEnv(gait="sine", theta=SINE), steps)
    return {
        "steps": steps,
        "ticks_per_step": ticks,
        "raw_ticks_per_s": raw_rate,
        "env_steps_per_s": env_rate,
        "gym_make_steps_per_s": gym_rate,
        "ratio": env_rate * ticks / raw_rate,
        "ratio_gym_make": gym_rate * ticks / raw_rate,
        "physics_share": share,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--digest", action="store_true", help="print the env-episode digests instead of timing")
    args = parser.parse_args()
    if args.digest:
        print(json.dumps(digest(), indent=2))
        return
    result = run(args.steps, args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"raw simulator          {result['raw_ticks_per_s']:10.0f} ticks/s")
    print(f"env                    {result['env_steps_per_s']:10.0f} steps/s ({result['ticks_per_step']} ticks each)")
    print(f"env through gym.make   {result['gym_make_steps_per_s']:10.0f} steps/s")
    print(f"ratio env/raw          {result['ratio']:.2f}   (gym.make: {result['ratio_gym_make']:.2f})")
    print(f"physics share of step  {result['physics_share']:.2f}")


if __name__ == "__main__":
    main()
