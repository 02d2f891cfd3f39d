"""The MuJoCo simulator as a :class:`~arrl.model.interface.Robot`, under any reality-gap profile.

:class:`SimulatedRobot` starts each episode exactly as the training env does (the same profile
draw, spawn in the bipedal stance and settle, from the same seed: it calls the env's own reset)
and then lets the runtime drive the env's :class:`~arrl.sim.sim_robot.SimRobot` alone: the
runtime's controller, not the env's, makes every command. Each step is scored with the env's
reward (paper eq. 3) and fall criterion, so a deployed episode and a training episode give the
same numbers. Importing this module pulls in MuJoCo and gymnasium, not torch.
"""

from __future__ import annotations

import numpy as np

from arrl.model.interface import LegCommand, RobotReading
from arrl.deploy.spec import DeploySpec
from arrl.envs.bipedal import BipedalWalkConfig, BipedalWalkEnv


class SimulatedRobot:
    """The simulated robot of an export's env on ``profile`` (None: the profile it was trained on)."""

    def __init__(self, spec: DeploySpec, profile: str | None = None, max_steps: int | None = None):
        env_kwargs = dict(spec.env)
        env_kwargs.pop("progressive_starts", None)  # a training option: here the runtime's schedule rules
        if max_steps is not None:
            env_kwargs["max_steps"] = int(max_steps)
        config = BipedalWalkConfig(robot=spec.robot, gait=spec.gait, base_controller=spec.base_controller,
                                   residual_scale=spec.residual_scale, residual_form=spec.residual_form,
                                   profile=spec.trained_profile if profile is None else profile, **env_kwargs)
        self.env = BipedalWalkEnv(config)
        if abs(self.env.sim.dt - spec.physics_dt) > 1e-12 or self.env.ticks_per_step != spec.ticks_per_step:
            self.env.close()
            raise ValueError(f"deploy.json: physics_dt {spec.physics_dt:g} s, {spec.ticks_per_step} ticks per step; the "
                             f"simulator ticks {self.env.sim.dt:g} s, {self.env.ticks_per_step} per step")
        if spec.base_controller:
            self.env.set_theta(spec.theta)
        self.spec = spec
        self.robot = self.env.robot
        self.control_period = spec.policy_dt
        self.max_steps = config.max_steps
        self._state = None
        self.true = None
        self.steps = 0

    @property
    def profile(self) -> str:
        return self.env.config.profile

    def reset(self, seed: int | None = None) -> None:
        """A new episode, as the env's reset with ``seed`` starts it."""
        self.env.reset(seed=seed)
        self._state = self.env.sensor_state
        self.true = self.robot.true_state()
        self._x0 = float(self.true.base_pos[0])
        self.steps = 0

    def read(self) -> RobotReading:
        s = self._state
        return RobotReading(time=self.steps * self.control_period, rpy=s.rpy, omega_world=s.omega_world, q=s.q, qd=s.qd)

    def send(self, command: LegCommand) -> None:
        """Play the command's rows, one per physics tick, on the profiled robot."""
        self.robot.send(command)
        self.steps += 1
        self.true = self.robot.true_state()
        self._state = self.robot.read_state(self.true)

    def score(self, executed_action: np.ndarray, limit_hit: bool) -> tuple[float, dict]:
        """The training reward of the step just sent, and its terms."""
        terms = self.env.reward_terms(self.true, executed_action, limit_hit)
        return float(sum(terms.values())), terms

    @property
    def fell(self) -> bool:
        return self.env.has_fallen(self.true)

    @property
    def ground_friction(self) -> float:
        """This episode's floor friction (the profile's draw)."""
        return self.robot.ground_friction

    @property
    def distance(self) -> float:
        """m, the torso's x from the episode start."""
        return float(self.true.base_pos[0]) - self._x0

    def close(self) -> None:
        self.env.close()
