"""The deployment runtime on the simulator: the trained episode reproduced, progressive deployment
(paper eqs. 8-9), the graceful stop and the safety stops."""

import json
from dataclasses import replace

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.deploy import DeployController, DeploymentSchedule, ProgressiveConfig, SafetyConfig, load_export
from arrl.deploy.loop import run_episode
from arrl.model.interface import RobotReading
from arrl.deploy.sim import SimulatedRobot
from arrl.modes.progressive import ORIGINAL_START_DELAY_S

from runs import ROSE, tiny_ars_run

NO_TIME_LIMIT = SafetyConfig(time_limit_s=None)
# the original robot's 200 ticks (short tests) and eqs. 8-9's hold: what training's progressive starts run
ORIGINAL = ProgressiveConfig(start_delay_s=ORIGINAL_START_DELAY_S, back_off_rate=0.0)


def _env_episode(run, profile, seed, steps=1000):
    """The training env's episode of the run's best policy: actions, observations, result."""
    from arrl.envs.episodes import run_episode as env_episode
    from arrl.experiments.policy import load_best
    from arrl.envs.run import make_env

    config, _, policy = load_best(run)
    env = make_env(replace(config, env_kwargs={**config.env_kwargs, "max_steps": steps}), profile)
    env.set_theta(json.loads((run / "best" / "theta.json").read_text())["theta"])
    actions = []
    result = env_episode(env, lambda obs: actions.append(np.asarray(policy(obs), float)) or actions[-1], seed=seed)
    return policy, np.array(actions), result


def _runtime_episode(spec, policy, profile, seed, steps=1000, progressive=None, safety=NO_TIME_LIMIT):
    robot = SimulatedRobot(spec, profile, max_steps=steps)
    controller = DeployController(spec, policy, progressive, safety)
    infos = []
    result = run_episode(controller, robot, seed, on_step=lambda r, command, info: infos.append((command, info)))
    return result, infos, controller


def test_runtime_gives_the_sb3_policys_actions_and_episode(exported):
    """Over a 1000-step walk: the ONNX actor in the loop answers every observation as SB3 does
    (< 1e-5), and the runtime's stack driven by SB3's actor replays the training env's episode
    (actions and return identical; 1e-6 asked)."""
    run, folder = exported
    export = load_export(folder)
    sb3, env_actions, env_result = _env_episode(run, "nominal", seed=3)
    result, infos, _ = _runtime_episode(export.spec, export.policy, "nominal", seed=3)
    assert env_result["steps"] == result["steps"] == 1000 and not result["fell"]
    observations = np.array([info.observation for _, info in infos])
    actions = np.array([info.action for _, info in infos])
    assert np.abs(actions - np.array([sb3(o) for o in observations])).max() < 1e-5
    assert result["clipped"] == 0  # the limits never had to move a target of this walk
    replay, replay_infos, _ = _runtime_episode(export.spec, sb3, "nominal", seed=3)
    assert np.abs(np.array([i.action for _, i in replay_infos]) - env_actions).max() < 1e-5
    assert abs(replay["return"] - env_result["return"]) < 1e-6 and replay["steps"] == 1000
    # with ONNX in the loop the 1-ulp kernel differences (~1e-8 here) grow through the contacts,
    # yet the episode stays the trained one: same length, no fall, return within 0.1 per mille
    assert abs(result["return"] - env_result["return"]) < 1e-4 * abs(env_result["return"])


def test_a_progressive_start_in_training_is_the_runtimes_progressive_deployment(exported):
    """``progressive_starts`` trains the residual on exactly the walk that progressive deployment
    gives it: same weights, targets and rewards, step for step (nominal robot, the same seed)."""
    from arrl.envs.bipedal import BipedalWalkEnv

    spec = load_export(exported[1]).spec
    policy = lambda obs: (0.3 * np.sin(obs[6:14])).astype(np.float32)  # a state-dependent residual  # noqa: E731
    runtime, infos, _ = _runtime_episode(spec, policy, "nominal", seed=4, steps=120, progressive=ORIGINAL)
    env = BipedalWalkEnv(replace(SimulatedRobot(spec, "nominal", max_steps=120).env.config, progressive_starts=1.0))
    env.set_theta(spec.theta)
    obs, info = env.reset(seed=4)
    assert info["progressive"]
    rewards, weights = [], []
    for _ in range(120):
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        rewards.append(reward)
        weights.append(env.walker.weights.as_tuple())
        if terminated or truncated:
            break
    assert len(weights) == len(infos), (len(weights), len(infos), runtime)
    assert weights == [i.weights for _, i in infos] and weights[0] == (0.0, 0.0, 1.0) and weights[-1][1] > 0
    assert sum(rewards) == pytest.approx(runtime["return"], abs=1e-9) and len(rewards) == runtime["steps"]


def test_schedule_ramps_a_then_the_residual_at_the_robots_rates():
    assert ProgressiveConfig().start_delay_s == 2.0  # the default: the gate's window fills first
    assert ProgressiveConfig().back_off_rate == 0.002  # the default backs A off while the gate fails
    config = ORIGINAL
    schedule = DeploymentSchedule(config, step_s=0.02)
    weights = [schedule.update(0.0, 0.0).as_tuple() for _ in range(80)]
    amplitude = np.array([w[0] for w in weights])
    residual = np.array([w[1] for w in weights])
    assert np.all(amplitude[:20] == 0) and amplitude[20] == pytest.approx(0.01)  # 200 ticks of PD alone, then +0.001/tick
    steps = np.diff(amplitude)
    assert steps[amplitude[:-1] < 0.2 - 1e-9][20:].max() == pytest.approx(0.01)
    assert steps[(amplitude[:-1] >= 0.2) & (amplitude[:-1] < 0.4 - 1e-9)] == pytest.approx(0.04)
    assert steps[(amplitude[:-1] >= 0.4) & (amplitude[:-1] < 1 - 0.08)] == pytest.approx(0.08)
    assert np.all(residual[amplitude < 0.8] == 0)  # the residual waits for 80 % of A_set
    assert residual[-1] == 1.0 and amplitude[-1] == 1.0
    assert np.diff(residual).max() == pytest.approx(0.1)  # +0.01 per tick
    full = int(np.argmax((amplitude == 1.0) & (residual == 1.0)))  # the first step at full weight
    assert residual[full - 1] < 1.0 and schedule.full_weight_step == full
    assert DeploymentSchedule(None, step_s=0.02).full_weight_step == 0  # direct: full weight from the start


def test_schedule_holds_both_ramps_while_the_gate_fails():
    schedule = DeploymentSchedule(ORIGINAL, step_s=0.02)
    for _ in range(40):
        schedule.update(0.0, 0.0)
    held = schedule.weights.as_tuple()
    for _ in range(10):  # a burst of |e_pitch| = 10: the 2 s mean (41..50 samples) passes 0.15 at once
        assert schedule.update(10.0, 0.0).as_tuple() == held
    assert not schedule.gate_open and schedule.gate_closed_steps == 10
    for _ in range(150):  # the large errors leave the 100-step window: the ramps go on
        schedule.update(0.0, 0.0)
    assert schedule.gate_open and schedule.weights.residual == 1.0
    rate = DeploymentSchedule(ORIGINAL, step_s=0.02)
    for _ in range(60):
        rate.update(0.0, 1.0)  # |d e_pitch/dt| 1 rad/s > 0.35: nothing ramps
    assert rate.weights.as_tuple() == (0.0, 0.0, 1.0)


def test_back_off_lowers_a_while_the_gate_fails_and_ramps_it_back():
    """``back_off_rate``: a gate that fails at full weight lowers A by the rate per tick (never below 0),
    leaves the residual's weight alone, and A ramps back at the robot's rates once the gate holds."""
    schedule = DeploymentSchedule(replace(ORIGINAL, back_off_rate=0.002), step_s=0.02)
    for _ in range(80):
        schedule.update(0.0, 0.0)
    assert schedule.weights.as_tuple() == (1.0, 1.0, 1.0) and schedule.full_weight_step is not None
    lowered = [schedule.update(10.0, 0.0).amplitude for _ in range(15)]
    # one |e_pitch| of 10 among 81 samples leaves the mean below 0.15; from the second on, 0.002 per tick, 10 ticks a step
    assert lowered[0] == 1.0 and np.diff(lowered) == pytest.approx(-0.02)
    for _ in range(60):
        schedule.update(10.0, 0.0)
    assert schedule.weights.amplitude == 0.0 and schedule.weights.residual == 1.0
    for _ in range(200):  # the errors leave the window: A ramps back in
        schedule.update(0.0, 0.0)
    assert schedule.gate_open and schedule.weights.as_tuple() == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="back_off_rate"):
        ProgressiveConfig(back_off_rate=-0.001)


def test_graceful_stop_fades_everything_to_the_stance(exported):
    spec = load_export(exported[1]).spec
    controller = DeployController(spec, lambda obs: np.full(8, 0.05, np.float32), None, NO_TIME_LIMIT)
    robot = SimulatedRobot(spec, "nominal", max_steps=400)
    robot.reset(0)
    controller.start(robot.read())
    for _ in range(100):
        command, _ = controller.step(robot.read())
        robot.send(command)
    assert controller.fault is None
    controller.request_stop()
    infos = []
    while not controller.finished:
        command, info = controller.step(robot.read())
        robot.send(command)
        infos.append(info)
    weights = np.array([i.weights for i in infos])
    assert len(infos) == controller.schedule.stop_steps == 100  # 2 s at 50 Hz
    assert np.all(np.diff(weights, axis=0) <= 1e-12) and np.all(weights[-1] == 0)
    assert weights[49].tolist() == [0.0, 0.0, 1.0]  # gait and residual gone after 1 s, the PD balance still on
    assert infos[-1].mode == "stopped" and not robot.fell
    assert np.abs(command.q_des - controller.walker.stance_targets()).max() < 1e-9  # PD, gait, residual: all gone


def _reading(q, pitch=1.27, age=0.0, time=1.0, omega=(0.0, 0.0, 0.0)):
    return RobotReading(time, np.array([0.0, pitch, 0.0]), np.asarray(omega, float), np.asarray(q, float), np.zeros(12), age)


@pytest.mark.parametrize("fault, reading_change", [
    ("non-finite", {"pitch": np.nan}),
    ("attitude", {"pitch": 7.0}),
    ("no fresh state", {"age": 0.15}),
    ("e_pitch", {"pitch": 1.27 + 0.7}),
    ("rate", {"omega": (0.0, 1e6, 0.0)}),
])
def test_safety_faults_send_damping_for_good(exported, fault, reading_change):
    spec = load_export(exported[1]).spec
    controller = DeployController(spec, lambda obs: np.zeros(8, np.float32))
    stance = controller.walker.stance_targets()
    controller.start(_reading(stance))
    command, info = controller.step(_reading(stance, time=1.02))
    assert not command.damping and command.kp[0] == spec.kp
    command, info = controller.step(_reading(stance, **{"time": 1.04, **reading_change}))
    assert command.damping and info.mode == "fault" and fault in info.reason
    assert np.all(command.kp == 0) and np.all(command.tau_ff == 0) and np.all(command.kd > 0)
    command, _ = controller.step(_reading(stance, time=1.06))  # a good reading does not undo it
    assert command.damping and controller.finished


def test_pitch_error_and_time_limit_start_the_graceful_stop(exported):
    spec = load_export(exported[1]).spec
    for change, reason in (({"pitch": 1.27 + 0.55}, "e_pitch"), ({"time": 1.0 + 3.0}, "time limit")):
        controller = DeployController(spec, lambda obs: np.zeros(8, np.float32), None, SafetyConfig(time_limit_s=3.0))
        stance = controller.walker.stance_targets()
        controller.start(_reading(stance))
        command, info = controller.step(_reading(stance, **{"time": 1.02, **change}))
        assert not command.damping and info.mode == "stopping" and reason in info.reason


def test_torque_limits_clip_targets_far_from_the_joints(exported):
    spec = load_export(exported[1]).spec
    controller = DeployController(spec, lambda obs: np.zeros(8, np.float32))
    stance = controller.walker.stance_targets()
    controller.start(_reading(stance))
    q = stance.copy()
    q[7] += 1.0  # RR_hip 1 rad from its target: kp 80 would ask 80 N m of an 18 N m motor
    command, info = controller.step(_reading(q, time=1.02))
    torque = spec.kp * (command.q_des - q)
    assert info.clipped > 0 and np.all(np.abs(torque) <= np.asarray(spec.torque_limits) + 1e-9)
    limits = np.asarray(spec.joint_limits)
    assert np.all(command.q_des >= limits[:, 0]) and np.all(command.q_des <= limits[:, 1])


def test_progressive_deployment_walks_and_ramps_fully(exported):
    export = load_export(exported[1])
    result, infos, controller = _runtime_episode(export.spec, export.policy, "nominal", seed=1, steps=300,
                                                 progressive=ProgressiveConfig())
    weights = np.array([i.weights for _, i in infos])
    assert not result["fell"] and result["steps"] == 300 and result["distance"] > 0.05
    assert weights[0].tolist() == [0.0, 0.0, 1.0] and weights[-1].tolist() == [1.0, 1.0, 1.0]
    assert np.all(np.diff(weights[:, 0]) >= 0) and np.all(np.diff(weights[:, 1]) >= 0)


def test_deploy_cli_on_the_simulator_with_a_time_limit(exported, capsys):
    assert main(["deploy", str(exported[1]), "--target", "sim", "--profile", "sensor_lag", "--progressive",
                 "--seconds", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ended"] == "stopped" and out["stop_reason"] == "time limit 2 s" and out["steps"] == 200  # 2 s, then the 2 s stop
    assert main(["deploy", str(exported[1]), "--target", "lcm", "--profile", "nominal"]) == 2


def test_evaluate_progressive_on_a_profile(exported):
    from arrl.experiments.evaluate import evaluate_run

    report = evaluate_run(exported[0], "low_friction", 1, 7, progressive=True)
    assert report["deployment"] == "progressive" and "policy_exploring" not in report
    assert report["policy"]["mean_steps"] == 60 and "stops" in report["policy"]  # the run's 60-step episodes
    # 60 steps end inside the default 2 s of PD balance: no full weight; with the original's 20 steps they may
    policy = report["policy"]
    assert policy["full_weight_steps"] == [None] and policy["falls_after_ramps"] == 0
    short = evaluate_run(exported[0], "low_friction", 1, 7, progressive=ORIGINAL)["policy"]
    assert len(short["full_weight_steps"]) == 1 and 0 <= short["falls_after_ramps"] <= short["falls"]


def test_ramping_the_step_length_with_a_starts_from_the_stance(exported):
    """ProgressiveConfig(ramp_step_length=True): at A = 0 the hind legs hold the stance instead of
    dragging the feet through dx (eq. 8 ramps A alone, the default)."""
    spec = load_export(exported[1]).spec
    stance = None
    for ramp_dx in (False, True):
        controller = DeployController(spec, lambda obs: np.zeros(8, np.float32),
                                      ProgressiveConfig(ramp_step_length=ramp_dx), NO_TIME_LIMIT)
        stance = controller.walker.stance_targets()
        controller.start(_reading(stance))
        command, info = controller.step(_reading(stance, time=1.02))
        hind = command.q_des[:, [7, 8, 10, 11]]
        assert info.weights[0] == 0.0
        moving = np.abs(hind - stance[[7, 8, 10, 11]]).max()
        assert (moving < 1e-12) == ramp_dx


def test_falls_after_the_ramps_are_told_apart(exported):
    """A fall once A and the residual are at full weight is the policy's own (the table's
    'after the ramps'): a constant hind residual of 1 topples the robot some steps after the
    ramps end; pi_theta' alone, over the same steps, does not fall."""
    from arrl.experiments.deployment import deployed_episodes, table_markdown

    spec = load_export(exported[1]).spec
    push = np.r_[np.zeros(4), np.ones(4)].astype(np.float32)
    pushed = deployed_episodes(spec, lambda obs: push, "nominal", 2, 0, max_steps=300)
    alone = deployed_episodes(spec, None, "nominal", 2, 0, max_steps=300)
    assert pushed["falls"] == pushed["falls_after_ramps"] == 2 and alone["falls"] == 0
    full = pushed["full_weight_steps"]
    assert all(f is not None and f < n for f, n in zip(full, pushed["steps"])), (full, pushed["steps"])
    row = {"source": "s", "profile": "nominal", "episodes": 2, "direct_mean_return": 0.0, "direct_mean_distance": 0.0,
           "direct_falls": 0, **{f"progressive_{k}": pushed[k] for k in
                                 ("mean_return", "mean_distance", "falls", "falls_after_ramps", "stops")},
           "fell_only_direct": 0, "fell_only_progressive": 2, "p_progressive_worse": 0.25}
    assert "| 2/2 (2) | 0/2 | 0 / 2 (0.25) |" in table_markdown([row])


def test_paired_falls_count_the_discordant_episodes_and_test_them_one_sided():
    """Same seeds, same robots: the falls are pairs. 2 progressive-only falls against none have
    p = 1/4 under 'equally safe'; one each way, 3/4; none discordant, 1."""
    from arrl.experiments.deployment import paired_falls

    never, twice = [False] * 10, [True, True] + [False] * 8
    assert paired_falls(never, twice) == {"only_direct": 0, "only_progressive": 2, "p_progressive_worse": 0.25}
    assert paired_falls([True, False], [False, True])["p_progressive_worse"] == pytest.approx(0.75)
    assert paired_falls(twice, twice) == {"only_direct": 0, "only_progressive": 0, "p_progressive_worse": 1.0}
    worse = paired_falls([False] * 20, [True] * 6 + [False] * 14)["p_progressive_worse"]
    assert worse == pytest.approx(0.5 ** 6) and paired_falls(twice, never)["p_progressive_worse"] == 1.0
    with pytest.raises(ValueError, match="as many"):
        paired_falls([True], [True, False])


def test_start_delay_option_sets_the_pd_balance_before_the_ramps(exported, capsys):
    """--start-delay S: A stays 0 for S seconds (the default: the original's 200 ticks, 0.4 s);
    refused without --progressive and outside its range."""
    schedule = DeploymentSchedule(ProgressiveConfig(start_delay_s=1.0), step_s=0.02)
    amplitude = [schedule.update(0.0, 0.0).amplitude for _ in range(60)]
    assert max(amplitude[:50]) == 0.0 and amplitude[50] > 0.0
    run, export = exported
    assert main(["evaluate", "--run", str(run), "--profile", "nominal", "--episodes", "1", "--progressive",
                 "--start-delay", "0.2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["start_delay_s"] == 0.2 and report["deployment"] == "progressive"
    assert main(["evaluate", "--run", str(run), "--episodes", "1", "--start-delay", "1"]) == 2
    assert "add --progressive" in capsys.readouterr().err
    for bad in ("-1", "21", "nan"):
        assert main(["deploy", str(export), "--progressive", "--start-delay", bad]) == 2
        assert "--start-delay" in capsys.readouterr().err
    assert main(["deploy", str(export), "--target", "sim", "--progressive", "--start-delay", "0.2", "--seconds", "1",
                 "--json"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--run", str(run), "--episodes", "1", "--back-off", "0.002"]) == 2
    assert "add --progressive" in capsys.readouterr().err
    for bad in ("-0.001", "0.02", "nan"):
        assert main(["deploy", str(export), "--progressive", "--back-off", bad]) == 2
        assert "--back-off" in capsys.readouterr().err


def test_deployment_table_pairs_each_episode_direct_and_progressive(exported, capsys):
    """``arrl deployment-table`` on a run and a theta' file: one row per source and profile, whose
    paired counts add up to the two fall counts, with a progress line per row; a missing source is one
    line, exit 2."""
    from arrl.experiments.demo import DEFAULT_THETA_FILE as theta  # the shipped Sine theta'

    run, _ = exported
    assert main(["deployment-table", str(run), str(theta), "--profile", "low_friction", "--episodes", "2",
                 "--json"]) == 0
    captured = capsys.readouterr()
    rows = json.loads(captured.out)["rows"]
    assert [r["profile"] for r in rows] == ["low_friction"] * 2 and rows[1]["source"].startswith("sine theta'")
    progress = captured.err.splitlines()  # one plain line per finished row, on stderr
    assert [line.split(":")[0] for line in progress] == ["arrl deployment-table 1/2", "arrl deployment-table 2/2"]
    assert f"progressive {rows[1]['progressive_falls']}/2" in progress[1]
    for r in rows:
        assert r["direct_falls"] - r["progressive_falls"] == r["fell_only_direct"] - r["fell_only_progressive"]
        assert 0 <= r["fell_only_progressive"] <= r["progressive_falls"] <= 2 and 0 < r["p_progressive_worse"] <= 1
    assert main(["deployment-table", str(run / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_progressive_starts_in_training_take_the_deployments_start_delay():
    """``progressive_start_delay_s`` trains on the PD balance that ``--start-delay`` deploys: A stays
    0 for exactly that long; outside [0, 20] s it is refused."""
    from arrl.envs.bipedal import BipedalWalkEnv

    env = BipedalWalkEnv(gait="rose", progressive_starts=1.0, progressive_start_delay_s=1.0, max_steps=60)
    _, info = env.reset(seed=0)
    assert info["progressive"]
    amplitude = []
    for _ in range(52):
        env.step(np.zeros(8, np.float32))
        amplitude.append(env.walker.weights.amplitude)
    assert max(amplitude[:50]) == 0.0 and amplitude[50] > 0.0
    env.close()
    for bad in (-0.1, 21.0, float("nan")):
        with pytest.raises(ValueError, match="progressive_start_delay_s"):
            BipedalWalkEnv(gait="rose", progressive_starts=1.0, progressive_start_delay_s=bad)


def test_the_quick_presets_clock_and_reward_weights_reach_the_runtime(tmp_path):
    """A run with the quick preset's env options (the gait clock observed, eq. 3's distance term
    weighted 2): its export observes the clock and scores with that reward, so the runtime driven
    by the run's own policy replays the training env's episode (actions and return)."""
    from arrl.experiments.export import export_run
    from arrl.learning.presets import PRESETS

    env_kwargs = {k: PRESETS["quick"]["env_kwargs"][k] for k in ("observe_gait_state", "distance_weight")}
    assert env_kwargs == {"observe_gait_state": True, "distance_weight": 2.0}  # what this test stands for
    run = tiny_ars_run(tmp_path / "run", **env_kwargs)
    best = json.loads((run / "best" / "theta.json").read_text())
    (run / "best" / "theta.json").write_text(json.dumps({**best, "theta": ROSE}))  # a walk, not a fall: the
    # runtime's graceful stop at 0.5 rad would end a falling episode otherwise than training's env does
    export_run(run, tmp_path / "export", command="pytest")
    spec = load_export(tmp_path / "export").spec
    assert len(spec.observation_names) == 20
    policy, env_actions, env_result = _env_episode(run, "nominal", seed=4, steps=300)
    assert np.abs(env_actions).max() > 1e-3  # the residual is not zero: the clock's columns count
    replay, infos, _ = _runtime_episode(spec, policy, "nominal", seed=4, steps=300)
    assert env_result["steps"] == replay["steps"] == 300
    assert np.abs(np.array([i.action for _, i in infos]) - env_actions).max() < 1e-5
    assert abs(replay["return"] - env_result["return"]) < 1e-6
