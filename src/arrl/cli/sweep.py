"""``arrl sweep``, ``arrl report`` and ``arrl sim2real``: the paper's experiments (section IV)."""

from __future__ import annotations

import sys
from pathlib import Path

from arrl import limits
from arrl.cli.common import CliError, add_bounded, emit
from arrl.learning.presets import PRESETS
from arrl.experiments.policy import load_run_config
from arrl.experiments.sweep.grid import load_spec
from arrl.experiments.sweep.report import write_report
from arrl.experiments.sweep.runner import Paths, SweepInterrupted, SweepOptions, run_sweep, train_argv
from arrl.experiments.sweep.sim2real import sim2real
from arrl.robots import check_robot


def _folder(value: str, what: str, must_exist: bool = False) -> Path:
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise CliError(f"{what} {value!r} is a file, not a folder")
    if must_exist and not path.is_dir():
        raise CliError(f"{what} {value!r} does not exist")
    return path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="the paper's grid (or a TOML file's) as resumable `arrl train` runs, locally or on Ray",
        description="Each trial is one `arrl train` subprocess with its own run folder under OUT/trials; "
                    "OUT/sweep.json records every attempt. Running the same command again skips finished "
                    "trials and resumes the others from their checkpoints; a failing trial is tried once more.")
    p.add_argument("grid", metavar="paper|FILE.toml",
                   help="'paper': the paper's 38 methods (section IV); or a TOML file (docs/experiments.md)")
    p.add_argument("--out", required=True, help="sweep folder")
    p.add_argument("--preset", choices=tuple(PRESETS), help="base settings of every trial (default: the "
                                                               "file's, else paper)")
    add_bounded(p, "--steps", limits.TRAIN_STEPS, "env steps of every trial (t_max; default: the preset's)")
    add_bounded(p, "--seeds", limits.SWEEP_SEEDS,
                "trials per method: seeds 0..K-1 (default: the file's, else 3)")
    add_bounded(p, "--workers", limits.WORKERS,
                "trials at once (default: cores / cores per trial; Ray: the cluster's CPUs / cores per trial)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: subprocesses here (default); ray: one Ray task per trial")
    p.add_argument("--address", help="Ray: address of an existing cluster (default: start a local instance)")
    add_bounded(p, "--cpus-per-trial", limits.TRAIN_ENVS, "cores one trial uses (default: its n_envs)")
    overview = p.add_mutually_exclusive_group()
    overview.add_argument("--live", action="store_true", default=None, help="live table even without a terminal")
    overview.add_argument("--plain", dest="live", action="store_false", help="plain progress lines")
    p.add_argument("--allow-mixed", action="store_true",
                   help="keep finished trials that ran with other overrides than the file's now (default: refused)")
    p.add_argument("--dry-run", action="store_true", help="list the trials and their commands, run nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser(
        "report", help="Figs. 5-7 and the best-return table of a sweep, beside the paper's numbers",
        description="Writes fig5_pure_rl, fig6_black_box, fig7_arrl (PNG + CSV), table.md/.csv, trials.csv "
                    "and orderings.md into --out.")
    p.add_argument("sweep", metavar="SWEEP_DIR")
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser(
        "sim2real", help="Tables I and II: every trial's best policy deployed directly and progressively "
                         "on a held-out profile",
        description="Each trial's best policy on fresh episodes of --profile (e.g. real_robot), directly and "
                    "with progressive deployment; mean over trials per method and gait, beside the paper's "
                    "real-robot numbers.")
    p.add_argument("sweep", metavar="SWEEP_DIR")
    p.add_argument("--profile", required=True, help="held-out reality-gap profile (arrl/sim/profiles.toml)")
    p.add_argument("--out", required=True, help="tables folder")
    add_bounded(p, "--episodes", limits.EPISODES, "episodes per trial and deployment", default=5)
    add_bounded(p, "--seed", limits.SEED, "seed of the first episode", default=limits.FRESH_EPISODE_SEED)
    add_bounded(p, "--workers", limits.WORKERS, "trials evaluated at once", default=1)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sim2real)


def _command(args) -> list[str]:
    """The sweep's command line as given (recorded in the manifest)."""
    command = ["arrl", "sweep", args.grid, "--out", args.out, "--backend", args.backend]
    for flag in ("robot", "preset", "steps", "seeds", "workers", "address", "cpus_per_trial"):
        if getattr(args, flag) is not None:
            command += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
    return command


def _check_sweep_robot(robot: str | None, sweep) -> None:
    """``--robot``, if given, must be the robot of every trial of the sweep."""
    if robot is None:
        return

    for config in sorted(sweep.glob("trials/*/config.json")):
        check_robot(robot, load_run_config(config.parent).robot, f"trial {config.parent.name}")


def cmd_sweep(args) -> int:

    if args.address and args.backend != "ray":
        raise CliError("--address is for --backend ray")
    out = _folder(args.out, "--out")
    spec = load_spec(args.grid, preset=args.preset, steps=args.steps, seeds=args.seeds,
                     cpus_per_trial=args.cpus_per_trial, robot=args.robot)
    if args.dry_run:
        trials = spec.trials()
        for trial in trials:
            paths = Paths(out.resolve(), trial.name)
            print(f"{trial.name}: python {' '.join(train_argv(spec, trial, paths, resume=False))}")
        print(f"{len(spec.methods())} methods x {len(spec.seeds)} seeds = {len(trials)} trials")
        return 0
    options = SweepOptions(backend=args.backend, workers=args.workers, address=args.address, live=args.live,
                           command=_command(args), allow_mixed=args.allow_mixed)
    try:
        summary = run_sweep(spec, out, options)
    except SweepInterrupted as stopped:
        print(f"arrl: {stopped}", file=sys.stderr)
        return 130
    emit(summary, args.json, title=f"sweep {args.grid}")
    return 1 if summary["failed"] else 0


def cmd_report(args) -> int:
    sweep = _folder(args.sweep, "SWEEP_DIR", must_exist=True)
    _check_sweep_robot(args.robot, sweep)
    emit(write_report(sweep, _folder(args.out, "--out")), args.json, title=f"report {args.sweep}")
    return 0


def cmd_sim2real(args) -> int:
    sweep = _folder(args.sweep, "SWEEP_DIR", must_exist=True)
    _check_sweep_robot(args.robot, sweep)
    written = sim2real(sweep, args.profile, _folder(args.out, "--out"), episodes=args.episodes, seed=args.seed,
                       workers=args.workers)
    emit(written, args.json, title=f"sim2real {args.sweep} on {args.profile}")
    return 0
