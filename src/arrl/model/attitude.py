"""Torso attitude: a roll/pitch/yaw decomposition that stays regular near vertical.

The project's convention is the Y-Z-X decomposition of the torso rotation
``R = Ry(-pitch) Rz(yaw) Rx(roll)`` (world frame, x forward, y left, z up), with **pitch
positive nose-up**. It is singular only at yaw = +-pi/2, far from both stances: level
quadruped (pitch ~ 0) and bipedal (pitch ~ 1.27 rad, torso near vertical), where a Z-Y-X
decomposition would lose yaw. Pitch is the sagittal angle of the body x axis,
``atan2(R[2, 0], R[0, 0])`` (regular at the near-vertical bipedal torso). For small angles it matches the usual roll/yaw and
minus the usual pitch.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def rpy_from_matrix(rot) -> np.ndarray:
    """(roll, pitch, yaw) of a 3x3 rotation (or (..., 3, 3)) in the Y-Z-X convention."""
    r = np.asarray(rot, float)
    yaw = np.arctan2(r[..., 1, 0], np.hypot(r[..., 0, 0], r[..., 2, 0]))
    pitch = np.arctan2(r[..., 2, 0], r[..., 0, 0])
    roll = np.arctan2(-r[..., 1, 2], r[..., 1, 1])
    return np.stack([roll, pitch, yaw], axis=-1)


def rpy_scalar(r) -> tuple[float, float, float]:
    """:func:`rpy_from_matrix` for one matrix as nested lists: 5x faster in the read-out loop."""
    return (
        math.atan2(-r[1][2], r[1][1]),
        math.atan2(r[2][0], r[0][0]),
        math.atan2(r[1][0], math.hypot(r[0][0], r[2][0])),
    )


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Inverse of :func:`rpy_from_matrix`."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    ry = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])  # Ry(-pitch)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return ry @ rz @ rx


def quat_from_matrix(rot) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, float).ravel())
    return quat if quat[0] >= 0 else -quat


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return quat_from_matrix(matrix_from_rpy(roll, pitch, yaw))


def rpy_rates(omega_world, rpy) -> np.ndarray:
    """Time derivatives of (roll, pitch, yaw) from the world-frame angular velocity.

    Solves omega = E(rpy) d(rpy)/dt for the Y-Z-X convention; regular away from yaw = +-pi/2.
    """
    roll, pitch, yaw = rpy
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    # omega = -pitch_dot * e_y + yaw_dot * Ry(-p) e_z + roll_dot * Ry(-p) Rz(y) e_x
    e = np.array([[cp * cy, 0.0, -sp], [sy, -1.0, 0.0], [sp * cy, 0.0, cp]])
    return np.linalg.solve(e, np.asarray(omega_world, float))


def rpy_rates_scalar(omega_world, rpy) -> tuple[float, float, float]:
    """:func:`rpy_rates` in closed form for one state: 10x faster in a controller's step."""
    w0, w1, w2 = float(omega_world[0]), float(omega_world[1]), float(omega_world[2])
    cp, sp = math.cos(rpy[1]), math.sin(rpy[1])
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    # rows 1 and 3 of omega = E d(rpy)/dt rotated by the pitch separate roll and yaw rates
    roll_rate = (cp * w0 + sp * w2) / cy
    return roll_rate, sy * roll_rate - w1, -sp * w0 + cp * w2
