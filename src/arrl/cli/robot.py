"""``arrl model``, ``arrl render``, ``arrl stand``: the robot, its stances and a picture of it."""

from __future__ import annotations

import dataclasses

from arrl import limits
from arrl.cli.common import bounded, emit, robot_or_default, with_limit, writable_path
from arrl.experiments.stand import StandConfig, run_stand
from arrl.model.builder import model_summary
from arrl.model.poses import stance
from arrl.robots import robot_params, robot_sources
from arrl.sim.render import Renderer, save_png
from arrl.sim.simulator import Simulator

POSES = ("quadruped", "biped")


def register(subparsers) -> None:
    p = subparsers.add_parser("model", help="print the robot model summary")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_model)

    p = subparsers.add_parser("render", help="render a still of a stance, headless")
    p.add_argument("--pose", choices=POSES, default="quadruped")
    p.add_argument("--out", required=True, help="output PNG file")
    p.add_argument("--width", type=bounded(limits.IMAGE_SIZE), default=640, help=with_limit("pixels", limits.IMAGE_SIZE))
    p.add_argument("--height", type=bounded(limits.IMAGE_SIZE), default=480, help=with_limit("pixels", limits.IMAGE_SIZE))
    p.set_defaults(func=cmd_render)

    p = subparsers.add_parser("stand", help="hold a stance under the joint PD and report it")
    p.add_argument("--mode", choices=POSES, default="quadruped")
    p.add_argument("--seconds", type=bounded(limits.SIM_SECONDS), default=10.0,
                   help=with_limit("simulated time", limits.SIM_SECONDS))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("seed", limits.SEED))
    p.add_argument("--perturbation", type=bounded(limits.PERTURBATION), default=0.05,
                   help=with_limit("initial joint perturbation", limits.PERTURBATION))
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_stand)


def cmd_model(args) -> int:

    robot = robot_or_default(args)
    params = robot_params(robot)
    summary = {**model_summary(params), "position_gains": [params.position_kp, params.position_kd],
               "stance": dataclasses.asdict(params.stance), "sources": robot_sources(robot)}
    emit(summary, args.json, title=f"{params.name} with supporting sticks")
    return 0


def cmd_render(args) -> int:
    out = writable_path(args.out, (".png",))


    sim = Simulator(robot_params(robot_or_default(args)))
    pose = stance(args.pose, sim.params)
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    with Renderer(sim.model, args.width, args.height) as renderer:
        save_png(renderer.frame(sim.data), out)
    print(out)
    return 0


def cmd_stand(args) -> int:
    config = StandConfig(mode=args.mode, robot=robot_or_default(args), seconds=args.seconds, seed=args.seed,
                         perturbation=args.perturbation)
    emit(run_stand(config), args.json, title=f"{args.mode} stance")
    return 0
