"""``arrl transition``: quadruped -> bipedal or back, from a settled, perturbed start."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import bounded, emit, robot_or_default, with_limit, writable_path
from arrl.experiments.transition import TransitionRunConfig, run_transition
from arrl.experiments.transition_search import MARGIN_CLIP, FieldBounds, TransitionSearchConfig, run_transition_search
from arrl.experiments.transition_trials import MAX_DURATION, STARTS, TransitionTrialsConfig, run_trials
from arrl.robots import TRANSITIONS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "transition", help="switch between quadruped and bipedal mode and report each phase",
        description="Run one transition and report its phases; exit code 1 when a phase misses its exit condition.")
    p.add_argument("--to", choices=("biped", "quad"), default="biped",
                   help="biped: stand up from the quadruped stance; quad: get down from the bipedal stance")
    p.add_argument("--seed", type=bounded(limits.SEED), default=0,
                   help=with_limit("seeds the initial joint perturbation", limits.SEED))
    p.add_argument("--perturbation", type=bounded(limits.PERTURBATION), default=0.05,
                   help=with_limit("uniform +- on every initial joint angle", limits.PERTURBATION))
    p.add_argument("--hold", type=bounded(limits.Limit(0.0, limits.SIM_SECONDS.high, "s")), default=0.0, metavar="S",
                   help=with_limit("after --to biped, balance S seconds under the PD base controller (no gait)",
                                   limits.Limit(0.0, limits.SIM_SECONDS.high, "s")))
    p.add_argument("--video", help="write an MP4 of the run (MUJOCO_GL=egl)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_transition)
    register_search(subparsers)
    register_trials(subparsers)


def cmd_transition(args) -> int:
    video = str(writable_path(args.video, (".mp4",))) if args.video else None

    config = TransitionRunConfig(to=args.to, robot=robot_or_default(args), seed=args.seed, perturbation=args.perturbation, hold_s=args.hold,
                                 video=video)
    result = run_transition(config)
    if not args.json:
        result["phases"] = "; ".join(
            f"{p['name']} {p['start']:.2f}-{p['end']:.2f} s {'ok' if p['met'] else 'MISSED'}" for p in result["phases"]
        )
    emit(result, args.json, title=f"transition to {args.to}")
    return 0 if result["success"] else 1


def register_search(subparsers) -> None:
    p = subparsers.add_parser(
        "transition-search", help="search a robot's transition schedule (nevergrad) and write it to a file",
        description="Black-box search over TransitionConfig fields, scored on the nominal robot and K drawn "
                    "ones: success first, then duration and CoM margin. Progress on stderr; the file records "
                    "the command, the chosen fields and their figures (a robot folder ships it as transition.json).")
    p.add_argument("--to", choices=("biped", "quad", "both"), default="both", help="the transitions each candidate runs")
    p.add_argument("--field", action="append", required=True, metavar="NAME=LOW:HIGH",
                   help="a searched TransitionConfig field and its bounds (repeat for more)")
    p.add_argument("--budget", type=bounded(limits.SEARCH_BUDGET), default=30,
                   help=with_limit("candidates told to the optimiser", limits.SEARCH_BUDGET))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("seeds the optimiser", limits.SEED))
    p.add_argument("--optimiser", default="cmaes", help="cmaes, tbpsa or bo")
    p.add_argument("--sigma", type=float, default=0.2, help="initial step in the unit cube of the bounds")
    p.add_argument("--draws", type=bounded(limits.Limit(0, 1000, integer=True)), default=2,
                   help="K: randomised robots each candidate also runs on (seeds 0..K-1)")
    p.add_argument("--profile", default="randomised:0.1", help="reality-gap profile of those robots")
    p.add_argument("--start", choices=STARTS, default="stand",
                   help="stand: each run from the settled stance; motion: up straight from a 0.5 m/s trot, down "
                        "straight from walking (the walking controller's graceful stop counted), then trotting off")
    p.add_argument("--transition", choices=TRANSITIONS, default="paper",
                   help="the robot's schedule the search starts from and changes the fields of")
    p.add_argument("--duration-weight", type=bounded(limits.Limit(0.0, 1.0 / MAX_DURATION)), default=0.01,
                   help="fitness per s of mean duration (a failed run weighs 1)")
    p.add_argument("--margin-weight", type=bounded(limits.Limit(0.0, 1.0 / MARGIN_CLIP)), default=1.0,
                   help="fitness per m of the smallest CoM margin, subtracted")
    p.add_argument("--max-seconds", type=bounded(limits.Limit(0.1, MAX_DURATION, "s")), default=None,
                   help="a run that succeeds but lasts longer counts as failing by its excess (1 s over: one "
                        "failed run); default: no limit")
    p.add_argument("--out", required=True, help="the schedule file to write (.json); the search checkpoints "
                                                "beside it (OUT.checkpoint.pkl) until it ends")
    p.add_argument("--resume", action="store_true", help="continue the killed search whose checkpoint is beside --out")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_transition_search)


def cmd_transition_search(args) -> int:
    out = writable_path(args.out, (".json",))

    config = TransitionSearchConfig(robot=robot_or_default(args), to=args.to,
                                    fields=tuple(FieldBounds.parse(f) for f in args.field), budget=args.budget,
                                    seed=args.seed, optimiser=args.optimiser, sigma=args.sigma, draws=args.draws,
                                    profile=args.profile, start=args.start, transition=args.transition,
                                    duration_weight=args.duration_weight, margin_weight=args.margin_weight,
                                    max_seconds=args.max_seconds)
    record = run_transition_search(config, out, resume=args.resume)
    emit({k: record[k] for k in ("command", "transition", "fitness", "figures")}, args.json,
         title=f"transition search on the {record['robot']}")
    return 0


def register_trials(subparsers) -> None:
    p = subparsers.add_parser(
        "transition-trials", help="run a robot's transition schedule on many robots and count its successes",
        description="Each run's robot of --profile and its start are drawn from its seed. Per direction: the "
                    "successes and the median and largest duration of the successful runs. A line per run on "
                    "stderr; exit code 1 when a run fails.")
    p.add_argument("--transition", choices=TRANSITIONS, default="paper", help="the robot's schedule")
    p.add_argument("--start", choices=STARTS, default="stand",
                   help="stand: from the settled stance; motion: up straight from a 0.5 m/s trot, down straight "
                        "from walking (the walking controller's graceful stop counted), then trotting off")
    p.add_argument("--to", choices=("biped", "quad", "both"), default="both", help="the transitions to run")
    p.add_argument("--profile", default="nominal", help="reality-gap profile of the robots (nominal, randomised:R, ...)")
    p.add_argument("--episodes", type=bounded(limits.EPISODES), default=10,
                   help=with_limit("runs per direction", limits.EPISODES))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("the first run's seed", limits.SEED))
    p.add_argument("--policy", metavar="RUN_DIR",
                   help="with --start motion: walk before the way down with this training run's best policy "
                        "(default: the robot's shipped theta' alone)")
    p.add_argument("--json", action="store_true", help="machine-readable output (every run's outcome too)")
    p.set_defaults(func=cmd_transition_trials)


def cmd_transition_trials(args) -> int:
    config = TransitionTrialsConfig(robot=robot_or_default(args), transition=args.transition, start=args.start,
                                    to=args.to, profile=args.profile, episodes=args.episodes, seed=args.seed,
                                    policy=args.policy)
    result = run_trials(config)
    if not args.json:
        result.pop("runs")
    emit(result, args.json, title=f"{args.transition} transitions on {args.profile}")
    return 0 if all(v["successes"] == v["runs"] for k, v in result.items() if k.startswith("to ")) else 1
