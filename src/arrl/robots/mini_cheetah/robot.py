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
# docs/results/gaits.md what it measures: 0.25-3.5 m/s).
FAST_TROT = {
    "swing_height": 0.125, "capture_gain": 0.91, "max_acceleration": 2.67, "body_height": 0.300,
    "max_position_lag": 0.066, "swing_kp": (25.0, 25.0, 25.0),
    "mpc": {"f_max": 125.0, "mu": 0.395,
            "state_weights": (32.2, 32.2, 10.0, 20.0, 20.0, 108.0, 1.0, 1.0, 0.3, 0.95, 1.0, 0.1)},
}

ROBOT = RobotDefinition(PARAMS, locomotion=LocomotionConfig(gait_settings={"fast_trot": FAST_TROT}),
                        transition=TransitionConfig(), controller=BaseControllerConfig())
