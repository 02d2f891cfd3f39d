"""Convex-MPC trotting throughput against bare simulator stepping, in one run on one core.

    python benchmarks/bench_mpc.py [--seconds 10] [--repeats 3] [--json]

Paths through the same model:
  bare sim       : Simulator.step(1) per tick under a held command (what physics alone costs)
  controller     : ConvexMPCLocomotion trotting at 0.5 m/s, leg commands every tick (500 Hz)
  controller/2   : the same with leg commands every 2 ticks (250 Hz)
The real-time factor is simulated seconds per wall second of the controller path; the ratio is
controller+sim wall time over bare-sim wall time for the same number of ticks.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion, LocomotionConfig  # noqa: E402
from arrl.model.poses import quadruped_stance  # noqa: E402
from arrl.sim.simulator import Simulator  # noqa: E402


def _fresh_sim() -> Simulator:
    sim = Simulator()
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    return sim


def _bare(ticks: int) -> float:
    sim = _fresh_sim()
    start = time.perf_counter()
    for _ in range(ticks):
        sim.step(1)
    return time.perf_counter() - start


def _controller(ticks: int, leg_update_ticks: int) -> tuple[float, ConvexMPCLocomotion]:
    sim = _fresh_sim()
    controller = ConvexMPCLocomotion(sim, LocomotionConfig(leg_update_ticks=leg_update_ticks))
    controller.set_command(0.5)
    start = time.perf_counter()
    controller.step(ticks)
    elapsed = time.perf_counter() - start
    if sim.state().fallen:
        raise RuntimeError("the robot fell during the benchmark")
    return elapsed, controller


def run(seconds: float = 10.0, repeats: int = 3) -> dict:
    ticks = int(round(seconds / Simulator().dt))
    bare = min(_bare(ticks) for _ in range(repeats))
    paths = {}
    for name, every in (("controller", 1), ("controller_legs_250Hz", 2)):
        best, controller = min((_controller(ticks, every) for _ in range(repeats)), key=lambda r: r[0])
        solve_ms = 1e3 * np.asarray(controller.solve_times)
        paths[name] = {
            "wall_s": best,
            "real_time_factor": seconds / best,
            "ratio_to_bare_sim": best / bare,
            "mpc_solve_ms_median": float(np.median(solve_ms)),
            "mpc_solve_ms_max": float(solve_ms.max()),
            "osqp_ms_median": float(1e3 * np.median(controller.osqp_times)),
            "mpc_share_of_wall": float(solve_ms.sum() / 1e3 / best),
        }
    return {
        "sim_seconds": seconds,
        "ticks": ticks,
        "bare_sim": {"wall_s": bare, "real_time_factor": seconds / bare},
        **paths,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per path")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--cpu", type=int, default=None, help="pin to this core (Linux); default: the first allowed")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        cpu = args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    result = run(args.seconds, args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"bare sim                 : {result['bare_sim']['real_time_factor']:8.1f} x real time")
    for name in ("controller", "controller_legs_250Hz"):
        r = result[name]
        print(f"{name:25s}: {r['real_time_factor']:8.1f} x real time, {r['ratio_to_bare_sim']:5.1f} x bare-sim wall, "
              f"MPC solve median {r['mpc_solve_ms_median']:.2f} ms (max {r['mpc_solve_ms_max']:.2f}), "
              f"OSQP {r['osqp_ms_median']:.2f} ms, MPC {100 * r['mpc_share_of_wall']:.0f} % of wall")


if __name__ == "__main__":
    main()
