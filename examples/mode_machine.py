"""Drive the mode machine from Python: trot, stop, stand up, walk on two legs, go back down.

The modes of ``arrl.modes.machine`` each run one controller of the stack on one ``Robot``
(here the MuJoCo simulator): convex MPC for the trot, the scripted transitions of the paper's
section II to stand up and kneel, and the walking controller pi_theta' (plus a residual policy,
if given) on two legs. ``arrl demo`` runs the same machine with video and a timeline figure.

    python examples/mode_machine.py                                 # the shipped Sine theta', 10 s of walking
    python examples/mode_machine.py --trot-distance 0.2 --walk-seconds 1    # shorter
"""

import argparse
import json

import numpy as np

from arrl.envs.bipedal import BipedalWalkConfig, walk_controller
from arrl.experiments.demo import DEFAULT_THETA_FILE  # the shipped Sine theta' (robots/mini_cheetah/theta/sine.json)
from arrl.experiments.rollout import read_params_file
from arrl.modes.machine import Kneel, ModeMachine, StandUp, StopTrot, Trot, Walk
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speed", type=float, default=0.4, help="trot speed (m/s)")
    p.add_argument("--trot-distance", type=float, default=1.0, help="m to trot before stopping")
    p.add_argument("--walk-seconds", type=float, default=10.0, help="s of walking on two legs at most")
    p.add_argument("--params", default=str(DEFAULT_THETA_FILE), help="theta' JSON file (arrl gait-search --out)")
    p.add_argument("--seed", type=int, default=0, help="the start's joint perturbation")
    args = p.parse_args(argv)

    gait, theta = read_params_file(args.params)
    config = BipedalWalkConfig(gait=gait)
    sim = Simulator(config.robot_params, config.model_options)
    settle_in_stance(sim, "quadruped", np.random.default_rng(args.seed), 0.03)  # four feet down, slightly perturbed

    walker = walk_controller(config, theta)  # pi_theta' alone; pass a policy to Walk and Kneel for a residual
    modes = [
        Trot("trot", speed=args.speed, distance=args.trot_distance, seconds=8.0),
        StopTrot("stop"),
        StandUp("stand_up"),
        Walk(walker, policy=None, name="walk", seconds=args.walk_seconds,
             pitch_limit=config.pitch_limit, min_height=config.min_height),
        Kneel("down"),
    ]
    machine = ModeMachine(sim, modes, stop_on_failure=True, on_mode=lambda name: print(f"-> {name}"), log=print)
    results = machine.run()
    state = sim.state()
    summary = {"modes": results, "all_succeeded": len(results) == len(modes) and all(r["success"] for r in results.values()),
               "final_height": float(state.height), "sim_seconds": float(sim.time)}
    print(json.dumps(summary, indent=2, default=float))
    return summary


if __name__ == "__main__":
    main()
