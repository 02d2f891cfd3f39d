"""Swing legs: where a foot lands (Raibert heuristic) and the curve it follows to get there.

Vectorised over the legs: arrays (4, ...) in LEG_NAMES order, world frame.
"""

from __future__ import annotations

import numpy as np

from arrl.controllers.mpc.srb import GRAVITY, yaw_rotations


def raibert_footholds(
    base_pos: np.ndarray,
    yaw: float,
    velocity: np.ndarray,
    command_velocity: np.ndarray,
    command_yaw_rate: float,
    nominal_xy: np.ndarray,
    time_to_touchdown: np.ndarray,
    stance_time: float,
    height: float,
    capture_gain: float,
    ground_z: float,
    max_offset: float = 0.3,
) -> np.ndarray:
    """Footholds (4, 3) for touchdowns ``time_to_touchdown`` (4,) s from now.

    The hip is carried to touchdown by the commanded motion, turned on by the commanded yaw
    over the coming half stance, so that the stance is symmetric about the hip. On top
    (Raibert; MIT Cheetah-Software): the neutral point ``v T_stance / 2``, the capture-point
    term ``k sqrt(h / g) (v - v_cmd)`` that steps into a velocity error, and the centrifugal
    term ``(h / 2g) v x omega_cmd`` for turning.

    Args:
        base_pos: torso centre (3,); yaw: its heading.
        velocity, command_velocity: measured and commanded horizontal velocity (2,), world.
        command_yaw_rate: rad/s; nominal_xy: each foot's neutral spot (4, 2) in the body frame.
        stance_time: s; height: torso height for the pendulum time constant sqrt(h / g).
        capture_gain: k, multiplies sqrt(h / g); ground_z: foot-centre height on the floor.
        max_offset: m, clamp of the heuristic's offset from the hip.
    """
    turn = yaw + command_yaw_rate * (time_to_touchdown + 0.5 * stance_time)
    hips = base_pos[:2] + time_to_touchdown[:, None] * command_velocity
    hips = hips + np.einsum("lij,lj->li", yaw_rotations(turn)[:, :2, :2], nominal_xy)
    centrifugal = 0.5 * height / GRAVITY * command_yaw_rate * np.array([velocity[1], -velocity[0]])
    offset = (0.5 * stance_time * velocity + capture_gain * np.sqrt(height / GRAVITY) * (velocity - command_velocity)
              + centrifugal)
    footholds = np.empty((len(nominal_xy), 3))
    footholds[:, :2] = hips + np.clip(offset, -max_offset, max_offset)
    footholds[:, 2] = ground_z
    return footholds


def _smoothstep(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Bezier from 0 to 1 with zero end slopes, 3s^2 - 2s^3, and its derivative."""
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


def swing_point(start: np.ndarray, end: np.ndarray, progress: np.ndarray, apex_height: float,
                duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity (4, 3) on the swing curve of each foot.

    Horizontal: one cubic Bezier from lift-off to the foothold. Vertical: a Bezier up to
    ``apex_height`` above the lift-off point in the first half, one down to the foothold in the
    second (Cheetah-Software's ``FootSwingTrajectory``): the foot leaves and lands vertically
    at rest relative to the ground.

    Args:
        start, end: lift-off point and foothold (4, 3); progress: swing phase s in [0, 1] (4,).
        apex_height: m; duration: swing time, s (scales ds/dt).
    """
    s = np.clip(progress, 0.0, 1.0)
    blend, blend_rate = _smoothstep(s)
    pos = start + (end - start) * blend[:, None]
    vel = (end - start) * (blend_rate / duration)[:, None]
    first = s < 0.5
    half, half_rate = _smoothstep(np.where(first, 2.0 * s, 2.0 * s - 1.0))
    apex = start[:, 2] + apex_height
    pos[:, 2] = np.where(first, start[:, 2] + apex_height * half, apex + (end[:, 2] - apex) * half)
    vel[:, 2] = np.where(first, apex_height, end[:, 2] - apex) * half_rate * 2.0 / duration
    return pos, vel
