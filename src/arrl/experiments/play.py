"""``arrl play``: the mode machine live, in MuJoCo's viewer, driven from the keyboard.

:class:`PlaySession` owns one simulator and runs the modes of :mod:`arrl.modes.machine` one after
another as the keys ask: on four legs the convex-MPC trot (its speed and turn rate on the arrow
keys), on two legs the walking controller (a run's policy, or a theta' alone), and the scripted
transitions between them. Keys are queued from the viewer's thread and applied between two chunks
of a mode (every 20 ms of simulated time); a key that switches mode ends the running mode there.
The session needs no window: :func:`run_viewer` adds MuJoCo's passive viewer, its overlay and
real-time pacing, and a test can drive a session with scripted keys instead.

Keys are ones MuJoCo's viewer leaves free (every letter toggles one of its own rendering flags).

Why one module: the session, its key map and the viewer's overlay and pacing serve one command;
the session alone is what the tests drive.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from arrl.robots import definition_of
from arrl import limits
from arrl.modes.machine import Kneel, StandUp, StopTrot, Trot, Walk
from arrl.sim.profiles import PUSH_SECONDS
from arrl.controllers.mpc.gait import gait_named
from arrl.envs.bipedal import walk_controller
from arrl.experiments.demo import load_walker
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance

# GLFW key codes (glfw.KEY_*) of the keys the session answers, and what each asks for
KEYS = {
    265: "faster", 264: "slower", 263: "turn_left", 262: "turn_right",  # Up, Down, Left, Right
    268: "start_stop",  # Home
    266: "stand_up",  # Page Up
    267: "kneel",  # Page Down
    260: "push_forward",  # Insert
    269: "push_sideways",  # End
    32: "pause",  # Space
    257: "reset",  # Enter
}
KEY_HELP = (
    ("Up / Down", "trot speed +/-"),
    ("Left / Right", "turn left / right"),
    ("Home", "start / stop the trot"),
    ("Page Up", "stand up, walk on two legs"),
    ("Page Down", "stop walking, kneel"),
    ("Insert / End", "push forward / sideways"),
    ("Space", "pause"),
    ("Enter", "start again"),
)
ACTIONS = frozenset(KEYS.values()) | {"quit"}
# (vx, yaw rate) steps of the command keys, in units of PlayConfig.speed_step and yaw_step
COMMAND_STEPS = {"faster": (1, 0), "slower": (-1, 0), "turn_left": (0, 1), "turn_right": (0, -1)}


def no_display(why: str = "DISPLAY is not set") -> str:
    return f"arrl play needs a display ({why}); record the same modes with `arrl demo --video FILE`"


@dataclass(frozen=True)
class PlayConfig:
    """Options of ``arrl play``."""

    seed: int = 0  # the start's joint perturbation
    gait: str = "trot"  # the gait on four legs (arrl.controllers.mpc.gait.GAITS)
    perturbation: float = 0.03  # rad, the start's joint perturbation
    speed_step: float = 0.1  # m/s per Up / Down
    yaw_step: float = 0.25  # rad/s per Left / Right
    push_impulse: float = 5.0  # N s of an Insert / End push on the torso, spread over PUSH_SECONDS
    walk_seconds: float = 600.0  # s: the longest one walk on two legs lasts (then the robot kneels)
    realtime_factor: float = 1.0  # simulated s per wall s; 0: as fast as the machine runs
    seconds: float | None = None  # wall s, then the session ends (None: until the window closes)
    chunk_s: float = 0.02  # s of simulated time between key checks (and overlay updates)

    def __post_init__(self):
        for name in ("speed_step", "yaw_step", "walk_seconds", "chunk_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("push_impulse", "realtime_factor", "perturbation"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

        gait_named(self.gait)
        if self.seconds is not None and not self.seconds > 0:
            raise ValueError(f"seconds must be positive, got {self.seconds}")


class _Switch(Exception):
    """Ends the running mode at a chunk's end; ``phase`` is what runs next."""

    def __init__(self, phase: str):
        super().__init__(phase)
        self.phase = phase


class _Quit(Exception):
    pass


class PlaySession:
    """Keys -> modes on one simulator. Phases: ``quad`` (trot or stand on four legs), ``up`` (stop,
    stand up), ``walk`` (two legs), ``down`` (graceful stop, kneel), ``fallen`` (waits for a start
    again). ``tick(session)`` runs after every chunk of every mode: the viewer's sync and pacing, or
    a test's script; it may call :meth:`press`."""

    def __init__(self, sim, walker, policy=None, env_config=None, config: PlayConfig = PlayConfig(),
                 log: Callable[[str], None] | None = None):
        self.sim, self.walker, self.policy, self.env_config, self.config = sim, walker, policy, env_config, config
        self._log = log or (lambda line: None)
        self._keys: queue.SimpleQueue[str] = queue.SimpleQueue()
        self.command = np.zeros(3)  # vx, vy, yaw rate of the trot
        self._last_speed = 0.0
        self.phase = "quad"
        self.mode = None  # the running mode's name
        self.paused = False
        self.modes: list[tuple[float, str]] = []  # (sim time, mode) at every switch
        self.handled: list[tuple[float, str]] = []  # (sim time, action) of every key applied
        self.ignored: list[tuple[float, str]] = []
        self.pushes = 0
        self._push_end = -1.0
        self._context: dict = {"results": {}}
        self._start_x = 0.0

    # --- keys -----------------------------------------------------------------------------
    def key(self, keycode: int) -> None:
        """The viewer's key callback (its own thread): queue the key's action, if it has one."""
        action = KEYS.get(keycode)
        if action is not None:
            self._keys.put(action)

    def press(self, action: str) -> None:
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; known: {sorted(ACTIONS)}")
        self._keys.put(action)

    def _apply_keys(self) -> None:
        while True:
            try:
                action = self._keys.get_nowait()
            except queue.Empty:
                return
            applied = False
            try:
                applied = self._apply(action)
            except _Switch:
                applied = True
                raise
            finally:
                if applied:
                    self.handled.append((self.sim.time, action))
                    self._log(f"t {self.sim.time:6.2f} s  {action}")
            if not applied:
                self.ignored.append((self.sim.time, action))
                self._log(f"t {self.sim.time:6.2f} s  {action} ignored during {self.mode or self.phase}")

    def _apply(self, action: str) -> bool:
        """Apply one action; False where the phase has no use for it. May raise _Switch or _Quit."""
        cfg, phase = self.config, self.phase
        if action == "quit":
            raise _Quit()
        if action == "pause":
            self.paused = not self.paused
            return True
        if action in ("push_forward", "push_sideways"):
            if cfg.push_impulse <= 0:
                return False
            direction = np.array([1.0, 0.0, 0.0]) if action == "push_forward" else np.array([0.0, 1.0, 0.0])
            self.sim.data.xfrc_applied[self.sim.trunk_id, :3] = cfg.push_impulse / PUSH_SECONDS * direction
            self._push_end = self.sim.time + PUSH_SECONDS
            self.pushes += 1
            return True
        if action == "reset":
            raise _Switch("reset")
        if phase == "quad" and self.mode == "trot":
            if action in COMMAND_STEPS or action == "start_stop":
                vx, _, yaw = self.command
                if action in COMMAND_STEPS:
                    d_vx, d_yaw = COMMAND_STEPS[action]
                    vx = definition_of(self.sim.params).gait_limit(cfg.gait).clip(vx + d_vx * cfg.speed_step)
                    yaw = limits.TROT_YAW_RATE.clip(yaw + d_yaw * cfg.yaw_step)
                elif np.any(self.command != 0):  # start_stop: stop, remembering the command
                    self._last_speed, vx, yaw = vx, 0.0, 0.0
                else:
                    vx = self._last_speed
                self.command = np.array([round(vx, 6), 0.0, round(yaw, 6)])
                mpc = self._context["mpc"]
                if np.any(self.command != 0):
                    mpc.set_command(*self.command)
                else:
                    mpc.stop()
                return True
            if action == "stand_up":
                raise _Switch("up")
        if phase == "walk" and self.mode == "walk" and action == "kneel":
            raise _Switch("down")
        return False

    # --- the loop ---------------------------------------------------------------------------
    def _sample(self) -> None:
        self.sim.check_stable()
        if self._push_end >= 0 and self.sim.time >= self._push_end:
            self.sim.data.xfrc_applied[self.sim.trunk_id] = 0.0
            self._push_end = -1.0
        if self.mode == "trot" and self.sim.state().fallen:
            raise _Switch("fallen")
        self._tick(self)
        while True:
            self._apply_keys()
            if not self.paused:
                return
            self._tick(self)

    def _enter(self, name: str) -> None:
        self.mode = name
        self.modes.append((self.sim.time, name))
        self._log(f"t {self.sim.time:6.2f} s  mode {name}")

    def _run_mode(self, mode) -> dict:
        self._enter(mode.name)
        result = mode.run(self.sim, self._context, self._sample)
        self._context["results"][mode.name] = result
        return result

    def _start(self) -> None:
        self.sim.data.xfrc_applied[:] = 0.0
        self._push_end = -1.0
        settle_in_stance(self.sim, "quadruped", np.random.default_rng(self.config.seed), self.config.perturbation)
        self.command = np.zeros(3)
        self._context = {"results": {}}
        self._start_x = float(self.sim.state().base_pos[0])

    def _walk_kwargs(self) -> dict:
        cfg = self.env_config
        return {} if cfg is None else {"pitch_limit": cfg.pitch_limit, "min_height": cfg.min_height}

    def _phase_step(self) -> None:
        phase = self.phase
        if phase == "reset":
            self._start()
            self.phase = "quad"
        elif phase == "quad":
            self.command = np.zeros(3)
            self._run_mode(Trot("trot", speed=0.0, distance=None, seconds=math.inf, chunk_s=self.config.chunk_s,
                                gait=self.config.gait))
            self.phase = "fallen"  # a trot ends only by a switch, or by a fall of the robot
        elif phase == "up":
            if not self._run_mode(StopTrot("stop", chunk_s=self.config.chunk_s))["success"]:
                # not still in time: on four feet it trots on (a new start), else it fell
                self.phase = "fallen" if self.sim.state().fallen else "quad"
                return
            self.phase = "walk" if self._run_mode(StandUp("to_biped"))["success"] else "fallen"
        elif phase == "walk":
            result = self._run_mode(Walk(self.walker, self.policy, "walk", self.config.walk_seconds, **self._walk_kwargs()))
            self.phase = "fallen" if not result["success"] else "down"
        elif phase == "down":
            ok = self._run_mode(Kneel("to_quad", self.policy))["success"]
            self.phase = "quad" if ok else "fallen"
        elif phase == "fallen":
            self._enter("fallen")
            self._context.pop("walker", None)
            while True:  # the physics runs on under the last commands until a start again
                self.sim.step(self.sim.ticks(self.config.chunk_s))
                self._sample()

    def run(self, tick: Callable[["PlaySession"], None]) -> dict:
        """Play until ``tick`` raises :class:`StopPlay` (the window closed, the time is up) or the
        action ``quit`` comes; the session's summary."""
        self._tick = tick
        wall0 = time.monotonic()
        self._start()
        try:
            while True:
                try:
                    self._phase_step()
                except _Switch as switch:
                    self._context["results"].setdefault(self.mode, {"success": True, "ended": "switched"})
                    self.phase = switch.phase
        except (_Quit, StopPlay):
            pass
        finally:
            self.sim.data.xfrc_applied[:] = 0.0
        state = self.sim.state()
        return {
            "config": asdict(self.config),
            "modes": [{"time": t, "mode": m} for t, m in self.modes],
            "keys": [{"time": t, "action": a} for t, a in self.handled],
            "ignored": [{"time": t, "action": a} for t, a in self.ignored],
            "pushes": self.pushes,
            "final_mode": self.mode,
            "distance_x": float(state.base_pos[0]) - self._start_x,
            "final_height": state.height,
            "sim_seconds": float(self.sim.time),
            "wall_seconds": time.monotonic() - wall0,
        }

    def overlay(self) -> tuple[str, str]:
        """The viewer's overlay text: (labels, values) columns."""
        state = self.sim.state()
        vx_body = float(state.base_rot[:, 0] @ state.base_vel)
        rows = [
            ("mode", f"{self.mode or self.phase}{'  (paused)' if self.paused else ''}"),
            ("time", f"{self.sim.time:.1f} s"),
            ("command", f"vx {self.command[0]:+.2f} m/s, yaw {self.command[2]:+.2f} rad/s"),
            ("measured", f"vx {vx_body:+.2f} m/s, height {state.height:.2f} m"),
            ("", ""),
            *KEY_HELP,
        ]
        return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)


class StopPlay(Exception):
    """Raised by a session's tick to end the session (the window closed, the time is up)."""


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class _ViewerTick:
    """Per chunk: end when the window closed or the time is up, wait for the wall clock (the
    real-time factor), and at most ``fps`` times a wall second refresh the overlay and the picture."""

    def __init__(self, viewer, config: PlayConfig, fps: float = 30.0):
        self.viewer, self.config, self.period = viewer, config, 1.0 / fps
        self.wall0 = time.monotonic()
        self.sim0 = None
        self.next_frame = 0.0

    def __call__(self, session: PlaySession) -> None:
        import mujoco

        now = time.monotonic()
        if not self.viewer.is_running() or (self.config.seconds is not None and now - self.wall0 >= self.config.seconds):
            raise StopPlay()
        if self.sim0 is None or session.paused:
            self.sim0, self.wall0_sim = session.sim.time, now
        elif self.config.realtime_factor > 0:
            ahead = (session.sim.time - self.sim0) / self.config.realtime_factor - (now - self.wall0_sim)
            if ahead > 0:
                time.sleep(ahead)
            elif ahead < -0.25:  # far behind (a slow machine): do not sprint to catch up
                self.sim0, self.wall0_sim = session.sim.time, now
        if session.paused:
            time.sleep(self.period)
        if time.monotonic() >= self.next_frame:
            labels, values = session.overlay()
            self.viewer.set_texts((mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, labels, values))
            self.viewer.sync()
            self.next_frame = time.monotonic() + self.period


def run_viewer(session: PlaySession) -> dict:
    """Play ``session`` in MuJoCo's passive viewer; RuntimeError(:func:`no_display`) without a display."""
    if not has_display():
        raise RuntimeError(no_display())
    import glfw

    if not glfw.init():  # checked here: the viewer's own thread would fail where we cannot see it
        raise RuntimeError(no_display(f"GLFW could not open {os.environ.get('DISPLAY')!r}"))
    import mujoco
    import mujoco.viewer

    sim = session.sim
    before = set(threading.enumerate())
    with mujoco.viewer.launch_passive(sim.model, sim.data, key_callback=session.key,
                                      show_left_ui=False, show_right_ui=False) as viewer:
        with viewer.lock():
            viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            viewer.cam.trackbodyid = sim.trunk_id
            viewer.cam.distance, viewer.cam.elevation, viewer.cam.azimuth = 1.8, -15.0, 120.0
        result = session.run(_ViewerTick(viewer, session.config))
    # the viewer's own thread ends its render loop and frees its window: wait for it, so that
    # GLFW's shutdown at exit does not race it
    for thread in set(threading.enumerate()) - before:
        thread.join(timeout=5.0)
    return result


def play(config: PlayConfig = PlayConfig(), policy_run=None, params_file=None, log=None, robot: str | None = None) -> dict:
    """``arrl play``: a run's policy (or a theta' file, or the robot's shipped default) in the live viewer."""

    if not has_display():  # before the walker loads
        raise RuntimeError(no_display())
    env_config, theta, policy, source = load_walker(policy_run, params_file, robot)
    sim = Simulator(env_config.robot_params, env_config.model_options)
    session = PlaySession(sim, walk_controller(env_config, theta), policy, env_config, config, log)
    return {"walker": source, **run_viewer(session)}
