"""Leg kinematics of the model and the paper's standing equation (eq. 1).

Conventions (MIT Cheetah-Software): body x forward, y left, z up. Hip and knee rotate
about -y, so a positive hip angle swings the thigh forward and a positive knee angle
folds the shank forward relative to the thigh. In the *leg plane* (x forward, z up,
origin at the hip joint) the foot centre of a hip/knee pair (q1, q2) is

    p = b (sin q1, -cos q1) + c (sin(q1 + q2), -cos(q1 + q2)),

with b the thigh and c the shank length. All functions take numpy arrays and broadcast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrl.model.params import RobotParams, leg_front, leg_side
from arrl.robots import DEFAULT_PARAMS


def planar_fk(q_hip, q_knee, b: float, c: float) -> np.ndarray:
    """Foot centre (x, z) in the leg plane, shape (..., 2)."""
    q_hip, q_knee = np.asarray(q_hip, float), np.asarray(q_knee, float)
    x = b * np.sin(q_hip) + c * np.sin(q_hip + q_knee)
    z = -b * np.cos(q_hip) - c * np.cos(q_hip + q_knee)
    return np.stack([x, z], axis=-1)


def planar_ik(x, z, b: float, c: float, knee_sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles that put the foot centre at (x, z) in the leg plane.

    ``knee_sign`` picks the branch: +1 for the quadruped stance (knee > 0), -1 for the
    bipedal stance (knee < 0). Targets out of reach are pulled onto the workspace edge.
    """
    if knee_sign not in (1, -1, 1.0, -1.0):
        raise ValueError(f"knee_sign must be +1 or -1, got {knee_sign!r}")
    x, z = np.asarray(x, float), np.asarray(z, float)
    cos_knee = (x * x + z * z - b * b - c * c) / (2.0 * b * c)
    q_knee = knee_sign * np.arccos(np.clip(cos_knee, -1.0, 1.0))
    q_hip = np.arctan2(x, -z) - np.arctan2(c * np.sin(q_knee), b + c * np.cos(q_knee))
    return q_hip, q_knee


def planar_jacobian(q_hip, q_knee, b: float, c: float) -> np.ndarray:
    """d(x, z)/d(q_hip, q_knee) in the leg plane, shape (..., 2, 2)."""
    q_hip, q_knee = np.asarray(q_hip, float), np.asarray(q_knee, float)
    s1, c1 = np.sin(q_hip), np.cos(q_hip)
    s12, c12 = np.sin(q_hip + q_knee), np.cos(q_hip + q_knee)
    jac = np.empty(np.broadcast(q_hip, q_knee).shape + (2, 2))
    jac[..., 0, 0] = b * c1 + c * c12
    jac[..., 0, 1] = c * c12
    jac[..., 1, 0] = b * s1 + c * s12
    jac[..., 1, 1] = c * s12
    return jac


def leg_fk(leg: str, q, params: RobotParams = DEFAULT_PARAMS) -> np.ndarray:
    """Foot centre in the body frame for one leg; ``q`` is (..., 3) = (abad, hip, knee)."""
    q = np.asarray(q, float)
    side = leg_side(leg)
    planar = planar_fk(q[..., 1], q[..., 2], params.thigh_length, params.shank_length)
    y_leg = side * (params.hip_offset + params.foot_y_offset)  # the leg plane's lateral offset
    ca, sa = np.cos(q[..., 0]), np.sin(q[..., 0])
    ax, ay, az = params.abad_location
    foot = np.empty(q.shape[:-1] + (3,))
    foot[..., 0] = leg_front(leg) * ax + planar[..., 0]
    foot[..., 1] = side * ay + y_leg * ca - planar[..., 1] * sa
    foot[..., 2] = az + y_leg * sa + planar[..., 1] * ca
    return foot


def max_leg_length(params: RobotParams = DEFAULT_PARAMS) -> float:
    """Abad joint to foot centre with the leg straight, from :func:`leg_fk` (0.409 m)."""
    foot = leg_fk("FL", np.zeros(3), params)
    return float(np.linalg.norm(foot - np.asarray(params.abad_location)))


@dataclass(frozen=True)
class StandingGeometry:
    """Lengths and the angle of the standing equation (eq. 1), derived from the model.

    a: torso length, hind to front hip; b: thigh; c: shank (knee to foot centre);
    gamma: angle between shank and ground when toe and stick tip both touch it;
    l: length of the equivalent foot on the ground, toe contact to stick-tip contact;
    direction: +1 where the stick projects forward (the foot runs ahead of the toe, the knee on
    the negative branch), -1 backward (the foot runs behind the toe, the knee on the positive one).
    """

    a: float
    b: float
    c: float
    gamma: float
    l: float
    direction: float = 1.0

    @classmethod
    def from_params(cls, params: RobotParams = DEFAULT_PARAMS) -> "StandingGeometry":
        stick = params.stick
        r = params.foot_radius
        # From the foot centre, the lower edge of the stick tip lies `along` up the shank
        # and `stick.length` across it. The ground is the line through that edge tangent
        # to the foot sphere: it leans asin(r / d) off the centre-to-tip line.
        along = params.shank_length - stick.offset_below_knee - stick.thickness / 2
        d = np.hypot(along, stick.length)
        gamma = np.arctan2(stick.length, along) - np.arcsin(r / d)
        return cls(
            a=2 * params.abad_location[0],
            b=params.thigh_length,
            c=params.shank_length,
            gamma=float(gamma),
            l=float(np.sqrt(d * d - r * r)),
            direction=stick.direction,
        )


def shank_lean(geometry: StandingGeometry) -> float:
    """World angle of the hind shank (knee to toe, from straight down, toe-forward positive) on its
    equivalent foot: the toe behind the knee for a forward stick, ahead of it for a backward one."""
    if geometry.direction > 0:
        return geometry.gamma - np.pi / 2
    return np.pi / 2 - geometry.gamma


def standing_hip(knee, k, geometry: StandingGeometry):
    """Paper eq. 1: hind hip angle alpha1 that keeps the CoM over the middle of the foot.

    alpha1 = -pi/2 - alpha2 + gamma - acos((l/2 - b cos(alpha2 - gamma) - c cos gamma) / (k a)),
    with alpha2 the knee angle and k the CoM position along the torso (fraction of a from
    the hind hip). Raises ValueError where the CoM cannot reach the foot centre.

    With a backward stick (``geometry.direction`` -1, knee > 0) the foot runs from the toe back to
    the stick tip, the shank leans toe-forward at pi/2 - gamma, and the same balance of the hind hip
    over the toe (-c cos gamma - b cos(alpha2 + gamma)) and of the CoM over the foot centre (-l/2)
    gives alpha1 = pi/2 - alpha2 - gamma - acos((c cos gamma + b cos(alpha2 + gamma) - l/2) / (k a)).
    """
    g = geometry
    knee = np.asarray(knee, float)
    if g.direction > 0:
        ratio = (g.l / 2 - g.b * np.cos(knee - g.gamma) - g.c * np.cos(g.gamma)) / (np.asarray(k) * g.a)
    else:
        ratio = (g.c * np.cos(g.gamma) + g.b * np.cos(knee + g.gamma) - g.l / 2) / (np.asarray(k) * g.a)
    if np.any(np.abs(ratio) > 1):
        raise ValueError(f"standing equation has no solution for knee={knee}, k={k} (ratio {ratio})")
    if g.direction > 0:
        return -np.pi / 2 - knee + g.gamma - np.arccos(ratio)
    return np.pi / 2 - knee - g.gamma - np.arccos(ratio)


def standing_pitch(hip, knee, geometry: StandingGeometry):
    """Torso pitch (nose-up positive) that lays the equivalent foot flat for hip/knee angles."""
    return shank_lean(geometry) - np.asarray(hip) - np.asarray(knee)
