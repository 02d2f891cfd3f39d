"""``arrl model``, ``arrl render``, ``arrl stand``: the robot, its stances and a picture of it."""

from __future__ import annotations

from arrl.cli.common import emit, positive_float, positive_int, writable_path

POSES = ("quadruped", "biped")


def register(subparsers) -> None:
    p = subparsers.add_parser("model", help="print the robot model summary")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_model)

    p = subparsers.add_parser("render", help="render a still of a stance, headless")
    p.add_argument("--pose", choices=POSES, default="quadruped")
    p.add_argument("--out", required=True, help="output PNG file")
    p.add_argument("--width", type=positive_int, default=640)
    p.add_argument("--height", type=positive_int, default=480)
    p.set_defaults(func=cmd_render)

    p = subparsers.add_parser("stand", help="hold a stance under the joint PD and report it")
    p.add_argument("--mode", choices=POSES, default="quadruped")
    p.add_argument("--seconds", type=positive_float, default=10.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--perturbation", type=float, default=0.05, help="rad, initial joint perturbation")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_stand)


def cmd_model(args) -> int:
    from arrl.robot.model import model_summary

    emit(model_summary(), args.json, title="Mini Cheetah with supporting sticks")
    return 0


def cmd_render(args) -> int:
    out = writable_path(args.out, (".png",))
    from arrl.robot.poses import biped_stance, quadruped_stance
    from arrl.sim.render import Renderer, save_png
    from arrl.sim.simulator import Simulator

    sim = Simulator()
    pose = {"quadruped": quadruped_stance, "biped": biped_stance}[args.pose]()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    with Renderer(sim.model, args.width, args.height) as renderer:
        save_png(renderer.frame(sim.data), out)
    print(out)
    return 0


def cmd_stand(args) -> int:
    from arrl.experiments.stand import StandConfig, run_stand

    config = StandConfig(mode=args.mode, seconds=args.seconds, seed=args.seed, perturbation=args.perturbation)
    emit(run_stand(config), args.json, title=f"{args.mode} stance")
    return 0
