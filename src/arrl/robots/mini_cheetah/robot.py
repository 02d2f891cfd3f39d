"""The Mini Cheetah's controllers: the settings each layer was tuned with on it (the layers'
own defaults, which are the paper's reference values on this robot)."""

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.controllers.mpc.locomotion import LocomotionConfig
from pathlib import Path

from arrl.modes.transition import TransitionConfig, searched_transition
from arrl.robots import RobotDefinition
from arrl.robots.mini_cheetah.params import PARAMS

# The fast trot's own MPC weights and swing (LocomotionConfig.gait_settings): found by nevergrad's
# NGOpt over these twelve values, each candidate scored by how long it trots 10 s at 3.0 and at
# 3.7 m/s on the nominal robot (seed 0) and how closely it tracks (README.md here says how,
# docs/results/gaits.md what it measures: 0.25-3.7 m/s).
FAST_TROT = {
    "swing_height": 0.111, "capture_gain": 0.879, "max_acceleration": 2.94, "body_height": 0.303,
    "max_position_lag": 0.0959, "swing_kp": (30.5, 30.5, 30.5),
    "mpc": {"f_max": 116.0, "mu": 0.336,
            "state_weights": (36.9, 36.9, 10.0, 20.0, 20.0, 191.0, 1.0, 1.0, 0.3, 0.414, 1.0, 0.1)},
}

# The transitions from motion (`arrl demo --transition fast`): the paper's poses at 0.3 of its
# times (its knee and k rates 1/0.3 as fast), a phase waiting up to 1 s for its exit condition, one
# stick down enough to stand up on, the walking controller's stop and the way down's first ramp
# shortened, and the hind shanks pressed 0.03 rad toward the sticks while the front feet are down
# (an encoder offset of 0.01 rad left both sticks a hair above the floor, and the squat unfinished,
# in 3 of 10 real_robot runs up), the way down's stop ending on toes or sticks (stop_on_toes_or_sticks:
# a robot that walked leaning forward or back rests on its sticks or its toes, and waited up to
# 0.6 s to rock onto both); transition_fast.json, then transition_fast_down.json (the way
# down's stop and last hold, searched from the first), replace the fields arrl transition-search
# chose (each file holds its command and figures; README.md here says how they were made).
_PAPER = TransitionConfig()
_FAST_TIMES = ("fold_ramp_s", "fold_hold_s", "kneel_ramp_s", "kneel_hold_s", "hands_back_ramp_s", "hands_back_hold_s",
               "arm_ramp_s", "hand_lift_s", "settle_s", "unfold_settle_s")
FAST_TRANSITION = searched_transition(TransitionConfig(
    **{name: round(0.3 * getattr(_PAPER, name), 6) for name in _FAST_TIMES},
    knee_rate=round(_PAPER.knee_rate / 0.3, 9), k_rate=round(_PAPER.k_rate / 0.3, 9),
    exit_wait_s=1.0, squat_sticks=1, walk_stop_s=0.5, stop_s=0.3, toe_press=-0.03, stop_on_toes_or_sticks=True),
    *(Path(__file__).with_name(f"transition_fast{part}.json") for part in ("", "_down")))

ROBOT = RobotDefinition(PARAMS, locomotion=LocomotionConfig(gait_settings={"fast_trot": FAST_TROT}),
                        transition=_PAPER, controller=BaseControllerConfig(), fast_transition=FAST_TRANSITION)
