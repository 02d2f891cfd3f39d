"""Hold a stance under the joint PD alone: the first check that model and actuation are sane."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from arrl import limits
from arrl.model.params import JOINT_NAMES
from arrl.model.poses import STANCES, stance
from arrl.robots import DEFAULT_ROBOT, robot_params
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance


@dataclass(frozen=True)
class StandConfig:
    """Options of ``arrl stand``."""

    mode: str = "quadruped"  # "quadruped" or "biped"
    robot: str = DEFAULT_ROBOT  # a name of arrl/robots/, or a robot folder's path
    seconds: float = 10.0  # simulated time to hold the stance
    seed: int = 0  # seeds the initial joint perturbation
    perturbation: float = 0.05  # rad, uniform +- on every initial joint angle (targets stay nominal)
    drop: float = 0.005  # m, start this far above the floor so the robot settles onto it

    def __post_init__(self):
        robot_params(self.robot)
        if self.mode not in STANCES:
            raise ValueError(f"unknown mode {self.mode!r}; choose from {', '.join(STANCES)}")
        limits.SIM_SECONDS.check("seconds", self.seconds)
        limits.PERTURBATION.check("perturbation", self.perturbation)


def run_stand(config: StandConfig = StandConfig(), sim: Simulator | None = None) -> dict:
    """Settle into the stance from a perturbed start and hold it; report how well it held."""
    sim = sim or Simulator(robot_params(config.robot))
    pose = stance(config.mode, sim.params)
    settle_in_stance(sim, pose, np.random.default_rng(config.seed), config.perturbation, settle_s=0.0, drop=config.drop)
    n_ticks = sim.ticks(config.seconds)
    chunk = sim.ticks(0.02)
    max_roll = max_pitch_error = 0.0
    fell = False
    for _ in range(0, n_ticks, chunk):
        sim.step(chunk, track_torque=True)
        sim.check_stable()
        state = sim.state()
        if sim.time > 0.5:  # after the initial settle
            max_roll = max(max_roll, abs(state.roll))
            max_pitch_error = max(max_pitch_error, abs(state.pitch - pose.pitch))
        fell |= state.fallen or not state.finite
    state = sim.state()
    return {
        "config": asdict(config),
        "height": state.height,
        "target_height": float(pose.base_pos[2]),
        "roll": state.roll,
        "pitch": state.pitch,
        "target_pitch": pose.pitch,
        "max_abs_roll": max_roll,
        "max_abs_pitch_error": max_pitch_error,
        "fell": bool(fell),
        "feet_in_contact": state.foot_contact.tolist(),
        "sticks_in_contact": state.stick_contact.tolist(),
        "max_abs_tau": dict(zip(JOINT_NAMES, sim.max_abs_tau.tolist())),
        "torque_limits": dict(zip(JOINT_NAMES, sim.torque_limits.tolist())),
        "torque_within_limits": bool(np.all(sim.max_abs_tau <= sim.torque_limits + 1e-9)),
    }
