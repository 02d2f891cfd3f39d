"""``arrl gaits``, ``arrl rollout``, ``arrl gait-search``: the bipedal base controller and its gaits."""

from __future__ import annotations

from arrl import limits
from arrl.cli.common import CliError, bounded, emit, robot_or_default, with_limit, writable_path

from arrl.controllers.base_controller import DEFAULT_THETA_RANGES, THETA_RANGES, as_theta
from arrl.controllers.gaits import GAITS
from arrl.experiments.gait_search import GaitSearchConfig, run_gait_search
from arrl.experiments.rollout import (NOISE_KINDS, RolloutConfig, params_robot, read_params, read_params_file, run_rollout,
                                      write_params_file)
from arrl.learning.optimisers import OPTIMISERS
from arrl.learning.scheduler import FITNESSES
from arrl.experiments.gait_figure import plot_gaits
from arrl.robots import check_robot, robot_params

GAIT_CHOICES = (*GAITS, "none")  # "none": the base controller's balance alone, no gait
SEARCH = GaitSearchConfig()  # the defaults of `arrl gait-search`


def register(subparsers) -> None:
    p = subparsers.add_parser("gaits", help="plot the foot paths of the four gaits (paper Fig. 4)")
    p.add_argument("--out", required=True, help="output PNG file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_gaits)

    p = subparsers.add_parser("rollout", help="evaluate the base controller alone (zero residual)")
    p.add_argument("--gait", choices=GAIT_CHOICES, help="gait (default: the params file's, else sine)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--params", help="theta' parameter file (JSON: {\"gait\": ..., \"theta\": {...}})")
    source.add_argument("--random", action="store_true", help="theta' drawn in its ranges from the seed")
    p.add_argument("--episodes", type=bounded(limits.EPISODES), default=5, help=with_limit("episodes", limits.EPISODES))
    p.add_argument("--seed", type=bounded(limits.SEED), default=0, help=with_limit("seed", limits.SEED))
    p.add_argument("--settle-sweep", action="store_true",
                   help="one episode from each reset settle (1-10 ticks) instead of --episodes random resets")
    p.add_argument("--profile", default="nominal", help="reality-gap profile (nominal, randomised:R, low_friction, ...)")
    p.add_argument("--action-noise", type=bounded(limits.ACTION_NOISE), default=0.0,
                   help=with_limit("std of a random RL action added to the base controller (exploration it must "
                                   "survive)", limits.ACTION_NOISE))
    p.add_argument("--action-noise-kind", choices=NOISE_KINDS, default="gaussian",
                   help="gaussian: white (TD3's); ou: Ornstein-Uhlenbeck correlated over 0.2 s; uniform: in "
                        "[-std sqrt 3, std sqrt 3] (std 0.577: SB3's warm-up, uniform in the action box)")
    p.add_argument("--video", help="MP4 of the first episode")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_rollout)

    p = subparsers.add_parser("gait-search", help="black-box search of theta' for one gait, zero residual "
                                                  "(arrl train --agent none with these defaults)")
    p.add_argument("--gait", choices=GAIT_CHOICES[:-1], required=True)
    p.add_argument("--budget", type=bounded(limits.SEARCH_BUDGET), default=SEARCH.budget,
                   help=with_limit("candidates (episodes each)", limits.SEARCH_BUDGET))
    p.add_argument("--seed", type=bounded(limits.SEED), default=SEARCH.seed, help=with_limit("seed", limits.SEED))
    p.add_argument("--optimiser", choices=tuple(OPTIMISERS), default=SEARCH.optimiser)
    p.add_argument("--fitness", choices=FITNESSES, default=SEARCH.fitness)
    p.add_argument("--fall-penalty", type=bounded(limits.FALL_PENALTY), default=SEARCH.fall_penalty,
                   help=with_limit("fitness penalty of a fall", limits.FALL_PENALTY))
    p.add_argument("--episodes-per-candidate", type=bounded(limits.EPISODES), default=SEARCH.episodes_per_candidate,
                   help=with_limit("episodes per candidate, reset settles spread over the range", limits.EPISODES))
    p.add_argument("--sigma", type=bounded(limits.SEARCH_SIGMA), default=SEARCH.sigma,
                   help=with_limit("initial step in the unit cube of the ranges", limits.SEARCH_SIGMA))
    p.add_argument("--finalists", type=bounded(limits.EPISODES), default=SEARCH.finalists,
                   help=with_limit("best candidates run again from every reset", limits.EPISODES))
    p.add_argument("--verify-episodes", type=bounded(limits.EPISODES), default=SEARCH.verify_episodes,
                   help=with_limit("rollout episodes of the chosen theta'", limits.EPISODES))
    p.add_argument("--gait-ranges", choices=tuple(THETA_RANGES), default=DEFAULT_THETA_RANGES,
                   help="the ranges theta' is searched in: paper (section III-B: omega <= 15 rad/s, dx <= 0.05 m) "
                        "or wide (omega <= 25 rad/s, dx <= 0.12 m); recorded in the output file")
    p.add_argument("--from", dest="start", help="parameter file whose theta' is the first candidate")
    p.add_argument("--out", required=True, help="output parameter file (JSON)")
    p.add_argument("--run-dir", help="keep the search's run folder here (checkpoints, CSV logs, finalists.json; "
                                     "default: a temporary one, removed at the end)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_gait_search)


def cmd_gaits(args) -> int:
    out = writable_path(args.out, (".png",))


    drawn = plot_gaits(out, robot_params(robot_or_default(args)))
    emit({"out": str(out), "gaits": drawn}, args.json, title="gait foot paths")
    return 0


def cmd_rollout(args) -> int:
    video = str(writable_path(args.video, (".mp4",))) if args.video else None

    theta = None
    gait = args.gait
    env_kwargs = {"profile": args.profile, "robot": robot_or_default(args)}
    if args.params:
        file_gait, theta, env_kwargs["gait_ranges"] = read_params(args.params)
        env_kwargs["robot"] = params_robot(args.params)
        check_robot(args.robot, env_kwargs["robot"], f"params file {args.params!r}")
        file_gait = file_gait or "none"
        if gait is not None and gait != file_gait:
            raise CliError(f"--gait {gait} disagrees with the params file's gait {file_gait}")
        gait = file_gait
    config = RolloutConfig(gait=gait or "sine", theta=None if theta is None else tuple(theta),
                           random_theta=args.random, episodes=args.episodes, seed=args.seed,
                           settle_sweep=args.settle_sweep, video=video, env_kwargs=env_kwargs,
                           action_noise=args.action_noise, action_noise_kind=args.action_noise_kind)
    result = run_rollout(config)
    result.pop("config")
    emit(result, args.json, title=f"rollout of the base controller ({result['gait']})")
    return 0


def cmd_gait_search(args) -> int:
    out = writable_path(args.out, (".json",))

    theta0 = None
    robot = robot_or_default(args)
    if args.start:  # any gait's theta' that lies in this gait's ranges may start the search

        try:
            check_robot(robot, params_robot(args.start), f"--from {args.start}")
            theta0 = tuple(as_theta(read_params_file(args.start)[1], args.gait, args.gait_ranges))
        except ValueError as error:
            raise CliError(f"--from {args.start}: {error}") from None
    config = GaitSearchConfig(gait=args.gait, budget=args.budget, seed=args.seed, optimiser=args.optimiser,
                              fitness=args.fitness, fall_penalty=args.fall_penalty,
                              episodes_per_candidate=args.episodes_per_candidate, theta0=theta0,
                              finalists=args.finalists, verify_episodes=args.verify_episodes, sigma=args.sigma,
                              env_kwargs={"gait_ranges": args.gait_ranges, "robot": robot})
    result = run_gait_search(config, run_dir=args.run_dir, show_progress=True)  # on stderr: --json's stdout stays clean
    command = (f"arrl gait-search --gait {config.gait} --budget {config.budget} --seed {config.seed} "
               f"--optimiser {config.optimiser} --fitness {config.fitness} --fall-penalty {config.fall_penalty:g} "
               f"--episodes-per-candidate {config.episodes_per_candidate} --finalists {config.finalists} --verify-episodes {config.verify_episodes} "
               f"--sigma {config.sigma:g} --gait-ranges {args.gait_ranges}"
               + (f" --robot {robot}" if args.robot else "")
               + (f" --from {args.start}" if args.start else "") + f" --out {args.out}")
    write_params_file(out, result["gait"], result["theta"], gait_ranges=args.gait_ranges, robot=robot, search={
        "command": command, "optimiser": config.optimiser, "budget": config.budget, "seed": config.seed,
        "fitness": config.fitness, "fall_penalty": config.fall_penalty, "fitness_of_chosen": result["fitness"],
        "best_fitness": result["best_fitness"], "finalist_rank": result["finalist_rank"],
        "candidates_without_fall": result["candidates_without_fall"], "run_dir": result["run_dir"]},
        settle_sweep=result["settle_sweep"], rollout=result["rollout"])
    result.pop("history")
    result.pop("config")
    emit({"out": str(out), **result}, args.json, title=f"gait search ({args.gait})")
    return 0
