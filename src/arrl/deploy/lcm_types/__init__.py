"""MIT Cheetah-Software's LCM messages of the leg controller and the state estimator.

Generated with ``lcm-gen 1.5.3 -p`` (the ``lcm`` wheel's generator) from the ``.lcm`` definitions
beside these modules, copied unchanged from mit-biomimetics/Cheetah-Software ``lcm-types/``
(leg_control_command_lcmt.lcm and state_estimator_lcmt.lcm at commit c54e50bf5d68,
leg_control_data_lcmt.lcm at aa89b8ae95a6). The generated modules need only the standard
library (struct, io): the LCM library itself is needed to send them, not to encode them.
Regenerate with ``lcm-gen -p --ppath OUT *.lcm`` in this folder.
"""

from arrl.deploy.lcm_types.leg_control_command_lcmt import leg_control_command_lcmt
from arrl.deploy.lcm_types.leg_control_data_lcmt import leg_control_data_lcmt
from arrl.deploy.lcm_types.state_estimator_lcmt import state_estimator_lcmt

__all__ = ["leg_control_command_lcmt", "leg_control_data_lcmt", "state_estimator_lcmt"]
