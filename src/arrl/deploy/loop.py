"""The 50 Hz control loop: read, check, compute, clip, send; on the simulator or in real time.

- :func:`run_episode`: one episode on a :class:`~arrl.deploy.sim.SimulatedRobot`, as fast as the
  simulator goes, scored with the training reward. Its result has :func:`arrl.envs.episodes.run_episode`'s
  fields (return, distance, steps, fell, terms) plus how it ended, so episodes of the deployed
  runtime and of training are summarised alike.
- :func:`run_realtime`: a robot that lives in wall-clock time (the LCM bridge). Commands leave at
  fixed deadlines ``start + k * period`` (a late tick is not made up by a burst), and the robot's
  guard calls :meth:`DeployController.check` on every reading it receives, so a fault sends damping
  before the next tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from arrl.deploy.controller import DeployController


def _ended(controller: DeployController) -> str:
    if controller.fault is not None:
        return "fault"
    return "stopped" if controller.schedule.stopped else "running"


def run_episode(controller: DeployController, robot, seed: int | None = None, max_steps: int | None = None,
                on_step: Callable | None = None) -> dict:
    """One simulated episode from ``robot.reset(seed)`` until a fall, the robot's episode length,
    ``max_steps``, or the controller is done (graceful stop over, or a fault: counted as a fall)."""
    robot.reset(seed)
    reading = robot.read()
    controller.start(reading)
    limit = robot.max_steps if max_steps is None else min(max_steps, robot.max_steps)
    total, steps, terms, clipped = 0.0, 0, {}, 0
    fell = False
    while steps < limit:
        command, info = controller.step(reading)
        robot.send(command)
        reward, step_terms = robot.score(info.executed_action, info.limit_hit)
        total += reward
        steps += 1
        clipped += max(info.clipped, 0)
        for name, value in step_terms.items():
            terms[name] = terms.get(name, 0.0) + value
        if on_step is not None:
            on_step(robot, command, info)
        if robot.fell or controller.fault is not None:
            fell = True
            break
        if controller.finished:
            break
        reading = robot.read()
    return {"return": total, "distance": robot.distance, "steps": steps, "fell": fell, "terms": terms,
            "ended": "fell" if fell else _ended(controller), "stop_reason": controller.stop_reason,
            "fault": controller.fault, "clipped": clipped, "gate_closed_steps": controller.schedule.gate_closed_steps,
            "full_weight_step": controller.schedule.full_weight_step, "ground_friction": robot.ground_friction}


@dataclass
class RealtimeResult:
    """What a real-time run did."""

    steps: int = 0
    ended: str = "running"  # "stopped" (graceful stop over), "fault" (damping), "interrupted"
    reason: str | None = None
    late_ticks: int = 0  # ticks that started more than half a period late
    periods: list = field(default_factory=list)  # s between consecutive sends


def run_realtime(controller: DeployController, robot, start_timeout_s: float = 1.0,
                 on_step: Callable | None = None, should_stop: Callable[[], bool] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> RealtimeResult:
    """Run ``controller`` on ``robot`` at ``robot.control_period`` until it is finished.

    Waits up to ``start_timeout_s`` for a plausible, fresh reading to start from (ValueError if
    none comes). ``should_stop()`` True (an operator's stop) starts the graceful stop. The robot is
    closed (damping) at the end, whatever ends the run.
    """
    result = RealtimeResult()
    period = robot.control_period
    try:
        deadline = clock() + start_timeout_s
        while True:
            reading = robot.read()
            if reading is not None and controller.implausible(reading) is None and reading.age <= controller.safety.silence_timeout_s:
                break
            if clock() > deadline:
                raise ValueError(f"no plausible, fresh robot state within {start_timeout_s:g} s; nothing was sent")
            time.sleep(period / 10)
        controller.start(reading)
        if hasattr(robot, "set_guard"):
            robot.set_guard(controller.check)
        next_tick, last_send = clock(), None
        while True:
            if should_stop is not None and should_stop():
                controller.request_stop("operator stop")
            if getattr(robot, "fault", None) is not None:  # the robot latched damping (guard, stop request)
                controller.emergency_stop(robot.fault)
            reading = robot.read()
            command, info = controller.step(reading)
            robot.send(command)
            now = clock()
            if last_send is not None:
                result.periods.append(now - last_send)
            last_send = now
            result.steps += 1
            if on_step is not None:
                on_step(robot, command, info)
            if controller.finished:
                break
            next_tick += period
            delay = next_tick - clock()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period / 2:
                result.late_ticks += 1
                next_tick = clock()  # resynchronise: never send a burst to catch up
    except KeyboardInterrupt:
        controller.emergency_stop("interrupted")
        result.ended, result.reason = "interrupted", "interrupted"
    finally:
        robot.close()
    if result.ended == "running":
        result.ended = _ended(controller)
        result.reason = controller.fault or controller.stop_reason
    return result
