"""One mode transition from a settled, perturbed start (``arrl transition``), optionally followed by
a hold on two legs under the PD-only base controller, with an optional video."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from arrl.controllers.base_controller import as_theta
from arrl.envs.bipedal import BipedalWalkConfig, walk_controller
from arrl.modes.machine import ModeMachine, Walk
from arrl.modes.transition import (
    TransitionConfig,
    biped_to_quad,
    on_toes_and_sticks,
    quad_to_biped,
    robot_transition,
    settle_in_stance,
)
from arrl.sim.render import FrameClock, Renderer, VideoWriter
from arrl.robots import DEFAULT_ROBOT, robot_id, robot_params
from arrl.sim.simulator import Simulator

TARGETS = ("biped", "quad")
START_STANCE = {"biped": "quadruped", "quad": "biped"}  # target -> the stance it starts from
# theta' of the hold (THETA_NAMES order): no gait (A/omega, omega, dx = 0), front-arm PD on pitch and yaw
HOLD_THETA = (0.0, 0.0, 0.05, 0.005, 0.05, 0.005, 0.0)


@dataclass(frozen=True)
class TransitionRunConfig:
    """Options of ``arrl transition``."""

    to: str = "biped"  # "biped": stand up from the quadruped stance; "quad": get down from the bipedal stance
    seed: int = 0  # seeds the initial joint perturbation
    perturbation: float = 0.05  # rad, U(+-) on every initial joint angle (targets stay nominal)
    settle_s: float = 0.5  # s in the start stance before the transition
    hold_s: float = 0.0  # s on two legs after a stand-up, under the PD base controller (no gait)
    hold_theta: tuple[float, ...] = HOLD_THETA  # theta' of that hold
    video: str | None = None  # MP4 path; None: no video
    video_size: tuple[int, int] = (640, 480)  # width, height in pixels
    robot: str = DEFAULT_ROBOT  # a name of arrl/robots/, or a robot folder's path
    transition: TransitionConfig | None = None  # None: the robot's

    def __post_init__(self):
        robot_params(self.robot)
        if self.to not in TARGETS:
            raise ValueError(f"to must be one of {', '.join(TARGETS)}, got {self.to!r}")
        if self.perturbation < 0:
            raise ValueError(f"perturbation must be >= 0, got {self.perturbation}")
        if self.settle_s < 0 or self.hold_s < 0:
            raise ValueError("settle_s and hold_s must be >= 0")
        if self.hold_s > 0 and self.to != "biped":
            raise ValueError("a hold on two legs follows only a transition to biped")
        as_theta(self.hold_theta, None)


def hold_biped(sim: Simulator, seconds: float, theta=HOLD_THETA, on_frame=None,
               frame_period: float = 1.0 / 30.0) -> dict:
    """Balance on two legs under the base controller without a gait; report how well it held.

    ``held`` means: no fall, |pitch - pitch_ref| kept within the bipedal episode's limit (0.65 rad,
    paper section III-B) and the robot still on its toes and sticks at the end, pitch_ref being the
    pitch it stands at now. It is the walking mode (:class:`~arrl.modes.machine.Walk`) with a
    PD-only theta' and no residual, at the policy rate of the bipedal task (50 Hz).
    """
    config = BipedalWalkConfig(gait=None, theta=tuple(theta), robot=robot_id(sim.params), params=sim.params)
    frames = FrameClock(frame_period, start=sim.time + frame_period)

    def sample() -> None:
        sim.check_stable()
        if on_frame is not None and frames.due(sim.time):
            on_frame(sim)

    hold = Walk(walk_controller(config), None, "hold", seconds, config.pitch_limit, config.min_height)
    walked = ModeMachine(sim, [hold], sample=sample).run()["hold"]
    state = sim.state()
    on_feet = on_toes_and_sticks(state)
    return {
        "held": bool(walked["success"] and not state.fallen and on_feet),
        "seconds": seconds,
        "max_abs_pitch_error": walked["max_abs_pitch_error"],
        "final_pitch": state.pitch,
        "final_height": state.height,
        "on_toes_and_sticks": on_feet,
    }


def run_transition(config: TransitionRunConfig = TransitionRunConfig(), sim: Simulator | None = None) -> dict:
    """Settle in the start stance from a perturbed start, run the transition (and the hold)."""
    sim = sim or Simulator(robot_params(config.robot))
    transition = config.transition or robot_transition(sim.params)
    rng = np.random.default_rng(config.seed)
    targets = settle_in_stance(sim, START_STANCE[config.to], rng, config.perturbation, config.settle_s)
    run = quad_to_biped if config.to == "biped" else biped_to_quad
    renderer = Renderer(sim.model, *config.video_size) if config.video else None
    fps = round(1.0 / transition.frame_period)
    with VideoWriter(config.video, fps=fps) as video:
        on_frame = (lambda s: video.append(renderer.frame(s.data))) if renderer else None
        result = run(sim, transition, targets, on_frame)
        sim.check_stable()
        hold = None
        if config.hold_s > 0 and result.success:
            hold = hold_biped(sim, config.hold_s, config.hold_theta, on_frame,
                              transition.frame_period)
    if renderer:
        renderer.close()
    out = result.as_dict()
    out.pop("final_targets")
    out["phases"] = [asdict(p) for p in result.phases]
    out["config"] = {"to": config.to, "robot": sim.params.name, "seed": config.seed, "perturbation": config.perturbation,
                     "settle_s": config.settle_s, "hold_s": config.hold_s}
    if config.hold_s > 0:
        out["hold"] = hold
    if config.video:
        out["video"] = str(config.video)
    return out
