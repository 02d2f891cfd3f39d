"""The four-legged gait set (Cheetah-Software's offset/duration gaits) under convex MPC: the table,
the safe phase of a change in motion, a run through trot, bound, gallop and back, the per-gait limits."""

import subprocess
import sys

import numpy as np
import pytest

from arrl import limits
from arrl.controllers.mpc.gait import GAITS, STAND, TROT, Gait, gait_named
from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion, LocomotionConfig
from arrl.experiments.trot import TrotConfig, run_trot, speed_envelope
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance


def test_the_set_is_cheetah_softwares_in_tenths_of_the_cycle():
    # ConvexMPCLocomotion.cpp: (offsets, durations) in segments of a 10-segment cycle, legs FR, FL, HR, HL
    expected = {"trot": ((0, 5, 5, 0), 5), "flying_trot": ((0, 5, 5, 0), 4), "bound": ((5, 5, 0, 0), 4),
                "pronk": ((0, 0, 0, 0), 4), "pace": ((5, 0, 5, 0), 5), "gallop": ((0, 2, 7, 9), 4),
                "walk": ((0, 3, 5, 8), 5), "fast_trot": ((0, 5, 5, 0), 5)}  # the trot at a shorter cycle
    assert set(GAITS) == set(expected) == set(limits.QUAD_GAIT_VX)
    for name, (offsets, duration) in expected.items():
        assert GAITS[name].offsets == tuple(o / 10 for o in offsets) and GAITS[name].duty == duration / 10
    assert GAITS["trot"] is TROT and gait_named(TROT) is TROT
    with pytest.raises(ValueError, match="unknown gait 'canter'; known: trot"):
        gait_named("canter")
    with pytest.raises(ValueError, match="period_steps"):
        Gait("x", (0, 0, 0, 0), 0.5, period_steps=1)


def test_each_gaits_contact_pattern_is_what_its_name_says():
    def stance_sets(gait, n=120):
        return {tuple(np.flatnonzero(c)) for c in gait.contact(np.arange(n) / n)}

    assert stance_sets(GAITS["trot"]) == {(0, 3), (1, 2)}  # diagonal pairs
    assert stance_sets(GAITS["pace"]) == {(0, 2), (1, 3)}  # lateral pairs: FR + HR, FL + HL
    assert stance_sets(GAITS["bound"]) == {(0, 1), (2, 3), ()}  # front pair, hind pair, flights
    assert stance_sets(GAITS["pronk"]) == {(0, 1, 2, 3), ()}
    assert () in stance_sets(GAITS["flying_trot"]) and () not in stance_sets(GAITS["trot"])
    assert all(len(s) >= 1 for s in stance_sets(GAITS["walk"]))


def _controller(gait="trot"):
    sim = Simulator()
    settle_in_stance(sim, "quadruped", np.random.default_rng(0), 0.0)
    return ConvexMPCLocomotion(sim, gait=gait)


def test_a_gait_change_never_plans_a_foot_in_mid_air_on_the_ground_nor_drops_support():
    mpc = _controller()
    mpc.gait, mpc.moving_gait = TROT, TROT
    for new in (g for g in GAITS.values() if g is not TROT):
        steps = new.period_steps or mpc.config.gait_period_steps
        for tick in range(0, mpc.period_ticks, mpc.config.ticks_per_mpc):
            mpc._gait_tick = tick
            mpc._contact = TROT.contact((tick - 1) % mpc.period_ticks / mpc.period_ticks)  # the tick before
            k = mpc._swap_phase(new)
            if k is None:
                continue
            old_progress = TROT.swing_progress(mpc.phase)
            contact = new.contact(k / steps)
            mid_air = ~mpc._contact & (old_progress > 1e-9) & (old_progress < 0.7)
            assert not np.any(contact & mid_air), (new.name, tick, k)
            assert contact.sum() >= min(2, mpc._contact.sum()), (new.name, tick, k)


def test_set_gait_waits_for_a_safe_phase_and_refuses_stand():
    mpc = _controller("bound")
    with pytest.raises(ValueError, match="stop"):
        mpc.set_gait(STAND)
    mpc.set_gait("gallop")  # standing: the next start uses it
    assert mpc.moving_gait.name == "gallop" and mpc._requested_gait is None


def test_trot_bound_gallop_and_trot_again_in_one_run_without_a_fall():
    result = run_trot(TrotConfig(gait="trot", vx=1.0, seconds=12.0, seed=3, transient=2.0,
                                 gait_changes=((3.0, "bound"), (6.0, "gallop"), (9.0, "trot"))))
    assert not result["fell"]
    assert [g["gait"] for g in result["gaits"]] == ["trot", "bound", "gallop", "trot"]
    times = [g["time"] for g in result["gaits"]]
    assert all(0 <= times[i + 1] - (3.5 + 3 * i) < 0.5 for i in range(3))  # each within a cycle of its request
    assert result["mean_velocity_body"][0] == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("gait", ["bound", "gallop", "walk"])
def test_a_gait_tracks_one_metre_per_second(gait):
    result = speed_envelope(gait, [1.0], seconds=4.0)
    row = result["rows"][0]
    assert row["tracked"] and not row["fell"] and result["top_forward"] == 1.0
    assert row["solve_ms_p99"] >= row["solve_ms_median"] > 0


def test_the_cli_takes_a_gait_and_refuses_a_speed_beyond_its_limits():
    def run(*args):
        return subprocess.run([sys.executable, "-m", "arrl.cli.main", "trot", *args], capture_output=True,
                              text=True, timeout=300)

    done = run("--gait", "bound", "--vx", "-0.5", "--seconds", "1")
    assert done.returncode == 2 and "vx of the bound on the mini_cheetah must be in [0, 2] m/s" in done.stderr
    done = run("--gait", "trot", "--vx", "3.0", "--seconds", "1")  # the refusal names the gait that takes it
    assert done.returncode == 2 and done.stderr.strip().endswith("(gaits that take it: fast_trot)"), done.stderr
    done = run("--gait-change", "soon:bound")
    assert done.returncode == 2 and "T:GAIT" in done.stderr
    done = run("--gait", "pronk", "--vx", "0.5", "--seconds", "1.5", "--json")
    assert done.returncode == 0 and '"gait": "pronk"' in done.stdout


@pytest.mark.parametrize("gait", ["bound", "pace"])
def test_every_gait_stops_and_stands_still_and_starts_again_in_its_own_gait(gait):
    mpc = _controller(gait)
    sim = mpc.robot
    mpc.set_command(0.4)
    mpc.step(sim.ticks(2.0))
    assert mpc.gait.name == gait
    mpc.stop()
    start = sim.time
    while sim.time - start < 4.0 and not mpc.settled:
        mpc.step(10)
    assert mpc.settled and not sim.state().fallen, f"{gait}: not still after {sim.time - start:.1f} s"
    assert sim.time - start < 2.0  # through its stop_via gait (bound: gallop, pace: trot)
    mpc.set_command(0.4)
    mpc.step(sim.ticks(1.0))
    assert mpc.gait.name == gait


@pytest.mark.parametrize("profile", ["sensor_lag", "real_robot"])
def test_a_stop_settles_under_a_noisy_gyro(profile):
    from arrl.sim.sim_robot import SimRobot

    robot = SimRobot(profile=profile)
    robot.new_episode(np.random.default_rng(0))
    settle_in_stance(robot.sim, "quadruped", np.random.default_rng(0), 0.03)
    mpc = ConvexMPCLocomotion(robot)
    mpc.set_command(0.4)
    mpc.step(robot.sim.ticks(2.0))
    mpc.stop()
    start, rates = robot.sim.time, []
    while robot.sim.time - start < 4.0 and not mpc.settled:
        mpc.step(10)
        rates.append(robot.read().estimate.omega_world[2])
    # the gyro's noise alone keeps |yaw rate| above the 0.1 rad/s test sample by sample
    assert np.std(rates[-20:]) > 0.05
    assert mpc.settled and robot.sim.time - start < 1.5


def test_a_gaits_own_settings_apply_to_it_alone_and_keep_the_mpc_clock():
    config = LocomotionConfig(gait_settings={"fast_trot": {"swing_height": 0.12, "mpc": {"f_max": 130.0}}})
    assert config.for_gait("trot") is config and config.for_gait("stand") is config
    fast = config.for_gait("fast_trot")
    assert (fast.swing_height, fast.mpc.f_max, fast.mpc.mu) == (0.12, 130.0, config.mpc.mu)
    assert fast.ticks_per_mpc == config.ticks_per_mpc and fast.gait_settings == {}
    for settings, message in (({"canter": {}}, "unknown gait 'canter'"),
                              ({"fast_trot": {"ticks_per_mpc": 10}}, "ticks_per_mpc cannot change"),
                              ({"fast_trot": {"swing_hieght": 0.1}}, "swing_hieght"),
                              ({"fast_trot": {"mpc": {"horizon": 0}}}, "horizon must be >= 1")):
        with pytest.raises(ValueError, match=message):
            LocomotionConfig(gait_settings=settings)


def test_the_controller_runs_each_gait_with_its_settings():
    mpc = _controller()
    mpc.set_command(1.0, 0.0, 0.0)
    mpc.step(mpc.robot.ticks(1.0))
    trot_mpc = mpc.mpc
    mpc.set_gait("fast_trot")
    mpc.step(500)
    assert mpc.gait.name == "fast_trot" and mpc.config.swing_height == mpc._robot_config.for_gait("fast_trot").swing_height
    assert mpc.mpc is not trot_mpc and mpc.mpc.config == mpc.config.mpc  # its own weights
    mpc.set_gait("trot")
    mpc.step(500)
    assert mpc.gait.name == "trot" and mpc.mpc is trot_mpc and mpc.config is mpc._robot_config


@pytest.mark.parametrize("vx", [3.0, 3.7])
def test_the_fast_trot_holds_its_top_speed_for_ten_seconds(vx):
    """The top speed (docs/limits.md): 3.0 m/s and the hardware's 3.7 m/s on the nominal robot for
    10 s, tracked within 10 %."""
    result = run_trot(TrotConfig(gait="fast_trot", vx=vx, seconds=10.0, seed=0))
    assert not result["fell"] and result["trot_seconds"] == pytest.approx(10.0)
    assert result["mean_velocity_body"][0] == pytest.approx(vx, rel=0.1)
    assert result["stick_contact_fraction"] == 0.0
