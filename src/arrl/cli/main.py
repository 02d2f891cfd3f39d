"""The ``arrl`` command: one subcommand per capability, each mapping onto a config."""

from __future__ import annotations

import os
import signal
import sys

from arrl.cli import biped, demo, deploy, play, quadruped, robot, sweep, train, transition
from arrl.cli.common import USAGE_ERROR, CliError, Parser, add_robot_option, one_line
from arrl.learning.rundir import RunError
from arrl.sim.render import RenderError
from arrl.sim.simulator import SimulationUnstable

COMMAND_MODULES = (robot, biped, transition, quadruped, train, demo, play, sweep, deploy)


def build_parser() -> Parser:
    parser = Parser(prog="arrl", description="Multi-modal legged locomotion with Automated Residual RL.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    for sub in subparsers.choices.values():  # every command drives (or checks) one robot
        add_robot_option(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a training run's own handler: the same clean stop as Ctrl-C, exit 143."""

    exit_code = 143


def _terminate(_signum, _frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # a SIGTERM (a scheduler's stop) ends every command as Ctrl-C does, not with a traceback; a
    # training run installs its own handlers, which checkpoint first
    previous = signal.getsignal(signal.SIGTERM)
    if previous is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminate)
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
    except OSError as error:  # the system refused (a read-only or full disk, a path it cannot encode): one line
        if os.environ.get("ARRL_DEBUG"):
            raise
        where = f": {error.filename!r}" if getattr(error, "filename", None) else ""
        print(f"arrl: error: {error.strerror or one_line(error)}{where}", file=sys.stderr)
        return USAGE_ERROR
    except SimulationUnstable as error:  # within the stated limits, yet the physics blew up: a failure
        print(f"arrl: failed: {one_line(error)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as error:  # TrainingInterrupted says where the checkpoint is
        print(f"arrl: {'terminated' if isinstance(error, Terminated) else 'interrupted'}"
              f"{': ' + one_line(error) if str(error) else ''}", file=sys.stderr)
        return getattr(error, "exit_code", 130)
    finally:
        if previous is signal.SIG_DFL:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


if __name__ == "__main__":
    sys.exit(main())
