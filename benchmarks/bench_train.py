"""RL-phase throughput of training loops, in one run: env steps/s and return gained per wall-minute.

    python benchmarks/bench_train.py [--seconds-scale 1.0] [--episode-steps 1000] [--json]

Every loop is the project's Trainer on the same env (Rose, additive residual, the quick preset's
training profile randomised:0.1, theta' from the same seed, CMA told every 3 episodes), with no
black-box warm start; evaluations are pushed to the end, where 3 deterministic episodes of the
evaluation profile give the return reached. Loops:

single_td3 : the landed loop: TD3, one env in the trainer's process, one (256, 256) update per step
             (the baseline of every ratio);
ppo_2envs  : the quick preset's: SB3 PPO, (128, 128), two envs in subprocesses, rollouts of 2 x 1024;
td3_2envs  : TD3 with two envs in subprocesses and 0.5 gradient steps per env step (FastTD3's lever);
td3_fast   : the paper-budget preset's loop (FastTD3's levers on a CPU): TD3 over 16 envs in 2 worker
             processes (one message per worker and step), one gradient step of batch 256 per 16 env steps;
td3_overlap: td3_fast with each update run while the env workers step (rl.overlap_updates);
td3_overlap32 : td3_overlap over 32 envs (16 a worker), one update of batch 256 per 32 env steps;
td3_overlap32_b512 : td3_overlap32 with batches of 512 (td3_overlap's 16 samples per env step);
td3_overlap64 : td3_overlap over 64 envs (32 a worker), one update of batch 256 per 64 env steps;
sac_fast   : the same loop as td3_fast with SAC; sac_overlap: with overlapped updates;
ars_2envs  : sb3-contrib's ARS (a linear residual, 2 x 8 candidates an iteration), two envs in
             subprocesses, each playing a candidate's episode whole (no per-step message);
ars_2envs_lockstep : the same search stepped through SB3's evaluate_policy, every step a message.

Each gets a step budget in proportion to its expected speed, so each runs for a similar wall time.
"return per wall-minute" is (final evaluation return - the return of the starting theta' alone on
the same episodes) / training minutes.
"""

from __future__ import annotations

import argparse
import json
import tempfile

from arrl.envs.episodes import run_episodes
from arrl.learning.presets import resolve_config
from arrl.envs.run import make_env
from arrl.learning.evaluation import EVAL_SEED_OFFSET
from arrl.learning.trainer import Trainer


def _td3_overlap(n_envs: int, batch_size: int = 256) -> dict:
    """TD3 over ``n_envs`` envs in 2 env workers, one update per ``n_envs`` env steps, run while they step."""
    return {"agent": "td3", "n_envs": n_envs, "env_workers": 2,
            "rl": {"net_arch": (256, 256), "learning_starts": 1000, "batch_size": batch_size,
                   "updates_per_env_step": 1 / n_envs, "overlap_updates": True}}


LOOPS = {
    "single_td3": ({"agent": "td3", "n_envs": 1,
                    "rl": {"net_arch": (256, 256), "learning_starts": 1000, "batch_size": 256}}, 3_000),
    "ppo_2envs": ({"agent": "ppo", "n_envs": 2}, 40_000),
    "td3_2envs": ({"agent": "td3", "n_envs": 2, "rl": {"net_arch": (256, 256), "learning_starts": 1000,
                                                        "batch_size": 256, "updates_per_env_step": 0.5}}, 5_000),
    "td3_fast": ({"agent": "td3", "n_envs": 16, "env_workers": 2,
                  "rl": {"net_arch": (256, 256), "learning_starts": 1000, "batch_size": 256,
                         "updates_per_env_step": 0.0625}}, 40_000),
    "td3_overlap": (_td3_overlap(16), 40_000),
    "td3_overlap32": (_td3_overlap(32), 60_000),
    "td3_overlap32_b512": (_td3_overlap(32, batch_size=512), 50_000),
    "td3_overlap64": (_td3_overlap(64), 80_000),
    "sac_overlap": ({"agent": "sac", "n_envs": 16, "env_workers": 2,
                     "rl": {"net_arch": (256, 256), "learning_starts": 1000, "batch_size": 256,
                            "updates_per_env_step": 0.0625, "overlap_updates": True}}, 40_000),
    "sac_fast": ({"agent": "sac", "n_envs": 16, "env_workers": 2,
                  "rl": {"net_arch": (256, 256), "learning_starts": 1000, "batch_size": 256,
                         "updates_per_env_step": 0.0625}}, 40_000),
    "ars_2envs": ({"agent": "ars", "n_envs": 2}, 60_000),
    "ars_2envs_lockstep": ({"agent": "ars", "n_envs": 2, "rl": {"extra": {"whole_episodes": False}}}, 20_000),
}


def _loop(name: str, scale: float, episode_steps: int) -> dict:
    overrides, steps = LOOPS[name]
    steps = max(int(steps * scale), 2 * episode_steps)
    config = resolve_config("quick", bb_warmstart_episodes=0, steps=steps, eval_every=10 * steps,
                            checkpoint_every=10 * steps, eval_episodes=3, optimiser_warmup_episodes=0,
                            video_seconds=0, env_kwargs={"max_steps": episode_steps}, **overrides)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, out, show_progress=False)
        summary = trainer.run()
        start_env = make_env(config, config.eval_profile)
        start_env.set_theta(trainer.state.scheduler.theta)  # the final theta' alone: what the residual added
        alone = run_episodes(start_env, None, config.eval_episodes, seed=EVAL_SEED_OFFSET + config.seed)
        final = summary["best_eval_return"]
    minutes = trainer.state.counters.train_seconds / 60
    return {"steps": trainer.state.counters.main_steps, "train_seconds": trainer.state.counters.train_seconds,
            "env_steps_per_s": trainer.state.counters.main_steps / trainer.state.counters.train_seconds,
            "final_eval_return": final, "theta_alone_return": alone["mean_return"],
            "return_gain_per_minute": (final - alone["mean_return"]) / minutes}


def run(seconds_scale: float = 1.0, episode_steps: int = 1000, loops=tuple(LOOPS)) -> dict:
    results = {name: _loop(name, seconds_scale, episode_steps) for name in loops}
    base = results["single_td3"]["env_steps_per_s"] if "single_td3" in results else None
    for result in results.values():
        result["steps_per_s_ratio"] = result["env_steps_per_s"] / base if base else None
    return {"episode_steps": episode_steps, "loops": results}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds-scale", type=float, default=1.0, help="scale every loop's step budget")
    parser.add_argument("--episode-steps", type=int, default=1000)
    parser.add_argument("--loops", nargs="+", choices=tuple(LOOPS), default=tuple(LOOPS),
                        help="loops to run (single_td3, the baseline of the ratios, is always among them)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    loops = ("single_td3",) + tuple(name for name in args.loops if name != "single_td3")
    result = run(args.seconds_scale, args.episode_steps, loops)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for name, r in result["loops"].items():
        print(f"{name:18s} {r['env_steps_per_s']:8.1f} env steps/s  x{r['steps_per_s_ratio']:.2f}  "
              f"{r['steps']:7d} steps in {r['train_seconds']:6.1f} s  eval return {r['final_eval_return']:7.1f} "
              f"(theta' alone {r['theta_alone_return']:7.1f}, {r['return_gain_per_minute']:+.1f} per minute)")


if __name__ == "__main__":
    main()
