"""``arrl trot``: quadruped mode, convex-MPC trotting at a commanded velocity."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import bounded, emit, with_limit, writable_path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "trot", help="trot under convex MPC and report the tracking",
        description="Exit code 1 when the simulation goes unstable; 2 for a command beyond its limits.")
    p.add_argument("--vx", type=bounded(limits.TROT_VX), default=0.5, help=with_limit("forward command", limits.TROT_VX))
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
    p.add_argument("--video", help="MP4 file to record (headless)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_trot)


def cmd_trot(args) -> int:
    video = str(writable_path(args.video, (".mp4",))) if args.video else None
    from arrl.experiments.trot import TrotConfig, run_trot

    transient = min(2.0, args.seconds / 2)
    config = TrotConfig(vx=args.vx, vy=args.vy, yaw_rate=args.yaw_rate, seconds=args.seconds, seed=args.seed,
                        push=args.push, video=video, transient=transient,
                        recovery_window=min(2.0, args.seconds / 2))
    result = run_trot(config)
    result.pop("config")
    emit(result, args.json, title=f"trot at ({args.vx}, {args.vy}) m/s, {args.yaw_rate} rad/s")
    return 0
