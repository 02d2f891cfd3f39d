"""The LCM bridge over LCM's in-process ``memq://`` bus, against a peer that plays the robot:
Cheetah-Software's message layout, 50 Hz, damping within one control period, limits on every message."""

import threading
import time

import numpy as np
import pytest

lcm = pytest.importorskip("lcm")

from arrl.deploy import DeployController, SafetyConfig, load_export  # noqa: E402
from arrl.deploy.lcm_bridge import COMMAND_CHANNEL, LcmBridgeConfig, LcmRobot  # noqa: E402
from arrl.deploy.lcm_types import leg_control_command_lcmt, leg_control_data_lcmt, state_estimator_lcmt  # noqa: E402
from arrl.deploy.loop import run_realtime  # noqa: E402
from arrl.model.attitude import quat_from_rpy  # noqa: E402
from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH  # noqa: E402


PERIOD = 0.02
JOINT_LIMITS = MINI_CHEETAH.joint_ranges
TORQUE_LIMITS = MINI_CHEETAH.torque_limits


class RobotPeer:
    """Plays the robot on the bus: publishes leg data and the state estimate at 500 Hz from its
    own thread, records every command with its arrival time and the last state it had sent."""

    def __init__(self, lc, stance, rng_seed=0):
        self.lc = lc
        self.stance = np.asarray(stance, float)
        self.rng = np.random.default_rng(rng_seed)
        self.commands = []  # (arrival time, decoded message, q and qd the peer last published)
        self.published = []  # (time, q, qd) of every leg-data message sent
        self.pitch = 1.27
        self.silent = False
        self.mode = "nominal"  # or "fuzz"
        self.repeat = None
        self._q, self._qd = self.stance.copy(), np.zeros(12)
        self._lock = threading.Lock()
        self._sub = lc.subscribe(COMMAND_CHANNEL, self._on_command)
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()
        return self

    def _on_command(self, channel, data):
        msg = leg_control_command_lcmt.decode(data)
        with self._lock:
            self.commands.append((time.monotonic(), msg, self._q.copy(), self._qd.copy()))

    def _state(self):
        rng = self.rng
        q = self.stance + 0.002 * rng.standard_normal(12)
        qd = 0.01 * rng.standard_normal(12)
        rpy = np.array([0.0, self.pitch, 0.0]) + 0.001 * rng.standard_normal(3)
        omega = 0.01 * rng.standard_normal(3)
        if self.mode == "fuzz":
            self._count = getattr(self, "_count", 0) + 1
            if self._count % 25 == 1:  # a new 50 ms block: mostly plausible, sometimes adversarial
                self._kind = rng.choice(5, p=[0.3, 0.4, 0.1, 0.1, 0.1]) - 1
            kind = self._kind
            if kind == 0:  # random but plausible
                q = rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])
                qd = rng.uniform(-20, 20, 12)
                rpy = rng.uniform([-0.5, 0.8, -0.5], [0.5, 1.7, 0.5])
                omega = rng.uniform(-5, 5, 3)
            elif kind == 1:  # NaN anywhere
                q[rng.integers(12)] = np.nan
                if rng.random() < 0.5:
                    omega[rng.integers(3)] = np.nan
            elif kind == 2:  # huge angles and rates
                q = q + rng.choice([-1, 1], 12) * rng.uniform(0, 1e6, 12)
                rpy = rpy + rng.uniform(-1e3, 1e3, 3)
                qd = rng.uniform(-1e5, 1e5, 12)
            elif kind == 3:  # a stale state: the same bytes again
                return None
        return q, qd, rpy, omega

    def _publish(self, q, qd, rpy, omega):
        data = leg_control_data_lcmt()
        data.q, data.qd = [float(v) for v in q], [float(v) for v in qd]
        state = state_estimator_lcmt()
        state.quat = [float(v) for v in (quat_from_rpy(*rpy) if np.all(np.isfinite(rpy)) else [np.nan] * 4)]
        state.rpy = [float(v) for v in rpy]
        state.omegaWorld = [float(v) for v in omega]
        with self._lock:
            self._q, self._qd = np.asarray(q, float), np.asarray(qd, float)
            self.published.append((time.monotonic(), self._q, self._qd))
        self.repeat = (data.encode(), state.encode())
        self.lc.publish("leg_control_data", self.repeat[0])
        self.lc.publish("state_estimator", self.repeat[1])

    def _run(self):
        next_t = time.monotonic()
        while self._running:
            if not self.silent:
                state = self._state()
                if state is None and self.repeat is not None:
                    self.lc.publish("leg_control_data", self.repeat[0])
                    self.lc.publish("state_estimator", self.repeat[1])
                elif state is not None:
                    self._publish(*state)
            next_t += 0.002
            time.sleep(max(0.0, next_t - time.monotonic()))

    def stop(self):
        self._running = False
        self._thread.join(timeout=1)
        self.lc.unsubscribe(self._sub)


def _setup(exported, **safety):
    export = load_export(exported[1])
    controller = DeployController(export.spec, export.policy, None, SafetyConfig(**{"time_limit_s": 2.0, **safety}))
    lc = lcm.LCM("memq://")
    peer = RobotPeer(lc, controller.walker.stance_targets())
    robot = LcmRobot(controller.limits, LcmBridgeConfig(url="memq://", control_period=PERIOD), lc=lc)
    peer.start()
    return controller, robot, peer


def _run_in_thread(controller, robot, **kwargs):
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault("result", run_realtime(controller, robot, **kwargs)),
                              daemon=True)
    thread.start()
    return thread, box


def _is_damping(msg) -> bool:
    return all(v == 0 for v in msg.kp_joint) and all(v == 0 for v in msg.tau_ff) and all(v > 0 for v in msg.kd_joint)


@pytest.mark.realtime
def test_commands_at_50_hz_in_cheetah_softwares_layout(exported):
    controller, robot, peer = _setup(exported, time_limit_s=2.0)
    result = run_realtime(controller, robot)
    peer.stop()
    walking = [(t, m) for t, m, _, _ in peer.commands if not _is_damping(m)]
    assert result.ended == "stopped" and len(walking) >= 140  # 2 s + the 2 s graceful stop
    times = np.array([t for t, _ in walking])
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert 50 * 0.95 <= rate <= 50 * 1.05
    assert np.median(np.diff(times)) == pytest.approx(PERIOD, rel=0.05)
    msg = walking[10][1]
    assert len(msg.q_des) == len(msg.kp_joint) == len(msg.kd_joint) == len(msg.tau_ff) == 12
    assert msg.kp_joint == pytest.approx([80.0] * 12) and all(v == 0 for v in msg.p_des + msg.kp_cartesian)
    assert _is_damping(peer.commands[-1][1])  # the run ends in damping


def _latency_of_damping(peer, since: float) -> float:
    return next(t for t, m, _, _ in peer.commands if t >= since and _is_damping(m)) - since


def _walking_then(exported, trigger, safety=None):
    controller, robot, peer = _setup(exported, **(safety or {"time_limit_s": None}))
    thread, box = _run_in_thread(controller, robot)
    time.sleep(0.5)
    t0 = time.monotonic()
    trigger(controller, robot, peer)
    thread.join(timeout=3)
    peer.stop()
    before = [m for t, m, _, _ in peer.commands if t < t0]
    after = [m for t, m, _, _ in peer.commands if t >= t0]
    return box["result"], before, after, t0, peer


@pytest.mark.realtime
@pytest.mark.parametrize("trigger, reason", [
    (lambda c, r, p: setattr(p, "pitch", 1.27 + 0.7), "e_pitch"),
    (lambda c, r, p: r.emergency_stop(), "emergency stop"),
])
def test_damping_within_one_period_on_pitch_error_and_stop_request(exported, trigger, reason):
    # A silence longer than a scheduler stall on a loaded 2-core machine: only the trigger faults.
    result, before, after, t0, peer = _walking_then(exported, trigger, {"time_limit_s": None, "silence_timeout_s": 0.5})
    assert before and not any(_is_damping(m) for m in before[1:]), f"damping before the trigger: {result.reason}"
    latency = _latency_of_damping(peer, t0)
    assert latency < PERIOD, f"damping {latency * 1000:.1f} ms after the trigger"
    first_damping = next(i for i, m in enumerate(after) if _is_damping(m))
    assert all(_is_damping(m) for m in after[first_damping:])  # nothing but damping once it started
    assert result.ended == "fault" and reason in result.reason


@pytest.mark.realtime
def test_damping_within_one_period_of_100_ms_silence(exported):
    result, before, after, t0, peer = _walking_then(exported, lambda c, r, p: setattr(p, "silent", True))
    last = max(t for t, _, _ in peer.published)  # the peer's last message, just before it fell silent
    latency = _latency_of_damping(peer, last)
    assert 0.1 <= latency < 0.1 + PERIOD, f"damping {latency * 1000:.1f} ms after the peer fell silent"
    assert result.ended == "fault" and "no fresh state" in result.reason


def _check_limits(peer, sent) -> int:
    """Every command on the bus inside the joint and torque limits: finite, q_des in the hard joint
    ranges, gains >= 0, |tau_ff| within the torque limits; and every PD command within the torque
    limits at the reading it answered (``sent``: the bridge's (reading, first q_des) pairs, matched
    to the bus messages in order). Returns the messages checked."""
    checked = 0
    pd_messages = []
    for _, msg, _, _ in peer.commands:
        q_des, kp, kd = np.array(msg.q_des), np.array(msg.kp_joint), np.array(msg.kd_joint)
        tau_ff, qd_des = np.array(msg.tau_ff), np.array(msg.qd_des)
        assert np.all(np.isfinite(np.concatenate([q_des, kp, kd, tau_ff, qd_des])))
        assert np.all(q_des >= JOINT_LIMITS[:, 0] - 1e-6) and np.all(q_des <= JOINT_LIMITS[:, 1] + 1e-6)
        assert np.all(kp >= 0) and np.all(kd >= 0) and np.all(np.abs(tau_ff) <= TORQUE_LIMITS)
        if np.any(kp > 0):
            pd_messages.append((q_des, kp, kd, qd_des, tau_ff))
        checked += 1
    assert len(pd_messages) == len(sent)
    for (q_des, kp, kd, qd_des, tau_ff), (reading, first) in zip(pd_messages, sent):
        assert np.allclose(q_des, first, atol=1e-5)  # the message is the command the bridge sent
        torque = kp * (q_des - reading.q) + kd * (qd_des - reading.qd) + tau_ff
        assert np.all(np.abs(torque) <= TORQUE_LIMITS + 1e-3)
    return checked


def _record_sends(robot, sent) -> None:
    """Log (reading, first q_des) of every PD command the bridge puts on the bus."""
    read, send = robot.read, robot.send
    last = threading.local()  # the receive thread's guard reads too: keep each thread's own last reading

    def reading():
        last.reading = read()
        return last.reading

    def sending(command):
        with robot._lock:  # the bridge's own lock: a guard's damping cannot slip in between
            pd = robot.fault is None and not command.damping
            send(command)
            if pd:
                sent.append((last.reading, command.first.copy()))

    robot.read, robot.send = reading, sending


def _fuzz(exported, seconds: float) -> tuple[int, int]:
    """Sessions against a peer feeding random and adversarial states until ``seconds`` have passed:
    each fault ends a session in damping and a new controller starts. Returns (commands, sessions)."""
    export = load_export(exported[1])
    lc = lcm.LCM("memq://")
    stance = DeployController(export.spec, export.policy).walker.stance_targets()
    peer = RobotPeer(lc, stance, rng_seed=1)
    peer.mode = "fuzz"
    peer.start()
    end, sessions, sent = time.monotonic() + seconds, 0, []
    while time.monotonic() < end:
        controller = DeployController(export.spec, export.policy, None, SafetyConfig(time_limit_s=min(2.0, end - time.monotonic() + 0.05)))
        robot = LcmRobot(controller.limits, LcmBridgeConfig(url="memq://", control_period=PERIOD), lc=lc)
        _record_sends(robot, sent)
        try:
            run_realtime(controller, robot, start_timeout_s=2.0)
        except ValueError:
            pass  # no plausible state to start from within the timeout: nothing was sent
        sessions += 1
    # the bridge's receive thread dispatched the bus to the peer and is gone: hand the peer what a
    # loaded machine left queued, so every message sent is checked
    while lc.handle_timeout(50) > 0:
        pass
    peer.stop()
    return _check_limits(peer, sent), sessions


def test_never_outside_the_limits_against_adversarial_states(exported):
    checked, sessions = _fuzz(exported, seconds=4.0)
    assert checked >= 100 and sessions >= 2


@pytest.mark.slow
def test_never_outside_the_limits_over_60_s(exported):
    checked, sessions = _fuzz(exported, seconds=60.0)
    assert checked >= 2500


def test_deploy_cli_over_lcm_refuses_to_start_without_a_robot(exported, capsys):
    from arrl.cli.main import main

    assert main(["deploy", str(exported[1]), "--target", "lcm", "--lcm-url", "memq://", "--seconds", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no plausible, fresh robot state" in err and "nothing was sent" in err


def test_readings_carry_the_state_estimators_full_state_for_convex_mpc():
    """Cheetah-Software's state estimate and the leg kinematics give the bridge's readings the
    estimate convex MPC runs on: position, velocity, attitude, rates, feet (no contacts)."""
    from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion
    from arrl.model.interface import CommandLimits
    from arrl.sim.simulator import Simulator
    from arrl.sim.stance import settle_in_stance

    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.05, heading=0.7)
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)  # poses, feet and bias of this very qpos (a step leaves them a tick behind)
    true = sim.state()
    lc = lcm.LCM("memq://")
    limits = CommandLimits(JOINT_LIMITS, TORQUE_LIMITS)
    robot = LcmRobot(limits, LcmBridgeConfig(url="memq://", control_period=PERIOD), lc=lc)
    try:
        data, state = leg_control_data_lcmt(), state_estimator_lcmt()
        data.q, data.qd, data.tau_est = true.q.tolist(), true.qd.tolist(), true.tau.tolist()
        state.p, state.vWorld, state.quat = true.base_pos.tolist(), true.base_vel.tolist(), true.base_quat.tolist()
        state.omegaBody, state.omegaWorld, state.rpy = true.omega_body.tolist(), true.omega_world.tolist(), true.rpy.tolist()
        lc.publish("leg_control_data", data.encode())
        lc.publish("state_estimator", state.encode())
        deadline = time.monotonic() + 5.0
        while robot.read() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        estimate = robot.read().estimate
        for name in ("base_pos", "base_vel", "base_rot", "rpy", "omega_body", "q"):
            np.testing.assert_allclose(getattr(estimate, name), getattr(true, name), atol=1e-5, err_msg=name)
        np.testing.assert_allclose(estimate.foot_pos, true.foot_pos, atol=1e-5)  # the kinematics' feet are MuJoCo's
        assert estimate.foot_contact is None and estimate.bias_torque is None and estimate.finite
        mpc = ConvexMPCLocomotion(robot)  # runs on it: its own model gives the legs' bias torques
        command = mpc._command_legs(estimate)
        assert command.q_des.shape == (1, 12) and np.all(np.isfinite(command.tau_ff))
        np.testing.assert_allclose(mpc._bias_torques(estimate).ravel(), true.bias_torque, atol=1e-3)
    finally:
        robot.close()
