"""``arrl train`` and ``arrl evaluate``: ARRL, pure RL and pure black-box runs and their figures."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from arrl import limits
from arrl.controllers.gaits import GAITS
from arrl.envs.bipedal import RESIDUAL_FORMS
from arrl.experiments.evaluate import DEFAULT_SEED, evaluate_run, evaluation_table
from arrl.learning.agents import AGENTS
from arrl.learning.rl_config import RLConfig, RL_SECTIONS
from arrl.learning.config import TrainConfig, applicable
from arrl.learning.presets import DEFAULT_PRESET, PRESETS, resolve_config
from arrl.learning.optimisers import OPTIMISERS
from arrl.robots import DEFAULT_ROBOT, check_robot
from arrl.typed import field_docs
from arrl.cli.common import (CliError, add_progressive_options, bounded, emit, progressive_config, with_limit,
                             writable_folder)
from arrl.experiments.policy import load_run_config

# free space a run needs for its checkpoints: an off-policy agent's replay buffer of 1e6 steps is ~150 MB
TRAIN_ROOM_BYTES = 500_000_000


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train", help=f"train ARRL / pure RL / pure black-box (no arguments: the {DEFAULT_PRESET} preset)",
        description=f"Without arguments: the {DEFAULT_PRESET} preset (ARRL, ARS + CMA, Rose, additive residual, "
                    "trained on randomised:0.1; about 30 min on 2 cores). A preset's values that do not apply to "
                    "the chosen family (--agent none, --optimiser none) are left out; a --config value the "
                    "family contradicts is refused.",
    )
    p.add_argument("--preset", choices=tuple(PRESETS), help=f"base settings (default {DEFAULT_PRESET})")
    for name in FIELD_OPTIONS:
        add_field_option(p, name, **FIELD_OPTIONS[name])
    p.add_argument("--out", help="run folder (default runs/<preset>-[<robot>-]<agent>-<optimiser>-<gait>-s<seed>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run folder's newest complete checkpoint; other options must agree with the "
                        "run's config (only --steps may grow, recorded in its history)")
    sections = ", ".join(f"'{name}' of {cls.__name__} fields" for name, cls in RL_SECTIONS.items())
    p.add_argument("--config", help=f"JSON file of TrainConfig fields: 'rl' a table of {RLConfig.__name__} fields "
                                    f"with a table per algorithm ({sections}; a section's field may also stand in 'rl' "
                                    "itself, as older files wrote it), 'env_kwargs' one of BipedalWalkConfig fields "
                                    "(docs/training.md)")
    p.add_argument("--no-progress", action="store_true", help="no live progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser(
        "evaluate", help="a run's best policy beside its theta' alone, on fresh episodes of any profile",
        description="Rows: the policy; its theta' alone (zero residual); the theta' the RL phase started "
                    "from; the initial theta'. Same episodes (and, on a randomised profile, the same robots) for all.")
    p.add_argument("--run", required=True, help="run folder")
    p.add_argument("--profile", help="reality-gap profile (default: the run's evaluation profile); "
                                     "nominal, randomised:R, or a fixed one of arrl/sim/profiles.toml")
    p.add_argument("--episodes", type=bounded(limits.EPISODES), default=5, help=with_limit("episodes", limits.EPISODES))
    p.add_argument("--seed", type=bounded(limits.SEED), default=DEFAULT_SEED,
                   help=with_limit("seed of the first fresh episode", limits.SEED))
    p.add_argument("--progressive", action="store_true",
                   help="deploy progressively (paper eqs. 8-9): ramp A, then the residual, with the graceful stop")
    add_progressive_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)


# options of ``arrl train`` that set the TrainConfig field of the same name, each with its help made from
# the field's docstring (and the field's limit), and argparse's other arguments
FIELD_OPTIONS = {"agent": {"metavar": f"{{{','.join(AGENTS)},none,module:Class}}"},
                 "optimiser": {"choices": (*OPTIMISERS, "none")}, "gait": {"choices": GAITS}, "steps": {}, "seed": {},
                 "residual_form": {"choices": RESIDUAL_FORMS}, "profile": {}, "eval_profile": {}, "n_envs": {},
                 "env_workers": {"limit": limits.ENV_WORKERS}}
# ... those a resume checks against the run (--robot is every command's; --steps may grow)
_FIELD_OPTIONS = ("robot", *(name for name in FIELD_OPTIONS if name != "steps"))


def add_field_option(parser, name: str, limit=None, **kwargs) -> None:
    """``--name`` for TrainConfig's field ``name``: its help the field's docstring, its type (and the
    range the help states) the field's limit, or ``limit``."""
    limit = limit or {f.name: f for f in dataclasses.fields(TrainConfig)}[name].metadata.get("limit")
    text = field_docs(TrainConfig)[name]
    if limit is not None:
        kwargs.update(type=bounded(limit), help=with_limit(text, limit))
    else:
        kwargs.update(help=text.replace("%", "%%"))
    parser.add_argument(f"--{name.replace('_', '-')}", **kwargs)


def _resume_config(args):
    """The run's own config; every option given must agree with it (``--steps`` may only grow)."""
    config = load_run_config(args.out)
    explicit = {name: getattr(args, name) for name in _FIELD_OPTIONS if getattr(args, name) is not None}
    source = {name: f"--{name.replace('_', '-')} {value}" for name, value in explicit.items()}
    asked = dict(explicit)
    if args.preset or args.config:  # what the preset and file set, with the options on top
        resolved = resolve_config(args.preset or DEFAULT_PRESET, args.config, **explicit).to_dict()
        preset = applicable(PRESETS[args.preset], resolved["agent"], resolved["optimiser"]) if args.preset else {}
        for name in preset:
            source.setdefault(name, f"{name} {resolved[name]} (from --preset {args.preset})")
        for name in json.loads(Path(args.config).read_text()) if args.config else ():
            source[name] = source.get(name) if name in explicit else f"{name} {resolved[name]} (from --config)"
        asked = {name: resolved[name] for name in source if name not in ("steps", "history")}
    saved = config.to_dict()
    clashes = []
    for name, value in sorted(asked.items()):
        if json.dumps(value, sort_keys=True, default=list) != json.dumps(saved.get(name), sort_keys=True, default=list):
            clashes.append(f"{source[name]} but the run has {saved.get(name)}")
    if clashes:
        raise CliError(f"--resume: {', '.join(clashes)}; a resume continues the same run (only --steps may grow)")
    if args.steps is not None:
        if args.steps < config.steps:
            raise CliError(f"--resume: --steps {args.steps} is below the run's {config.steps}; it may only grow")
        config = dataclasses.replace(config, steps=args.steps)
    return config


def cmd_train(args) -> int:
    if args.config and not Path(args.config).is_file():
        raise CliError(f"--config {args.config!r}: file not found")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise CliError(f"--out {args.out!r} is a file; name a run folder")
    if args.resume:
        if not args.out:
            raise CliError("--resume needs --out RUN_DIR")
        if not Path(args.out, "config.json").is_file():
            raise CliError(f"--resume: --out {args.out!r} holds no run (no config.json)")
        config = _resume_config(args)
    else:
        options = {name: getattr(args, name) for name in (*_FIELD_OPTIONS, "steps")}
        config = resolve_config(args.preset or DEFAULT_PRESET, args.config, **options)
    preset = args.preset or DEFAULT_PRESET
    robot = "" if config.robot == DEFAULT_ROBOT else f"{Path(config.robot).name}-"
    out = args.out or f"runs/{preset}-{robot}{config.agent}-{config.optimiser}-{config.gait}-s{config.seed}"
    if not args.resume and Path(out, "config.json").exists():
        raise CliError(f"{out} already holds a run; use --resume or another --out")
    writable_folder(out, "--out", room_bytes=TRAIN_ROOM_BYTES)  # before the warm start, not at its checkpoint
    from arrl.experiments.training import train_and_report  # torch and SB3 load only when a run trains

    summary = train_and_report(config, out, resume=args.resume, show_progress=not args.no_progress)
    summary["run"] = out
    emit(summary, args.json, title=f"train {config.family}")
    return 0


def cmd_evaluate(args) -> int:
    if not Path(args.run, "config.json").is_file():
        raise CliError(f"--run {args.run!r} is not a run folder (no config.json)")

    check_robot(args.robot, load_run_config(args.run).robot, f"run {args.run!r}")
    report = evaluate_run(args.run, args.profile, args.episodes, args.seed, progressive=progressive_config(args))
    if args.json:
        emit(report, True)
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.run} on {report['profile']} ({report['episodes']} episodes, seed {report['seed']})")
    for column in ("", "mean return", "mean distance (m)", "min distance (m)", "falls", "mean steps"):
        table.add_column(column, justify="left" if not column else "right")
    for name, ret, dist, min_dist, falls, steps in evaluation_table(report):
        table.add_row(name, f"{ret:.1f}", f"{dist:.3f}", f"{min_dist:.3f}", falls, f"{steps:.0f}")
    console = Console()
    console.print(table)
    share, gain = report["residual_share"], report["rl_phase_gain"]
    console.print(f"residual's share (policy - theta' alone): return {share['return']:+.1f}, "
                  f"distance {share['distance']:+.3f} m, falls {share['falls']:+d}")
    console.print(f"RL phase's gain (policy - its start): return {gain['return']:+.1f}, "
                  f"distance {gain['distance']:+.3f} m, falls {gain['falls']:+d}")
    if report.get("falls_by_friction"):
        bands = Table(title="falls by ground friction")
        bands.add_column("")
        first = next(iter(report["falls_by_friction"].values()))
        for band in first:
            bands.add_column(f"{band['low']:.1f}-{band['high']:.1f}" if band["high"] else f">= {band['low']:.1f}",
                             justify="right")
        for name, row in report["falls_by_friction"].items():
            bands.add_row(name, *(f"{band['falls']}/{band['episodes']}" for band in row))
        console.print(bands)
    return 0
