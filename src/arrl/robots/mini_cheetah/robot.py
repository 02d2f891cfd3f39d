"""The Mini Cheetah's controllers: the settings each layer was tuned with on it (the layers'
own defaults, which are the paper's reference values on this robot)."""

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.controllers.mpc.locomotion import LocomotionConfig
from arrl.modes.transition import TransitionConfig
from arrl.robots import RobotDefinition
from arrl.robots.mini_cheetah.params import PARAMS

ROBOT = RobotDefinition(PARAMS, locomotion=LocomotionConfig(), transition=TransitionConfig(),
                        controller=BaseControllerConfig())
