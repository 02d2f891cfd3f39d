"""The toy robot's controllers: the layers' own defaults."""

from arrl.controllers.base_controller import BaseControllerConfig
from arrl.controllers.mpc.locomotion import LocomotionConfig
from arrl.modes.transition import TransitionConfig
from arrl.robots import RobotDefinition

from .params import PARAMS

ROBOT = RobotDefinition(PARAMS, locomotion=LocomotionConfig(), transition=TransitionConfig(),
                        controller=BaseControllerConfig())
