"""The Mini Cheetah's controllers: the settings each layer was tuned with on it (the layers'
own defaults, which are the paper's reference values on this robot)."""

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.controllers.mpc.locomotion import LocomotionConfig
from arrl.modes.transition import TransitionConfig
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

ROBOT = RobotDefinition(PARAMS, locomotion=LocomotionConfig(gait_settings={"fast_trot": FAST_TROT}),
                        transition=TransitionConfig(), controller=BaseControllerConfig())
