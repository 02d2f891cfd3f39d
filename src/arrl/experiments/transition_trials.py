"""Running a transition schedule on many robots: one run (:func:`run_once`), from a settled
stance or from motion, and ``arrl transition-trials`` (:func:`run_trials`), its successes and
durations per direction. ``arrl transition-search`` scores its candidates on the same runs.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from arrl.envs.bipedal import walk_controller
from arrl.experiments.demo import load_walker
from arrl.experiments.transition import START_STANCE
from arrl.model.builder import ModelOptions
from arrl.modes.machine import Kneel, ModeMachine, StandUp, Trot, Walk
from arrl.modes.transition import TransitionConfig, biped_to_quad, quad_to_biped
from arrl.robots import DEFAULT_ROBOT, get_robot, robot_params
from arrl.sim.profiles import get_profile
from arrl.sim.sim_robot import SimRobot
from arrl.sim.stance import settle_in_stance

DIRECTIONS = {"biped": ("biped",), "quad": ("quad",), "both": ("biped", "quad")}
MAX_DURATION = 60.0  # s, longer than any transition: a failed lead's duration, the search's duration scale
STARTS = ("stand", "motion")  # where a run's transition starts: from the settled stance, or moving
MOTION_TROT_SPEED = 0.5  # m/s, the trot the way up starts from, and the one the way down ends in
MOTION_LEAD_S = 1.5  # s of trotting (up) or walking (down) before the transition
TROT_ON_S = 1.0  # s the robot must trot after the way down from motion


def check_run_options(robot: str, transition: str, start: str, to: str) -> None:
    """ValueError unless the robot has the schedule and ``start`` and ``to`` are known."""
    get_robot(robot).transition_named(transition)
    if start not in STARTS:
        raise ValueError(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    if to not in DIRECTIONS:
        raise ValueError(f"to must be one of {', '.join(DIRECTIONS)}, got {to!r}")


def motion_walker(robot: str, start: str, to: str, policy_run: str | None = None):
    """(walker, policy, what walks) for the way down from motion; (None, None, "theta' alone") where
    no run walks first. The walker holds the run's theta' (``policy_run``) or the robot's shipped one."""
    if start != "motion" or "quad" not in DIRECTIONS[to]:
        return None, None, "theta' alone"
    env_config, theta, policy, source = load_walker(policy_run, robot=robot)
    what = source["source"] if policy_run else f"{source['source']} alone"
    return walk_controller(env_config, theta), policy, what


def run_once(robot: SimRobot, to: str, seed: int, config: TransitionConfig, perturbation: float = 0.05,
             start: str = "stand", walker=None, policy=None) -> dict:
    """One transition on ``robot``: its episode (robot of the profile, start) drawn from ``seed``.

    ``start`` "stand": from the settled stance. "motion": the way up straight from trotting at
    :data:`MOTION_TROT_SPEED` for :data:`MOTION_LEAD_S`; the way down straight from walking for
    :data:`MOTION_LEAD_S` under ``walker`` (a WalkController with its theta') and ``policy`` (its
    residual; None: theta' alone), its graceful stop counted in the duration, and the run succeeds
    only if the robot then trots off for :data:`TROT_ON_S` without a fall.
    """
    rng = np.random.default_rng(seed)
    robot.new_episode(rng)
    robot.set_gains(*robot.options.gains(robot.params))
    targets = settle_in_stance(robot.sim, START_STANCE[to], rng, perturbation)
    n_phases = 5  # both sequences have five
    if start == "stand":
        result = (quad_to_biped if to == "biped" else biped_to_quad)(robot, config, targets)
        duration, extra_met, extra = result.duration, 0, 0
    else:
        if to == "biped":
            modes = [Trot("lead", MOTION_TROT_SPEED, None, MOTION_LEAD_S), StandUp("transition", config)]
        else:
            if walker is None:
                raise ValueError("the way down from motion needs a walking controller")
            modes = [Walk(walker, policy, "lead", MOTION_LEAD_S), Kneel("transition", policy, config),
                     Trot("trot_on", MOTION_TROT_SPEED, None, TROT_ON_S, after="transition")]
        machine = ModeMachine(robot, modes, stop_on_failure=True)
        results = machine.run()
        result = machine.context.get("transitions", {}).get("transition")
        if result is None:  # the lead fell before the transition began
            return {"to": to, "seed": seed, "success": False, "duration": MAX_DURATION, "min_com_margin": -math.inf,
                    "phases": n_phases, "phases_met": 0, "fell": True, "failed_phase": "lead"}
        extra = 1 if to == "quad" else 0
        extra_met = int(bool(results.get("trot_on", {}).get("success")))
        duration = results["transition"].get("seconds", result.duration)
    met = sum(p.met for p in result.phases)
    failed = next((p.name for p in result.phases if not p.met), None)
    if failed is None and len(result.phases) == n_phases and extra and not extra_met:
        failed = "trot_on"
    return {"to": to, "seed": seed, "success": bool(result.success and extra_met == extra), "duration": duration,
            "min_com_margin": result.min_com_margin, "phases": n_phases + extra,
            "phases_met": met + extra_met, "fell": bool(result.fell or extra_met < extra), "failed_phase": failed}


def summary(runs: list[dict]) -> dict:
    """Successes, durations and CoM margins per profile and direction."""
    out = {}
    for key in sorted({(r["profile"], r["to"]) for r in runs}):
        group = [r for r in runs if (r["profile"], r["to"]) == key]
        ok = [r for r in group if r["success"]]
        out[f"{key[0]} to {key[1]}"] = {
            "successes": len(ok), "runs": len(group),
            "mean_duration": float(np.mean([r["duration"] for r in ok])) if ok else None,
            "min_com_margin": float(min(r["min_com_margin"] for r in ok)) if ok else None,
            "failed": {str(r["seed"]): r["failed_phase"] for r in group if not r["success"]}}
    return out


@dataclass(frozen=True)
class TransitionTrialsConfig:
    """Options of ``arrl transition-trials``: one schedule run on many robots of one profile."""

    robot: str = DEFAULT_ROBOT  # a name of arrl/robots/, or a robot folder's path
    transition: str = "paper"  # the robot's schedule (arrl.robots.TRANSITIONS)
    start: str = "stand"  # STARTS (run_once)
    to: str = "both"  # "biped", "quad" or "both"
    profile: str = "nominal"  # each run's robot and start drawn from its seed (nominal: the start only)
    episodes: int = 10  # runs per direction, seeds seed .. seed + episodes - 1
    seed: int = 0  # the first run's seed
    perturbation: float = 0.05  # rad, U(+-) on every joint of each run's start
    # a training run folder: the way down from motion walks with its best policy and theta' (None:
    # the robot's shipped theta' alone)
    policy: str | None = None

    def __post_init__(self):
        check_run_options(self.robot, self.transition, self.start, self.to)
        get_profile(self.profile)
        if self.policy is not None and (self.start != "motion" or "quad" not in DIRECTIONS[self.to]):
            raise ValueError("a policy walks only before the way down from motion (--start motion, --to quad or both)")
        if self.episodes < 1 or self.seed < 0 or self.perturbation < 0:
            raise ValueError("need episodes >= 1, seed >= 0 and perturbation >= 0")


def run_trials(config: TransitionTrialsConfig, progress: bool = True) -> dict:
    """Every run's outcome and, per direction, the successes and the median and largest duration
    of the successful runs; a line per run on stderr when ``progress``."""
    params = robot_params(config.robot)
    transition = get_robot(config.robot).transition_named(config.transition)
    robot = SimRobot(params, ModelOptions(), config.profile)
    walker, policy, walking = motion_walker(config.robot, config.start, config.to, config.policy)
    out = {"robot": params.name, "transition": config.transition, "start": config.start, "profile": config.profile,
           "walking": walking}
    runs = []
    for to in DIRECTIONS[config.to]:
        for seed in range(config.seed, config.seed + config.episodes):
            run = run_once(robot, to, seed, transition, config.perturbation, config.start, walker, policy)
            runs.append(run)
            if progress:
                what = "ok" if run["success"] else f"FAILED in {run['failed_phase']}"
                print(f"transition-trials to {to} {seed - config.seed + 1}/{config.episodes}: {what}, "
                      f"{run['duration']:.2f} s", file=sys.stderr, flush=True)
        group = [r for r in runs if r["to"] == to]
        durations = [r["duration"] for r in group if r["success"]]
        out[f"to {to}"] = {
            "successes": len(durations), "runs": len(group),
            "median_duration": float(np.median(durations)) if durations else None,
            "max_duration": float(max(durations)) if durations else None,
            "failed": {str(r["seed"]): r["failed_phase"] for r in group if not r["success"]}}
    out["runs"] = runs
    return out
