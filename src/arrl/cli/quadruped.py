"""``arrl trot``: quadruped mode, convex-MPC trotting at a commanded velocity."""

from __future__ import annotations

from arrl.cli.common import CliError, emit, positive_float, writable_path


def register(subparsers) -> None:
    p = subparsers.add_parser("trot", help="trot under convex MPC and report the tracking")
    p.add_argument("--vx", type=float, default=0.5, help="m/s, forward command")
    p.add_argument("--vy", type=float, default=0.0, help="m/s, lateral command (left positive)")
    p.add_argument("--yaw-rate", type=float, default=0.0, help="rad/s, turning command")
    p.add_argument("--seconds", type=positive_float, default=10.0, help="s of trotting after a 0.5 s stand")
    p.add_argument("--seed", type=int, default=0, help="draws the initial joint perturbation and heading")
    p.add_argument("--push", type=float, default=0.0, metavar="NS",
                   help="N s, lateral impulse on the torso (over 0.1 s) in the middle of the trot")
    p.add_argument("--video", help="MP4 file to record (headless)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_trot)


def cmd_trot(args) -> int:
    if args.push < 0:
        raise CliError(f"--push must be >= 0, got {args.push}")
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
