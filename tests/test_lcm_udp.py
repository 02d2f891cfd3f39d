"""The LCM bridge over real UDP multicast on the loopback interface, against a robot peer in
another process (tests/robot_side/udp_peer.py): 50 Hz, period jitter, the limits on every
command, and damping on a pitch error, a stop request and 100 ms of silence, as the memq tests.

LCM's multicast needs the loopback interface to carry it:
``ip link set lo multicast on`` and ``ip route add 239.255.76.67/32 dev lo`` (docs/deployment.md).
The tests set both up where they may (root) and skip with the reason elsewhere."""

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

lcm = pytest.importorskip("lcm")

from arrl.deploy import DeployController, SafetyConfig, load_export  # noqa: E402
from arrl.deploy.lcm_bridge import LcmBridgeConfig, LcmRobot  # noqa: E402
from arrl.deploy.loop import run_realtime  # noqa: E402
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH  # noqa: E402


GROUP = "239.255.76.67"
URL = f"udpm://{GROUP}:7671?ttl=0"  # LCM's group on a port of its own (a Cheetah-Software run keeps 7667); ttl 0: this host
PERIOD = 0.02
PEER = Path(__file__).parent / "robot_side" / "udp_peer.py"


def _multicast_on_loopback() -> str | None:
    """None when multicast to GROUP goes over lo (set up here if need be), else why not."""
    ip = shutil.which("ip")
    if ip is None:
        return "no ip command to check the multicast route"
    route = subprocess.run([ip, "route", "get", GROUP], capture_output=True, text=True)
    link = subprocess.run([ip, "link", "show", "lo"], capture_output=True, text=True)
    if " dev lo" in route.stdout and "MULTICAST" in link.stdout:
        return None
    if os.geteuid() != 0:
        return f"multicast to {GROUP} is not routed over lo; as root: ip link set lo multicast on; " \
               f"ip route add {GROUP}/32 dev lo"
    subprocess.run([ip, "link", "set", "lo", "multicast", "on"], capture_output=True)
    subprocess.run([ip, "route", "add", f"{GROUP}/32", "dev", "lo"], capture_output=True)
    route = subprocess.run([ip, "route", "get", GROUP], capture_output=True, text=True)
    return None if " dev lo" in route.stdout else f"could not route {GROUP} over lo: {route.stdout or route.stderr}"


@pytest.fixture(scope="module")
def udp():
    reason = _multicast_on_loopback()
    if reason:
        pytest.skip(reason)
    try:
        lcm.LCM(URL)
    except Exception as error:  # noqa: BLE001 (lcm raises RuntimeError or IOError)
        pytest.skip(f"cannot open {URL}: {error}")
    return URL


def _peer(exported, tmp_path, seconds, *flags):
    out = tmp_path / "peer.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), *sys.path])}
    process = subprocess.Popen([sys.executable, str(PEER), URL, str(exported[1]), str(out), str(seconds), *flags],
                               stdout=subprocess.PIPE, text=True, env=env)
    assert process.stdout.readline().strip() == "ready"
    return process, out


def _session(exported, tmp_path, peer_seconds, flags=(), safety=None, during=None):
    """A real-time run against the peer process; returns (result, the peer's record, bridge)."""
    process, out = _peer(exported, tmp_path, peer_seconds, *flags)
    export = load_export(exported[1])
    controller = DeployController(export.spec, export.policy, None, SafetyConfig(**(safety or {"time_limit_s": 2.0})))
    robot = LcmRobot(controller.limits, LcmBridgeConfig(url=URL, control_period=PERIOD))
    if during is not None:
        threading.Thread(target=during, args=(robot,), daemon=True).start()
    try:
        result = run_realtime(controller, robot, start_timeout_s=3.0)
    finally:
        process.wait(timeout=peer_seconds + 10)
    return result, json.loads(out.read_text()), robot


def _is_damping(c) -> bool:
    return all(v == 0 for v in c["kp"]) and all(v == 0 for v in c["tau_ff"]) and all(v > 0 for v in c["kd"])


def _first_damping_after(record, since: float) -> float:
    return next(c["t"] for c in record["commands"] if c["t"] >= since and _is_damping(c)) - since


@pytest.mark.realtime
def test_50_hz_over_udp_multicast_within_the_limits(udp, exported, tmp_path):
    result, record, _ = _session(exported, tmp_path, peer_seconds=6.0)
    walking = [c for c in record["commands"] if not _is_damping(c)]
    assert result.ended == "stopped" and len(walking) >= 140  # 2 s and the 2 s graceful stop
    times = np.array([c["t"] for c in walking])
    periods = np.diff(times)
    rate = (len(times) - 1) / (times[-1] - times[0])
    print(f"udp: {len(walking)} commands at {rate:.2f} Hz, period median {np.median(periods) * 1000:.2f} ms, "
          f"std {periods.std() * 1000:.2f} ms, max {periods.max() * 1000:.2f} ms")
    assert 50 * 0.95 <= rate <= 50 * 1.05 and np.median(periods) == pytest.approx(PERIOD, rel=0.05)
    limits, torques = MINI_CHEETAH.joint_ranges, MINI_CHEETAH.torque_limits
    for c in record["commands"]:
        q_des, kp, kd, tau_ff = (np.array(c[k]) for k in ("q_des", "kp", "kd", "tau_ff"))
        assert np.all(np.isfinite(np.concatenate([q_des, kp, kd, tau_ff])))
        assert np.all(q_des >= limits[:, 0] - 1e-9) and np.all(q_des <= limits[:, 1] + 1e-9)
        assert np.all(kp >= 0) and np.all(kd >= 0) and np.all(np.abs(tau_ff) <= torques)
    assert _is_damping(record["commands"][-1])  # the run ends in damping


@pytest.mark.realtime
def test_damping_within_one_period_of_a_pitch_error_over_udp(udp, exported, tmp_path):
    result, record, _ = _session(exported, tmp_path, 3.0, ("--pitch-jump-after", "0.5"),
                                 {"time_limit_s": None, "silence_timeout_s": 0.5})
    latency = _first_damping_after(record, record["trigger"]["pitch"])
    print(f"udp: damping {latency * 1000:.1f} ms after the pitch error")
    assert result.ended == "fault" and "e_pitch" in result.reason and latency < PERIOD


@pytest.mark.realtime
def test_damping_within_one_period_of_a_stop_request_over_udp(udp, exported, tmp_path):
    box = {}

    def stop_later(robot):
        time.sleep(1.0)
        box["t"] = time.monotonic()
        robot.emergency_stop()

    result, record, _ = _session(exported, tmp_path, 3.0, (), {"time_limit_s": None, "silence_timeout_s": 0.5},
                                 during=stop_later)
    latency = _first_damping_after(record, box["t"])
    print(f"udp: damping {latency * 1000:.1f} ms after the stop request")
    assert result.ended == "fault" and "emergency stop" in result.reason and latency < PERIOD


@pytest.mark.realtime
def test_damping_within_one_period_of_100_ms_silence_over_udp(udp, exported, tmp_path):
    result, record, _ = _session(exported, tmp_path, 3.0, ("--silent-after", "0.5"), {"time_limit_s": None})
    latency = _first_damping_after(record, record["last_published"])
    print(f"udp: damping {latency * 1000:.1f} ms after the peer's last message")
    assert result.ended == "fault" and "no fresh state" in result.reason
    assert 0.1 <= latency < 0.1 + PERIOD
