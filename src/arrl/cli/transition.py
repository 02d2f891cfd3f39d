"""``arrl transition``: quadruped -> bipedal or back, from a settled, perturbed start."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import bounded, emit, robot_or_default, with_limit, writable_path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "transition", help="switch between quadruped and bipedal mode and report each phase",
        description="Run one transition and report its phases; exit code 1 when a phase misses its exit condition.")
    p.add_argument("--to", choices=("biped", "quad"), default="biped",
                   help="biped: stand up from the quadruped stance; quad: get down from the bipedal stance")
    p.add_argument("--seed", type=bounded(limits.SEED), default=0,
                   help=with_limit("seeds the initial joint perturbation", limits.SEED))
    p.add_argument("--perturbation", type=bounded(limits.PERTURBATION), default=0.05,
                   help=with_limit("uniform +- on every initial joint angle", limits.PERTURBATION))
    p.add_argument("--hold", type=bounded(limits.Limit(0.0, limits.SIM_SECONDS.high, "s")), default=0.0, metavar="S",
                   help=with_limit("after --to biped, balance S seconds under the PD base controller (no gait)",
                                   limits.Limit(0.0, limits.SIM_SECONDS.high, "s")))
    p.add_argument("--video", help="write an MP4 of the run (MUJOCO_GL=egl)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_transition)


def cmd_transition(args) -> int:
    video = str(writable_path(args.video, (".mp4",))) if args.video else None
    from arrl.experiments.transition import TransitionRunConfig, run_transition

    config = TransitionRunConfig(to=args.to, robot=robot_or_default(args), seed=args.seed, perturbation=args.perturbation, hold_s=args.hold,
                                 video=video)
    result = run_transition(config)
    if not args.json:
        result["phases"] = "; ".join(
            f"{p['name']} {p['start']:.2f}-{p['end']:.2f} s {'ok' if p['met'] else 'MISSED'}" for p in result["phases"]
        )
    emit(result, args.json, title=f"transition to {args.to}")
    return 0 if result["success"] else 1
