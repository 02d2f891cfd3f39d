"""Quadruped mode: convex MPC locomotion (Di Carlo et al. 2018) on the leg-controller interface.

- :mod:`~arrl.controllers.mpc.srb`: the single-rigid-body model, linearised about yaw;
- :mod:`~arrl.controllers.mpc.qp`: the MPC as a sparse OSQP problem, warm-started;
- :mod:`~arrl.controllers.mpc.gait`: offset/duration gaits (trot, stand);
- :mod:`~arrl.controllers.mpc.swing`: Raibert footholds and swing curves;
- :mod:`~arrl.controllers.mpc.legs`: the four legs' kinematics, vectorised;
- :mod:`~arrl.controllers.mpc.locomotion`: the controller, on any :class:`~arrl.model.interface.Robot` with a state estimate.
"""

from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion, LocomotionConfig
from arrl.controllers.mpc.qp import ConvexMPC, MPCConfig

__all__ = ["ConvexMPC", "ConvexMPCLocomotion", "LocomotionConfig", "MPCConfig"]
