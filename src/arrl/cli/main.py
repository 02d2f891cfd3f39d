"""The ``arrl`` command: one subcommand per capability, each mapping onto a config."""

from __future__ import annotations

import os
import sys

from arrl.cli import biped, demo, deploy, quadruped, robot, sweep, train, transition
from arrl.cli.common import USAGE_ERROR, CliError, Parser, one_line
from arrl.learning.rundir import RunError
from arrl.sim.render import RenderError
from arrl.sim.simulator import SimulationUnstable

COMMAND_MODULES = (robot, biped, transition, quadruped, train, demo, sweep, deploy)


def build_parser() -> Parser:
    parser = Parser(prog="arrl", description="Multi-modal legged locomotion with Automated Residual RL.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return USAGE_ERROR
        return int(args.func(args) or 0)
    except (CliError, ValueError, RunError, RenderError) as error:
        # ValueError: a config rejected its values; RunError: a run folder that cannot be used as
        # asked; all are the user's input, not a bug
        if os.environ.get("ARRL_DEBUG"):
            raise
        print(f"arrl: error: {one_line(error)}", file=sys.stderr)
        return USAGE_ERROR
    except SimulationUnstable as error:  # within the stated limits, yet the physics blew up: a failure
        print(f"arrl: failed: {one_line(error)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as error:  # TrainingInterrupted says where the checkpoint is
        print(f"arrl: interrupted{': ' + one_line(error) if str(error) else ''}", file=sys.stderr)
        return getattr(error, "exit_code", 130)


if __name__ == "__main__":
    sys.exit(main())
