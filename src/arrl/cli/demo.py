"""``arrl demo``: the full multi-modal run, four legs to two and back."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import bounded, emit, gait_change, with_limit, writable_path
from arrl.controllers.mpc.gait import GAITS
from arrl.experiments.demo import DemoConfig, run_demo
from arrl.robots import TRANSITIONS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="trot, stand up, walk on two legs, go back down, trot on",
        description="Without --policy/--params: the shipped default theta' (robots/mini_cheetah/theta/sine.json).",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--policy", metavar="RUN_DIR", help="a training run folder: its best policy and theta'")
    source.add_argument("--params", metavar="FILE", help="a theta' JSON file: base controller alone")
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("seed", limits.SEED))
    p.add_argument("--walk-seconds", type=bounded(limits.SIM_SECONDS), default=20.0,
                   help=with_limit("bipedal walking at most", limits.SIM_SECONDS))
    p.add_argument("--gait", choices=tuple(GAITS), default="trot", help="the first trot's gait on four legs")
    p.add_argument("--gait-change", action="append", default=[], metavar="T:GAIT", type=gait_change,
                   help="change the first trot to GAIT T s after it starts, at its first safe phase (repeatable)")
    p.add_argument("--trot-on-gait", choices=tuple(GAITS), default="trot",
                   help="the gait it moves off in, back on four legs (e.g. gallop)")
    p.add_argument("--transition", choices=TRANSITIONS, default="paper",
                   help="paper: the paper's hand-crafted transitions, the trot stopping first; fast: the robot's "
                        "searched schedule, up straight from the trot and down straight from walking")
    p.add_argument("--video", help="MP4 of the whole run")
    p.add_argument("--figure", help="timeline PNG (mode, height, pitch, x)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    video = writable_path(args.video, (".mp4",)) if args.video else None
    figure = writable_path(args.figure, (".png",)) if args.figure else None

    import sys

    config = DemoConfig(seed=args.seed, robot=args.robot, walk_seconds=args.walk_seconds, gait=args.gait,
                        gait_changes=tuple(args.gait_change), trot_on_gait=args.trot_on_gait,
                        transition=args.transition)
    result = run_demo(config, policy_run=args.policy,
                      params_file=args.params, video=video, figure=figure,
                      log=lambda line: print(f"demo: {line}", file=sys.stderr, flush=True))
    emit(result, args.json, title="multi-modal demo")
    return 0 if result["success"] else 1
