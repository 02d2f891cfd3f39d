"""``arrl trot``: quadruped mode, convex-MPC trotting at a commanded velocity."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import bounded, emit, gait_change, robot_or_default, with_limit, writable_path
from arrl.controllers.mpc.gait import GAITS
from arrl.experiments.trot import TrotConfig, run_trot, speed_envelope


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "trot", help="trot under convex MPC and report the tracking",
        description="Exit code 1 when the simulation goes unstable; 2 for a command beyond its limits.")
    p.add_argument("--gait", choices=tuple(GAITS), default="trot",
                   help="the moving gait (Cheetah-Software's offset/duration set; docs/limits.md gives each one's speeds)")
    p.add_argument("--gait-change", action="append", default=[], metavar="T:GAIT", type=gait_change,
                   help="change to GAIT T s after the command starts, at its first safe phase (repeatable)")
    p.add_argument("--vx", type=bounded(limits.QUAD_VX), default=0.5,
                   help=with_limit("forward command; each gait's own range in docs/limits.md", limits.QUAD_VX))
    p.add_argument("--vy", type=bounded(limits.TROT_VY), default=0.0,
                   help=with_limit("lateral command (left positive)", limits.TROT_VY))
    p.add_argument("--yaw-rate", type=bounded(limits.TROT_YAW_RATE), default=0.0,
                   help=with_limit("turning command", limits.TROT_YAW_RATE))
    p.add_argument("--seconds", type=bounded(limits.SIM_SECONDS), default=10.0,
                   help=with_limit("trotting after a 0.5 s stand", limits.SIM_SECONDS))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0,
                   help=with_limit("draws the initial joint perturbation and heading", limits.SEED))
    p.add_argument("--push", type=bounded(limits.PUSH), default=0.0, metavar="NS",
                   help=with_limit("lateral impulse on the torso (over 0.1 s) in the middle of the trot", limits.PUSH))
    p.add_argument("--profile", default="nominal",
                   help="reality-gap profile of the robot (nominal, randomised:R, low_friction, ...; drawn from --seed)")
    p.add_argument("--video", help="MP4 file to record (headless)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_trot)
    register_envelope(subparsers)


def register_envelope(subparsers) -> None:
    p = subparsers.add_parser(
        "quad-envelope", help="a four-legged gait's speed envelope under convex MPC, tracked within 10 %%",
        description="Runs `arrl trot --gait GAIT --vx V` for every V and tables what was tracked.")
    p.add_argument("--gait", choices=tuple(GAITS), default="trot")
    p.add_argument("--speeds", default="0.25,0.5,1.0,1.5,2.0", type=_speeds,
                   help="comma-separated forward commands, m/s (each within the trot's limits)")
    p.add_argument("--seconds", type=bounded(limits.SIM_SECONDS), default=6.0, help=with_limit("per speed", limits.SIM_SECONDS))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("seed", limits.SEED))
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_envelope)


def _speeds(text: str) -> tuple[float, ...]:
    import argparse

    try:
        speeds = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of speeds") from None
    for v in speeds:
        try:
            limits.QUAD_VX.check("speed", v)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    return speeds


def cmd_envelope(args) -> int:
    import sys


    result = speed_envelope(args.gait, args.speeds, args.seconds, args.seed,
                            log=lambda line: print(f"envelope: {line}", file=sys.stderr, flush=True),
                            robot=robot_or_default(args))
    emit(result, args.json, title=f"{args.gait}: speed envelope")
    return 0


def cmd_trot(args) -> int:
    video = str(writable_path(args.video, (".mp4",))) if args.video else None

    transient = min(2.0, args.seconds / 2)
    config = TrotConfig(gait=args.gait, robot=robot_or_default(args), gait_changes=tuple(args.gait_change), vx=args.vx, vy=args.vy,
                        yaw_rate=args.yaw_rate, seconds=args.seconds, seed=args.seed, push=args.push, video=video, transient=transient,
                        recovery_window=min(2.0, args.seconds / 2), profile=args.profile)
    result = run_trot(config)
    result.pop("config")
    emit(result, args.json, title=f"{args.gait} at ({args.vx}, {args.vy}) m/s, {args.yaw_rate} rad/s")
    return 0
