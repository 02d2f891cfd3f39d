"""The Go1's controllers: the layers' settings, each found by measurement (README.md)."""

from pathlib import Path

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.controllers.mpc.gait import GAITS
from arrl.limits import Limit
from arrl.controllers.mpc.locomotion import LocomotionConfig
from arrl.modes.transition import TransitionConfig, searched_transition
from arrl.robots import RobotDefinition
from arrl.robots.go1.params import PARAMS

_stance = PARAMS.stance
# pi_theta's per-joint target range: the Mini Cheetah's (DEFAULT_TARGET_RANGE) inside the Go1's hard
# limits, every knee on the positive branch it cannot leave
_LEG_RANGE = {"front": ((-0.8, 0.8), (-2.5, -0.4), (0.9, 2.5)), "hind": ((-0.8, 0.8), (-2.5, 0.6), (0.9, 2.5))}
_TARGET_RANGE = _LEG_RANGE["front"] * 2 + _LEG_RANGE["hind"] * 2

ROBOT = RobotDefinition(
    PARAMS,
    locomotion=LocomotionConfig(),  # the defaults track 0.5-1.5 m/s and a 1 rad/s turn (README.md)
    # the positive-branch plan (README.md): the analysis's schedule, the fields arrl transition-search
    # chose replaced from transition.json (its command is in that file)
    transition=searched_transition(TransitionConfig(
        # exit_wait_s 0.5: after the demo's trot stop a front foot lands late in the fold (README.md)
        fold_front_leg=(0.0, -0.7, 1.4), fold_hind_leg=(0.0, -0.3, 1.3), exit_wait_s=0.5, kneel_knee=1.15, kneel_pitch=-0.05,
        squat_knee=0.92, k_start=0.46, toe_press=0.02, k_final=_stance.k, stand_knee=_stance.biped_knee,
        arm_leg=_stance.biped_front_leg, quad_leg=_stance.quadruped_leg), Path(__file__).with_name("transition.json")),
    # measured forward only (docs/results/robots.md): every gait tracks 0.25-2.0 m/s but the bound, to 1.0
    gait_vx={**{gait: Limit(0.0, 2.0, "m/s") for gait in GAITS}, "bound": Limit(0.0, 1.0, "m/s")},
    controller=BaseControllerConfig(k=_stance.k, knee=_stance.biped_knee, front_abad=_stance.biped_front_leg[0],
                                    front_hip=_stance.biped_front_leg[1], target_range=_TARGET_RANGE),
)
