"""Kinematics of all four legs at once: foot positions, Jacobians and inverse kinematics.

Vectorised over the legs (arrays of shape (4, 3), :data:`LEG_NAMES` order) so the 500 Hz leg
control costs a handful of numpy calls per tick. Same geometry as :func:`arrl.model.kinematics.leg_fk`:
a foot is ``abad_joint + Rx(q_abad) (x, y_leg, z)`` with ``(x, z)`` the planar foot of hip and knee.
"""

from __future__ import annotations

import numpy as np

from arrl.model.kinematics import planar_fk, planar_ik
from arrl.model.params import LEG_NAMES, RobotParams, leg_front, leg_side
from arrl.robots import DEFAULT_PARAMS


class LegKinematics:
    """Body-frame kinematics of the four legs of one robot."""

    def __init__(self, params: RobotParams = DEFAULT_PARAMS):
        self.b, self.c = params.thigh_length, params.shank_length
        side = np.array([leg_side(leg) for leg in LEG_NAMES])
        front = np.array([leg_front(leg) for leg in LEG_NAMES])
        ax, ay, az = params.abad_location
        self.abad_joints = np.stack([front * ax, side * ay, np.full(4, az)], axis=1)  # (4, 3)
        self.y_leg = side * (params.hip_offset + params.foot_y_offset)  # lateral offset of each leg plane
        # where a foot is with abad at 0 and the leg vertical: the Raibert heuristic's "hip"
        self.nominal_feet_xy = self.abad_joints[:, :2] + np.stack([np.zeros(4), self.y_leg], axis=1)

    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        """Foot centres (4, 3) in the body frame for joint angles q (4, 3)."""
        planar = planar_fk(q[:, 1], q[:, 2], self.b, self.c)
        ca, sa = np.cos(q[:, 0]), np.sin(q[:, 0])
        px, pz = planar[:, 0], planar[:, 1]
        return self.abad_joints + np.stack([px, self.y_leg * ca - pz * sa, self.y_leg * sa + pz * ca], axis=1)

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """d(foot)/d(q) in the body frame, (4, 3, 3): row = foot axis, column = abad, hip, knee."""
        b, c = self.b, self.c
        s1, c1 = np.sin(q[:, 1]), np.cos(q[:, 1])
        s12, c12 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
        ca, sa = np.cos(q[:, 0]), np.sin(q[:, 0])
        pz = -b * c1 - c * c12
        dx_hip, dx_knee = b * c1 + c * c12, c * c12  # planar Jacobian (arrl.model.kinematics)
        dz_hip, dz_knee = b * s1 + c * s12, c * s12
        jac = np.empty((4, 3, 3))
        jac[:, 0, 0] = 0.0
        jac[:, 1, 0] = -self.y_leg * sa - pz * ca
        jac[:, 2, 0] = self.y_leg * ca - pz * sa
        jac[:, 0, 1], jac[:, 1, 1], jac[:, 2, 1] = dx_hip, -dz_hip * sa, dz_hip * ca
        jac[:, 0, 2], jac[:, 1, 2], jac[:, 2, 2] = dx_knee, -dz_knee * sa, dz_knee * ca
        return jac

    def inverse(self, feet: np.ndarray) -> np.ndarray:
        """Joint angles (4, 3) that put the feet at body-frame positions (4, 3); knee > 0 branch.

        The abad angle turns the leg plane through the foot; hip and knee follow from the planar
        two-link solution. Out-of-reach targets land on the workspace edge (as ``planar_ik``).
        """
        d = feet - self.abad_joints
        radial = np.maximum(d[:, 1] ** 2 + d[:, 2] ** 2 - self.y_leg**2, 1e-8)
        z_plane = -np.sqrt(radial)  # the foot is below the hip in the leg plane
        q_abad = np.arctan2(d[:, 2], d[:, 1]) - np.arctan2(z_plane, self.y_leg)
        q_abad = (q_abad + np.pi) % (2 * np.pi) - np.pi
        q_hip, q_knee = planar_ik(d[:, 0], z_plane, self.b, self.c, knee_sign=1.0)
        return np.stack([q_abad, q_hip, q_knee], axis=1)
