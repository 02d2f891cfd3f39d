"""The key poses of the transition (paper section II, Fig. 2) from the sagittal kinematics.

Everything here lives in the robot's sagittal plane, x forward and z up, with the origin at the
hind toe (foot centre) resting on the floor. When toe and stick tip both touch the floor the
shank leans at gamma to the ground, so the hind knee is fixed over the toe and the knee angle
alone places the hind hip; the torso pitch then follows from the hip angle (the standing
geometry of eq. 1, :func:`~arrl.model.kinematics.standing_pitch`). The front feet are put on
the floor by the front leg's inverse kinematics. All functions broadcast over arrays, so a
whole phase's targets come out of one call.
"""

from __future__ import annotations

import numpy as np

from arrl.model.kinematics import StandingGeometry, planar_fk, planar_ik, shank_lean
from arrl.model.params import RobotParams
from arrl.robots import DEFAULT_PARAMS

FRONT_KNEE_SIGN = 1.0  # the front legs stay on the quadruped (knee > 0) branch throughout


def hind_hip_position(knee, params: RobotParams = DEFAULT_PARAMS) -> np.ndarray:
    """Hind hip (x, z) above the toe contact when toe and stick lie on the floor, shape (..., 2)."""
    g = StandingGeometry.from_params(params)
    lean = shank_lean(g)
    knee_point = np.array([-g.c * np.sin(lean), params.foot_radius + g.c * np.cos(lean)])
    thigh = lean - np.asarray(knee, float)  # world angle of the thigh
    return knee_point - g.b * np.stack([np.sin(thigh), -np.cos(thigh)], axis=-1)


def hind_hip_for_pitch(knee, pitch, params: RobotParams = DEFAULT_PARAMS):
    """Hind hip angle that keeps the equivalent foot flat at a torso pitch (inverse of standing_pitch)."""
    g = StandingGeometry.from_params(params)
    return shank_lean(g) - np.asarray(knee, float) - np.asarray(pitch, float)


def front_hip_position(knee, pitch, params: RobotParams = DEFAULT_PARAMS) -> np.ndarray:
    """Front hip (x, z) for a hind knee on its equivalent foot and a torso pitch, shape (..., 2)."""
    a = StandingGeometry.from_params(params).a
    pitch = np.asarray(pitch, float)
    return hind_hip_position(knee, params) + a * np.stack([np.cos(pitch), np.sin(pitch)], axis=-1)


def front_leg_on_floor(knee, pitch, foot_x, params: RobotParams = DEFAULT_PARAMS, lift=0.0):
    """Front (hip, knee) that put the front foot on the floor at ``foot_x`` ahead of the hind toe.

    ``lift`` (m) raises the foot above that floor point. The point is taken into the torso frame
    (pitch nose-up) and solved by planar IK. Raises ValueError where it is out of reach.
    """
    pitch = np.asarray(pitch, float)
    hip = front_hip_position(knee, pitch, params)
    dx = np.asarray(foot_x, float) - hip[..., 0]
    dz = params.foot_radius + np.asarray(lift, float) - hip[..., 1]
    cp, sp = np.cos(pitch), np.sin(pitch)
    x_body, z_body = cp * dx + sp * dz, -sp * dx + cp * dz
    reach = params.thigh_length + params.shank_length
    if np.any(np.hypot(x_body, z_body) > reach):
        raise ValueError(f"front foot at x={foot_x} is out of reach at knee={knee}, pitch={pitch}")
    return planar_ik(x_body, z_body, params.thigh_length, params.shank_length, FRONT_KNEE_SIGN)


def feet_distance(front_leg, hind_leg, params: RobotParams = DEFAULT_PARAMS) -> float:
    """Floor distance from hind toe to front foot when both stand on the floor with these legs.

    ``front_leg``/``hind_leg`` are (abad, hip, knee) with abad 0; the torso pitches so that both
    feet are at the same height.
    """
    b, c = params.thigh_length, params.shank_length
    half = params.abad_location[0]
    front = planar_fk(front_leg[1], front_leg[2], b, c) + (half, 0.0)
    hind = planar_fk(hind_leg[1], hind_leg[2], b, c) - (half, 0.0)
    dx, dz = front - hind
    pitch = np.arctan2(-dz, dx)  # nose-up pitch that levels the two feet
    return float(np.cos(pitch) * dx - np.sin(pitch) * dz)

