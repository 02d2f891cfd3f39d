"""The robot-side controller's safety (robot_side/cheetah_software/ArrlBridge_Controller), compiled
on its own with the system's C++ compiler and driven tick by tick with the limits ``arrl
robot-params`` writes from an export: it hands over only in the stance, holds the last command,
and damps for good on a stale command, a pitch past the limit, or a command outside the limits."""

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.deploy import load_export
from arrl.deploy.robot_side import LEG_FIELDS, RobotSideParams
from arrl.model.params import LEG_NAMES


CONTROLLER = Path(__file__).parents[1] / "robot_side" / "cheetah_software" / "ArrlBridge_Controller"
DRIVER = Path(__file__).parent / "robot_side" / "safety_driver.cpp"
TICK = 0.002  # s, Cheetah-Software's 500 Hz controller


@pytest.fixture(scope="module")
def driver(tmp_path_factory) -> Path:
    compiler = shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        pytest.skip("no C++ compiler (apt-get install g++)")
    binary = tmp_path_factory.mktemp("robot_side") / "safety_driver"
    subprocess.run([compiler, "-std=c++14", "-Wall", "-Wextra", "-Wshadow", "-Werror", f"-I{CONTROLLER}",
                    str(DRIVER), "-o", str(binary)], check=True)
    return binary


@pytest.fixture(scope="module")
def params(exported) -> RobotSideParams:
    return RobotSideParams.from_export(load_export(exported[1]).spec, "quadruped", stand_seconds=1.0)


class Session:
    """Lines for the driver; :meth:`run` plays them and returns one reply per line and the log."""

    def __init__(self, params: RobotSideParams):
        p = params
        numbers = [*p.q_min, *p.q_max, *p.tau_max, *p.stance_q, *p.scalars().values()]
        self.lines = ["limits " + " ".join(repr(float(v)) for v in numbers)]
        self.params = params

    def tick(self, t, q=None, pitch=0.0):
        q = np.asarray(self.params.stance_q) if q is None else q
        self.lines.append(f"tick {t!r} {pitch!r} " + " ".join(repr(float(v)) for v in q))

    def recv(self, t, q_des=None, kp=80.0, kd=1.0, tau_ff=0.0):
        q_des = np.asarray(self.params.stance_q) if q_des is None else q_des
        fields = [q_des, np.zeros(12), np.broadcast_to(tau_ff, 12), np.broadcast_to(kp, 12), np.broadcast_to(kd, 12)]
        self.lines.append(f"recv {t!r} " + " ".join(repr(float(v)) for f in fields for v in f))

    def run(self, driver):
        done = subprocess.run([str(driver)], input="\n".join(self.lines) + "\n", capture_output=True, text=True,
                              check=True)
        replies = done.stderr.splitlines()[1:]  # after the limits' "ok"
        return [r.split() for r in replies], done.stdout


def _stand_then_handover(params, t_ready=1.1):
    """Stand for stand_seconds in the stance, then one command at t_ready: the hand-over."""
    s = Session(params)
    t = 0.0
    while t < t_ready:
        s.tick(t)
        t = round(t + TICK, 6)
    return s, t


def test_stand_interpolates_to_the_stance_and_drops_commands_until_ready(driver, params):
    s = Session(params)
    start = np.asarray(params.stance_q) + 0.5  # folded away from the stance
    s.tick(0.0, start)
    s.recv(0.1)  # before the stance: dropped
    s.tick(0.5, start)  # half way: smoothstep 0.5
    s.tick(1.0, np.asarray(params.stance_q) + 0.2)  # time is up but the joints are not there
    s.tick(1.002)  # there
    s.recv(1.01, kp=42.0)
    s.tick(1.012)
    replies, log = s.run(driver)
    assert replies[0][0] == "STAND" and float(replies[0][1]) == params.stand_kp
    assert replies[1] == ["STAND"]
    np.testing.assert_allclose(np.array(replies[2][3:], float), np.asarray(params.stance_q) + 0.25, atol=1e-9)
    assert replies[3][0] == "STAND" and replies[4][0] == "READY"
    assert replies[5] == ["BRIDGE"] and replies[6][:2] == ["BRIDGE", "42"]
    assert "READY -> BRIDGE: hand-over" in log


def test_holds_the_last_command_then_damps_100_ms_after_it(driver, params):
    s, t = _stand_then_handover(params)
    target = np.asarray(params.stance_q) + 0.05
    s.recv(t, target)
    last = t
    ticks = []
    while t < last + 0.12:
        s.tick(t)
        ticks.append(t)
        t = round(t + TICK, 6)
    s.recv(t, target)  # too late: damping is latched
    s.tick(t + TICK)
    replies, log = s.run(driver)
    tick_replies = [r for r in replies if len(r) > 1][-len(ticks) - 1:]
    modes = [(tt - last, r[0]) for tt, r in zip(ticks, tick_replies)]
    bridged = [dt for dt, mode in modes if mode == "BRIDGE"]
    damped = [dt for dt, mode in modes if mode == "DAMP"]
    assert bridged and max(bridged) <= params.command_timeout + 1e-9
    assert damped and params.command_timeout < min(damped) <= params.command_timeout + TICK + 1e-9
    held = tick_replies[len(bridged) - 1]
    np.testing.assert_allclose(np.array(held[3:], float), target)  # the last command, still carried out
    final = replies[-1]
    assert final[0] == "DAMP" and float(final[1]) == 0 and float(final[2]) == params.damping_kd
    assert "BRIDGE -> DAMP: no command for 10" in log


def test_damps_on_a_pitch_past_the_limit_from_the_hand_over(driver, params):
    s, t = _stand_then_handover(params)
    s.tick(t, pitch=0.05)  # pitch_ref is the pitch at hand-over
    s.recv(t + 0.001)
    s.tick(t + 0.002, pitch=0.05 + params.pitch_limit - 0.01)
    s.recv(t + 0.003)
    s.tick(t + 0.004, pitch=0.05 + params.pitch_limit + 0.01)
    replies, log = s.run(driver)
    assert [r[0] for r in replies[-4:]] == ["BRIDGE", "BRIDGE", "BRIDGE", "DAMP"]
    assert "pitch_ref" in log and "past limit" in log


@pytest.mark.parametrize("fault, command", [
    ("outside", lambda p: {"q_des": np.asarray(p.stance_q) + np.eye(12)[4] * (p.q_max[4] + 0.01 - p.stance_q[4])}),
    ("tau_ff", lambda p: {"tau_ff": p.tau_max[2] + 0.5}),
    ("gains", lambda p: {"kp": p.max_kp + 1.0}),
    ("gains", lambda p: {"kd": -0.1}),
    ("non-finite", lambda p: {"q_des": np.where(np.arange(12) == 7, np.nan, p.stance_q)}),
])
def test_damps_on_an_out_of_limit_command(driver, params, fault, command):
    s, t = _stand_then_handover(params)
    s.recv(t)
    s.tick(t + TICK)
    s.recv(t + 2 * TICK, **command(params))
    s.tick(t + 3 * TICK)
    s.recv(t + 4 * TICK)  # a good command after the bad one: damping stays
    s.tick(t + 5 * TICK)
    replies, log = s.run(driver)
    assert [r[0] for r in replies[-6:]] == ["BRIDGE", "BRIDGE", "DAMP", "DAMP", "DAMP", "DAMP"]
    assert f"out-of-limit command" in log and fault in log


def test_the_yaml_sets_every_user_parameter_the_controller_declares(exported, tmp_path):
    out = tmp_path / "arrl-bridge.yaml"
    assert main(["robot-params", str(exported[1]), "--out", str(out), "--stance", "quadruped"]) == 0
    text = out.read_text()
    written = set(re.findall(r"^(\w+)\s*:", text, re.M)) - {"__collection"}
    declared = set(re.findall(r"DECLARE_PARAMETER\(\s*[\w<>]+\s*,\s*(\w+)\)",
                              (CONTROLLER / "ArrlBridgeUserParameters.h").read_text()))
    assert written == declared and "__collection-name__: user-parameters" in text
    params = RobotSideParams.from_export(load_export(exported[1]).spec, "quadruped")
    for name in LEG_FIELDS:  # read back exactly (a limit the runtime clips onto is not past it here)
        for i, leg in enumerate(LEG_NAMES):
            values = re.search(rf"^{name}_{leg}\s*:\s*\[(.*)\]", text, re.M).group(1).split(",")
            assert [float(v) for v in values] == list(getattr(params, name)[3 * i: 3 * i + 3])


def test_robot_params_refuses_a_bad_output_with_one_line(exported, tmp_path, capsys):
    assert main(["robot-params", str(exported[1]), "--out", str(tmp_path / "params.txt")]) == 2
    assert "must end with .yaml" in capsys.readouterr().err
