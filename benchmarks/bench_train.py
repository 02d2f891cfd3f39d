"""ARRL training throughput against the bare SB3 agent on the same environment, in one run.

    python benchmarks/bench_train.py [--steps 3000] [--learning-starts 1000] [--agent td3] [--json]

bare : SB3's own ``TD3("MlpPolicy", env).learn(steps)`` on BipedalWalkEnv (base controller on,
       theta' fixed), the paper's (256, 256) networks, one update per step after the warm-up.
arrl : the project's Trainer on the same env and hyperparameters: its TD3 with the quick
       preset's residual penalty, ThetaScheduler with a CMA optimiser told every episode
       (H = 1, the worst case), metrics, progress callback.
       Evaluations and checkpoints are pushed past the end so only training is timed.
The ratio arrl/bare is what the ARRL issue asks for (>= 0.9).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

from dataclasses import replace

from arrl.learning.agents import DEFAULT_LEARNING_RATE, RLConfig, make_agent
from arrl.learning.config import PRESETS, TrainConfig
from arrl.learning.trainer import Trainer, make_env

SB3_TD3 = "stable_baselines3:TD3"  # "td3" is the project's subclass; "sac" is SB3's already


def _bare(config: TrainConfig) -> float:
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = make_env(config)
    # SB3's agent as it ships, with the same learning rate
    rl = replace(config.rl, residual_penalty=0.0,
                 learning_rate=config.rl.learning_rate or DEFAULT_LEARNING_RATE.get(config.agent))
    model = make_agent(SB3_TD3 if config.agent == "td3" else config.agent, DummyVecEnv([lambda: env]), rl, seed=0,
                       total_steps=config.steps)
    start = time.perf_counter()
    model.learn(total_timesteps=config.steps)
    return config.steps / (time.perf_counter() - start)


def _arrl(config: TrainConfig) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, out, show_progress=False)
        trainer.run()
        return trainer.counters.main_steps / trainer.counters.train_seconds, trainer.env.optimiser_steps


def run(steps: int = 3000, learning_starts: int = 1000, agent: str = "td3", episode_steps: int = 200,
        repeats: int = 2) -> dict:
    """Best of ``repeats`` interleaved runs of each, so a busy moment of the machine hits both alike."""
    penalty = PRESETS["quick"]["rl"]["residual_penalty"] if agent == "td3" else 0.0
    rl = RLConfig(learning_starts=learning_starts, residual_penalty=penalty)
    config = TrainConfig(agent=agent, optimiser="cmaes", gait="rose", steps=steps, seed=0, episodes_per_update=1,
                         optimiser_warmup_episodes=0, optimiser_budget=10 * steps, eval_every=10 * steps,
                         checkpoint_every=10 * steps, eval_episodes=1, video_seconds=0, rl=rl,
                         env_kwargs={"max_steps": episode_steps})
    bare, arrl, told = 0.0, 0.0, 0
    for _ in range(repeats):
        bare = max(bare, _bare(config))
        rate, told = _arrl(config)
        arrl = max(arrl, rate)
    return {"steps": steps, "learning_starts": learning_starts, "agent": agent,
            "bare_sb3_steps_per_s": bare, "arrl_steps_per_s": arrl, "ratio": arrl / bare, "optimiser_steps": told}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--agent", default="td3")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.steps, args.learning_starts, args.agent, repeats=args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"bare SB3 {args.agent}: {result['bare_sb3_steps_per_s']:8.1f} steps/s")
    print(f"ARRL ({args.agent} + CMA, H=1): {result['arrl_steps_per_s']:8.1f} steps/s "
          f"({result['optimiser_steps']} optimiser steps)")
    print(f"ratio ARRL / bare: {result['ratio']:.3f}")


if __name__ == "__main__":
    main()
