"""Bad and adversarial input to every command: exit code 2, one line on stderr, no traceback.

Each case is a whole command line a user could type; the run-folder cases use a real (tiny) run.
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.learning.config import default_config
from arrl.learning.trainer import Trainer


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("inputs")
    run = root / "run"  # a finished pure black-box run
    Trainer(default_config("none", "cmaes", steps=120, eval_every=60, checkpoint_every=60,
                           eval_episodes=1, video_seconds=0, env_kwargs={"max_steps": 60}),
            run, show_progress=False, log=lambda _: None).run()
    broken_config = root / "broken-config"
    broken_config.mkdir()
    (broken_config / "config.json").write_text("{not json")
    foreign_config = root / "foreign-config"
    foreign_config.mkdir()
    (foreign_config / "config.json").write_text(json.dumps({"agent": "none", "learning_rate_of_doom": 3}))
    broken_best = root / "broken-best"
    (broken_best / "best").mkdir(parents=True)
    (broken_best / "config.json").write_text((run / "config.json").read_text())
    (broken_best / "best" / "theta.json").write_bytes(b"\x89PNG\r\n\x1a\n")
    garbage_csv = root / "garbage-csv"
    garbage_csv.mkdir()
    for name in ("config.json", "best"):
        os.system(f"cp -r '{run / name}' '{garbage_csv}/'")
    (garbage_csv / "episodes.csv").write_bytes(b"\xff\xfe\x00garbage\n\x00\x01")
    (root / "garbage.json").write_bytes(b"\xff\xfe\x00\x01")
    (root / "list.json").write_text("[1, 2, 3]")
    (root / "h3.json").write_text(json.dumps({"optimiser_warmup_episodes": 30}))  # an ARRL value
    (root / "scale.json").write_text(json.dumps({"residual_scale": 0.2}))
    (root / "bad-env.json").write_text(json.dumps({"env_kwargs": {"max_steps": "long"}}))
    (root / "theta-env.json").write_text(json.dumps({"env_kwargs": {"theta": [0.1]}}))
    for name, text in {"rl-fast.json": '{"rl": {"learning_rate": "fast"}}', "rl-5.json": '{"rl": 5}',
                       "eval-nan.json": '{"eval_every": NaN}', "penalty-inf.json": '{"fall_penalty": Infinity}',
                       "seed-true.json": '{"seed": true}', "env-5.json": '{"env_kwargs": 5}',
                       "net-arch.json": '{"rl": {"net_arch": [64, "wide"]}}', "scale-5.json": '{"residual_scale": 5}',
                       "often.toml": 'grid = "paper"\n[overrides]\neval_every = "often"\n',
                       "rl-fast.toml": 'grid = "paper"\n[overrides]\nrl = {learning_rate = "fast"}\n',
                       "no-grid.toml": 'seeds = 1\n'}.items():
        (root / name).write_text(text)
    (root / "a-file").write_text("I am a file")
    (root / "empty-dir").mkdir()
    return {"root": root, "run": run, "broken_config": broken_config, "foreign_config": foreign_config,
            "broken_best": broken_best, "garbage_csv": garbage_csv, "garbage": root / "garbage.json", "list": root / "list.json",
            "file": root / "a-file", "empty": root / "empty-dir", "h3": root / "h3.json", "scale": root / "scale.json",
            "bad_env": root / "bad-env.json", "theta_env": root / "theta-env.json", "missing": root / "missing.json",
            "nodir": root / "no-such-dir" / "out.png"}


CASES = [
    # unknown commands and options
    ("fly",),
    ("model", "--bogus"),
    # render
    ("render", "--pose", "moon", "--out", "{root}/x.png"),
    ("render", "--out", "{root}/x.png", "--width", "0"),
    ("render", "--out", "{root}/x.png", "--width", "100000", "--height", "100000"),
    ("render", "--out", "{root}/x.png", "--height", "-5"),
    ("render", "--out", "{nodir}"),
    ("render", "--out", "{root}/x.jpg"),
    # stand
    ("stand", "--seconds", "1e9"),
    ("stand", "--seconds", "0"),
    ("stand", "--seconds", "nan"),
    ("stand", "--seed", "-1"),
    ("stand", "--seed", "abc"),
    ("stand", "--perturbation", "5"),
    ("stand", "--mode", "moon"),
    # trot
    ("trot", "--vx", "50"),
    ("trot", "--vy", "-3"),
    ("trot", "--yaw-rate", "10"),
    ("trot", "--push", "1e6"),
    ("trot", "--push", "-1"),
    ("trot", "--seconds", "1e9"),
    ("trot", "--profile", "moon"),
    ("trot", "--seconds", "inf"),
    ("trot", "--video", "{root}/no-such-dir/x.mp4"),
    ("trot", "--video", "{root}/x.avi"),
    # transition
    ("transition", "--to", "moon"),
    ("transition", "--hold", "-1"),
    ("transition", "--hold", "1e9"),
    ("transition", "--perturbation", "-0.1"),
    ("transition", "--seed", "1.5"),
    # gaits, rollout, gait search
    ("gaits", "--out", "{root}/x.txt"),
    ("gaits",),
    ("rollout", "--gait", "moon"),
    ("rollout", "--episodes", "0"),
    ("rollout", "--episodes", "1e9"),
    ("rollout", "--action-noise", "-1"),
    ("rollout", "--params", "{missing}"),
    ("rollout", "--params", "{garbage}"),
    ("rollout", "--params", "{list}"),
    ("rollout", "--profile", "mars"),
    ("rollout", "--params", "{missing}", "--random"),
    ("gait-search", "--gait", "none", "--out", "{root}/t.json"),
    ("gait-search", "--gait", "sine", "--budget", "0", "--out", "{root}/t.json"),
    ("gait-search", "--gait", "sine", "--sigma", "0", "--out", "{root}/t.json"),
    ("gait-search", "--gait", "sine", "--out", "{root}/t.txt"),
    ("gait-search", "--gait", "sine", "--from", "{missing}", "--out", "{root}/t.json"),
    # train
    ("train", "--agent", "dqn", "--out", "{root}/t1"),
    ("train", "--optimiser", "adam", "--out", "{root}/t2"),
    ("train", "--gait", "moon"),
    ("train", "--steps", "0"),
    ("train", "--steps", "-5"),
    ("train", "--n-envs", "1000"),
    ("train", "--profile", "mars", "--out", "{root}/t3"),
    ("train", "--profile", "randomised:abc", "--out", "{root}/t3"),
    ("train", "--config", "{missing}"),
    ("train", "--config", "{garbage}", "--out", "{root}/t4"),
    ("train", "--config", "{list}", "--out", "{root}/t4"),
    ("train", "--out", "{file}"),
    ("train", "--resume"),
    ("train", "--resume", "--out", "{empty}"),
    ("train", "--resume", "--out", "{run}", "--agent", "sac"),
    ("train", "--resume", "--out", "{run}", "--steps", "60"),
    ("train", "--resume", "--out", "{broken_config}"),
    ("train", "--resume", "--out", "{foreign_config}"),
    ("train", "--out", "{run}"),  # a run is there already
    ("train", "--config", "{h3}", "--agent", "none", "--out", "{root}/t5"),  # the family contradicts the file
    ("train", "--config", "{scale}", "--optimiser", "none", "--out", "{root}/t5"),
    ("train", "--config", "{bad_env}", "--out", "{root}/t5"),
    ("train", "--config", "{theta_env}", "--out", "{root}/t5"),
    # evaluate
    ("evaluate", "--run", "{empty}"),
    ("evaluate", "--run", "{run}", "--profile", "mars"),
    ("evaluate", "--run", "{run}", "--episodes", "0"),
    ("evaluate", "--run", "{broken_config}"),
    ("evaluate", "--run", "{foreign_config}"),
    ("evaluate", "--run", "{broken_best}"),
    ("evaluate", "--run", "{garbage_csv}"),
    # configs typed at the door (file, key): before any env is built or folder made
    ("train", "--config", "{root}/rl-fast.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/rl-5.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/eval-nan.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/penalty-inf.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/seed-true.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/env-5.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/net-arch.json", "--out", "{root}/t6"),
    ("train", "--config", "{root}/scale-5.json", "--out", "{root}/t6"),
    ("train", "--agent", "nosuchmod:Foo", "--out", "{root}/t6"),
    ("train", "--agent", "os:system", "--out", "{root}/t6"),
    ("train", "--agent", "arrl.limits:Limit", "--out", "{root}/t6"),
    ("train", "--out", "/proc/arrl-run"),  # no folder can be made there, not even by root
    ("sweep", "{root}/often.toml", "--out", "{root}/s1"),
    ("sweep", "{root}/rl-fast.toml", "--out", "{root}/s1"),
    ("sweep", "{root}/no-grid.toml", "--out", "{root}/s1"),
    ("sweep", "paper", "--seeds", "1e9", "--out", "{root}/s1"),
    # one bound table: seconds, episodes, seeds and counts alike in every command
    ("evaluate", "--run", "{run}", "--episodes", "1e8"),
    ("evaluate", "--run", "{run}", "--seed", "-1"),
    ("deployment-table", "{run}", "--episodes", "1e8"),
    ("deployment-table", "{run}", "--seed", "-1"),
    ("deployment-table", "{run}", "--seed", "1e20"),
    ("sim2real", "{root}", "--profile", "nominal", "--out", "{root}/s2", "--episodes", "1e8"),
    ("sim2real", "{root}", "--profile", "nominal", "--out", "{root}/s2", "--seed", "-1"),
    ("sim2real", "{root}", "--profile", "nominal", "--out", "{root}/s2", "--workers", "0"),
    # the other commands: a missing source, a bad option
    ("quad-envelope", "--speeds", "fast"),
    ("quad-envelope", "--speeds", "0.5,9"),
    ("quad-envelope", "--gait", "hop"),
    ("transition-search", "--field", "nosuch=0:1", "--out", "{root}/ts.json"),
    ("transition-search", "--field", "squat_knee=1:0", "--out", "{root}/ts.json"),
    ("transition-search", "--field", "squat_knee=-2.1:-1.9"),
    ("transition-search", "--field", "squat_knee=-2.1:-1.9", "--out", "{root}/ts.json", "--resume"),
    ("transition-search", "--robot", "go1", "--transition", "fast", "--field", "k_start=0.4:0.5", "--out", "{root}/ts.json"),
    ("transition-trials", "--episodes", "1e8"),
    ("transition-trials", "--policy", "{missing}", "--start", "motion"),
    ("transition-trials", "--robot", "go1", "--transition", "fast"),
    ("demo", "--robot", "go1", "--transition", "fast"),
    ("play", "--seconds", "0"),
    ("export", "--run", "{missing}", "--out", "{root}/e1"),
    ("deploy", "{missing}"),
    ("robot-params", "{missing}", "--out", "{root}/p.yaml"),
    ("report", "{missing}", "--out", "{root}/r1"),
    # robots: a name that is none, a folder without a parameter set, a file, a run of another robot
    ("model", "--robot", ""),
    ("trot", "--robot", "{empty}"),
    ("transition", "--robot", "{garbage}"),
    ("stand", "--robot", "{missing}"),
    ("evaluate", "--run", "{run}", "--robot", "go1"),
    # demo
    ("demo", "--walk-seconds", "0"),
    ("demo", "--walk-seconds", "1e9"),
    ("demo", "--policy", "{empty}"),
    ("demo", "--params", "{missing}"),
    ("demo", "--params", "{garbage}"),
    ("demo", "--video", "{root}/x.avi"),
    ("demo", "--policy", "{run}", "--params", "{missing}"),
    ("demo", "--seed", "-3"),
    ("demo", "--gait-change", "9:bound"),
    ("demo", "--trot-on-gait", "hop"),
    ("demo", "--gait-change", "1:hop"),
]


@pytest.mark.parametrize("argv", CASES, ids=[" ".join(c)[:60] for c in CASES])
def test_bad_input_gives_one_line_and_exit_2(files, capsys, argv):
    argv = [a.format(**files) for a in argv]
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert len(lines) == 1 and lines[0].startswith("arrl: error:"), (argv, err)
    assert "Traceback" not in err


# what the one line must name: the key and its file, the option, the class
NAMED = {
    ("train", "--config", "{root}/rl-fast.json", "--out", "{root}/t6"): ("rl-fast.json", "rl.learning_rate"),
    ("train", "--config", "{root}/rl-5.json", "--out", "{root}/t6"): ("rl-5.json", "rl must be a table"),
    ("train", "--config", "{root}/eval-nan.json", "--out", "{root}/t6"): ("eval-nan.json", "eval_every"),
    ("train", "--config", "{root}/penalty-inf.json", "--out", "{root}/t6"): ("penalty-inf.json", "fall_penalty"),
    ("train", "--config", "{root}/seed-true.json", "--out", "{root}/t6"): ("seed-true.json", "seed"),
    ("train", "--config", "{root}/env-5.json", "--out", "{root}/t6"): ("env-5.json", "env_kwargs"),
    ("train", "--config", "{root}/net-arch.json", "--out", "{root}/t6"): ("net-arch.json", "rl.net_arch[1]"),
    ("train", "--config", "{root}/scale-5.json", "--out", "{root}/t6"): ("scale-5.json", "residual_scale"),
    ("train", "--agent", "nosuchmod:Foo", "--out", "{root}/t6"): ("nosuchmod:Foo",),
    ("train", "--agent", "os:system", "--out", "{root}/t6"): ("os:system", "not a class"),
    ("train", "--agent", "arrl.limits:Limit", "--out", "{root}/t6"): ("arrl.limits:Limit", "learn"),
    ("train", "--out", "/proc/arrl-run"): ("--out", "cannot be written"),
    ("sweep", "{root}/often.toml", "--out", "{root}/s1"): ("often.toml", "overrides.eval_every"),
    ("sweep", "{root}/rl-fast.toml", "--out", "{root}/s1"): ("rl-fast.toml", "overrides.rl.learning_rate"),
    ("sweep", "{root}/no-grid.toml", "--out", "{root}/s1"): ("no-grid.toml", "no grid"),
    ("evaluate", "--run", "{run}", "--episodes", "1e8"): ("--episodes", "[1, 10000]"),
    ("deployment-table", "{run}", "--episodes", "1e8"): ("--episodes", "[1, 10000]"),
    ("deployment-table", "{run}", "--seed", "-1"): ("--seed", "[0, 4294967295]"),
    ("sim2real", "{root}", "--profile", "nominal", "--out", "{root}/s2", "--episodes", "1e8"): ("--episodes",),
}


@pytest.mark.parametrize("argv", list(NAMED), ids=[" ".join(c)[:60] for c in NAMED])
def test_the_line_names_the_key_and_its_file(files, capsys, argv):
    code = main([a.format(**files) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and all(name in err for name in NAMED[argv]), (argv, err)
    for made in ("t6", "s1", "s2"):  # refused before any folder is made (and so before any env is built)
        assert not (files["root"] / made).exists(), made


def test_every_command_is_in_the_battery():
    """A new command without a bad-input case here fails (its malformed-file cases may live in
    test_bad_export.py and test_bad_runs.py; its missing-source case lives here)."""
    from arrl.cli.main import build_parser

    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    assert set(commands) - {case[0] for case in CASES} == set()


def test_options_name_themselves(files, capsys):
    for argv, option in ((["stand", "--seed", "-1"], "--seed"), (["transition", "--hold", "-1"], "--hold"),
                         (["trot", "--vx", "50"], "--vx"), (["render", "--out", "x.png", "--width", "0"], "--width")):
        assert main(argv) == 2
        assert option in capsys.readouterr().err


def test_limits_are_stated_in_help(capsys):
    for command, option, limit in (("trot", "--vx", "[-1, 3.7] m/s"), ("trot", "--push", "[0, 10] N s"),
                                   ("stand", "--seconds", "[0.01, 600] s"), ("render", "--width", "[16, 4096] px"),
                                   ("deploy", "--seconds", "[0.02, 600] s"), ("deploy", "--seed", "[0, 4294967295]"),
                                   ("deployment-table", "--episodes", "[1, 10000]"),
                                   ("deployment-table", "--seed", "[0, 4294967295]"),
                                   ("sim2real", "--episodes", "[1, 10000]"), ("sim2real", "--seed", "[0, 4294967295]"),
                                   ("evaluate", "--episodes", "[1, 10000]"), ("evaluate", "--seed", "[0, 4294967295]"),
                                   ("sweep", "--seeds", "[1, 1000]")):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert option in text and limit in text, (command, option)


@pytest.mark.parametrize("backend", ["nonsense", ""])
def test_unknown_gl_backend_gives_one_line(tmp_path, backend):
    env = {**os.environ, "MUJOCO_GL": backend or "off"}
    done = subprocess.run([sys.executable, "-m", "arrl.cli.main", "render", "--out", str(tmp_path / "x.png")],
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "MUJOCO_GL" in done.stderr
    # everything that does not render still works under the same setting
    done = subprocess.run([sys.executable, "-m", "arrl.cli.main", "model", "--json"], env=env, capture_output=True,
                          timeout=120)
    assert done.returncode == 0


def test_an_unavailable_gl_backend_names_one_that_works(tmp_path):
    done = subprocess.run([sys.executable, "-m", "arrl.cli.main", "render", "--out", str(tmp_path / "x.png")],
                          env={**os.environ, "MUJOCO_GL": "glfw", "DISPLAY": ""}, capture_output=True, text=True,
                          timeout=300)
    if done.returncode == 0:
        pytest.skip("GLFW renders on this machine")
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "MUJOCO_GL=glfw" in lines[0], done.stderr
    assert "works here" in lines[0] or "no GL backend works here" in lines[0]


def test_unstable_physics_is_a_failure_not_figures(monkeypatch, capsys):
    import arrl.experiments.trot as trot

    start = trot._start

    def blown_up(sim, config):  # within every limit, yet the state is absurd: the physics diverges
        start(sim, config)
        sim.data.qvel[:] = 1e12

    monkeypatch.setattr(trot, "_start", blown_up)
    code = main(["trot", "--seconds", "1", "--json"])
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "unstable" in lines[0]


def _wait_until_running(proc, timeout: float = 120.0) -> None:
    """Until the command's own SIGTERM handler is in place (it is set as ``main`` starts, inside the
    try that turns a signal into one line): a loaded machine may take seconds to import."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        status = Path(f"/proc/{proc.pid}/status").read_text()
        caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
        if caught & (1 << (signal.SIGTERM - 1)):
            time.sleep(0.5)  # into the command's work
            return
        time.sleep(0.05)
    raise AssertionError("the command never installed its SIGTERM handler")


def test_ctrl_c_on_a_long_command_exits_130_with_one_line():
    proc = subprocess.Popen([sys.executable, "-m", "arrl.cli.main", "stand", "--seconds", "600"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # even under nohup
    _wait_until_running(proc)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip() == "arrl: interrupted" and out == ""


def test_sigterm_on_a_long_command_exits_143_with_one_line():
    proc = subprocess.Popen([sys.executable, "-m", "arrl.cli.main", "stand", "--seconds", "600"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_until_running(proc)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err.strip() == "arrl: terminated" and out == ""


@pytest.mark.parametrize("action", [np.zeros(3), np.zeros((2, 8)), np.full(8, np.nan), np.r_[np.zeros(7), np.inf],
                                    "forward", [0.0] * 7 + [None]],
                         ids=["3 entries", "a batch", "NaN", "inf", "a string", "a None"])
def test_the_env_refuses_an_action_it_cannot_step(action):
    """A misshapen or non-finite action raises before anything moves: the episode goes on from where it was."""
    from arrl.envs.bipedal import BipedalWalkConfig, BipedalWalkEnv

    env = BipedalWalkEnv(BipedalWalkConfig(max_steps=20))
    env.reset(seed=0)
    before = env.robot.true_state()
    with pytest.raises(ValueError, match="action must"):
        env.step(action)
    after = env.robot.true_state()
    assert np.array_equal(before.q, after.q) and before.time == after.time  # the robot did not move
    obs, reward, terminated, truncated, _ = env.step(np.zeros(8))
    assert np.isfinite(reward) and np.all(np.isfinite(obs)) and not terminated
    env.close()
