"""``arrl play``: the mode machine live in MuJoCo's viewer, steered from the keyboard."""

from __future__ import annotations

import sys

from arrl import limits
from arrl.cli.common import CliError, bounded, emit, with_limit
from arrl.controllers.mpc.gait import GAITS
from arrl.experiments.play import KEY_HELP, PlayConfig, play


def register(subparsers) -> None:
    keys = "; ".join(f"{key}: {what}" for key, what in KEY_HELP)
    p = subparsers.add_parser(
        "play", help="watch and drive the robot live: trot, stand up, walk on two legs, kneel (needs a display)",
        description="MuJoCo's viewer on the mode machine, in real time. Without --policy/--params: the shipped "
                    f"default theta' (robots/mini_cheetah/theta/sine.json). Keys: {keys}. Without a display it exits 2; "
                    "`arrl demo --video FILE` records the same modes instead.",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--policy", metavar="RUN_DIR", help="walk on two legs with a training run's best policy and theta'")
    source.add_argument("--params", metavar="FILE", help="walk on two legs with a theta' JSON file (base controller alone)")
    p.add_argument("--gait", choices=tuple(GAITS), default="trot", help="the gait on four legs")
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("the start's joint perturbation seed", limits.SEED))
    p.add_argument("--push", type=bounded(limits.PUSH), default=5.0, help=with_limit("impulse of a push key", limits.PUSH))
    p.add_argument("--realtime-factor", type=bounded(limits.REALTIME_FACTOR), default=1.0,
                   help=with_limit("simulated s per wall s (0: as fast as it runs)", limits.REALTIME_FACTOR))
    p.add_argument("--seconds", type=bounded(limits.WALL_SECONDS), default=None,
                   help=with_limit("end after this wall time (default: when the window closes)", limits.WALL_SECONDS))
    p.add_argument("--json", action="store_true", help="the session's summary (modes, keys, distance) as JSON")
    p.set_defaults(func=cmd_play)


def cmd_play(args) -> int:
    config = PlayConfig(seed=args.seed, gait=args.gait, push_impulse=args.push, realtime_factor=args.realtime_factor,
                        seconds=args.seconds)
    try:
        result = play(config, policy_run=args.policy, params_file=args.params, robot=args.robot,
                      log=lambda line: print(f"play: {line}", file=sys.stderr, flush=True))
    except RuntimeError as error:
        raise CliError(str(error)) from None
    emit(result, args.json, title="arrl play")
    return 0
