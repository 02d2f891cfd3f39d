"""``arrl train`` and ``arrl evaluate``: ARRL, pure RL and pure black-box runs and their figures."""

from __future__ import annotations

from pathlib import Path

from arrl.cli.common import CliError, emit, positive_int


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train", help="train ARRL / pure RL / pure black-box (no arguments: the quick preset)",
        description="Without arguments: the quick preset (ARRL, TD3 + CMA, Rose, about 25 min on 2 cores).",
    )
    p.add_argument("--preset", choices=("quick", "paper"), default="quick", help="base settings (default quick)")
    p.add_argument("--agent", help="td3 | sac | none | module:Class (any SB3-API off-policy agent)")
    p.add_argument("--optimiser", help="cmaes | tbpsa | bo | none")
    p.add_argument("--gait", help="line | sine | rose | triangle")
    p.add_argument("--steps", type=positive_int, help="env steps of the main phase (t_max)")
    p.add_argument("--seed", type=int, help="seed of everything (default 0)")
    p.add_argument("--out", help="run folder (default runs/<preset>-<agent>-<optimiser>-<gait>-s<seed>)")
    p.add_argument("--resume", action="store_true", help="continue the run folder's last checkpoint")
    p.add_argument("--config", help="JSON file of TrainConfig fields (nested 'rl' for RL settings)")
    p.add_argument("--no-progress", action="store_true", help="no live progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser("evaluate", help="evaluate a run's best policy on fresh episodes")
    p.add_argument("--run", required=True, help="run folder")
    p.add_argument("--episodes", type=positive_int, default=5)
    p.add_argument("--seed", type=int, default=12345, help="seed of the first fresh episode")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)


def cmd_train(args) -> int:
    from arrl.learning.config import resolve_config

    if args.config and not Path(args.config).is_file():
        raise CliError(f"config file {args.config!r} not found")
    if args.resume:
        if not args.out:
            raise CliError("--resume needs --out RUN_DIR")
        from arrl.experiments.policy import load_run_config

        config = load_run_config(args.out)  # the run's own config is authoritative
    else:
        config = resolve_config(args.preset, args.config, agent=args.agent, optimiser=args.optimiser,
                                gait=args.gait, steps=args.steps, seed=args.seed)
    out = args.out or f"runs/{args.preset}-{config.agent}-{config.optimiser}-{config.gait}-s{config.seed}"
    if not args.resume and Path(out, "config.json").exists():
        raise CliError(f"{out} already holds a run; use --resume or another --out")
    from arrl.experiments.training import train_and_report

    summary = train_and_report(config, out, resume=args.resume, show_progress=not args.no_progress)
    summary["run"] = out
    emit(summary, args.json, title=f"train {config.family}")
    return 0


def cmd_evaluate(args) -> int:
    import numpy as np

    from arrl.experiments.policy import initial_theta, load_best
    from arrl.learning.evaluate import run_episodes

    config, env, policy = load_best(args.run)
    best = run_episodes(env, policy, args.episodes, seed=args.seed)
    start, main_phase_start = initial_theta(args.run), initial_theta(args.run, main_phase=True)
    env.set_theta(start)
    initial = run_episodes(env, None, args.episodes, seed=args.seed)
    main_start = initial
    if not np.array_equal(main_phase_start, start):  # a black-box warm start moved it
        env.set_theta(main_phase_start)
        main_start = run_episodes(env, None, args.episodes, seed=args.seed)
    emit({
        "run": args.run,
        "family": config.family,
        "episodes": args.episodes,
        "best_returns": best["returns"],
        "best_mean_return": best["mean_return"],
        "best_distances": best["distances"],
        "best_mean_distance": best["mean_distance"],
        "best_fell": best["fell"],
        "initial_theta_mean_return": initial["mean_return"],
        "initial_theta_mean_distance": initial["mean_distance"],
        "beats_initial_theta": bool(best["mean_return"] > initial["mean_return"]),
        # after a black-box warm start: what the agent started from (its theta', zero residual)
        "main_phase_theta_mean_return": main_start["mean_return"],
        "main_phase_theta_mean_distance": main_start["mean_distance"],
        "walks_1m_without_falling": bool(np.all(np.array(best["distances"]) >= 1.0) and not any(best["fell"])),
    }, args.json, title=f"evaluate {args.run}")
    return 0
