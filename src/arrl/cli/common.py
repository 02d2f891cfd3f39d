"""What every subcommand shares: one-line errors, output paths, JSON or table output."""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

from arrl.controllers.mpc.gait import GAITS
from arrl.limits import Limit
from arrl import limits
from arrl.modes.progressive import ORIGINAL_START_DELAY_S, ProgressiveConfig
from arrl.robots import DEFAULT_ROBOT, robot_names, robot_params

USAGE_ERROR = 2


class CliError(Exception):
    """A bad argument found after parsing; reported on one line, exit code 2."""


def one_line(error: BaseException) -> str:
    """An error's message on one line (a library's may span several)."""
    return " ".join(str(error).split())


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit 2 instead of usage + message."""

    def error(self, message):
        raise CliError(f"{message} (see '{self.prog} --help')")


def writable_path(value: str, suffixes: tuple[str, ...] = ()) -> Path:
    """An output file path whose folder exists and is writable; checked before any work."""
    path = Path(value)
    if suffixes and path.suffix.lower() not in suffixes:
        raise CliError(f"output {value!r} must end with {' or '.join(suffixes)}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise CliError(f"cannot write {value!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CliError(f"cannot write {value!r}: permission denied")
    return path


def writable_folder(value: str, option: str = "--out", room_bytes: int = 0) -> Path:
    """An output folder (new or existing) that can be written, with ``room_bytes`` free: tried with a
    real file (permission bits do not stop root; a read-only mount does), and named in a way the
    libraries can encode, before any work."""
    path = Path(value)
    try:  # a non-ASCII name under a non-UTF-8 locale reaches Python as surrogates, which TensorBoard,
        str(path.resolve()).encode("utf-8")  # torch and onnx cannot encode: refused now, not mid-run
    except UnicodeEncodeError:
        raise CliError(f"{option} {value!r} cannot be named to the libraries under this locale "
                       f"({sys.getfilesystemencoding()}); set a UTF-8 locale (LANG=C.UTF-8) or use an ASCII "
                       "path") from None
    if path.exists() and not path.is_dir():
        raise CliError(f"{option} {value!r} is a file; name a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CliError(f"{option} {value!r}: {str(existing)!r} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
        free = shutil.disk_usage(existing).free
    except OSError as error:
        raise CliError(f"{option} {value!r} cannot be written ({error.strerror or error})") from None
    if free < room_bytes:
        raise CliError(f"{option} {value!r}: {free / 1e6:.1f} MB free, {room_bytes / 1e6:.0f} MB needed")
    return path


ROBOT_HELP = (f"the robot: a folder's name under arrl/robots/ ({DEFAULT_ROBOT}, the default; "
              f"{', '.join(n for n in robot_names() if n != DEFAULT_ROBOT)}) or a robot folder's "
              "path (docs/robots.md); for a run, export or theta' file it must be the one it was made on")


def robot_option(value: str) -> str:
    """An argparse type for ``--robot``: a robot's name or a robot folder's path, checked at once."""
    import argparse


    try:
        robot_params(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return value


def add_robot_option(parser) -> None:
    """``--robot NAME`` on a subcommand; None when not given (the default robot, or the one a run,
    an export or a theta' file was made on)."""
    parser.add_argument("--robot", type=robot_option, default=None, metavar="NAME", help=ROBOT_HELP)


def robot_or_default(args) -> str:
    return args.robot or DEFAULT_ROBOT


def bounded(limit: Limit):
    """An argparse type for a number in ``limit`` (argparse names the option in its error)."""
    def parse(value: str):
        try:
            number = int(value) if limit.integer else float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if limit.integer else 'a number'} in {limit}, got {value!r}") from None
        try:
            limit.check("value", number)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be in {limit}, got {value!r}") from None
        return number

    parse.__name__ = "number"  # argparse shows the type's name in some messages
    return parse


def add_bounded(parser, flag: str, limit: Limit, text: str, **kwargs) -> None:
    """An option whose type refuses what ``limit`` does and whose help states it: one object, both."""
    parser.add_argument(flag, type=bounded(limit), help=with_limit(text, limit), **kwargs)


def with_limit(text: str, limit: Limit) -> str:
    """Help text that states the accepted range."""
    return f"{text} (in {limit})".replace("%", "%%")


def _plain(value):
    """JSON-safe copy: numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return _plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def emit(result: dict, as_json: bool, title: str = "") -> None:
    """Print a result as JSON (machine) or as an aligned table (person)."""
    result = _plain(result)
    if as_json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=title or None, show_header=False, box=None, pad_edge=False)
    for key, value in result.items():
        if isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, (dict, list)):
            value = json.dumps(value if not isinstance(value, dict) else value, default=str)
            value = value if len(value) < 160 else value[:157] + "..."
        table.add_row(f"[bold]{key}[/bold]", escape(str(value)))  # "[false, true]" is no style tag
    Console().print(table)


def add_progressive_options(parser) -> None:
    """``--start-delay S`` and ``--back-off R`` of the commands that deploy progressively
    (:class:`ProgressiveConfig`'s ``start_delay_s`` and ``back_off_rate``)."""

    parser.add_argument("--start-delay", type=bounded(limits.START_DELAY), metavar="S",
                        help=with_limit(f"with --progressive: s of PD balance alone before A ramps (default "
                                        f"{ProgressiveConfig.start_delay_s:g}, the gate's window; the original "
                                        f"robot's 200 ticks are {ORIGINAL_START_DELAY_S:g}; docs/deployment.md)",
                                        limits.START_DELAY))
    parser.add_argument("--back-off", type=bounded(limits.BACK_OFF), metavar="R",
                        help=with_limit(f"with --progressive: A / A_set lowered per 2 ms tick while the pitch gate "
                                        f"fails, ramped back when it holds (default {ProgressiveConfig.back_off_rate:g}; "
                                        "0: the paper's hold, eqs. 8-9; docs/deployment.md)", limits.BACK_OFF))


def progressive_config(args):
    """The progressive deployment of ``--progressive`` / ``--start-delay`` / ``--back-off`` (None: direct deployment)."""
    given = {field: value for field, value in (("start_delay_s", args.start_delay), ("back_off_rate", args.back_off))
             if value is not None}
    if not getattr(args, "progressive", True):
        if given:
            raise CliError("--start-delay and --back-off apply to progressive deployment only; add --progressive")
        return None
    return ProgressiveConfig(**given)


def gait_change(text: str) -> tuple[float, str]:
    """An option's ``T:GAIT``: a change to GAIT (a four-legged gait) T s after the trot starts."""
    t, sep, gait = text.partition(":")
    try:
        seconds = float(t)
    except ValueError:
        seconds = math.nan
    if not sep or not math.isfinite(seconds) or seconds < 0 or gait not in GAITS:
        raise argparse.ArgumentTypeError(f"{text!r} is not T:GAIT with T >= 0 s and GAIT one of {', '.join(GAITS)}")
    return seconds, gait
