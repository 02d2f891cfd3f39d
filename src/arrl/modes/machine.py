"""The multi-modal sequence as one small mode machine on one :class:`~arrl.model.interface.Robot`.

Each mode runs one controller of the stack until its goal or its limit: convex MPC trotting
(:class:`Trot`) and stopping (:class:`StopTrot`), the quadruped -> bipedal transition
(:class:`StandUp`), bipedal walking (:class:`Walk`, the :class:`~arrl.modes.walk.WalkController`
with a policy), and the graceful stop with the bipedal -> quadruped transition (:class:`Kneel`).
:class:`ModeMachine` owns the switching: it runs the modes in order, each from the state (and the
controller, through the shared ``context``) the previous one left, and ends the sequence at the
first mode that fails (``stop_on_failure``). Controllers only read and command the robot, so the
same sequence runs on the simulator, on a profiled simulator, and on any robot whose readings
carry the estimate the modes need (MPC and the transitions do; walking needs attitude and joints).

Default sequence (``arrl demo``): trot, stop, to_biped, walk, to_quad (graceful stop, kneel), trot_on;
with a schedule made for motion (``arrl demo --transition fast``) to_biped follows the trot with no
stop. ``context["transitions"]`` keeps each transition's whole result by its mode's name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion
from arrl.modes.transition import TransitionConfig, TransitionResult, biped_to_quad, quad_to_biped, robot_transition
from arrl.modes.walk import WalkController
from arrl.model.interface import Robot

Sample = Callable[[], None]  # called after every chunk of a mode (timeline, video)
Policy = Callable[[np.ndarray], np.ndarray]


def _estimate(robot: Robot):
    state = robot.read().estimate
    if state is None:
        raise ValueError("this mode needs the robot's full state estimate; the robot reports attitude and joints only")
    return state


def _ticks(robot: Robot, seconds: float) -> int:
    return max(1, int(round(seconds / robot.dt)))


def _brief(transition: TransitionResult) -> dict:
    d = transition.as_dict()
    return {k: d[k] for k in ("duration", "final_height", "pitch_error", "min_com_margin") if k in d}


@dataclass
class Trot:
    """Move on four legs under convex MPC (in ``gait``, a name of
    :data:`~arrl.controllers.mpc.gait.GAITS`) at ``speed`` until ``distance`` m (None: for
    ``seconds``) or ``seconds``."""

    name: str = "trot"
    speed: float = 0.4  # m/s
    distance: float | None = 1.0  # m to cover; None: trot for ``seconds``
    seconds: float = 8.0  # s: the time limit (with a distance) or the duration
    chunk_s: float = 0.02  # s between samples
    after: str | None = None  # a mode whose success this one's needs too (trotting on needs four legs)
    gait: str = "trot"
    # (s after the mode starts, gait): changes of gait in motion, each at its first safe phase
    gait_changes: tuple[tuple[float, str], ...] = ()

    def run(self, robot: Robot, context: dict, sample: Sample) -> dict:
        mpc = context["mpc"] = ConvexMPCLocomotion(robot, gait=self.gait)
        mpc.set_command(self.speed)
        chunk = _ticks(robot, self.chunk_s)
        state = _estimate(robot)
        start, x0, fell = state.time, float(state.base_pos[0]), False
        pending, gaits = sorted(self.gait_changes), [self.gait]
        while state.time - start < self.seconds and (self.distance is None or state.base_pos[0] - x0 < self.distance):
            if pending and state.time - start >= pending[0][0]:
                mpc.set_gait(pending.pop(0)[1])
            mpc.step(chunk)
            sample()
            if mpc.gait.name not in ("stand", gaits[-1]):
                gaits.append(mpc.gait.name)
            state = _estimate(robot)
            fell |= state.fallen
        moved = float(state.base_pos[0]) - x0
        if self.distance is None:
            before = context["results"].get(self.after, {}).get("success", True) if self.after else True
            return {"success": bool(not fell and before), "distance": moved, "gaits": gaits}
        return {"success": bool(moved >= self.distance and not state.fallen), "distance": moved,
                "seconds": state.time - start, "gaits": gaits}


@dataclass
class StopTrot:
    """Ramp the trot down and stand still on four feet (the MPC of the previous mode)."""

    name: str = "stop"
    timeout: float = 4.0  # s to settle
    chunk_s: float = 0.02

    def run(self, robot: Robot, context: dict, sample: Sample) -> dict:
        mpc: ConvexMPCLocomotion = context["mpc"]
        mpc.stop()
        chunk = _ticks(robot, self.chunk_s)
        start = _estimate(robot).time
        while _estimate(robot).time - start < self.timeout and not mpc.settled:
            mpc.step(chunk)
            sample()
        state = _estimate(robot)
        return {"success": bool(mpc.settled and not state.fallen), "seconds": state.time - start}


@dataclass
class StandUp:
    """Quadruped -> bipedal transition (paper section II)."""

    name: str = "to_biped"
    config: TransitionConfig | None = None  # None: the robot's

    def run(self, robot: Robot, context: dict, sample: Sample) -> dict:
        up = context.setdefault("transitions", {})[self.name] = quad_to_biped(
            robot, self.config, on_frame=lambda _robot: sample())
        return {"success": bool(up.success), **_brief(up)}


@dataclass
class Walk:
    """Bipedal walking for up to ``seconds``: the walking controller with ``policy`` (None: pi_theta'
    alone). A fall (|pitch - pitch at the start| past ``pitch_limit``, the torso below
    ``min_height``, or the physics gone) ends it. ``reward(state, x_start, action, limit_hit)``, if
    given, scores every step; the result's "return" sums it."""

    walker: WalkController
    policy: Policy | None = None
    name: str = "walk"
    seconds: float = 20.0
    pitch_limit: float = 0.65  # rad
    min_height: float = 0.2  # m
    reward: Callable | None = None

    def run(self, robot: Robot, context: dict, sample: Sample) -> dict:
        walker = self.walker
        context["walker"] = walker
        reading = robot.read()
        state = reading.estimate
        walker.start(float(reading.rpy[1]))
        pitch0, x0 = state.pitch, float(state.base_pos[0])
        steps, fell, total, worst = 0, False, 0.0, 0.0
        limit = int(round(self.seconds / walker.step_s))
        while steps < limit:
            targets, action = walker.step(reading, self._act(walker, reading))
            robot.send(walker.command(targets))
            steps += 1
            reading = robot.read()
            state = reading.estimate
            if self.reward is not None:
                total += self.reward(state, x0, action, walker.limit_hit)
            sample()
            worst = max(worst, abs(state.pitch - pitch0))
            if worst > self.pitch_limit or state.height < self.min_height or not state.finite:
                fell = True
                break
        context["walk_fell"] = fell
        result = {"success": not fell, "seconds": steps * walker.step_s, "distance": float(state.base_pos[0]) - x0,
                  "max_abs_pitch_error": worst}
        if self.reward is not None:
            result["return"] = total
        return result

    def _act(self, walker: WalkController, reading) -> np.ndarray:
        if self.policy is None:
            return np.zeros(8)
        return self.policy(walker.observation(reading))


@dataclass
class Kneel:
    """The walking controller's graceful stop (skipped after a fall), then bipedal -> quadruped."""

    name: str = "to_quad"
    policy: Policy | None = None  # the walking policy, whose residual fades with the stop
    config: TransitionConfig | None = None  # None: the robot's

    def run(self, robot: Robot, context: dict, sample: Sample) -> dict:
        config = self.config or robot_transition(robot.params)
        walker: WalkController | None = context.get("walker")
        targets = None
        start = _estimate(robot).time
        if walker is not None and walker.targets is not None:
            targets = walker.targets[-1]
            if not context.get("walk_fell"):
                walker.request_stop(config.walk_stop_s)
                reading = robot.read()
                while not walker.stopped:
                    action = np.zeros(8) if self.policy is None else self.policy(walker.observation(reading))
                    step_targets, _ = walker.step(reading, action)
                    robot.send(walker.command(step_targets))
                    sample()
                    reading = robot.read()
                targets = walker.targets[-1]
        stopped = _estimate(robot).time
        down = context.setdefault("transitions", {})[self.name] = biped_to_quad(
            robot, config, start_targets=targets, on_frame=lambda _robot: sample())
        # duration: the transition's; seconds: the walking controller's graceful stop too
        return {"success": bool(down.success), **_brief(down), "walk_stop_seconds": stopped - start,
                "seconds": stopped - start + down.duration}


@dataclass
class ModeResult:
    name: str
    success: bool
    figures: dict


class ModeMachine:
    """Runs modes one after another on ``robot``; ``on_mode(name)`` hears each switch, ``sample()``
    runs after every chunk of every mode, ``log(line)`` hears each mode's result as it ends."""

    def __init__(self, robot: Robot, modes: list, stop_on_failure: bool = False,
                 on_mode: Callable[[str], None] | None = None, sample: Sample | None = None,
                 log: Callable[[str], None] | None = None):
        names = [m.name for m in modes]
        if len(set(names)) != len(names):
            raise ValueError(f"mode names must differ, got {names}")
        self.robot, self.modes, self.stop_on_failure = robot, list(modes), stop_on_failure
        self._on_mode, self._sample, self._log = on_mode, sample or (lambda: None), log
        self.context: dict = {}
        self.mode: str | None = None

    def run(self) -> dict[str, dict]:
        """Every mode's result ({"success": ..., figures}), in order."""
        results: dict[str, dict] = {}
        self.context["results"] = results
        for mode in self.modes:
            self.mode = mode.name
            if self._on_mode is not None:
                self._on_mode(mode.name)
            result = mode.run(self.robot, self.context, self._sample)
            results[mode.name] = result
            if self._log is not None:
                figures = ", ".join(f"{k} {v:.3g}" for k, v in result.items() if isinstance(v, float) and math.isfinite(v))
                self._log(f"{mode.name}: {'ok' if result['success'] else 'FAILED'} ({figures})")
            if not result["success"] and self.stop_on_failure:
                break
        self.mode = None
        return results
