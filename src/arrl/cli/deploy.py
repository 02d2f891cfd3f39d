"""``arrl export`` and ``arrl deploy``: a run's policy as an ONNX export, run by the torch-free runtime."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from arrl import limits
from arrl.cli.common import (CliError, add_bounded, add_progressive_options, emit, progressive_config,
                             writable_folder, writable_path)
from arrl.robots import check_robot, robot_params
from arrl.deploy import DeployController, SafetyConfig, load_export
from arrl.deploy.lcm_bridge import LcmBridgeConfig, LcmRobot
from arrl.deploy.loop import run_episode, run_realtime
from arrl.deploy.robot_side import RobotSideParams
from arrl.deploy.sim import SimulatedRobot
from arrl.experiments.deployment import deployment_table, table_markdown
from arrl.experiments.export import export_run
from arrl.experiments.policy import load_run_config
from arrl.experiments.rollout import params_robot

EXPORT_ROOM_BYTES = 10_000_000  # an export is a (128, 128) MLP and two JSON files: well under 1 MB


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export", help="a run's best policy as ONNX + deploy.json + manifest (for arrl deploy)",
        description="Writes policy.onnx (the deterministic actor), deploy.json (theta', gait, scales, limits, "
                    "residual form, observation layout, training profile) and manifest.json (hashes, versions, "
                    "command). The ONNX actor is checked against SB3's predict before the command returns.")
    p.add_argument("--run", required=True, help="run folder (arrl train --out)")
    p.add_argument("--out", required=True, help="export folder to create (must be new or empty)")
    p.add_argument("--json", action="store_true", help="print the manifest as JSON")
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser(
        "deploy", help="run an export on the simulator or on a robot over LCM (50 Hz, with safety stops)",
        description="The exported policy with its base controller at 50 Hz: --target sim plays one episode on the "
                    "MuJoCo simulator under --profile; --target lcm drives a robot (or Cheetah-Software's simulator) "
                    "running the robot-side ArrlBridge_Controller: commands out on arrl_leg_command, the robot's "
                    "leg_control_data and state_estimator in, in MIT Cheetah-Software's messages. Ctrl-C: damping at "
                    "once. See docs/deployment.md for the safety stops and the robot side.")
    p.add_argument("export", metavar="EXPORT_DIR", help="folder written by arrl export")
    p.add_argument("--target", choices=("sim", "lcm"), default="sim", help="where it runs: the simulator or a robot over LCM")
    p.add_argument("--lcm-url", help="LCM provider URL (default LCM's multicast udpm://239.255.76.67:7667?ttl=255)")
    p.add_argument("--command-channel", help="lcm: channel the commands go out on (default arrl_leg_command, what the "
                                             "robot-side ArrlBridge_Controller listens to)")
    p.add_argument("--data-channel", help="lcm: channel of the robot's joint encoders (default leg_control_data)")
    p.add_argument("--state-channel", help="lcm: channel of the robot's state estimate (default state_estimator)")
    p.add_argument("--profile", help="sim: reality-gap profile (default: the one the policy was trained on)")
    p.add_argument("--progressive", action="store_true", help="progressive deployment: ramp A, then the residual "
                                                              "(paper eqs. 8-9)")
    add_progressive_options(p)
    add_bounded(p, "--seconds", limits.DEPLOY_SECONDS,
                "time limit, then the graceful stop (default: sim, the episode's 20 s; lcm, 60 s)")
    add_bounded(p, "--seed", limits.SEED, "sim: seed of the episode", default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_deploy)

    p = subparsers.add_parser(
        "robot-params", help="an export's limits and stance for the robot-side ArrlBridge_Controller (Cheetah-Software "
                             "user-parameter YAML)",
        description="Writes the user-parameter file of ArrlBridge_Controller, the Cheetah-Software user controller "
                    "that carries out arrl deploy --target lcm's commands on the robot: the export's joint and torque "
                    "limits, gain bounds, the command timeout, the pitch limit and the stance it hands over in. "
                    "See docs/deployment.md.")
    p.add_argument("export", metavar="EXPORT_DIR", help="folder written by arrl export")
    p.add_argument("--out", required=True, help="YAML file to write")
    p.add_argument("--stance", choices=("export", "quadruped"), default="export",
                   help="hand-over stance: the export's bipedal one, or the quadruped one (a simulator without "
                        "the supporting sticks)")
    add_bounded(p, "--stand-seconds", limits.STAND_SECONDS,
                "s the robot side takes to bring the joints to the stance (0: it must be put there)", default=3.0)
    p.set_defaults(func=cmd_robot_params)

    p = subparsers.add_parser(
        "deployment-table", help="progressive against direct deployment on the evaluation profiles (docs/deployment.md)",
        description="For each run folder or theta' file (robots/mini_cheetah/theta/*.json: pure black-box, zero residual) and "
                    "each profile: return, distance and falls deployed directly and progressively (paper eqs. 8-9), "
                    "on the same seeds.")
    p.add_argument("sources", nargs="+", metavar="RUN_OR_THETA", help="run folders and theta' JSON files")
    p.add_argument("--profile", action="append", dest="profiles",
                   help="profile (repeatable; default: the fixed evaluation profiles)")
    add_bounded(p, "--episodes", limits.EPISODES, "episodes per source, profile and deployment", default=5)
    add_bounded(p, "--seed", limits.SEED, "seed of the first episode", default=limits.FRESH_EPISODE_SEED)
    add_progressive_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_deployment_table)


def cmd_export(args) -> int:
    if not Path(args.run, "config.json").is_file():
        raise CliError(f"--run {args.run!r} is not a run folder (no config.json)")

    check_robot(args.robot, load_run_config(args.run).robot, f"run {args.run!r}")
    writable_folder(args.out, "--out", room_bytes=EXPORT_ROOM_BYTES)

    manifest = export_run(args.run, args.out, command=" ".join(["arrl", *sys.argv[1:]]) if sys.argv[1:] else None)
    summary = {"out": args.out, **{f"sha256 {k}": v["sha256"] for k, v in manifest["files"].items()},
               "max |onnx - sb3|": manifest["check"]["max_abs_diff"]}
    emit(manifest if args.json else summary, args.json, title="export")
    return 0


def cmd_deploy(args) -> int:
    if args.target == "lcm" and args.profile:
        raise CliError("--profile is for --target sim (a real robot has no profile)")
    lcm_options = {"--lcm-url": args.lcm_url, "--command-channel": args.command_channel,
                   "--data-channel": args.data_channel, "--state-channel": args.state_channel}
    if args.target == "sim" and any(value is not None for value in lcm_options.values()):
        raise CliError(f"{next(k for k, v in lcm_options.items() if v is not None)} is for --target lcm")
    export = load_export(args.export)  # refuses a malformed export before any robot is touched
    spec = export.spec
    check_robot(args.robot, spec.robot, f"export {args.export!r}")
    seconds = args.seconds if args.seconds is not None else (None if args.target == "sim" else 60.0)
    safety = SafetyConfig(time_limit_s=seconds)
    controller = DeployController(spec, export.policy, progressive_config(args), safety)
    if args.target == "sim":

        max_steps = None
        if seconds is not None:  # the time limit, then the whole graceful stop
            max_steps = int(round(seconds / spec.policy_dt)) + controller.schedule.stop_steps + 1
        robot = SimulatedRobot(spec, args.profile, max_steps=max_steps)
        result = run_episode(controller, robot, seed=args.seed)
        robot.close()
        out = {"robot": "sim", "profile": robot.profile, "deployment": "progressive" if args.progressive else "direct",
               "return": result["return"], "distance_m": result["distance"], "steps": result["steps"],
               "fell": result["fell"], "ended": result["ended"], "stop_reason": result["stop_reason"],
               "fault": result["fault"], "clipped_values": result["clipped"]}
        emit(out, args.json, title=f"deploy {args.export}")
        return 0

    chosen = {"url": args.lcm_url, "command_channel": args.command_channel, "data_channel": args.data_channel,
              "state_channel": args.state_channel}
    config = LcmBridgeConfig(control_period=spec.policy_dt, **{k: v for k, v in chosen.items() if v is not None})
    try:
        robot = LcmRobot(controller.limits, config, params=robot_params(spec.robot))
    except ValueError as error:
        raise CliError(str(error)) from None
    result = run_realtime(controller, robot)
    periods = result.periods
    out = {"robot": "lcm", "url": robot.config.url, "deployment": "progressive" if args.progressive else "direct",
           "steps": result.steps, "ended": result.ended, "reason": result.reason, "late_ticks": result.late_ticks,
           "mean_rate_hz": (1.0 / (sum(periods) / len(periods))) if periods else None, "sent": robot.sent}
    emit(out, args.json, title=f"deploy {args.export}")
    return 0 if result.ended != "fault" else 1


def cmd_robot_params(args) -> int:

    out = writable_path(args.out, (".yaml", ".yml"))
    export = load_export(args.export)
    check_robot(args.robot, export.spec.robot, f"export {args.export!r}")
    params = RobotSideParams.from_export(export.spec, args.stance, stand_seconds=args.stand_seconds)
    out.write_text(params.to_yaml(str(args.export)), encoding="utf-8")
    print(f"arrl robot-params: {out} (hand-over in the {args.stance} stance)")
    return 0


def cmd_deployment_table(args) -> int:
    for source in args.sources:
        if not Path(source).exists():
            raise CliError(f"{source!r} does not exist (give run folders or theta' JSON files)")
    if args.robot is not None:

        for source in args.sources:
            made_on = load_run_config(source).robot if Path(source).is_dir() else params_robot(source)
            check_robot(args.robot, made_on, repr(source))

    start = time.perf_counter()

    def progress(row, done, total):  # one plain line per row on stderr: a 24-row table takes minutes
        print(f"arrl deployment-table {done}/{total}: {row['source']} on {row['profile']}: falls direct "
              f"{row['direct_falls']}/{row['episodes']}, progressive {row['progressive_falls']}/{row['episodes']} "
              f"({(time.perf_counter() - start) / 60:.1f} min)", file=sys.stderr, flush=True)

    rows = deployment_table(args.sources, args.profiles, args.episodes, args.seed, progressive_config(args),
                            on_row=progress)
    if args.json:
        emit({"rows": rows}, True)
    else:
        print(table_markdown(rows))
    return 0
