"""Simulator-layer throughput against bare ``mujoco.mj_step`` on the same model, in one run.

    python benchmarks/bench_sim.py [--ticks 20000] [--json]

Three ways through the same physics (quadruped stance, PD on, 4 feet in contact):
  bare        : a Python loop of mujoco.mj_step, one tick per call, nothing read
  layer/tick  : Simulator.step(1) + Simulator.state() every tick (worst case)
  layer/50Hz  : Simulator.step(10) + Simulator.state() every 10 ticks (a 50 Hz policy)
The ratio layer/bare is what the foundation issue asks for (>= 0.6).
"""

from __future__ import annotations

import argparse
import json

import mujoco

from arrl.model.poses import quadruped_stance
from arrl.sim.simulator import Simulator
from timing import best_rate  # benchmarks/timing.py: run as scripts, this folder is on the path


def _settled_sim() -> Simulator:
    sim = Simulator()
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.step(500)
    return sim


def run(ticks: int = 20000, repeats: int = 3) -> dict:
    sim = _settled_sim()
    m, d = sim.model, sim.data

    def bare(n):
        for _ in range(n):
            mujoco.mj_step(m, d)

    def layer_tick(n):
        for _ in range(n):
            sim.step(1)
            sim.state()

    def layer_policy(n):
        for _ in range(n // 10):
            sim.step(10)
            sim.state()

    rates = {"bare_mj_step": best_rate(bare, ticks, repeats)}
    rates["layer_readout_every_tick"] = best_rate(layer_tick, ticks, repeats)
    rates["layer_readout_50Hz"] = best_rate(layer_policy, ticks, repeats)
    return {
        "ticks": ticks,
        "ticks_per_s": rates,
        "ratio_every_tick": rates["layer_readout_every_tick"] / rates["bare_mj_step"],
        "ratio_50Hz": rates["layer_readout_50Hz"] / rates["bare_mj_step"],
        "contacts": int(d.ncon),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.ticks, args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for name, rate in result["ticks_per_s"].items():
        print(f"{name:28s} {rate:10.0f} ticks/s")
    print(f"ratio layer/bare, read-out every tick : {result['ratio_every_tick']:.2f}")
    print(f"ratio layer/bare, read-out at 50 Hz   : {result['ratio_50Hz']:.2f}")


if __name__ == "__main__":
    main()
