"""The bridge against MIT's own simulator and the robot-side controller, where a Cheetah-Software
build with ``robot_side/cheetah_software/ArrlBridge_Controller`` exists (docs/deployment.md, "The
real path"); skipped elsewhere. It runs what was built, it builds nothing.

    ARRL_CHEETAH_SOFTWARE=/path/to/Cheetah-Software   # a checkout whose build/ holds sim/sim and
                                                      # user/ArrlBridge_Controller/arrl_bridge_ctrl, and whose
                                                      # config/default-user-parameters-file.yaml names
                                                      # arrl-bridge-user-parameters.yaml

MIT's simulator has no supporting sticks, so the check is the quadruped stance: the controller's
own stand, the hand-over to `arrl deploy --target lcm`, and damping 100 ms after the Python side
is killed. The simulator's panel is clicked with xdotool (robot type, "Simulator", "Start"), at its
positions on a 1600 x 1300 virtual screen.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


ROOT = os.environ.get("ARRL_CHEETAH_SOFTWARE")
PANEL_CLICKS = ((233, 195), (42, 248), (127, 110))  # Mini Cheetah, Simulator, Start


def _needs():
    if not ROOT:
        pytest.skip("ARRL_CHEETAH_SOFTWARE is not set (a Cheetah-Software checkout built with the robot-side controller)")
    build = Path(ROOT) / "build"
    for tool in ("Xvfb", "xdotool"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed")
    for binary in (build / "sim" / "sim", build / "user" / "ArrlBridge_Controller" / "arrl_bridge_ctrl"):
        if not binary.exists():
            pytest.skip(f"{binary} not built")
    return Path(ROOT), build


def _wait_for(path: Path, pattern: str, timeout: float):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        match = re.search(pattern, path.read_text()) if path.exists() else None
        if match:
            return match
        time.sleep(0.2)
    return None


@pytest.mark.integration
def test_stand_hand_over_and_damping_after_the_python_side_is_killed_in_mits_simulator(exported, tmp_path):
    root, build = _needs()
    params = root / "config" / "arrl-bridge-user-parameters.yaml"
    backup = params.read_bytes() if params.exists() else None
    subprocess.run([sys.executable, "-m", "arrl.cli.main", "robot-params", str(exported[1]), "--out", str(params),
                    "--stance", "quadruped"], check=True, capture_output=True, timeout=120)
    procs = []
    xvfb = subprocess.Popen(["Xvfb", ":57", "-screen", "0", "1600x1300x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    env = {**os.environ, "DISPLAY": ":57"}
    ctrl_log = tmp_path / "ctrl.log"
    try:
        time.sleep(1.0)
        Path("/dev/shm/development-simulator").unlink(missing_ok=True)
        procs.append(subprocess.Popen(["./sim/sim"], cwd=build, env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        time.sleep(5.0)
        for x, y in PANEL_CLICKS:
            subprocess.run(["xdotool", "mousemove", str(x), str(y), "click", "1"], env=env, check=True)
            time.sleep(0.3)
        time.sleep(4.0)
        with open(ctrl_log, "w") as log:
            procs.append(subprocess.Popen(["./user/ArrlBridge_Controller/arrl_bridge_ctrl", "m", "s"], cwd=build,
                                          env=env, stdout=log, stderr=subprocess.STDOUT))
        assert _wait_for(ctrl_log, r"STAND -> READY", 30), ctrl_log.read_text()
        deploy = subprocess.Popen([sys.executable, "-m", "arrl.cli.main", "deploy", str(exported[1]), "--target", "lcm",
                                   "--seconds", "10"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        assert _wait_for(ctrl_log, r"READY -> BRIDGE: hand-over", 30), ctrl_log.read_text()
        time.sleep(1.0)
        deploy.send_signal(signal.SIGKILL)  # the Python side dies mid-stream: no graceful stop, no damping sent
        deploy.wait(timeout=10)
        damp = _wait_for(ctrl_log, r"BRIDGE -> DAMP: no command for (\d+) ms", 10)
        assert damp, ctrl_log.read_text()
        assert 100 <= int(damp.group(1)) <= 130  # the robot side's own 100 ms timeout, at its 500 Hz ticks
    finally:
        for proc in reversed(procs):
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        xvfb.kill()
        Path("/dev/shm/development-simulator").unlink(missing_ok=True)
        if backup is not None:
            params.write_bytes(backup)
