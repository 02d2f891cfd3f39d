"""``arrl play``: the keyboard's commands on the mode machine (a scripted session, no window), the
refusal without a display, and the live viewer itself on a virtual screen (Xvfb), keys typed with xdotool."""

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from arrl.envs.bipedal import walk_controller
from arrl.experiments.demo import load_walker
from arrl.experiments.play import KEYS, PlayConfig, PlaySession, StopPlay
from arrl.sim.simulator import Simulator


def _session(**config):
    env_config, theta, policy, _ = load_walker(None, None)  # the shipped Sine theta'
    sim = Simulator(env_config.robot_params, env_config.model_options)
    return PlaySession(sim, walk_controller(env_config, theta), policy, env_config, PlayConfig(**config))


def _scripted(script, until):
    """A tick that presses each (sim time, action) when its time comes and ends at ``until`` s."""
    script = list(script)

    def tick(session):
        while script and session.sim.time >= script[0][0]:
            session.press(script.pop(0)[1])
        if session.sim.time >= until:
            raise StopPlay()
    return tick


def test_keys_trot_stand_up_walk_and_kneel_back_onto_four_legs():
    session = _session()
    script = [(0.6, "faster")] * 4 + [(2.0, "turn_left"), (2.5, "turn_right"), (4.0, "stand_up"),
                                      (8.0, "kneel"), (8.0, "faster"), (24.0, "kneel")]
    result = session.run(_scripted(script, until=40.0))
    modes = [m["mode"] for m in result["modes"]]
    assert modes == ["trot", "stop", "to_biped", "walk", "to_quad", "trot"]
    handled = [k["action"] for k in result["keys"]]
    assert handled[:7] == ["faster"] * 4 + ["turn_left", "turn_right", "stand_up"]
    assert handled[-1] == "kneel"
    # the kneel and the speed key that came during the stand-up did nothing there
    assert [k["action"] for k in result["ignored"]] == ["kneel", "faster"]
    walk_start = next(m["time"] for m in result["modes"] if m["mode"] == "walk")
    walk_end = next(m["time"] for m in result["modes"] if m["mode"] == "to_quad")
    assert walk_end >= 24.0 > walk_start  # walking lasted until the kneel key
    assert result["distance_x"] > 1.0  # 3.4 s of trotting at 0.4 m/s, then the walk
    assert result["final_height"] > 0.2 and result["final_mode"] == "trot"


def test_speed_keys_step_the_trot_command_within_its_limits_and_home_stops_and_resumes_it():
    session = _session(speed_step=0.5)
    commands = []

    def tick(s):
        commands.append(s.command.copy())
        _tick(s)

    _tick = _scripted([(0.6, "faster")] * 6 + [(1.0, "start_stop"), (1.5, "start_stop")], until=2.0)
    session.run(tick)
    vx = np.array([c[0] for c in commands])
    assert vx.max() == 2.0  # six steps of 0.5 m/s stop at the trot's 2 m/s limit
    assert 0.0 in vx[len(vx) // 2:]  # stopped by Home, then resumed at 2 m/s
    assert vx[-1] == 2.0


def test_pause_holds_the_simulated_time_and_a_push_moves_the_torso():
    session = _session()
    times, vy = [], []

    def tick(s):
        vy.append(s.sim.state().base_vel[1])
        if s.paused:
            times.append(s.sim.time)
            if len(times) == 5:
                s.press("pause")
        _tick(s)

    _tick = _scripted([(1.0, "pause"), (1.5, "push_sideways")], until=2.5)
    result = session.run(tick)
    assert len(times) == 5 and len(set(times)) == 1  # no simulated time passed while paused
    assert result["pushes"] == 1
    assert max(vy) > 0.1, max(vy)  # 5 N s to the left
    assert not np.any(session.sim.data.xfrc_applied)  # the push ended


def test_a_fall_waits_for_a_start_again():
    session = _session(push_impulse=10.0)
    script = [(1.0, "push_sideways"), (1.0, "push_sideways"), (3.0, "faster"), (4.0, "reset")]
    result = session.run(_scripted(script, until=6.0))
    modes = [m["mode"] for m in result["modes"]]
    assert modes[:2] == ["trot", "fallen"] and modes[-1] == "trot"
    assert "faster" in [k["action"] for k in result["ignored"]]
    assert result["final_height"] > 0.2  # standing again on four legs


def test_every_key_has_a_line_of_help_and_unknown_actions_are_refused():
    from arrl.experiments.play import KEY_HELP

    assert len(set(KEYS)) == len(KEYS) == 11 and len(KEY_HELP) == 8
    with pytest.raises(ValueError, match="unknown action"):
        _session().press("jump")


def test_without_a_display_play_exits_2_and_names_the_video_instead():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "arrl.cli.main", "play", "--seconds", "5"], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "arrl demo --video" in proc.stderr


def _xvfb():
    missing = [tool for tool in ("Xvfb", "xdotool") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"{' and '.join(missing)} not installed (scripts/setup.sh installs them with apt where it can)")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        display = f":{f.readline().strip()}"
    return server, display


def _wait_for(proc_log, text, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in proc_log.read_text():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.realtime
def test_the_viewer_on_a_virtual_screen_answers_keys_typed_into_its_window(tmp_path):
    server, display = _xvfb()
    env = {**os.environ, "DISPLAY": display}
    log = tmp_path / "play.log"
    try:
        with open(log, "w") as err:
            proc = subprocess.Popen([sys.executable, "-m", "arrl.cli.main", "play", "--seconds", "40", "--json"],
                                    stdout=subprocess.PIPE, stderr=err, text=True, env=env)
        assert _wait_for(log, "mode trot", 60), log.read_text()
        window = subprocess.run(["xdotool", "search", "--name", "MuJoCo"], capture_output=True, text=True,
                                env=env).stdout.split()[0]
        for _ in range(4):
            subprocess.run(["xdotool", "key", "--window", window, "Up"], env=env, check=True)
        assert _wait_for(log, "faster", 10), log.read_text()
        time.sleep(6)  # trotting at 0.4 m/s
        from PIL import ImageGrab

        shot = np.asarray(ImageGrab.grab(xdisplay=display))
        ImageGrab.grab(xdisplay=display).save(tmp_path / "trot.png")
        subprocess.run(["xdotool", "key", "--window", window, "Prior"], env=env, check=True)  # Page Up
        assert _wait_for(log, "mode to_biped", 30), log.read_text()
        out, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
        server.kill()
    assert proc.returncode == 0, log.read_text()
    result = json.loads(out)
    assert [m["mode"] for m in result["modes"]][:3] == ["trot", "stop", "to_biped"]
    assert [k["action"] for k in result["keys"]] == ["faster"] * 4 + ["stand_up"]
    assert result["distance_x"] > 0.2, result
    # the screenshot: the window drew the scene (the sky's blue, the floor's grey) and its overlay's text
    assert shot.shape[2] >= 3 and shot.std() > 20
    window_part = shot[:400, :800, :3].reshape(-1, 3).astype(int)
    bluish = (window_part[:, 2] > window_part[:, 0] + 30).mean()
    white = (window_part.min(axis=1) > 230).mean()
    assert bluish > 0.05 and white > 0.001, (bluish, white)
