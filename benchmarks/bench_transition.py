"""Transition throughput against a bare ``mujoco.mj_step`` replay of the same targets, in one run.

    python benchmarks/bench_transition.py [--repeats 3] [--json]

  bare      : the quadruped -> bipedal targets, precomputed, written to ctrl and stepped one
              ``mj_step`` per tick in a Python loop, nothing read
  transition: ``quad_to_biped`` itself: plans the phases (vectorised), steps them, checks falls
              and the CoM margin every sample_ticks (25) and the exit condition of every phase
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from arrl.modes.transition import TransitionConfig, TransitionPlan, quad_to_biped, settle_in_stance
from arrl.sim.simulator import Simulator


def _settled(seed: int = 0) -> tuple[Simulator, np.ndarray]:
    sim = Simulator()
    return sim, settle_in_stance(sim, "quad", np.random.default_rng(seed))


def run(repeats: int = 3, config: TransitionConfig = TransitionConfig()) -> dict:
    best = {"bare_mj_step": 0.0, "transition": 0.0}
    ticks = 0
    for _ in range(repeats):
        sim, targets = _settled()
        plan = TransitionPlan(config, sim.params, sim.dt)
        ctrl = sim.position_targets_to_ctrl(np.vstack([p.targets for p in plan.to_biped(targets)]))
        m, d = sim.model, sim.data
        start = time.perf_counter()
        for row in ctrl:
            d.ctrl[: len(row)] = row
            mujoco.mj_step(m, d)
        best["bare_mj_step"] = max(best["bare_mj_step"], len(ctrl) / (time.perf_counter() - start))

        sim, targets = _settled()
        start = time.perf_counter()
        result = quad_to_biped(sim, config, targets)
        elapsed = time.perf_counter() - start
        ticks = sim.ticks(result.duration)
        best["transition"] = max(best["transition"], ticks / elapsed)
    return {
        "ticks": ticks,
        "ticks_per_s": best,
        "ratio": best["transition"] / best["bare_mj_step"],
        "simulated_s_per_wall_s": best["transition"] * sim.dt,
        "success": result.success,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for name, rate in result["ticks_per_s"].items():
        print(f"{name:14s} {rate:10.0f} ticks/s")
    print(f"ratio transition/bare: {result['ratio']:.2f}; {result['simulated_s_per_wall_s']:.1f} simulated s per s")


if __name__ == "__main__":
    main()
